"""The training config (docs/DESIGN.md §8.8): ONE typed tree of frozen dataclasses, a docstring per field,
defaults in exactly one place (the field defaults are the paper's values, Table 1 / docs/DESIGN.md §6), the
env's own :class:`~sacfae.envs.NavConfig` as its ``env`` section, presets by name that override a
few keys, and one parser (:mod:`sacfae.envs.config_tree`) for presets, ``--set KEY=VALUE``,
``--env KEY=VALUE`` and saved ``config.json`` files alike.

    cfg = make_config("quick", {"env.forest.density": "simple", "train.episodes": 50})
    save_config(cfg, "runs/x/config.json"); cfg2 = load_config("runs/x/config.json")

    Config
      seed, device, preset
      env         NavConfig: task, camera, dynamics, reward, forest (sacfae.envs.nav_config)
      model       encoder and head sizes             loss        SAC + reconstruction settings
      optim       Adam, batch, update schedule       replay      capacity, storage dtype
      collect     parallel envs, round size          curriculum  thinned training forests
      train       budget, evaluation, logging, checkpoints, speed switches

Presets (:data:`PRESETS`):
    ``paper``   Table 1 as written: 1200 episodes, 200 updates per finished episode, batch 256,
                replay 25,600, 16 parallel envs on the ``medium`` forest; a GPU job.
    ``laptop``  the default of ``sacfae-train``: the paper's algorithm at a scale a 2-core CPU
                trains in the ``medium`` forest: 32×24 depth, each pixel the nearest of 5×5 rays
                (its levers and their measured effects are in BENCHMARKS.md).
    ``laptop-card`` the ``laptop`` preset with the design card's schedule: a replay of about 50
                episodes (7,000 transitions: 50 × the ~140-step mean training episode of laptop
                runs) and 200 updates per finished episode, instead of 25,600 transitions (~180
                episodes) and 100 updates.
    ``quick``   an empty field, an 8 m goal the drone starts facing: the goal-seeking half of the
                task in minutes (32x24 depth, MLPs of 2 x 256, batch 32, 4 envs).
    ``smoke``   seconds: for tests of the plumbing, not for learning.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from typing import Any, Mapping

from .envs.config_tree import ConfigError, from_dict, keys, override, to_dict
from .envs.nav_config import NavConfig
from .modules.factories import ENCODERS

__all__ = ["ConfigError", "Config", "ModelConfig", "LossConfig", "OptimConfig", "ReplayConfig",
           "CollectConfig", "CurriculumConfig", "TrainConfig", "PRESETS", "make_config", "apply_overrides",
           "accepted_keys", "config_to_dict", "config_from_dict", "save_config", "load_config",
           "resolve_device", "LOSS_FUNCTIONS", "REPLAY_DTYPES"]

LOSS_FUNCTIONS = ("l2", "l1", "smooth_l1")
REPLAY_DTYPES = ("uint8", "float16", "float32")
AUTOCASTS = ("none", "bf16")


def _positive_ints(obj, *names):
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
            raise ConfigError(f"{type(obj).__name__}.{name}={value!r} must be an integer >= 1")


def _non_negative_ints(obj, *names):
    for name in names:
        value = getattr(obj, name)
        if not (isinstance(value, int) and not isinstance(value, bool) and value >= 0):
            raise ConfigError(f"{type(obj).__name__}.{name}={value!r} must be an integer >= 0")


def _choice(obj, name, choices):
    value = getattr(obj, name)
    if value not in choices:
        raise ConfigError(f"{type(obj).__name__}.{name}={value!r} is not accepted; accepted: {', '.join(choices)}")


@dataclass(frozen=True)
class ModelConfig:
    encoder: str = "fae"
    """Image encoder: ``fae`` (paper), ``rae`` (SAC-AE baseline), ``cnn`` or ``vit``
    (no decoder, critic-trained only)."""
    feature_dim: int = 384
    """Encoder feature dim (Table 1: 384)."""
    hidden: int = 1024
    """Units per hidden layer of the actor and critic MLPs (paper §3.3: 1024)."""
    mlp_depth: int = 4
    """Hidden layers of the actor and critic MLPs (paper §3.3: 4)."""
    measurement_dim: int = 128
    """Measurement-encoder features (Table 1: 128)."""
    normalize_state: bool = False
    """Scale the state entries by ``ForestNavEnv.state_scale`` (goal by the goal distance,
    velocity and acceleration by their limits) before the measurement encoders; the paper does
    not say how its measurements were scaled."""
    goal_direction: bool = False
    """With ``normalize_state``: give the measurement encoders the goal's unit direction and
    scaled distance instead of the scaled goal vector (``sacfae.modules.MeasurementEncoder``)."""
    critic_layer_norm: bool = False
    """A LayerNorm after each hidden layer of the twin Q MLPs, before the activation (not in the
    paper; a common steadier of off-policy critics). The measurement encoder and actor unchanged.
    Screened in the laptop preset on training seeds 5 and 7: medium no higher (BENCHMARKS.md)."""

    def __post_init__(self):
        _choice(self, "encoder", ENCODERS)
        _positive_ints(self, "feature_dim", "hidden", "mlp_depth", "measurement_dim")
        if self.goal_direction and not self.normalize_state:
            raise ConfigError("model.goal_direction=true needs model.normalize_state=true")


@dataclass(frozen=True)
class LossConfig:
    gamma: float = 0.95
    """Discount factor γ (Table 1). 0.98 in the laptop preset flew medium lower and slower than 0.95
    on three seeds (BENCHMARKS.md)."""
    loss_function: str = "l2"
    """Critic regression loss passed to ``SACLoss``: ``l2`` is SAC-AE's MSE on each Q head
    (TorchRL's default is smooth-L1)."""
    target_entropy: float | str = "auto"
    """SAC's target entropy; ``auto`` = −(action dims) = −4. −2 and −8 in the laptop preset, screened on
    training seeds 5 and 7, flew medium no higher than −4 (BENCHMARKS.md)."""
    alpha_init: float = 0.1
    """Initial temperature α of automatic entropy tuning: SAC-AE's ``init_temperature`` 0.1
    (the paper does not say; TorchRL's default 1.0 kept a quick run near-random for thousands
    of updates, measured)."""
    latent_lambda: float = 1e-6
    """SAC-AE latent L2 penalty λ_z on 0.5·‖z‖² (FAE/RAE only)."""
    decoder_weight_decay: float = 1e-7
    """SAC-AE decoder weight decay λ_θ, applied by the decoder's Adam group (FAE/RAE only)."""
    tau_encoder: float = 0.025
    """Soft-update rate of the target encoder (Table 1: critic encoder rate)."""
    tau_qvalue: float = 0.005
    """Soft-update rate of the target Q heads (Table 1: critic Q-function rate). SAC-AE's 0.01 with
    ``tau_encoder`` 0.05 in the laptop preset flew medium 0.59 against 0.64 on training seeds 4-8,
    not resolved, and slower (BENCHMARKS.md)."""
    target_update_interval: int = 2
    """Target networks are soft-updated every this many gradient updates (Table 1)."""

    def __post_init__(self):
        if not 0.0 < self.gamma < 1.0:
            raise ConfigError(f"loss.gamma={self.gamma!r} must lie in (0, 1)")
        _choice(self, "loss_function", LOSS_FUNCTIONS)
        if not (self.target_entropy == "auto" or isinstance(self.target_entropy, float)):
            raise ConfigError(f"loss.target_entropy={self.target_entropy!r}: accepted values are 'auto' or a number")
        if not (math.isfinite(self.alpha_init) and self.alpha_init > 0):
            raise ConfigError(f"loss.alpha_init={self.alpha_init!r} must be a finite number > 0")
        for name in ("latent_lambda", "decoder_weight_decay"):
            if not (math.isfinite(getattr(self, name)) and getattr(self, name) >= 0):
                raise ConfigError(f"loss.{name}={getattr(self, name)!r} must be a finite number >= 0")
        for name in ("tau_encoder", "tau_qvalue"):
            if not 0.0 < getattr(self, name) <= 1.0:
                raise ConfigError(f"loss.{name}={getattr(self, name)!r} must lie in (0, 1]")
        _positive_ints(self, "target_update_interval")


@dataclass(frozen=True)
class OptimConfig:
    lr: float = 3e-4
    """Adam learning rate for every network and for log α (Table 1), unless ``critic_lr``,
    ``actor_lr`` or ``alpha_lr`` names another for theirs."""
    lr_end: float | None = None
    """Learning rate at the last of ``train.episodes`` finished episodes, reached linearly from
    ``lr`` (:meth:`lr_at`); ``None`` keeps ``lr`` throughout (the paper's constant rate). 1e-3 to 1e-4
    in the laptop preset flew medium lower than the constant 1e-3 on three seeds (BENCHMARKS.md)."""
    critic_lr: float | None = None
    """Adam rate of the twin Q heads and of the image encoder, which the critic's loss trains
    (SAC-AE's critic optimizer holds both); ``None`` keeps ``lr``. Table 1 gives one rate."""
    actor_lr: float | None = None
    """Adam rate of the actor's parameters (the image encoder, which the critic's loss trains, takes
    ``critic_lr``); ``None`` keeps ``lr``. Table 1 gives one rate."""
    alpha_lr: float | None = None
    """Adam rate of log α (SAC-AE uses 1e-4 for it, 1e-3 for the networks); ``None`` keeps ``lr``."""
    batch_size: int = 256
    """Transitions per gradient update (Table 1)."""
    updates_per_episode: int = 200
    """Gradient updates per finished episode after each collection round (Algorithm 1)."""
    max_updates_per_round: int = 4000
    """Cap on the updates of one round (many envs can finish at once); 0 means no cap."""
    init_random_steps: int = 1000
    """Env steps (summed over envs) acting uniformly at random before the policy acts
    (SAC-AE's ``init_steps``; the paper does not say)."""
    min_replay: int = 256
    """No update before the replay holds this many transitions."""

    def __post_init__(self):
        if not (math.isfinite(self.lr) and self.lr > 0):
            raise ConfigError(f"optim.lr={self.lr!r} must be a finite number > 0")
        for name, what in (("lr_end", "a constant lr"), ("critic_lr", "optim.lr"), ("actor_lr", "optim.lr"),
                           ("alpha_lr", "optim.lr")):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))
                                      or not (math.isfinite(value) and value > 0)):
                raise ConfigError(f"optim.{name}={value!r} must be a finite number > 0, or null for {what}")
        _positive_ints(self, "batch_size")
        _non_negative_ints(self, "updates_per_episode", "max_updates_per_round", "init_random_steps",
                           "min_replay")

    def lr_at(self, episodes_done: int, episodes: int) -> float:
        """Adam's rate for the updates after ``episodes_done`` of ``episodes`` finished episodes:
        ``lr`` at the start, ``lr_end`` (if set) at ``episodes`` and after, linear between."""
        if self.lr_end is None:
            return self.lr
        progress = min(max(episodes_done / max(episodes, 1), 0.0), 1.0)
        return self.lr + (self.lr_end - self.lr) * progress

    def group_lrs(self, episodes_done: int = 0, episodes: int = 1) -> dict[str, float]:
        """Adam's rate of each parameter group (the names of ``SACFAELoss.parameter_groups``):
        ``critic_lr`` for the Q heads and the encoder, ``actor_lr`` for the actor, ``alpha_lr`` for
        log α, ``lr`` for the decoder and where those are ``None``; ``lr_end``'s schedule scales
        every group by ``lr_at / lr``."""
        scale = self.lr_at(episodes_done, episodes) / self.lr
        critic = self.lr if self.critic_lr is None else self.critic_lr
        actor = self.lr if self.actor_lr is None else self.actor_lr
        alpha = self.lr if self.alpha_lr is None else self.alpha_lr
        rates = {"encoder": critic, "critic": critic, "actor": actor, "decoder": self.lr, "alpha": alpha}
        return {name: rate * scale for name, rate in rates.items()}


COLLECT_BACKENDS = ("local", "ray")
"""``collect.backend`` choices."""


@dataclass(frozen=True)
class ReplayConfig:
    capacity: int = 25_600
    """Replay capacity in transitions (Table 1's 25,600: about 180 episodes of the ~140-step mean
    training episode of laptop runs; the text's "about 50" holds only for ~500-step episodes,
    docs/DESIGN.md §6). On the laptop preset 12,800 and 51,200 both flew lower (BENCHMARKS.md)."""
    depth_dtype: str = "uint8"
    """Storage dtype of the depth stacks: ``uint8`` (error ≤ 0.5/255 of 15 m), ``float16``
    or ``float32``."""
    shift: int = 0
    """Pixels of DrQ's random-shift augmentation of every sampled depth stack (replicate pad,
    random crop; ``sacfae.replay.RandomShift``); not in the paper; 0 = none. 1 and 2 in the laptop
    preset, screened on training seeds 5 and 7, flew medium no higher (BENCHMARKS.md)."""

    def __post_init__(self):
        _positive_ints(self, "capacity")
        _non_negative_ints(self, "shift")
        _choice(self, "depth_dtype", REPLAY_DTYPES)


@dataclass(frozen=True)
class CollectConfig:
    num_envs: int = 16
    """Parallel environments stepped as one batch; updates scale with finished episodes."""
    episodes_per_round: int = 1
    """A collection round ends once this many episodes have finished (Algorithm 1 trains after
    each episode)."""
    max_steps_per_round: int = 400
    """A round also ends after this many batched steps, whatever finished."""
    backend: str = "local"
    """``local``: one process steps the envs (``sacfae.collect``); ``ray``: ``workers`` Ray
    actors, each with its own batch of ``num_envs`` envs, through TorchRL's ``RayCollector``
    (``sacfae.collect_ray``; needs ``pip install ray``)."""
    workers: int = 2
    """Ray backend: remote collector workers (1 CPU each, plus a GPU with ``worker_device=cuda``)."""
    steps_per_batch: int = 16
    """Ray backend: batched env steps each worker returns per batch (the unit a round counts in)."""
    worker_device: str = "cpu"
    """Ray backend: where each worker's envs and policy copy run (``cpu`` or ``cuda``: one GPU each)."""
    ray_address: str | None = None
    """Ray backend: the cluster to join (``ray.init(address=...)``); ``None`` starts Ray locally."""

    def __post_init__(self):
        _positive_ints(self, "num_envs", "episodes_per_round", "max_steps_per_round", "workers", "steps_per_batch")
        _choice(self, "backend", COLLECT_BACKENDS)
        if self.worker_device != "cpu" and not self.worker_device.startswith("cuda"):
            raise ConfigError(f"collect.worker_device={self.worker_device!r}; accepted: cpu, cuda")


@dataclass(frozen=True)
class CurriculumConfig:
    start_fraction: float = 1.0
    """Share of each training forest's obstacles kept at the first episode (1: no curriculum);
    ``ForestNavEnv.set_obstacle_fraction``. Evaluation always flies full forests."""
    start_goal_radius: float = 0.0
    """Goal distance (m) of the first training episodes, growing linearly to ``env.task.goal_radius``
    over ``episodes`` (0: no goal-distance curriculum); ``ForestNavEnv.set_goal_radius``."""
    episodes: int = 0
    """Finished episodes over which the curriculum reaches the full task."""

    def __post_init__(self):
        if not 0.0 <= self.start_fraction <= 1.0:
            raise ConfigError(f"curriculum.start_fraction={self.start_fraction!r} must lie in [0, 1]")
        if not (math.isfinite(self.start_goal_radius) and self.start_goal_radius >= 0):
            raise ConfigError(f"curriculum.start_goal_radius={self.start_goal_radius!r} must be a finite number >= 0")
        _non_negative_ints(self, "episodes")

    @property
    def thins_forests(self) -> bool:
        return self.start_fraction < 1.0 and self.episodes > 0

    @property
    def shortens_goals(self) -> bool:
        return self.start_goal_radius > 0 and self.episodes > 0

    @property
    def active(self) -> bool:
        return self.thins_forests or self.shortens_goals

    def _progress(self, episodes_done: int) -> float:
        return min(1.0, episodes_done / self.episodes) if self.episodes > 0 else 1.0

    def goal_radius(self, episodes_done: int, final: float) -> float:
        """The training goals' distance after ``episodes_done`` finished episodes."""
        if not self.shortens_goals:
            return final
        return self.start_goal_radius + (final - self.start_goal_radius) * self._progress(episodes_done)

    def fraction(self, episodes_done: int) -> float:
        """The share of obstacles kept after ``episodes_done`` finished episodes."""
        if not self.thins_forests:
            return 1.0
        return self.start_fraction + (1.0 - self.start_fraction) * self._progress(episodes_done)


@dataclass(frozen=True)
class TrainConfig:
    episodes: int = 1200
    """Training stops after this many finished episodes (the paper trains 1200)."""
    eval_every: int = 100
    """Run a greedy evaluation every this many finished episodes (0: only at the end)."""
    eval_after: int = 0
    """No periodic evaluation before this many finished episodes (the one at the end always
    runs). Training is the same either way: evaluations fly their own envs and seeds."""
    eval_episodes: int = 10
    """Episodes per periodic greedy evaluation, 0 for none; the policy of the best one is kept
    (``best_policy.pt``)."""
    revalidate_top: int = 0
    """At the end of training, fly the policies of the best this-many periodic evaluations again on
    ``revalidate_episodes`` fresh episodes (other seeds than the periodic ones) and keep the one
    with the best success rate over all the episodes it flew (0: keep the best periodic one). The
    best of a dozen noisy evaluations is biased upward: over 20 laptop runs the kept policy flew
    medium 0.067 below its kept evaluation (BENCHMARKS.md). With 3 and 128 (and 32-episode
    periodic evaluations) on laptop seeds 4-6 it kept the default's policy on two seeds and
    flew level on average (medium -0.01), so the laptop preset leaves it off."""
    revalidate_episodes: int = 0
    """Fresh episodes each re-validated policy flies (``revalidate_top``); 0 with it 0."""
    policy_average: float = 0.0
    """0: the periodic evaluations fly (and keep) the live policy. Else the decay per update of an
    exponential moving average of the acting networks (encoder and actor weights and BatchNorm
    statistics, e.g. 0.9995: a horizon of ~2,000 updates, 20 laptop episodes): the evaluations
    fly and keep the averaged policy, while collection and the updates use the live one (training
    is the same either way). On laptop seeds 4-6 at 0.9995 its evaluations were higher than the
    live policy's on average but their best level, and the kept averages flew medium 0.60
    against 0.66 (not resolved), so the laptop preset leaves it off (BENCHMARKS.md)."""
    final_episodes: int = 0
    """Seeded episodes of the closing comparison (``sacfae.evaluation``: the kept policy beside
    the blind goal-seeking controller on the same forests, never trained on), 0 for none."""
    checkpoint_every: int = 50
    """Write a checkpoint every this many finished episodes (and always at the end)."""
    log_every: int = 1
    """Write one log row every this many collection rounds (values are synced only then)."""
    tensorboard: bool = False
    """Also write TensorBoard event files (the CSV is always written)."""
    progress: bool = True
    """Show a tqdm progress bar."""
    compile: bool = False
    """``torch.compile`` the loss computation (see ``recipes/bench_update.py``)."""
    cudagraphs: bool = False
    """Replay each update (forward, backward, Adam step) as one CUDA graph (CUDA only)."""
    autocast: str = "none"
    """``none`` (fp32) or ``bf16``: autocast around the loss computation."""
    threads: int = 0
    """CPU threads of torch's intra-op pool (``torch.set_num_threads``); 0 keeps torch's default
    (one per core). The float results of a CPU run depend on it (reductions split by thread)."""

    def __post_init__(self):
        _positive_ints(self, "episodes", "log_every")
        _non_negative_ints(self, "eval_every", "eval_after", "eval_episodes", "final_episodes", "checkpoint_every", "threads")
        _non_negative_ints(self, "revalidate_top", "revalidate_episodes")
        _choice(self, "autocast", AUTOCASTS)
        if (self.revalidate_top > 0) != (self.revalidate_episodes > 0):
            raise ConfigError(f"TrainConfig.revalidate_top={self.revalidate_top} and revalidate_episodes="
                              f"{self.revalidate_episodes} must both be 0 (off) or both >= 1")
        if not (isinstance(self.policy_average, (int, float)) and not isinstance(self.policy_average, bool)
                and 0.0 <= self.policy_average < 1.0):
            raise ConfigError(f"TrainConfig.policy_average={self.policy_average!r} must lie in [0, 1) "
                              "(0: off; else the moving average's decay per update)")
        if self.revalidate_top and not self.eval_episodes:
            raise ConfigError(f"TrainConfig.revalidate_top={self.revalidate_top} re-flies the periodic "
                              "evaluations' policies: it needs eval_episodes >= 1")


@dataclass(frozen=True)
class Config:
    preset: str = "paper"
    """Name of the preset these values started from (informational)."""
    seed: int = 0
    """Seeds torch once at the start of a run and the envs' own generators."""
    device: str = "auto"
    """Torch device for envs, networks and replay; ``auto`` = ``cuda`` if available else ``cpu``."""
    env: NavConfig = field(default_factory=NavConfig)
    """The environment: task, camera, dynamics, reward, forest (``sacfae.envs.nav_config``)."""
    model: ModelConfig = field(default_factory=ModelConfig)
    """Encoder and head sizes."""
    loss: LossConfig = field(default_factory=LossConfig)
    """SAC and reconstruction settings."""
    optim: OptimConfig = field(default_factory=OptimConfig)
    """Adam, batch and update schedule."""
    replay: ReplayConfig = field(default_factory=ReplayConfig)
    """Replay capacity and storage."""
    collect: CollectConfig = field(default_factory=CollectConfig)
    """Parallel envs and collection rounds."""
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    """Thinner forests and nearer goals early in training."""
    train: TrainConfig = field(default_factory=TrainConfig)
    """Budget, evaluation, logging, checkpoints and speed switches."""

    def __post_init__(self):
        if not (isinstance(self.seed, int) and not isinstance(self.seed, bool) and self.seed >= 0):
            raise ConfigError(f"seed={self.seed!r} must be an integer >= 0")
        device = self.device.split(":")
        if not (self.device == "auto" or (device[0] in ("cpu", "cuda") and
                                          (len(device) == 1 or (device[0] == "cuda" and device[1].isdigit())))):
            raise ConfigError(f"device={self.device!r} is not accepted; accepted: auto, cpu, cuda, cuda:<index>")
        if self.replay.capacity < self.optim.batch_size:
            raise ConfigError(f"replay.capacity={self.replay.capacity} is smaller than "
                              f"optim.batch_size={self.optim.batch_size}")
        cam = self.env.camera
        if self.replay.shift > min(cam.width, cam.height) // 2:
            raise ConfigError(f"replay.shift={self.replay.shift} is more than half of the "
                              f"{cam.width}x{cam.height} image (env.camera.width x height)")
        if self.curriculum.thins_forests and not self.env.task.regenerate_forest_on_reset:
            raise ConfigError("a curriculum (curriculum.start_fraction < 1) needs "
                              "env.task.regenerate_forest_on_reset=true: forests are otherwise drawn once")
        if self.curriculum.start_goal_radius > self.env.task.goal_radius:
            raise ConfigError(f"curriculum.start_goal_radius={self.curriculum.start_goal_radius!r} is beyond the "
                              f"task's env.task.goal_radius={self.env.task.goal_radius!r}")


_SMALL_IMAGE = {"env.camera.width": 32, "env.camera.height": 24}

_LAPTOP_CURRICULUM_EPISODES = 250
"""Finished episodes over which the laptop preset's curriculum reaches full forests and goals."""

_LAPTOP: dict[str, Any] = {
    # The paper's algorithm (SAC_FAE, actor cut from the encoder, reconstruction loss, replay of
    # 25,600 transitions, updates per finished episode) at a scale 2 CPU cores train in the
    # medium forest; BENCHMARKS.md gives each lever's measured effect.
    "env.forest.density": "medium",
    "env.camera.width": 32,
    "env.camera.height": 24,
    # 5×5 rays per pixel, each pixel the nearest (the paper's 160×120 ray grid pooled to 32×24):
    # one ray per pixel misses thin trunks and branches between its rays. On training seeds 0–3
    # it lifted medium SR from 0.40 to 0.57 and complex from 0.23 to 0.37 (BENCHMARKS.md).
    "env.camera.supersample": 5,
    "env.task.regenerate_forest_on_reset": True,
    "env.task.initial_yaw": "goal",
    "collect.num_envs": 8,
    # One episode per round (updates after each) flew medium lower on training seeds 5 and 7
    # (BENCHMARKS.md).
    "collect.episodes_per_round": 4,
    # An image feature of 64 (Table 1: 384): 128 flew medium 0.64 against 0.66 on training seeds
    # 4-6, level; MLPs of 2x512 flew lower than 2x256 (BENCHMARKS.md).
    "model.feature_dim": 64,
    "model.hidden": 256,
    "model.mlp_depth": 2,
    "model.measurement_dim": 64,
    "model.normalize_state": True,
    "model.goal_direction": True,
    # Batch 32 at 100 updates per finished episode: at about the same update time, batch 64 at 64
    # and batch 16 at 134 each flew medium 0.54 against 0.66 on training seeds 4-6 (BENCHMARKS.md).
    "optim.batch_size": 32,
    # Adam at 1e-3 (every network and log α) rather than Table 1's 3e-4, which is tuned for batch
    # 256 and 1,200 episodes: over training seeds 0-2 and 4-8 the kept policies flew medium at
    # 0.57-0.70 against 0.46-0.69 at 3e-4, learning earlier, at no update cost. 2e-3 split
    # training seeds 4-8: three flew medium 0.68-0.74, two failed at 0.34-0.36; 1.5e-3 flew medium
    # 0.48 against 0.64 on the same seeds; 2e-3 for the critic alone flew seeds 5 and 7 lower
    # than 1e-3 on every scene; 1e-4 for log α alone (SAC-AE's) learned later and flew medium
    # 0.51 against 0.64 on seeds 4-8 (BENCHMARKS.md).
    "optim.lr": 1e-3,
    "optim.updates_per_episode": 100,
    "optim.max_updates_per_round": 800,
    # 8,000 random steps flew medium lower than 2,000 on training seeds 5 and 7 (BENCHMARKS.md).
    "optim.init_random_steps": 2000,
    "curriculum.start_fraction": 0.0,
    "curriculum.start_goal_radius": 6.0,
    "curriculum.episodes": _LAPTOP_CURRICULUM_EPISODES,
    "train.episodes": 800,
    "train.eval_every": 50,
    # No validation while the curriculum still thins the forests: in all 18 laptop run logs
    # kept (16 trainings, 2 resumed to 1,600 episodes) the kept policy came from a validation
    # after episode 400 and the earlier ones scored <= 0.30; skipping them saves ~2 min of a run
    # and changes no training bit (BENCHMARKS.md).
    "train.eval_after": _LAPTOP_CURRICULUM_EPISODES,
    # 64 validation episodes per evaluation: with 16, the kept policy was chosen on noise
    # (seed 1: 0.62 on 16 episodes, 0.35 on the 100 held-out ones; BENCHMARKS.md).
    "train.eval_episodes": 64,
    "train.final_episodes": 100,
    "train.checkpoint_every": 50,
    "train.threads": 1,
}

PRESETS: dict[str, dict[str, Any]] = {
    "paper": {},
    "laptop": _LAPTOP,
    # The user's design card: "a replay buffer sized to about 50 episodes is sampled 200 updates per
    # episode". 50 episodes become a capacity through the mean training episode of laptop runs once
    # the curriculum is done (progress.csv's train/length: 126 and 149 steps in the laptop grid's
    # SAC_FAE and SAC_CNN seed-0 runs, results/table2_laptop/*_seed0/progress.csv): 50 × 140 = 7,000.
    "laptop-card": {
        **_LAPTOP,
        "replay.capacity": 7_000,
        "optim.updates_per_episode": 200,
        "optim.max_updates_per_round": 1_600,
    },
    "quick": {
        **_SMALL_IMAGE,
        "env.forest.density": "empty",
        "env.task.max_steps": 200,
        "env.task.goal_radius": 8.0,
        "env.task.initial_yaw": "goal",
        "collect.num_envs": 4,
        "model.feature_dim": 64,
        "model.hidden": 256,
        "model.mlp_depth": 2,
        "optim.batch_size": 32,
        "optim.updates_per_episode": 100,
        "optim.max_updates_per_round": 400,
        "optim.init_random_steps": 400,
        "replay.capacity": 8_192,
        "collect.episodes_per_round": 2,
        "collect.max_steps_per_round": 200,
        "train.episodes": 100,
        "train.eval_every": 25,
        "train.eval_episodes": 8,
        "train.checkpoint_every": 20,
    },
    "smoke": {
        **_SMALL_IMAGE,
        "env.forest.density": "empty",
        "env.task.max_steps": 12,
        "model.feature_dim": 16,
        "model.hidden": 32,
        "model.mlp_depth": 1,
        "model.measurement_dim": 16,
        "collect.num_envs": 2,
        "optim.batch_size": 8,
        "optim.updates_per_episode": 2,
        "optim.max_updates_per_round": 4,
        "optim.init_random_steps": 8,
        "optim.min_replay": 8,
        "replay.capacity": 128,
        "collect.max_steps_per_round": 12,
        "train.episodes": 4,
        "train.eval_every": 2,
        "train.eval_episodes": 2,
        "train.checkpoint_every": 2,
        "train.progress": False,
    },
}


def accepted_keys() -> list[str]:
    """Every dotted key an override may name."""
    return keys(Config)


def apply_overrides(cfg: Config, overrides: Mapping[str, Any]) -> Config:
    """A copy of ``cfg`` with dotted (``"collect.num_envs"``) or nested overrides applied."""
    return override(cfg, overrides)


def make_config(preset: str = "paper", overrides: Mapping[str, Any] | None = None) -> Config:
    """The config of a named preset, then ``overrides`` (dotted or nested keys)."""
    if preset not in PRESETS:
        raise ConfigError(f"unknown preset {preset!r}; accepted: {', '.join(PRESETS)}")
    cfg = override(Config(preset=preset), PRESETS[preset])
    return override(cfg, overrides or {})


def config_to_dict(cfg: Config) -> dict[str, Any]:
    return to_dict(cfg)


def config_from_dict(data: Mapping[str, Any]) -> Config:
    """Rebuild a config from :func:`config_to_dict` output; unknown keys are rejected."""
    return from_dict(Config, data)


def save_config(cfg: Config, path: str | os.PathLike) -> None:
    """Write the resolved config as JSON (atomically: temp file, then rename)."""
    tmp = f"{path}.tmp"
    with open(tmp, "w") as f:
        json.dump(config_to_dict(cfg), f, indent=2, sort_keys=True)
    os.replace(tmp, path)


def load_config(path: str | os.PathLike) -> Config:
    with open(path) as f:
        return config_from_dict(json.load(f))


def resolve_device(cfg: Config):
    """The torch device a config names (``auto`` → CUDA when available)."""
    import torch

    if cfg.device == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(cfg.device)
