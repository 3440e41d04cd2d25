"""Plain data of flights and evaluations: :class:`Episode` (one finished flight: what the env
reported, what was recorded, and, in an evaluation, where it came from) and
:class:`EvaluationResult` (every episode per scene, the metrics, the settings). No behaviour
beyond views of the data: ``sacfae.rollout.fly_wave`` makes episodes, ``sacfae.evaluation`` gives
them their identity, ``sacfae.tables`` and ``sacfae.report`` read them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .envs.navigation import EPISODE_KEYS
from .metrics import SceneMetrics

__all__ = ["Episode", "EvaluationResult"]


@dataclass
class Episode:
    """One finished episode: the env's statistics, what was recorded, and (in an evaluation) its
    identity. ``fly_wave`` fills the first six fields; ``evaluate`` adds the identity."""

    slot: int
    """The env (batch index) that flew it."""
    stats: dict[str, float]
    """``EPISODE_KEYS`` -> value, as reported by the env at the episode's end."""
    goal: np.ndarray
    """World goal position ``(3,)``."""
    trajectory: np.ndarray | None = None
    """World positions ``(T + 1, 3)``, the start included, if recorded (always, in an evaluation)."""
    forest: dict[str, np.ndarray] | None = None
    """This env's ``geom_type/geom_pos/geom_rot/geom_size`` (and triangles), if recorded."""
    depth: np.ndarray | None = None
    """Newest depth frame per control step ``(T, H, W)`` uint8 (``sacfae.envs.depth_codec``: 255 = far), if recorded."""
    scene: str = ""
    """The scene's name (evaluation)."""
    index: int = -1
    """Episode number within the scene, 0 .. episodes - 1 (evaluation)."""
    wave: int = -1
    """The wave that flew it (evaluation)."""
    env_seed: int = -1
    """The seed its wave was flown with (evaluation)."""

    @property
    def outcome(self) -> str:
        for name in ("success", "crash", "timeout"):
            if self.stats[name] >= 0.5:
                return name
        return "unknown"

    def row(self) -> dict[str, Any]:
        """The episode's CSV row."""
        head = {"scene": self.scene, "episode": self.index, "wave": self.wave, "slot": self.slot,
                "env_seed": self.env_seed, "outcome": self.outcome}
        return {**head, **{k: self.stats[k] for k in EPISODE_KEYS}}


@dataclass
class EvaluationResult:
    """What ``sacfae.evaluation.evaluate`` returns; ``sacfae.report.write_outputs`` saves it."""

    policy: str
    seed: int
    num_envs: int
    episodes: dict[str, list[Episode]]
    metrics: dict[str, SceneMetrics]
    config: dict[str, Any] = field(default_factory=dict)

    @property
    def scenes(self) -> tuple[str, ...]:
        return tuple(self.episodes)

    def rows(self) -> list[dict[str, Any]]:
        return [ep.row() for scene in self.episodes for ep in self.episodes[scene]]
