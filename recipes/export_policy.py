"""Export the deployable policy (encoder + actor mean action) and time it on one CPU core.

    python recipes/export_policy.py --checkpoint runs/<run> --output runs/<run>_export   # a trained policy
    python recipes/export_policy.py --output runs/export            # FAE, fresh weights (latency only)
    python recipes/export_policy.py --encoder rae --formats torchscript

With ``--checkpoint`` the run's kept policy is exported (its image size and networks); without,
the encoder and actor are built from shapes (the weights do not change the latency). Writes
``policy.pt`` (TorchScript) and, when the ``export`` extra is installed (``pip install -e
".[export]"``), ``policy.onnx``; checks that each export reproduces the eager deterministic action
(max abs error <= 1e-5), and reports the latency of one action (batch 1) with
``torch.set_num_threads(1)`` / onnxruntime on one thread: the drone's budget is one action per
control step, 20 Hz (docs/DESIGN.md §2), and the paper's target is above 15 Hz.
"""

from __future__ import annotations

import argparse
import importlib.util
import warnings
from pathlib import Path

import torch
from tensordict import TensorDict
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, set_exploration_type

from sacfae.cli import Parser, check_output_path
from sacfae.envs.dynamics import DynamicsConfig
from sacfae.envs.nav_config import CameraConfig
from sacfae.envs.navigation import ACTION_DIM, STATE_DIM
from sacfae.modules import ENCODERS, make_actor, make_detach_module, make_encoder_module
from sacfae.modules.export import (
    EXPORT_FORMATS,
    DeterministicPolicy,
    export_policy,
    load_exported,
    measure_latency,
)

SUFFIX = {"onnx": ".onnx", "torchscript": ".pt"}


HAVE_ONNX = all(importlib.util.find_spec(m) is not None for m in ("onnx", "onnxruntime"))


def parse_args(argv=None) -> argparse.Namespace:
    p = Parser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--checkpoint", type=Path, default=None, help="a run folder or checkpoint file to export")
    p.add_argument("--encoder", default="fae", choices=ENCODERS, help="without --checkpoint: the encoder to build")
    p.add_argument("--variant", default=None, help="FAE variant: paper (default) or release")
    p.add_argument("--output", type=Path, default=Path("runs/export"), help="folder for policy.pt / policy.onnx")
    p.add_argument("--formats", nargs="+", default=None, choices=EXPORT_FORMATS,
                   help="default: torchscript, and onnx when the export extra is installed")
    cam = CameraConfig()
    p.add_argument("--in-shape", type=int, nargs=3, default=[cam.frame_stack, cam.height, cam.width],
                   metavar=("C", "H", "W"))
    p.add_argument("--state-dim", type=int, default=STATE_DIM)
    p.add_argument("--warmup", type=int, default=20)
    p.add_argument("--repeats", type=int, default=200)
    args = p.parse_args(argv)
    if args.formats is None:
        args.formats = ["torchscript"] + (["onnx"] if HAVE_ONNX else [])
    elif "onnx" in args.formats and not HAVE_ONNX:
        p.error('--formats onnx needs the export extra: pip install -e ".[export]"')
    if args.checkpoint is not None and not args.checkpoint.exists():
        p.error(f"--checkpoint {args.checkpoint}: no such run folder or file")
    try:
        check_output_path(args.output)
    except ValueError as err:
        p.error(str(err))
    if args.checkpoint is not None:
        from sacfae.checkpoint import CheckpointError, load_policy

        try:  # before anything is written: a truncated or foreign file is one line
            args.policy = load_policy(args.checkpoint)
        except CheckpointError as err:
            p.error(f"--checkpoint: {err}")
    return args


def _modules(args):
    """(encoder, actor, in_shape, state_dim, name): from the checkpoint, or built from shapes."""
    if args.checkpoint is not None:
        policy = args.policy
        encoder, _, actor = policy.policy  # encoder -> detach -> actor
        specs_shape = tuple(encoder.module.net.in_shape)
        return encoder.eval(), actor, specs_shape, actor.module[0].module.measurement.in_dim, str(args.checkpoint)
    in_shape = tuple(args.in_shape)
    kw = {"variant": args.variant} if args.variant else {}
    encoder = make_encoder_module(args.encoder, in_shape, **kw)
    # The default command ranges (docs/DESIGN.md §3): vx, vy, vz [m/s], yaw rate [rad/s]
    (vx_lo, vx_hi), vy, vz, yaw = DynamicsConfig().command_limits()
    spec = Bounded(low=torch.tensor([vx_lo, -vy, -vz, -yaw]), high=torch.tensor([vx_hi, vy, vz, yaw]),
                   shape=(ACTION_DIM,))
    actor = make_actor(encoder.module.net.feature_dim, args.state_dim, spec)
    with torch.no_grad():  # give BatchNorm non-trivial running statistics
        encoder(TensorDict({"depth": torch.rand(16, *in_shape)}, [16]))
    return encoder.eval(), actor, in_shape, args.state_dim, f"{args.encoder} encoder (fresh weights)"


def main(argv=None) -> None:
    args = parse_args(argv)
    torch.set_num_threads(1)  # one core, as on the drone's companion computer
    torch.manual_seed(0)
    encoder, actor, in_shape, state_dim, name = _modules(args)
    args.state_dim = state_dim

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
            path = export_policy(encoder, actor, args.output / f"policy{SUFFIX[fmt]}", fmt)
            policy = load_exported(path, threads=1)
        err = (policy(depth, state) - eager_action).abs().max().item()
        status = "ok" if err <= 1e-5 else "MISMATCH"
        print(f"{fmt:<12} {path}  max |action - eager| = {err:.2e}  ({status})")
        if err > 1e-5:
            raise SystemExit(f"exported {fmt} policy differs from the eager one by {err:.2e}")
        results[fmt] = measure_latency(policy, one, args.warmup, args.repeats)

    print(f"\n{name} + actor, input {in_shape}, batch 1, 1 CPU thread, "
          f"median of {args.repeats} after {args.warmup} warm-up")
    print(f"{'runtime':<14}{'median ms':>11}{'p90 ms':>9}{'actions/s':>11}")
    for name, r in results.items():
        print(f"{name:<14}{r['median_ms']:>11.2f}{r['p90_ms']:>9.2f}{1e3 / r['median_ms']:>11.0f}")


if __name__ == "__main__":
    main()
