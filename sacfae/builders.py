"""Build the pieces of a SAC_FAE run from a :class:`~sacfae.config.Config` and the env's specs
(docs/DESIGN.md §8.2: specs are the only source of shapes). ``sacfae.train.main`` reads top to bottom:

    env = build_env(cfg, device)
    agent = build_agent(cfg, env_specs(env, cfg.model.normalize_state), device)
    loss = build_loss(cfg, agent)                         # SACFAELoss (encoder outside SACLoss)
    updater = build_target_updater(cfg, loss)             # before the first loss call (TorchRL)
    optimizer = build_optimizer(cfg, loss)
    replay = build_replay(cfg, device)
    policy = build_policy(agent)                          # depth -> latent -> detach -> actor
    collector = build_collector(cfg, env, policy, replay)  # a Collector: local loop or Ray workers

:class:`EnvSpecs` is the small, JSON-able summary of the specs that checkpoints store, so that
``load_policy`` can rebuild the networks without constructing an environment.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import torch
from tensordict.nn import TensorDictSequential
from torchrl.data import Bounded

from . import loss as loss_lib
from . import replay as replay_lib
from .config import Config
from .modules import factories as module_factories
from .modules.heads import make_actor, make_critic

if TYPE_CHECKING:  # the collectors import the env stack (Warp): only build_collector loads them
    from .collect import Collector

LATENT, LATENT_DETACHED = "latent", "latent_detached"


@dataclass
class EnvSpecs:
    """Shapes and bounds the networks are built from (read from the env's unbatched specs)."""

    depth_shape: tuple[int, int, int]
    state_dim: int
    action_low: tuple[float, ...]
    action_high: tuple[float, ...]
    state_scale: tuple[float, ...] | None = None
    """Per-entry factors the measurement encoders apply to the state (``model.normalize_state``)."""

    def action_spec(self, device="cpu") -> Bounded:
        low = torch.tensor(self.action_low, dtype=torch.float32)
        high = torch.tensor(self.action_high, dtype=torch.float32)
        return Bounded(low, high, shape=low.shape, device=device)

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "EnvSpecs":
        scale = d.get("state_scale")  # absent in checkpoints written before it existed
        return cls(tuple(d["depth_shape"]), int(d["state_dim"]), tuple(d["action_low"]),
                   tuple(d["action_high"]), None if scale is None else tuple(scale))


@dataclass
class Agent:
    """The networks of one agent: encoder/decoder TensorDictModules, actor, ONE critic."""

    encoder: torch.nn.Module
    decoder: torch.nn.Module | None
    actor: torch.nn.Module
    critic: torch.nn.Module
    specs: EnvSpecs


def build_env(cfg: Config, device, num_envs: int | None = None, seed: int | None = None):
    """The batched ``ForestNavEnv`` of ``cfg.env`` on ``device`` (``cfg.collect.num_envs`` envs)."""
    from .envs import ForestNavEnv

    return ForestNavEnv(num_envs or cfg.collect.num_envs, cfg.env, device=device,
                        seed=cfg.seed if seed is None else seed)


def env_specs(env, normalize_state: bool = False) -> EnvSpecs:
    """The specs the networks are built from; ``normalize_state`` records ``env.state_scale``."""
    obs = env.observation_spec_unbatched
    act = env.action_spec_unbatched
    scale = tuple(float(v) for v in env.state_scale.tolist()) if normalize_state else None
    return EnvSpecs(tuple(obs["depth"].shape[-3:]), int(obs["state"].shape[-1]),
                    tuple(act.space.low.tolist()), tuple(act.space.high.tolist()), scale)


def build_agent(cfg: Config, specs: EnvSpecs, device="cpu") -> Agent:
    """The paper's networks (docs/DESIGN.md §5) for ``cfg.model.encoder``, built from ``specs``."""
    name, features = cfg.model.encoder, cfg.model.feature_dim
    encoder = module_factories.make_encoder_module(name, specs.depth_shape, features,
                                                   in_key="depth", out_key=LATENT)
    decoder = module_factories.make_decoder_module(name, specs.depth_shape, features,
                                                   in_key=LATENT, out_key="reconstruction")
    action_spec = specs.action_spec()
    mlp = {"hidden": cfg.model.hidden, "depth": cfg.model.mlp_depth,
           "measurement_dim": cfg.model.measurement_dim, "state_scale": specs.state_scale,
           "goal_direction": cfg.model.goal_direction}
    actor = make_actor(features, specs.state_dim, action_spec, latent_key=LATENT_DETACHED,
                       state_key="state", **mlp)
    critic = make_critic(features, specs.state_dim, action_spec.shape[-1], latent_key=LATENT,
                         state_key="state", action_key="action", layer_norm=cfg.model.critic_layer_norm, **mlp)
    agent = Agent(encoder, decoder, actor, critic, specs)
    for module in (encoder, decoder, actor, critic):
        if module is not None:
            module.to(device)
    return agent


def build_policy(agent_or_encoder, actor=None) -> TensorDictSequential:
    """Acting policy: ``depth -> latent -> latent_detached -> action`` (stochastic by default;
    use ``set_exploration_type(ExplorationType.DETERMINISTIC)`` for the mean action). Put the
    encoder in ``eval()`` mode to act: BatchNorm then uses its running statistics."""
    if actor is None:
        encoder, actor = agent_or_encoder.encoder, agent_or_encoder.actor
    else:
        encoder = agent_or_encoder
    detach = module_factories.make_detach_module(LATENT, LATENT_DETACHED)
    return TensorDictSequential(encoder, detach, actor)


def build_loss(cfg: Config, agent: Agent) -> loss_lib.SACFAELoss:
    lc = cfg.loss
    device = next(agent.actor.parameters()).device
    return loss_lib.SACFAELoss(agent.encoder, agent.actor, agent.critic, agent.decoder,
                               action_spec=agent.specs.action_spec(device), config=lc,
                               latent_key=LATENT, latent_detached_key=LATENT_DETACHED)


def build_optimizer(cfg: Config, loss: loss_lib.SACFAELoss) -> torch.optim.Optimizer:
    return loss_lib.make_optimizer(loss, lr=cfg.optim.group_lrs(), capturable=cfg.train.cudagraphs,
                                   decoder_weight_decay=cfg.loss.decoder_weight_decay)


def build_target_updater(cfg: Config, loss: loss_lib.SACFAELoss) -> loss_lib.TargetUpdater:
    return loss_lib.TargetUpdater(loss, tau_encoder=cfg.loss.tau_encoder, tau_qvalue=cfg.loss.tau_qvalue,
                                  interval=cfg.loss.target_update_interval)


def build_replay(cfg: Config, device):
    return replay_lib.make_replay(cfg.replay.capacity, cfg.optim.batch_size, device,
                                  cfg.replay.depth_dtype, shift=cfg.replay.shift)


def build_collector(cfg: Config, env, policy, replay, *, transitions_done: int = 0,
                    seed: int | None = None) -> "Collector":
    """The :class:`~sacfae.collect.Collector` of ``cfg.collect.backend``: the local loop over
    ``env`` (``"local"``), or ``cfg.collect.workers`` Ray workers with envs of their own (``"ray"``).

    Args:
        transitions_done: transitions collected before (a resumed run): the random warm-up
            (``optim.init_random_steps``) continues from there instead of starting over.
        seed: the Ray workers' base seed (``cfg.seed`` when ``None``; a resumed run passes its
            re-seeded value, as it re-seeds the local env). The local loop uses ``env``'s own seed.
    """
    if cfg.collect.backend == "ray":
        from dataclasses import replace

        from .collect_ray import RayBatchCollector

        seeded = cfg if seed is None else replace(cfg, seed=seed)
        collector = RayBatchCollector(seeded, env, policy, replay,
                                      max(0, cfg.optim.init_random_steps - transitions_done))
    else:
        from .collect import BatchCollector

        collector = BatchCollector(env, policy, replay, cfg.optim.init_random_steps)
    collector.total_transitions = transitions_done
    return collector
