"""Collected transitions per second: the single-process loop against N Ray collector workers.

    python recipes/bench_collect.py                       # laptop preset, local loop vs 1 and 2 workers
    python recipes/bench_collect.py --workers 1 2 4 8 --preset paper --device cuda

Each backend builds the preset's env, policy and replay as the trainer does, then times
``--rounds`` collection rounds of ``--steps`` batched steps per worker (the policy acting, no
random warm-up, no updates in between) after one untimed round (Ray's worker start-up, Warp's
kernel loads). ``collect.num_envs`` envs per worker (and in the local loop), so N workers step N
times as many envs as the local loop: the figure is the learner's intake, transitions/s.
"""

from __future__ import annotations

import os

os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")  # see sacfae/cli.py

import argparse  # noqa: E402
import time  # noqa: E402
from dataclasses import replace  # noqa: E402

import torch  # noqa: E402

from sacfae.builders import build_agent, build_env, build_policy, build_replay, env_specs  # noqa: E402
from sacfae.collect import BatchCollector  # noqa: E402
from sacfae.config import PRESETS, make_config  # noqa: E402


def build(cfg, device):
    env = build_env(cfg, device)
    agent = build_agent(cfg, env_specs(env, cfg.model.normalize_state), device)
    policy = build_policy(agent).eval()
    return env, policy, build_replay(cfg, device)


def bench(cfg, device, backend: str, workers: int, rounds: int, steps: int) -> float:
    env, policy, replay = build(cfg, device)
    if backend == "local":
        collector = BatchCollector(env, policy, replay, 0)
    else:
        from sacfae.collect_ray import RayBatchCollector

        cfg = replace(cfg, collect=replace(cfg.collect, backend="ray", workers=workers))
        collector = RayBatchCollector(cfg, env, policy, replay, 0)
    big = 10 ** 9  # rounds end on steps, not on finished episodes
    try:
        collector.collect(big, steps)
        start, transitions = time.perf_counter(), 0
        for _ in range(rounds):
            transitions += collector.collect(big, steps).transitions
        return transitions / (time.perf_counter() - start)
    finally:
        close = getattr(collector, "close", None)
        if close is not None:
            close()
        env.close()


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--preset", default="laptop", choices=sorted(PRESETS))
    p.add_argument("--device", default="cpu")
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2], help="Ray worker counts to time")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--steps", type=int, default=64, help="batched steps per worker per round")
    p.add_argument("--threads", type=int, default=1, help="torch threads of this (learner) process")
    args = p.parse_args(argv)
    if any(w < 1 for w in args.workers) or args.rounds < 1 or args.steps < 1:
        p.error(f"--workers, --rounds and --steps must be >= 1 (got {args.workers}, {args.rounds}, {args.steps})")
    torch.set_num_threads(args.threads)
    cfg = make_config(args.preset)
    batch = min(cfg.collect.steps_per_batch, args.steps)  # a Ray round is whole batches of this many steps
    cfg = replace(cfg, collect=replace(cfg.collect, steps_per_batch=batch))
    steps = args.steps // batch * batch
    print(f"preset {args.preset}, {cfg.collect.num_envs} envs per collector, {args.rounds} rounds of {steps} "
          f"batched steps, {os.cpu_count()} CPUs, device {args.device}")
    print("| backend | workers | envs stepped | transitions/s | x local |")
    print("|---|---:|---:|---:|---:|")
    local = bench(cfg, args.device, "local", 1, args.rounds, steps)
    print(f"| local loop | — | {cfg.collect.num_envs} | {local:,.0f} | 1.00 |", flush=True)
    for w in args.workers:
        rate = bench(cfg, args.device, "ray", w, args.rounds, steps)
        print(f"| ray | {w} | {w * cfg.collect.num_envs} | {rate:,.0f} | {rate / local:.2f} |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
