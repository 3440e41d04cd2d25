"""How success grows with wall time: the periodic greedy evaluations of several training runs.

For each run folder (its ``progress.csv``, ``config.json`` and, once finished, ``summary.json``):
the validation success rate of every periodic evaluation (``train.eval_episodes`` seeded medium
episodes) against the run's wall-clock time, and, where the run finished, its closing comparison
(the kept policy and the blind goal-seeking controller on the same 100 held-out episodes, with
their 95 % intervals) drawn at the run's end. Writes ``learning_time_curve.csv`` (the
validations), ``learning_time_curve_final.csv`` (the closing comparisons) and
``learning_time_curve.png`` into ``--output``.

    python recipes/learning_time_curve.py runs/seed0 runs/seed1 runs/seed2 --output docs/
    python recipes/learning_time_curve.py runs/a runs/b --labels "laptop,laptop-card" --output curve/

Each run is named in the legend by ``--labels`` (one per run, in order; default ``seed N``), and
the title names the runs' presets (``config.json``); both CSVs carry the label in their
``label`` column, since two runs may share a folder name and a seed. A label cannot hold a comma.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from sacfae.cli import Parser, check_output_path  # noqa: E402
from sacfae.run_log import read_csv  # noqa: E402

COLUMNS = ("run", "label", "seed", "episodes", "elapsed_s", "eval_success_rate", "eval_episodes")
FINAL_COLUMNS = ("run", "label", "seed", "elapsed_s", "policy", "success_rate", "low", "high")


def run_rows(folder: Path) -> tuple[list[dict], dict | None, dict]:
    """Evaluation rows of one run, its summary (None while unfinished) and its config."""
    config = json.loads((folder / "config.json").read_text())
    rows = [{"run": folder.name, "seed": config["seed"], "episodes": int(r["train/episodes"]),
             "elapsed_s": round(r["time/elapsed_s"], 1), "eval_success_rate": r["eval/success_rate"],
             "eval_episodes": config["train"]["eval_episodes"]}
            for r in read_csv(folder / "progress.csv") if "eval/success_rate" in r]
    summary_path = folder / "summary.json"
    summary = json.loads(summary_path.read_text()) if summary_path.exists() else None
    return rows, summary, config


def main(argv=None) -> int:
    parser = Parser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path, help="training run folders")
    parser.add_argument("--output", type=Path, required=True, help="folder for the CSV and the PNG")
    parser.add_argument("--labels", default=None,
                        help="comma-separated legend names, one per run in order (default: 'seed N')")
    args = parser.parse_args(argv)
    labels = None
    if args.labels is not None:
        labels = [x.strip() for x in args.labels.split(",")]
        if len(labels) != len(args.runs) or not all(labels):
            parser.error(f"--labels {args.labels!r}: give {len(args.runs)} non-empty comma-separated names, one per run")
    for folder in args.runs:
        if not (folder / "progress.csv").is_file() or not (folder / "config.json").is_file():
            parser.error(f"{folder} is not a training run folder (no progress.csv / config.json)")
    try:
        check_output_path(args.output)
    except ValueError as err:
        parser.error(str(err))
    args.output.mkdir(parents=True, exist_ok=True)

    fig, ax = plt.subplots(figsize=(11, 4.5))
    table, finals, presets = [], [], []
    for i, folder in enumerate(args.runs):
        rows, summary, config = run_rows(folder)
        who = labels[i] if labels else f"seed {config['seed']}"
        rows = [{**r, "label": who} for r in rows]
        table += rows
        colour = f"C{i}"
        if config.get("preset") and config["preset"] not in presets:
            presets.append(config["preset"])
        minutes = [r["elapsed_s"] / 60 for r in rows]
        ax.plot(minutes, [r["eval_success_rate"] for r in rows], "o-", color=colour, markersize=3, alpha=0.6,
                label=f"{who}: validation ({config['train']['eval_episodes']} episodes)")
        final = (summary or {}).get("final") or {}
        if "learned" in final:
            end = summary["counters"]["elapsed_s"] / 60
            for name, marker in (("learned", "D"), ("blind", "x")):
                sr = final[name]["SR"]
                finals.append({"run": folder.name, "label": who, "seed": config["seed"], "elapsed_s": round(end * 60, 1),
                               "policy": name, "success_rate": sr["value"], "low": round(sr["low"], 4),
                               "high": round(sr["high"], 4)})
                ax.errorbar([end], [sr["value"]], yerr=[[sr["value"] - sr["low"]], [sr["high"] - sr["value"]]],
                            fmt=marker, color=colour, capsize=3, markersize=7,
                            label=f"{who}: {'kept policy' if name == 'learned' else 'blind'}, "
                                  f"100 held-out episodes")
    # From 0 and at least a minute wide: one validation alone would otherwise get an axis of
    # 0.93335-0.93360 min.
    ends = [line.get_xdata() for line in ax.get_lines()]
    last = max((float(max(x)) for x in ends if len(x)), default=0.0)
    ax.set_xlim(0.0, max(1.0, 1.05 * last))
    ax.set_xlabel("wall-clock time of the run (minutes)")
    ax.set_ylabel("success rate, medium forest")
    ax.set_ylim(-0.03, 1.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # beside the axes: never over a curve
    title = " / ".join(presets) + (" preset" if len(presets) == 1 else " presets") if presets else "training runs"
    ax.set_title(f"{title}: success rate against wall time")
    fig.tight_layout()
    png = args.output / "learning_time_curve.png"
    fig.savefig(png, dpi=110)
    plt.close(fig)
    path = args.output / "learning_time_curve.csv"
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(table)
    final_path = args.output / "learning_time_curve_final.csv"
    with open(final_path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FINAL_COLUMNS)
        writer.writeheader()
        writer.writerows(finals)
    print(f"wrote {path}, {final_path} and {png}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
