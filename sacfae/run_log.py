"""Run logger (docs/DESIGN.md §8.9): one CSV always (``progress.csv``), TensorBoard optionally, namespaced
keys (``train/*``, ``eval/*``, ``loss/*``, ``reward/<term>``, ``time/*``).

Rows are plain floats: the trainer syncs device values once per row, never per step. The CSV's
columns are fixed when the logger opens (a row may leave some blank, e.g. ``eval/*`` between
evaluations). A resumed run (``resume_step``) first drops the CSV rows past its checkpoint's step,
and a last row cut short by a kill, and TensorBoard discards its events from that step on
(``purge_step``), so a resumed run neither loses nor duplicates rows in either.
"""

from __future__ import annotations

import csv
import math
import os
from pathlib import Path
from typing import Iterable, Mapping

STEP_KEY = "train/rounds"
NAMESPACES = ("train/", "eval/", "loss/", "reward/", "time/")


class RunLogger:
    """CSV (+ TensorBoard) logger with a fixed set of namespaced ``keys``.

    Args:
        folder: run folder; the CSV is ``folder/progress.csv``, TensorBoard files go to
            ``folder/tensorboard``.
        keys: every column that may be logged; ``STEP_KEY`` is added first.
        tensorboard: also write TensorBoard scalars.
        resume_step: continue the CSV (same columns) of a run resumed from this step; rows after
            it are dropped (see the module docstring). ``None``: start a new CSV.
    """

    def __init__(self, folder: str | os.PathLike, keys: Iterable[str], tensorboard: bool = False,
                 resume_step: int | None = None):
        self.folder = Path(folder)
        self.folder.mkdir(parents=True, exist_ok=True)
        self.path = self.folder / "progress.csv"
        keys = [k for k in dict.fromkeys(keys) if k != STEP_KEY]
        for k in keys:
            if not k.startswith(NAMESPACES):
                raise ValueError(f"log key {k!r} has no namespace; accepted prefixes: "
                                 f"{', '.join(NAMESPACES)}")
        self.keys = [STEP_KEY, *keys]
        self.dropped = 0
        if resume_step is not None and self.path.exists():
            with open(self.path, newline="") as f:
                header = next(csv.reader(f), None)
            if header != self.keys:
                raise ValueError(f"{self.path} has columns {header}, this run logs {self.keys}")
            self.dropped = self._truncate_after(resume_step)
        else:
            with open(self.path, "w", newline="") as f:
                csv.writer(f).writerow(self.keys)
        self._tb = None
        if tensorboard:
            from torch.utils.tensorboard import SummaryWriter

            purge = None if resume_step is None else resume_step + 1
            self._tb = SummaryWriter(str(self.folder / "tensorboard"), purge_step=purge)

    def log(self, row: Mapping[str, float], step: int) -> None:
        unknown = set(row) - set(self.keys)
        if unknown:
            raise KeyError(f"unknown log keys {sorted(unknown)}; this logger accepts {self.keys}")
        values = {STEP_KEY: step, **row}
        with open(self.path, "a", newline="") as f:
            csv.writer(f).writerow(["" if values.get(k) is None else values[k] for k in self.keys])
        if self._tb is not None:
            for k, v in row.items():
                if v is not None and not (isinstance(v, float) and math.isnan(v)):
                    self._tb.add_scalar(k, v, step)
            self._tb.flush()

    def _truncate_after(self, step: int) -> int:
        """Drop CSV rows whose step is > ``step`` (written after the checkpoint) and rows cut
        short; returns how many."""
        with open(self.path, newline="") as f:
            rows = list(csv.reader(f))
        header, body = rows[0], rows[1:]
        kept = [r for r in body if _complete(r, len(header)) and float(r[0]) <= step]
        tmp = self.path.with_suffix(".csv.tmp")
        with open(tmp, "w", newline="") as f:
            csv.writer(f).writerows([header, *kept])
        os.replace(tmp, self.path)
        return len(body) - len(kept)

    def close(self) -> None:
        if self._tb is not None:
            self._tb.close()
            self._tb = None


def _complete(row: list[str], width: int) -> bool:
    """A whole row: every column present and every cell a number or blank (a kill mid-write
    leaves a short or cut last line)."""
    if len(row) != width:
        return False
    try:
        for cell in row:
            if cell != "":
                float(cell)
    except ValueError:
        return False
    return True


def _run_title(folder: Path) -> str:
    import json

    title = f"learning curve of {folder.resolve().name}"
    try:
        cfg = json.loads((folder / "config.json").read_text())
        return (f"{title}: preset {cfg['preset']}, encoder {cfg['model']['encoder']}, "
                f"{cfg['env']['forest']['density']} forest, seed {cfg['seed']}")
    except (OSError, ValueError, KeyError, TypeError):
        return title


def read_csv(path: str | os.PathLike) -> list[dict[str, float]]:
    """The whole rows of a ``progress.csv`` as dicts of floats (blank cells omitted)."""
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    if not rows:
        return []
    header = rows[0]
    return [{k: float(v) for k, v in zip(header, r) if v != ""} for r in rows[1:] if _complete(r, len(header))]


def plot_learning_curve(csv_path: str | os.PathLike, png_path: str | os.PathLike) -> Path:
    """Learning-curve PNG from a ``progress.csv``: return and success rate against episodes
    (training episodes of each row, and the greedy evaluations where there are some), titled with
    the run's folder name and, from its ``config.json`` when there is one, preset, encoder, forest."""
    from .plotting import pyplot

    plt = pyplot()
    rows = read_csv(csv_path)
    fig, (ax_r, ax_s) = plt.subplots(1, 2, figsize=(10, 3.9))
    fig.suptitle(_run_title(Path(csv_path).parent), fontsize=10)
    for ax, key, label in ((ax_r, "return", "return"), (ax_s, "success_rate", "success rate")):
        for ns, style in (("train", "-"), ("eval", "o--")):
            pts = [(r["train/episodes"], r[f"{ns}/{key}"]) for r in rows if f"{ns}/{key}" in r]
            if pts:
                ax.plot(*zip(*pts), style, label=f"{ns}", markersize=4)
        ax.set_xlabel("finished training episodes")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend()
    ax_s.set_ylim(-0.05, 1.05)
    fig.tight_layout()
    fig.savefig(png_path, dpi=100)
    plt.close(fig)
    return Path(png_path)
