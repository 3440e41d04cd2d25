"""Actor and critic of SAC_FAE (paper §3.3, Fig. 3, Table 1; docs/DESIGN.md §5) as TorchRL modules.

Both heads own a :class:`MeasurementEncoder` (2-layer MLP, state -> 128 features) and read the
image latent from a key, so the image encoder stays *outside* them: the critic's gradient reaches
the encoder through the ``latent`` key, the actor reads a detached copy (paper: "we truncated the
gradients from the actors"), and TorchRL's ``SACLoss(num_qvalue_nets=2)`` can copy the critic into
twin Q nets without copying the encoder. (Had the encoder been inside the critic, SACLoss would
make two independent, re-drawn copies of it, and the encoder the policy acts with would never be
trained by the critic.)

Two traps of stock TorchRL that these heads close:

- ``make_actor`` always builds its spec *unbatched* (one row of the bounds, shape
  ``(action_dim,)``), whatever it is given: a batched env's ``action_spec`` of shape ``(N, 4)``
  would otherwise make ``SACLoss(target_entropy="auto")`` use −(N·4) instead of −4.
- ``SACLoss.actor_loss`` evaluates Q on the *critic's* latent key with detached Q parameters. Fed
  the encoder's live ``latent``, the actor loss would train the shared encoder (the opposite of
  the paper; measured: more actor than critic gradient in the encoder). :class:`QNet` makes stock
  ``SACLoss.forward`` safe: when its own parameters carry no gradient (SACLoss's detached copies,
  i.e. the actor loss) it detaches the latent too, so only the Q loss (live parameters) trains the
  encoder. ``make_critic(shield_encoder=False)`` keeps the latent's gradient in every call.

MLPs: ``depth`` hidden layers of ``hidden`` units with SiLU after each, then a linear output layer
(TorchRL ``MLP(depth=..., num_cells=...)`` convention). The paper's "4-layer MLP with 1024 units"
is read as depth=4, hidden=1024; both are arguments.

Actor: the MLP gives (loc, raw log-std) per action dimension; the log-std is squashed into
``log_std_bounds`` the SAC-AE way, ``log_std = lo + (hi - lo) * (tanh(raw) + 1) / 2`` (smooth, so
no gradient is lost at a clamp; paper Table 1: [-10, 2]); ``scale = exp(log_std)``. A TanhNormal
with the action spec's low/high gives ``action = mid + half_range * tanh(u)``, u ~ N(loc, scale).
Its deterministic action (``ExplorationType.DETERMINISTIC``) is ``mid + half_range * tanh(loc)``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import math

import torch
import torch.nn.functional as F
from tensordict.nn import InteractionType, TensorDictModule
from torch import nn
from torchrl.data import Bounded
from torchrl.modules import MLP, ProbabilisticActor, TanhNormal, ValueOperator
from torchrl.modules.distributions.utils import safetanh_noeps

from .compat import carries_grad
from .measurement import MeasurementEncoder

__all__ = ["ActorNet", "QNet", "make_actor", "make_critic", "action_bounds", "tanh_normal_rsample"]

_LOG2 = math.log(2.0)
_LOG_SQRT_2PI = math.log(math.sqrt(2 * math.pi))


def _positive_int(name, v, who):
    if not isinstance(v, int) or isinstance(v, bool) or v < 1:
        raise ValueError(f"{who}: {name} must be a positive int, got {v!r}")
    return v


def action_bounds(action_spec) -> tuple[torch.Tensor, torch.Tensor]:
    """(low, high) of shape (action_dim,) from a bounded TorchRL action spec.

    A batched env's spec has shape (N, action_dim); its rows must agree (a policy has one set of
    bounds), and one row is returned so the bounds broadcast against any batch."""
    # Unbounded specs also carry a box (of +-float max), so test the type, not the attributes.
    if not isinstance(action_spec, Bounded):
        raise TypeError(
            f"make_actor needs a bounded action spec (torchrl.data.Bounded) for TanhNormal's "
            f"low/high, got {type(action_spec).__name__}"
        )
    low, high = action_spec.space.low, action_spec.space.high
    if low.dim() == 0:
        raise ValueError(f"action spec has no action dimension (shape {tuple(low.shape)})")
    dim = low.shape[-1]
    low2, high2 = low.reshape(-1, dim), high.reshape(-1, dim)
    same_low = torch.equal(low2, low2[:1].expand_as(low2))
    if not (same_low and torch.equal(high2, high2[:1].expand_as(high2))):
        raise ValueError(
            "action spec bounds differ between batch entries; one policy needs one set"
        )
    low, high = low2[0].clone(), high2[0].clone()
    if not bool((high > low).all()):
        raise ValueError(f"action spec needs high > low everywhere, got low={low}, high={high}")
    return low, high


class ActorNet(nn.Module):
    """(latent, state) -> (loc, scale) of the pre-tanh Gaussian; see the module docstring."""

    def __init__(
        self,
        latent_dim: int,
        state_dim: int,
        action_low: torch.Tensor,
        action_high: torch.Tensor,
        hidden: int = 1024,
        depth: int = 4,
        measurement_dim: int = 128,
        log_std_bounds: Sequence[float] = (-10.0, 2.0),
        state_scale=None,
        goal_direction: bool = False,
    ):
        super().__init__()
        who = "make_actor"
        _positive_int("latent_dim", latent_dim, who)
        _positive_int("hidden", hidden, who)
        _positive_int("depth", depth, who)
        lo, hi = (float(b) for b in log_std_bounds)
        if not lo < hi:
            raise ValueError(
                f"{who}: log_std_bounds must be (low, high) with low < high, "
                f"got {log_std_bounds!r}"
            )
        self.log_std_min, self.log_std_max = lo, hi
        self.action_dim = int(action_low.shape[-1])
        self.measurement = MeasurementEncoder(state_dim, measurement_dim, state_scale=state_scale,
                                              goal_direction=goal_direction)
        self.mlp = MLP(
            in_features=latent_dim + measurement_dim,
            out_features=2 * self.action_dim,
            depth=depth,
            num_cells=hidden,
            activation_class=nn.SiLU,
        )
        # Kept as buffers so that .to(device) moves them and export can read them.
        self.register_buffer("action_low", action_low.detach().clone().float())
        self.register_buffer("action_high", action_high.detach().clone().float())
        self.unit_bounds = bool((self.action_low == -1).all() and (self.action_high == 1).all())
        """Bounds [−1, 1] in every dimension (TanhNormal then needs no affine map)."""

    def bounds(self) -> tuple[torch.Tensor | None, torch.Tensor | None]:
        """(low, high) for :func:`tanh_normal_rsample`: (None, None) when :attr:`unit_bounds`."""
        return (None, None) if self.unit_bounds else (self.action_low, self.action_high)

    def forward(
        self, latent: torch.Tensor, state: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        h = torch.cat([latent, self.measurement(state)], dim=-1)
        loc, raw = self.mlp(h).chunk(2, dim=-1)
        span = self.log_std_max - self.log_std_min
        log_std = self.log_std_min + 0.5 * span * (torch.tanh(raw) + 1.0)
        return loc, log_std.exp()

    def deterministic_action(self, latent: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """The TanhNormal's deterministic action mid + half_range * tanh(loc) (for deployment)."""
        loc, _ = self(latent, state)
        mid = 0.5 * (self.action_high + self.action_low)
        half = 0.5 * (self.action_high - self.action_low)
        return mid + half * torch.tanh(loc)


class QNet(nn.Module):
    """(latent, state, action) -> Q (..., 1); see the module docstring."""

    def __init__(
        self,
        latent_dim: int,
        state_dim: int,
        action_dim: int,
        hidden: int = 1024,
        depth: int = 4,
        measurement_dim: int = 128,
        shield_encoder: bool = True,
        state_scale=None,
        goal_direction: bool = False,
        layer_norm: bool = False,
    ):
        super().__init__()
        who = "make_critic"
        self.shield_encoder = shield_encoder
        for name, v in (
            ("latent_dim", latent_dim),
            ("action_dim", action_dim),
            ("hidden", hidden),
            ("depth", depth),
        ):
            _positive_int(name, v, who)
        self.measurement = MeasurementEncoder(state_dim, measurement_dim, state_scale=state_scale,
                                              goal_direction=goal_direction)
        self.mlp = MLP(
            in_features=latent_dim + measurement_dim + action_dim,
            out_features=1,
            depth=depth,
            num_cells=hidden,
            activation_class=nn.SiLU,
            # LayerNorm after each hidden Linear, before its SiLU (off by default, not the paper's)
            norm_class=nn.LayerNorm if layer_norm else None,
            norm_kwargs={"normalized_shape": hidden} if layer_norm else None,
        )

    def forward(
        self, latent: torch.Tensor, state: torch.Tensor, action: torch.Tensor
    ) -> torch.Tensor:
        # The weight as bound now: SACLoss swaps the parameters in functionally (tensordict's
        # to_module), so self.parameters() would not see the tensors of this call.
        if self.shield_encoder and torch.is_grad_enabled() and not carries_grad(self.mlp[-1].weight):
            latent = latent.detach()  # frozen Q (SACLoss.actor_loss): the encoder gets no actor gradient
        return self.mlp(torch.cat([latent, self.measurement(state), action], dim=-1))

    def stacked_forward(self, params: Mapping[str, torch.Tensor], latent: torch.Tensor, state: torch.Tensor,
                        action: torch.Tensor) -> torch.Tensor:
        """K heads of this net at once, (K, B, 1): the twin critic as one batched module.

        ``params`` maps this net's own parameter and buffer names (``"mlp.0.weight"``,
        ``"measurement.state_scale"``, ...) to tensors stacked over K heads (what
        ``SACLoss(num_qvalue_nets=K)`` keeps). ``latent``, ``state`` and ``action`` are
        ``(B, ·)`` (shared by the heads) or ``(K, B, ·)``. Each linear layer is one batched
        matrix product over the heads, so two heads cost the ops of one; the values equal K
        calls of :meth:`forward` with each head's parameters (``tests/test_update_fused.py``).
        The encoder shield does not apply: the caller passes the latent it means (detached for
        the actor loss)."""
        k = params["mlp.0.weight"].shape[0]
        scale = params.get("measurement.state_scale")
        h = self.measurement.prepare(state, None if scale is None else scale.unsqueeze(-2))
        if h.dim() == 2:
            h = h.expand(k, *h.shape)
        h = _stacked(self.measurement.net, "measurement.net", params, h)
        x = torch.cat([latent.expand(k, *latent.shape[-2:]), h, action.expand(k, *action.shape[-2:])], dim=-1)
        return _stacked(self.mlp, "mlp", params, x)


def _stacked(seq: nn.Sequential, prefix: str, params: Mapping[str, torch.Tensor], x: torch.Tensor) -> torch.Tensor:
    """Run ``seq`` (Linear, LayerNorm and parameter-free layers) with per-head weights ``params``
    over ``x`` of shape (K, B, in): a Linear becomes ``baddbmm(bias, x, weightᵀ)``, a LayerNorm
    the normalisation then each head's affine ``x·w + b``."""
    for i, layer in enumerate(seq):
        if isinstance(layer, nn.Linear):
            x = torch.baddbmm(params[f"{prefix}.{i}.bias"].unsqueeze(-2), x,
                              params[f"{prefix}.{i}.weight"].transpose(-1, -2))
        elif isinstance(layer, nn.LayerNorm):
            x = torch.nn.functional.layer_norm(x, layer.normalized_shape, eps=layer.eps)
            x = torch.addcmul(params[f"{prefix}.{i}.bias"].unsqueeze(-2), x,
                              params[f"{prefix}.{i}.weight"].unsqueeze(-2))
        else:
            x = layer(x)
    return x


def tanh_normal_rsample(loc: torch.Tensor, scale: torch.Tensor, low: torch.Tensor | None = None,
                        high: torch.Tensor | None = None, *,
                        eps: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """A reparameterised draw of the actor's distribution and its log-probability, in plain ops.

    The same maths as :class:`DeviceTanhNormal`'s ``rsample_and_log_prob`` (TorchRL's
    ``TanhNormal``, ``safe_tanh=True``): u = loc + scale · ε with ε ~ N(0, 1) drawn like
    ``Normal.rsample``; action = mid + half · safetanh(u); log p = Σ [log N(u; loc, scale) −
    log|d tanh/du| − log half]. Scored on u itself, never on an inverted action. ``low`` /
    ``high`` None means [−1, 1] (no affine term, as TanhNormal does); the caller decides that
    once (:attr:`ActorNet.unit_bounds`), so no call reads a value back from the device. Used by the fused update
    (``sacfae.loss``); ``tests/test_update_fused.py`` checks it against TanhNormal. ``eps``: a
    given ε of ``loc``'s shape instead of a draw (tests that must compare two paths without RNG)."""
    if eps is None:
        eps = torch.empty_like(loc).normal_()
    u = loc + eps * scale
    action = safetanh_noeps(u)
    log_prob = -((u - loc) ** 2) / (2 * scale**2) - scale.log() - _LOG_SQRT_2PI
    log_prob = log_prob - 2.0 * (_LOG2 - u - F.softplus(-2.0 * u))
    if low is not None:
        half = (high - low) / 2
        action = (high + low) / 2 + half * action
        log_prob = log_prob - half.abs().log()
    return action, log_prob.sum(-1)


class DeviceTanhNormal(TanhNormal):
    """TorchRL's ``TanhNormal`` whose number bounds become tensors by a fill on ``loc``'s device.

    ``TanhNormal`` turns number bounds into tensors with ``torch.as_tensor(x, device=loc.device)``,
    a copy from host memory in every actor call; CUDA graph capture refuses it ("Cannot copy
    between CPU and CUDA tensors during CUDA graph capture", measured on an H100), so an eager
    update could not be captured. ``loc.new_full`` writes the value on the device instead. The
    distribution is the same (``tests/test_modules_heads.py``)."""

    def __init__(self, loc, scale, low=-1.0, high=1.0, **kwargs):
        if not isinstance(low, torch.Tensor):
            low = loc.new_full((), float(low))
        if not isinstance(high, torch.Tensor):
            high = loc.new_full((), float(high))
        super().__init__(loc, scale, low=low, high=high, **kwargs)


def _tanh_bounds(low: torch.Tensor, high: torch.Tensor) -> dict:
    if bool((low == low[0]).all()) and bool((high == high[0]).all()):
        return {"low": float(low[0]), "high": float(high[0])}
    return {"low": low, "high": high}


def make_actor(
    latent_dim: int,
    state_dim: int,
    action_spec,
    latent_key="latent_detached",
    state_key="state",
    hidden: int = 1024,
    depth: int = 4,
    measurement_dim: int = 128,
    log_std_bounds: Sequence[float] = (-10.0, 2.0),
    action_key="action",
    state_scale=None,
    goal_direction: bool = False,
) -> ProbabilisticActor:
    """SAC actor: reads ``latent_key`` (B, latent_dim) and ``state_key`` (B, state_dim), writes
    "loc", "scale", ``action_key`` (in the spec's bounds) and "action_log_prob".

    Samples by default (``default_interaction_type=RANDOM``, as TorchRL's SAC recipe); wrap calls
    in ``set_exploration_type(ExplorationType.DETERMINISTIC)`` for the mean action. The net is
    ``actor.module[0].module`` (an :class:`ActorNet`). A batched spec (``env.action_spec`` of a
    batched env) is reduced to one unbatched row: ``actor.spec`` has shape ``(action_dim,)``, so
    ``SACLoss(target_entropy="auto")`` gets −action_dim. ``state_scale``: see
    :class:`~sacfae.modules.MeasurementEncoder`."""
    low, high = action_bounds(action_spec)
    action_spec = Bounded(low, high, shape=low.shape, dtype=low.dtype, device=low.device)
    net = ActorNet(latent_dim, state_dim, low, high, hidden, depth, measurement_dim, log_std_bounds, state_scale,
                   goal_direction)
    params = TensorDictModule(net, in_keys=[latent_key, state_key], out_keys=["loc", "scale"])
    return ProbabilisticActor(
        params,
        in_keys=["loc", "scale"],
        out_keys=[action_key],
        spec=action_spec,
        distribution_class=DeviceTanhNormal,
        # TanhNormal ignores the spec's bounds unless given them. Plain numbers when every
        # dimension shares its bounds (the env's [-1, 1]^4): bound tensors are not module buffers,
        # so a CPU tensor would be copied to the GPU in every call (a host sync, and no CUDA graph).
        distribution_kwargs=_tanh_bounds(low, high),
        return_log_prob=True,
        default_interaction_type=InteractionType.RANDOM,
    )


def make_critic(
    latent_dim: int,
    state_dim: int,
    action_dim: int,
    latent_key="latent",
    state_key="state",
    action_key="action",
    hidden: int = 1024,
    depth: int = 4,
    measurement_dim: int = 128,
    out_key="state_action_value",
    shield_encoder: bool = True,
    state_scale=None,
    goal_direction: bool = False,
    layer_norm: bool = False,
) -> ValueOperator:
    """ONE Q net as a TensorDictModule (``ValueOperator``) reading ``latent_key``, ``state_key``,
    ``action_key`` and writing ``out_key`` (B, 1). ``SACLoss(num_qvalue_nets=2)`` makes the twin
    heads from copies of its parameters, so this module itself is never trained: get a trained
    head back with ``sacfae.loss.SACFAELoss.trained_critic``. ``shield_encoder``: with frozen Q
    parameters (``SACLoss.actor_loss``) the latent is detached; see the module docstring.
    ``layer_norm``: a LayerNorm after each hidden layer of the Q MLP (before its activation)."""
    net = QNet(latent_dim, state_dim, action_dim, hidden, depth, measurement_dim, shield_encoder, state_scale,
               goal_direction, layer_norm)
    return ValueOperator(net, in_keys=[latent_key, state_key, action_key], out_keys=[out_key])
