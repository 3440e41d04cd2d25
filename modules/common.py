"""Building blocks shared by the encoders and decoders: input-shape checks, shape probing by a
dummy forward pass (flatten sizes are measured, never typed in: docs/DESIGN.md §8.2), and the output head
Linear -> LayerNorm -> tanh that every encoder ends with (paper Fig. 3; SAC-AE's encoder head).
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

__all__ = ["check_in_shape", "probe_shapes", "LatentHead", "check_features"]


def check_in_shape(in_shape: Sequence[int], who: str) -> tuple[int, int, int]:
    """Validate an image shape ``(C, H, W)`` of positive ints; return it as a tuple."""
    try:
        shape = tuple(int(s) for s in in_shape)
    except TypeError as err:
        raise TypeError(f"{who}: in_shape must be a sequence (C, H, W), got {in_shape!r}") from err
    if len(shape) != 3 or min(shape) < 1 or shape != tuple(in_shape):
        raise ValueError(
            f"{who}: in_shape must be three positive ints (C, H, W), got {tuple(in_shape)!r}"
        )
    return shape  # type: ignore[return-value]


@torch.no_grad()
def probe_shapes(layers: nn.Sequential, in_shape: Sequence[int]) -> list[tuple[int, ...]]:
    """Run a zero image of ``in_shape`` through ``layers`` one at a time and return the shape
    (without batch) after each layer. Done in eval mode so BatchNorm statistics are untouched."""
    was_training = layers.training
    layers.eval()
    try:
        p = next(layers.parameters(), None)
        device = p.device if p is not None else None
        x = torch.zeros(1, *in_shape, device=device)
        shapes = []
        for layer in layers:
            x = layer(x)
            shapes.append(tuple(x.shape[1:]))
    finally:
        layers.train(was_training)
    return shapes


def check_features(feature_dim: int, who: str) -> int:
    if not isinstance(feature_dim, int) or isinstance(feature_dim, bool) or feature_dim < 1:
        raise ValueError(f"{who}: feature_dim must be a positive int, got {feature_dim!r}")
    return feature_dim


class LatentHead(nn.Sequential):
    """Flattened features -> Linear -> LayerNorm -> tanh: the bounded latent of every encoder."""

    def __init__(self, in_features: int, feature_dim: int):
        super().__init__(
            nn.Flatten(start_dim=1),
            nn.Linear(in_features, feature_dim),
            nn.LayerNorm(feature_dim),
            nn.Tanh(),
        )


def check_batch(x: torch.Tensor, in_shape: tuple[int, int, int], who: str,
                dtype: torch.dtype | None = None) -> None:
    """Raise ``ValueError`` unless ``x`` is (B, *in_shape) of the network's float ``dtype``."""
    if x.dim() != 4 or tuple(x.shape[1:]) != in_shape:
        raise ValueError(
            f"{who} was built for input (B, {', '.join(map(str, in_shape))}), "
            f"got shape {tuple(x.shape)}"
        )
    if dtype is not None and x.dtype != dtype:
        hint = " (uint8 frames: x.float() / 255 gives the [0, 1] depth)" if x.dtype == torch.uint8 else ""
        raise ValueError(f"{who} takes {dtype} depth in [0, 1] (depth / far), got {x.dtype}{hint}")
