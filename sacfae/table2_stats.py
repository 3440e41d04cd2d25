"""Statistics of the Table 2 grid: seed-and-episode bootstrap intervals of a method's metrics, and of
the success-rate difference between two methods flown on the same episodes.

Design. Every row of the grid flies the same episodes (``sacfae.evaluation``: episode ``i`` of a
scene is the same forest, start, goal and sensor-noise stream for every method), and a learned
method has several training seeds, each of which flies all of them. Seeds and episodes are
therefore *crossed*, not nested: a method's per-episode outcomes form a ``(seeds, episodes)``
matrix whose rows share their columns with every other method's matrix. A bootstrap replicate
draws

1. one multiset of episode indices (``episodes`` draws with replacement), shared by all rows of
   all methods, which keeps the pairing: a forest that is hard for one method is drawn for the
   other as well, and the difference does not pay for episode-to-episode difficulty twice;
2. for each learned method on its own, ``seeds`` draws with replacement from its seeds (a map
   planner or the blind controller has one "seed": its row is deterministic given the episodes);

and computes the statistic on the resampled matrix (a metric: mean over the drawn seeds of each
seed's value over the drawn episodes; a difference: that of method A minus that of method B).
The interval is the percentile interval of ``resamples`` replicates, seeded
(``numpy.random.default_rng(seed)``), so a table is reproducible to the last digit. The point
value is always inside its interval (for a sample maximum the percentile interval may end below
it, and is widened to it). When every episode of both rows has the same outcome the interval
collapses to a point: read such a row with its evaluation's Wilson interval. With one seed
the seed draw is the identity and the interval is the paired episode bootstrap. With 3 seeds, the
seed draw can only ever see those 3: read the interval as "given these trainings and these
forests", not as the spread of all possible trainings.

Verdicts (:func:`verdict`): for a claim whose paper difference has sign d (e.g. SAC_FAE's SR
minus SAC_RAE's, > 0 in every scene of Table 2), "reproduced" when the interval lies entirely on
d's side of 0, "reversed" when it lies entirely on the other side, else "not resolved at this
scale". A point estimate with the paper's sign and an interval across 0 is not a reproduction.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

__all__ = ["RESAMPLES", "CONFIDENCE", "bootstrap_metric", "paired_difference", "verdict", "VERDICTS",
           "METRIC_STATISTICS"]

RESAMPLES = 10_000
CONFIDENCE = 0.95
VERDICTS = ("reproduced", "reversed", "not resolved at this scale")


def _matrix(x, who: str) -> np.ndarray:
    m = np.asarray(x, dtype=np.float64)
    if m.ndim == 1:
        m = m[None, :]
    if m.ndim != 2 or m.shape[0] < 1 or m.shape[1] < 1:
        raise ValueError(f"{who}: expected a (seeds, episodes) matrix with at least one of each, got shape {m.shape}")
    if not np.isfinite(m).all():
        raise ValueError(f"{who}: non-finite values")
    return m


def _mean(m: np.ndarray, axis: int = -1) -> np.ndarray:
    return m.mean(axis=axis)


def _max(m: np.ndarray, axis: int = -1) -> np.ndarray:
    return m.max(axis=axis)


METRIC_STATISTICS: dict[str, Callable] = {"SR": _mean, "CR": _mean, "TR": _mean, "SPL": _mean, "Avg": _mean,
                                          "Max": _max}
"""How a seed's value comes from its episodes: a mean, except the max speed (the largest of the
episodes' maxima, ``sacfae.metrics.max_speed``)."""


def _draws(rng, episodes: int, seeds: Sequence[int], resamples: int):
    ep = rng.integers(0, episodes, size=(resamples, episodes))
    per = [rng.integers(0, s, size=(resamples, s)) if s > 1 else np.zeros((resamples, 1), dtype=np.int64)
           for s in seeds]
    return ep, per


def _replicates(m: np.ndarray, ep: np.ndarray, seeds: np.ndarray, stat: Callable) -> np.ndarray:
    """The statistic on every replicate: (R,) = mean over drawn seeds of stat over drawn episodes."""
    per_seed = stat(m[:, ep], axis=-1)  # (S, R): each seed's value on each replicate's episodes
    return np.take_along_axis(per_seed.T, seeds, axis=1).mean(axis=1)


def _interval(values: np.ndarray, confidence: float) -> tuple[float, float]:
    alpha = (1.0 - confidence) / 2.0
    lo, hi = np.quantile(values, [alpha, 1.0 - alpha])
    return float(lo), float(hi)


def bootstrap_metric(x, stat: Callable | str = "SR", resamples: int = RESAMPLES, seed: int = 0,
                     confidence: float = CONFIDENCE) -> dict:
    """A method's metric over its seeds and episodes with a 95 % seed-and-episode bootstrap
    interval (module docstring).

    Args:
        x: per-episode values, ``(seeds, episodes)`` (a 1-D array is one seed).
        stat: a name in :data:`METRIC_STATISTICS` or ``f(matrix, axis=-1)``.

    Returns ``{"value", "low", "high", "seeds", "episodes", "per_seed"}``; ``value`` is the mean
    over seeds of each seed's statistic.
    """
    m = _matrix(x, "bootstrap_metric")
    f = METRIC_STATISTICS[stat] if isinstance(stat, str) else stat
    per_seed = f(m, axis=-1)
    rng = np.random.default_rng(seed)
    ep, (seeds,) = _draws(rng, m.shape[1], [m.shape[0]], resamples)
    lo, hi = _interval(_replicates(m, ep, seeds, f), confidence)
    value = float(per_seed.mean())
    return {"value": value, "low": min(lo, value), "high": max(hi, value), "seeds": int(m.shape[0]),
            "episodes": int(m.shape[1]), "per_seed": [float(v) for v in per_seed]}


def paired_difference(a, b, resamples: int = RESAMPLES, seed: int = 0, confidence: float = CONFIDENCE) -> dict:
    """Success-rate (or any mean) difference A - B of two methods flown on the same episodes, with
    the paired seed-and-episode bootstrap interval of the module docstring.

    Args:
        a, b: per-episode outcomes, ``(seeds, episodes)`` each (1-D: one seed); the same episode
            count, column ``i`` of both being episode ``i``.

    Returns ``{"difference", "low", "high", "a", "b", "seeds_a", "seeds_b", "episodes"}``.
    """
    ma, mb = _matrix(a, "paired_difference(a)"), _matrix(b, "paired_difference(b)")
    if ma.shape[1] != mb.shape[1]:
        raise ValueError(f"paired_difference: the methods flew {ma.shape[1]} and {mb.shape[1]} episodes; pairing "
                         "needs the same episodes")
    rng = np.random.default_rng(seed)
    ep, (sa, sb) = _draws(rng, ma.shape[1], [ma.shape[0], mb.shape[0]], resamples)
    diff = _replicates(ma, ep, sa, _mean) - _replicates(mb, ep, sb, _mean)
    lo, hi = _interval(diff, confidence)
    point = float(ma.mean() - mb.mean())
    return {"difference": point, "low": min(lo, point), "high": max(hi, point), "a": float(ma.mean()),
            "b": float(mb.mean()), "seeds_a": int(ma.shape[0]), "seeds_b": int(mb.shape[0]),
            "episodes": int(ma.shape[1])}


def verdict(low: float, high: float, paper_difference: float) -> str:
    """"reproduced" / "reversed" / "not resolved at this scale" for an interval ``[low, high]`` of
    our difference and the paper's difference (module docstring). A paper difference of exactly 0
    claims no direction, so it is never "reproduced" by a sign: "not resolved at this scale"."""
    if paper_difference > 0:
        return VERDICTS[0] if low > 0 else VERDICTS[1] if high < 0 else VERDICTS[2]
    if paper_difference < 0:
        return VERDICTS[0] if high < 0 else VERDICTS[1] if low > 0 else VERDICTS[2]
    return VERDICTS[2]
