"""Render a seeded forest: depth images from home along several headings and a top-down map.

Builds ``Scene.forest`` (docs/DESIGN.md §4) for one env with the goal on the circle of radius
``NavConfig.goal_radius`` at a seeded bearing, renders z-depth images (docs/DESIGN.md §2: 160x120, 120°
HFOV, 0.1-15 m) with :class:`~sacfae.envs.DepthCamera` from home at the flight altitude along
``--num-views`` evenly spaced headings (the first one faces the goal), and writes

- one PNG: the depth images (colour map and a colour bar in metres) beside a top-down map of the
  forest (obstacle footprints, canopies above the flight ceiling shaded, home, goal circle, goal,
  keep-out discs, the camera and its field-of-view wedges);
- the same forest as MJCF (``--mjcf``, default: the PNG's name with ``.xml``) for MuJoCo's
  viewer: ``python -m mujoco.viewer --mjcf=render_demo.xml``.

Usage::

    python recipes/render_demo.py --density medium --seed 0 --num-views 4 --output render_demo.png
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # file output only; never needs a display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from matplotlib import patches  # noqa: E402

from sacfae.cli import Parser, check_output_path  # noqa: E402
from sacfae.envs.camera import DepthCamera  # noqa: E402
from sacfae.envs.config_tree import ConfigError  # noqa: E402
from sacfae.envs.forest import DENSITY_NAMES, FOREST_STYLES, ForestConfig, forest_obstacle_count  # noqa: E402
from sacfae.envs.footprint import footprints  # noqa: E402
from sacfae.envs.geometry import GEOM_NONE, GeomType, yaw_quat  # noqa: E402
from sacfae.envs.nav_config import NavConfig  # noqa: E402
from sacfae.envs.scene import Scene  # noqa: E402
from sacfae.plotting import DEPTH_LABEL, show_depth  # noqa: E402

IMAGE_SUFFIXES = (".png", ".pdf", ".svg")
VIEW_COLOURS = ("#d62728", "#1f77b4", "#ff7f0e", "#9467bd", "#17becf", "#e377c2", "#8c564b", "#bcbd22")


def parse_args(argv=None) -> argparse.Namespace:
    parser = Parser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--density", default="medium",
                        help=f"forest density: one of {list(DENSITY_NAMES)} or obstacles per m^2")
    parser.add_argument("--style", default="wild", choices=sorted(FOREST_STYLES),
                        help="forest style: wild (clutter in the flight band, the default) or sparse (earlier releases)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the forest and the goal bearing")
    parser.add_argument("--num-views", type=int, default=4, help="headings rendered from home (1-8)")
    parser.add_argument("--output", default="render_demo.png",
                        help="image to write (.png, .pdf or .svg); a folder gets render_demo.png inside it")
    parser.add_argument("--mjcf", type=Path, default=None, help="MJCF to write (default: --output with .xml)")
    parser.add_argument("--device", default="cpu", help="torch device of the scene and the camera")
    args = parser.parse_args(argv)
    if not 1 <= args.num_views <= len(VIEW_COLOURS):
        parser.error(f"--num-views must lie in [1, {len(VIEW_COLOURS)}], got {args.num_views}")
    try:
        args.density = float(args.density)
    except ValueError:
        pass  # a name; ForestConfig checks it
    try:
        ForestConfig(density=args.density, style=args.style)
    except (ConfigError, ValueError) as err:
        parser.error(f"--density {args.density}: {err}")
    raw, args.output = args.output, Path(args.output)
    if args.output.is_dir() or raw.endswith("/"):  # a folder: the default name inside it
        args.output = args.output / "render_demo.png"
    if args.output.suffix.lower() not in IMAGE_SUFFIXES:
        parser.error(f"--output {args.output}: accepted image files end in {', '.join(IMAGE_SUFFIXES)} "
                     "(or give a folder)")
    if args.mjcf is None:
        args.mjcf = args.output.with_suffix(".xml")
    if args.mjcf.suffix.lower() != ".xml":
        parser.error(f"--mjcf {args.mjcf}: an MJCF file ends in .xml")
    for path, flag in ((args.output, "--output"), (args.mjcf, "--mjcf")):
        if path.is_dir():
            parser.error(f"{flag} {path} is a folder; give a file name")
        try:
            if not path.exists():  # an existing image is replaced; a path under a file never works
                check_output_path(path, flag)
        except ValueError as err:
            parser.error(str(err))
    return args


def draw_map(ax, scene: Scene, config: ForestConfig, nav: NavConfig, home: np.ndarray, goal: np.ndarray,
             yaws: list[float], camera: DepthCamera) -> None:
    """Top-down map of env 0: footprints (canopies above the flight ceiling shaded), task geometry, FOVs."""
    forest = {k: getattr(scene, k)[0].cpu().numpy() for k in ("geom_type", "geom_pos", "geom_rot", "geom_size")}
    types, rgba = forest["geom_type"], scene.geom_rgba[0].cpu().numpy()
    drawn = np.flatnonzero((types != GEOM_NONE) & (types != GeomType.PLANE))  # footprints() keeps this order
    task = nav.task
    for g, (poly, bottom, _) in zip(drawn, footprints(forest)):
        if bottom > task.max_altitude:  # canopy: seen by the camera, never hit in the flight volume
            style = dict(facecolor=(*rgba[g, :3], 0.18), edgecolor=(*rgba[g, :3], 0.5), lw=0.5, zorder=1)
        else:
            style = dict(facecolor=rgba[g, :3], edgecolor="black", lw=0.4, zorder=3)
        ax.add_patch(patches.Polygon(poly, closed=True, **style))

    h = config.half_extent
    ax.add_patch(patches.Rectangle((-h, -h), 2 * h, 2 * h, fill=False, ec="0.3", lw=1.0, ls="-", zorder=2))
    ax.add_patch(patches.Circle(home, task.goal_radius, fill=False, ec="0.25", lw=1.0, ls="--", zorder=2,
                                label=f"goal circle (r = {task.goal_radius:g} m)"))
    for centre in (home, goal):
        ax.add_patch(patches.Circle(centre, config.keep_out_radius, fill=False, ec="0.25", lw=0.8, ls=":",
                                    zorder=2))
    half_fov = math.degrees(camera.hfov) / 2
    for k, yaw in enumerate(yaws):
        heading = math.degrees(yaw)
        ax.add_patch(patches.Wedge(home, camera.far, heading - half_fov, heading + half_fov,
                                   facecolor=(*matplotlib.colors.to_rgb(VIEW_COLOURS[k]), 0.06),
                                   edgecolor=VIEW_COLOURS[k], lw=1.0, zorder=4))
        tip = home + 3.0 * np.array([math.cos(yaw), math.sin(yaw)])
        ax.annotate("", tip, home, arrowprops=dict(arrowstyle="-|>", color=VIEW_COLOURS[k], lw=1.8), zorder=6)
    ax.plot(*home, "o", ms=8, mfc="white", mec="black", zorder=7, label="home / camera")
    ax.plot(*goal, "*", ms=15, mfc="gold", mec="black", zorder=7, label="goal")
    proxies = [patches.Patch(facecolor=(0.4, 0.27, 0.16), edgecolor="black", label="obstacle footprint"),
               patches.Patch(facecolor=(0.2, 0.45, 0.18, 0.18), edgecolor=(0.2, 0.45, 0.18, 0.5),
                             label=f"canopy (above {task.max_altitude:g} m ceiling)"),
               patches.Patch(fill=False, edgecolor="0.25", ls=":",
                             label=f"keep-out (r = {config.keep_out_radius:g} m)"),
               patches.Patch(facecolor=(0.5, 0.5, 0.5, 0.1), edgecolor="0.3", label=f"camera FOV to {camera.far:g} m")]
    margin = 1.0
    ax.set_xlim(-h - margin, h + margin)
    ax.set_ylim(-h - margin, h + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, lw=0.3, alpha=0.5)
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + proxies, loc="upper center", bbox_to_anchor=(0.5, -0.07), ncol=4, fontsize=8,
              frameon=False)


# ---------------------------------------------------------------------- the demo


def main(argv=None) -> dict[str, Path]:
    args = parse_args(argv)
    nav = NavConfig()
    config = ForestConfig(density=args.density, style=args.style)

    # Goal bearing from the seed (the forest uses its own generator inside Scene.forest).
    bearing = float(torch.rand(1, generator=torch.Generator().manual_seed(args.seed)) * 2 * math.pi)
    home = np.zeros(2)
    goal = home + nav.task.goal_radius * np.array([math.cos(bearing), math.sin(bearing)])
    scene = Scene.forest(1, seed=args.seed, device=args.device, config=config, home_xy=tuple(home),
                         goal_xy=tuple(goal))
    camera = DepthCamera(scene, nav.camera)

    yaws = [bearing + 2 * math.pi * k / args.num_views for k in range(args.num_views)]
    yaws = [math.atan2(math.sin(y), math.cos(y)) for y in yaws]
    cam_pos = torch.tensor([[*home, nav.task.altitude]], dtype=torch.float32, device=scene.device)
    depths = [camera.render(cam_pos, yaw_quat(torch.tensor([yaw], device=scene.device)))[0].cpu().numpy()
              for yaw in yaws]

    cols = 1 if args.num_views == 1 else 2
    rows = math.ceil(args.num_views / cols)
    fig = plt.figure(figsize=(7.0 + 4.2 * cols, max(7.6, 3.3 * rows + 0.8)), layout="constrained")
    grid = fig.add_gridspec(rows, 1 + cols, width_ratios=[7.0] + [4.2] * cols)
    draw_map(fig.add_subplot(grid[:, 0]), scene, config, nav, home, goal, yaws, camera)
    image_axes = []
    for k, (yaw, depth) in enumerate(zip(yaws, depths)):
        ax = fig.add_subplot(grid[k // cols, 1 + k % cols])
        im = show_depth(ax, depth, camera.near, camera.far, colorbar=False)
        label = " (toward goal)" if k == 0 else ""
        ax.set_title(f"view {k}: heading {math.degrees(yaw):.0f}°{label}\n"
                     f"min {depth.min():.2f} m, {100 * np.mean(depth >= camera.far):.0f}% at far",
                     fontsize=9, color=VIEW_COLOURS[k])
        ax.set_xticks([0, camera.width // 2, camera.width - 1])
        ax.set_yticks([0, camera.height // 2, camera.height - 1])
        ax.tick_params(labelsize=7)
        for spine in ax.spines.values():
            spine.set_edgecolor(VIEW_COLOURS[k])
            spine.set_linewidth(2.0)
        image_axes.append(ax)
    bar = fig.colorbar(im, ax=image_axes, shrink=0.9, pad=0.02)
    bar.set_label(DEPTH_LABEL)
    density = config.density_per_m2
    fig.suptitle(f"Forest '{args.density}', {args.style} style ({density:g} obstacles/m², {forest_obstacle_count(config)} obstacles "
                 f"in {2 * config.half_extent:g} m × {2 * config.half_extent:g} m), seed {args.seed}: depth "
                 f"{camera.width}×{camera.height}, HFOV {camera.hfov_deg:g}°, altitude {nav.task.altitude:g} m",
                 fontsize=11)

    args.output.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.output, dpi=110)
    plt.close(fig)
    args.mjcf.parent.mkdir(parents=True, exist_ok=True)
    args.mjcf.write_text(scene.to_mjcf(0))
    print(f"wrote {args.output} and {args.mjcf}")
    return {"png": args.output, "mjcf": args.mjcf}


if __name__ == "__main__":
    main()
