"""Parameter counts and forward latency of every encoder (and decoder, actor, critic), one table.

    python recipes/bench_modules.py                                  # CPU, batch 1 and 16
    python recipes/bench_modules.py --device cuda --batch-sizes 1 256

Latency: median over ``--repeats`` timed forward passes after ``--warmup`` untimed ones, eval
mode, no autograd, CUDA synchronised after each call. Threads: PyTorch's default unless
``--threads`` is given. The default batch sizes are small because batch 256 of 4x120x160 takes
seconds per call on a laptop CPU; pass ``--batch-sizes 1 256`` for the training batch.
"""

from __future__ import annotations

import argparse

import torch

from sacfae.envs.nav_config import CameraConfig
from sacfae.envs.navigation import ACTION_DIM, STATE_DIM
from sacfae.modules import make_actor, make_critic, make_decoder, make_encoder
from sacfae.modules.export import measure_latency
from torchrl.data import Bounded

# bench name -> (factory name, extra kwargs)
MODELS = {
    "fae": ("fae", {}),
    "fae-release": ("fae", {"variant": "release"}),
    "rae": ("rae", {}),
    "cnn": ("cnn", {}),
    "vit": ("vit", {}),
}


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--device", default="cpu", help="torch device, e.g. cpu or cuda")
    p.add_argument("--batch-sizes", type=int, nargs="+", default=[1, 16])
    p.add_argument("--models", nargs="+", default=list(MODELS), choices=list(MODELS))
    cam = CameraConfig()
    p.add_argument("--in-shape", type=int, nargs=3, default=[cam.frame_stack, cam.height, cam.width],
                   metavar=("C", "H", "W"))
    p.add_argument("--feature-dim", type=int, default=384)
    p.add_argument("--state-dim", type=int, default=STATE_DIM)
    p.add_argument("--warmup", type=int, default=3)
    p.add_argument("--repeats", type=int, default=10)
    p.add_argument("--threads", type=int, default=None, help="torch.set_num_threads (CPU)")
    return p.parse_args()


def n_params(module: torch.nn.Module) -> int:
    return sum(p.numel() for p in module.parameters())


def main() -> None:
    args = parse_args()
    if args.threads is not None:
        torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    if device.type == "cuda" and not torch.cuda.is_available():
        raise SystemExit("--device cuda requested but torch.cuda.is_available() is False")
    sync = torch.cuda.synchronize if device.type == "cuda" else None
    in_shape, f = tuple(args.in_shape), args.feature_dim
    torch.manual_seed(0)

    rows = []  # (name, params, {batch: median ms})

    def bench(name, module, make_input):
        module = module.to(device).eval()
        lat = {}
        with torch.no_grad():
            for b in args.batch_sizes:
                inputs = make_input(b)
                r = measure_latency(module, inputs, args.warmup, args.repeats, sync)
                lat[b] = r["median_ms"]
        rows.append((name, n_params(module), lat))
        print(f"  measured {name}", flush=True)

    for name in args.models:
        kind, kw = MODELS[name]
        enc = make_encoder(kind, in_shape, f, **kw)
        bench(f"{name} encoder", enc, lambda b: (torch.rand(b, *in_shape, device=device),))
        dec = make_decoder(kind, in_shape, f, **kw)
        if dec is not None:
            bench(f"{name} decoder", dec, lambda b: (torch.rand(b, f, device=device) * 2 - 1,))
        del enc, dec

    spec = Bounded(low=-torch.ones(ACTION_DIM), high=torch.ones(ACTION_DIM), shape=(ACTION_DIM,))
    actor_net = make_actor(f, args.state_dim, spec).module[0].module
    bench("actor (MLP + meas.)", actor_net, lambda b: (
        torch.randn(b, f, device=device), torch.randn(b, args.state_dim, device=device)))
    q_net = make_critic(f, args.state_dim, ACTION_DIM).module
    bench("critic, one Q", q_net, lambda b: (
        torch.randn(b, f, device=device), torch.randn(b, args.state_dim, device=device),
        torch.rand(b, 4, device=device)))

    dev_name = torch.cuda.get_device_name(device) if device.type == "cuda" else "cpu"
    print(f"\ninput {in_shape}, feature_dim {f}, device {dev_name}, torch threads "
          f"{torch.get_num_threads()}, median of {args.repeats} after {args.warmup} warm-up")
    head = f"{'module':<22}{'params':>13}" + "".join(f"{f'B={b} ms':>12}" for b in args.batch_sizes)
    print(head)
    print("-" * len(head))
    for name, params, lat in rows:
        print(f"{name:<22}{params:>13,}" + "".join(f"{lat[b]:>12.2f}" for b in args.batch_sizes))


if __name__ == "__main__":
    main()
