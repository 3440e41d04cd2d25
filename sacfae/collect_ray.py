"""Distributed collection on Ray (``collect.backend="ray"``), through TorchRL's own
``torchrl.collectors.distributed.RayCollector``: the same ``collect(min_episodes, max_steps) ->
RoundStats`` as :class:`sacfae.collect.BatchCollector`, so the trainer does not know which one runs.

- ``collect.workers`` Ray actors, each a TorchRL ``Collector`` over its own ``ForestNavEnv`` of
  ``collect.num_envs`` envs on ``collect.worker_device`` (1 CPU each; one GPU each with ``cuda``,
  Ray picks which), seeded ``seed + WORKER_SEED_STRIDE × (worker + 1)`` so no two workers fly the
  same forests (nor the learner's evaluation ones).
- Synchronous batches: every worker returns ``collect.steps_per_batch`` batched steps, the driver
  writes them all into its replay (``STORED_KEYS``, as the local loop stores) and counts the
  episodes that finished. A round is whole batches, so it may end a few episodes past
  ``min_episodes`` (the local loop stops at the step that reaches it).
- Exploration: ``init_random_steps`` uniform random actions (TorchRL's ``init_random_frames``,
  split over the workers), then the stochastic policy; the workers' policy copies act in
  ``eval()`` mode, as the local loop's.
- Weights: TorchRL's default Ray weight-sync scheme; :meth:`sync_weights` (the trainer calls it
  after each round's updates) pushes the learner's current parameters and BatchNorm buffers.
- Curriculum: :meth:`schedule` sets the obstacle share and goal distance on every worker's env
  (and on the learner's own env, which the log reads).

Ray is started by TorchRL's ``RayCollector`` (``ray.init(address=collect.ray_address)``: ``None``
starts a local instance, with :func:`sacfae.quiet.ray_init_options`: quiet unless ``--verbose``)
unless the process has already started it.
"""

from __future__ import annotations

import torch
from torchrl.envs.utils import ExplorationType

from .quiet import ray_init_options
from .collect import STORED_KEYS, RoundStats
from .modules.compat import extend_ray_weight_sync_timeout

__all__ = ["WORKER_SEED_STRIDE", "EnvFactory", "RayBatchCollector"]

WORKER_SEED_STRIDE = 104_729
"""Worker ``i`` seeds its env with ``seed + WORKER_SEED_STRIDE × (i + 1)`` (a prime, far from the
evaluation offset)."""
WORKER_MEMORY = 2 * 1024 ** 3
"""Memory (bytes) Ray reserves for each collector worker."""
ENDLESS = 2 ** 62
"""``total_frames`` of the RayCollector: the trainer decides when collection ends (TorchRL 0.15's
sync iterator stops at once on its documented ``-1``)."""
WEIGHT_SYNC_RENDEZVOUS = 600
"""Seconds the first weight sync may wait for the workers (``sacfae.modules.compat.extend_ray_weight_sync_timeout``:
a fresh Ray worker on a small shared machine can take longer than TorchRL's 60 s to import torch)."""


class EnvFactory:
    """A picklable ``() -> ForestNavEnv`` (what a Ray worker builds its env from)."""

    def __init__(self, num_envs: int, nav_config, device: str, seed: int):
        self.num_envs, self.nav_config, self.device, self.seed = num_envs, nav_config, device, seed

    def __call__(self):
        from .envs import ForestNavEnv

        return ForestNavEnv(self.num_envs, self.nav_config, device=self.device, seed=self.seed)


class RayBatchCollector:
    """Collects with ``cfg.collect.workers`` remote workers into ``replay`` (module docstring).

    Args:
        cfg: the run's :class:`~sacfae.config.Config` (``collect``, ``env``, ``seed``).
        env: the learner's own env (its curriculum state is mirrored for the log).
        policy: the acting TensorDictModule; copied to the workers, then kept in sync.
        replay: the learner's replay (``extend``).
        random_steps: uniformly random transitions before the policy acts (summed over workers).
    """

    def __init__(self, cfg, env, policy, replay, random_steps: int = 0):
        try:
            from torchrl.collectors.distributed import RayCollector
        except ImportError as exc:  # pragma: no cover - torchrl always ships it
            raise RuntimeError(f"collect.backend='ray' needs torchrl's RayCollector: {exc}") from exc
        try:
            import ray  # noqa: F401
        except ImportError as exc:
            raise RuntimeError("collect.backend='ray' needs Ray: pip install ray (or the project's [ray] extra)") from exc
        rc = cfg.collect
        self.env, self.policy, self.replay = env, policy, replay
        self.workers, self.steps_per_batch = rc.workers, rc.steps_per_batch
        self.total_transitions = 0
        factories = [EnvFactory(rc.num_envs, cfg.env, rc.worker_device, cfg.seed + WORKER_SEED_STRIDE * (i + 1))
                     for i in range(rc.workers)]
        gpus = 1 if rc.worker_device.startswith("cuda") else 0
        extend_ray_weight_sync_timeout(WEIGHT_SYNC_RENDEZVOUS)
        was_training = policy.training
        policy.eval()  # the copies act with BatchNorm's running statistics
        self.collector = RayCollector(
            factories, policy=policy, frames_per_batch=rc.workers * rc.num_envs * rc.steps_per_batch,
            total_frames=ENDLESS, sync=True, init_random_frames=random_steps, exploration_type=ExplorationType.RANDOM,
            device=rc.worker_device, storing_device="cpu", num_collectors=rc.workers,
            remote_configs={"num_cpus": 1, "num_gpus": gpus, "memory": WORKER_MEMORY},
            ray_init_config=ray_init_options(rc.ray_address),
            collector_kwargs={"auto_register_policy_transforms": False},  # the env has every key the policy reads
        )
        policy.train(was_training)
        self.collector.update_policy_weights_(policy)
        self._batches = iter(self.collector)

    def reset(self) -> None:
        """Nothing to do: each worker's collector resets its envs when it starts."""

    def sync_weights(self) -> None:
        """Push the learner's current policy parameters and buffers to every worker."""
        self.collector.update_policy_weights_()

    def schedule(self, obstacle_fraction: float | None = None, goal_radius: float | None = None) -> None:
        """The curriculum's settings on every worker's env (and the learner's own)."""
        calls = [("set_obstacle_fraction", obstacle_fraction), ("set_goal_radius", goal_radius)]
        for method, value in calls:
            if value is None:
                continue
            getattr(self.env, method)(value)
            self.collector.map_fn(f"env.{method}", [(value,)] * self.workers)

    @torch.no_grad()
    def collect(self, min_episodes: int, max_steps: int) -> RoundStats:
        """Whole synchronous batches until ``min_episodes`` episodes have finished or
        ``max_steps`` batched steps (per worker) were taken."""
        stats = RoundStats()
        while stats.steps < max_steps and len(stats.episodes) < min_episodes:
            batch = next(self._batches).reshape(-1)  # (workers x envs x steps,)
            self.replay.extend(batch.select(*STORED_KEYS))  # the storage moves it to its device
            stats.record(batch.get("next"), self.steps_per_batch, batch.numel())
            self.total_transitions += batch.numel()
        return stats

    def close(self) -> None:
        """Stop the workers (Ray itself stays up if it was running before)."""
        self.collector.shutdown(shutdown_ray=False)
