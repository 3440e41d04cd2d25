"""Files of an evaluation: per-episode CSV, markdown tables, JSON metrics, top-down trajectory
plots over the forests (PNG) and GIFs of the depth stream.

Top-down plots draw each obstacle as its footprint: the outline of the geom's vertical
projection, computed as the support polygon of points on its surface (exact for boxes, sampled
for round primitives; all primitives are convex, so the projection is too). Obstacles whose
height range overlaps the flown altitudes (±0.5 m) are filled; the rest (canopies above, low
rocks under the path) are drawn as light outlines. Meshes / height fields are drawn from their
triangles.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .tables import format_table, format_table2

if TYPE_CHECKING:
    from .evaluation import Episode, EvaluationResult

__all__ = ["write_outputs", "write_csv", "read_metrics", "plot_trajectories", "write_gif", "footprints"]

# mujoco.mjtGeom codes (kept literal so that plotting does not import mujoco).
_PLANE, _HFIELD, _SPHERE, _CAPSULE, _ELLIPSOID, _CYLINDER, _BOX, _MESH = 0, 1, 2, 3, 4, 5, 6, 7
_OUTCOME_COLOURS = {"success": "#1a9850", "crash": "#d73027", "timeout": "#fc8d59", "unknown": "#777777"}
_DIRECTIONS = 48  # support directions of a footprint polygon


def _unit_sphere(n_az: int = 24, n_el: int = 11) -> np.ndarray:
    az = np.linspace(0, 2 * np.pi, n_az, endpoint=False)
    el = np.linspace(-np.pi / 2, np.pi / 2, n_el)
    a, e = np.meshgrid(az, el)
    return np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)


_SPHERE_PTS = _unit_sphere()
_CIRCLE = np.stack([np.cos(np.linspace(0, 2 * np.pi, 48, endpoint=False)),
                    np.sin(np.linspace(0, 2 * np.pi, 48, endpoint=False)), np.zeros(48)], -1)
_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)


def _local_points(kind: int, size: np.ndarray) -> np.ndarray | None:
    """Points on the surface of one geom in its own frame (MuJoCo size semantics)."""
    if kind == _SPHERE:
        return _SPHERE_PTS * size[0]
    if kind == _ELLIPSOID:
        return _SPHERE_PTS * size[:3]
    if kind == _CAPSULE:  # radius size[0], half-length size[1] along local z
        pts = _SPHERE_PTS * size[0]
        return np.concatenate([pts + [0, 0, size[1]], pts - [0, 0, size[1]]])
    if kind == _CYLINDER:
        ring = _CIRCLE * size[0]
        return np.concatenate([ring + [0, 0, size[1]], ring - [0, 0, size[1]]])
    if kind == _BOX:
        return _CORNERS * size[:3]
    return None  # planes (the ground), meshes and height fields (drawn from triangles), none


def footprints(forest: dict[str, np.ndarray]) -> list[tuple[np.ndarray, float, float]]:
    """``(polygon (K, 2), z_min, z_max)`` for every drawable geom of one env's forest."""
    out = []
    directions = np.stack([np.cos(np.linspace(0, 2 * np.pi, _DIRECTIONS, endpoint=False)),
                           np.sin(np.linspace(0, 2 * np.pi, _DIRECTIONS, endpoint=False))], -1)
    for kind, pos, rot, size in zip(forest["geom_type"], forest["geom_pos"], forest["geom_rot"],
                                    forest["geom_size"]):
        local = _local_points(int(kind), np.asarray(size, dtype=float))
        if local is None:
            continue
        world = np.asarray(pos, dtype=float) + local @ np.asarray(rot, dtype=float).T
        xy = world[:, :2]
        support = xy[np.argmax(xy @ directions.T, axis=0)]  # (directions, 2), in angular order
        # Neighbouring directions often share a support point (box corners): drop repeats,
        # the wrap-around one included.
        keep = np.any(np.abs(support - np.roll(support, 1, axis=0)) > 1e-9, axis=1)
        keep[0] |= not keep.any()
        out.append((support[keep], float(world[:, 2].min()), float(world[:, 2].max())))
    triangles = forest.get("triangles")
    if triangles is not None:
        for tri in np.asarray(triangles, dtype=float):
            out.append((tri[:, :2], float(tri[:, 2].min()), float(tri[:, 2].max())))
    return out


def _reach(episode: "Episode") -> float:
    """Half side of a square view around home that holds the path and the goal."""
    return float(max(np.abs(episode.trajectory[:, :2]).max(), np.abs(episode.goal[:2]).max()) + 3.0)


def _draw_episode(ax, episode: "Episode", reach: float) -> None:
    from matplotlib.collections import PolyCollection
    from matplotlib.patches import Circle

    path = episode.trajectory
    z_lo, z_hi = path[:, 2].min() - 0.5, path[:, 2].max() + 0.5
    if episode.forest is not None:
        band, other = [], []
        for poly, lo, hi in footprints(episode.forest):
            (band if hi >= z_lo and lo <= z_hi else other).append(poly)
        ax.add_collection(PolyCollection(other, facecolors="none", edgecolors="#a6c8a0", linewidths=0.4))
        ax.add_collection(PolyCollection(band, facecolors="#4d6b3c", edgecolors="#2f4424", linewidths=0.4))
    colour = _OUTCOME_COLOURS[episode.outcome]
    ax.plot(path[:, 0], path[:, 1], color=colour, lw=1.6)
    ax.plot(*path[0, :2], marker="o", color="k", ms=4)
    if episode.outcome == "crash":
        ax.plot(*path[-1, :2], marker="x", color=colour, ms=7, mew=2)
    ax.add_patch(Circle(tuple(episode.goal[:2]), 1.0, fill=False, color="#2166ac", lw=1.2))
    ax.plot(*episode.goal[:2], marker="*", color="#2166ac", ms=8)
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    ax.set_aspect("equal")
    ax.tick_params(labelsize=6)
    stats = episode.stats
    ax.set_title(f"#{episode.index} {episode.outcome}, {stats['path_length']:.1f} m, "
                 f"{stats['mean_speed']:.2f} m/s", fontsize=7)


def plot_trajectories(episodes: list["Episode"], path: Path, title: str) -> Path:
    """A grid of top-down views, one per episode, over that episode's forest (world x right,
    y up; black dot home, blue star and 1 m circle the goal, x where a crash ended the flight)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not episodes:
        raise ValueError("plot_trajectories needs at least one episode")
    cols = min(3, len(episodes))
    rows = math.ceil(len(episodes) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.3 * cols, 3.3 * rows), squeeze=False)
    reach = max(_reach(e) for e in episodes)  # one scale for every panel
    for ax, episode in zip(axes.flat, episodes):
        _draw_episode(ax, episode, reach)
    for ax in list(axes.flat)[len(episodes):]:
        ax.axis("off")
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_gif(episode: "Episode", path: Path, dt: float = 0.05) -> Path:
    """The depth stream the policy saw (newest frame of the stack) as a grey GIF, black = near.

    A frame held over several control steps (10 Hz camera, 20 Hz control) is written once with
    the summed duration, so the GIF plays in real time.
    """
    import imageio.v3 as iio

    frames = episode.depth
    if frames is None or len(frames) == 0:
        raise ValueError(f"episode {episode.index} of {episode.scene!r} has no recorded depth frames")
    new = np.r_[True, np.any(frames[1:] != frames[:-1], axis=(1, 2))]
    starts = np.flatnonzero(new)
    repeats = np.diff(np.r_[starts, len(frames)])
    durations = [int(round(r * dt * 1000)) for r in repeats]
    iio.imwrite(path, frames[starts], duration=durations, loop=0)
    return path


def write_csv(result: "EvaluationResult", path: Path) -> Path:
    rows = result.rows()
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


def _metrics_json(result: "EvaluationResult") -> dict:
    out = {"config": result.config, "scenes": {}}
    for scene, metrics in result.metrics.items():
        out["scenes"][scene] = {
            name: {"value": e.value, "low": e.low, "high": e.high, "n": e.n, "method": e.method}
            for name, e in metrics.as_dict().items()
        }
    return out


def read_metrics(path: str | Path) -> tuple[str, dict[str, "SceneMetrics"], dict]:
    """``(policy name, scene -> SceneMetrics, config)`` from an evaluation folder or its
    ``metrics.json``."""
    from .metrics import Estimate, SceneMetrics

    path = Path(path)
    file = path / "metrics.json" if path.is_dir() else path
    if not file.is_file():
        raise FileNotFoundError(f"no evaluation metrics at {file}; pass a folder written by sacfae-evaluate")
    data = json.loads(file.read_text())
    try:
        scenes = {}
        for scene, row in data["scenes"].items():
            est = {k: Estimate(**row[k]) for k in ("SR", "CR", "TR", "SPL", "Avg", "Max")}
            scenes[scene] = SceneMetrics(est["SR"], est["CR"], est["TR"], est["SPL"], est["Avg"], est["Max"])
        return str(data["config"]["policy"]), scenes, data["config"]
    except (KeyError, TypeError) as err:
        raise ValueError(f"{file} is not an evaluation metrics file (missing {err})") from err


def write_outputs(result: "EvaluationResult", output: Path, videos: int = 0, plots: int = 6) -> dict[str, list[Path]]:
    """Every file of an evaluation under ``output`` (created); returns the paths by kind."""
    output.mkdir(parents=True, exist_ok=True)
    written: dict[str, list[Path]] = {"csv": [], "markdown": [], "json": [], "plots": [], "videos": []}
    written["csv"].append(write_csv(result, output / "episodes.csv"))
    text = (f"# Evaluation of {result.policy}\n\n"
            f"seed {result.seed}, {result.num_envs} envs per wave, "
            f"episodes per scene: {', '.join(f'{s} {len(e)}' for s, e in result.episodes.items())}\n\n"
            f"## Results\n\n{format_table(result, result.policy)}\n"
            f"## Beside the paper's Table 2\n\n{format_table2(result)}")
    (output / "results.md").write_text(text)
    written["markdown"].append(output / "results.md")
    (output / "metrics.json").write_text(json.dumps(_metrics_json(result), indent=2))
    written["json"].append(output / "metrics.json")
    dt = float(result.config.get("dt", 0.05))
    for scene, episodes in result.episodes.items():
        with_forest = [e for e in episodes if e.forest is not None][:plots]
        if with_forest:
            written["plots"].append(plot_trajectories(
                with_forest, output / f"trajectories_{scene}.png", f"{result.policy} — {scene}"))
        with_depth = [e for e in episodes if e.depth is not None][:videos]
        if with_depth:
            (output / "videos").mkdir(exist_ok=True)
        for e in with_depth:
            written["videos"].append(write_gif(e, output / "videos" / f"{scene}_{e.index:03d}_{e.outcome}.gif", dt))
    return written
