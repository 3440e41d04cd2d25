"""Seeded evaluation of any policy over the paper's three scenes (paper §4.3-4.4, Table 2).

:func:`evaluate` flies exactly ``episodes`` episodes per scene and returns an
:class:`EvaluationResult` (per-episode records, trajectories, :class:`~sacfae.metrics.SceneMetrics`).
:meth:`EvaluationResult.write` saves a per-episode CSV, the Table 2 markdown, top-down trajectory
plots and depth-stream GIFs; :func:`main` is the ``sacfae-evaluate`` command line.

Same episodes for every method. Episodes are flown in *waves* of ``num_envs`` parallel envs.
Before wave ``w`` of scene ``s`` the env is re-seeded with ``wave_seed(seed, s, w)`` (a NumPy
``SeedSequence`` hash of the three, independent of which other scenes are evaluated) and every
env is reset, so the wave's forests (drawn anew on each reset: ``regenerate_forest_on_reset``),
goals and sensor noise depend on ``(seed, scene, wave, num_envs, env_config)`` only. Envs that
finish early idle until the wave ends (no partial resets: those would draw the next forest at a
time that depends on the policy). Episode ``i`` is slot ``i % num_envs`` of wave
``i // num_envs``; slots past ``episodes`` in the last wave are not counted. Hence two policies
evaluated with the same ``seed``, ``num_envs``, ``device`` and ``env_config`` see identical
forests and goals (a test checks it). Keep ``num_envs`` (default 10) equal across methods.
Forests are drawn on the CPU and match across devices; goals and sensor noise come from the
env's generator on its device, so compare methods evaluated on the same device.

Learned policies act deterministically (``ExplorationType.DETERMINISTIC``: the tanh of the
mean), in ``eval()`` mode, without gradients.
"""

from __future__ import annotations

import dataclasses
import time
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp
from tqdm.auto import tqdm

from .metrics import SceneMetrics, compute_metrics
from .policies import as_policy
from .tables import PAPER_TABLE2, SCENES, format_table, format_table2

__all__ = [
    "EvaluationError",
    "Episode",
    "EvaluationResult",
    "EPISODE_KEYS",
    "evaluate",
    "wave_seed",
    "env_policy",
    "make_env",
    "main",
    "format_table2",
    "PAPER_TABLE2",
]

EPISODE_KEYS = ("success", "crash", "timeout", "start_goal_distance", "path_length",
                "flight_time", "mean_speed", "max_speed", "return", "length")
"""The env's per-episode statistics, read from ``("episode", key)`` where done."""

DEFAULT_NUM_ENVS = 10
DEFAULT_ENV_CONFIG = {"regenerate_forest_on_reset": True}
"""Evaluation draws a new forest per episode; pass ``env_config`` to override."""


class EvaluationError(ValueError):
    """Bad evaluation input: unknown scene, bad counts, unusable policy or output folder."""


def wave_seed(seed: int, scene: str, wave: int) -> int:
    """The env seed of wave ``wave`` of ``scene``: a 32-bit hash of ``(seed, scene, wave)``.

    32 bits because torch's CPU generator keeps only the low 32 bits of a seed (seeds differing
    above them would give the same forests).
    """
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
        raise EvaluationError(f"seed must be an integer >= 0, got {seed!r}")
    entropy = [int(seed), zlib.crc32(scene.encode()), int(wave)]
    return int(np.random.SeedSequence(entropy).generate_state(1, dtype=np.uint32)[0])


@dataclass
class Episode:
    """One finished episode: its identity, the env's statistics and what was recorded."""

    scene: str
    index: int
    """Episode number within the scene, 0 .. episodes - 1."""
    wave: int
    slot: int
    env_seed: int
    stats: dict[str, float]
    """``EPISODE_KEYS`` -> value, as reported by the env at the episode's end."""
    trajectory: np.ndarray
    """World positions ``(T + 1, 3)``, the start included."""
    goal: np.ndarray
    """World goal position ``(3,)``."""
    forest: dict[str, np.ndarray] | None = None
    """This env's ``geom_type/geom_pos/geom_rot/geom_size`` (and triangles), if recorded."""
    depth: np.ndarray | None = None
    """Newest depth frame per control step ``(T, H, W)`` uint8 (0 = near, 255 = far), if recorded."""

    @property
    def outcome(self) -> str:
        for name in ("success", "crash", "timeout"):
            if self.stats[name] >= 0.5:
                return name
        return "unknown"

    def row(self) -> dict[str, Any]:
        """The episode's CSV row."""
        head = {"scene": self.scene, "episode": self.index, "wave": self.wave, "slot": self.slot,
                "env_seed": self.env_seed, "outcome": self.outcome}
        return {**head, **{k: self.stats[k] for k in EPISODE_KEYS}}


@dataclass
class EvaluationResult:
    """What :func:`evaluate` returns; ``write(folder)`` saves every output."""

    policy: str
    seed: int
    num_envs: int
    episodes: dict[str, list[Episode]]
    metrics: dict[str, SceneMetrics]
    config: dict[str, Any] = field(default_factory=dict)

    @property
    def scenes(self) -> tuple[str, ...]:
        return tuple(self.episodes)

    def table(self) -> str:
        """Markdown: our Table 2 row with TR and the 95% intervals."""
        return format_table(self, self.policy)

    def table2(self, reference=PAPER_TABLE2) -> str:
        """Markdown: the paper's Table 2 with our row appended."""
        return format_table2(self, reference)

    def rows(self) -> list[dict[str, Any]]:
        return [ep.row() for scene in self.episodes for ep in self.episodes[scene]]

    def write(self, output: str | Path, videos: int = 0, plots: int = 6) -> dict[str, list[Path]]:
        """Write ``episodes.csv``, ``results.md``, ``metrics.json``, ``trajectories_<scene>.png``
        and up to ``videos`` GIFs per scene under ``output``; returns the paths by kind."""
        from .report import write_outputs  # matplotlib/imageio only when writing

        return write_outputs(self, Path(output), videos=videos, plots=plots)


# ---------------------------------------------------------------------------- validation


def _check_scenes(scenes) -> tuple[str, ...]:
    if isinstance(scenes, str):
        scenes = [s.strip() for s in scenes.split(",") if s.strip()]
    scenes = tuple(scenes)
    if not scenes:
        raise EvaluationError(f"no scene given; accepted scenes: {', '.join(SCENES)}")
    for s in scenes:
        if s not in SCENES:
            raise EvaluationError(f"unknown scene {s!r}; accepted scenes: {', '.join(SCENES)}")
    if len(set(scenes)) != len(scenes):
        raise EvaluationError(f"scene listed twice in {list(scenes)}")
    return scenes


def _check_count(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise EvaluationError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def _check_action(td: TensorDictBase, num_envs: int, action_dim: int) -> None:
    action = td.get("action", None)
    if action is None:
        raise EvaluationError(f"the policy did not write 'action'; it returned keys {list(td.keys())}")
    if tuple(action.shape) != (num_envs, action_dim):
        raise EvaluationError(
            f"the policy's action has shape {tuple(action.shape)}; the env expects ({num_envs}, {action_dim})"
        )
    if not torch.isfinite(action).all():
        raise EvaluationError("the policy produced a non-finite action (NaN or inf)")


# ---------------------------------------------------------------------------- env access


def make_env(scene: str, num_envs: int, device, seed: int, env_config: dict | None, density=None):
    """The evaluation env of one scene (evaluation defaults under ``env_config``); ``density``
    (obstacles per m²) replaces the scene's own density when given."""
    from sacfae.envs import ForestNavEnv

    config = {**DEFAULT_ENV_CONFIG, **(env_config or {})}
    return ForestNavEnv(num_envs=num_envs, density=scene if density is None else density, device=device,
                        seed=seed, **config)


def _positions(env) -> torch.Tensor:
    return env.drone.pos  # ForestNavEnv's read-only view of the current drone states


def _goals(env) -> torch.Tensor:
    return env.goal


def _forest(env, slot: int) -> dict[str, np.ndarray]:
    scene = env.scene
    # Copies: the env rewrites its scene tensors in place at the next reset.
    out = {k: getattr(scene, k)[slot].detach().cpu().numpy().copy()
           for k in ("geom_type", "geom_pos", "geom_rot", "geom_size")}
    triangles = getattr(scene, "triangles", None)
    if triangles is not None and triangles.numel():
        mask = scene.triangle_env == slot
        out["triangles"] = triangles[mask].detach().cpu().numpy().copy()
    return out


# ---------------------------------------------------------------------------- evaluation


def _fly_wave(env, policy, count, scene, wave, env_seed, record_from, record_forests,
              record_videos, progress) -> list[Episode]:
    """Reset every env with ``env_seed``; fly until the first ``count`` slots are done."""
    n = env.batch_size[0]
    env.set_seed(env_seed)
    td = env.reset()
    action_dim = env.action_spec.shape[-1]
    # Every episode ends by max_steps (timeout); a wave running longer means a broken env.
    limit = getattr(getattr(env, "config", None), "max_steps", 10_000) + 1
    active = torch.zeros(n, dtype=torch.bool, device=env.device)
    active[:count] = True
    paths = [[p] for p in _positions(env).detach().cpu().numpy().copy()]
    goals = _goals(env).detach().cpu().numpy().copy()
    forests = {s: _forest(env, s) for s in range(count) if record_from + s < record_forests}
    keep_depth = {s for s in range(count) if record_from + s < record_videos}
    frames = {s: [] for s in keep_depth}
    finished: dict[int, Episode] = {}
    steps = 0
    while active.any():
        if steps >= limit:
            raise EvaluationError(f"{int(active.sum())} episodes of scene {scene!r} did not end after "
                                  f"{steps} steps; is the env's timeout (max_steps) working?")
        if steps == 0:
            try:
                td = policy(td)
            except (RuntimeError, ValueError, KeyError) as exc:  # shape / key mismatch with this env
                raise EvaluationError(f"the policy cannot act on this env's observations (depth "
                                      f"{tuple(td['depth'].shape)}, state {tuple(td['state'].shape)}): "
                                      f"{exc}") from exc
            _check_action(td, n, action_dim)
        else:
            td = policy(td)
        td = env.step(td)
        nxt = td.get("next")
        steps += 1
        position = _positions(env).detach().cpu().numpy()
        depth = nxt.get("depth")[:, -1] if keep_depth else None
        done = (nxt.get("done").reshape(n) & active).cpu()
        active_cpu = active.cpu()
        for s in torch.nonzero(active_cpu).flatten().tolist():
            paths[s].append(position[s].copy())
            if s in keep_depth:
                frames[s].append((depth[s].clamp(0, 1) * 255).round().to(torch.uint8).cpu().numpy())
        if done.any():
            stats = {k: nxt.get(("episode", k)).reshape(n).detach().cpu().numpy() for k in EPISODE_KEYS}
            for s in torch.nonzero(done).flatten().tolist():
                finished[s] = Episode(
                    scene=scene, index=record_from + s, wave=wave, slot=s, env_seed=env_seed,
                    stats={k: float(v[s]) for k, v in stats.items()},
                    trajectory=np.stack(paths[s]), goal=goals[s], forest=forests.get(s),
                    depth=np.stack(frames[s]) if s in keep_depth else None,
                )
                progress.update(1)
            active &= ~done.to(active.device)
        td = step_mdp(td)
    return [finished[s] for s in range(count)]


def evaluate(
    policy,
    scenes: Sequence[str] | str = SCENES,
    episodes: int = 50,
    seed: int = 0,
    device: str | torch.device = "cpu",
    num_envs: int | None = None,
    env_config: dict | None = None,
    record_forests: int = 6,
    record_videos: int = 0,
    name: str | None = None,
    progress: bool = True,
    densities: dict[str, float] | None = None,
) -> EvaluationResult:
    """Fly ``episodes`` seeded episodes per scene with ``policy`` and compute Table 2's metrics.

    Args:
        policy: a TensorDict policy, or a callable accepted by :func:`sacfae.policies.as_policy`;
            or, when it needs the env (spec bounds, command ranges), a factory marked with
            :func:`env_policy`: ``env_policy(lambda env: RandomPolicy(env.action_spec))``,
            called once per scene.
        scenes: names among ``simple``, ``medium``, ``complex`` (or a comma-separated string).
        episodes: completed episodes per scene (exactly; extra slots of the last wave are ignored).
        seed: base seed of :func:`wave_seed`; the same seed gives the same forests and goals.
        device: where the env runs (the policy must already live there).
        num_envs: parallel envs per wave (default ``min(10, episodes)``); part of the episode set.
        env_config: ``NavConfig`` overrides, on top of ``DEFAULT_ENV_CONFIG``.
        record_forests: keep the forest of the first this many episodes per scene (for plots).
        record_videos: keep the depth stream of the first this many episodes per scene (GIFs).
        name: the method's name in tables; default the policy's class name.
        progress: show a progress bar.
        densities: obstacles per m² to fly a named scene at instead of its own density (the
            scene name still sets the wave seeds); for difficulty curves
            (``recipes/forest_difficulty.py``).
    """
    scenes = _check_scenes(scenes)
    episodes = _check_count(episodes, "episodes")
    wave_seed(seed, scenes[0], 0)  # validates the seed before any env is built
    num_envs = _check_count(num_envs if num_envs is not None else min(DEFAULT_NUM_ENVS, episodes), "num_envs")
    num_envs = min(num_envs, episodes)
    for value, label in ((record_forests, "record_forests"), (record_videos, "record_videos")):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise EvaluationError(f"{label} must be an integer >= 0, got {value!r}")
    factory = policy if getattr(policy, "_sacfae_env_factory", False) else None
    results: dict[str, list[Episode]] = {}
    resolved: dict[str, Any] = {}
    seconds: dict[str, float] = {}
    bar = tqdm(total=episodes * len(scenes), desc="evaluate", unit="episode", disable=not progress)
    acting = None
    try:
        for scene in scenes:
            start = time.perf_counter()
            env = make_env(scene, num_envs, device, wave_seed(seed, scene, 0), env_config,
                           (densities or {}).get(scene))
            dt = float(getattr(getattr(env, "config", None), "dt", 0.05))
            if dataclasses.is_dataclass(getattr(env, "config", None)):
                resolved = dataclasses.asdict(env.config)  # every env setting, defaults included
            acting = as_policy(factory(env) if factory else policy)
            bar.set_postfix(scene=scene)
            was_training = getattr(acting, "training", None)
            if was_training:
                acting.eval()  # BatchNorm in the FAE encoder must use its running statistics
            try:
                with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
                    flown: list[Episode] = []
                    for wave in range((episodes + num_envs - 1) // num_envs):
                        count = min(num_envs, episodes - len(flown))
                        flown += _fly_wave(env, acting, count, scene, wave, wave_seed(seed, scene, wave),
                                           len(flown), record_forests, record_videos, bar)
            finally:
                if was_training:
                    acting.train()
                env.close()
            results[scene] = flown
            seconds[scene] = round(time.perf_counter() - start, 2)
    finally:
        bar.close()
    metrics = {}
    for scene, eps in results.items():
        col = {k: np.array([e.stats[k] for e in eps]) for k in EPISODE_KEYS}
        metrics[scene] = compute_metrics(col["success"], col["crash"], col["timeout"],
                                         col["start_goal_distance"], col["path_length"],
                                         col["flight_time"], col["max_speed"], seed=seed)
    label = name or type(acting).__name__
    config = {"policy": label, "scenes": list(scenes), "episodes": episodes, "seed": seed,
              "num_envs": num_envs, "device": str(device), "dt": dt,
              "env_config": {**DEFAULT_ENV_CONFIG, **(env_config or {})}, "nav_config": resolved,
              **({"densities": dict(densities)} if densities else {}),
              "wall_seconds": seconds}
    return EvaluationResult(policy=label, seed=seed, num_envs=num_envs, episodes=results,
                            metrics=metrics, config=config)


def env_policy(factory):
    """Mark ``factory(env) -> policy`` so :func:`evaluate` builds the policy from each scene's env."""
    factory._sacfae_env_factory = True
    return factory


def main(argv: Sequence[str] | None = None) -> int:
    """The ``sacfae-evaluate`` command line (options: ``sacfae.evaluation_cli``); returns 0."""
    from .evaluation_cli import main as cli_main

    return cli_main(argv)


if __name__ == "__main__":  # python -m sacfae.evaluation ...
    raise SystemExit(main())
