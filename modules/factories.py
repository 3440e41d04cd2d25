"""Build encoders and decoders by name, and wrap them as TensorDictModules with configurable keys.

Names (``ENCODERS``): "fae" -> :class:`FocusEncoder` / :class:`FocusDecoder` (the paper),
"rae" -> :class:`RAEEncoder` / :class:`RAEDecoder` (SAC-AE; Table 2's SAC_RAE), "cnn" ->
:class:`CNNEncoder` (no decoder), "vit" -> :class:`ViTEncoder` (no decoder), "rae_deep" ->
:class:`DeepRAEEncoder` / :class:`DeepRAEDecoder` (a variant of SAC_RAE that downsamples at every
layer, ``sacfae.modules.rae``). Extra keyword arguments go to the class (e.g. ``stages=``,
``variant=`` for "fae"; ``strides=`` for "rae"/"cnn"/"rae_deep"; ``patch_size=`` for "vit");
pass the decoder the same ones as its encoder so that the two mirror each other.

The TensorDictModule wrappers accept any number of leading batch dims (e.g. (T, N, C, H, W) from
a rollout): they are flattened into one for the conv net and restored on the output.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from tensordict.nn import TensorDictModule
from torch import nn

from .fae import FocusDecoder, FocusEncoder
from .rae import CNNEncoder, DeepRAEDecoder, DeepRAEEncoder, RAEDecoder, RAEEncoder
from .vit import ViTEncoder

__all__ = [
    "ENCODERS",
    "make_encoder",
    "make_decoder",
    "make_encoder_module",
    "make_decoder_module",
    "make_detach_module",
    "BatchFlatten",
    "Detach",
]

_ENCODER_CLASSES = {"fae": FocusEncoder, "rae": RAEEncoder, "cnn": CNNEncoder, "vit": ViTEncoder,
                    "rae_deep": DeepRAEEncoder}
_DECODER_CLASSES = {"fae": FocusDecoder, "rae": RAEDecoder, "cnn": None, "vit": None, "rae_deep": DeepRAEDecoder}
ENCODERS = tuple(_ENCODER_CLASSES)


def _check_name(name: str) -> str:
    if name not in _ENCODER_CLASSES:
        raise ValueError(f"unknown encoder name {name!r}; accepted: {ENCODERS}")
    return name


def make_encoder(name: str, in_shape: Sequence[int], feature_dim: int = 384, **kw) -> nn.Module:
    """The encoder called ``name``: (B, C, H, W) in [0, 1] -> (B, feature_dim)."""
    return _ENCODER_CLASSES[_check_name(name)](in_shape, feature_dim=feature_dim, **kw)


def make_decoder(
    name: str, in_shape: Sequence[int], feature_dim: int = 384, **kw
) -> nn.Module | None:
    """The decoder mirroring encoder ``name`` ((B, feature_dim) -> (B, C, H, W) in (0, 1)), or
    None for encoders that have none ("cnn", "vit")."""
    cls = _DECODER_CLASSES[_check_name(name)]
    return None if cls is None else cls(in_shape, feature_dim=feature_dim, **kw)


class BatchFlatten(nn.Module):
    """Run ``net`` (which takes one batch dim) on inputs with any number of leading batch dims.

    ``event_dims`` is the number of trailing non-batch dims of the input (3 for images, 1 for
    latents)."""

    def __init__(self, net: nn.Module, event_dims: int):
        super().__init__()
        self.net, self.event_dims = net, event_dims

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        lead = x.shape[: x.dim() - self.event_dims]
        if len(lead) == 1:
            return self.net(x)
        y = self.net(x.reshape(-1, *x.shape[x.dim() - self.event_dims :]))
        return y.reshape(*lead, *y.shape[1:])


def make_encoder_module(
    name: str,
    in_shape: Sequence[int],
    feature_dim: int = 384,
    in_key="depth",
    out_key="latent",
    **kw,
) -> TensorDictModule:
    """``make_encoder`` wrapped as a TensorDictModule ``in_key`` -> ``out_key``. The encoder is
    ``module.module.net`` and keeps its ``feature_dim`` there."""
    return TensorDictModule(
        BatchFlatten(make_encoder(name, in_shape, feature_dim, **kw), 3),
        in_keys=[in_key],
        out_keys=[out_key],
    )


def make_decoder_module(
    name: str,
    in_shape: Sequence[int],
    feature_dim: int = 384,
    in_key="latent",
    out_key="reconstruction",
    **kw,
) -> TensorDictModule | None:
    """``make_decoder`` wrapped as a TensorDictModule ``in_key`` -> ``out_key``; None for "cnn"
    and "vit"."""
    dec = make_decoder(name, in_shape, feature_dim, **kw)
    if dec is None:
        return None
    return TensorDictModule(BatchFlatten(dec, 1), in_keys=[in_key], out_keys=[out_key])


class Detach(nn.Module):
    """Identity in value, no gradient: the actor's view of the latent (paper §3.3). A module, not
    a lambda, so that it pickles for process-based collectors."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.detach()


def make_detach_module(in_key="latent", out_key="latent_detached") -> TensorDictModule:
    """TensorDictModule writing a detached copy of ``in_key`` to ``out_key``."""
    return TensorDictModule(Detach(), in_keys=[in_key], out_keys=[out_key])
