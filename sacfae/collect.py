"""Batched collection from N envs into the replay (Algorithm 1's inner loop).

A lean loop over ``env.step_and_maybe_reset`` rather than TorchRL's ``Collector``: the policy, the
env and the replay share one device, each step's transitions go straight into the replay, and a
round must stop after a number of *finished episodes* (Algorithm 1 trains after each episode),
which a frames-per-batch collector does not express. Envs keep flying across rounds (an episode
may span two rounds); a finished env is reset by ``step_and_maybe_reset`` at once.

Stored per transition: ``depth``, ``state``, ``action`` and ``("next", depth | state | reward |
done | terminated)`` — the terminal next observation is the real one (not NaN, not the reset
view), and a timeout is ``truncated``, not ``terminated``, so TD(0) bootstraps through it.

Host syncs: one per step (has any env finished?), which the round's stopping rule needs; episode
statistics are copied to the host only at steps where an episode finished. Transitions reach the
replay in blocks of ``write_every`` steps (one ``extend`` each; all are in before a round ends).

It is kept for the episode-count stopping rule, not for speed: when it was chosen it ran on
par with TorchRL's ``Collector`` on a CPU, provided transitions are written in blocks (one
``extend`` per step was markedly slower). ``recipes/bench_collect.py`` measures it today.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import torch
from tensordict import TensorDictBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from .envs.navigation import EPISODE_KEYS

STORED_KEYS = ("depth", "state", "action", ("next", "depth"), ("next", "state"),
               ("next", "reward"), ("next", "done"), ("next", "terminated"))
"""What a transition keeps (the policy's latents, loc and scale are recomputed by the loss)."""


@dataclass
class RoundStats:
    """What one collection round produced."""

    steps: int = 0
    """Batched env steps taken (each is ``num_envs`` transitions)."""
    transitions: int = 0
    episodes: list[dict[str, float]] = field(default_factory=list)
    """Statistics of each episode that finished in the round (the env's ``("episode", k)``)."""
    reward_terms: dict[str, torch.Tensor] = field(default_factory=dict)
    """Per-term sums over every transition of the round (device tensors; sync when logging)."""

    def record(self, td_next: TensorDictBase, steps: int, transitions: int) -> None:
        """Account for one block of transitions (its ``"next"`` tensordict, any batch shape):
        ``steps`` batched env steps, ``transitions`` transitions, the reward terms and the episodes
        that finished in it. Both collectors call this, so a round means the same thing in each."""
        if "reward_terms" in td_next.keys():
            for k, v in td_next.get("reward_terms").items():
                self.reward_terms[k] = self.reward_terms.get(k, 0.0) + v.sum()
        done = td_next.get("done").reshape(-1)
        self.steps += steps
        self.transitions += transitions
        if bool(done.any()):
            self.episodes.extend(episode_records(td_next.reshape(-1), done))


class Collector(Protocol):
    """What the trainer needs from a collector: :class:`BatchCollector` (this process) and
    :class:`~sacfae.collect_ray.RayBatchCollector` (Ray workers) both provide it."""

    total_transitions: int
    """Transitions collected so far (summed over envs and workers)."""

    def reset(self) -> None:
        """Start fresh episodes (where the collector owns the envs' episode stream)."""

    def schedule(self, obstacle_fraction: float | None = None, goal_radius: float | None = None) -> None:
        """The curriculum's settings for the coming episodes (``None``: unchanged)."""

    def sync_weights(self) -> None:
        """Make the acting policy the learner's current one."""

    def collect(self, min_episodes: int, max_steps: int) -> RoundStats:
        """One round: until ``min_episodes`` episodes have finished or ``max_steps`` batched steps."""

    def close(self) -> None:
        """Release workers, if any."""


def episode_records(td_next: TensorDictBase, done: torch.Tensor) -> list[dict[str, float]]:
    """Host-side records (``EPISODE_KEYS``) of the envs that are ``done`` in a step's ``"next"``."""
    stats = td_next.get("episode")[done.reshape(-1)]
    table = torch.stack([stats.get(k).reshape(-1).float() for k in EPISODE_KEYS], -1).cpu().tolist()
    return [dict(zip(EPISODE_KEYS, row)) for row in table]


class BatchCollector:
    """Steps ``env`` with ``policy`` (sampling actions) and writes transitions into ``replay``.

    Args:
        env: a batched TorchRL env (``ForestNavEnv``).
        policy: TensorDictModule writing ``"action"``; put it in ``eval()`` mode to act.
        replay: a replay with ``extend`` (``sacfae.replay.make_replay``).
        random_steps: the first this-many transitions (summed over envs) use uniformly random
            actions from the env's action spec (SAC-AE's warm-up).
    """

    def __init__(self, env, policy, replay, random_steps: int = 0, write_every: int = 16):
        self.env, self.policy, self.replay = env, policy, replay
        self.random_steps = random_steps
        self.write_every = write_every
        self.total_transitions = 0
        self._td = None

    def reset(self) -> None:
        self._td = self.env.reset()

    def schedule(self, obstacle_fraction: float | None = None, goal_radius: float | None = None) -> None:
        """The curriculum's settings for the coming episodes (``None``: unchanged)."""
        if obstacle_fraction is not None:
            self.env.set_obstacle_fraction(obstacle_fraction)
        if goal_radius is not None:
            self.env.set_goal_radius(goal_radius)

    def sync_weights(self) -> None:
        """Nothing to do: the loop acts with the learner's own modules."""

    def close(self) -> None:
        """Nothing to release."""

    @torch.no_grad()
    def collect(self, min_episodes: int, max_steps: int) -> RoundStats:
        """Step until ``min_episodes`` episodes have finished or ``max_steps`` batched steps."""
        if self._td is None:
            self.reset()
        stats = RoundStats()
        td = self._td
        n = self.env.batch_size.numel()
        pending = []  # steps not yet in the replay: one extend per write_every steps is cheaper
        while stats.steps < max_steps and len(stats.episodes) < min_episodes:
            if self.total_transitions < self.random_steps:
                td.set("action", self.env.action_spec.rand())
            else:
                with set_exploration_type(ExplorationType.RANDOM):
                    td = self.policy(td)
            out, td = self.env.step_and_maybe_reset(td)
            pending.append(out.select(*STORED_KEYS))
            if len(pending) >= self.write_every:
                self.replay.extend(torch.cat(pending))
                pending = []
            stats.record(out.get("next"), 1, n)
            self.total_transitions += n
        if pending:
            self.replay.extend(torch.cat(pending))
        self._td = td
        return stats
