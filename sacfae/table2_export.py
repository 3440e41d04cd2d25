"""Export a Table 2 grid folder (``reproduce_table2.py --output OUT``) into small, committable
result files, and the statistics that read it.

    python recipes/export_table2.py --grid runs/table2 --output results/table2
    python recipes/reproduce_table2.py ... --export results/table2      # the same, after the stages

What it writes into the output folder:

- ``<run>/summary.json``, ``<run>/progress.csv``, ``<run>/config.json`` (+ ``provenance.json``):
  each training's counters, times and closing comparison, its training log (Fig. 6's source;
  episode lengths, update rates) and its whole config (``<enc>_seed<S>``; a training still under
  way exports its log so far);
- ``<row>/metrics.json``, ``<row>/episodes.csv`` (+ ``provenance.json`` where the stage recorded
  one): per evaluation row, copied from ``OUT/<row>/``. Rows are the folders ``OUT/eval_*``:
  ``eval_<encoder>_seed<S>`` are learned rows (one per training seed), the others reference rows
  (``eval_goal``, ``eval_ego_32x24``, ``eval_fast_160x120_latency60ms``, ...).
- ``commands.txt``: per stage, the command that produced it and the git commit it ran at, from
  ``OUT/provenance/<folder>.json`` (``sacfae.table2_stages``); a stage that ran before provenance
  was recorded is listed with the command rebuilt from its run's ``config.json`` or its
  ``metrics.json`` and "commit: not recorded"; a training still under way (no ``summary.json``, or
  one left by an earlier stop: not :func:`ended`) says "in progress".
- ``comparison.md``: the paper's Table 2 rows beside ours, first in Table 2's layout (point
  values), then per scene with 95 % intervals: SR, CR, TR, SPL, average / max speed. A learned
  method has one row aggregating its seeds (the mean over seeds; interval: the seed-and-episode
  bootstrap of ``sacfae.table2_stats``) and one row per seed (every seed, none left out; its
  interval that of its own evaluation: Wilson for rates, episode bootstrap otherwise), as have
  the reference rows.
- ``table2_sr.png`` (+ ``table2_sr.csv``): success rate with its 95 % interval per method and
  scene, the per-seed values as small dots, the paper's value as a hollow diamond.
- ``fig6_training_return.png`` (+ ``fig6_training_return.csv``): the paper's Fig. 6 from the runs'
  own ``progress.csv`` (``train/episodes``, ``train/return``): each seed's curve interpolated to
  every episode and smoothed by a trailing mean over ``window`` episodes, then per encoder the
  mean over seeds as a line and the min-max over seeds as a band.
- ``claims.md`` / ``claims.json``: per claim (SAC_FAE against SAC_RAE, SAC_CNN, SAC_ViT, each
  EGO-style and FAST-style row; the RAE variant where present) and scene, the SR difference with
  its paired seed-and-episode 95 % interval and the verdict ("reproduced", "reversed", "not
  resolved at this scale"; ``sacfae.table2_stats``).
- ``latency.md`` / ``latency.json`` (when the grid has latency rows): per planner row flown with a
  latency and scene, its SR minus that of the same planner and camera without latency, paired on
  the episodes, with interval and verdict (:func:`latency_effects`).

:func:`restore` is the way back: an export written into a new grid folder, so a reproduction
continued on another machine exports its earlier rows with the new ones.

Pairing: a claim is computed only when both rows flew the same episodes (the same env seed and
slot for every episode index of the scene); otherwise it says so.
"""

from __future__ import annotations

import csv
import json
import math
import re
import shlex
import shutil
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .cli import METHOD_NAMES
from .metrics import SUCCESS_RADIUS, spl_per_episode
from .modules.factories import ENCODERS
from .plotting import pyplot
from .report import read_metrics
from .run_log import read_csv
from .table2_stages import PROVENANCE, provenance_path, run_state
from .table2_stats import VERDICTS, bootstrap_metric, paired_difference, verdict
from .tables import PAPER_TABLE2, SCENES

__all__ = ["Row", "load_row", "discover", "same_episodes", "stale_summary", "ended", "portable_text", "latency_effects",
           "export", "restore", "comparison_markdown", "claims", "training_curves", "METHOD_COLOURS", "ENCODER_METHODS"]

ENCODER_METHODS = METHOD_NAMES
"""Our method names (``sacfae.cli.METHOD_NAMES``); ``rae`` is Table 2's SAC_RAE, ``rae_deep`` a variant."""
PAPER_ROW = {"fae": "SAC_FAE", "rae": "SAC_RAE", "cnn": "SAC_CNN", "vit": "SAC_ViT", "rae_deep": "SAC_RAE",
             "ego": "EGO-Planner", "fast": "FAST-Planner"}
"""The paper's row each of ours is compared with (``goal``, the blind controller, has none)."""
METHOD_COLOURS = {"fae": "#2166ac", "rae": "#762a83", "cnn": "#bf812d", "vit": "#35978f", "rae_deep": "#c51b7d",
                  "goal": "#777777", "ego": "#8c510a", "fast": "#01665e"}
"""One colour per method family in every grid figure (SAC_FAE blue, as in the paper's Fig. 6;
none of them the outcome colours of ``sacfae.plotting``)."""
COLUMNS = ("SR", "CR", "TR", "SPL", "Avg", "Max")
_LEARNED = re.compile(r"^eval_(?P<encoder>.+)_seed(?P<seed>\d+)$")
_REFERENCE = re.compile(r"^eval_(?P<family>[a-z]+)(?:_(?P<camera>\d+x\d+))?(?:_(?P<latency>latency.*))?$")


@dataclass
class Row:
    """One evaluation folder of the grid."""

    folder: Path
    family: str
    """Encoder name (learned) or controller name (``goal``, ``ego``, ``fast``)."""
    seed: int | None = None
    """Training seed (learned rows only)."""
    label: str = ""
    metrics: dict = field(default_factory=dict)
    """scene -> ``sacfae.metrics.SceneMetrics``."""
    episodes: dict = field(default_factory=dict)
    """scene -> column -> array, sorted by episode index."""
    config: dict = field(default_factory=dict)

    @property
    def name(self) -> str:
        return self.folder.name

    @property
    def learned(self) -> bool:
        return self.seed is not None


def _read_episodes(path: Path) -> dict[str, dict[str, np.ndarray]]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    out: dict[str, dict[str, np.ndarray]] = {}
    for scene in dict.fromkeys(r["scene"] for r in rows):
        mine = sorted((r for r in rows if r["scene"] == scene), key=lambda r: int(r["episode"]))
        cols = {}
        for key in mine[0]:
            if key in ("scene", "outcome"):
                cols[key] = np.array([r[key] for r in mine])
            else:
                cols[key] = np.array([float(r[key]) for r in mine])
        out[scene] = cols
    return out


def _reference_label(name: str) -> tuple[str, str]:
    m = _REFERENCE.match(name)
    if not m:
        return name.removeprefix("eval_"), name.removeprefix("eval_")
    family = m["family"]
    base = {"goal": "blind goal seeking", "ego": "EGO-style planner", "fast": "FAST-style planner"}.get(family, family)
    parts = [p for p in (m["camera"], (m["latency"] or "").replace("latency", "latency ").replace("ms", " ms")
                         .replace("_", "").strip() or None) if p]
    return family, base + (f" ({', '.join(parts)})" if parts else "")


def load_row(folder: Path) -> Row:
    """One evaluation folder (``metrics.json`` + ``episodes.csv``) as a :class:`Row` without its
    family, seed or label (:func:`discover` names them from the folder)."""
    folder = Path(folder)
    _, metrics, config = read_metrics(folder)
    return Row(folder, "", metrics=metrics, config=config, episodes=_read_episodes(folder / "episodes.csv"))


def discover(grid: Path) -> list[Row]:
    """Every evaluation row of a grid folder (``eval_*`` with a ``metrics.json`` and an
    ``episodes.csv``): learned rows in :data:`ENCODERS` order then by seed, then reference rows."""
    learned, reference = [], []
    for folder in sorted(Path(grid).glob("eval_*")):
        if not ((folder / "metrics.json").is_file() and (folder / "episodes.csv").is_file()):
            continue
        row = load_row(folder)
        m = _LEARNED.match(folder.name)
        if m and m["encoder"] in ENCODERS:
            row.family, row.seed = m["encoder"], int(m["seed"])
            row.label = f"{ENCODER_METHODS.get(row.family, row.family)} seed {row.seed}"
            learned.append(row)
        else:
            row.family, row.label = _reference_label(folder.name)
            reference.append(row)
    learned.sort(key=lambda r: (ENCODERS.index(r.family), r.seed))
    reference.sort(key=_reference_order)
    return learned + reference


def _reference_order(row: Row):
    m = _REFERENCE.match(row.name)
    families = ("goal", "ego", "fast")
    if not m:
        return (len(families), 0, "", row.name)
    pixels = 0 if not m["camera"] else int(m["camera"].split("x")[0]) * int(m["camera"].split("x")[1])
    return (families.index(m["family"]) if m["family"] in families else len(families), pixels,
            m["latency"] or "", row.name)


# -- per-episode values and aggregates ------------------------------------------------------------
def _values(row: Row, scene: str, column: str) -> np.ndarray:
    e = row.episodes[scene]
    if column == "SR":
        return e["success"]
    if column == "CR":
        return e["crash"]
    if column == "TR":
        return e["timeout"]
    if column == "SPL":  # the one definition (sacfae.metrics): l_i up to the success region
        radius = row.config.get("nav_config", {}).get("task", {}).get("success_radius", SUCCESS_RADIUS)
        return spl_per_episode(e["success"], e["start_goal_distance"], e["path_length"], radius)
    if column == "Avg":
        return e["path_length"] / e["flight_time"]
    if column == "Max":
        return e["max_speed"]
    raise KeyError(column)


def same_episodes(a: Row, b: Row, scene: str) -> bool:
    """Whether rows ``a`` and ``b`` flew the same episodes of ``scene`` (index, env seed and slot)."""
    ea, eb = a.episodes.get(scene), b.episodes.get(scene)
    if ea is None or eb is None or len(ea["episode"]) != len(eb["episode"]):
        return False
    return all(np.array_equal(ea[k], eb[k]) for k in ("episode", "env_seed", "slot"))


@dataclass
class Method:
    """A row of the comparison: a learned encoder (its seeds) or one reference row."""

    key: str
    label: str
    family: str
    rows: list[Row]

    @property
    def learned(self) -> bool:
        return self.rows[0].learned

    def matrix(self, scene: str, column: str = "SR") -> np.ndarray:
        return np.stack([_values(r, scene, column) for r in self.rows])

    def scenes(self) -> list[str]:
        common = set(self.rows[0].episodes)
        for r in self.rows[1:]:
            common &= set(r.episodes)
        return [s for s in SCENES if s in common] + sorted(common - set(SCENES))

    def paired(self, scene: str) -> bool:
        return all(same_episodes(self.rows[0], r, scene) for r in self.rows[1:])


def methods(rows: Sequence[Row]) -> list[Method]:
    out: dict[str, Method] = {}
    for r in rows:
        key = r.family if r.learned else r.name
        if key not in out:
            label = ENCODER_METHODS.get(r.family, r.family) if r.learned else r.label
            out[key] = Method(key, label, r.family, [])
        out[key].rows.append(r)
    return list(out.values())


def aggregate(method: Method, scene: str, resamples: int = 10_000) -> dict[str, dict]:
    """column -> ``bootstrap_metric`` result over the method's seeds and episodes."""
    if not method.paired(scene):
        raise ValueError(f"{method.label}: its seeds flew different episodes in {scene}; cannot aggregate")
    return {c: bootstrap_metric(method.matrix(scene, c), c, resamples=resamples) for c in COLUMNS}


# -- comparison.md --------------------------------------------------------------------------------
def _fmt(v: float, lo: float | None = None, hi: float | None = None, digits: int = 2) -> str:
    if lo is None:
        return f"{v:.{digits}f}"
    return f"{v:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def _line(cells) -> str:
    return "| " + " | ".join(cells) + " |"


def _table_rows(ms: Sequence[Method], resamples: int):
    """(label, scene -> column -> (value, low, high), N text) for every row of ours, in order."""
    out = []
    for m in ms:
        if m.learned and len(m.rows) > 1:
            cells, ns = {}, {}
            for s in m.scenes():
                agg = aggregate(m, s, resamples)
                cells[s] = {c: (agg[c]["value"], agg[c]["low"], agg[c]["high"]) for c in COLUMNS}
                ns[s] = f"{agg['SR']['seeds']} x {agg['SR']['episodes']}"
            out.append((f"**{m.label}, {len(m.rows)} seeds (mean)**", cells, ns))
        for r in m.rows:
            cells, ns = {}, {}
            for s, sm in r.metrics.items():
                d = sm.as_dict()
                cells[s] = {c: (d[c].value, d[c].low, d[c].high) for c in COLUMNS}
                ns[s] = f"1 x {d['SR'].n}"
            out.append((r.label if m.learned else m.label, cells, ns))
    return out


def comparison_markdown(rows: Sequence[Row], resamples: int = 10_000, title: str = "Table 2 grid") -> str:
    ms = methods(rows)
    ours = _table_rows(ms, resamples)
    scenes = [s for s in SCENES if any(s in cells for _, cells, _ in ours)]
    t2 = ("SR", "CR", "SPL", "Avg", "Max")
    lines = [f"# {title}: ours beside the paper's Table 2", "",
             "Paper: Drones 2023, 7(10), 609, Table 2 (50 episodes per scene, UE4 forests). Ours: every row flew "
             "the same seeded episodes (same forests, starts, goals, sensor noise); speeds in m/s.", "",
             "## Table 2 layout (point values)", ""]
    head = ["Method"] + [f"{s} {c}" for s in scenes for c in t2]
    lines += [_line(head), _line(["---"] + ["---:"] * (len(head) - 1))]
    for method, by_scene in PAPER_TABLE2.items():
        lines.append(_line([f"{method} (paper)"] + [_fmt(by_scene[s][c]) if s in by_scene else "—"
                                                    for s in scenes for c in t2]))
    for label, cells, _ in ours:
        lines.append(_line([f"{label} (ours)"] + [_fmt(cells[s][c][0]) if s in cells else "—"
                                                  for s in scenes for c in t2]))
    for s in scenes:
        lines += ["", f"## {s} (95 % intervals)", ""]
        head = ["Method", "seeds x episodes", *(f"{c}" for c in COLUMNS)]
        lines += [_line(head), _line(["---", "---:"] + ["---:"] * len(COLUMNS))]
        for method, by_scene in PAPER_TABLE2.items():
            row = by_scene.get(s, {})
            lines.append(_line([f"{method} (paper)", "1 x 50"] + [_fmt(row[c]) if c in row else "—" for c in COLUMNS]))
        for label, cells, ns in ours:
            if s in cells:
                lines.append(_line([f"{label} (ours)", ns[s]] + [_fmt(*cells[s][c]) for c in COLUMNS]))
    lines += ["", "Intervals: an aggregated learned row (bold) has the seed-and-episode bootstrap of "
              "`sacfae.table2_stats` (seeds and episodes resampled, crossed; its value is the mean over seeds; "
              "Max is the mean of the seeds' maxima); a single seed or a reference row has its evaluation's own "
              "(Wilson for SR, CR, TR; episode bootstrap for SPL, Avg; Max's upper bound is the observed maximum). "
              "A bootstrap interval collapses to a point when every episode has the same outcome (0 or all of "
              "N): read such a row with its seeds' Wilson intervals. "
              "The paper gives no intervals and does not print TR (= 1 - SR - CR there).", ""]
    return "\n".join(lines)


# -- claims ---------------------------------------------------------------------------------------
def claims(rows: Sequence[Row], resamples: int = 10_000) -> list[dict]:
    """SR difference SAC_FAE - X per scene with its paired interval and verdict (module docstring)."""
    ms = methods(rows)
    fae = next((m for m in ms if m.key == "fae"), None)
    out = []
    if fae is None:
        return out
    for other in ms:
        if other is fae or other.family not in PAPER_ROW:
            continue
        paper_other = PAPER_ROW[other.family]
        for s in fae.scenes():
            claim = {"claim": f"SAC_FAE vs {other.label}", "scene": s, "other": other.key,
                     "paper_row": paper_other, "seeds_fae": len(fae.rows), "seeds_other": len(other.rows)}
            paper_diff = PAPER_TABLE2["SAC_FAE"][s]["SR"] - PAPER_TABLE2[paper_other][s]["SR"]
            claim["paper_difference"] = round(paper_diff, 4)
            if s not in other.scenes():
                out.append({**claim, "verdict": "row missing for this scene"})
                continue
            if not (fae.paired(s) and other.paired(s) and same_episodes(fae.rows[0], other.rows[0], s)):
                out.append({**claim, "verdict": "not comparable: the rows flew different episodes"})
                continue
            d = paired_difference(fae.matrix(s), other.matrix(s), resamples=resamples)
            out.append({**claim, **{k: d[k] for k in ("difference", "low", "high", "a", "b", "episodes")},
                        "verdict": verdict(d["low"], d["high"], paper_diff)})
    return out


def claims_markdown(items: Sequence[dict]) -> str:
    lines = ["# Claims of Table 2, tested", "",
             "SR difference SAC_FAE minus the other method, per scene, ours with a paired 95 % interval that "
             "accounts for both the training seeds and the episodes (`sacfae.table2_stats`: seeds resampled per "
             "method, one episode resample shared by both rows, since every row flew the same episodes). "
             "Verdict: **reproduced** when the interval lies on the paper's side of 0, **reversed** when it lies "
             "on the other side, else **not resolved at this scale**.", "",
             _line(["Claim", "Scene", "Paper ΔSR", "Ours ΔSR [95 %]", "SR FAE / other", "seeds", "episodes",
                    "Verdict"]),
             _line(["---", "---", "---:", "---:", "---:", "---:", "---:", "---"])]
    for c in items:
        if "difference" in c:
            ours = _fmt(c["difference"], c["low"], c["high"])
            srs = f"{c['a']:.2f} / {c['b']:.2f}"
            eps = str(c["episodes"])
        else:
            ours, srs, eps = "—", "—", "—"
        lines.append(_line([c["claim"], c["scene"], f"{c['paper_difference']:+.2f}", ours, srs,
                            f"{c['seeds_fae']} / {c['seeds_other']}", eps, f"**{c['verdict']}**"]))
    return "\n".join(lines) + "\n"


# -- latency --------------------------------------------------------------------------------------
_LATENCY_VERDICTS = ("latency costs SR", "latency adds SR", "not resolved")
"""The verdicts of :func:`latency_effects`, in the order of ``table2_stats.VERDICTS``."""


def latency_effects(rows: Sequence[Row], resamples: int = 10_000) -> list[dict]:
    """Per planner row flown with a latency (``eval_<planner>[_<camera>]_latency<MS>ms``) and scene:
    its SR minus that of the same planner and camera without latency, paired on the episodes, with
    the interval and verdict of :func:`sacfae.table2_stats.paired_difference` ("latency costs SR"
    when the interval lies below 0, "latency adds SR" above, else "not resolved")."""
    by_name = {r.name: r for r in rows if not r.learned}
    out = []
    for r in rows:
        m = _REFERENCE.match(r.name)
        if r.learned or not m or not m["latency"]:
            continue
        base = by_name.get(r.name[: -len("_" + m["latency"])])
        if base is None:
            continue
        for s in [x for x in SCENES if x in r.episodes and x in base.episodes]:
            item = {"row": r.name, "label": r.label, "without": base.name, "scene": s}
            if not same_episodes(r, base, s):
                out.append({**item, "verdict": "not comparable: the rows flew different episodes"})
                continue
            d = paired_difference(_values(r, s, "SR")[None], _values(base, s, "SR")[None], resamples=resamples)
            # The sign test of table2_stats with "latency costs SR" as the claim.
            v = dict(zip(VERDICTS, _LATENCY_VERDICTS))[verdict(d["low"], d["high"], -1.0)]
            out.append({**item, **{k: d[k] for k in ("difference", "low", "high", "a", "b", "episodes")},
                        "verdict": v})
    return out


def latency_markdown(items: Sequence[dict]) -> str:
    lines = ["# What the planners' latency costs", "",
             "SR of each planner row flown acting on frames as old as the given latency, minus the same planner and "
             "camera without latency (the simulation waits while it plans), on the same episodes: paired episode "
             "bootstrap 95 % interval (`sacfae.table2_stats`).", "",
             _line(["Row", "Scene", "SR with / without", "ΔSR [95 %]", "episodes", "Verdict"]),
             _line(["---", "---", "---:", "---:", "---:", "---"])]
    for c in items:
        if "difference" in c:
            lines.append(_line([c["label"], c["scene"], f"{c['a']:.2f} / {c['b']:.2f}",
                                _fmt(c["difference"], c["low"], c["high"]), str(c["episodes"]), c["verdict"]]))
        else:
            lines.append(_line([c["label"], c["scene"], "—", "—", "—", c["verdict"]]))
    return "\n".join(lines) + "\n"


# -- figures --------------------------------------------------------------------------------------
def plot_sr(rows: Sequence[Row], path: Path, resamples: int = 10_000) -> Path:
    """SR with 95 % intervals per method and scene, per-seed dots, the paper's values as hollow
    diamonds; writes ``path`` and a CSV of the plotted numbers beside it."""
    plt = pyplot()
    from matplotlib.lines import Line2D

    ms = methods(rows)
    first = rows[0].config.get("nav_config", {}).get("camera", {})
    _marker.base_pixels = first.get("width", 0) * first.get("height", 0)
    scenes = [s for s in SCENES if any(s in m.scenes() for m in ms)]
    width = 0.8 / max(1, len(ms))
    fig, ax = plt.subplots(figsize=(min(18.0, max(6.0, 0.32 * len(ms) * len(scenes) + 2.5)), 4.6),
                           layout="constrained")
    records = []
    for j, m in enumerate(ms):
        colour = METHOD_COLOURS.get(m.family, "#333333")
        for i, s in enumerate(scenes):
            if s not in m.scenes():
                continue
            x = i - 0.4 + width * (j + 0.5)
            if m.learned and len(m.rows) > 1:
                a = aggregate(m, s, resamples)["SR"]
                value, lo, hi, per_seed = a["value"], a["low"], a["high"], a["per_seed"]
            else:
                e = m.rows[0].metrics[s].success_rate
                value, lo, hi, per_seed = e.value, e.low, e.high, [e.value]
            marker, face = _marker(m)
            ax.errorbar([x], [value], yerr=[[value - lo], [hi - value]], fmt=marker, color=colour, mfc=face or colour,
                        ms=6, capsize=3, lw=1.4)
            if len(per_seed) > 1:
                ax.plot([x] * len(per_seed), per_seed, ".", color=colour, ms=3, alpha=0.7)
            paper = PAPER_TABLE2.get(PAPER_ROW.get(m.family, ""), {}).get(s, {}).get("SR")
            if paper is not None:
                ax.plot([x], [paper], "D", mfc="none", mec="k", ms=7, mew=1.2)
            records.append({"method": m.label, "scene": s, "sr": value, "low": lo, "high": hi,
                            "seeds": len(m.rows), "per_seed": " ".join(f"{v:.4f}" for v in per_seed),
                            "paper_sr": "" if paper is None else paper})
    ax.set_xticks(range(len(scenes)), [f"{s}" for s in scenes])
    ax.set_xlim(-0.5, len(scenes) - 0.5)
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("evaluation scene")
    ax.set_ylabel("success rate SR (95 % interval)")
    ax.grid(axis="y", alpha=0.3)
    handles = [Line2D([], [], color=METHOD_COLOURS.get(m.family, "#333333"), marker=_marker(m)[0],
                      mfc=_marker(m)[1] or METHOD_COLOURS.get(m.family, "#333333"), ls="",
                      label=m.label + (f" ({len(m.rows)} seeds; dots: each seed)" if len(m.rows) > 1 else ""))
               for m in ms]
    handles.append(Line2D([], [], marker="D", mfc="none", mec="k", ls="", label="paper, Table 2"))
    fig.legend(handles=handles, loc="outside right center", fontsize=7, frameon=False)
    fig.suptitle("Success rate per method and scene: ours (95 % intervals) and the paper's", fontsize=9)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    _write_csv(path.with_suffix(".csv"), records)
    return path


def _marker(m: Method) -> tuple[str, str | None]:
    """Marker and face colour of a method: learned o; a reference row s, or ^ where its camera is
    larger than the first row's (the planners at 160x120 beside the learned rows' 32x24); hollow
    with a planner latency."""
    if m.learned:
        return "o", None
    ref = _REFERENCE.match(m.rows[0].name)
    if not ref:
        return "s", None
    camera = m.rows[0].config.get("nav_config", {}).get("camera", {})
    marker = "^" if camera.get("width", 0) * camera.get("height", 0) > _marker.base_pixels else "s"
    return marker, ("white" if ref["latency"] else None)


_marker.base_pixels = 0


def _write_csv(path: Path, records: list[dict]) -> None:
    if not records:
        path.write_text("")
        return
    with open(path, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(records[0]))
        w.writeheader()
        w.writerows(records)


def _progress(path: Path) -> tuple[np.ndarray, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    pts = [(float(r["train/episodes"]), float(r["train/return"])) for r in rows
           if r.get("train/episodes") not in (None, "") and r.get("train/return") not in (None, "")]
    pts = [(e, v) for e, v in pts if math.isfinite(e) and math.isfinite(v)]
    if not pts:
        return np.zeros(0), np.zeros(0)
    e, v = np.array(pts).T
    order = np.argsort(e, kind="stable")
    return e[order], v[order]


def training_curves(grid: Path, window: int = 25) -> dict[str, dict]:
    """encoder -> {"episode", "mean", "std", "min", "max", "seeds" (per episode), "runs"}: each
    run's ``train/return`` against ``train/episodes`` interpolated to every whole episode of its
    range, smoothed by a trailing mean over ``window`` episodes; then across seeds. Only finished
    trainings (``run_state == "done"``): a run still training would drag the mean's tail."""
    runs: dict[str, list[tuple[int, np.ndarray, np.ndarray]]] = {}
    for folder in sorted(Path(grid).iterdir()):
        m = re.match(r"^(?P<encoder>.+)_seed(?P<seed>\d+)$", folder.name)
        if not (m and m["encoder"] in ENCODERS and (folder / "progress.csv").is_file()):
            continue
        if run_state(folder) != "done":
            continue
        e, v = _progress(folder / "progress.csv")
        if len(e) == 0:
            continue
        grid_e = np.arange(1, int(e.max()) + 1, dtype=float)
        y = np.interp(grid_e, e, v)  # before the first logged round: its value
        c = np.cumsum(np.r_[0.0, y])
        lo = np.maximum(0, np.arange(len(y)) + 1 - window)
        smooth = (c[np.arange(len(y)) + 1] - c[lo]) / (np.arange(len(y)) + 1 - lo)
        runs.setdefault(m["encoder"], []).append((int(m["seed"]), grid_e, smooth))
    out = {}
    for enc in [e for e in ENCODERS if e in runs]:
        n = max(len(g) for _, g, _ in runs[enc])
        stack = np.full((len(runs[enc]), n), np.nan)
        for k, (_, g, y) in enumerate(runs[enc]):
            stack[k, : len(y)] = y
        with np.errstate(all="ignore"):
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                out[enc] = {"episode": np.arange(1, n + 1), "mean": np.nanmean(stack, 0), "std": np.nanstd(stack, 0),
                            "min": np.nanmin(stack, 0), "max": np.nanmax(stack, 0),
                            "seeds": np.isfinite(stack).sum(0), "runs": sorted(s for s, _, _ in runs[enc])}
    return out


def plot_training_return(grid: Path, path: Path, window: int = 25) -> Path | None:
    """Fig. 6: mean training return over seeds against episode, min-max band; CSV beside it."""
    curves = training_curves(grid, window)
    if not curves:
        return None
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(7.5, 4.2), layout="constrained")
    records = []
    for enc, c in curves.items():
        colour = METHOD_COLOURS.get(enc, "#333333")
        label = f"{ENCODER_METHODS.get(enc, enc)} (mean of {len(c['runs'])} seed{'s' * (len(c['runs']) > 1)})"
        ax.plot(c["episode"], c["mean"], color=colour, lw=1.5, label=label)
        if len(c["runs"]) > 1:
            ax.fill_between(c["episode"], c["min"], c["max"], color=colour, alpha=0.18, lw=0)
        for i in range(len(c["episode"])):
            records.append({"encoder": enc, "episode": int(c["episode"][i]), "mean": round(float(c["mean"][i]), 4),
                            "std": round(float(c["std"][i]), 4), "min": round(float(c["min"][i]), 4),
                            "max": round(float(c["max"][i]), 4), "seeds": int(c["seeds"][i])})
    if any(len(c["runs"]) > 1 for c in curves.values()):
        ax.plot([], [], color="#999999", lw=6, alpha=0.3, label="band: min-max over the seeds")
    ax.set_xlabel("training episode")
    ax.set_ylabel(f"training return (trailing mean over {window} episodes)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, frameon=False, loc="best")
    ax.set_title("Average return while training (cf. the paper's Fig. 6)", fontsize=9)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    _write_csv(path.with_suffix(".csv"), records)
    return path


# -- commands.txt ---------------------------------------------------------------------------------
def _provenance(folder: Path) -> list[dict]:
    path = provenance_path(folder)
    if not path.is_file():
        return []
    try:
        return json.loads(path.read_text())["runs"]
    except (ValueError, KeyError, TypeError):
        return []


def _rebuilt_command(folder: Path) -> str | None:
    if (folder / "config.json").is_file():  # a training run
        cfg = json.loads((folder / "config.json").read_text())
        argv = ["--preset", str(cfg.get("preset")), "--encoder", str(cfg["model"]["encoder"]),
                "--density", str(cfg["env"]["forest"]["density"]), "--seed", str(cfg.get("seed")),
                "--episodes", str(cfg["train"]["episodes"]), "--output", str(folder)]
        return "sacfae-train " + shlex.join(argv)
    if (folder / "metrics.json").is_file():
        cfg = json.loads((folder / "metrics.json").read_text())["config"]
        return (f"sacfae-evaluate [{cfg.get('policy')}] --scenes {','.join(cfg.get('scenes', []))} --episodes "
                f"{cfg.get('episodes')} --seed {cfg.get('seed')} --num-envs {cfg.get('num_envs')} --device "
                f"{cfg.get('device')} --output {folder}")
    return None


def commands_text(grid: Path) -> str:
    grid = Path(grid)
    folders = sorted(p for p in grid.iterdir() if p.is_dir() and p.name != PROVENANCE)
    lines = [f"# The commands behind {grid} (one block per stage folder; provenance from "
             f"{grid / PROVENANCE}/<folder>.json)", ""]
    for folder in folders:
        records = _provenance(folder)
        lines.append(f"[{folder.name}]")
        if records:
            for r in records:
                dirty = " (work tree had uncommitted changes)" if r.get("dirty") else ""
                lines.append(f"  {r['command']}")
                lines.append(f"    commit: {r.get('commit') or 'unknown'}{dirty}; finished {r.get('finished_utc')}; "
                             f"{r.get('seconds')} s; exit {r.get('exit_code')}; host {r.get('host')}")
        elif (folder / "config.json").is_file() and not ended(folder):
            # A training still under way (no summary, or one left by an earlier stop): its stage
            # writes its provenance when it ends.
            lines.append("  in progress: its command, commit and wall time are recorded when its stage ends")
        else:
            rebuilt = _rebuilt_command(folder)
            if rebuilt is None:
                lines.pop()
                continue
            lines.append(f"  {rebuilt}")
            lines.append("    commit: not recorded (this stage ran before stages recorded their provenance; "
                         "command rebuilt from its config)")
        lines.append("")
    return "\n".join(lines)


# -- export ---------------------------------------------------------------------------------------
GRID_MARK = "<grid>"
"""What the exported files write for the grid's own folder: results travel to other machines, and
this machine's path means nothing there (``<grid>/fae_seed0`` is the run folder inside the grid)."""


def portable_text(text: str, grid: Path) -> str:
    """``text`` with the grid folder's absolute path (and the path as given) written as ``<grid>``."""
    for form in sorted({str(Path(grid).resolve()), str(grid)}, key=len, reverse=True):
        text = text.replace(form, GRID_MARK)
    return text


def stale_summary(run: Path) -> bool:
    """A ``summary.json`` left by an earlier stop of a training that has gone on since (its log
    has more episodes than the summary counts): not exported, so no file says the run ended there."""
    counted = json.loads((run / "summary.json").read_text()).get("counters", {}).get("episodes", 0)
    log = run / "progress.csv"
    logged = [float(r["train/episodes"]) for r in read_csv(log) if "train/episodes" in r] if log.is_file() else []
    return bool(logged) and max(logged) > float(counted)


def ended(run: Path) -> bool:
    """Whether ``run`` holds the ``summary.json`` of its last stop: present and not
    :func:`stale_summary`. A training folder without one is under way (or was cut off)."""
    return (run / "summary.json").is_file() and not stale_summary(run)


RESTORED_FILES = ("metrics.json", "episodes.csv", "summary.json", "progress.csv", "config.json")
"""The files of an exported row or training folder that :func:`restore` brings back."""


def restore(exported: Path, grid: Path) -> tuple[list[str], list[str], list[str]]:
    """Write an export's rows and trainings back into a grid folder, so that a reproduction
    continued on another machine (with this export committed, its grid folder gone) exports its
    earlier rows beside its new ones: each ``eval_*`` folder and each finished ``<enc>_seed<S>``
    training of ``exported`` with its :data:`RESTORED_FILES` (``<grid>`` written as the grid's
    path) and its ``provenance.json`` as ``grid/provenance/<folder>.json``. Trainings come back
    without their checkpoints: a finished one counts as done (its evaluation is kept; asked for
    more episodes it cannot be resumed, ``table2_stages.run_state``: 'restored'). A training that
    had not finished when exported is not restored (its log alone cannot be continued: the
    reproduction trains it again), nor is a folder the grid already has. Returns (folders
    restored, folders the grid already had, unfinished trainings left out)."""
    exported, grid = Path(exported), Path(grid)
    if not (exported / "commands.txt").is_file():
        raise FileNotFoundError(f"{exported}: not an export of a Table 2 grid (no commands.txt)")
    here = str(grid.resolve())
    restored, kept, unfinished = [], [], []
    for folder in sorted(p for p in exported.iterdir() if p.is_dir()):
        if not any((folder / name).is_file() for name in ("metrics.json", "config.json")):
            continue
        if (folder / "config.json").is_file() and run_state(folder) != "done":  # no checkpoint: its summary decides
            unfinished.append(folder.name)
            continue
        dest = grid / folder.name
        if dest.exists():
            kept.append(folder.name)
            continue
        dest.mkdir(parents=True)
        for name in RESTORED_FILES:
            if (folder / name).is_file():
                (dest / name).write_text((folder / name).read_text().replace(GRID_MARK, here))
        if (folder / "provenance.json").is_file():
            provenance_path(dest).parent.mkdir(exist_ok=True)
            provenance_path(dest).write_text((folder / "provenance.json").read_text().replace(GRID_MARK, here))
        restored.append(folder.name)
    return restored, kept, unfinished


def export(grid: Path, output: Path, resamples: int = 10_000, window: int = 25) -> dict[str, Path]:
    """Write every file of the module docstring under ``output``; returns them by name."""
    grid, output = Path(grid), Path(output)
    rows = discover(grid)
    if not rows:
        raise FileNotFoundError(f"{grid}: no evaluation rows (eval_*/metrics.json + episodes.csv) to export")
    output.mkdir(parents=True, exist_ok=True)
    written: dict[str, Path] = {}
    for r in rows:
        dest = output / r.name
        dest.mkdir(exist_ok=True)
        for name in ("metrics.json", "episodes.csv"):
            (dest / name).write_text(portable_text((r.folder / name).read_text(), grid))
        if provenance_path(r.folder).is_file():
            (dest / "provenance.json").write_text(portable_text(provenance_path(r.folder).read_text(), grid))
    for run in sorted(p.parent for p in Path(grid).glob("*_seed*/config.json")):  # each training's own files
        dest = output / run.name
        dest.mkdir(exist_ok=True)
        for name in ("summary.json", "progress.csv", "config.json"):
            if (run / name).is_file() and (name != "summary.json" or ended(run)):
                (dest / name).write_text(portable_text((run / name).read_text(), grid))
        if provenance_path(run).is_file():
            (dest / "provenance.json").write_text(portable_text(provenance_path(run).read_text(), grid))
    (output / "commands.txt").write_text(portable_text(commands_text(grid), grid))
    written["commands"] = output / "commands.txt"
    (output / "comparison.md").write_text(comparison_markdown(rows, resamples, title=f"Table 2 grid `{grid.name}`"))
    written["comparison"] = output / "comparison.md"
    written["sr_figure"] = plot_sr(rows, output / "table2_sr.png", resamples)
    fig6 = plot_training_return(grid, output / "fig6_training_return.png", window)
    if fig6 is not None:
        written["fig6"] = fig6
    items = claims(rows, resamples)
    (output / "claims.md").write_text(claims_markdown(items))
    (output / "claims.json").write_text(json.dumps(items, indent=2) + "\n")
    written["claims"] = output / "claims.md"
    latency = latency_effects(rows, resamples)
    if latency:
        (output / "latency.md").write_text(latency_markdown(latency))
        (output / "latency.json").write_text(json.dumps(latency, indent=2) + "\n")
        written["latency"] = output / "latency.md"
    print(f"exported {len(rows)} rows of {grid} to {output}: " + ", ".join(p.name for p in written.values()))
    return written
