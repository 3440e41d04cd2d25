"""Gradient updates per second of SAC_FAE with the paper's networks (Table 1) at batch 256.

One update = sample a batch from the on-device replay, SACFAELoss forward (encoder, target
encoder, twin Q, actor, α, reconstruction), one backward of the summed loss, one Adam step and
the target-updater step — what the trainer does 200 times per finished episode.

Variants (``sacfae.trainer.make_update_step``, exactly what the trainer runs): ``eager``,
``compile`` (``torch.compile`` of the loss computation; backward and step stay eager,
NOTES_LIBRARIES), ``cudagraph`` (the whole step replayed as one CUDA graph, capturable Adam; CUDA
only) and ``compile+cudagraph``; each in fp32 and under bf16 autocast. A variant that fails is
reported and skipped. CPU by default with a small batch and few repeats; on a GPU::

    python recipes/bench_update.py --device cuda --batch-size 256 --repeats 200 --variants all

Prints one line per variant and a JSON summary.
"""

from __future__ import annotations

import os

# Before torch loads OpenMP: spinning idle OpenMP threads slow CPU updates ~15x on a shared,
# oversubscribed machine (measured); passive waiting costs nothing when the cores are free.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

import argparse
import json
import time
import traceback

import torch  # noqa: E402
from tensordict import TensorDict

from sacfae.config import ENCODERS, make_config
from sacfae.builders import (EnvSpecs, build_agent, build_loss, build_optimizer, build_replay,
                             build_target_updater)
from sacfae.trainer import make_update_step

# Cheapest to set up first: a time limit that cuts the run short still reports the main ones.
VARIANTS = tuple(f"{mode}-{dtype}" for mode in ("eager", "cudagraph", "compile", "compile+cudagraph")
                 for dtype in ("fp32", "bf16"))


def fake_transitions(n: int, specs: EnvSpecs, device) -> TensorDict:
    """Random transitions with the env's shapes (the update's cost does not depend on values)."""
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


def bench(variant: str, encoder: str, device: torch.device, batch_size: int, repeats: int,
          warmup: int) -> float:
    mode, dtype = variant.rsplit("-", 1)
    cudagraphs = "cudagraph" in mode
    cfg = make_config("paper", {"model.encoder": encoder, "optim.batch_size": batch_size,
                                "replay.capacity": max(4 * batch_size, 1024),
                                "train.cudagraphs": cudagraphs})
    specs = EnvSpecs((4, 120, 160), 9, (-1.0,) * 4, (1.0,) * 4)
    torch.manual_seed(0)
    loss = build_loss(cfg, build_agent(cfg, specs, device))
    updater = build_target_updater(cfg, loss)
    optimizer = build_optimizer(cfg, loss)
    replay = build_replay(cfg, device)
    for _ in range(4):
        replay.extend(fake_transitions(cfg.replay.capacity // 4, specs, device))
    step = make_update_step(loss, optimizer, compile=mode.startswith("compile"),
                            cudagraphs=cudagraphs, autocast="bf16" if dtype == "bf16" else "none")
    loss.train()

    def update():
        step(replay.sample())
        updater.step()

    for _ in range(warmup):
        update()
    if device.type == "cuda":
        torch.cuda.synchronize()
    start = time.perf_counter()
    for _ in range(repeats):
        update()
    if device.type == "cuda":
        torch.cuda.synchronize()
    return repeats / (time.perf_counter() - start)


def main(argv=None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--device", default="cpu", help="cpu or cuda[:i] (default cpu)")
    parser.add_argument("--encoder", default="fae", choices=ENCODERS)
    parser.add_argument("--batch-size", type=int, default=None,
                        help="default 256 on CUDA, 32 on CPU")
    parser.add_argument("--repeats", type=int, default=None, help="default 100 on CUDA, 5 on CPU")
    parser.add_argument("--warmup", type=int, default=None,
                        help="default 20 on CUDA (>= the CUDA graph's 5 warm-up calls), 2 on CPU")
    parser.add_argument("--variants", default="eager-fp32,eager-bf16",
                        help=f"comma-separated subset of {','.join(VARIANTS)}, or 'all'")
    parser.add_argument("--traceback", action="store_true", help="print the traceback of a variant that fails")
    args = parser.parse_args(argv)
    device = torch.device(args.device)
    cuda = device.type == "cuda"
    batch = args.batch_size or (256 if cuda else 32)
    repeats = args.repeats or (100 if cuda else 5)
    warmup = args.warmup or (20 if cuda else 2)
    variants = VARIANTS if args.variants == "all" else tuple(args.variants.split(","))
    for v in variants:
        if v not in VARIANTS:
            parser.error(f"unknown variant {v!r}; accepted: {', '.join(VARIANTS)}, all")
    if cuda:
        torch.backends.cuda.matmul.allow_tf32 = True
        torch.backends.cudnn.allow_tf32 = True
        torch.backends.cudnn.benchmark = True
    results = {}
    for v in variants:
        if "cudagraph" in v and not cuda:
            print(f"{v:22s} skipped: CUDA graphs need --device cuda", flush=True)
            continue
        try:
            rate = bench(v, args.encoder, device, batch, repeats, warmup)
        except Exception as err:  # report and go on: one broken variant must not hide the rest
            print(f"{v:22s} FAILED: {type(err).__name__}: {str(err)[:300]}", flush=True)
            if args.traceback:
                traceback.print_exc()
            results[v] = None
            continue
        results[v] = rate
        print(f"{v:22s} {args.encoder} batch {batch:4d} on {device}: {rate:8.2f} updates/s",
              flush=True)
    summary = {"device": str(device), "encoder": args.encoder, "batch_size": batch,
               "repeats": repeats, "updates_per_s": results}
    print(json.dumps(summary))
    return summary


if __name__ == "__main__":
    main()
