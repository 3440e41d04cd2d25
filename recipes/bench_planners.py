"""Cost of the map planners' control step next to the env's own step, versus the number of envs N.

    python recipes/bench_planners.py                      # CPU, N = 1 and 64, wild medium forests
    python recipes/bench_planners.py --sizes 1 16 --device cuda

Each repeat flies ``--steps`` control steps (half of them bring a new 10 Hz depth frame: map
fusion, distance-field window, replanning) after ``--warmup`` steps and reports the median over
``--repeats`` of the milliseconds per batched call: the planner's ``forward`` alone, the env's
``step`` alone, and for reference the blind goal-seeking controller's ``forward``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from sacfae.envs import ForestNavEnv
from sacfae.planners import EGOPlanner, FastPlanner
from sacfae.policies import GoalSeekingPolicy

POLICIES = {"ego": EGOPlanner, "fast": FastPlanner, "goal": GoalSeekingPolicy.from_env}


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--device", default="cpu")
    p.add_argument("--sizes", type=int, nargs="+", default=[1, 64])
    p.add_argument("--density", default="medium")
    p.add_argument("--policies", nargs="+", default=["ego", "fast", "goal"], choices=sorted(POLICIES))
    p.add_argument("--steps", type=int, default=20, help="timed control steps per repeat")
    p.add_argument("--warmup", type=int, default=4)
    p.add_argument("--repeats", type=int, default=3)
    return p.parse_args(argv)


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def bench_one(n: int, name: str, args) -> dict:
    env = ForestNavEnv(n, device=args.device, seed=0, forest={"density": args.density})
    policy = POLICIES[name](env)
    dev = env.device
    td = env.reset()
    for _ in range(args.warmup):
        _, td = env.step_and_maybe_reset(policy(td))
    act, step = [], []
    for _ in range(args.repeats):
        t_act = t_step = 0.0
        for _ in range(args.steps):
            _sync(dev)
            t0 = time.perf_counter()
            td = policy(td)
            _sync(dev)
            t1 = time.perf_counter()
            _, td = env.step_and_maybe_reset(td)
            _sync(dev)
            t_act, t_step = t_act + t1 - t0, t_step + time.perf_counter() - t1
        act.append(1e3 * t_act / args.steps)
        step.append(1e3 * t_step / args.steps)
    return {"N": n, "policy": name, "act_ms": statistics.median(act), "step_ms": statistics.median(step)}


def main(argv=None) -> None:
    args = parse_args(argv)
    device = torch.device(args.device)
    where = torch.cuda.get_device_name(device) if device.type == "cuda" else f"CPU ({torch.get_num_threads()} threads)"
    print(f"planner cost on {where}, density {args.density}, {args.steps} steps x {args.repeats} repeats (median)")
    print("| N | policy | policy ms / call | per env (ms) | env step ms | policy / env step |")
    print("|---:|---|---:|---:|---:|---:|")
    for n in args.sizes:
        for name in args.policies:
            r = bench_one(n, name, args)
            print(f"| {n} | {name} | {r['act_ms']:.2f} | {r['act_ms'] / n:.3f} | {r['step_ms']:.2f} | "
                  f"{r['act_ms'] / r['step_ms']:.1f}x |", flush=True)


if __name__ == "__main__":
    main()
