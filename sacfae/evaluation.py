"""Seeded evaluation of any policy over the paper's three scenes (paper §4.3-4.4, Table 2).

:func:`evaluate` flies exactly ``episodes`` episodes per scene with :func:`sacfae.rollout.fly_episodes`
and returns an :class:`~sacfae.results.EvaluationResult` (per-episode records, trajectories,
:class:`~sacfae.metrics.SceneMetrics`); ``sacfae.report.write_outputs`` writes its files and
``sacfae.cli`` is the ``sacfae-evaluate`` command line.

Same episodes for every method. Episodes are flown in *waves* of ``num_envs`` parallel envs.
Before wave ``w`` of scene ``s`` the env is re-seeded with ``wave_seed(seed, s, w)`` (a NumPy
``SeedSequence`` hash of the three, independent of which other scenes are evaluated) and every
env is reset, so the wave's forests (drawn anew on each reset: ``task.regenerate_forest_on_reset``),
goals and sensor noise depend on ``(seed, scene, wave, num_envs, env config)`` only. Episode ``i``
is slot ``i % num_envs`` of wave ``i // num_envs``; slots past ``episodes`` in the last wave are
not counted. Hence two policies evaluated with the same ``seed``, ``num_envs``, ``device`` and env
config see identical forests and goals (a test checks it). Keep ``num_envs`` (default 10) equal
across methods. Forests are drawn on the CPU and match across devices; goals and sensor noise
come from the env's generator on its device, so compare methods evaluated on the same device.

Learned policies act deterministically (the tanh of the mean), in ``eval()`` mode, without
gradients.
"""

from __future__ import annotations

import dataclasses
import time
import zlib
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import torch
from tqdm.auto import tqdm

from .envs.config_tree import to_dict
from .envs.nav_config import NavConfig, nav_config
from .envs.navigation import EPISODE_KEYS, ForestNavEnv
from .metrics import compute_metrics
from .policies import PolicyFactory, as_policy
from .results import Episode, EvaluationResult
from .rollout import PolicyError, fly_episodes
from .tables import SCENES

__all__ = ["EvaluationError", "SCENES", "DEFAULT_NUM_ENVS", "evaluate", "wave_seed", "scene_config",
           "check_scenes", "check_count"]

DEFAULT_NUM_ENVS = 10
EVALUATION_OVERRIDES = {"task.regenerate_forest_on_reset": True}
"""Evaluation draws a new forest per episode (forests never trained on)."""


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


def check_scenes(scenes) -> tuple[str, ...]:
    """Scene names from a sequence or a comma-separated string, each in :data:`SCENES`."""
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


def check_count(value, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise EvaluationError(f"{name} must be a positive integer, got {value!r}")
    return int(value)


def scene_config(scene: str, env_config: NavConfig | None = None, overrides: Mapping[str, Any] | None = None,
                 density: float | None = None) -> NavConfig:
    """The env config of one evaluation scene: ``env_config`` (default ``NavConfig()``, or a run's
    ``cfg.env``), new forests per episode, the scene's density (or ``density``), then ``overrides``."""
    scene_overrides = {**EVALUATION_OVERRIDES, "forest.density": scene if density is None else density}
    return nav_config("paper", {**scene_overrides, **(overrides or {})}, base=env_config)


def evaluate(
    policy,
    scenes: Sequence[str] | str = SCENES,
    episodes: int = 50,
    seed: int = 0,
    device: str | torch.device = "cpu",
    num_envs: int | None = None,
    env_config: NavConfig | None = None,
    env_overrides: Mapping[str, Any] | None = None,
    record_forests: int = 6,
    record_videos: int = 0,
    name: str | None = None,
    progress: bool = True,
    densities: Mapping[str, float] | None = None,
) -> EvaluationResult:
    """Fly ``episodes`` seeded episodes per scene with ``policy`` and compute Table 2's metrics.

    Args:
        policy: a TensorDict policy (``sacfae.policies.as_policy`` accepts it), or a
            :class:`~sacfae.policies.PolicyFactory` when it needs the env (spec bounds, command
            ranges): built once per scene.
        scenes: names among ``simple``, ``medium``, ``complex`` (or a comma-separated string).
        episodes: completed episodes per scene (exactly; extra slots of the last wave are ignored).
        seed: base seed of :func:`wave_seed`; the same seed gives the same forests and goals.
        device: where the env runs (the policy must already live there).
        num_envs: parallel envs per wave (default ``min(10, episodes)``); part of the episode set.
        env_config: the env settings to evaluate in (a checkpoint's ``cfg.env``: the image size and
            dynamics the policy was trained with); default ``NavConfig()``.
        env_overrides: dotted ``NavConfig`` overrides on top (``{"camera.noise.variance": 0}``).
        record_forests: keep the forest of the first this many episodes per scene (for plots).
        record_videos: keep the depth stream of the first this many episodes per scene (GIFs).
        name: the method's name in tables; default the policy's class name.
        progress: show a progress bar.
        densities: obstacles per m² to fly a named scene at instead of its own density (the
            scene name still sets the wave seeds); for difficulty curves
            (``recipes/forest_difficulty.py``).
    """
    scenes = check_scenes(scenes)
    episodes = check_count(episodes, "episodes")
    wave_seed(seed, scenes[0], 0)  # validates the seed before any env is built
    num_envs = min(check_count(num_envs if num_envs is not None else min(DEFAULT_NUM_ENVS, episodes),
                               "num_envs"), episodes)
    for value, label in ((record_forests, "record_forests"), (record_videos, "record_videos")):
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise EvaluationError(f"{label} must be an integer >= 0, got {value!r}")
    results: dict[str, list[Episode]] = {}
    resolved: dict[str, Any] = {}
    seconds: dict[str, float] = {}
    radii: dict[str, float] = {}
    bar = tqdm(total=episodes * len(scenes), desc="evaluate", unit="episode", disable=not progress)
    acting = None
    try:
        for scene in scenes:
            start = time.perf_counter()
            config = scene_config(scene, env_config, env_overrides, (densities or {}).get(scene))
            env = ForestNavEnv(num_envs, config, device=device, seed=wave_seed(seed, scene, 0))
            resolved = to_dict(config)
            radii[scene] = config.task.success_radius  # SPL's shortest path ends on this circle
            acting = policy.build(env) if isinstance(policy, PolicyFactory) else as_policy(policy)
            bar.set_postfix(scene=scene)
            was_training = getattr(acting, "training", False)
            if was_training:
                acting.eval()  # BatchNorm in the FAE encoder must use its running statistics
            try:
                flights = fly_episodes(env, acting, episodes, lambda wave: wave_seed(seed, scene, wave),
                                       trajectories=True, depth_episodes=record_videos,
                                       forest_episodes=record_forests, on_done=bar.update)
                flown = [dataclasses.replace(f, scene=scene) for f in flights]
            except PolicyError as exc:
                raise EvaluationError(str(exc)) from exc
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
                                         col["flight_time"], col["max_speed"], seed=seed,
                                         success_radius=radii[scene])
    label = name or (policy.name if isinstance(policy, PolicyFactory) else type(acting).__name__)
    config = {"policy": label, "scenes": list(scenes), "episodes": episodes, "seed": seed,
              "num_envs": num_envs, "device": str(device), "dt": resolved["dynamics"]["dt"],
              "nav_config": resolved, "wall_seconds": seconds,
              **({"densities": dict(densities)} if densities else {})}
    return EvaluationResult(policy=label, seed=seed, num_envs=num_envs, episodes=results,
                            metrics=metrics, config=config)
