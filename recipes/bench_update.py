"""Gradient updates per second of exactly the trainer's update, for any preset, beside its variants
and, optionally, beside the same update of another checkout (side by side, interleaved).

One update = ``replay.sample()`` from the on-device replay, the loss forward (encoder, target
encoder, twin Q, actor, α, reconstruction), one backward of the summed loss, one Adam step and the
target-updater step: what ``sacfae.trainer.Trainer.update`` runs ``optim.updates_per_episode``
times per finished episode, built by the same builders from the preset's config (networks, batch,
replay capacity, ``train.threads``) and an env of the preset (for its specs). The replay holds
random transitions of the env's shapes (the cost of an update does not depend on the values).

Variants: ``fused`` (the trainer's default: ``SACFAELoss.fused_forward``), ``reference`` (the same
maths through stock TorchRL ``SACLoss``, ``SACFAELoss.reference_forward``), ``compile``
(``torch.compile`` of the fused loss; backward and step stay eager), ``cudagraph`` (the whole step
as one CUDA graph, CUDA only) and ``compile+cudagraph``; each in fp32 and under bf16 autocast. A
variant that fails is reported and skipped.

``--baseline-python PY``: also measure the trainer's update of the checkout that ``PY``'s sacfae
comes from (e.g. a venv over a git worktree of an older commit: ``git worktree add
../sacfae-1ca1fdb 1ca1fdb``, a venv with ``pip install --no-deps -e ../sacfae-1ca1fdb``). Each measurement runs in its own
process; the rounds alternate baseline and current (``--rounds``), so both see the same machine
load, and the summary gives the median ratio. Times are CPU time of the process (``--clock
process``, default on CPU: robust on a shared machine) or wall time (``--clock wall``)::

    python recipes/bench_update.py --preset laptop --variants fused-fp32,reference-fp32
    python recipes/bench_update.py --preset laptop --baseline-python <venv>/bin/python --rounds 5
    python recipes/bench_update.py --preset paper --device cuda --batch-size 256 --repeats 200 --variants all

Prints one line per measurement and a JSON summary (``--json FILE`` writes it too).
"""

from __future__ import annotations

import os

# Before torch loads OpenMP: spinning idle OpenMP threads slow CPU updates ~15x on a shared,
# oversubscribed machine (measured); passive waiting costs nothing when the cores are free.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import argparse  # noqa: E402
import json  # noqa: E402
import statistics  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
import traceback  # noqa: E402

MODES = ("fused", "reference", "compile", "cudagraph", "compile+cudagraph")
VARIANTS = tuple(f"{mode}-{dtype}" for mode in MODES for dtype in ("fp32", "bf16"))
BASELINE = "trainer"
"""The variant a ``--baseline-python`` checkout runs: its trainer's own update, whatever it is."""


def fake_transitions(n: int, specs, device):
    """Random transitions with the env's shapes (the update's cost does not depend on values)."""
    import torch
    from tensordict import TensorDict

    def depth():
        return torch.rand(n, *specs.depth_shape, device=device)

    def state():
        return torch.randn(n, specs.state_dim, device=device)

    flag = torch.zeros(n, 1, dtype=torch.bool, device=device)
    return TensorDict({
        "depth": depth(), "state": state(),
        "action": torch.rand(n, len(specs.action_low), device=device) * 2 - 1,
        "next": {"depth": depth(), "state": state(), "reward": torch.randn(n, 1, device=device),
                 "done": flag, "terminated": flag.clone()},
    }, [n], device=device)


def measure(preset: str, variant: str, device: str, batch_size: int | None, repeats: int, warmup: int,
            clock: str, overrides: dict, profile: int = 0) -> dict:
    """Updates/s of one variant. Uses only builders every sacfae version since 0.2 has, so that a
    baseline checkout runs the same function (``variant="trainer"``: its trainer's update).
    ``profile > 0``: then that many more updates under the PyTorch profiler (:func:`op_profile`)."""
    import torch

    from sacfae.builders import (build_agent, build_env, build_loss, build_optimizer, build_replay,
                                 build_target_updater, env_specs)
    from sacfae.config import make_config
    from sacfae.trainer import make_update_step

    mode, _, dtype = variant.partition("-")
    cudagraphs = "cudagraph" in mode
    settings = dict(overrides)
    if batch_size:
        settings["optim.batch_size"] = batch_size
    if cudagraphs:
        settings["train.cudagraphs"] = True
    cfg = make_config(preset, settings)
    if cfg.train.threads:
        torch.set_num_threads(cfg.train.threads)
    dev = torch.device(device)
    torch.manual_seed(0)
    env = build_env(cfg, dev, num_envs=1)
    specs = env_specs(env, cfg.model.normalize_state)
    loss = build_loss(cfg, build_agent(cfg, specs, dev))
    if mode == "reference":
        loss.fused = False  # SACFAELoss.forward then takes the stock-SACLoss path
    updater = build_target_updater(cfg, loss)
    optimizer = build_optimizer(cfg, loss)
    replay = build_replay(cfg, dev)
    fill = min(cfg.replay.capacity, max(4 * cfg.optim.batch_size, 4096))
    replay.extend(fake_transitions(fill, specs, dev))
    step = make_update_step(loss, optimizer, compile=mode.startswith("compile"), cudagraphs=cudagraphs,
                            autocast="bf16" if dtype == "bf16" else "none")
    loss.train()

    def update():
        step(replay.sample())
        updater.step()

    for _ in range(warmup):
        update()
    tick = time.process_time if clock == "process" else time.perf_counter
    if dev.type == "cuda":
        torch.cuda.synchronize()
    start = tick()
    for _ in range(repeats):
        update()
    if dev.type == "cuda":
        torch.cuda.synchronize()
    rate = repeats / (tick() - start)
    result = {"variant": variant, "updates_per_s": rate, "batch_size": cfg.optim.batch_size,
              "samples_per_s": rate * cfg.optim.batch_size, "threads": torch.get_num_threads(),
              "depth_shape": list(specs.depth_shape), "clock": clock}
    if profile:
        result["profile"] = op_profile(update, profile, cuda=dev.type == "cuda")
    return result


OP_GROUPS = {
    "convolution": ("conv", "mkldnn_convolution", "convolution_backward", "slow_conv"),
    "matrix product": ("aten::mm", "aten::addmm", "aten::bmm", "aten::baddbmm", "aten::matmul"),
    "copy": ("aten::copy_", "aten::clone", "aten::contiguous"),
    "batch norm": ("batch_norm",),
    "optimizer": ("Optimizer.", "_fused_adam"),
}
"""Op-name fragments of the groups that :func:`op_profile` sums (the first group that matches)."""


def op_profile(update, n: int, *, cuda: bool) -> dict:
    """Self time by op over ``n`` updates under ``torch.profiler``, per update: the top ops, the
    share of each :data:`OP_GROUPS` group, the aten ops per update, and the 2-D convolutions'
    forward multiply-adds and rate (the profiler's FLOP count of ``aten::conv2d`` over its total
    time; it counts no transposed convolutions, so a decoder's are outside the figure), and the
    copies with the largest self time by input shape (which tensors they move). Times are the
    profiler's wall times: on a shared machine the shares hold, the rate is a lower bound. On
    CUDA they are host times, and no rate is given. The "convolution" group holds the kernels
    and their dispatch wrappers (``aten::_convolution``)."""
    from torch.profiler import ProfilerActivity, profile

    with profile(activities=[ProfilerActivity.CPU], with_flops=True, record_shapes=True) as prof:
        for _ in range(n):
            update()
    events = [e for e in prof.key_averages() if not e.key.startswith("ProfilerStep")]
    total = sum(e.self_cpu_time_total for e in events) or 1.0
    groups = dict.fromkeys(OP_GROUPS, 0.0)
    for e in events:
        for name, fragments in OP_GROUPS.items():
            if any(f in e.key for f in fragments):
                groups[name] += e.self_cpu_time_total
                break
    conv = [e for e in events if e.key == "aten::conv2d"]
    conv_macs = sum(e.flops for e in conv) / 2
    conv_us = sum(e.cpu_time_total for e in conv)
    top = sorted(events, key=lambda e: -e.self_cpu_time_total)[:15]
    copies = sorted((e for e in prof.key_averages(group_by_input_shape=True) if e.key == "aten::copy_"),
                    key=lambda e: -e.self_cpu_time_total)[:6]
    return {
        "updates": n,
        "self_ms_per_update": total / n / 1e3,
        "aten_ops_per_update": sum(e.count for e in events if e.key.startswith("aten::")) / n,
        "group_share": {k: v / total for k, v in groups.items()},
        "top_ops": [{"op": e.key, "share": e.self_cpu_time_total / total,
                     "self_ms_per_update": e.self_cpu_time_total / n / 1e3, "calls_per_update": e.count / n}
                    for e in top],
        "top_copies": [{"shapes": str(e.input_shapes), "share": e.self_cpu_time_total / total,
                        "calls_per_update": e.count / n} for e in copies],
        "conv2d_macs_per_update": conv_macs / n,
        # On CUDA the profiler's times are host launch times: a rate from them means nothing.
        "conv2d_gmacs_per_s": conv_macs / conv_us / 1e3 if conv_us and not cuda else None,
        "host_times": cuda,
    }


def _worker(args) -> None:
    """One measurement in this process; prints its JSON (what the parent reads)."""
    try:
        result = measure(args.preset, args.worker, args.device, args.batch_size, args.repeats, args.warmup,
                         args.clock, dict(s.split("=", 1) for s in args.set), **(
                             {"profile": args.profile} if args.profile else {}))
    except Exception as err:  # the parent reports it
        result = {"variant": args.worker, "error": f"{type(err).__name__}: {str(err)[:300]}"}
        if args.traceback:
            traceback.print_exc()
    result.update(_checkout())
    print("RESULT " + json.dumps(result), flush=True)


def _checkout() -> dict:
    """The git commit of the sacfae checkout this process measured (None outside a git checkout)."""
    import sacfae

    root = os.path.dirname(os.path.dirname(os.path.abspath(sacfae.__file__)))
    try:
        commit = subprocess.run(["git", "-C", root, "rev-parse", "HEAD"], capture_output=True, text=True,
                                timeout=10).stdout.strip() or None
        dirty = bool(subprocess.run(["git", "-C", root, "status", "--porcelain", "--untracked-files=no"],
                                    capture_output=True, text=True, timeout=10).stdout.strip())
    except (OSError, subprocess.SubprocessError):
        commit, dirty = None, None
    return {"commit": commit, "dirty": dirty}


def _run(python: str, variant: str, args, profile: int = 0) -> dict:
    argv = [python, os.path.abspath(__file__), "--worker", variant, "--preset", args.preset, "--device", args.device,
            "--repeats", str(args.repeats), "--warmup", str(args.warmup), "--clock", args.clock]
    if profile:
        argv += ["--profile", str(profile)]
    if args.batch_size:
        argv += ["--batch-size", str(args.batch_size)]
    for s in args.set:
        argv += ["--set", s]
    if args.traceback:
        argv.append("--traceback")
    # Run from a neutral folder so that ``python``'s own sacfae is imported, not this checkout's.
    out = subprocess.run(argv, capture_output=True, text=True, cwd="/")
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("RESULT ")]
    if not lines:
        return {"variant": variant, "error": f"exit {out.returncode}: {out.stderr.strip()[-300:]}"}
    return json.loads(lines[-1][len("RESULT "):])


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", default="laptop", help="training preset whose update is measured (default laptop)")
    parser.add_argument("--device", default="cpu", help="cpu or cuda[:i] (default cpu)")
    parser.add_argument("--batch-size", type=int, default=None, help="default: the preset's")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="config override (repeatable), e.g. model.encoder=rae")
    parser.add_argument("--repeats", type=int, default=None, help="timed updates per measurement (CPU 200, CUDA 200)")
    parser.add_argument("--warmup", type=int, default=None, help="untimed updates first (CPU 20, CUDA 20: "
                        ">= the CUDA graph's 5 warm-up calls)")
    parser.add_argument("--variants", default="fused-fp32,reference-fp32",
                        help=f"comma-separated subset of {','.join(VARIANTS)}, or 'all'")
    parser.add_argument("--baseline-python", default=None,
                        help="interpreter of another checkout: its trainer's update is measured beside")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds of every measurement (default 3)")
    parser.add_argument("--clock", choices=("process", "wall"), default=None,
                        help="process CPU time (CPU default) or wall time (CUDA default)")
    parser.add_argument("--json", default=None, help="also write the summary to this file")
    parser.add_argument("--traceback", action="store_true", help="print the traceback of a variant that fails")
    parser.add_argument("--profile", type=int, default=0, metavar="N",
                        help="also profile N updates of each variant of this checkout in the first round "
                             "(torch.profiler: self time by op, op groups, forward convolution rate)")
    parser.add_argument("--worker", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    cuda = args.device.startswith("cuda")
    args.repeats = args.repeats or 200
    args.warmup = args.warmup or 20
    args.clock = args.clock or ("wall" if cuda else "process")
    if args.worker:
        return _worker(args)
    variants = VARIANTS if args.variants == "all" else tuple(v for v in args.variants.split(",") if v)
    for v in variants:
        if v not in VARIANTS:
            parser.error(f"unknown variant {v!r}; accepted: {', '.join(VARIANTS)}, all")
    if args.rounds < 1:
        parser.error(f"--rounds must be >= 1, got {args.rounds}")
    if args.profile < 0:
        parser.error(f"--profile must be >= 0 (0: no profile), got {args.profile}")
    runs = [(sys.executable, v) for v in variants if not ("cudagraph" in v and not cuda)]
    for v in variants:
        if "cudagraph" in v and not cuda:
            print(f"{v:24s} skipped: CUDA graphs need --device cuda", flush=True)
    if args.baseline_python:
        runs.insert(0, (args.baseline_python, BASELINE))
    results: dict[str, list[dict]] = {}
    for r in range(args.rounds):
        for python, variant in runs:
            name = f"baseline-{variant}" if python == args.baseline_python else variant
            baseline = python == args.baseline_python
            res = _run(python, variant, args, profile=args.profile if r == 0 and not baseline else 0)
            results.setdefault(name, []).append(res)
            if "error" in res:
                print(f"round {r + 1} {name:24s} FAILED: {res['error']}", flush=True)
            else:
                print(f"round {r + 1} {name:24s} {args.preset} batch {res['batch_size']:4d} on {args.device} "
                      f"({res['threads']} thread(s), {res['clock']} time): {res['updates_per_s']:8.2f} updates/s, "
                      f"{res['samples_per_s']:9.1f} samples/s", flush=True)
                if "profile" in res:
                    _print_profile(res["profile"])
    summary = {"preset": args.preset, "device": args.device, "repeats": args.repeats, "rounds": args.rounds,
               "clock": args.clock, "loadavg_1min_at_end": os.getloadavg()[0], "cpus": os.cpu_count(), "overrides": args.set, "measurements": results, "median": {}}
    for name, rs in results.items():
        ok = [x for x in rs if "error" not in x]
        if ok:
            summary["median"][name] = {"updates_per_s": statistics.median(x["updates_per_s"] for x in ok),
                                       "samples_per_s": statistics.median(x["samples_per_s"] for x in ok),
                                       "batch_size": ok[0]["batch_size"]}
    base = f"baseline-{BASELINE}"
    if base in summary["median"]:
        # Per round: current samples/s over the baseline's of the same round, then the median.
        ratios = {}
        for name, rs in results.items():
            if name == base:
                continue
            per_round = [x["samples_per_s"] / b["samples_per_s"] for x, b in zip(rs, results[base])
                         if "error" not in x and "error" not in b]
            if per_round:
                ratios[name] = {"median": statistics.median(per_round), "per_round": per_round}
        summary["samples_per_s_vs_baseline"] = ratios
        for name, ratio in ratios.items():
            print(f"{name:24s} samples/s = {ratio['median']:.2f}x the baseline's (median of "
                  f"{len(ratio['per_round'])} rounds: {', '.join(f'{x:.2f}' for x in ratio['per_round'])})")
    text = json.dumps(summary)
    print(text)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(summary, f, indent=2)
    return summary


def _print_profile(p: dict) -> None:
    shares = ", ".join(f"{k} {v:.0%}" for k, v in p["group_share"].items())
    rate = p["conv2d_gmacs_per_s"]
    print(f"    profile of {p['updates']} updates: {p['self_ms_per_update']:.1f} ms self time and "
          f"{p['aten_ops_per_update']:.0f} aten ops per update; {shares}; conv2d forward "
          f"{p['conv2d_macs_per_update'] / 1e6:.1f} M multiply-adds per update"
          + (f" at {rate:.1f} G/s" if rate else ""), flush=True)


if __name__ == "__main__":
    main()
