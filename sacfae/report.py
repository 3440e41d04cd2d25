"""Files of an evaluation: per-episode CSV, markdown tables, JSON metrics, top-down trajectory
plots over the forests (PNG) and GIFs of the depth stream (``sacfae.plotting``'s convention:
metres, near = dark red, far = dark blue, with a colour bar).

Top-down plots draw each obstacle as its footprint (``sacfae.envs.footprint``). Obstacles whose
height range overlaps the flown altitudes (±0.5 m) are filled; the rest (canopies above, low
undergrowth under the path) are drawn as light outlines. The path is coloured by its outcome and
the altitude of its end is written beside a crash, so a crash into a crown 1.6 m above the goal
is not mistaken for a near miss.

:func:`write_outputs` refuses a folder that already holds evaluation files unless told to replace
them (then it removes exactly the files an evaluation writes), so results are never mixed.
"""

from __future__ import annotations

import csv
import json
import math
import shutil
from pathlib import Path

import numpy as np

from .envs.depth_codec import uint8_to_depth
from .envs.footprint import footprints
from .metrics import Estimate, SceneMetrics
from .plotting import OUTCOME_COLOURS, pyplot, write_depth_gif
from .results import Episode, EvaluationResult
from .tables import format_table, format_table2

__all__ = ["OUTPUT_FILES", "write_outputs", "write_csv", "read_metrics", "plot_trajectories", "write_gif",
           "existing_outputs"]

OUTPUT_FILES = ("episodes.csv", "results.md", "metrics.json", "trajectories_*.png", "videos")
"""What an evaluation writes into its folder (patterns; ``videos`` is a folder of GIFs)."""


def _reach(episode: Episode) -> float:
    """Half side of a square view around home that holds the path and the goal."""
    return float(max(np.abs(episode.trajectory[:, :2]).max(), np.abs(episode.goal[:2]).max()) + 3.0)


def _draw_episode(ax, episode: Episode, reach: float) -> None:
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
    colour = OUTCOME_COLOURS[episode.outcome]
    ax.plot(path[:, 0], path[:, 1], color=colour, lw=1.6)
    ax.plot(*path[0, :2], marker="o", color="k", ms=4)
    if episode.outcome == "crash":
        ax.plot(*path[-1, :2], marker="x", color=colour, ms=7, mew=2)
        ax.annotate(f"z {path[-1, 2]:.1f} m", path[-1, :2], textcoords="offset points", xytext=(4, 4),
                    fontsize=6, color=colour)
    ax.add_patch(Circle(tuple(episode.goal[:2]), 1.0, fill=False, color="#2166ac", lw=1.2))
    ax.plot(*episode.goal[:2], marker="*", color="#2166ac", ms=8)
    ax.set_xlim(-reach, reach)
    ax.set_ylim(-reach, reach)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)", fontsize=7)
    ax.set_ylabel("y (m)", fontsize=7)
    ax.tick_params(labelsize=6)
    stats = episode.stats
    ax.set_title(f"#{episode.index} {episode.outcome}, {stats['path_length']:.1f} m, "
                 f"{stats['mean_speed']:.2f} m/s", fontsize=7)


def _legend_handles(altitude: float):
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    handles = [Line2D([], [], color=c, lw=1.6, label=f"path: {o}") for o, c in OUTCOME_COLOURS.items()
               if o != "unknown"]
    handles += [Line2D([], [], marker="o", color="k", ls="", ms=4, label="home"),
                Line2D([], [], marker="*", color="#2166ac", ls="", ms=8, label="goal (1 m success circle)"),
                Line2D([], [], marker="x", color=OUTCOME_COLOURS["crash"], ls="", ms=7, mew=2,
                       label="crash (its altitude beside)"),
                Patch(facecolor="#4d6b3c", edgecolor="#2f4424", label=f"obstacle in the flown band (~{altitude:.0f} m)"),
                Patch(facecolor="none", edgecolor="#a6c8a0", label="obstacle above / below it")]
    return handles


def plot_trajectories(episodes: list[Episode], path: Path, title: str) -> Path:
    """A grid of top-down views, one per episode, over that episode's forest (world x right,
    y up), with axis labels and one legend."""
    plt = pyplot()
    if not episodes:
        raise ValueError("plot_trajectories needs at least one episode")
    cols = min(3, len(episodes))
    rows = math.ceil(len(episodes) / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3.4 * cols, 3.4 * rows + 0.9), squeeze=False,
                             layout="constrained")
    reach = max(_reach(e) for e in episodes)  # one scale for every panel
    for ax, episode in zip(axes.flat, episodes):
        _draw_episode(ax, episode, reach)
    for ax in list(axes.flat)[len(episodes):]:
        ax.axis("off")
    altitude = float(np.median([e.trajectory[0, 2] for e in episodes]))
    fig.legend(handles=_legend_handles(altitude), loc="outside lower center", ncol=3, fontsize=7, frameon=False)
    fig.suptitle(title, fontsize=9)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def write_gif(episode: Episode, path: Path, near: float, far: float, dt: float) -> Path:
    """The depth stream the policy saw (newest frame of the stack) as a GIF in metres with a
    colour bar (``sacfae.plotting``). A frame held over several control steps (10 Hz camera,
    20 Hz control) is written once with the summed duration, so the GIF plays in real time."""
    frames = episode.depth
    if frames is None or len(frames) == 0:
        raise ValueError(f"episode {episode.index} of {episode.scene!r} has no recorded depth frames")
    new = np.r_[True, np.any(frames[1:] != frames[:-1], axis=(1, 2))]
    starts = np.flatnonzero(new)
    repeats = np.diff(np.r_[starts, len(frames)])
    durations = [int(round(r * dt * 1000)) for r in repeats]
    metres = uint8_to_depth(frames[starts], far)
    return write_depth_gif(metres, path, near, far, durations,
                           title=f"{episode.scene} #{episode.index}: {episode.outcome}")


def write_csv(result: EvaluationResult, path: Path) -> Path:
    rows = result.rows()
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    return path


def _metrics_json(result: EvaluationResult) -> dict:
    out = {"config": result.config, "scenes": {}}
    for scene, metrics in result.metrics.items():
        out["scenes"][scene] = {
            name: {"value": e.value, "low": e.low, "high": e.high, "n": e.n, "method": e.method}
            for name, e in metrics.as_dict().items()
        }
    return out


def read_metrics(path: str | Path) -> tuple[str, dict[str, SceneMetrics], dict]:
    """``(policy name, scene -> SceneMetrics, config)`` from an evaluation folder or its
    ``metrics.json``."""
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


def existing_outputs(output: Path) -> list[Path]:
    """The evaluation files already in ``output`` (what :func:`write_outputs` would replace)."""
    if not output.is_dir():
        return []
    return sorted({p for pattern in OUTPUT_FILES for p in output.glob(pattern)})


def write_outputs(result: EvaluationResult, output: Path, videos: int = 0, plots: int = 6,
                  replace: bool = False) -> dict[str, list[Path]]:
    """Every file of an evaluation under ``output`` (created); returns the paths by kind.

    A folder that already holds evaluation files raises ``FileExistsError`` unless ``replace``,
    which first removes those files (and only those), so no earlier plot or GIF survives beside
    the new results.
    """
    old = existing_outputs(output)
    if old and not replace:
        raise FileExistsError(f"{output} already holds an evaluation ({old[0].name}, ...); choose another "
                              "--output or pass --overwrite to replace it")
    for p in old:
        shutil.rmtree(p) if p.is_dir() else p.unlink()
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
    camera = result.config["nav_config"]["camera"]
    dt = float(result.config["dt"])
    for scene, episodes in result.episodes.items():
        with_forest = [e for e in episodes if e.forest is not None][:plots]
        if with_forest:
            written["plots"].append(plot_trajectories(
                with_forest, output / f"trajectories_{scene}.png", f"{result.policy} — {scene}"))
        with_depth = [e for e in episodes if e.depth is not None][:videos]
        if with_depth:
            (output / "videos").mkdir(exist_ok=True)
        for e in with_depth:
            written["videos"].append(write_gif(e, output / "videos" / f"{scene}_{e.index:03d}_{e.outcome}.gif",
                                               camera["near"], camera["far"], dt))
    return written
