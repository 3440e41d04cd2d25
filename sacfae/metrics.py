"""Navigation metrics of paper §4.3 (Table 2) as pure functions, with 95% confidence intervals.

Every function takes one value per episode (sequences, NumPy arrays or torch tensors) and
returns an :class:`Estimate` (point value + interval). Definitions, docs/DESIGN.md §7:

- success rate SR, crash rate CR, timeout rate TR: fraction of episodes with that outcome;
  interval: Wilson score interval (well behaved at 0 and 1, unlike the normal approximation).
- SPL, paper eq. (4): ``(1/N) Σ S_i · l_i / max(p_i, l_i)`` with ``p_i`` the flown path length
  and ``l_i`` the length of the shortest successful path: the start-goal distance less the
  success radius (success is reaching the disc of ``success_radius`` = 1 m around the goal, so a
  straight flight is ``d_i - r`` long, 19 m for the 20 m goal). The paper calls ``l_i`` "the
  Euclidean distance from the home point to the target point", which SPL's definition (Anderson et
  al. 2018: the shortest-path distance *to the success region*) equals only for a point-sized
  goal; taken literally, every success flown in 19-20 m would score 1.00 and a 5 % detour would be
  invisible. Failures count 0; a straight flight scores 1, a detour of twice its length 0.5; a
  success that starts inside the radius (``l_i = 0``: nothing to fly) counts 1.
- average speed: mean over *all* episodes of ``path_length / flight_time`` (the paper averages
  "the average speed of each episode"; SAC_ViT's 0.86 m/s with SR 0 shows failures count).
- max speed: the largest instantaneous speed over all episodes (max of per-episode maxima).

Intervals for SPL and speeds: percentile bootstrap over episodes with ``resamples`` draws from
``numpy.random.default_rng(seed)`` (seeded, so a table is reproducible to the last digit). For
max speed the bootstrap distribution of a sample maximum never exceeds the observed maximum, so
its upper bound equals the point value; read that interval as "how much lower the maximum of
another 50 episodes could plausibly be", not as a two-sided interval.

Bad input (zero episodes, mismatched lengths, negative or non-finite values, flags other than
0/1, non-positive flight times) raises :class:`MetricInputError` naming the offending value.
"""

from __future__ import annotations

import math
import statistics
from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

__all__ = [
    "MetricInputError",
    "Estimate",
    "SceneMetrics",
    "wilson_interval",
    "bootstrap_interval",
    "success_rate",
    "crash_rate",
    "timeout_rate",
    "spl_per_episode",
    "spl",
    "average_speed",
    "max_speed",
    "compute_metrics",
    "summarize",
]

CONFIDENCE = 0.95
RESAMPLES = 10_000
SUCCESS_RADIUS = 1.0
"""The task's default success radius in metres (``sacfae.envs.nav_config.TaskConfig``; a test
checks they agree): SPL's default when a caller does not pass the env's own."""


class MetricInputError(ValueError):
    """Per-episode inputs a metric cannot be computed from."""


@dataclass(frozen=True)
class Estimate:
    """A point value with a confidence interval ``[low, high]`` over ``n`` episodes."""

    value: float
    low: float
    high: float
    n: int
    method: str

    def format(self, digits: int = 2) -> str:
        """``"0.82 [0.69, 0.90]"``."""
        return f"{self.value:.{digits}f} [{self.low:.{digits}f}, {self.high:.{digits}f}]"


@dataclass(frozen=True)
class SceneMetrics:
    """The Table 2 numbers of one scene (plus the timeout rate the paper discusses)."""

    success_rate: Estimate
    crash_rate: Estimate
    timeout_rate: Estimate
    spl: Estimate
    average_speed: Estimate
    max_speed: Estimate

    @property
    def n(self) -> int:
        return self.success_rate.n

    def as_dict(self) -> dict[str, Estimate]:
        return {
            "SR": self.success_rate,
            "CR": self.crash_rate,
            "TR": self.timeout_rate,
            "SPL": self.spl,
            "Avg": self.average_speed,
            "Max": self.max_speed,
        }


def _as_array(values, name: str) -> np.ndarray:
    if hasattr(values, "detach"):  # torch tensor, without importing torch here
        values = values.detach().cpu().numpy()
    array = np.asarray(values, dtype=np.float64)
    if array.ndim == 2 and array.shape[-1] == 1:  # env stats come as (N, 1)
        array = array[:, 0]
    if array.ndim != 1:
        raise MetricInputError(f"{name} must hold one value per episode (1-D), got shape {array.shape}")
    if array.size == 0:
        raise MetricInputError(f"{name} is empty: metrics need at least one episode")
    if not np.all(np.isfinite(array)):
        bad = array[~np.isfinite(array)][0]
        raise MetricInputError(f"{name} holds a non-finite value ({bad}); expected finite numbers")
    return array


def _flags(values, name: str) -> np.ndarray:
    array = _as_array(values, name)
    bad = array[(array != 0) & (array != 1)]
    if bad.size:
        raise MetricInputError(f"{name} must be 0/1 (or bool) per episode, got {bad[0]}")
    return array


def _non_negative(values, name: str) -> np.ndarray:
    array = _as_array(values, name)
    if np.any(array < 0):
        raise MetricInputError(f"{name} must be >= 0, got {array[array < 0][0]}")
    return array


def _same_length(**arrays: np.ndarray) -> int:
    lengths = {name: len(a) for name, a in arrays.items()}
    if len(set(lengths.values())) != 1:
        raise MetricInputError(f"per-episode inputs differ in length: {lengths}")
    return next(iter(lengths.values()))


def _normal_quantile(confidence: float) -> float:
    """Two-sided standard-normal quantile z with P(|Z| < z) = confidence."""
    if not 0.0 < confidence < 1.0:
        raise MetricInputError(f"confidence must be in (0, 1), got {confidence}")
    return statistics.NormalDist().inv_cdf(0.5 + confidence / 2.0)


def wilson_interval(successes: int, n: int, confidence: float = CONFIDENCE) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion ``successes / n``."""
    if n <= 0:
        raise MetricInputError(f"n must be a positive number of episodes, got {n}")
    if not 0 <= successes <= n:
        raise MetricInputError(f"successes must be in [0, n={n}], got {successes}")
    z = _normal_quantile(confidence)
    p = successes / n
    denom = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    # Clamp the rounding error at the ends (p = 0 gives low = 1e-17 otherwise).
    return max(0.0, centre - half), min(1.0, centre + half)


def bootstrap_interval(
    values: Sequence[float] | np.ndarray,
    statistic=np.mean,
    confidence: float = CONFIDENCE,
    resamples: int = RESAMPLES,
    seed: int = 0,
) -> tuple[float, float]:
    """Percentile bootstrap interval of ``statistic`` over episodes (seeded, vectorised).

    ``statistic`` must accept ``(resamples, n)`` arrays with ``axis=1`` (``np.mean``, ``np.max``).
    """
    array = _as_array(values, "values")
    if resamples < 1:
        raise MetricInputError(f"resamples must be >= 1, got {resamples}")
    _normal_quantile(confidence)  # validates confidence
    rng = np.random.default_rng(seed)
    index = rng.integers(0, array.size, size=(resamples, array.size))
    stats = statistic(array[index], axis=1)
    alpha = 1.0 - confidence
    low, high = np.quantile(stats, [alpha / 2, 1 - alpha / 2])
    return float(low), float(high)


def _rate(flags, name: str, confidence: float) -> Estimate:
    array = _flags(flags, name)
    k, n = int(array.sum()), array.size
    low, high = wilson_interval(k, n, confidence)
    return Estimate(k / n, low, high, n, "wilson")


def success_rate(success, confidence: float = CONFIDENCE) -> Estimate:
    """SR: fraction of episodes that reached the goal (paper §4.3)."""
    return _rate(success, "success", confidence)


def crash_rate(crash, confidence: float = CONFIDENCE) -> Estimate:
    """CR: fraction of episodes that ended in a collision (paper §4.3)."""
    return _rate(crash, "crash", confidence)


def timeout_rate(timeout, confidence: float = CONFIDENCE) -> Estimate:
    """TR: fraction of episodes that ran out of time (paper §5 discusses it; Table 2 omits it)."""
    return _rate(timeout, "timeout", confidence)


def spl_per_episode(success, start_goal_distance, path_length, success_radius: float = SUCCESS_RADIUS) -> np.ndarray:
    """Per-episode terms ``S_i · l_i / max(p_i, l_i)`` of paper eq. (4), ``l_i`` the shortest
    path to the success region: ``start_goal_distance - success_radius`` (module docstring)."""
    s = _flags(success, "success")
    d = _non_negative(start_goal_distance, "start_goal_distance")
    p = _non_negative(path_length, "path_length")
    _same_length(success=s, start_goal_distance=d, path_length=p)
    if not (isinstance(success_radius, (int, float)) and math.isfinite(success_radius) and success_radius >= 0):
        raise MetricInputError(f"success_radius must be a finite number >= 0 (m), got {success_radius!r}")
    l = np.maximum(d - success_radius, 0.0)
    # Failures score 0 whatever their lengths; a success with nothing to fly (l = 0) scores 1.
    denom = np.maximum(np.maximum(p, l), np.finfo(np.float64).tiny)
    return np.where(s == 1, np.where(l > 0, l / denom, 1.0), 0.0)


def spl(
    success, start_goal_distance, path_length, confidence: float = CONFIDENCE,
    resamples: int = RESAMPLES, seed: int = 0, success_radius: float = SUCCESS_RADIUS,
) -> Estimate:
    """Success weighted by path length, paper eq. (4) (``l_i`` the shortest path into the
    success radius), with a bootstrap interval."""
    terms = spl_per_episode(success, start_goal_distance, path_length, success_radius)
    low, high = bootstrap_interval(terms, np.mean, confidence, resamples, seed)
    return Estimate(float(terms.mean()), low, high, terms.size, "bootstrap")


def average_speed(
    path_length, flight_time, confidence: float = CONFIDENCE, resamples: int = RESAMPLES,
    seed: int = 0,
) -> Estimate:
    """Mean over episodes of ``path_length / flight_time`` (m/s), with a bootstrap interval."""
    p = _non_negative(path_length, "path_length")
    t = _as_array(flight_time, "flight_time")
    _same_length(path_length=p, flight_time=t)
    if np.any(t <= 0):
        raise MetricInputError(f"flight_time must be > 0 s, got {t[t <= 0][0]}")
    speeds = p / t
    low, high = bootstrap_interval(speeds, np.mean, confidence, resamples, seed)
    return Estimate(float(speeds.mean()), low, high, speeds.size, "bootstrap")


def max_speed(
    episode_max_speed, confidence: float = CONFIDENCE, resamples: int = RESAMPLES, seed: int = 0,
) -> Estimate:
    """Largest instantaneous speed over all episodes (m/s); bootstrap interval of the maximum."""
    speeds = _non_negative(episode_max_speed, "max_speed")
    low, high = bootstrap_interval(speeds, np.max, confidence, resamples, seed)
    return Estimate(float(speeds.max()), low, high, speeds.size, "bootstrap")


def compute_metrics(
    success, crash, timeout, start_goal_distance, path_length, flight_time, episode_max_speed,
    confidence: float = CONFIDENCE, resamples: int = RESAMPLES, seed: int = 0,
    success_radius: float = SUCCESS_RADIUS,
) -> SceneMetrics:
    """All Table 2 metrics of one scene; each episode must end in exactly one outcome."""
    s = _flags(success, "success")
    c = _flags(crash, "crash")
    t = _flags(timeout, "timeout")
    _same_length(
        success=s, crash=c, timeout=t,
        start_goal_distance=_as_array(start_goal_distance, "start_goal_distance"),
        path_length=_as_array(path_length, "path_length"),
        flight_time=_as_array(flight_time, "flight_time"),
        max_speed=_as_array(episode_max_speed, "max_speed"),
    )
    outcomes = s + c + t
    if np.any(outcomes != 1):
        i = int(np.flatnonzero(outcomes != 1)[0])
        raise MetricInputError(
            f"episode {i} has success={s[i]:.0f}, crash={c[i]:.0f}, timeout={t[i]:.0f}; "
            "each episode must end in exactly one of success, crash, timeout"
        )
    kwargs = dict(confidence=confidence, resamples=resamples, seed=seed)
    return SceneMetrics(
        success_rate=success_rate(s, confidence),
        crash_rate=crash_rate(c, confidence),
        timeout_rate=timeout_rate(t, confidence),
        spl=spl(s, start_goal_distance, path_length, success_radius=success_radius, **kwargs),
        average_speed=average_speed(path_length, flight_time, **kwargs),
        max_speed=max_speed(episode_max_speed, **kwargs),
    )


def summarize(records: Sequence[Mapping[str, float]], success_radius: float = SUCCESS_RADIUS) -> dict[str, float]:
    """Point values of a list of episode records (the env's ``("episode", k)`` statistics):
    success / crash / timeout rate, SPL (paper eq. 4), mean return, length and speed, and the
    count ``episodes``; empty input gives an empty dict. For logs; tables use :func:`compute_metrics`."""
    if not records:
        return {}
    col = {k: np.array([r[k] for r in records], dtype=float)
           for k in ("success", "crash", "timeout", "return", "length", "mean_speed", "start_goal_distance",
                     "path_length")}
    return {"success_rate": float(col["success"].mean()), "crash_rate": float(col["crash"].mean()),
            "timeout_rate": float(col["timeout"].mean()), "return": float(col["return"].mean()),
            "length": float(col["length"].mean()),
            "spl": float(spl_per_episode(col["success"], col["start_goal_distance"], col["path_length"],
                                         success_radius).mean()),
            "mean_speed": float(col["mean_speed"].mean()), "episodes": float(len(records))}
