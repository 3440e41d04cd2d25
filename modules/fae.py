"""The focus autoencoder (FAE) of the paper (§3.3, Fig. 3; docs/DESIGN.md §5): ``FocusEncoder`` and its
mirror ``FocusDecoder``.

``variant="paper"`` (default) — what the paper describes: ``stages`` times
[Focus -> 3x3 conv that halves the channels -> BatchNorm -> SiLU], then
Linear -> LayerNorm -> tanh to ``feature_dim`` (384). Each focus quadruples the channels and halves
the resolution, the conv halves the channels again, so stage ``s`` leaves ``C * 2**s`` channels at
``H / 2**s x W / 2**s``. H and W must be divisible by ``2**stages``: for 120x160 that allows at most
3 stages (120 / 8 = 15; 120 / 16 = 7.5 is not an integer), so the default is 3, giving a
32 x 15 x 20 = 9600-value feature map for a 4-frame stack. Anything else raises ``ValueError``
(crop or pad the input, or use fewer stages).

``variant="release"`` — the layout of the authors' partial release (LHL6666/SAC_FAE,
``perception/encoder.py``), offered for comparison, not the default: a 4x4 stride-2 conv stem to
``base_channels`` (16) with BatchNorm + SELU, one focus, two 3x3 convs at ``4 * base_channels``
with BatchNorm + SELU, then the Linear (76,800 -> ``feature_dim`` on 120x160) -> LayerNorm -> tanh.
H and W must be divisible by 4. ``stages`` does not apply to it.

Decoders mirror their encoder: Linear (+ activation) back to the encoder's last feature map, then
per stage a 3x3 transposed conv that doubles the channels (the inverse of the halving conv) with
BatchNorm + activation, followed by the exact inverse focus; the last stage has no BatchNorm or
activation and the output goes through a **sigmoid**, so the reconstruction lies in (0, 1) like
the normalised depth input (depth / far). (The release ends in tanh, range (-1, 1); its inputs
were not in [0, 1] either way, so we do not follow it there.) Train it with any pixel loss against
the input stack; the loss, not the decoder, owns weights and regularisers.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from .common import LatentHead, check_batch, check_features, check_in_shape, probe_shapes
from .focus import Focus, InverseFocus

__all__ = ["FocusEncoder", "FocusDecoder", "FAE_VARIANTS"]

FAE_VARIANTS = ("paper", "release")
_DEFAULT_STAGES = 3


def _resolve(in_shape, variant, stages, base_channels, who):
    in_shape = check_in_shape(in_shape, who)
    if variant not in FAE_VARIANTS:
        raise ValueError(f"{who}: unknown variant {variant!r}; accepted: {FAE_VARIANTS}")
    _, h, w = in_shape
    if variant == "release":
        if stages is not None:
            raise ValueError(
                f"{who}: stages={stages!r} does not apply to variant='release' (one fixed focus); "
                "leave it None"
            )
        if h % 4 or w % 4:
            raise ValueError(
                f"{who}: variant='release' needs H and W divisible by 4, got in_shape={in_shape}"
            )
        if not isinstance(base_channels, int) or base_channels < 1:
            raise ValueError(f"{who}: base_channels must be a positive int, got {base_channels!r}")
        return in_shape, None
    stages = _DEFAULT_STAGES if stages is None else stages
    if not isinstance(stages, int) or isinstance(stages, bool) or stages < 1:
        raise ValueError(f"{who}: stages must be a positive int, got {stages!r}")
    div = 2**stages
    if h % div or w % div:
        usable = 0
        while h % 2 ** (usable + 1) == 0 and w % 2 ** (usable + 1) == 0:
            usable += 1
        raise ValueError(
            f"{who}: {stages} focus stages need H and W divisible by {div}, got in_shape={in_shape}"
            f" (H/{div} = {h / div:g}, W/{div} = {w / div:g}); this resolution allows at most "
            f"{usable} stages — pass stages<={usable}, or crop/pad the input"
        )
    return in_shape, stages


def _conv_bn_act(c_in, c_out, act, **conv_kw):
    # bias=False: a bias before BatchNorm is cancelled by the mean subtraction (YOLOv5's Conv).
    return [nn.Conv2d(c_in, c_out, bias=False, **conv_kw), nn.BatchNorm2d(c_out), act()]


def _trunk(in_shape, variant, stages, base_channels) -> nn.Sequential:
    c = in_shape[0]
    layers: list[nn.Module] = []
    if variant == "release":
        b = base_channels
        layers += _conv_bn_act(c, b, nn.SELU, kernel_size=4, stride=2, padding=1)
        layers.append(Focus())
        layers += _conv_bn_act(4 * b, 4 * b, nn.SELU, kernel_size=3, padding=1)
        layers += _conv_bn_act(4 * b, 4 * b, nn.SELU, kernel_size=3, padding=1)
        return nn.Sequential(*layers)
    for _ in range(stages):
        layers.append(Focus())
        layers += _conv_bn_act(4 * c, 2 * c, nn.SiLU, kernel_size=3, padding=1)
        c *= 2
    return nn.Sequential(*layers)


class FocusEncoder(nn.Module):
    """FAE encoder: (B, C, H, W) in [0, 1] -> (B, feature_dim) in (-1, 1). See the module docstring.

    Args:
        in_shape: (C, H, W) of the input, e.g. (4, 120, 160) for the 4-frame depth stack.
        feature_dim: latent size (paper: 384).
        stages: number of focus stages for ``variant="paper"`` (default 3); None for "release".
        variant: "paper" (default) or "release" (the authors' released layout).
        base_channels: stem width of the "release" variant (release: 16).
    """

    def __init__(
        self,
        in_shape: Sequence[int],
        feature_dim: int = 384,
        stages: int | None = None,
        variant: str = "paper",
        base_channels: int = 16,
    ):
        super().__init__()
        self.in_shape, self.stages = _resolve(
            in_shape, variant, stages, base_channels, "FocusEncoder"
        )
        self.variant = variant
        self.feature_dim = check_features(feature_dim, "FocusEncoder")
        self.trunk = _trunk(self.in_shape, variant, self.stages, base_channels)
        self.conv_output_shape = probe_shapes(self.trunk, self.in_shape)[-1]
        n_flat = int(torch.Size(self.conv_output_shape).numel())
        self.head = LatentHead(n_flat, self.feature_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        check_batch(x, self.in_shape, "FocusEncoder", next(self.parameters()).dtype)
        return self.head(self.trunk(x))


class FocusDecoder(nn.Module):
    """FAE decoder: (B, feature_dim) -> (B, C, H, W) in (0, 1) (sigmoid output), the mirror of
    ``FocusEncoder`` built with the same arguments. See the module docstring."""

    def __init__(
        self,
        in_shape: Sequence[int],
        feature_dim: int = 384,
        stages: int | None = None,
        variant: str = "paper",
        base_channels: int = 16,
    ):
        super().__init__()
        self.in_shape, self.stages = _resolve(
            in_shape, variant, stages, base_channels, "FocusDecoder"
        )
        self.variant = variant
        self.feature_dim = check_features(feature_dim, "FocusDecoder")
        # The encoder's trunk is built only to measure its feature map, then dropped.
        trunk = _trunk(self.in_shape, variant, self.stages, base_channels)
        start = probe_shapes(trunk, self.in_shape)[-1]
        act = nn.SELU if variant == "release" else nn.SiLU
        # Release: ReLU after its decoder Linear; paper Fig. 3: SiLU after each linear layer.
        fc_act = nn.ReLU if variant == "release" else nn.SiLU
        self.fc = nn.Sequential(
            nn.Linear(self.feature_dim, int(torch.Size(start).numel())),
            fc_act(),
            nn.Unflatten(1, start),
        )
        layers: list[nn.Module] = []
        if variant == "release":
            b4 = start[0]
            for _ in range(2):
                layers += [
                    nn.ConvTranspose2d(b4, b4, 3, padding=1, bias=False),
                    nn.BatchNorm2d(b4),
                    act(),
                ]
            layers += [
                InverseFocus(),
                nn.ConvTranspose2d(b4 // 4, self.in_shape[0], 4, stride=2, padding=1),
            ]
        else:
            c = start[0]
            for s in range(self.stages):
                last = s == self.stages - 1
                # 2c -> 4c undoes the halving conv; the inverse focus then undoes the focus.
                layers.append(nn.ConvTranspose2d(c, 2 * c, 3, padding=1, bias=last))
                if not last:
                    layers += [nn.BatchNorm2d(2 * c), act()]
                layers.append(InverseFocus())
                c //= 2
        layers.append(nn.Sigmoid())
        self.deconvs = nn.Sequential(*layers)
        out = probe_shapes(nn.Sequential(self.fc, self.deconvs), (self.feature_dim,))[-1]
        if out != self.in_shape:  # a construction bug, not a user error
            raise AssertionError(f"FocusDecoder builds {out}, expected {self.in_shape}")

    def forward(self, z: torch.Tensor) -> torch.Tensor:
        if z.dim() != 2 or z.shape[1] != self.feature_dim:
            raise ValueError(
                f"FocusDecoder expects (B, {self.feature_dim}), got shape {tuple(z.shape)}"
            )
        return self.deconvs(self.fc(z))
