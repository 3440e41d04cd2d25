"""Depth <-> uint8: the one quantisation of normalised depth used everywhere it is stored or shown
(replay storage, recorded flights, evaluation GIFs, the Gymnasium adapter's ``render``).

``depth_to_uint8`` maps normalised depth ``d = depth / far`` in [0, 1] to ``round(255 d)`` (inputs
are clamped to [0, 1] first; rounding, never truncation, so the error is at most half a step:
0.5/255 of ``far``, about 3 cm of 15 m, a tenth of the sensor noise, docs/DESIGN.md §2).
``uint8_to_depth`` is its inverse, ``q / 255`` as float32, times ``far`` when one is given (metres).

Both take a torch tensor (any device; the result stays there) or a NumPy array (the result is a
NumPy array).
"""

from __future__ import annotations

import numpy as np
import torch

__all__ = ["depth_to_uint8", "uint8_to_depth"]

LEVELS = 255.0
"""The largest code: normalised depth 1.0 (``far``) is stored as 255."""


def depth_to_uint8(depth: torch.Tensor | np.ndarray) -> torch.Tensor | np.ndarray:
    """Normalised depth (depth / far in [0, 1]) -> uint8 ``round(255 d)``, clamped to [0, 1] first."""
    t = torch.as_tensor(depth)
    out = t.clamp(0.0, 1.0).mul(LEVELS).round_().to(torch.uint8)
    return out.numpy() if isinstance(depth, np.ndarray) else out


def uint8_to_depth(stored: torch.Tensor | np.ndarray, far: float = 1.0) -> torch.Tensor | np.ndarray:
    """uint8 codes -> float32 ``q / 255``: normalised depth, or metres when ``far`` is given."""
    t = torch.as_tensor(stored)
    out = t.to(torch.float32).div(LEVELS)
    if far != 1.0:
        out.mul_(far)
    return out.numpy() if isinstance(stored, np.ndarray) else out
