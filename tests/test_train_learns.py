"""Slow: the presets learn (run: pytest -m slow -n 0). The ``quick`` preset reaches the goal in an
empty field; the ``laptop`` preset, the main job, crosses the medium forest better than blind flight.

quick, loose thresholds: at some periodic greedy evaluation at least half the episodes reach the
goal, and the kept best policy (``best_policy.pt``), reloaded with ``load_policy`` and flown on
fresh episodes, succeeds in more than 30% of them while a uniformly random policy does not
(~8 min on a shared 2-core CPU)."""

import json

import pytest
import torch

from sacfae.builders import build_env
from sacfae.checkpoint import load_policy
from sacfae.cli import train_main
from sacfae.config import make_config
from sacfae.metrics import summarize
from sacfae.policies import RandomPolicy
from sacfae.rollout import fly_wave
from sacfae.run_log import read_csv

LEARNED_MARGIN = 0.40
"""SR margin over blind flight on the main job's held-out medium episodes that every measured seed
of today's laptop preset (5x5 rays per pixel, Adam at 1e-3) reached in its own closing
comparison: +0.44 at worst (seed 2), on training seeds 0-2 and 4-10 (BENCHMARKS.md, "The main
job"). At lr 3e-4 the preset's worst seed reached +0.33."""


def fly(policy, env, episodes=16, seed=20_000):
    flights = []
    for wave in range(episodes // env.batch_size[0]):
        flights += fly_wave(env, policy, seed=seed + wave)
    return summarize([f.stats for f in flights])


@pytest.mark.slow
def test_quick_preset_reaches_the_goal_in_an_empty_field(tmp_path):
    out = tmp_path / "run"
    assert train_main(["--preset", "quick", "--device", "cpu", "--output", str(out), "--no-progress"]) == 0
    evals = [r for r in read_csv(out / "progress.csv") if "eval/success_rate" in r]
    assert max(r["eval/success_rate"] for r in evals) >= 0.5, evals

    cfg = make_config("quick")
    torch.manual_seed(0)
    env = build_env(cfg, "cpu", num_envs=4)
    random = fly(RandomPolicy(env.action_spec, seed=1), env)
    learned = fly(load_policy(out / "best_policy.pt"), env)
    print(f"fresh episodes: learned {learned}, random {random}")
    assert learned["success_rate"] > 0.3, (learned, random)
    assert learned["success_rate"] > random["success_rate"] + 0.2, (learned, random)


@pytest.mark.slow
@pytest.mark.timeout(5400)  # the whole main job: ~36 min of one core, an hour on shared cores
def test_laptop_preset_learns_to_cross_the_medium_forest(tmp_path):
    """The main job as a user runs it (``python recipes/train_sac_fae.py``, the ``laptop``
    preset, seed 0): its closing comparison flies the kept policy and the blind goal-seeking
    controller on the same 100 held-out medium episodes. The learned policy must beat blind flight
    by a margin every measured seed reached (BENCHMARKS.md, "The main job"), with the two 95 %
    intervals apart. ~35–55 min on 2 CPU cores."""
    out = tmp_path / "run"
    assert train_main(["--output", str(out), "--no-progress", "--seed", "0"]) == 0
    final = json.loads((out / "summary.json").read_text())["final"]
    learned, blind = final["learned"]["SR"], final["blind"]["SR"]
    print(f"held-out medium episodes: learned {learned}, blind {blind}")
    assert learned["value"] >= blind["value"] + LEARNED_MARGIN, (learned, blind)
    assert learned["low"] > blind["high"], (learned, blind)
