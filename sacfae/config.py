"""One typed training config (STYLE #8): nested dataclasses, a docstring per field, defaults in
exactly one place (the field defaults below are the paper's values, Table 1 / SPEC §6), presets
by name that override a few fields, unknown keys and bad values rejected with the accepted ones.

    cfg = make_config("quick", {"env.density": "simple", "train.episodes": 50})
    save_config(cfg, "runs/x/config.json"); cfg2 = load_config("runs/x/config.json")

Presets:
    ``paper``  Table 1 as written: 1200 episodes, 200 updates per finished episode, batch 256,
               replay 25,600, 16 parallel envs on the ``medium`` forest.
    ``quick``  learns something visible on a 2-core CPU in about 10 minutes: an empty field
               (density ``empty``: no obstacles, so only the goal-seeking half of the task).
               The paper's networks cost ~1.5 s per batch-16 update on such a CPU (measured), so
               this preset shrinks what it must: a 32x24 depth image (same 120° FOV; the empty
               field shows only ground), MLPs of 2 x 256, 64 latent features, batch 32, 4 envs,
               a goal 8 m away that the drone starts facing (``initial_yaw="goal"``),
               200-step episodes, 100 updates per finished episode, 100 episodes and a smaller
               replay. The algorithm is the paper's. (Measured: with a 10 m goal at a random
               bearing and 4,800 updates it had not learned yet.)
    ``smoke``  seconds: for tests of the plumbing, not for learning (tiny budget, 32x24 depth,
               tiny networks, small replay).
"""

from __future__ import annotations

import dataclasses
import json
import os
from dataclasses import dataclass, field, fields
from typing import Any, Mapping

ENCODERS = ("fae", "rae", "cnn", "vit")
DENSITIES = ("empty", "simple", "medium", "complex")
LOSS_FUNCTIONS = ("l2", "l1", "smooth_l1")
REPLAY_DTYPES = ("uint8", "float16", "float32")


class ConfigError(ValueError):
    """A config key or value that is not accepted; the message names the accepted ones."""


@dataclass
class EnvConfig:
    density: str = "medium"
    """Forest density (SPEC §4): ``simple`` / ``medium`` / ``complex`` = 0.1 / 0.5 / 0.9
    obstacles per 10 m²; ``empty`` is a field with no obstacles (``quick`` preset)."""
    num_envs: int = 16
    """Parallel environments stepped as one batch; updates scale with finished episodes."""
    max_steps: int = 400
    """Episode time limit t_max in control steps (Table 1: max time steps 400)."""
    options: dict = field(default_factory=dict)
    """Extra keyword arguments for ``ForestNavEnv`` (its ``NavConfig`` fields, e.g.
    ``{"noise_std": 0.0}``); validated by the environment itself."""


@dataclass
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


@dataclass
class LossConfig:
    gamma: float = 0.95
    """Discount factor γ (Table 1)."""
    loss_function: str = "l2"
    """Critic regression loss passed to ``SACLoss``: ``l2`` is SAC-AE's MSE on each Q head
    (TorchRL's default is smooth-L1)."""
    target_entropy: Any = "auto"
    """SAC's target entropy; ``auto`` = −(action dims) = −4."""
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
    """Soft-update rate of the target Q heads (Table 1: critic Q-function rate)."""
    target_update_interval: int = 2
    """Target networks are soft-updated every this many gradient updates (Table 1)."""


@dataclass
class OptimConfig:
    lr: float = 3e-4
    """Adam learning rate for every network and for log α (Table 1)."""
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


@dataclass
class ReplayConfig:
    capacity: int = 25_600
    """Replay capacity in transitions (Table 1: ≈ 50 episodes)."""
    depth_dtype: str = "uint8"
    """Storage dtype of the depth stacks: ``uint8`` (error ≤ 0.5/255 of 15 m), ``float16``
    or ``float32``."""


@dataclass
class CollectConfig:
    episodes_per_round: int = 1
    """A collection round ends once this many episodes have finished (Algorithm 1 trains after
    each episode)."""
    max_steps_per_round: int = 400
    """A round also ends after this many batched steps, whatever finished."""


@dataclass
class CurriculumConfig:
    start_fraction: float = 1.0
    """Share of each training forest's obstacles kept at the first episode (1: no curriculum);
    ``ForestNavEnv.set_obstacle_fraction``. Evaluation always flies full forests."""
    episodes: int = 0
    """Finished episodes over which the share grows linearly from ``start_fraction`` to 1."""

    def fraction(self, episodes_done: int) -> float:
        """The share of obstacles kept after ``episodes_done`` finished episodes."""
        if self.episodes <= 0 or self.start_fraction >= 1.0:
            return 1.0
        progress = min(1.0, episodes_done / self.episodes)
        return self.start_fraction + (1.0 - self.start_fraction) * progress


@dataclass
class TrainConfig:
    episodes: int = 1200
    """Training stops after this many finished episodes (the paper trains 1200)."""
    eval_every: int = 100
    """Run a greedy evaluation every this many finished episodes (0: only at the end)."""
    eval_episodes: int = 10
    """Episodes per periodic greedy evaluation, 0 for none (the seeded Table 2 evaluation is
    ``sacfae-evaluate``)."""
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


@dataclass
class Config:
    preset: str = "paper"
    """Name of the preset these values started from (informational)."""
    seed: int = 0
    """Seeds torch once in the recipe and the env's own generator."""
    device: str = "auto"
    """Torch device for envs, networks and replay; ``auto`` = ``cuda`` if available else ``cpu``."""
    env: EnvConfig = field(default_factory=EnvConfig)
    model: ModelConfig = field(default_factory=ModelConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    optim: OptimConfig = field(default_factory=OptimConfig)
    replay: ReplayConfig = field(default_factory=ReplayConfig)
    collect: CollectConfig = field(default_factory=CollectConfig)
    curriculum: CurriculumConfig = field(default_factory=CurriculumConfig)
    train: TrainConfig = field(default_factory=TrainConfig)


PRESETS: dict[str, dict[str, Any]] = {
    "paper": {},
    "quick": {
        "env.density": "empty",
        "env.max_steps": 200,
        "env.options": {"width": 32, "height": 24, "goal_radius": 8.0, "initial_yaw": "goal"},
        "env.num_envs": 4,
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
    "laptop": {
        "env.density": "medium",
        "env.num_envs": 8,
        "env.options": {"width": 64, "height": 48, "regenerate_forest_on_reset": True},
        "model.feature_dim": 64,
        "model.hidden": 256,
        "model.mlp_depth": 2,
        "model.measurement_dim": 64,
        "optim.batch_size": 128,
        "optim.updates_per_episode": 100,
        "optim.max_updates_per_round": 800,
        "optim.init_random_steps": 2000,
        "collect.episodes_per_round": 4,
        "collect.max_steps_per_round": 400,
        "train.episodes": 800,
        "train.eval_every": 50,
        "train.eval_episodes": 16,
        "train.checkpoint_every": 50,
    },
    "smoke": {
        "env.density": "empty",
        "env.options": {"width": 32, "height": 24},
        "model.feature_dim": 16,
        "model.hidden": 32,
        "model.mlp_depth": 1,
        "model.measurement_dim": 16,
        "env.num_envs": 2,
        "env.max_steps": 12,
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

_CHOICES = {
    "model.encoder": ENCODERS,
    "env.density": DENSITIES,
    "loss.loss_function": LOSS_FUNCTIONS,
    "replay.depth_dtype": REPLAY_DTYPES,
    "train.autocast": ("none", "bf16"),
}


def _flat_fields(obj, prefix: str = "") -> dict[str, dataclasses.Field]:
    out = {}
    for f in fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            out.update(_flat_fields(value, f"{prefix}{f.name}."))
        else:
            out[f"{prefix}{f.name}"] = f
    return out


def accepted_keys() -> list[str]:
    """Every dotted key a config override may name."""
    return sorted(_flat_fields(Config()))


def _flatten(overrides: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    flat = {}
    for key, value in overrides.items():
        full = f"{prefix}{key}"
        if isinstance(value, Mapping) and full != "env.options":
            flat.update(_flatten(value, f"{full}."))
        else:
            flat[full] = value
    return flat


def _coerce(key: str, value: Any, default: Any) -> Any:
    if key == "loss.target_entropy":
        if value == "auto" or (isinstance(value, (int, float)) and not isinstance(value, bool)):
            return value if value == "auto" else float(value)
        raise ConfigError(f"{key}={value!r}: accepted values are 'auto' or a number")
    kind = type(default)
    if kind is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "false", "1", "0"):
            return value.lower() in ("true", "1")
    elif kind is int and isinstance(value, (int, str)) and not isinstance(value, bool):
        try:
            return int(value)
        except ValueError:
            pass
    elif kind is float and isinstance(value, (int, float, str)) and not isinstance(value, bool):
        try:
            return float(value)
        except ValueError:
            pass
    elif kind is str and isinstance(value, str):
        return value
    elif kind is dict and isinstance(value, Mapping):
        return dict(value)
    raise ConfigError(f"{key}={value!r}: expected a {kind.__name__}")


def _validate(cfg: Config) -> None:
    for key, choices in _CHOICES.items():
        section, name = key.split(".")
        value = getattr(getattr(cfg, section), name)
        if value not in choices:
            raise ConfigError(f"{key}={value!r} is not accepted; accepted: {', '.join(choices)}")
    if not (cfg.device == "auto" or cfg.device.split(":")[0] in ("cpu", "cuda", "mps")):
        raise ConfigError(f"device={cfg.device!r} is not accepted; accepted: auto, cpu, cuda[:i]")
    positive = ["env.num_envs", "env.max_steps", "model.hidden", "model.mlp_depth",
                "model.measurement_dim", "optim.batch_size", "replay.capacity",
                "collect.episodes_per_round", "collect.max_steps_per_round", "train.episodes",
                "loss.target_update_interval", "train.log_every", "model.feature_dim"]
    flat = {k: getattr(getattr(cfg, k.split(".")[0]), k.split(".")[1]) for k in positive}
    for key, value in flat.items():
        if value <= 0:
            raise ConfigError(f"{key}={value!r} must be > 0")
    if not 0.0 <= cfg.curriculum.start_fraction <= 1.0:
        raise ConfigError(f"curriculum.start_fraction={cfg.curriculum.start_fraction!r} must be in [0, 1]")
    if cfg.curriculum.episodes < 0:
        raise ConfigError(f"curriculum.episodes={cfg.curriculum.episodes!r} must be >= 0")
    if cfg.curriculum.start_fraction < 1.0 and cfg.curriculum.episodes > 0 and \
            not cfg.env.options.get("regenerate_forest_on_reset", False):
        raise ConfigError("a curriculum (curriculum.start_fraction < 1) needs env.options "
                          "regenerate_forest_on_reset=true: forests are otherwise drawn once")
    if cfg.train.threads < 0:
        raise ConfigError(f"train.threads={cfg.train.threads!r} must be >= 0 (0: torch's default)")
    for key in ("loss.tau_encoder", "loss.tau_qvalue"):
        value = getattr(cfg.loss, key.split(".")[1])
        if not 0.0 < value <= 1.0:
            raise ConfigError(f"{key}={value!r} must be in (0, 1]")
    if cfg.replay.capacity < cfg.optim.batch_size:
        raise ConfigError(f"replay.capacity={cfg.replay.capacity} is smaller than "
                          f"optim.batch_size={cfg.optim.batch_size}")


def apply_overrides(cfg: Config, overrides: Mapping[str, Any]) -> Config:
    """Return a copy of ``cfg`` with dotted (``"env.num_envs"``) or nested overrides applied."""
    cfg = dataclasses.replace(cfg, **{f.name: dataclasses.replace(getattr(cfg, f.name))
                                      for f in fields(cfg)
                                      if dataclasses.is_dataclass(getattr(cfg, f.name))})
    known = _flat_fields(cfg)
    for key, value in _flatten(overrides).items():
        if key not in known:
            raise ConfigError(f"unknown config key {key!r}; accepted keys: "
                              f"{', '.join(accepted_keys())}")
        *path, name = key.split(".")
        target = cfg
        for part in path:
            target = getattr(target, part)
        setattr(target, name, _coerce(key, value, getattr(target, name)))
    _validate(cfg)
    return cfg


def make_config(preset: str = "paper", overrides: Mapping[str, Any] | None = None) -> Config:
    """Build the config of a named preset, then apply ``overrides`` (dotted or nested keys)."""
    if preset not in PRESETS:
        raise ConfigError(f"unknown preset {preset!r}; accepted: {', '.join(PRESETS)}")
    cfg = apply_overrides(Config(preset=preset), PRESETS[preset])
    return apply_overrides(cfg, overrides or {})


def config_to_dict(cfg: Config) -> dict[str, Any]:
    return dataclasses.asdict(cfg)


def config_from_dict(data: Mapping[str, Any]) -> Config:
    """Rebuild a config from :func:`config_to_dict` output; unknown keys are rejected."""
    return apply_overrides(Config(), data)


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
