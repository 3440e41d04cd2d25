"""SAC-AE's convolutional encoder and decoder (Yarats et al. 2019, "Improving Sample Efficiency in
Model-Free RL from Images"), the paper's SAC_RAE and SAC_CNN baselines (paper §4.3, docs/DESIGN.md §5).

``RAEEncoder``: ``num_layers`` (4) 3x3 convs of ``num_filters`` (32) channels, no padding, ReLU
after each, strides ``(2, 1, 1, 1)`` by default (SAC-AE's stack), then Linear -> LayerNorm -> tanh
to ``feature_dim``. On 4x120x160 the feature map is 32x53x73 = 123,808 values, so the Linear alone
has 47.5 M weights; ``strides=(2, 2, 2, 1)`` or similar shrinks it if wanted. The flatten size
comes from a dummy forward pass, so any resolution works.

``RAEDecoder``: the mirror — Linear -> ReLU back to the feature map, 3x3 transposed convs with
ReLU, the last one (stride 2) back to C channels, ``output_padding`` computed so that the output is
exactly (C, H, W), then a **sigmoid** so the reconstruction lies in (0, 1) like the input (SAC-AE
has no output activation because its targets are centred pixels in [-0.5, 0.5]).

What the loss must add to make this SAC-AE's *regularised* autoencoder (not done here: a module
does not own its losses):
    * reconstruction loss: mean squared error between decoder(encoder(x)) and x;
    * latent L2 penalty ``lambda_z * 0.5 * z.pow(2).sum(-1).mean()`` on the encoder output z
      (SAC-AE: lambda_z = 1e-6);
    * decoder weight decay ``lambda_theta`` (SAC-AE: 1e-7, as Adam ``weight_decay`` on the decoder
      parameters only; SAC-AE trains encoder and decoder with lr 1e-3).

``CNNEncoder`` is the same conv stack and head; SAC_CNN trains it from the critic alone (no
decoder), so ``make_decoder("cnn", ...)`` returns None.

Which one is Table 2's SAC_RAE. SAC-AE's encoder, and so ``rae`` (the default, and the row the
grid reports as SAC_RAE), downsamples once: one stride-2 conv, then stride 1. The paper (§5)
writes that SAC_RAE "performs multiple downsampling procedures"; ``rae_deep``
(:class:`DeepRAEEncoder` / :class:`DeepRAEDecoder`, ``model.encoder=rae_deep``) is that reading, a
variant row: the same 4 convs of 32 channels and the same head, with stride 2 at every layer the
resolution allows (:func:`deep_strides`): 4 downsamplings at 120x160 (feature map 32x6x9), 3 at
24x32 (32x1x2; the third conv keeps stride 1 so the fourth still fits). Its decoder mirrors it.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from .common import LatentHead, check_batch, check_features, check_in_shape, probe_shapes

__all__ = ["RAEEncoder", "RAEDecoder", "CNNEncoder", "DeepRAEEncoder", "DeepRAEDecoder", "deep_strides"]

_KERNEL = 3


def _resolve(in_shape, num_layers, num_filters, strides, who):
    in_shape = check_in_shape(in_shape, who)
    if not isinstance(num_layers, int) or num_layers < 1:
        raise ValueError(f"{who}: num_layers must be a positive int, got {num_layers!r}")
    if not isinstance(num_filters, int) or num_filters < 1:
        raise ValueError(f"{who}: num_filters must be a positive int, got {num_filters!r}")
    strides = (2,) + (1,) * (num_layers - 1) if strides is None else tuple(strides)
    if len(strides) != num_layers or any(not isinstance(s, int) or s < 1 for s in strides):
        raise ValueError(
            f"{who}: strides must be {num_layers} positive ints (one per layer), got {strides!r}"
        )
    return in_shape, strides


def _conv_stack(in_shape, num_filters, strides) -> nn.Sequential:
    layers: list[nn.Module] = []
    c = in_shape[0]
    for s in strides:
        layers += [nn.Conv2d(c, num_filters, _KERNEL, stride=s), nn.ReLU()]
        c = num_filters
    return nn.Sequential(*layers)


def _checked_probe(convs, in_shape, who):
    try:
        shapes = probe_shapes(convs, in_shape)
    except RuntimeError as err:
        raise ValueError(f"{who}: in_shape={in_shape} is too small for this conv stack") from err
    return shapes[1::2]  # the shape after each ReLU, i.e. after each conv layer


class RAEEncoder(nn.Module):
    """SAC-AE encoder: (B, C, H, W) in [0, 1] -> (B, feature_dim) in (-1, 1).

    Args:
        in_shape: (C, H, W) of the input.
        feature_dim: latent size (384 to match the FAE; SAC-AE used 50).
        num_layers: conv layers (SAC-AE: 4).
        num_filters: channels per conv (SAC-AE: 32).
        strides: one stride per layer; default (2, 1, ..., 1) as in SAC-AE.
    """

    def __init__(
        self,
        in_shape: Sequence[int],
        feature_dim: int = 384,
        num_layers: int = 4,
        num_filters: int = 32,
        strides: Sequence[int] | None = None,
    ):
        super().__init__()
        who = type(self).__name__
        self.in_shape, self.strides = _resolve(in_shape, num_layers, num_filters, strides, who)
        self.feature_dim = check_features(feature_dim, who)
        self.convs = _conv_stack(self.in_shape, num_filters, self.strides)
        self.conv_output_shape = _checked_probe(self.convs, self.in_shape, who)[-1]
        self.head = LatentHead(int(torch.Size(self.conv_output_shape).numel()), self.feature_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        check_batch(x, self.in_shape, type(self).__name__, next(self.parameters()).dtype)
        return self.head(self.convs(x))


class CNNEncoder(RAEEncoder):
    """SAC_CNN's encoder: the same conv stack and head as :class:`RAEEncoder`, trained by the
    critic only (there is no decoder for it)."""


class RAEDecoder(nn.Module):
    """SAC-AE decoder: (B, feature_dim) -> (B, C, H, W) in (0, 1); build it with the same
    arguments as the :class:`RAEEncoder` it mirrors. See the module docstring for what the loss
    must add (latent L2 penalty, decoder weight decay)."""

    def __init__(
        self,
        in_shape: Sequence[int],
        feature_dim: int = 384,
        num_layers: int = 4,
        num_filters: int = 32,
        strides: Sequence[int] | None = None,
    ):
        super().__init__()
        who = "RAEDecoder"
        self.in_shape, self.strides = _resolve(in_shape, num_layers, num_filters, strides, who)
        self.feature_dim = check_features(feature_dim, who)
        # Shapes before each encoder conv: the input, then every conv's output.
        shapes = [self.in_shape] + _checked_probe(
            _conv_stack(self.in_shape, num_filters, self.strides), self.in_shape, who
        )
        self.fc = nn.Sequential(
            nn.Linear(self.feature_dim, int(torch.Size(shapes[-1]).numel())),
            nn.ReLU(),
            nn.Unflatten(1, shapes[-1]),
        )
        layers: list[nn.Module] = []
        for i in reversed(range(num_layers)):
            (c_in, h_in, w_in), (c_out, h_out, w_out) = shapes[i + 1], shapes[i]
            s = self.strides[i]
            # ConvTranspose2d gives (n - 1) * s + k; output_padding (< s) restores the rows and
            # columns that the encoder's floor division dropped.
            pad = (h_out - ((h_in - 1) * s + _KERNEL), w_out - ((w_in - 1) * s + _KERNEL))
            layers.append(nn.ConvTranspose2d(c_in, c_out, _KERNEL, stride=s, output_padding=pad))
            layers.append(nn.ReLU() if i > 0 else nn.Sigmoid())
        self.deconvs = nn.Sequential(*layers)

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        if z.dim() != 2 or z.shape[1] != self.feature_dim:
            raise ValueError(
                f"RAEDecoder expects (B, {self.feature_dim}), got shape {tuple(z.shape)}"
            )
        return self.deconvs(self.fc(z))


def deep_strides(in_shape: Sequence[int], num_layers: int = 4) -> tuple[int, ...]:
    """Stride 2 at every layer the resolution allows: layer i gets stride 2 unless its output
    would be too small for the remaining layers to run at stride 1 (each 3x3 conv without padding
    takes 2 pixels), decided on the smaller image side. (4, 120, 160) -> (2, 2, 2, 2);
    (4, 24, 32) -> (2, 2, 1, 2)."""
    in_shape = check_in_shape(in_shape, "deep_strides")
    if not isinstance(num_layers, int) or num_layers < 1:
        raise ValueError(f"deep_strides: num_layers must be a positive int, got {num_layers!r}")
    size = min(in_shape[1:])
    strides = []
    for i in range(num_layers):
        remaining = num_layers - 1 - i
        halved = (size - _KERNEL) // 2 + 1
        s = 2 if size >= _KERNEL and halved >= 2 * remaining + 1 else 1
        strides.append(s)
        size = (size - _KERNEL) // s + 1
    return tuple(strides)


class DeepRAEEncoder(RAEEncoder):
    """The RAE variant that downsamples at every layer the resolution allows (module docstring,
    :func:`deep_strides`); ``strides`` given explicitly override that."""

    def __init__(self, in_shape: Sequence[int], feature_dim: int = 384, num_layers: int = 4,
                 num_filters: int = 32, strides: Sequence[int] | None = None):
        strides = deep_strides(in_shape, num_layers) if strides is None else strides
        super().__init__(in_shape, feature_dim, num_layers, num_filters, strides)


class DeepRAEDecoder(RAEDecoder):
    """The mirror of :class:`DeepRAEEncoder` (same arguments)."""

    def __init__(self, in_shape: Sequence[int], feature_dim: int = 384, num_layers: int = 4,
                 num_filters: int = 32, strides: Sequence[int] | None = None):
        strides = deep_strides(in_shape, num_layers) if strides is None else strides
        super().__init__(in_shape, feature_dim, num_layers, num_filters, strides)
