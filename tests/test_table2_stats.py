"""sacfae.table2_stats on hand-made inputs: known differences, the pairing, the seed level and the
verdicts."""

import numpy as np
import pytest

from sacfae.table2_stats import bootstrap_metric, paired_difference, verdict


def test_identical_methods_differ_by_exactly_zero():
    rng = np.random.default_rng(1)
    a = (rng.random((3, 50)) < 0.6).astype(float)
    one = paired_difference(a[0], a[0], resamples=2000)  # one seed: every replicate pairs it with itself
    assert one["difference"] == one["low"] == one["high"] == 0
    # three seeds: each method draws its own seeds, so the seed spread shows, around 0
    d = paired_difference(a, a, resamples=2000)
    assert d["difference"] == 0 and d["low"] < 0 < d["high"] and abs(d["low"] + d["high"]) < 0.05


def test_all_success_against_all_failure_is_a_difference_of_one_without_spread():
    d = paired_difference(np.ones((3, 20)), np.zeros(20), resamples=500)
    assert d["difference"] == 1.0 and d["low"] == 1.0 and d["high"] == 1.0
    assert d["seeds_a"] == 3 and d["seeds_b"] == 1 and d["episodes"] == 20


def test_pairing_removes_the_shared_episode_difficulty():
    """B succeeds exactly where A does, plus 10 more of 100 episodes: the paired difference is 0.10
    with (almost) no spread, while unpaired draws of 100 episodes would give about +-0.13."""
    rng = np.random.default_rng(0)
    a = rng.random(100) < 0.5
    b = a.copy()
    b[np.flatnonzero(~a)[:10]] = True
    d = paired_difference(b.astype(float), a.astype(float), resamples=4000)
    assert d["difference"] == pytest.approx(0.10)
    assert 0.03 < d["low"] < 0.10 < d["high"] < 0.17  # only the 10 discordant episodes vary
    assert verdict(d["low"], d["high"], paper_difference=0.1) == "reproduced"
    assert verdict(d["low"], d["high"], paper_difference=-0.1) == "reversed"


def test_seed_spread_widens_the_interval():
    """Two methods with the same mean SR; A's seeds disagree (0.2 / 0.5 / 0.8): its interval must be
    wider than that of a method whose seeds agree."""
    e = 100
    base = np.arange(e)
    spread = np.stack([(base % 10) < k for k in (2, 5, 8)]).astype(float)
    steady = np.stack([(base % 10) < 5] * 3).astype(float)
    wide = bootstrap_metric(spread, "SR", resamples=4000)
    narrow = bootstrap_metric(steady, "SR", resamples=4000)
    assert wide["value"] == pytest.approx(0.5) and narrow["value"] == pytest.approx(0.5)
    assert (wide["high"] - wide["low"]) > 1.5 * (narrow["high"] - narrow["low"])
    assert wide["per_seed"] == pytest.approx([0.2, 0.5, 0.8])


def test_a_small_noisy_difference_is_not_resolved():
    a = np.array([1, 0, 1, 0, 1, 1, 0, 0, 1, 0], dtype=float)
    b = np.array([0, 0, 1, 1, 1, 0, 0, 0, 1, 0], dtype=float)
    d = paired_difference(a, b, resamples=4000)
    assert d["difference"] == pytest.approx(0.1) and d["low"] < 0 < d["high"]
    assert verdict(d["low"], d["high"], 0.2) == "not resolved at this scale"
    assert verdict(0.1, 0.3, 0.0) == "not resolved at this scale"


def test_max_speed_is_the_mean_of_the_seeds_maxima_and_never_below_its_interval_top():
    x = np.array([[1.0, 3.0, 2.0], [2.0, 2.5, 1.0]])
    m = bootstrap_metric(x, "Max", resamples=2000)
    assert m["value"] == pytest.approx(2.75) and m["high"] >= m["value"] and m["low"] <= m["value"]


def test_bootstrap_is_seeded_and_checks_its_input():
    x = np.random.default_rng(2).random((2, 30)) < 0.4
    assert paired_difference(x, x[::-1], seed=3) == paired_difference(x, x[::-1], seed=3)
    with pytest.raises(ValueError, match="same episodes"):
        paired_difference(np.ones(5), np.ones(6))
    with pytest.raises(ValueError, match="non-finite"):
        bootstrap_metric([1.0, float("nan")])
