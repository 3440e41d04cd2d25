"""Reconstruction error of the FAE vs SAC-AE's RAE after the same short training on depth
stacks rendered from the project's forests (a measurement, not a test).

    python recipes/measure_reconstruction.py                        # CPU, small budget
    python recipes/measure_reconstruction.py --device cuda --train 4096 --steps 2000 --batch 128

Data: ``sacfae.envs.Scene.forest`` scenes (``--density``, seeded) seen by
``sacfae.envs.DepthCamera`` (160x120, 120 deg, z-depth, no sensor noise) from random collision-free
poses at flight altitude; each sample is a 4-frame stack at 10 Hz along a straight, constant-speed
flight segment (oldest frame first), normalised by far = 15 m like the policy's input (docs/DESIGN.md §2).
Train and test stacks come from different forests (different seeds).

Training: every model gets the same data order, batch size, number of Adam steps and learning
rate, and the plain mean-squared pixel error as its loss (no SAC-AE latent penalty, so only the
architectures differ); "train MSE" is the mean loss of the last 10 batches. Reported on the
held-out stacks: MSE of normalised depth, RMSE and MAE in metres, and, for scale, the error of
always predicting the training set's mean stack.
"""

from __future__ import annotations

import argparse
import math
import time

import torch

from sacfae.envs import CameraConfig, DepthCamera, DynamicsConfig, Scene
from sacfae.modules import make_decoder, make_encoder

MODELS = {"fae": ("fae", {}), "fae-release": ("fae", {"variant": "release"}), "rae": ("rae", {})}
CAMERA = CameraConfig()
# The env's frame stack and camera period (4 frames at 10 Hz, docs/DESIGN.md §2)
FRAMES, FRAME_DT = CAMERA.frame_stack, CAMERA.depth_period * DynamicsConfig().dt


def parse_args() -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--device", default="cpu")
    p.add_argument("--models", nargs="+", default=["fae", "rae"], choices=list(MODELS))
    p.add_argument("--density", default="medium", help="simple | medium | complex")
    p.add_argument("--envs", type=int, default=32, help="forests rendered side by side")
    p.add_argument("--train", type=int, default=512, help="training stacks")
    p.add_argument("--test", type=int, default=128, help="held-out stacks")
    p.add_argument("--steps", type=int, default=100, help="Adam steps per model")
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--lr", type=float, default=1e-3, help="SAC-AE's autoencoder learning rate")
    p.add_argument("--feature-dim", type=int, default=384)
    p.add_argument("--far", type=float, default=CAMERA.far)
    p.add_argument("--seed", type=int, default=0)
    return p.parse_args()


@torch.no_grad()
def render_stacks(count: int, num_envs: int, density: str, seed: int, far: float, device):
    """``count`` depth stacks (count, 4, H, W) in [0, 1] from ``num_envs`` forests of ``seed``."""
    scene = Scene.forest(num_envs, density, seed, device=device)
    camera = DepthCamera(scene, CameraConfig(far=far))
    gen = torch.Generator(device="cpu").manual_seed(seed)
    rounds = math.ceil(count / num_envs)
    stacks = []
    for _ in range(rounds):
        # Collision-free start: resample the envs whose camera is within 1 m of a surface.
        pos = torch.empty(num_envs, 3)
        bad = torch.ones(num_envs, dtype=torch.bool)
        for _ in range(50):
            n = int(bad.sum())
            if n == 0:
                break
            xy = (torch.rand(n, 2, generator=gen) * 2 - 1) * 20.0  # inside the goal circle
            z = 1.0 + 2.0 * torch.rand(n, 1, generator=gen)  # flight altitude 1-3 m
            pos[bad] = torch.cat([xy, z], 1)
            bad = scene.clearance(pos.to(device)).cpu() < 1.0
        yaw = (torch.rand(num_envs, generator=gen) * 2 - 1) * math.pi
        speed = 3.0 * torch.rand(num_envs, generator=gen)  # up to the paper's ~3 m/s
        quat = torch.stack([torch.cos(yaw / 2), 0 * yaw, 0 * yaw, torch.sin(yaw / 2)], 1)
        heading = torch.stack([torch.cos(yaw), torch.sin(yaw), 0 * yaw], 1)
        frames = []
        for k in range(FRAMES):
            p = pos + heading * (speed * k * FRAME_DT)[:, None]
            frames.append(camera.render(p.to(device).float(), quat.to(device).float()) / far)
        stacks.append(torch.stack(frames, 1))
    return torch.cat(stacks)[:count].clamp_(0.0, 1.0)


def train_and_measure(name, train, test, args, device) -> dict[str, float]:
    kind, kw = MODELS[name]
    torch.manual_seed(args.seed)  # same initial draw sequence and data order for every model
    in_shape = tuple(train.shape[1:])
    enc = make_encoder(kind, in_shape, args.feature_dim, **kw).to(device)
    dec = make_decoder(kind, in_shape, args.feature_dim, **kw).to(device)
    params = list(enc.parameters()) + list(dec.parameters())
    opt = torch.optim.Adam(params, lr=args.lr)
    order = torch.Generator(device="cpu").manual_seed(args.seed)
    sync = torch.cuda.synchronize if device.type == "cuda" else (lambda: None)
    enc.train(), dec.train()
    sync()
    t0 = time.perf_counter()
    losses = []
    for _ in range(args.steps):
        idx = torch.randint(len(train), (args.batch,), generator=order)
        x = train[idx]
        loss = torch.nn.functional.mse_loss(dec(enc(x)), x)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        losses.append(loss.detach())
    sync()
    step_ms = (time.perf_counter() - t0) / max(args.steps, 1) * 1e3
    enc.eval(), dec.eval()
    with torch.no_grad():
        err = torch.cat([dec(enc(xb)) - xb for xb in test.split(args.batch)])
    return {
        "params": sum(p.numel() for p in params),
        "train_mse": float(torch.stack(losses[-10:]).mean()),  # last 10 batches
        "test_mse": float(err.pow(2).mean()),
        "rmse_m": float(err.pow(2).mean().sqrt()) * args.far,
        "mae_m": float(err.abs().mean()) * args.far,
        "step_ms": step_ms,
    }


def main() -> None:
    args = parse_args()
    device = torch.device(args.device)
    t0 = time.perf_counter()
    train = render_stacks(args.train, args.envs, args.density, args.seed, args.far, device)
    test = render_stacks(args.test, args.envs, args.density, args.seed + 1000, args.far, device)
    print(f"rendered {len(train)} train / {len(test)} test stacks {tuple(train.shape[1:])} "
          f"({args.density} forests) in {time.perf_counter() - t0:.1f} s; "
          f"mean normalised depth {float(train.mean()):.3f}", flush=True)

    base = test - train.mean(0, keepdim=True)
    mean_row = {
        "params": 0,
        "train_mse": float("nan"),
        "test_mse": float(base.pow(2).mean()),
        "rmse_m": float(base.pow(2).mean().sqrt()) * args.far,
        "mae_m": float(base.abs().mean()) * args.far,
        "step_ms": 0.0,
    }
    rows = {"mean stack": mean_row}
    for name in args.models:
        rows[name] = train_and_measure(name, train, test, args, device)
        print(f"  trained {name}: test MSE {rows[name]['test_mse']:.5f}", flush=True)

    print(f"\n{args.steps} Adam steps, batch {args.batch}, lr {args.lr}, feature_dim "
          f"{args.feature_dim}, device {device}, seed {args.seed}")
    print(f"{'model':<13}{'params':>12}{'train MSE':>11}{'test MSE':>10}{'RMSE m':>9}{'MAE m':>8}"
          f"{'ms/step':>9}")
    for name, r in rows.items():
        print(f"{name:<13}{r['params']:>12,}{r['train_mse']:>11.5f}{r['test_mse']:>10.5f}"
              f"{r['rmse_m']:>9.3f}{r['mae_m']:>8.3f}{r['step_ms']:>9.1f}")


if __name__ == "__main__":
    main()
