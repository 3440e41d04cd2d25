"""The one rollout of the project: fly a wave of greedy episodes in a ``ForestNavEnv``.

:func:`fly_wave` re-seeds the env (when given a seed), resets every env, and steps the policy
(deterministic: the tanh of the mean, no gradients) until the first ``count`` envs have finished
their episode; envs that finish early idle (no partial resets: those would draw the next forest at
a time that depends on the policy). It returns one :class:`~sacfae.results.Episode` per counted
env: the env's episode statistics (``sacfae.envs.EPISODE_KEYS``), its goal, and what was asked to
be recorded (path, depth stream, forest). The seeded evaluation (``sacfae.evaluation``), the trainer's
periodic check and ``recipes/fly.py`` all fly through it; collection for training
(``sacfae.collect``) samples actions and writes the replay instead.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Collection

import numpy as np
import torch
from torchrl.envs.utils import ExplorationType, set_exploration_type, step_mdp

from .envs.depth_codec import depth_to_uint8
from .envs.navigation import EPISODE_KEYS
from .results import Episode

__all__ = ["PolicyError", "fly_episodes", "fly_wave"]


class PolicyError(ValueError):
    """A policy whose output the env cannot take (no action, wrong shape, NaN)."""


def _forest(env, slot: int) -> dict[str, np.ndarray]:
    scene = env.scene
    # Copies: the env rewrites its scene tensors in place at the next reset.
    out = {k: getattr(scene, k)[slot].detach().cpu().numpy().copy()
           for k in ("geom_type", "geom_pos", "geom_rot", "geom_size")}
    if scene.triangles is not None and scene.triangles.numel():
        out["triangles"] = scene.triangles[scene.triangle_env == slot].detach().cpu().numpy().copy()
    return out


def _check_action(td, expected: tuple[int, ...]) -> None:
    action = td.get("action", None)
    if action is None:
        raise PolicyError(f"the policy did not write 'action'; it returned keys {list(td.keys())}")
    if tuple(action.shape) != expected:
        raise PolicyError(f"the policy's action has shape {tuple(action.shape)}; the env expects {expected} "
                          "(its action_spec)")
    if not torch.isfinite(action).all():
        raise PolicyError("the policy produced a non-finite action (NaN or inf)")


@torch.no_grad()
def fly_wave(env, policy, count: int | None = None, *, seed: int | None = None, trajectories: bool = False,
             depth_slots: Collection[int] = (), forest_slots: Collection[int] = (),
             on_done: Callable[[int], None] | None = None) -> list[Episode]:
    """Fly one wave; returns the flights of slots ``0 .. count - 1`` (module docstring).

    Args:
        env: a ``ForestNavEnv`` (N envs).
        policy: a TensorDict policy writing ``"action"`` (put learned ones in ``eval()`` mode).
        count: the envs whose episodes count, the first ``count`` (default all N).
        seed: ``env.set_seed(seed)`` before the reset (fixes forests, goals and noise).
        trajectories: record every counted env's path.
        depth_slots / forest_slots: slots whose depth stream / forest geometry to record.
        on_done: called with the number of flights finished at each step that finishes some.
    """
    n = env.batch_size[0]
    count = n if count is None else count
    if not 1 <= count <= n:
        raise ValueError(f"count must lie in [1, {n}] (the env's batch), got {count}")
    if seed is not None:
        env.set_seed(seed)
    td = env.reset()
    limit = env.config.task.max_steps + 1  # every episode ends by its timeout
    active = torch.zeros(n, dtype=torch.bool, device=env.device)
    active[:count] = True
    record_path = trajectories or bool(depth_slots)
    paths = [[p] for p in env.drone.pos.cpu().numpy().copy()] if record_path else None
    goals = env.goal.cpu().numpy().copy()
    forests = {s: _forest(env, s) for s in forest_slots if s < count}
    frames = {s: [] for s in depth_slots if s < count}
    finished: dict[int, Episode] = {}
    steps = 0
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        while active.any():
            if steps >= limit:
                raise RuntimeError(f"{int(active.sum())} episodes did not end after {steps} steps; is the env's "
                                   "timeout (task.max_steps) working?")
            if steps == 0:
                try:
                    td = policy(td)
                except (RuntimeError, ValueError, KeyError) as exc:  # shapes / keys of another env
                    raise PolicyError(f"the policy cannot act on this env's observations (depth "
                                      f"{tuple(td['depth'].shape)}, state {tuple(td['state'].shape)}): {exc}") from exc
                _check_action(td, tuple(env.action_spec.shape))
            else:
                td = policy(td)
            td = env.step(td)
            nxt = td.get("next")
            steps += 1
            done = (nxt.get("done").reshape(n) & active).cpu()
            live = torch.nonzero(active.cpu()).flatten().tolist()
            if record_path:
                position = env.drone.pos.cpu().numpy()
                for s in live:
                    paths[s].append(position[s].copy())
            if frames:
                newest = depth_to_uint8(nxt.get("depth")[:, -1]).cpu().numpy()
                for s in live:
                    if s in frames:
                        frames[s].append(newest[s])
            if done.any():
                stats = {k: nxt.get(("episode", k)).reshape(n).cpu().numpy() for k in EPISODE_KEYS}
                for s in torch.nonzero(done).flatten().tolist():
                    finished[s] = Episode(
                        slot=s, stats={k: float(v[s]) for k, v in stats.items()}, goal=goals[s],
                        trajectory=np.stack(paths[s]) if trajectories else None,
                        depth=np.stack(frames[s]) if s in frames else None, forest=forests.get(s))
                active &= ~done.to(active.device)
                if on_done is not None:
                    on_done(int(done.sum()))
            td = step_mdp(td)
    return [finished[s] for s in range(count)]


def fly_episodes(env, policy, episodes: int, seed_of_wave: Callable[[int], int], *, trajectories: bool = False,
                 depth_episodes: int = 0, forest_episodes: int = 0,
                 on_done: Callable[[int], None] | None = None) -> list[Episode]:
    """The one wave loop: exactly ``episodes`` episodes, flown in waves of the env's batch size by
    :func:`fly_wave`, wave ``w`` seeded with ``seed_of_wave(w)``. Episodes are numbered in wave order
    (``index`` 0 .. episodes - 1, with ``wave`` and ``env_seed`` filled in); the first
    ``depth_episodes`` / ``forest_episodes`` of them record their depth stream / forest."""
    n = int(env.batch_size[0])
    flown: list[Episode] = []
    wave = 0
    while len(flown) < episodes:
        count, first, seed = min(n, episodes - len(flown)), len(flown), seed_of_wave(wave)
        flights = fly_wave(env, policy, count, seed=seed, trajectories=trajectories,
                           depth_slots=[s for s in range(count) if first + s < depth_episodes],
                           forest_slots=[s for s in range(count) if first + s < forest_episodes], on_done=on_done)
        flown += [dataclasses.replace(f, index=first + f.slot, wave=wave, env_seed=seed) for f in flights]
        wave += 1
    return flown
