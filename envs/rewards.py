"""Reward of paper eq. (1)-(3) as named terms (docs/DESIGN.md §3), pure torch functions.

    r_t = r_g + r_a
    r_g = +R_b if ||g_t|| < 1 m (goal);  -R_b on crash;  0 otherwise
    r_a = R_b * ( (||g_{t-1}|| - ||g_t||) / g_0  -  alpha / t_max  -  (beta / t_max) * M_t )

Terms returned by :func:`reward_terms` (their sum is the reward)::

    progress  R_b (||g_{t-1}|| - ||g_t||) / g_0   signed decrease of the goal distance (docs/DESIGN.md §3:
              the paper's ||g_{t-1} - g_t|| taken literally would pay for any motion)
    time      -R_b alpha / t_max                   every step
    blind     -R_b beta / t_max * M_t              blind-flight penalty (see blind_flight)
    goal      +R_b on the success step
    crash     -R_b on the crash step

Every parameter is passed explicitly; their defaults (R_b = 20, alpha = 0.1, beta = 0.5, speed
threshold 0.3 m/s) are the fields of :class:`RewardConfig` (``NavConfig.reward``; t_max is
``NavConfig.task.max_steps``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from .config_tree import ConfigError

REWARD_TERMS = ("progress", "time", "blind", "goal", "crash")
"""The names of the reward terms, in this order everywhere (env outputs, logs)."""


@dataclass(frozen=True)
class RewardConfig:
    """Weights of paper eq. (1)-(3) (the ``reward`` section of ``NavConfig``)."""

    goal_reward: float = 20.0
    """R_b: +R_b on success, -R_b on crash, and the scale of the shaping terms."""
    alpha: float = 0.1
    """Time-penalty weight: -R_b·alpha/t_max per step."""
    beta: float = 0.5
    """Blind-flight weight: -R_b·beta/t_max per blind step."""
    blind_speed_threshold: float = 0.3
    """M_t counts only above this speed (m/s) (docs/DESIGN.md §3)."""

    def __post_init__(self):
        if not (math.isfinite(self.goal_reward) and self.goal_reward > 0):
            raise ConfigError(f"RewardConfig.goal_reward must be a finite number > 0, got {self.goal_reward!r}")
        for name in ("alpha", "beta", "blind_speed_threshold"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"RewardConfig.{name} must be a finite number >= 0, got {value!r}")


def camera_half_fovs(width: int, height: int, fx: float, fy: float) -> tuple[float, float]:
    """Half fields of view (horizontal, vertical) in radians of a pinhole camera.

    ``atan((W/2)/fx)``, ``atan((H/2)/fy)``: 60.0° and 52.4° for docs/DESIGN.md §2's 160x120, fx = fy = 46.188.
    """
    return math.atan(0.5 * width / fx), math.atan(0.5 * height / fy)


def blind_flight(
    velocity_cam: torch.Tensor,
    half_hfov: float,
    half_vfov: float,
    speed_threshold: float,
) -> torch.Tensor:
    """Blind-flight indicator M_t (paper eq. 3, docs/DESIGN.md §3) as a bool tensor ``(...,)``.

    ``velocity_cam (..., 3)`` is the velocity in the camera frame (FLU: x = optical axis, y left,
    z up). M_t is True when the speed exceeds ``speed_threshold`` and the direction of motion lies
    outside the camera's view: its horizontal angle ``atan2(|v_y|, v_x)`` exceeds ``half_hfov`` or
    its vertical angle ``atan2(|v_z|, v_x)`` exceeds ``half_vfov``. For ``v_x > 0`` this is exactly
    "the ray along v misses the image rectangle"; any motion with ``v_x <= 0`` is blind.
    """
    vx, vy, vz = velocity_cam.unbind(-1)
    speed = velocity_cam.norm(dim=-1)
    horizontal = torch.atan2(vy.abs(), vx)
    vertical = torch.atan2(vz.abs(), vx)
    outside = (horizontal > half_hfov) | (vertical > half_vfov)
    return (speed > speed_threshold) & outside


def reward_terms(
    dist_prev: torch.Tensor,
    dist: torch.Tensor,
    start_dist: torch.Tensor,
    blind: torch.Tensor,
    success: torch.Tensor,
    crash: torch.Tensor,
    *,
    goal_reward: float,
    alpha: float,
    beta: float,
    max_steps: int,
) -> dict[str, torch.Tensor]:
    """Named reward terms of paper eq. (1)-(3); every tensor argument has the same shape.

    Args:
        dist_prev: goal distance ||g_{t-1}|| before the step [m].
        dist: goal distance ||g_t|| after the step [m].
        start_dist: g_0, the start-goal distance of the episode [m] (> 0).
        blind: bool, the blind-flight flag M_t.
        success: bool, goal reached at this step.
        crash: bool, crashed at this step.
        goal_reward: R_b.
        alpha: time-penalty weight.
        beta: blind-flight weight.
        max_steps: t_max.

    Returns:
        ``{"progress", "time", "blind", "goal", "crash"}``, float tensors of the input shape.
    """
    rb = float(goal_reward)
    progress = rb * (dist_prev - dist) / start_dist
    time = torch.full_like(progress, -rb * alpha / max_steps)
    blind_term = blind.to(progress.dtype) * (-rb * beta / max_steps)
    goal = success.to(progress.dtype) * rb
    crash_term = crash.to(progress.dtype) * -rb
    return {"progress": progress, "time": time, "blind": blind_term, "goal": goal, "crash": crash_term}
