"""Unit tests of sacfae.metrics on hand-made episodes (paper §4.3, eq. 4)."""

import math

import numpy as np
import pytest
import torch

from sacfae.metrics import (
    Estimate,
    MetricInputError,
    average_speed,
    bootstrap_interval,
    compute_metrics,
    crash_rate,
    max_speed,
    spl,
    spl_per_episode,
    success_rate,
    timeout_rate,
    wilson_interval,
)


def test_spl_of_straight_flight_is_one():
    # The goal counts as reached within 1 m: the straight successful flight from 20 m is 19 m long.
    assert spl([1], [20.0], [19.0]).value == pytest.approx(1.0)
    assert spl([1], [20.0], [20.0], success_radius=0.0).value == pytest.approx(1.0)  # a point goal


def test_spl_of_detour_twice_the_distance_is_half():
    assert spl([1], [20.0], [38.0]).value == pytest.approx(0.5)


def test_spl_failures_count_zero_and_mean_over_all_episodes():
    # straight success, 2x detour success, a short failure, a crash after a straight 19 m flight
    terms = spl_per_episode([1, 1, 0, 0], [20, 20, 20, 20], [19, 38, 5, 19])
    np.testing.assert_allclose(terms, [1.0, 0.5, 0.0, 0.0])
    assert spl([1, 1, 0, 0], [20, 20, 20, 20], [19, 38, 5, 19]).value == pytest.approx(0.375)


def test_spl_measures_from_the_success_radius_not_the_goal_centre():
    # A near-straight 19.3 m success from 20 m is no longer a perfect 1.00 (issue #25): 19 / 19.3.
    assert spl([1], [20.0], [19.3]).value == pytest.approx(19.0 / 19.3)
    assert spl([1], [20.0], [19.3]).value < 0.99
    assert spl([1], [20.0], [19.3], success_radius=2.0).value == pytest.approx(18.0 / 19.3)
    # The shortest successful path is the floor: nothing shorter exists, and max(p, l) caps it.
    assert spl([1], [20.0], [18.9]).value == pytest.approx(1.0)
    assert spl([1], [0.5], [0.2]).value == 1.0  # started inside the radius: nothing to fly
    with pytest.raises(MetricInputError, match="success_radius must be a finite number >= 0"):
        spl([1], [20.0], [19.0], success_radius=-1.0)


def test_spl_default_radius_is_the_tasks():
    from sacfae.envs.nav_config import TaskConfig
    from sacfae.metrics import SUCCESS_RADIUS

    assert SUCCESS_RADIUS == TaskConfig().success_radius


def test_rates_on_hand_made_outcomes():
    success = [1, 0, 0, 1, 1]
    crash = [0, 1, 0, 0, 0]
    timeout = [0, 0, 1, 0, 0]
    assert success_rate(success).value == pytest.approx(0.6)
    assert crash_rate(crash).value == pytest.approx(0.2)
    assert timeout_rate(timeout).value == pytest.approx(0.2)
    assert success_rate(torch.tensor([[True], [False]])).value == pytest.approx(0.5)


def test_wilson_interval_matches_closed_form():
    low, high = wilson_interval(8, 10)
    assert low == pytest.approx(0.4902, abs=1e-4)
    assert high == pytest.approx(0.9433, abs=1e-4)
    # With no successes the upper bound is z^2 / (n + z^2).
    z2 = 1.959964**2
    assert wilson_interval(0, 50) == (0.0, pytest.approx(z2 / (50 + z2), abs=1e-6))
    assert wilson_interval(50, 50)[1] == 1.0
    narrow = wilson_interval(40, 50, confidence=0.5)
    wide = wilson_interval(40, 50, confidence=0.99)
    assert wide[0] < narrow[0] < 0.8 < narrow[1] < wide[1]


def test_rate_interval_contains_point_and_is_wilson():
    est = success_rate([1] * 41 + [0] * 9)
    assert est.method == "wilson" and est.n == 50
    assert est.value == pytest.approx(0.82)
    assert est.low < est.value < est.high
    assert (est.low, est.high) == wilson_interval(41, 50)


def test_average_speed_is_mean_of_episode_speeds_not_ratio_of_sums():
    # 20 m in 10 s (2 m/s) and 10 m in 10/3 s (3 m/s): mean 2.5, ratio of sums would be 2.3077.
    est = average_speed([20.0, 10.0], [10.0, 10.0 / 3.0])
    assert est.value == pytest.approx(2.5)
    assert est.low >= 2.0 and est.high <= 3.0


def test_max_speed_is_largest_over_episodes():
    est = max_speed([2.9, 3.4, 1.0])
    assert est.value == pytest.approx(3.4)
    assert est.high == pytest.approx(3.4) and est.low >= 1.0


def test_bootstrap_is_seeded_and_brackets_the_mean():
    values = np.linspace(0.0, 1.0, 50)
    a = bootstrap_interval(values, seed=3)
    b = bootstrap_interval(values, seed=3)
    c = bootstrap_interval(values, seed=4)
    assert a == b and a != c
    assert a[0] < values.mean() < a[1]
    # Standard error of the mean is about 0.041 -> a 95% interval of about +-0.08.
    assert a[1] - a[0] == pytest.approx(2 * 1.96 * values.std() / math.sqrt(50), rel=0.15)


def test_constant_values_give_a_degenerate_interval():
    est = spl([1, 1, 1], [20, 20, 20], [19, 19, 19])
    assert (est.value, est.low, est.high) == (1.0, 1.0, 1.0)


def test_compute_metrics_table_row():
    m = compute_metrics(
        success=[1, 1, 0, 0],
        crash=[0, 0, 1, 0],
        timeout=[0, 0, 0, 1],
        start_goal_distance=[21, 21, 21, 21],  # 20 m to the 1 m success circle
        path_length=[20, 40, 5, 12],
        flight_time=[10, 20, 5, 20],
        episode_max_speed=[2.5, 3.1, 1.5, 0.9],
    )
    assert m.n == 4
    row = m.as_dict()
    assert list(row) == ["SR", "CR", "TR", "SPL", "Avg", "Max"]
    assert row["SR"].value == 0.5 and row["CR"].value == 0.25 and row["TR"].value == 0.25
    assert row["SPL"].value == pytest.approx(0.375)
    assert row["Avg"].value == pytest.approx((2 + 2 + 1 + 0.6) / 4)
    assert row["Max"].value == pytest.approx(3.1)
    assert isinstance(row["SPL"], Estimate)
    e = row["SPL"]
    assert e.format() == f"0.38 [{e.low:.2f}, {e.high:.2f}]"
    assert Estimate(0.5, 0.25, 0.75, 4, "wilson").format(1) == "0.5 [0.2, 0.8]"


def test_zero_episodes_raise():
    with pytest.raises(MetricInputError, match="at least one episode"):
        success_rate([])
    with pytest.raises(MetricInputError, match="at least one episode"):
        spl([], [], [])
    with pytest.raises(MetricInputError, match="positive number of episodes"):
        wilson_interval(0, 0)


def test_mismatched_lengths_raise():
    with pytest.raises(MetricInputError, match="differ in length"):
        spl([1, 0], [20.0], [20.0, 30.0])
    with pytest.raises(MetricInputError, match="differ in length"):
        average_speed([20.0, 10.0], [10.0])
    with pytest.raises(MetricInputError, match="differ in length"):
        compute_metrics([1], [0], [0], [20], [20], [10], [2.0, 3.0])


def test_negative_and_non_finite_values_raise():
    with pytest.raises(MetricInputError, match=r"path_length must be >= 0, got -1"):
        spl([1], [20.0], [-1.0])
    with pytest.raises(MetricInputError, match="start_goal_distance must be >= 0"):
        spl([1], [-20.0], [20.0])
    with pytest.raises(MetricInputError, match="non-finite"):
        average_speed([float("nan")], [1.0])
    with pytest.raises(MetricInputError, match="flight_time must be > 0"):
        average_speed([1.0], [0.0])
    with pytest.raises(MetricInputError, match="max_speed must be >= 0"):
        max_speed([-0.5])


def test_bad_flags_and_outcomes_raise():
    with pytest.raises(MetricInputError, match="must be 0/1"):
        success_rate([1, 0.5])
    with pytest.raises(MetricInputError, match="exactly one of success, crash, timeout"):
        compute_metrics([1], [1], [0], [20], [20], [10], [2.0])
    with pytest.raises(MetricInputError, match="exactly one"):
        compute_metrics([0], [0], [0], [20], [20], [10], [2.0])
    with pytest.raises(MetricInputError, match="one value per episode"):
        success_rate(np.zeros((2, 3)))
    with pytest.raises(MetricInputError, match="confidence must be in"):
        wilson_interval(1, 2, confidence=1.5)
