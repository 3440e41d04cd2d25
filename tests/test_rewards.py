"""Reward terms of paper eq. (1)-(3) (envs/rewards.py) on hand-computed cases."""

import math

import torch

from sacfae.envs.rewards import REWARD_TERMS, blind_flight, camera_half_fovs, reward_terms

PAPER = dict(goal_reward=20.0, alpha=0.1, beta=0.5, max_steps=400)


def terms(dist_prev, dist, start, blind=False, success=False, crash=False):
    t = lambda x: torch.tensor([x])  # noqa: E731
    return reward_terms(t(dist_prev), t(dist), t(start), t(blind), t(success), t(crash), **PAPER)


def test_progress_and_time_terms():
    r = terms(10.0, 9.0, 20.0)
    assert tuple(r) == REWARD_TERMS
    torch.testing.assert_close(r["progress"], torch.tensor([1.0]))  # 20 * 1 / 20
    torch.testing.assert_close(r["time"], torch.tensor([-0.005]))  # -20 * 0.1 / 400
    for name in ("blind", "goal", "crash"):
        torch.testing.assert_close(r[name], torch.tensor([0.0]))
    # Moving away is paid negatively (signed decrease, not ||g_{t-1} - g_t||).
    torch.testing.assert_close(terms(9.0, 9.5, 20.0)["progress"], torch.tensor([-0.5]))


def test_blind_goal_and_crash_terms():
    r = terms(1.2, 0.9, 20.0, blind=True, success=True)
    torch.testing.assert_close(r["blind"], torch.tensor([-0.025]))  # -20 * 0.5 / 400
    torch.testing.assert_close(r["goal"], torch.tensor([20.0]))
    torch.testing.assert_close(r["progress"], torch.tensor([0.3]))
    total = sum(r.values())
    torch.testing.assert_close(total, torch.tensor([20.0 + 0.3 - 0.005 - 0.025]))
    torch.testing.assert_close(terms(5.0, 5.0, 20.0, crash=True)["crash"], torch.tensor([-20.0]))


def test_camera_half_fovs_from_intrinsics():
    fx = 80.0 / math.tan(math.radians(60.0))
    h, v = camera_half_fovs(160, 120, fx, fx)
    assert math.isclose(math.degrees(h), 60.0, abs_tol=1e-9)
    assert math.isclose(math.degrees(v), 52.41, abs_tol=0.01)


def test_blind_flight_flag():
    h, v = math.radians(60.0), math.radians(52.41)
    vel = torch.tensor([
        [2.0, 0.0, 0.0],    # straight ahead: seen
        [1.0, 1.5, 0.0],    # 56.3 deg left: seen
        [1.0, 1.8, 0.0],    # 60.9 deg left: blind
        [1.0, 0.0, -1.4],   # 54.5 deg down: blind
        [1.0, 0.0, 1.2],    # 50.2 deg up: seen
        [-1.0, 0.0, 0.0],   # backwards: blind
        [0.0, 0.0, 2.0],    # vertical climb: blind
        [-0.2, 0.2, 0.0],   # slow (0.28 m/s < 0.3): not counted
    ])
    expected = torch.tensor([False, False, True, True, False, True, True, False])
    assert torch.equal(blind_flight(vel, h, v, 0.3), expected)
