"""Two training settings compared on the same training seeds and the same evaluation episodes: the
success-rate difference per scene with a seed-and-episode 95 % interval, and what each setting's
trainings cost (wall time, updates) and when their kept policy was found.

A *setting* is one encoder's trainings in a grid folder of ``recipes/reproduce_table2.py`` (any
preset, any ``--set``): ``<grid>/<encoder>_seed<S>/`` (the run: ``summary.json``, ``progress.csv``)
and ``<grid>/eval_<encoder>_seed<S>/`` (its kept policy flown: ``metrics.json``, ``episodes.csv``).
Two settings are comparable when both grids evaluated with the same ``--eval-seed``,
``--eval-episodes`` and ``--num-envs``, so that episode ``i`` of a scene is the same forest, start
and goal for every row; :func:`compare` checks that pairing and refuses rows that are not paired.

The statistic is :func:`sacfae.table2_stats.paired_difference` (seeds resampled per setting, one
episode resample shared by both); the verdict is "A ahead" when the interval lies above 0, "B
ahead" when it lies below, else "not resolved". Every seed is reported, none picked.

    python recipes/compare_settings.py --a runs/card --b runs/table2_laptop --encoder fae --seeds 0,1,2 \\
        --names laptop-card,laptop --output results/card_vs_laptop
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

from .run_log import read_csv
from .table2_export import Method, ended, load_row, same_episodes
from .table2_stages import provenance_path
from .table2_stats import RESAMPLES, bootstrap_metric, paired_difference, verdict
from .table2_stats import VERDICTS as STATS_VERDICTS
from .tables import SCENES

__all__ = ["load_setting", "compare", "markdown", "flown_policy", "VERDICTS"]

VERDICTS = ("A ahead", "B ahead", "not resolved")


def flown_policy(grid: Path, row: str) -> str | None:
    """Which policy of its run an evaluation row flew, from the stage's recorded command
    (``OUT/provenance/<row>.json``): ``"best"`` (``best_policy.pt``), ``"last"``
    (``checkpoint.pt``), or ``None`` when no command was recorded."""
    path = provenance_path(Path(grid) / row)
    if not path.is_file():
        return None
    runs = json.loads(path.read_text()).get("runs", [])
    argv = runs[-1].get("argv", []) if runs else []
    for arg in argv:
        name = Path(str(arg)).name
        if name == "best_policy.pt":
            return "best"
        if name == "checkpoint.pt":
            return "last"
    return None


def _run_cost(run: Path, policy: str | None) -> dict:
    """Counters of a training folder (a summary left by an earlier stop is not read) and, for the
    policy the row flew, the validation it was chosen at: the best one (success rate, then
    return, the earliest of equals, as ``sacfae.trainer`` keeps it), the one its re-validation
    kept (``train.revalidate_top``: the success rate over all the episodes it flew), or the last one."""
    out: dict = {"run": run.name, "policy": policy}
    summary = run / "summary.json"
    revalidated = None
    if ended(run):
        finished = json.loads(summary.read_text())
        counters = finished.get("counters", {})
        out.update({k: counters.get(k) for k in ("episodes", "updates", "env_steps", "elapsed_s")})
        revalidated = next((r for r in finished.get("revalidation") or [] if r.get("kept")), None)
    log = run / "progress.csv"
    if log.is_file():
        evals = [r for r in read_csv(log) if "eval/success_rate" in r]
        out["validation"] = [{"episodes": r.get("train/episodes"), "elapsed_s": r.get("time/elapsed_s"),
                              "updates": r.get("train/updates"), "success_rate": r["eval/success_rate"]}
                             for r in evals]
        if evals and policy == "best" and revalidated is not None:
            at = next((r for r in evals if r.get("train/episodes") == revalidated["episodes"]), {})
            out["kept"] = {"episodes": revalidated["episodes"], "elapsed_s": at.get("time/elapsed_s"),
                           "validation_success_rate": revalidated["success_rate"],
                           "revalidation_episodes": revalidated["episodes_flown"]}
        elif evals and policy in ("best", "last"):
            kept = (max(evals, key=lambda r: (r["eval/success_rate"], r.get("eval/return", float("-inf"))))
                    if policy == "best" else evals[-1])
            out["kept"] = {"episodes": kept.get("train/episodes"), "elapsed_s": kept.get("time/elapsed_s"),
                           "validation_success_rate": kept["eval/success_rate"]}
    return out


def load_setting(grid: Path, encoder: str, seeds: Sequence[int], name: str) -> tuple[Method, list[dict]]:
    """The evaluation rows and training costs of ``encoder``'s ``seeds`` in ``grid``."""
    grid = Path(grid)
    rows, costs = [], []
    for s in seeds:
        folder = grid / f"eval_{encoder}_seed{s}"
        if not ((folder / "metrics.json").is_file() and (folder / "episodes.csv").is_file()):
            raise FileNotFoundError(f"{name}: {folder} has no metrics.json or no episodes.csv "
                                    f"(seed {s} not evaluated yet?)")
        row = load_row(folder)
        row.family, row.seed, row.label = encoder, s, f"{name} seed {s}"
        rows.append(row)
        costs.append({"seed": s, **_run_cost(grid / f"{encoder}_seed{s}", flown_policy(grid, folder.name))})
    return Method(name, name, encoder, rows), costs


EVAL_KEYS = ("seed", "episodes", "num_envs")
"""The evaluation settings two rows must share (``metrics.json`` ``config``), beside the env's
``task`` and ``forest`` (``nav_config``): otherwise episode ``i`` is not the same flight."""


def _eval_mismatch(a, b) -> list[str]:
    ca, cb = a.config, b.config
    keys = [k for k in EVAL_KEYS if ca.get(k) != cb.get(k)]
    for part in ("task", "forest"):
        pa, pb = ca.get("nav_config", {}).get(part, {}), cb.get("nav_config", {}).get(part, {})
        keys += [f"nav_config.{part}.{k}" for k in sorted(set(pa) | set(pb)) if pa.get(k) != pb.get(k)]
    return keys


def _verdict(low: float, high: float) -> str:
    # table2_stats' sign test with "A above B" as the claim: reproduced = A ahead, reversed = B ahead.
    return dict(zip(STATS_VERDICTS, VERDICTS))[verdict(low, high, 1.0)]


def compare(a: Method, b: Method, resamples: int = RESAMPLES) -> list[dict]:
    """Per scene both settings flew: each one's SR and average speed (mean over seeds, per seed,
    95 % interval) and the SR difference A - B with its interval and verdict."""
    out = []
    for ra in a.rows:
        for rb in b.rows:
            keys = _eval_mismatch(ra, rb)
            if keys:
                raise ValueError(f"{ra.label} and {rb.label} were evaluated in unlike settings ({', '.join(keys)}): "
                                 "evaluate both with the same --eval-seed, --eval-episodes, --num-envs and env")
    scenes = [s for s in a.scenes() if s in b.scenes()]
    if not scenes:
        raise ValueError(f"{a.label} flew {a.scenes()} and {b.label} {b.scenes()}: no scene in common")
    for scene in scenes:
        if not (a.paired(scene) and b.paired(scene) and same_episodes(a.rows[0], b.rows[0], scene)):
            raise ValueError(f"{a.label} and {b.label} flew different episodes in {scene}: evaluate both with "
                             "the same --eval-seed, --eval-episodes and --num-envs")
        d = paired_difference(a.matrix(scene), b.matrix(scene), resamples=resamples)
        item = {"scene": scene, **{k: d[k] for k in ("difference", "low", "high", "episodes")},
                "verdict": _verdict(d["low"], d["high"])}
        for key, m in (("a", a), ("b", b)):
            item[key] = {c: bootstrap_metric(m.matrix(scene, c), c, resamples=resamples) for c in ("SR", "Avg")}
        out.append(item)
    return sorted(out, key=lambda x: SCENES.index(x["scene"]) if x["scene"] in SCENES else len(SCENES))


def _f(m: dict) -> str:
    return f"{m['value']:.2f} [{m['low']:.2f}, {m['high']:.2f}]"


def markdown(names: Sequence[str], items: Sequence[dict], costs: Sequence[Sequence[dict]]) -> str:
    """The comparison as a markdown page: per scene SRs, difference and verdict; then each run's cost."""
    na, nb = names
    lines = [f"# {na} (A) against {nb} (B)", "",
             "Kept policies flown on the same episodes. SR: mean over the training seeds [95 % seed-and-episode "
             "interval] (per seed in brackets after it); ΔSR = A − B with its paired interval "
             "(`sacfae.settings_compare`); verdict: A ahead / B ahead when the interval excludes 0, else not "
             "resolved.", "",
             f"| scene | SR {na} | SR {nb} | ΔSR [95 %] | verdict | avg speed {na} / {nb} (m/s) |",
             "|---|---|---|---|---|---|"]
    for it in items:
        sa, sb = it["a"]["SR"], it["b"]["SR"]
        per = [", ".join(f"{v:.2f}" for v in x["per_seed"]) for x in (sa, sb)]
        lines.append(f"| {it['scene']} | {_f(sa)} ({per[0]}) | {_f(sb)} ({per[1]}) | {it['difference']:+.2f} "
                     f"[{it['low']:+.2f}, {it['high']:+.2f}] | **{it['verdict']}** | "
                     f"{it['a']['Avg']['value']:.2f} / {it['b']['Avg']['value']:.2f} |")
    lines += ["", "| setting | seed | episodes | updates | wall time (s) | policy flown | its validation at episode | "
              "its validation SR | reached after (s) |", "|---|---:|---:|---:|---:|---|---:|---:|---:|"]
    for name, runs in zip(names, costs):
        for c in runs:
            kept = c.get("kept", {})

            def cell(v, fmt="{:,.0f}"):
                return "—" if v is None else fmt.format(v)
            over = (f" (over {kept['revalidation_episodes']} episodes, re-validated)"
                    if kept.get("revalidation_episodes") else "")
            lines.append(f"| {name} | {c['seed']} | {cell(c.get('episodes'))} | {cell(c.get('updates'))} | "
                         f"{cell(c.get('elapsed_s'))} | {c.get('policy') or 'not recorded'} | {cell(kept.get('episodes'))} | "
                         f"{cell(kept.get('validation_success_rate'), '{:.2f}')}{over} | {cell(kept.get('elapsed_s'))} |")
    return "\n".join(lines) + "\n"
