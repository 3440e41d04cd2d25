"""envs/difficulty.py and the presets' difficulty: the straight path's blocked share per preset,
and the blind controller's success rate in the calibrated bands (slow)."""

import math

import pytest
import torch

from sacfae.envs import Scene
from sacfae.envs.difficulty import blocked_share, straight_path_blocked
from sacfae.envs.forest import ForestConfig

# Bounds around the measured shares (100 forests, seeds 0 and 1: wild 0.027-0.031 / 0.082-0.098 /
# 0.121-0.130, sparse 0.005-0.009 / 0.028-0.044 / 0.049-0.056); a change of generator that moves
# a preset out of them must be re-calibrated (recipes/forest_difficulty.py) and re-documented.
BOUNDS = {
    ("wild", "simple"): (0.015, 0.045),
    ("wild", "medium"): (0.06, 0.12),
    ("wild", "complex"): (0.10, 0.16),
    ("sparse", "simple"): (0.0, 0.015),
    ("sparse", "medium"): (0.02, 0.055),
    ("sparse", "complex"): (0.04, 0.07),
}


@pytest.mark.parametrize("style,name", sorted(BOUNDS))
def test_each_preset_blocks_a_bounded_share_of_the_straight_path(style, name):
    share = blocked_share(ForestConfig(density=name, style=style), forests=100, seed=0)
    lo, hi = BOUNDS[(style, name)]
    assert lo <= share["blocked_share"] <= hi, share


def test_wild_presets_are_ordered_and_much_harder_than_sparse():
    wild = [blocked_share(ForestConfig(density=n), forests=60, seed=2) for n in ("simple", "medium", "complex")]
    sparse = [blocked_share(ForestConfig(density=n, style="sparse"), forests=60, seed=2)
              for n in ("simple", "medium", "complex")]
    assert wild[0]["blocked_share"] < wild[1]["blocked_share"] < wild[2]["blocked_share"]
    assert wild[0]["clear_paths"] > wild[1]["clear_paths"] > wild[2]["clear_paths"]
    for w, s in zip(wild, sparse):
        assert w["blocked_share"] > 1.5 * s["blocked_share"]


def test_straight_path_blocked_by_hand_made_wall():
    # A unit-radius pillar centred on the path at x = 5 of a 10 m segment: with a 0.3 m crash
    # distance the path is blocked for |x - 5| < 1.3 m, i.e. 2.6 m of 10 m.
    scene = Scene.from_geoms(geom_type=torch.tensor([[5]], dtype=torch.int32),  # mjGEOM_CYLINDER
                             geom_pos=torch.tensor([[[5.0, 0.0, 2.0]]]), geom_rot=torch.eye(3)[None, None],
                             geom_size=torch.tensor([[[1.0, 3.0, 0.0]]]))
    home, goal = torch.tensor([[0.0, 0.0, 2.0]]), torch.tensor([[10.0, 0.0, 2.0]])
    blocked = straight_path_blocked(scene, home, goal, safety_distance=0.3, samples=1001)
    assert math.isclose(float(blocked.float().mean()), 0.26, abs_tol=0.002)
    x = torch.linspace(0, 10, 1001)[blocked[0]]
    assert math.isclose(float(x.min()), 3.7, abs_tol=0.011) and math.isclose(float(x.max()), 6.3, abs_tol=0.011)
    with pytest.raises(ValueError, match=r"shape \(1, 3\)"):
        straight_path_blocked(scene, home[0], goal)
    with pytest.raises(ValueError, match="samples"):
        straight_path_blocked(scene, home, goal, samples=1)


@pytest.mark.slow
@pytest.mark.parametrize("name,low,high", [("simple", 0.40, 0.60), ("medium", 0.15, 0.30), ("complex", 0.0, 0.10)])
def test_blind_flight_success_rate_lies_in_the_calibrated_band(name, low, high):
    """The calibration itself (forests issue): `recipes/evaluate.py --policy goal`, seed 0, 100
    episodes, 10 envs per wave. The camera size and noise do not change this controller's flight."""
    from sacfae.evaluation import evaluate
    from sacfae.policies import GoalSeekingPolicy, PolicyFactory

    result = evaluate(PolicyFactory("GoalSeeking", GoalSeekingPolicy.from_env), scenes=[name], episodes=100,
                      seed=0, num_envs=10, env_overrides={"camera.width": 8, "camera.height": 6}, record_forests=0,
                      progress=False)
    sr = result.metrics[name].success_rate.value
    assert low <= sr <= high, sr
