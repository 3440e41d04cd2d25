"""The one place this package reaches into a library's internals, because no public API exists.

``carries_grad(t)``: whether ``t`` requires grad, looking through ``torch.vmap``'s batching
wrappers. Stock TorchRL ``SACLoss`` evaluates its twin Q heads under ``vmap`` over stacked
parameters, and a batched wrapper reports ``requires_grad=False`` whatever it wraps; the critic's
encoder shield (:class:`sacfae.modules.QNet`) must tell the live parameters (Q loss) from
SACLoss's detached copies (actor loss). torch offers no public "unwrap" for vmap's tensors, so
this uses ``torch._C._functorch`` when it is there. Guarded: should a torch release drop it, the
plain ``requires_grad`` is used, which keeps the shield on in both calls (the encoder then gets
no gradient through a stock ``SACLoss`` either, the safe side); ``tests/test_modules_heads.py``
would show it. sacfae's own update (:class:`sacfae.loss.SACFAELoss`) does not use vmap or this.
"""

from __future__ import annotations

import torch

__all__ = ["carries_grad"]

try:  # private torch API, see the module docstring
    from torch._C import _functorch as _ft

    _is_batched, _unwrap = _ft.is_batchedtensor, _ft.get_unwrapped
except (ImportError, AttributeError):  # pragma: no cover - depends on the torch build
    _is_batched = _unwrap = None


def carries_grad(t: torch.Tensor) -> bool:
    """``t.requires_grad``, looking through vmap's batching wrappers when torch allows it."""
    if _is_batched is not None:
        while _is_batched(t):
            t = _unwrap(t)
    return t.requires_grad
