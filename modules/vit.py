"""``ViTEncoder``: the paper's SAC_ViT baseline (§4.3) — a plain vision transformer (Dosovitskiy
et al. 2021) over depth-stack patches, with the same interface as every other encoder.

Non-overlapping ``patch_size`` x ``patch_size`` patches are embedded by a strided conv, a learned
position embedding is added (its length measured from a dummy forward pass), ``depth`` pre-norm
transformer layers (GELU MLPs of ``mlp_ratio`` x width) mix them, and the pooled token (a learned
CLS token, or the mean of the patch tokens with ``pooling="mean"``) goes through LayerNorm and the
common head Linear -> LayerNorm -> tanh to ``feature_dim``. The paper gives no ViT sizes; the
defaults (8x8 patches: 15 x 20 = 300 tokens on 120x160; width 128; 4 layers; 4 heads) keep it
comparable in cost to the FAE. H and W must be divisible by ``patch_size``.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from torch import nn

from .common import LatentHead, check_batch, check_features, check_in_shape

__all__ = ["ViTEncoder", "VIT_POOLING"]

VIT_POOLING = ("cls", "mean")


class ViTEncoder(nn.Module):
    """Vision-transformer encoder: (B, C, H, W) in [0, 1] -> (B, feature_dim) in (-1, 1).

    Args:
        in_shape: (C, H, W) of the input.
        feature_dim: latent size (384).
        patch_size: side of the square patches; must divide H and W.
        embed_dim: token width.
        depth: number of transformer encoder layers.
        num_heads: attention heads; must divide ``embed_dim``.
        mlp_ratio: hidden width of each layer's MLP as a multiple of ``embed_dim``.
        pooling: "cls" (a learned class token) or "mean" (mean of the patch tokens).
        dropout: dropout inside the transformer layers (0 by default: RL targets are noisy enough).
    """

    def __init__(
        self,
        in_shape: Sequence[int],
        feature_dim: int = 384,
        patch_size: int = 8,
        embed_dim: int = 128,
        depth: int = 4,
        num_heads: int = 4,
        mlp_ratio: float = 4.0,
        pooling: str = "cls",
        dropout: float = 0.0,
    ):
        super().__init__()
        self.in_shape = check_in_shape(in_shape, "ViTEncoder")
        self.feature_dim = check_features(feature_dim, "ViTEncoder")
        c, h, w = self.in_shape
        if not isinstance(patch_size, int) or patch_size < 1 or h % patch_size or w % patch_size:
            raise ValueError(
                f"ViTEncoder: patch_size={patch_size!r} must be a positive int dividing H={h} and "
                f"W={w}"
            )
        if pooling not in VIT_POOLING:
            raise ValueError(f"ViTEncoder: unknown pooling {pooling!r}; accepted: {VIT_POOLING}")
        if embed_dim % num_heads:
            raise ValueError(
                f"ViTEncoder: num_heads={num_heads} must divide embed_dim={embed_dim}"
            )
        self.pooling = pooling
        self.patch_embed = nn.Conv2d(c, embed_dim, kernel_size=patch_size, stride=patch_size)
        with torch.no_grad():
            grid = self.patch_embed(torch.zeros(1, *self.in_shape)).shape[-2:]
        self.grid = tuple(grid)
        n_tokens = grid.numel() + (pooling == "cls")
        self.pos_embed = nn.Parameter(torch.empty(1, n_tokens, embed_dim))
        nn.init.trunc_normal_(self.pos_embed, std=0.02)
        if pooling == "cls":
            self.cls_token = nn.Parameter(torch.empty(1, 1, embed_dim))
            nn.init.trunc_normal_(self.cls_token, std=0.02)
        layer = nn.TransformerEncoderLayer(
            embed_dim,
            num_heads,
            dim_feedforward=int(mlp_ratio * embed_dim),
            dropout=dropout,
            activation="gelu",
            batch_first=True,
            norm_first=True,  # pre-norm, as in ViT
        )
        # enable_nested_tensor only helps padded sequences, which patches never are.
        self.blocks = nn.TransformerEncoder(layer, depth, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(embed_dim)
        self.head = LatentHead(embed_dim, self.feature_dim)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        check_batch(x, self.in_shape, "ViTEncoder", next(self.parameters()).dtype)
        tokens = self.patch_embed(x).flatten(2).transpose(1, 2)  # (B, N, E)
        if self.pooling == "cls":
            tokens = torch.cat([self.cls_token.expand(x.shape[0], -1, -1), tokens], dim=1)
        tokens = self.blocks(tokens + self.pos_embed)
        pooled = tokens[:, 0] if self.pooling == "cls" else tokens.mean(dim=1)
        return self.head(self.norm(pooled))
