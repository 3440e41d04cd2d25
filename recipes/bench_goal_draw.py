"""The reset's goal draw with its clearance queries capped at ``goal_min_clearance`` (today)
against the full 10 m query (before), side by side in one process, alternating (process CPU time on
a CPU, wall time after a synchronize on CUDA).

    python recipes/bench_goal_draw.py --device cpu --sizes 64 256            # the 8 queries alone
    python recipes/bench_goal_draw.py --device cpu --sizes 128 --steps 15 --warmup 150   # whole env steps

``--steps 0`` times the goal draw's ``goal_candidates`` clearance queries alone, on candidates
drawn as the env draws them (the goal circle at flight height). ``--steps N`` times N env steps
(``step_and_maybe_reset`` under random actions, with its partial resets) per round after
``--warmup`` steps, the env's ``scene.clearance`` swapped between the two queries each round.
The env keeps its forests (``regenerate_forest_on_reset`` off, the env's default), so every
reset draws its goals by clearance.
"""

import argparse
import math
import statistics
import time

import torch

from sacfae.envs import ForestNavEnv
from sacfae.envs.navigation import _MIN_QUERY


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--sizes", type=int, nargs="+", default=[64, 256])
    ap.add_argument("--density", default="medium")
    ap.add_argument("--steps", type=int, default=0, help="env steps per round (0: the queries alone)")
    ap.add_argument("--warmup", type=int, default=0, help="untimed env steps first (so that episodes end)")
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args()
    for name, low in (("sizes", 1), ("steps", 0), ("warmup", 0), ("rounds", 1)):
        values = getattr(args, name)
        if min(values if isinstance(values, list) else [values]) < low:
            ap.error(f"--{name} {values} is not accepted: integers >= {low}")
    torch.set_num_threads(1)
    cuda = args.device.startswith("cuda")
    clock = time.perf_counter if cuda else time.process_time
    for n in args.sizes:
        env = ForestNavEnv(num_envs=n, seed=0, device=args.device, forest={"density": args.density},
                           validate_actions=False)
        query = env.scene.clearance  # the scene's own method; the env's draw now passes the cap
        task = env.config.task

        def full(points, max_distance=10.0, validate=True):  # the query before the cap
            return query(points)

        gen = torch.Generator().manual_seed(0)
        td = env.reset()
        if args.steps == 0:
            bearing = torch.rand(n, task.goal_candidates, generator=gen) * 2 * math.pi
            cand = [torch.stack([task.goal_radius * torch.cos(b), task.goal_radius * torch.sin(b),
                                 torch.full_like(b, task.altitude)], 1).to(args.device).contiguous()
                    for b in bearing.T]
            cap = max(task.goal_min_clearance, _MIN_QUERY)
            calls = {"full": lambda: [full(c) for c in cand],
                     "capped": lambda: [query(c, max_distance=cap, validate=False) for c in cand]}
        else:
            def run_steps():
                nonlocal td
                resets = 0
                for _ in range(args.steps):
                    td["action"] = torch.rand(n, 4, generator=gen).to(args.device) * 2 - 1
                    out, td = env.step_and_maybe_reset(td)
                    resets += int(out["next", "done"].any())
                share.append(resets / args.steps)

            share = []
            for _ in range(args.warmup):
                td["action"] = torch.rand(n, 4, generator=gen).to(args.device) * 2 - 1
                _, td = env.step_and_maybe_reset(td)
            calls = {"full": run_steps, "capped": run_steps}
        times = {"full": [], "capped": []}
        for _ in range(args.rounds):
            for name in ("full", "capped"):
                env.scene.clearance = full if name == "full" else query
                if cuda:
                    torch.cuda.synchronize()
                t = clock()
                calls[name]()
                if cuda:
                    torch.cuda.synchronize()
                times[name].append((clock() - t) * 1e3 / max(args.steps, 1))
        env.scene.clearance = query
        med = {k: statistics.median(v) for k, v in times.items()}
        what = (f"{task.goal_candidates} goal-candidate queries, ms" if args.steps == 0
                else f"ms per env step ({statistics.mean(share):.0%} of steps with a reset)")
        print(f"N={n} {args.density} {args.device}: {what}, median of {args.rounds} alternating rounds, "
              f"{'wall' if cuda else 'process CPU'}: full 10 m query {med['full']:.2f}, capped at {task.goal_min_clearance} m "
              f"{med['capped']:.2f}, {med['full'] / med['capped']:.2f}x")


if __name__ == "__main__":
    main()
