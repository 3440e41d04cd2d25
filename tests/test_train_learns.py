"""Slow: the ``quick`` preset learns to reach the goal in an empty field (run: pytest -m slow).

Loose thresholds: at some periodic greedy evaluation at least half the episodes reach the goal,
and the kept best policy (``best_policy.pt``), reloaded with ``load_policy`` and flown on fresh
episodes, succeeds in more than 30% of them while a uniformly random policy does not.
One run on a shared 2-core CPU: ~8 min."""

import importlib.util
from pathlib import Path

import pytest
import torch

from sacfae.checkpoint import load_policy
from sacfae.collect import greedy_rollout, summarize
from sacfae.config import make_config
from sacfae.factories import make_env
from sacfae.logging import read_csv

RECIPE = Path(__file__).resolve().parents[1] / "recipes" / "train_sac_fae.py"


def fly(policy, cfg, episodes=16, seed=20_000):
    env = make_env(cfg, "cpu", num_envs=4, seed=cfg.seed + seed)
    return summarize(greedy_rollout(env, policy, episodes))


@pytest.mark.slow
def test_quick_preset_reaches_the_goal_in_an_empty_field(tmp_path):
    spec = importlib.util.spec_from_file_location("train_recipe", RECIPE)
    recipe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(recipe)
    recipe.main(["--preset", "quick", "--device", "cpu", "--output", str(tmp_path),
                 "--no-progress"])
    evals = [r for r in read_csv(tmp_path / "progress.csv") if "eval/success_rate" in r]
    assert max(r["eval/success_rate"] for r in evals) >= 0.5, evals

    cfg = make_config("quick")
    torch.manual_seed(0)
    spec_env = make_env(cfg, "cpu", num_envs=4)
    random = fly(lambda td: td.set("action", spec_env.action_spec.rand()), cfg)
    learned = fly(load_policy(tmp_path / "best_policy.pt"), cfg)
    print(f"fresh episodes: learned {learned}, random {random}")
    assert learned["success_rate"] > 0.3, (learned, random)
    assert learned["success_rate"] > random["success_rate"] + 0.2, (learned, random)
