"""Slow: the ``quick`` preset learns to reach the goal in an empty field (run: pytest -m slow).

Loose thresholds, measured against a uniformly random policy on the same task: at some periodic
greedy evaluation at least half the episodes reach the goal, and the final greedy policy's mean
return is clearly (10) above the random policy's, or it succeeds in more than 30% of episodes.
(One run on a shared 2-core CPU: ~8 min; the best evaluation reached 8/8, the final one is less
steady — small replay, many updates per transition.)"""

import importlib.util
from pathlib import Path

import pytest
import torch

from sacfae.collect import greedy_rollout, summarize
from sacfae.config import make_config
from sacfae.factories import make_env
from sacfae.logging import read_csv

RECIPE = Path(__file__).resolve().parents[1] / "recipes" / "train_sac_fae.py"


def random_policy_return(cfg, episodes=16):
    env = make_env(cfg, "cpu", num_envs=4, seed=cfg.seed + 10_000)
    torch.manual_seed(0)

    def act(td):
        return td.set("action", env.action_spec.rand())

    return summarize(greedy_rollout(env, act, episodes))["return"]


@pytest.mark.slow
def test_quick_preset_reaches_the_goal_in_an_empty_field(tmp_path):
    spec = importlib.util.spec_from_file_location("train_recipe", RECIPE)
    recipe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(recipe)
    summary = recipe.main(["--preset", "quick", "--device", "cpu", "--output", str(tmp_path),
                           "--no-progress"])
    evals = [r for r in read_csv(tmp_path / "progress.csv") if "eval/success_rate" in r]
    best = max(r["eval/success_rate"] for r in evals)
    final = summary["eval"]
    baseline = random_policy_return(make_config("quick"))
    assert best >= 0.5, evals
    assert final["success_rate"] > 0.3 or final["return"] > baseline + 10.0, (final, baseline)
