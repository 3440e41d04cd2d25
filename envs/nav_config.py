"""NavConfig: every parameter of :class:`sacfae.envs.ForestNavEnv`, as one typed tree.

    NavConfig
      task      TaskConfig       goals, success, crash, timeout (this file)
      camera    CameraConfig     image, field of view, range, noise, frame rate and stack (this file;
                                 DepthCamera in camera.py renders it)
      dynamics  DynamicsConfig   command map and response (dynamics.py)
      reward    RewardConfig     weights of paper eq. (1)-(3) (rewards.py)
      forest    ForestConfig     the generated forests (forest_config.py)

Each section's fields hold the only defaults (the paper's values where it gives one, docs/DESIGN.md §2-§4).
``ForestNavEnv(**overrides)`` and the training config override them through
:func:`sacfae.envs.config_tree.override` (dotted keys such as ``camera.width`` or nested mappings);
unknown keys and bad values raise ``ConfigError`` naming the accepted ones. :data:`PRESETS` are
named override sets.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from .config_tree import ConfigError, override
from .dynamics import DynamicsConfig
from .forest_config import ForestConfig
from .noise import NoiseConfig
from .rewards import RewardConfig

__all__ = ["ACCELS", "INITIAL_YAWS", "PRESETS", "CameraConfig", "NavConfig", "TaskConfig", "nav_config"]

INITIAL_YAWS = ("zero", "random", "goal")


@dataclass(frozen=True)
class TaskConfig:
    """The navigation task (docs/DESIGN.md §3, paper §3.1 and §4.1)."""

    altitude: float = 2.0
    """Flight altitude (m) of home and goal: among the bushes and the sapling crowns."""
    goal_radius: float = 20.0
    """Goals lie on a circle of this radius (m) around home at a random bearing (paper §4.1)."""
    goal_min_clearance: float = 1.0
    """A goal candidate closer than this (m) to an obstacle is redrawn (fixed forests only)."""
    goal_candidates: int = 8
    """Bearings drawn per reset env; the first one with ``goal_min_clearance`` is used."""
    initial_yaw: str = "zero"
    """Start heading: "zero" (world +x), "random", or "goal" (facing it). The paper does not say."""
    success_radius: float = 1.0
    """Success when the distance to the goal is below this (m) (docs/DESIGN.md §3)."""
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
    regenerate_forest_on_reset: bool = False
    """Draw a new forest for every env that resets (else each env keeps the forest it was seeded
    with, as the paper trains in one scene)."""

    def __post_init__(self):
        positive = ("altitude", "goal_radius", "success_radius", "safety_distance", "max_altitude")
        for name in positive:
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f"TaskConfig.{name} must be a finite number > 0, got {value!r}")
        for name in ("max_steps", "goal_candidates"):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
                raise ConfigError(f"TaskConfig.{name} must be an int >= 1, got {value!r}")
        for name in ("goal_min_clearance", "min_altitude", "boundary_margin"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ConfigError(f"TaskConfig.{name} must be a finite number >= 0, got {value!r}")
        if self.initial_yaw not in INITIAL_YAWS:
            raise ConfigError(f"TaskConfig.initial_yaw must be one of {list(INITIAL_YAWS)}, got {self.initial_yaw!r}")
        if not self.min_altitude < self.altitude < self.max_altitude:
            raise ConfigError("TaskConfig needs min_altitude < altitude < max_altitude, got "
                             f"{self.min_altitude!r}, {self.altitude!r}, {self.max_altitude!r}")


# How rays find the analytic geoms: "bins" (per-frame screen-space bins, BVH fallback in crowded
# tiles; envs/screen_bins.py) or "bvh" (the grouped BVH walked per ray). Same image either way.
ACCELS = ("bins", "bvh")


@dataclass(frozen=True)
class CameraConfig:
    """The depth camera the drone carries (docs/DESIGN.md §2, paper §4.1)."""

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
    accel: str = "bins"
    """How rays find obstacles: "bins" (per-frame screen-space bins, the fast default) or "bvh"
    (the grouped BVH per ray). Same images."""
    supersample: int = 1
    """Rays per pixel side. 1: one ray through each pixel centre. s > 1: the camera casts an s×s
    grid of rays inside every pixel (a W·s × H·s image with the same field of view) and each pixel
    reads the nearest of its rays (a min-pool), so an obstacle thinner than the pixel spacing
    still shows at its true depth instead of slipping between rays. The sensor noise is added to
    the pooled image. Costs s² rays per pixel."""
    noise: NoiseConfig = field(default_factory=NoiseConfig)
    """Sensor noise, in metres before clipping (paper §4.1: Gaussian, variance 0.1 m²)."""
    depth_period: int = 2
    """A new depth frame every this many control steps: 10 Hz at dt = 0.05 s (paper §4.1)."""
    frame_stack: int = 4
    """Depth frames stacked in the observation (paper §3.2.1)."""
    stack_every_step: bool = False
    """False: the stack holds the most recent *sensor* frames (it shifts only when a new frame
    arrives). True: it shifts every control step, so between frames the last one appears twice."""

    def __post_init__(self):
        for name in ("width", "height", "supersample", "depth_period", "frame_stack"):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
                raise ConfigError(f"CameraConfig.{name} must be an int >= 1, got {value!r}")
        if not 0.0 < self.hfov_deg < 180.0:
            raise ConfigError(f"CameraConfig.hfov_deg must lie in (0, 180), got {self.hfov_deg!r}")
        if not (0.0 <= self.near < self.far and math.isfinite(self.far)):
            raise ConfigError(f"CameraConfig needs 0 <= near < far < inf, got near={self.near!r}, far={self.far!r}")
        if self.accel not in ACCELS:
            raise ConfigError(f"CameraConfig.accel must be one of {ACCELS}, got {self.accel!r}")
        if not isinstance(self.noise, NoiseConfig):
            raise ConfigError(f"CameraConfig.noise must be a NoiseConfig, got {self.noise!r}")


@dataclass(frozen=True)
class NavConfig:
    """Configuration of the forest navigation task (docs/DESIGN.md §3); see the module docstring."""

    task: TaskConfig = field(default_factory=TaskConfig)
    """Goals, success, crash and timeout."""
    camera: CameraConfig = field(default_factory=CameraConfig)
    """The depth camera: image, field of view, range, noise, rate and stack."""
    dynamics: DynamicsConfig = field(default_factory=DynamicsConfig)
    """The command map and the drone's response."""
    reward: RewardConfig = field(default_factory=RewardConfig)
    """Weights of paper eq. (1)-(3)."""
    forest: ForestConfig = field(default_factory=ForestConfig)
    """The generated forests (style, density, kinds)."""
    clip_actions: bool = False
    """Clip actions into [-1, 1] instead of raising when one lies outside."""
    validate_actions: bool = True
    """Check every action for NaN/inf and range (raises ``ValueError``). The check reads the
    result on the host: turn it off on GPU for throughput once a policy is known to be sane."""


PRESETS: dict[str, dict] = {
    "paper": {},
    "oracle": {"camera.noise.variance": 0.0},
    "realistic": {"dynamics.latency_steps": 1, "dynamics.camera_tilt": True},
}
"""Named starting points: ``paper`` (the defaults), ``oracle`` (noise-free depth, for tests and
scripted policies), ``realistic`` (one step of command latency and a camera that tilts)."""


def nav_config(preset: str = "paper", overrides=None, base: NavConfig | None = None) -> NavConfig:
    """``base`` (default ``NavConfig()``) with a preset, then ``overrides``, applied."""
    if preset not in PRESETS:
        raise ConfigError(f"unknown NavConfig preset {preset!r}; accepted: {sorted(PRESETS)}")
    config = base if base is not None else NavConfig()
    if not isinstance(config, NavConfig):
        raise TypeError(f"config must be a NavConfig, got {type(config).__name__}")
    return override(override(config, PRESETS[preset]), overrides or {})
