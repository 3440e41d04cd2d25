"""Throughput of ForestNavEnv: env-steps per second versus the number of parallel envs N.

    python recipes/bench_env.py                                   # CPU, N = 1, 4, 16
    python recipes/bench_env.py --device cuda --sizes 256 1024 4096 --steps 100 --no-validate

Each repeat times ``--steps`` calls of ``env.step_and_maybe_reset`` (what a collector does:
dynamics, clearance, reward, 10 Hz depth rendering with noise, frame stacking, and the partial
resets of the envs that finished) under uniform random actions, after ``--warmup`` steps. The
table reports the median over ``--repeats`` of env-steps/s = N * steps / seconds, the median time
per batched step, the share of steps with at least one reset, and, for reference, the rate of the
renderer alone (``camera.render`` of all N, frames/s). Target on one GPU: >= 100,000 env-steps/s
at N = 4096, medium density.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from sacfae.envs import ForestNavEnv
from sacfae.envs.camera import ACCELS


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--device", default="cpu")
    p.add_argument("--sizes", type=int, nargs="+", default=[1, 4, 16])
    p.add_argument("--density", default="medium")
    p.add_argument("--styles", nargs="+", default=["wild"], choices=("wild", "sparse"),
                   help="forest style(s) to time, side by side (wild: the default forests; sparse: earlier releases)")
    p.add_argument("--steps", type=int, default=20, help="timed steps per repeat")
    p.add_argument("--warmup", type=int, default=4)
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--accel", nargs="+", default=["bins"], choices=ACCELS,
                   help="depth camera acceleration(s) to time, side by side (NavConfig.camera.accel)")
    p.add_argument("--no-validate", action="store_true",
                   help="validate_actions=False (no per-step host sync for the action check)")
    p.add_argument("--profile", action="store_true",
                   help="after timing, profile --steps more steps of the largest size (PyTorch profiler: "
                        "top ops by self device and host time; cProfile: top Python functions)")
    return p.parse_args(argv)


def sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def bench_one(n: int, args, accel: str = "bins", style: str = "wild") -> dict:
    try:
        density = float(args.density)
    except ValueError:
        density = args.density
    env = ForestNavEnv(n, device=args.device, seed=0, validate_actions=not args.no_validate, camera={"accel": accel}, forest={"style": style, "density": density})
    dev = env.device
    gen = torch.Generator(device=dev).manual_seed(0)
    td = env.reset()
    total = args.warmup + args.steps * args.repeats
    actions = torch.rand(total, n, 4, generator=gen, device=dev) * 2 - 1
    i = 0
    for _ in range(args.warmup):
        td["action"] = actions[i]
        _, td = env.step_and_maybe_reset(td)
        i += 1
    times, resets = [], []
    for _ in range(args.repeats):
        reset_steps = torch.zeros((), device=dev)
        sync(dev)
        t0 = time.perf_counter()
        for _ in range(args.steps):
            td["action"] = actions[i]
            out, td = env.step_and_maybe_reset(td)
            reset_steps += out["next", "done"].any()
            i += 1
        sync(dev)
        times.append(time.perf_counter() - t0)
        resets.append(float(reset_steps) / args.steps)
    render_times = []
    pos, quat = env.drone.pos.contiguous(), env.camera_quat.contiguous()
    buf = torch.empty(n, env.config.camera.height, env.config.camera.width, device=dev)
    env.camera.render(pos, quat, out=buf)
    for _ in range(args.repeats):
        sync(dev)
        t0 = time.perf_counter()
        for _ in range(args.steps):
            env.camera.render(pos, quat, out=buf)
        sync(dev)
        render_times.append(time.perf_counter() - t0)
    if args.profile and n == max(args.sizes):
        profile_steps(env, td, actions[:args.steps].clone(), args.steps, dev)
    t = statistics.median(times)
    return {"N": n, "style": style, "accel": accel, "steps_per_s": n * args.steps / t, "ms_per_step": 1e3 * t / args.steps,
            "reset_share": statistics.median(resets),
            "render_fps": n * args.steps / statistics.median(render_times)}


def profile_steps(env, td, actions, steps: int, dev: torch.device) -> None:
    """Where an env step's time goes: the PyTorch profiler's top ops and cProfile's top functions."""
    import cProfile
    import io
    import pstats

    from torch.profiler import ProfilerActivity, profile

    activities = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if dev.type == "cuda" else [])
    host = cProfile.Profile()
    sync(dev)
    with profile(activities=activities) as prof:
        host.enable()
        for i in range(steps):
            td["action"] = actions[i]
            _, td = env.step_and_maybe_reset(td)
        sync(dev)
        host.disable()
    sort = "self_cuda_time_total" if dev.type == "cuda" else "self_cpu_time_total"
    print(f"--- profile of {steps} steps, N = {env.batch_size[0]}: top ops by {sort}")
    print(prof.key_averages().table(sort_by=sort, row_limit=15, max_name_column_width=60))
    print(prof.key_averages().table(sort_by="self_cpu_time_total", row_limit=10, max_name_column_width=60))
    text = io.StringIO()
    pstats.Stats(host, stream=text).sort_stats("cumulative").print_stats(25)
    print("--- cProfile, cumulative (host)")
    print(text.getvalue())


def main(argv=None) -> None:
    args = parse_args(argv)
    device = torch.device(args.device)
    name = torch.cuda.get_device_name(device) if device.type == "cuda" else f"CPU ({torch.get_num_threads()} threads)"
    print(f"ForestNavEnv throughput on {name}, density {args.density}, {args.steps} steps x "
          f"{args.repeats} repeats (median), validate_actions={not args.no_validate}")
    rows = [bench_one(n, args, accel, style) for n in args.sizes for style in args.styles for accel in args.accel]
    print("| N | style | camera accel | env-steps/s | ms / batched step | steps with a reset | render only (frames/s) |")
    print("|---:|---|---|---:|---:|---:|---:|")
    for r in rows:
        print(f"| {r['N']} | {r['style']} | {r['accel']} | {r['steps_per_s']:,.0f} | {r['ms_per_step']:.2f} | {r['reset_share']:.0%} | "
              f"{r['render_fps']:,.0f} |")


if __name__ == "__main__":
    main()
