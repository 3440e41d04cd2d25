"""NavConfig: every parameter of :class:`sacfae.envs.ForestNavEnv`, defaults in this one place.

Values follow the paper (§3.1-3.2, §4.1) and SPEC §2-§3 where they give one; the rest (dynamics
time constants and limits, flight altitude, margins) are this project's choices, documented per
field. ``ForestNavEnv(**config)`` maps keyword arguments onto the fields; unknown keys and unknown
preset names raise :class:`ValueError` listing the accepted ones.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from .dynamics import DynamicsParams


@dataclass(frozen=True)
class NavConfig:
    """Configuration of the forest navigation task (SPEC §3)."""

    # ------------------------------------------------------------------ task
    altitude: float = 2.0
    """Flight altitude (m) of home and goal: above logs and rocks, among the taller bushes, below the canopies."""
    goal_radius: float = 20.0
    """Goals lie on a circle of this radius (m) around home at a random bearing (paper §4.1)."""
    goal_min_clearance: float = 1.0
    """A goal candidate closer than this (m) to an obstacle is redrawn (fixed forests only)."""
    goal_candidates: int = 8
    """Bearings drawn per reset env; the first one with ``goal_min_clearance`` is used."""
    initial_yaw: str = "zero"
    """Start heading: "zero" (world +x, the paper's fixed start), "random", or "goal" (facing it)."""
    success_radius: float = 1.0
    """Success when the distance to the goal is below this (m) (SPEC §3)."""
    safety_distance: float = 0.3
    """Crash when the clearance to the nearest obstacle (ground included) is below this (m)."""
    min_altitude: float = 0.3
    """Crash below this altitude (m): the floor of the flight volume."""
    max_altitude: float = 5.0
    """Crash above this altitude (m): below the tree tops, so flying over the forest is no way out."""
    boundary_margin: float = 2.0
    """Crash when |x| or |y| exceeds the forest's half extent plus this margin (m)."""
    max_steps: int = 400
    """t_max: the episode is truncated (timeout) after this many control steps (paper Table 1)."""

    # ------------------------------------------------------------------ timing and observation
    dt: float = 0.05
    """Control period (s): 20 Hz (paper §4.1)."""
    depth_period: int = 2
    """A new depth frame every this many control steps: 10 Hz at dt = 0.05 (paper §4.1)."""
    frame_stack: int = 4
    """Depth frames stacked in the observation (paper §3.2.1)."""
    stack_every_step: bool = False
    """False: the stack holds the most recent *sensor* frames (it shifts only when a new frame
    arrives). True: it shifts every control step, so between frames the last one appears twice."""

    # ------------------------------------------------------------------ camera (SPEC §2)
    width: int = 160
    """Depth image width (px)."""
    height: int = 120
    """Depth image height (px)."""
    hfov_deg: float = 120.0
    """Horizontal field of view (degrees); square pixels fix the vertical one (104.8°)."""
    near: float = 0.1
    """Nearest valid depth (m); closer hits read ``near``."""
    far: float = 15.0
    """Farthest valid depth (m), misses read ``far``; the network sees depth / far in [0, 1]."""
    render_accel: str = "bins"
    """How the depth camera finds obstacles: "bins" (per-frame screen-space bins, the fast
    default) or "bvh" (the grouped BVH per ray). Same images; see ``sacfae.envs.DepthCamera``."""
    depth_noise_variance: float = 0.1
    """Variance (m²) of the additive Gaussian depth noise (paper §4.1); 0 turns it off."""
    depth_noise_range_std_ratio: float = 0.0
    """Extra Gaussian std per metre of depth (stereo error growing with range; 0 = off)."""
    depth_dropout: float = 0.0
    """Probability that a pixel reads ``far`` (no return; 0 = off)."""

    # ------------------------------------------------------------------ actions (paper §3.2.2)
    action_scale: float = 1.0
    """k: scales every command range (the paper uses k = 1)."""
    vx_range: tuple[float, float] = (-0.6, 3.0)
    """Forward velocity command range (m/s) at k = 1: 3·[-0.2, 1.0]; a_x maps affinely onto it."""
    vy_max: float = 2.0
    """Lateral velocity command limit (m/s) at k = 1."""
    vz_max: float = 2.0
    """Vertical velocity command limit (m/s) at k = 1."""
    yaw_rate_max: float = 1.6
    """Yaw-rate command limit (rad/s) at k = 1."""
    clip_actions: bool = False
    """Clip actions into [-1, 1] instead of raising when one lies outside."""
    validate_actions: bool = True
    """Check every action for NaN/inf and range (raises ``ValueError``). The check reads the
    result on the host: turn it off on GPU for throughput once a policy is known to be sane."""

    # ------------------------------------------------------------------ dynamics (envs/dynamics.py)
    tau_xy: float = 0.25
    """Time constant (s) of the horizontal velocity response."""
    tau_z: float = 0.25
    """Time constant (s) of the vertical velocity response."""
    tau_yaw: float = 0.15
    """Time constant (s) of the yaw-rate response."""
    max_acc_xy: float = 6.0
    """Horizontal acceleration limit (m/s²), about a 31° tilt."""
    max_acc_z: float = 4.0
    """Vertical acceleration limit (m/s²)."""
    max_yaw_acc: float = 6.0
    """Yaw acceleration limit (rad/s²)."""
    latency_steps: int = 0
    """Command latency in control steps (realism ladder; 0 = applied at the next step)."""
    camera_tilt: bool = False
    """Tilt body and camera with the acceleration (quadrotor thrust direction); False = level."""

    # ------------------------------------------------------------------ reward (paper eq. 1-3)
    goal_reward: float = 20.0
    """R_b: +R_b on success, -R_b on crash, and the scale of the shaping terms."""
    alpha: float = 0.1
    """Time-penalty weight: -R_b·alpha/t_max per step."""
    beta: float = 0.5
    """Blind-flight weight: -R_b·beta/t_max per blind step."""
    blind_speed_threshold: float = 0.3
    """M_t counts only above this speed (m/s) (SPEC §3)."""

    # ------------------------------------------------------------------ forest (envs/forest.py)
    forest: dict = field(default_factory=dict)
    """Overrides of :class:`sacfae.envs.ForestConfig` fields (density comes from the env's
    ``density`` argument)."""
    regenerate_forest_on_reset: bool = False
    """Draw a new forest for every env that resets (else each env keeps the forest it was
    seeded with, as the paper trains in one scene)."""

    def __post_init__(self):
        positive = ("altitude", "goal_radius", "success_radius", "safety_distance", "dt", "width",
                    "height", "near", "far", "goal_reward", "max_altitude")
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"NavConfig.{name} must be a finite number > 0, got {value!r}")
        for name in ("max_steps", "depth_period", "frame_stack", "goal_candidates"):
            value = getattr(self, name)
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"NavConfig.{name} must be an int >= 1, got {value!r}")
        for name in ("goal_min_clearance", "min_altitude", "boundary_margin", "depth_noise_variance",
                     "alpha", "beta", "blind_speed_threshold", "depth_noise_range_std_ratio",
                     "depth_dropout"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"NavConfig.{name} must be a finite number >= 0, got {value!r}")
        if self.initial_yaw not in INITIAL_YAWS:
            raise ValueError(f"NavConfig.initial_yaw must be one of {list(INITIAL_YAWS)}, got {self.initial_yaw!r}")
        if self.render_accel not in ("bins", "bvh"):
            raise ValueError(f"NavConfig.render_accel must be one of ('bins', 'bvh'), got {self.render_accel!r}")
        if not 0.0 < self.hfov_deg < 180.0:
            raise ValueError(f"NavConfig.hfov_deg must be in (0, 180), got {self.hfov_deg!r}")
        if not self.near < self.far:
            raise ValueError(f"NavConfig needs near < far, got near={self.near!r}, far={self.far!r}")
        if not self.min_altitude < self.altitude < self.max_altitude:
            raise ValueError("NavConfig needs min_altitude < altitude < max_altitude, got "
                             f"{self.min_altitude!r}, {self.altitude!r}, {self.max_altitude!r}")
        if not isinstance(self.forest, dict):
            raise ValueError(f"NavConfig.forest must be a dict of ForestConfig overrides, got {self.forest!r}")
        self.dynamics_params()  # validates the dynamics fields

    def dynamics_params(self) -> DynamicsParams:
        """The :class:`DynamicsParams` view of this config."""
        return DynamicsParams(
            dt=self.dt, action_scale=self.action_scale, vx_range=tuple(self.vx_range),
            vy_max=self.vy_max, vz_max=self.vz_max, yaw_rate_max=self.yaw_rate_max,
            tau_xy=self.tau_xy, tau_z=self.tau_z, tau_yaw=self.tau_yaw, max_acc_xy=self.max_acc_xy,
            max_acc_z=self.max_acc_z, max_yaw_acc=self.max_yaw_acc, latency_steps=self.latency_steps,
        )

    @classmethod
    def from_preset(cls, preset: str = "paper", **overrides) -> "NavConfig":
        """A config from a named preset (see :data:`PRESETS`) with keyword overrides."""
        if preset not in PRESETS:
            raise ValueError(f"unknown NavConfig preset {preset!r}; accepted: {sorted(PRESETS)}")
        accepted = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(overrides) - accepted)
        if unknown:
            raise ValueError(f"unknown NavConfig key(s) {unknown}; accepted keys: {sorted(accepted)}")
        return cls(**{**PRESETS[preset], **overrides})


INITIAL_YAWS = ("zero", "random", "goal")

PRESETS: dict[str, dict] = {
    "paper": {},
    "oracle": {"depth_noise_variance": 0.0},
    "realistic": {"latency_steps": 1, "camera_tilt": True},
}
"""Named starting points: ``paper`` (the defaults), ``oracle`` (noise-free depth, for tests and
scripted policies), ``realistic`` (one step of command latency and a camera that tilts)."""
