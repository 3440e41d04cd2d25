"""Table 2 layout and the paper's numbers (sacfae.tables)."""

import pytest

from sacfae.metrics import compute_metrics
from sacfae.tables import PAPER_TABLE2, SCENES, format_table, format_table2


def _metrics(success, crash, timeout, paths, times, vmax):
    n = len(success)
    return compute_metrics(success, crash, timeout, [21.0] * n, paths, times, vmax)  # 20 m to the success circle


@pytest.fixture
def ours():
    return {
        "simple": _metrics([1, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [20, 40, 5, 12], [10, 20, 5, 20],
                           [2.5, 3.1, 1.5, 0.9]),
        "complex": _metrics([0, 0], [1, 1], [0, 0], [3.0, 4.0], [2.0, 2.0], [2.0, 2.2]),
    }


def test_paper_table2_numbers():
    # Spot checks against the printed table (paper §5, Table 2), one per row.
    assert PAPER_TABLE2["SAC_FAE"]["simple"] == {"SR": 0.82, "CR": 0.12, "SPL": 0.71, "Avg": 2.37, "Max": 3.54}
    assert PAPER_TABLE2["SAC_FAE"]["complex"]["SR"] == 0.26 and PAPER_TABLE2["SAC_FAE"]["complex"]["SPL"] == 0.23
    assert PAPER_TABLE2["FAST-Planner"]["complex"]["CR"] == 0.74
    assert PAPER_TABLE2["EGO-Planner"]["medium"]["SR"] == 0.65
    assert PAPER_TABLE2["SAC_RAE"]["medium"]["Max"] == 3.38
    assert PAPER_TABLE2["SAC_CNN"]["simple"]["Avg"] == 2.15
    assert PAPER_TABLE2["SAC_ViT"]["medium"]["CR"] == 0.02
    assert list(PAPER_TABLE2) == ["FAST-Planner", "EGO-Planner", "SAC_RAE", "SAC_CNN", "SAC_ViT", "SAC_FAE"]
    for method, scenes in PAPER_TABLE2.items():
        assert list(scenes) == list(SCENES)
        for row in scenes.values():
            assert row["SR"] + row["CR"] <= 1.0 + 1e-9, method  # the rest are timeouts
            assert row["SPL"] <= row["SR"]


def test_format_table2_puts_our_row_after_the_papers(ours):
    text = format_table2({"GoalSeeking": ours})
    lines = text.strip().splitlines()
    assert lines[0].startswith("| Method | simple SR | simple CR | simple SPL | simple Avg | simple Max | medium SR")
    assert len(lines) == 2 + len(PAPER_TABLE2) + 1
    assert lines[2] == ("| FAST-Planner (paper) | 0.10 | 0.32 | 0.10 | 1.64 | 3.07 | 0.16 | 0.34 | 0.14 | 1.80 "
                        "| 3.43 | 0.10 | 0.74 | 0.10 | 2.40 | 3.36 |")
    assert lines[7].startswith("| SAC_FAE (paper) | 0.82 | 0.12 | 0.71 | 2.37 | 3.54 |")
    cells = [c.strip() for c in lines[-1].strip("|").split("|")]
    assert cells[0] == "GoalSeeking (ours)"
    assert cells[1:6] == ["0.50", "0.25", "0.38", "1.40", "3.10"]
    assert cells[6:11] == ["—"] * 5  # medium not evaluated
    assert cells[11:16] == ["0.00", "1.00", "0.00", "1.75", "2.20"]


def test_format_table2_accepts_one_result_and_a_custom_reference(ours):
    text = format_table2(ours, reference={"EGO-Planner": {"simple": PAPER_TABLE2["EGO-Planner"]["simple"]}})
    lines = text.strip().splitlines()
    assert len(lines) == 4
    assert lines[2].startswith("| EGO-Planner (paper) | 0.80 | 0.18 | 0.76 | 1.84 | 2.84 | — |")
    assert lines[3].startswith("| ours (ours) | 0.50 |")
    with pytest.raises(TypeError, match="EvaluationResult"):
        format_table2({"x": 3})
    with pytest.raises(TypeError, match="mapping"):
        format_table2(3.0)


def test_format_table_has_timeouts_and_intervals(ours):
    text = format_table(ours, name="GoalSeeking")
    lines = text.splitlines()
    assert lines[0] == ("| Method | simple SR | simple CR | simple TR | simple SPL | simple Avg | simple Max "
                        "| complex SR | complex CR | complex TR | complex SPL | complex Avg | complex Max |")
    assert lines[2].startswith("| GoalSeeking | 0.50 | 0.25 | 0.25 | 0.38 | 1.40 | 3.10 | 0.00 | 1.00 | 0.00 |")
    ci_rows = [line for line in lines if line.startswith("| simple |") or line.startswith("| complex |")]
    assert len(ci_rows) == 2
    sr = ours["simple"].success_rate
    assert f"0.50 [{sr.low:.2f}, {sr.high:.2f}]" in ci_rows[0] and "| 4 |" in ci_rows[0]
    assert "Wilson" in text and "bootstrap" in text
