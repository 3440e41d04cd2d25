"""How much of a forest does a small depth image miss between its rays? (``CameraConfig.supersample``)

Hovering cameras at random poses in seeded forests (level, 1.5 m up, random heading, inside the
forest) are rendered at ``--width``×``--height`` with one ray per pixel and with ``s × s`` rays per
pixel (each pixel the nearest of its rays), for each ``--supersample`` s. Only the rows above the
horizon are counted, so the ground plays no part. The finest setting is the reference:

- ``near_pixels``: share of those pixels whose nearest obstacle (in the finest image) lies within
  ``--range`` metres;
- ``missed``: of those, the share a setting reads more than 1.5× farther than the finest one
  (the obstacle fell between its rays);
- ``render_ms``: process CPU time per batched render of the ``--envs`` cameras.

Writes ``--json`` (with the command and git commit) and prints a table.

    python recipes/measure_aliasing.py --json results/aliasing/medium_32x24.json    # ~1 min, CPU
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import torch

from sacfae.envs import CameraConfig, DepthCamera, Scene
from sacfae.envs.forest_config import DENSITY_NAMES
from sacfae.table2_stages import git_commit


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--density", default="medium", help=f"forest density: one of {', '.join(DENSITY_NAMES)}")
    p.add_argument("--width", type=int, default=32, help="image width (px)")
    p.add_argument("--height", type=int, default=24, help="image height (px)")
    p.add_argument("--supersample", default="1,2,3,5", help="comma-separated rays per pixel side; 1 is always added")
    p.add_argument("--envs", type=int, default=64, help="forests (one camera each)")
    p.add_argument("--poses", type=int, default=8, help="random poses per forest")
    p.add_argument("--range", type=float, default=6.0, help="obstacles nearer than this count (m)")
    p.add_argument("--seed", type=int, default=0, help="forest and pose seed")
    p.add_argument("--json", type=Path, default=None, help="write the figures here (refuses an existing file)")
    args = p.parse_args(argv)
    if args.density not in DENSITY_NAMES:
        p.error(f"--density {args.density!r}: accepted densities are {', '.join(DENSITY_NAMES)}")
    try:
        factors = sorted({1, *(int(s) for s in args.supersample.split(",") if s.strip())})
    except ValueError:
        p.error(f"--supersample {args.supersample!r}: expected comma-separated integers >= 1, e.g. 1,2,5")
    if factors[0] < 1 or len(factors) < 2:
        p.error(f"--supersample {args.supersample!r}: expected integers >= 1 and at least one above 1, e.g. 2,5")
    for name in ("width", "height", "envs", "poses"):
        if getattr(args, name) < 1:
            p.error(f"--{name} {getattr(args, name)}: expected an integer >= 1")
    if not 0.0 < args.range <= CameraConfig().far:
        p.error(f"--range {args.range}: expected a distance in (0, {CameraConfig().far}] m")
    if args.json is not None and args.json.exists():
        p.error(f"--json {args.json}: the file exists; choose another path or remove it")
    args.factors = factors
    return args


def random_poses(scene: Scene, gen: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """Level camera poses 1.5 m up at random points of the forest's inner square, random headings."""
    n, half = scene.num_envs, 15.0
    xy = (torch.rand(n, 2, generator=gen) * 2 - 1) * half
    pos = torch.cat([xy, torch.full((n, 1), 1.5)], 1)
    yaw = torch.rand(n, generator=gen) * 2 * torch.pi
    zero = torch.zeros_like(yaw)
    return pos, torch.stack([torch.cos(yaw / 2), zero, zero, torch.sin(yaw / 2)], 1)


def measure(args) -> dict:
    torch.set_num_threads(1)
    scene = Scene.forest(args.envs, args.density, seed=args.seed)
    gen = torch.Generator().manual_seed(args.seed)
    cams = {s: DepthCamera(scene, CameraConfig(width=args.width, height=args.height, supersample=s), validate=False)
            for s in args.factors}
    finest = args.factors[-1]
    rows = args.height // 2  # above the horizon of a level camera: no ground
    near = {s: 0 for s in cams}
    missed = {s: 0 for s in cams}
    seconds = {s: 0.0 for s in cams}
    total = 0
    for _ in range(args.poses):
        pos, quat = random_poses(scene, gen)
        images = {}
        for s, cam in cams.items():
            t = time.process_time()
            images[s] = cam.render(pos, quat)[:, :rows]
            seconds[s] += time.process_time() - t
        ref = images[finest]
        obstacle = ref < args.range
        total += obstacle.numel()
        for s, image in images.items():
            near[s] += int(obstacle.sum())
            missed[s] += int((obstacle & (image > 1.5 * ref)).sum())
    return {
        "density": args.density, "width": args.width, "height": args.height, "envs": args.envs,
        "poses_per_env": args.poses, "range_m": args.range, "seed": args.seed, "reference_supersample": finest,
        "rows_counted": rows,
        "settings": [{"supersample": s, "rays_per_frame": args.width * args.height * s * s,
                      "near_pixels": near[s] / total, "missed": missed[s] / max(near[s], 1),
                      "render_ms": 1e3 * seconds[s] / args.poses} for s in args.factors],
    }


def main(argv=None) -> int:
    args = parse_args(argv)
    result = measure(args)
    print(f"{args.density} forest, {args.width}x{args.height}, {args.envs} cameras x {args.poses} poses, "
          f"rows above the horizon, obstacles within {args.range:g} m of the s={result['reference_supersample']} image:")
    print(f"{'supersample':>11} {'rays/frame':>10} {'missed':>7} {'render ms':>9}")
    for row in result["settings"]:
        print(f"{row['supersample']:>11} {row['rays_per_frame']:>10} {row['missed']:>7.3f} {row['render_ms']:>9.2f}")
    if args.json is not None:
        command = ["python", "recipes/measure_aliasing.py", *(sys.argv[1:] if argv is None else argv)]
        result["provenance"] = {"command": " ".join(command), **git_commit(),
                                "torch": torch.__version__, "threads": torch.get_num_threads()}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
