"""Result tables in the layout of the paper's Table 2, and the paper's own numbers beside ours.

``PAPER_TABLE2`` holds Table 2 of the paper (Drones 2023, 7(10), 609, §5) exactly as printed:
per method and scene, SR, CR, SPL and the average / max speed in m/s. The paper does not print
the timeout rate; it is ``1 - SR - CR`` there.

Tables are GitHub-flavoured markdown. Markdown has no multi-row headers, so Table 2's
"Scene 1 (Simple) / Flight Quality / Speed" grouping becomes column names such as
``simple SR``.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Union

from .envs.forest_config import PAPER_DENSITIES
from .metrics import SceneMetrics
from .results import EvaluationResult

__all__ = ["PAPER_TABLE2", "SCENES", "TABLE2_COLUMNS", "format_table", "format_table2"]

SCENES = tuple(PAPER_DENSITIES)
"""Scene 1, 2, 3 of the paper (simple, medium, complex), in Table 2's column order."""

TABLE2_COLUMNS = ("SR", "CR", "SPL", "Avg", "Max")


def _row(*values: float) -> dict[str, dict[str, float]]:
    out = {}
    for i, scene in enumerate(SCENES):
        out[scene] = dict(zip(TABLE2_COLUMNS, values[5 * i: 5 * i + 5]))
    return out


PAPER_TABLE2: dict[str, dict[str, dict[str, float]]] = {
    "FAST-Planner": _row(0.10, 0.32, 0.10, 1.64, 3.07, 0.16, 0.34, 0.14, 1.80, 3.43,
                         0.10, 0.74, 0.10, 2.40, 3.36),
    "EGO-Planner": _row(0.80, 0.18, 0.76, 1.84, 2.84, 0.65, 0.25, 0.60, 2.20, 2.87,
                        0.42, 0.50, 0.36, 1.60, 3.36),
    "SAC_RAE": _row(0.80, 0.16, 0.66, 1.96, 3.32, 0.62, 0.38, 0.60, 2.36, 3.38,
                    0.14, 0.86, 0.13, 2.29, 3.15),
    "SAC_CNN": _row(0.56, 0.44, 0.44, 2.15, 3.18, 0.48, 0.52, 0.43, 2.39, 3.32,
                    0.20, 0.80, 0.18, 2.37, 3.19),
    "SAC_ViT": _row(0.00, 0.26, 0.00, 0.86, 1.12, 0.00, 0.02, 0.00, 0.85, 1.11,
                    0.00, 0.20, 0.00, 0.86, 1.12),
    "SAC_FAE": _row(0.82, 0.12, 0.71, 2.37, 3.54, 0.74, 0.26, 0.71, 2.34, 3.52,
                    0.26, 0.74, 0.23, 2.27, 3.47),
}
"""Table 2 of the paper: ``PAPER_TABLE2[method][scene][column]``."""

MetricsByScene = Mapping[str, SceneMetrics]
Results = Union[EvaluationResult, MetricsByScene]


def _metrics(result: Results) -> MetricsByScene:
    metrics = getattr(result, "metrics", result)
    if not isinstance(metrics, Mapping) or not all(isinstance(m, SceneMetrics) for m in metrics.values()):
        raise TypeError(
            f"expected an EvaluationResult or a mapping scene -> SceneMetrics, got {type(result).__name__}"
        )
    return metrics


def _scene_order(scenes) -> list[str]:
    known = [s for s in SCENES if s in scenes]
    return known + sorted(s for s in scenes if s not in SCENES)


def _line(cells) -> str:
    return "| " + " | ".join(cells) + " |"


def format_table(result: Results, name: str | None = None, digits: int = 2) -> str:
    """Our results: a Table 2 row per scene group, then each metric with its 95% interval.

    The first table has Table 2's columns (SR, CR, SPL, Avg, Max per scene) plus the timeout
    rate TR; the second gives every value with its interval and the episode count.
    """
    metrics = _metrics(result)
    name = name or getattr(result, "policy", "ours")
    scenes = _scene_order(metrics)
    columns = ("SR", "CR", "TR", "SPL", "Avg", "Max")
    head = ["Method"] + [f"{s} {c}" for s in scenes for c in columns]
    lines = [_line(head), _line(["---"] + ["---:"] * (len(head) - 1))]
    cells = [name]
    for s in scenes:
        row = metrics[s].as_dict()
        cells += [f"{row[c].value:.{digits}f}" for c in columns]
    lines.append(_line(cells))
    lines.append("")
    head = ["Scene", "N"] + [f"{c} [95% CI]" for c in columns]
    lines += [_line(head), _line(["---", "---:"] + ["---:"] * len(columns))]
    for s in scenes:
        row = metrics[s].as_dict()
        lines.append(_line([s, str(metrics[s].n)] + [row[c].format(digits) for c in columns]))
    lines.append("")
    lines.append(
        "SR, CR, TR: Wilson score intervals. SPL, Avg, Max: percentile bootstrap over episodes "
        "(seeded); Max's upper bound is the observed maximum. Speeds in m/s."
    )
    return "\n".join(lines) + "\n"


def format_table2(
    results: Results | Mapping[str, Results],
    reference: Mapping[str, Mapping[str, Mapping[str, float]]] = PAPER_TABLE2,
    digits: int = 2,
) -> str:
    """Table 2 of the paper with our rows appended, in the paper's layout.

    Args:
        results: one ``EvaluationResult`` (named by its ``policy``), a mapping scene ->
            ``SceneMetrics``, or a mapping row name -> either of those.
        reference: rows to print first, ``reference[method][scene][column]``; the paper's by
            default. Scenes a row lacks print as "—".
    """
    if hasattr(results, "metrics"):
        rows = {getattr(results, "policy", "ours"): _metrics(results)}
    elif isinstance(results, Mapping) and results and all(isinstance(v, SceneMetrics) for v in results.values()):
        rows = {"ours": results}
    elif isinstance(results, Mapping):
        rows = {str(name): _metrics(r) for name, r in results.items()}
    else:
        raise TypeError(f"results must be an EvaluationResult or a mapping, got {type(results).__name__}")
    scenes = list(SCENES)
    for metrics in rows.values():
        scenes += [s for s in _scene_order(metrics) if s not in scenes]
    head = ["Method"] + [f"{s} {c}" for s in scenes for c in TABLE2_COLUMNS]
    lines = [_line(head), _line(["---"] + ["---:"] * (len(head) - 1))]
    for method, by_scene in reference.items():
        cells = [f"{method} (paper)"]
        for s in scenes:
            row = by_scene.get(s, {})
            cells += [f"{row[c]:.{digits}f}" if c in row else "—" for c in TABLE2_COLUMNS]
        lines.append(_line(cells))
    for method, metrics in rows.items():
        cells = [f"{method} (ours)"]
        for s in scenes:
            if s in metrics:
                row = metrics[s].as_dict()
                cells += [f"{row[c].value:.{digits}f}" for c in TABLE2_COLUMNS]
            else:
                cells += ["—"] * len(TABLE2_COLUMNS)
        lines.append(_line(cells))
    return "\n".join(lines) + "\n"
