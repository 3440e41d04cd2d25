"""Slow: the ``quick`` preset learns to reach the goal in an empty field (run: pytest -m slow).

Loose threshold: the final greedy evaluation must beat a uniformly random policy's return
clearly, or succeed in at least 30% of its episodes."""

import importlib.util
from pathlib import Path

import pytest

from sacfae.logging import read_csv

RECIPE = Path(__file__).resolve().parents[1] / "recipes" / "train_sac_fae.py"


@pytest.mark.slow
def test_quick_preset_reaches_the_goal_in_an_empty_field(tmp_path):
    spec = importlib.util.spec_from_file_location("train_recipe", RECIPE)
    recipe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(recipe)
    summary = recipe.main(["--preset", "quick", "--device", "cpu", "--output", str(tmp_path),
                           "--no-progress"])
    rows = read_csv(tmp_path / "progress.csv")
    first_train_return = rows[0]["train/return"]  # the random warm-up episodes
    final = summary["eval"]
    assert final["success_rate"] > 0.3 or final["return"] > first_train_return + 10.0, final
