"""Export the deployable policy (encoder + actor mean action) and time it on one CPU core.

    python recipes/export_policy.py --out runs/export            # FAE, fresh weights
    python recipes/export_policy.py --encoder rae --formats onnx

Builds the encoder and actor from shapes (the weights do not change the latency; for a trained
policy, rebuild the modules from a checkpoint and call ``sacfae.modules.export.export_policy``),
writes ``policy.onnx`` / ``policy.pt``, checks that each export reproduces the eager
deterministic action (max abs error <= 1e-5), and reports the latency of one action (batch 1)
with ``torch.set_num_threads(1)`` / onnxruntime on one thread: the drone's budget is one action
per control step, 20 Hz (SPEC §2), and the paper's target is above 15 Hz.
"""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

import torch
from tensordict import TensorDict
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, set_exploration_type

from sacfae.modules import ENCODERS, make_actor, make_detach_module, make_encoder_module
from sacfae.modules.export import (
    EXPORT_FORMATS,
    DeterministicPolicy,
    export_policy,
    load_exported,
    measure_latency,
)

SUFFIX = {"onnx": ".onnx", "torchscript": ".pt"}


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--encoder", default="fae", choices=ENCODERS)
    p.add_argument("--variant", default=None, help="FAE variant: paper (default) or release")
    p.add_argument("--out", type=Path, default=Path("runs/export"))
    p.add_argument("--formats", nargs="+", default=list(EXPORT_FORMATS), choices=EXPORT_FORMATS)
    p.add_argument("--in-shape", type=int, nargs=3, default=[4, 120, 160], metavar=("C", "H", "W"))
    p.add_argument("--state-dim", type=int, default=9)
    p.add_argument("--warmup", type=int, default=20)
    p.add_argument("--repeats", type=int, default=200)
    return p.parse_args()


def main() -> None:
    args = parse_args()
    torch.set_num_threads(1)  # one core, as on the drone's companion computer
    torch.manual_seed(0)
    in_shape = tuple(args.in_shape)
    kw = {"variant": args.variant} if args.variant else {}
    encoder = make_encoder_module(args.encoder, in_shape, **kw)
    # SPEC §3 command ranges for k = 1: vx, vy, vz [m/s], yaw rate [rad/s]
    spec = Bounded(low=torch.tensor([-0.6, -2.0, -2.0, -1.6]),
                   high=torch.tensor([3.0, 2.0, 2.0, 1.6]), shape=(4,))
    actor = make_actor(encoder.module.net.feature_dim, args.state_dim, spec)
    with torch.no_grad():  # give BatchNorm non-trivial running statistics
        encoder(TensorDict({"depth": torch.rand(16, *in_shape)}, [16]))
    encoder.eval()

    depth, state = torch.rand(8, *in_shape), torch.randn(8, args.state_dim)
    td = TensorDict({"depth": depth, "state": state}, [8])
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        actor(make_detach_module()(encoder(td)))
    eager_action = td["action"]

    one = (depth[:1], state[:1])
    eager = DeterministicPolicy(encoder, actor)
    with torch.no_grad():
        results = {"eager torch": measure_latency(eager, one, args.warmup, args.repeats)}
    for fmt in args.formats:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the tracing exporters announce their deprecation
            path = export_policy(encoder, actor, args.out / f"policy{SUFFIX[fmt]}", fmt)
            policy = load_exported(path, threads=1)
        err = (policy(depth, state) - eager_action).abs().max().item()
        status = "ok" if err <= 1e-5 else "MISMATCH"
        print(f"{fmt:<12} {path}  max |action - eager| = {err:.2e}  ({status})")
        if err > 1e-5:
            raise SystemExit(f"exported {fmt} policy differs from the eager one by {err:.2e}")
        results[fmt] = measure_latency(policy, one, args.warmup, args.repeats)

    print(f"\n{args.encoder} encoder + actor, input {in_shape}, batch 1, 1 CPU thread, "
          f"median of {args.repeats} after {args.warmup} warm-up")
    print(f"{'runtime':<14}{'median ms':>11}{'p90 ms':>9}{'actions/s':>11}")
    for name, r in results.items():
        print(f"{name:<14}{r['median_ms']:>11.2f}{r['p90_ms']:>9.2f}{1e3 / r['median_ms']:>11.0f}")


if __name__ == "__main__":
    main()
