"""Focus: lossless space-to-depth slicing (paper §3.3, docs/DESIGN.md §5) and its exact inverse.

The channel order is YOLOv5's ``Focus``::

    cat([x[..., ::2, ::2], x[..., 1::2, ::2], x[..., ::2, 1::2], x[..., 1::2, 1::2]], dim=-3)

i.e. block ``k`` of the output holds the pixels at (row parity, column parity) =
(0, 0), (1, 0), (0, 1), (1, 1) for k = 0, 1, 2, 3. ``inverse_focus`` puts every value back where
it came from, so ``inverse_focus(focus(x)) == x`` bit for bit. (The authors' release uses a
``DeFocusBlock`` whose order does not match this slicing; here the inverse is exact.)

Both work on ``(..., C, H, W)``; ``focus`` needs even H and W and raises ``ValueError`` otherwise.
"""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["focus", "inverse_focus", "Focus", "InverseFocus"]


def focus(x: torch.Tensor) -> torch.Tensor:
    """(..., C, H, W) -> (..., 4C, H/2, W/2) in YOLOv5's channel order; H and W must be even."""
    if x.dim() < 3:
        raise ValueError(f"focus expects (..., C, H, W), got shape {tuple(x.shape)}")
    h, w = x.shape[-2], x.shape[-1]
    if h % 2 or w % 2:
        raise ValueError(
            f"focus needs even height and width, got H={h}, W={w} (shape {tuple(x.shape)}); "
            "crop or pad the input, or use fewer focus stages"
        )
    # YOLOv5's slicing, cat([x[..., ::2, ::2], x[..., 1::2, ::2], x[..., ::2, 1::2],
    # x[..., 1::2, 1::2]]), written as one view and one copy (out[s, r, c, i, j] =
    # x[c, 2i + r, 2j + s], channel block k = r + 2s): the same values bit for bit
    # (tests/test_modules_focus.py checks it against the slicing), 1 op instead of 9.
    *lead, c, _, _ = x.shape
    z = x.reshape(-1, c, h // 2, 2, w // 2, 2).permute(0, 5, 3, 1, 2, 4)
    return z.reshape(*lead, 4 * c, h // 2, w // 2)


def inverse_focus(y: torch.Tensor) -> torch.Tensor:
    """(..., 4C, h, w) -> (..., C, 2h, 2w), the exact inverse of :func:`focus`."""
    if y.dim() < 3 or y.shape[-3] % 4:
        raise ValueError(
            f"inverse_focus expects (..., 4C, h, w) with channels divisible by 4, "
            f"got shape {tuple(y.shape)}"
        )
    *lead, c4, h, w = y.shape
    c = c4 // 4
    # Channel block k = row_parity + 2 * col_parity (YOLOv5 order), so view the channels as
    # (col_parity, row_parity, C) and interleave: out[c, 2i + r, 2j + s] = y[s, r, c, i, j].
    z = y.reshape(-1, 2, 2, c, h, w).permute(0, 3, 4, 2, 5, 1)
    return z.reshape(*lead, c, 2 * h, 2 * w)


class Focus(nn.Module):
    """Module form of :func:`focus` (no parameters)."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return focus(x)


class InverseFocus(nn.Module):
    """Module form of :func:`inverse_focus` (no parameters)."""

    def forward(self, y: torch.Tensor) -> torch.Tensor:
        return inverse_focus(y)
