"""The one place that touches a library's private attribute, because no public way exists yet.

Every entry says what it works around and why there is no public alternative, and degrades to
doing nothing when the attribute has gone (so a library upgrade can never break a run through
this module; at worst the workaround stops applying). ``tests/test_private_api.py`` fails on any private attribute of torch, torchrl,
tensordict or ray outside this file (docs/DESIGN.md §8.13).

``carries_grad(t)``: whether ``t`` requires grad, looking through ``torch.vmap``'s batching
wrappers. Stock TorchRL ``SACLoss`` evaluates its twin Q heads under ``vmap`` over stacked
parameters, and a batched wrapper reports ``requires_grad=False`` whatever it wraps; the critic's
encoder shield (:class:`sacfae.modules.QNet`) must tell the live parameters (Q loss) from
SACLoss's detached copies (actor loss). torch offers no public "unwrap" for vmap's tensors.
Without ``torch._C._functorch`` the plain ``requires_grad`` is used: the shield then detaches
the latent in both of stock SACLoss's calls, so no actor gradient reaches the encoder, but no
critic gradient either (a stock-SACLoss pipeline would train no encoder, and
``tests/test_update_fused.py`` would fail on the encoder's gradients). sacfae's own update
(``sacfae.loss``) uses neither vmap nor this.

It lives in ``sacfae.modules`` (the lowest layer that needs one), so the networks can use it and
the training side can too (docs/DESIGN.md §1).
"""

from __future__ import annotations

from datetime import timedelta

import torch

__all__ = ["TorchDispatchMode", "HOST_READ_OP", "carries_grad", "extend_ray_weight_sync_timeout"]


def _torch_dispatch_mode():
    """``TorchDispatchMode``, the base class of a ``__torch_dispatch__`` mode (the tests record
    every op of an update with one). PyTorch documents such modes but defines the class only in
    ``torch.utils._python_dispatch`` (torch 2.x); no public module re-exports it."""
    try:
        from torch.utils._python_dispatch import TorchDispatchMode as mode
    except ImportError:  # pragma: no cover - a torch that moved it: callers skip
        return None
    return mode


TorchDispatchMode = _torch_dispatch_mode()
"""``torch``'s dispatch-mode base class, or None where this torch has moved it."""

HOST_READ_OP = torch.ops.aten._local_scalar_dense.default
"""The aten op of every read of a device value by the host (``t.item()``, ``bool(t)``): aten
names it with a leading underscore, and there is no public alias (the capturability test
refuses it inside an update)."""


def extend_ray_weight_sync_timeout(seconds: float) -> bool:
    """Let TorchRL's Ray weight-sync rendezvous wait ``seconds`` instead of its 60 s.

    Why: the rendezvous (Gloo, through a small Ray actor TorchRL starts) is created with the module
    constant ``torchrl.weight_update._ray._DIST_TIMEOUT``; TorchRL 0.15 exposes no argument for it.
    On a small shared machine a fresh Ray worker can take longer than 60 s to import torch, and the
    first weight sync then times out. Only raises the limit, never lowers it. Returns whether the
    limit now is at least ``seconds`` (False when this TorchRL has no such constant).
    """
    try:
        from torchrl.weight_update import _ray as ray_sync
    except ImportError:  # pragma: no cover - another TorchRL layout: nothing to extend
        return False
    name = "_DIST_TIMEOUT"  # torchrl 0.15.x; remove this function once TorchRL takes a timeout argument
    current = getattr(ray_sync, name, None)
    if not isinstance(current, timedelta):
        return False
    limit = timedelta(seconds=seconds)
    if current < limit:
        setattr(ray_sync, name, limit)
    return True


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
