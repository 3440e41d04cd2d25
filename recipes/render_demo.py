"""Render a seeded forest: depth images from home along several headings and a top-down map.

Builds ``Scene.forest`` (SPEC §4) for one env with the goal on the circle of radius
``NavConfig.goal_radius`` at a seeded bearing, renders z-depth images (SPEC §2: 160x120, 120°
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
import mujoco  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from matplotlib import patches  # noqa: E402

from sacfae.envs.camera import DepthCamera  # noqa: E402
from sacfae.envs.forest import DENSITY_NAMES, FOREST_STYLES, ForestConfig, forest_obstacle_count  # noqa: E402
from sacfae.envs.geometry import GEOM_NONE, yaw_quat  # noqa: E402
from sacfae.envs.nav_config import NavConfig  # noqa: E402
from sacfae.envs.scene import Scene  # noqa: E402

_T = mujoco.mjtGeom
PLANE, SPHERE, CAPSULE, ELLIPSOID, CYLINDER, BOX = (
    int(_T.mjGEOM_PLANE), int(_T.mjGEOM_SPHERE), int(_T.mjGEOM_CAPSULE), int(_T.mjGEOM_ELLIPSOID),
    int(_T.mjGEOM_CYLINDER), int(_T.mjGEOM_BOX))
VIEW_COLOURS = ("#d62728", "#1f77b4", "#ff7f0e", "#9467bd", "#17becf", "#e377c2", "#8c564b", "#bcbd22")


def parse_args(argv=None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    parser.add_argument("--density", default="medium",
                        help=f"forest density: one of {list(DENSITY_NAMES)} or obstacles per m^2")
    parser.add_argument("--style", default="wild", choices=sorted(FOREST_STYLES),
                        help="forest style: wild (clutter in the flight band, the default) or sparse (earlier releases)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the forest and the goal bearing")
    parser.add_argument("--num-views", type=int, default=4, help="headings rendered from home (1-8)")
    parser.add_argument("--output", type=Path, default=Path("render_demo.png"), help="PNG to write")
    parser.add_argument("--mjcf", type=Path, default=None, help="MJCF to write (default: --output with .xml)")
    parser.add_argument("--device", default="cpu", help="torch device of the scene and the camera")
    args = parser.parse_args(argv)
    if not 1 <= args.num_views <= len(VIEW_COLOURS):
        parser.error(f"--num-views must lie in [1, {len(VIEW_COLOURS)}], got {args.num_views}")
    try:
        args.density = float(args.density)
    except ValueError:
        pass  # a name; ForestConfig checks it
    if args.mjcf is None:
        args.mjcf = args.output.with_suffix(".xml")
    return args


# ---------------------------------------------------------------------- footprints for the map


def vertical_extent(code: int, size: np.ndarray, rot: np.ndarray) -> float:
    """Half height of a geom's axis-aligned bounding box (support function along world z)."""
    rz = rot[2]  # world z expressed in the geom frame
    if code == SPHERE:
        return float(size[0])
    if code == ELLIPSOID:
        return float(np.linalg.norm(rz * size))
    if code == BOX:
        return float(np.abs(rz) @ size)
    if code == CAPSULE:
        return float(abs(rz[2]) * size[1] + size[0])
    if code == CYLINDER:
        return float(abs(rz[2]) * size[1] + size[0] * math.sqrt(max(0.0, 1.0 - rz[2] ** 2)))
    raise ValueError(f"no footprint for geom type {code}")


def _turn(o, a, b) -> float:
    """z of (a - o) x (b - o): > 0 for a counter-clockwise turn."""
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull (Andrew's monotone chain) of 2-D points, counter-clockwise."""
    pts = sorted(map(tuple, np.round(points, 9)))

    def half(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and _turn(out[-2], out[-1], p) <= 0:
                out.pop()
            out.append(p)
        return out[:-1]

    return np.array(half(pts) + half(pts[::-1]))


def footprint_patch(code: int, pos: np.ndarray, size: np.ndarray, rot: np.ndarray, **style) -> patches.Patch:
    """The exact shadow of a geom on the ground plane (vertical projection) as a matplotlib patch."""
    xy = pos[:2]
    if code == SPHERE:
        return patches.Circle(xy, size[0], **style)
    if code == ELLIPSOID:
        # Shadow of {R diag(s) u : |u| <= 1} is the ellipse with shape matrix (R S^2 R^T)[:2, :2].
        shape = (rot * size**2) @ rot.T
        evals, evecs = np.linalg.eigh(shape[:2, :2])
        angle = math.degrees(math.atan2(evecs[1, 1], evecs[0, 1]))
        semi = np.sqrt(np.maximum(evals, 0.0))
        return patches.Ellipse(xy, 2 * semi[1], 2 * semi[0], angle=angle, **style)
    if code == BOX:
        corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T * size
        return patches.Polygon(_hull((corners @ rot.T)[:, :2] + xy), closed=True, **style)
    if code in (CAPSULE, CYLINDER):
        axis = rot[:, 2] * size[1]
        ends = np.stack([pos - axis, pos + axis])[:, :2]
        theta = np.linspace(0.0, 2 * math.pi, 48, endpoint=False)
        circle = size[0] * np.stack([np.cos(theta), np.sin(theta)], axis=1)
        if code == CYLINDER and abs(rot[2, 2]) > 1 - 1e-6:
            return patches.Circle(xy, size[0], **style)
        # Capsule: projected segment + disc (exact). Tilted cylinder: the same hull is a tight bound.
        return patches.Polygon(_hull(np.concatenate([ends[0] + circle, ends[1] + circle])), closed=True, **style)
    raise ValueError(f"no footprint for geom type {code}")


def draw_map(ax, scene: Scene, config: ForestConfig, nav: NavConfig, home: np.ndarray, goal: np.ndarray,
             yaws: list[float], camera: DepthCamera) -> None:
    """Top-down map of env 0: footprints (canopies above the flight ceiling shaded), task geometry, FOVs."""
    types = scene.geom_type[0].cpu().numpy()
    pos, rot = scene.geom_pos[0].cpu().numpy(), scene.geom_rot[0].cpu().numpy()
    size, rgba = scene.geom_size[0].cpu().numpy(), scene.geom_rgba[0].cpu().numpy()
    for g in np.flatnonzero((types != GEOM_NONE) & (types != PLANE)):
        bottom = pos[g, 2] - vertical_extent(types[g], size[g], rot[g])
        if bottom > nav.max_altitude:  # canopy: seen by the camera, never hit in the flight volume
            style = dict(facecolor=(*rgba[g, :3], 0.18), edgecolor=(*rgba[g, :3], 0.5), lw=0.5, zorder=1)
        else:
            style = dict(facecolor=rgba[g, :3], edgecolor="black", lw=0.4, zorder=3)
        ax.add_patch(footprint_patch(int(types[g]), pos[g], size[g], rot[g], **style))

    h = config.half_extent
    ax.add_patch(patches.Rectangle((-h, -h), 2 * h, 2 * h, fill=False, ec="0.3", lw=1.0, ls="-", zorder=2))
    ax.add_patch(patches.Circle(home, nav.goal_radius, fill=False, ec="0.25", lw=1.0, ls="--", zorder=2,
                                label=f"goal circle (r = {nav.goal_radius:g} m)"))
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
                             label=f"canopy (above {nav.max_altitude:g} m ceiling)"),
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
    goal = home + nav.goal_radius * np.array([math.cos(bearing), math.sin(bearing)])
    scene = Scene.forest(1, seed=args.seed, device=args.device, config=config, home_xy=tuple(home),
                         goal_xy=tuple(goal))
    camera = DepthCamera(scene, width=nav.width, height=nav.height, hfov_deg=nav.hfov_deg,
                         near=nav.near, far=nav.far)

    yaws = [bearing + 2 * math.pi * k / args.num_views for k in range(args.num_views)]
    yaws = [math.atan2(math.sin(y), math.cos(y)) for y in yaws]
    cam_pos = torch.tensor([[*home, nav.altitude]], dtype=torch.float32, device=scene.device)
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
        im = ax.imshow(depth, cmap="turbo_r", vmin=nav.near, vmax=nav.far, interpolation="nearest")
        label = " (toward goal)" if k == 0 else ""
        ax.set_title(f"view {k}: heading {math.degrees(yaw):.0f}°{label}\n"
                     f"min {depth.min():.2f} m, {100 * np.mean(depth >= nav.far):.0f}% at far",
                     fontsize=9, color=VIEW_COLOURS[k])
        ax.set_xticks([0, nav.width // 2, nav.width - 1])
        ax.set_yticks([0, nav.height // 2, nav.height - 1])
        ax.tick_params(labelsize=7)
        for spine in ax.spines.values():
            spine.set_edgecolor(VIEW_COLOURS[k])
            spine.set_linewidth(2.0)
        image_axes.append(ax)
    bar = fig.colorbar(im, ax=image_axes, shrink=0.9, pad=0.02)
    bar.set_label("z-depth (m)")
    density = config.density_per_m2
    fig.suptitle(f"Forest '{args.density}', {args.style} style ({density:g} obstacles/m², {forest_obstacle_count(config)} obstacles "
                 f"in {2 * config.half_extent:g} m × {2 * config.half_extent:g} m), seed {args.seed}: depth "
                 f"{nav.width}×{nav.height}, HFOV {nav.hfov_deg:g}°, altitude {nav.altitude:g} m",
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
