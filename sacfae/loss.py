"""SAC_FAE's objective: TorchRL's ``SACLoss`` with ONE image encoder kept outside it (paper §3.3,
docs/DESIGN.md §5-6, §8.5), SAC-AE's reconstruction loss, and two soft-update rates.

Gradient routing, visible here and proved by ``tests/test_loss_routing.py``::

    "depth"        --encoder (grad)------> "latent"           critic (Q loss), decoder (recon)
                                 \\--detach-> "latent_detached" actor (actor loss, α loss)
    ("next","depth") --target encoder----> ("next","latent")           target Q heads
                     --encoder, detached-> ("next","latent_detached")  actor's next action

* Q loss (``SACLoss.qvalue_v2_loss``): trains the Q heads and, through ``"latent"``, the encoder.
* Actor loss (``SACLoss.actor_loss``): SACLoss evaluates Q on the *critic's* latent key with
  detached Q parameters; we hand it a tensordict whose ``"latent"`` is detached too, so the actor
  loss reaches the actor's parameters only ("we truncated the gradients from the actors").
* α loss (``SACLoss.alpha_loss``): log α only (the log-prob it reads is detached by SACLoss).
* Reconstruction (FAE/RAE only): MSE(decoder(latent), depth) + λ_z · mean(0.5‖latent‖²) (SAC-AE's
  latent penalty, λ_z = 1e-6); SAC-AE's decoder weight decay (1e-7) is the decoder's Adam group
  ``weight_decay`` (:func:`make_optimizer`). CNN/ViT have no decoder and no such term.

The critic loss is ``loss_function="l2"``: per Q head the MSE to the TD(0) target, summed over
the two heads — exactly SAC-AE's ``mse(Q1, y) + mse(Q2, y)`` (TorchRL's default is smooth-L1).
``SACLoss(num_qvalue_nets=2)`` makes the twin Q heads from one critic: correct here because the
encoder is not inside the critic. γ goes through ``make_value_estimator`` (TD(0)); a timeout
(``truncated``) bootstraps, a crash or success (``terminated``) does not.

Target networks (:class:`TargetUpdater`): every ``interval`` (2) updates the Q heads move by
τ_Q = 0.005 (TorchRL's ``SoftUpdate``) and the encoder by τ_enc = 0.025 (``Tensor.lerp_``
over its parameters and floating buffers — BatchNorm running statistics are averaged too). The
target encoder runs in the online encoder's train/eval mode, so BatchNorm normalises Q(s) and
the target Q(s') the same way.
"""

from __future__ import annotations

import copy
from collections.abc import Mapping

import torch
import torch.nn.functional as F
from tensordict import TensorDict, TensorDictBase
from tensordict.nn import TensorDictModuleBase
from torch import nn
from torchrl.modules import ProbabilisticActor
from torchrl.objectives import SACLoss, SoftUpdate

from .config import LossConfig
from .modules.heads import ActorNet, QNet, tanh_normal_rsample


def _net(module: nn.Module) -> nn.Module:
    """The tensor-level network inside a TensorDictModule (or the module itself)."""
    return module.module if isinstance(module, TensorDictModuleBase) else module


class SACFAELoss(nn.Module):
    """SAC with a shared image encoder outside ``SACLoss`` and an optional decoder.

    Args:
        encoder: image encoder (TensorDictModule ``depth -> latent`` or a plain module
            ``(B, C, H, W) -> (B, F)``); trained by the Q loss and the reconstruction loss.
        actor: ``ProbabilisticActor`` reading ``(latent_detached, state)``, ``return_log_prob``.
        critic: ONE Q network reading ``(latent, state, action)`` writing
            ``"state_action_value"``; ``SACLoss`` makes the two heads and their targets.
        decoder: FAE/RAE decoder ``latent -> reconstruction`` of the depth stack, or ``None``.
        action_spec: the env's action spec (for ``target_entropy="auto"`` = −4).
        config: :class:`sacfae.config.LossConfig` (γ, critic loss, target entropy, initial α,
            latent penalty λ_z); its defaults are the only ones.
        depth_key, latent_key, latent_detached_key: the image key and the two latent keys.

    ``forward(batch)`` takes a replay sample with ``depth``, ``state``, ``action`` and
    ``("next", depth | state | reward | done | terminated)`` and returns a TensorDict of
    ``loss_qvalue``, ``loss_actor``, ``loss_alpha``, ``loss_reconstruction`` (scalars; their
    sum is what to backpropagate) plus detached diagnostics ``alpha``, ``entropy``,
    ``q_value``, ``td_error``, ``reconstruction_mse``.
    """

    def __init__(
        self,
        encoder: nn.Module,
        actor: TensorDictModuleBase,
        critic: TensorDictModuleBase,
        decoder: nn.Module | None = None,
        *,
        action_spec=None,
        config: LossConfig | None = None,
        depth_key: str = "depth",
        latent_key: str = "latent",
        latent_detached_key: str = "latent_detached",
    ):
        super().__init__()
        config = LossConfig() if config is None else config
        if not isinstance(config, LossConfig):
            raise TypeError(f"config must be a sacfae.config.LossConfig, got {type(config).__name__}")
        self.config = config
        self.encoder = encoder
        self.target_encoder = copy.deepcopy(encoder).requires_grad_(False)
        self.decoder = decoder
        self.latent_lambda = config.latent_lambda
        self.depth_key, self.latent_key, self.latent_detached_key = (
            depth_key, latent_key, latent_detached_key)
        if latent_key not in critic.in_keys:
            raise ValueError(f"the critic reads {critic.in_keys}; it must read the encoder's "
                             f"latent key {latent_key!r}")
        if latent_key in actor.in_keys:
            raise ValueError(f"the actor reads {actor.in_keys}, including the critic's latent key "
                             f"{latent_key!r}; it must read the detached key "
                             f"{latent_detached_key!r}")
        self.sac = SACLoss(
            actor, critic, num_qvalue_nets=2, loss_function=config.loss_function,
            action_spec=action_spec, target_entropy=config.target_entropy, alpha_init=config.alpha_init,
            delay_qvalue=True,
        )
        self.sac.make_value_estimator(gamma=config.gamma)
        # SACLoss registers its target-entropy buffer lazily, on first use; create it now so
        # that state dicts have the same keys before and after the first update (resume).
        _ = self.sac.target_entropy
        self._sac_keys = [
            k for k in self.sac.in_keys
            if (k[-1] if isinstance(k, tuple) else k) not in (latent_key, latent_detached_key)
        ]
        self.gamma = config.gamma
        # The fused update needs sacfae's own heads reading the standard keys; any other actor
        # or critic goes through stock SACLoss (reference_forward), which accepts any module.
        # A tuple, so that they are not registered as submodules: the actor net's parameters are
        # SACLoss's actor parameters already, and the critic module is read for its structure
        # only (SACLoss keeps the twin heads' weights), so the state dict stays as it was.
        self._heads = (_net(actor.module[0]) if isinstance(actor, ProbabilisticActor) else None, _net(critic))
        self.fused = (isinstance(self._heads[0], ActorNet) and isinstance(self._heads[1], QNet)
                      and list(actor.module[0].in_keys) == [latent_detached_key, "state"]
                      and list(critic.in_keys) == [latent_key, "state", "action"])
        prefix = "module."
        self._q_keys = [(name[len(prefix):], tuple(name.split(".")))
                        for name in self.sac.qvalue_network_params.flatten_keys(".").keys()]

    @property
    def actor(self) -> TensorDictModuleBase:
        return self.sac.actor_network

    def parameter_groups(self) -> dict[str, list[nn.Parameter]]:
        """Trainable parameters by role: encoder, decoder, actor, critic (both Q heads), alpha."""
        return {
            "encoder": list(self.encoder.parameters()),
            "decoder": list(self.decoder.parameters()) if self.decoder is not None else [],
            # The TensorDictParams also hold buffers (the actor's action bounds): keep parameters.
            "actor": [p for p in self.sac.actor_network_params.values(True, True)
                      if p.requires_grad],
            "critic": [p for p in self.sac.qvalue_network_params.values(True, True)
                       if p.requires_grad],
            "alpha": [self.sac.log_alpha],
        }

    def encode(self, batch: TensorDictBase) -> TensorDict:
        """The loss's input: the batch's SAC keys plus the four latents of the module docstring."""
        encoder, target = _net(self.encoder), _net(self.target_encoder)
        latent = encoder(batch.get(self.depth_key))
        with torch.no_grad():
            next_depth = batch.get(("next", self.depth_key))
            next_latent_online = encoder(next_depth)
            next_latent_target = target(next_depth)
        td = batch.select(*self._sac_keys, strict=False)
        td.set(self.latent_key, latent)
        td.set(self.latent_detached_key, latent.detach())
        td.set(("next", self.latent_key), next_latent_target)
        td.set(("next", self.latent_detached_key), next_latent_online)
        return td

    def forward(self, batch: TensorDictBase) -> TensorDict:
        if not self.fused:
            return self.reference_forward(batch)
        return self.fused_forward(batch)

    def fused_forward(self, batch: TensorDictBase) -> TensorDict:
        """The fused update's losses: :meth:`reference_forward`'s maths in plain tensor ops.

        The twin Q heads run as one batched module (:meth:`QNet.stacked_forward` over
        ``SACLoss``'s stacked parameters, no ``vmap``), the actor's distribution is sampled and
        scored in closed form (:func:`tanh_normal_rsample`), and no tensordict is built inside.
        Same parameters, same random draws in the same order (next action, then current
        action), same reductions: ``tests/test_update_fused.py`` checks losses and gradients
        against :meth:`reference_forward` within float tolerance."""
        terms = self._fused_terms(
            batch.get(self.depth_key), batch.get(("next", self.depth_key)), batch.get("state"),
            batch.get(("next", "state")), batch.get("action"), batch.get(("next", "reward")),
            batch.get(("next", "terminated")))
        return TensorDict(dict(zip(_TERMS, terms)), batch_size=[])

    def _fused_terms(self, depth, next_depth, state, next_state, action, reward, terminated):
        encoder, target = _net(self.encoder), _net(self.target_encoder)
        actor, qnet = self._heads
        live = {k: self.sac.qvalue_network_params.get(key) for k, key in self._q_keys}
        frozen = {k: v.detach() for k, v in live.items()}
        log_alpha = self.sac.log_alpha
        alpha = log_alpha.detach().exp()
        low, high = actor.bounds()
        latent = encoder(depth)
        with torch.no_grad():
            next_latent = encoder(next_depth)
            next_latent_target = target(next_depth)
            # TD(0) target of SAC v2: r + γ (1 − terminated) min_k [Q'_k(s', a') − α log π(a'|s')]
            next_loc, next_scale = actor(next_latent, next_state)
            next_action, next_log_prob = tanh_normal_rsample(next_loc, next_scale, low, high)
            target_params = {k: self.sac.target_qvalue_network_params.get(key) for k, key in self._q_keys}
            next_q = qnet.stacked_forward(target_params, next_latent_target, next_state, next_action)
            next_value = (next_q - alpha * next_log_prob.unsqueeze(-1)).min(0)[0]
            target_q = (reward + self.gamma * (~terminated).int() * next_value).squeeze(-1)
        pred = qnet.stacked_forward(live, latent, state, action).squeeze(-1)
        loss_qvalue = _distance(pred, target_q.expand_as(pred), self.config.loss_function).sum(0).mean()
        td_error = (pred - target_q).abs().detach().max(0)[0]
        # Actor: reads the detached latent and frozen Q heads, so it trains the actor only.
        latent_detached = latent.detach()
        loc, scale = actor(latent_detached, state)
        new_action, log_prob = tanh_normal_rsample(loc, scale, low, high)
        q_new = qnet.stacked_forward(frozen, latent_detached, state, new_action).min(0)[0].squeeze(-1)
        loss_actor = (alpha * log_prob - q_new).mean()
        log_prob = log_prob.detach()
        loss_alpha = (-log_alpha * (log_prob + self.sac.target_entropy)).mean()
        if self.decoder is not None:
            mse = F.mse_loss(_net(self.decoder)(latent), depth)
            loss_rec = mse + self.latent_lambda * (0.5 * latent.pow(2).sum(-1).mean())
        else:
            mse = loss_rec = latent.new_zeros(())
        return (loss_qvalue, loss_actor, loss_alpha, loss_rec, alpha, -log_prob.mean(), td_error.mean(),
                mse.detach())

    def reference_forward(self, batch: TensorDictBase) -> TensorDict:
        """The same losses through stock TorchRL ``SACLoss`` (``qvalue_v2_loss``, ``actor_loss``,
        ``alpha_loss``): the oracle the fused :meth:`forward` is tested against (it costs ~1.3×
        the ops: ``vmap`` over the Q heads, tensordict bookkeeping, the distribution objects)."""
        td = self.encode(batch)
        latent = td.get(self.latent_key)
        loss_qvalue, q_meta = self.sac.qvalue_v2_loss(td)
        # The actor loss evaluates Q on the critic's latent key: hand it the detached latent so
        # that no actor-loss gradient reaches the encoder.
        td_actor = td.clone(False)
        td_actor.set(self.latent_key, td.get(self.latent_detached_key))
        loss_actor, actor_meta = self.sac.actor_loss(td_actor)
        log_prob = actor_meta["log_prob"]
        loss_alpha = self.sac.alpha_loss(log_prob).mean()
        if self.decoder is not None:
            reconstruction = _net(self.decoder)(latent)
            mse = F.mse_loss(reconstruction, batch.get(self.depth_key))
            latent_penalty = 0.5 * latent.pow(2).sum(-1).mean()
            loss_rec = mse + self.latent_lambda * latent_penalty
        else:
            mse = loss_rec = latent.new_zeros(())
        return TensorDict(
            {
                "loss_qvalue": loss_qvalue,
                "loss_actor": loss_actor,
                "loss_alpha": loss_alpha,
                "loss_reconstruction": loss_rec,
                "alpha": self.sac.log_alpha.detach().exp(),
                "entropy": -log_prob.mean(),
                "td_error": q_meta["td_error"].mean(),
                "reconstruction_mse": mse.detach(),
            },
            batch_size=[],
        )

    def trained_critic(self, index: int = 0) -> TensorDictModuleBase:
        """A copy of the critic module holding the trained parameters of Q head ``index`` (0 or 1).

        ``SACLoss`` trains copies of the critic it was given (its ``qvalue_network_params``); the
        module passed in keeps its initial weights. The copy reads the same keys."""
        params = self.sac.qvalue_network_params
        count = params.batch_size[0] if params.batch_size else 1
        if not (isinstance(index, int) and 0 <= index < count):
            raise ValueError(f"index must be an int in [0, {count}), got {index!r}")
        critic = copy.deepcopy(self.sac.qvalue_network)
        params[index].detach().clone().to_module(critic)
        for p in critic.parameters():
            p.requires_grad_(True)
        return critic


LOSS_KEYS = ("loss_qvalue", "loss_actor", "loss_alpha", "loss_reconstruction")
_TERMS = (*LOSS_KEYS, "alpha", "entropy", "td_error", "reconstruction_mse")


def _distance(v1: torch.Tensor, v2: torch.Tensor, loss_function: str) -> torch.Tensor:
    """Element-wise critic regression loss (``LossConfig.loss_function``: l2, l1, smooth_l1)."""
    return {"l2": F.mse_loss, "l1": F.l1_loss, "smooth_l1": F.smooth_l1_loss}[loss_function](
        v1, v2, reduction="none")


def total_loss(losses: TensorDictBase) -> torch.Tensor:
    """The sum to backpropagate; each term reaches only its own parameter groups."""
    return sum(losses.get(k) for k in LOSS_KEYS)


class TargetUpdater:
    """Soft target updates with two rates, every ``interval`` calls of :meth:`step`.

    Q heads: TorchRL ``SoftUpdate(tau=tau_qvalue)`` on ``SACLoss``'s target parameters.
    Encoder: θ' ← θ' + τ_enc (θ − θ') with ``Tensor.lerp_`` over parameters and floating
    buffers (integer buffers such as BatchNorm's ``num_batches_tracked`` are copied).
    Create it before the first loss call (TorchRL's requirement for ``SoftUpdate``). The rates and
    interval of a run are ``LossConfig.tau_encoder`` / ``tau_qvalue`` / ``target_update_interval``.
    """

    def __init__(self, loss: SACFAELoss, *, tau_encoder: float, tau_qvalue: float, interval: int):
        if not (isinstance(interval, int) and interval >= 1):
            raise ValueError(f"interval={interval!r} must be an int >= 1")
        for name, tau in (("tau_encoder", tau_encoder), ("tau_qvalue", tau_qvalue)):
            if not 0.0 < tau <= 1.0:
                raise ValueError(f"{name}={tau!r} must lie in (0, 1]")
        self.qvalue = SoftUpdate(loss.sac, tau=tau_qvalue)
        self.tau_encoder, self.interval = tau_encoder, interval
        src = dict(loss.encoder.named_parameters()) | dict(loss.encoder.named_buffers())
        dst = dict(loss.target_encoder.named_parameters()) | dict(
            loss.target_encoder.named_buffers())
        if src.keys() != dst.keys():
            raise RuntimeError("target encoder does not mirror the encoder")
        floats = [k for k in src if src[k].is_floating_point()]
        self._src = [src[k] for k in floats]
        self._dst = [dst[k] for k in floats]
        self._copy = [(src[k], dst[k]) for k in src if not src[k].is_floating_point()]
        self.calls = 0

    @torch.no_grad()
    def step(self) -> bool:
        """Count one gradient update; soft-update on every ``interval``-th. Returns whether it did."""
        self.calls += 1
        if self.calls % self.interval:
            return False
        self.qvalue.step()
        for d, s in zip(self._dst, self._src):
            d.lerp_(s, self.tau_encoder)
        for s, d in self._copy:
            d.copy_(s)
        return True


def _group_rate(lr: float | Mapping[str, float], name: str | None) -> float:
    if isinstance(lr, Mapping):
        if name not in lr:
            raise ValueError(f"no learning rate for parameter group {name!r}; the rates name {sorted(lr)}")
        return lr[name]
    return lr


def make_optimizer(loss: SACFAELoss, *, lr: float | Mapping[str, float], decoder_weight_decay: float,
                   capturable: bool = False) -> torch.optim.Adam:
    """One Adam over every group (:meth:`SACFAELoss.parameter_groups`) at ``lr``, one rate for
    all (``optim.lr``: Table 1's 3e-4, 1e-3 in the laptop presets) or a rate per group name
    (``OptimConfig.group_lrs``); the decoder's group has SAC-AE's weight
    decay (L2 added to its gradient, as SAC-AE's ``Adam(weight_decay=…)``). Fused (one kernel
    over all parameters: ~10 % of a small CPU update, measured); ``capturable=True`` for CUDA-graph
    capture of the step."""
    groups = loss.parameter_groups()
    param_groups = [{"params": groups[k], "name": k, "lr": _group_rate(lr, k)}
                    for k in ("encoder", "actor", "critic", "alpha")]
    if groups["decoder"]:
        param_groups.append({"params": groups["decoder"], "name": "decoder", "lr": _group_rate(lr, "decoder"),
                             "weight_decay": decoder_weight_decay})
    params = [p for g in param_groups for p in g["params"]]
    fused = bool(params) and len({p.device.type for p in params}) == 1
    return torch.optim.Adam(param_groups, fused=fused or None, capturable=capturable)


def set_learning_rate(optimizer: torch.optim.Optimizer, lr: float | Mapping[str, float]) -> None:
    """Every group's rate to ``lr``, or to its own rate by group name (``optim.lr_end``'s
    schedule). A capturable optimizer's rate
    is kept in a one-element tensor on the parameters' device, written in place, so that a CUDA
    graph captured after the first call reads each new rate (a float would be baked into it)."""
    for group in optimizer.param_groups:
        rate = _group_rate(lr, group.get("name"))
        current = group["lr"]
        if isinstance(current, torch.Tensor):
            current.fill_(rate)
        elif group.get("capturable", False):
            group["lr"] = torch.tensor(rate, dtype=torch.float32, device=group["params"][0].device)
        else:
            group["lr"] = rate
