"""Map-based planners as policies: they see what the learned agent sees (the noisy depth stack, the
goal in the body frame, the body velocity and acceleration) plus the drone's own pose
(``"odometry"``: world position and heading) and act through the same velocity / yaw-rate actions
at 20 Hz; :func:`sacfae.evaluation.evaluate` flies them like any policy (``sacfae-evaluate
--policy ego|fast``). They never read the scene: only the env's sensor model (camera intrinsics,
image size) and its command map, which the planners of the paper also know.

Every call (each control step, batched over the N envs):

1. envs whose episode just started (``("episode", "length") == 0``) forget their map and plan;
2. when the newest depth frame is new (10 Hz), it is fused into the map (``OccupancyMap``), the
   distance-field window is moved to the drone, and a new B-spline is planned toward a receding
   local goal (the point ``horizon`` metres toward the goal at its altitude):

   - **EGO-style** (:class:`EGOPlanner`): the free control points start on the straight line to
     the local goal and are optimised (``sacfae.planners.optimize``);
   - **FAST-style** (:class:`FastPlanner`): a kinodynamic primitive search
     (``sacfae.planners.search``) gives the path; the B-spline is fitted to it and optimised with
     a term that keeps it near the path;

3. the drone tracks the spline: velocity command = the spline's velocity a little ahead plus a
   correction toward its position; heading toward the commanded velocity (the camera looks
   where the drone goes: no blind flight), both mapped back to actions by the env's command map.

Planner latency (``PlannerConfig.latency``; ``sacfae-evaluate --planner-latency measured|<ms>``).
By default (``None``) the simulation waits while the planner thinks: a plan made from the
observation of step t steers step t, however long it took (46-81 ms of CPU per call against a
50 ms control step, BENCHMARKS.md). With a latency, a plan made from the observation of step t is
ready only k control steps later, k = ceil(latency / dt): steps t .. t+k-1 keep tracking the
previous plan (the tracker's feedback runs at 20 Hz on the current state, as a trajectory server
does), and at step t+k the new plan takes over at its own time k·dt, since its time origin is the
moment its observation was taken. At an episode's start there is no previous plan: the drone
hovers (zero command) until the first plan is ready. While a plan is being computed the env does
not start another one (new depth frames are still fused into the map); with k <= 2 (latency up to
100 ms at 20 Hz control and 10 Hz frames) this never happens. ``latency`` is

- a number of milliseconds (``0`` = the default's behaviour): fixed k, deterministic;
- ``"measured"``: the wall time of each batched replanning call (map fusion, distance field,
  optimisation; all N envs of the call together) sets k for the plans of that call. It depends on
  the machine and its load, so two runs differ; for a reproducible table use the measured mean
  in milliseconds instead (:attr:`MapPlanner.measured_ms` keeps every call's time).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModuleBase

from ..envs.dynamics import DynamicsConfig, command_to_action
from .bspline import evaluate, start_points
from .occupancy import MapConfig, OccupancyMap
from .optimize import OptimizerConfig, optimize
from .search import SearchConfig, kinodynamic_search

__all__ = ["PlannerConfig", "MapPlanner", "EGOPlanner", "FastPlanner", "parse_latency", "latency_steps"]


@dataclass(frozen=True)
class PlannerConfig:
    """Every parameter of the planners (defaults: this project's tuning, listed in REPRODUCTION.md)."""

    map: MapConfig = field(default_factory=MapConfig)
    """The occupancy map and its distance field."""
    optimizer: OptimizerConfig = field(default_factory=OptimizerConfig)
    """The B-spline optimisation (EGO-style, and FAST-style's back end)."""
    search: SearchConfig = field(default_factory=SearchConfig)
    """The FAST-style front end."""
    horizon: float = 6.0
    """Distance (m) of the receding local goal."""
    knot: float = 0.4
    """B-spline knot interval (s)."""
    control_points: int = 9
    """Control points of a planned spline (3 fixed by the current state): (9 - 3) x 0.4 = 2.4 s."""
    lookahead: float = 0.15
    """The tracker commands the spline's velocity this far (s) ahead of the time since the plan."""
    position_gain: float = 1.5
    """Velocity correction (1/s) toward the spline's position."""
    yaw_gain: float = 2.5
    """Yaw rate (1/s) per radian of heading error."""
    replan_divergence: float = 0.5
    """A new plan starts from the measured state instead of the current plan's when the drone is
    farther than this (m) from where the plan says it should be."""
    fast_reference_weight: float = 1.0
    """FAST-style: weight of staying near the searched path."""
    latency: float | str | None = None
    """Planner latency (module docstring): ``None`` (the simulation waits for the planner), a
    number of milliseconds >= 0, or ``"measured"`` (each call's wall time)."""

    def __post_init__(self):
        parse_latency(self.latency)


def parse_latency(value) -> float | str | None:
    """``None``, ``"measured"`` or milliseconds (a number or a numeric string, >= 0); raises
    ``ValueError`` otherwise. ``"none"`` reads as ``None``."""
    if value is None or (isinstance(value, str) and value.strip().lower() in ("none", "")):
        return None
    if isinstance(value, str) and value.strip().lower() == "measured":
        return "measured"
    try:
        ms = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"planner latency must be 'measured' or milliseconds >= 0, got {value!r}") from None
    if isinstance(value, bool) or not math.isfinite(ms) or ms < 0:
        raise ValueError(f"planner latency must be 'measured' or milliseconds >= 0, got {value!r}")
    return ms


def latency_steps(seconds: float, dt: float) -> int:
    """Whole control steps a plan that took ``seconds`` arrives late: ceil(seconds / dt) (a
    hair of float error below a whole step does not add one)."""
    return max(0, math.ceil(seconds / dt - 1e-9))


class MapPlanner(TensorDictModuleBase):
    """Base of the planners (module docstring); subclasses give the initial control points."""

    in_keys = ["depth", "state", "odometry", ("episode", "length")]
    out_keys = ["action"]
    method = "map planner"

    def __init__(self, env, config: PlannerConfig = PlannerConfig()):
        super().__init__()
        cfg, nav = config, env.config
        self.config, self.dynamics = cfg, nav.dynamics
        if not isinstance(self.dynamics, DynamicsConfig):
            raise TypeError("the planners fly a ForestNavEnv (env.config.dynamics)")
        if nav.dynamics.camera_tilt:
            raise ValueError("the planners assume a level camera (dynamics.camera_tilt=False)")
        n, dev = env.batch_size[0], env.device
        self.dt, self.far = nav.dynamics.dt, nav.camera.far
        self.map = OccupancyMap(n, nav.forest.half_extent + nav.task.boundary_margin, nav.task.max_altitude,
                                env.camera.intrinsics, (nav.camera.height, nav.camera.width), cfg.map, dev)
        self.control = torch.zeros(n, cfg.control_points, 3, device=dev)
        self.since = torch.zeros(n, device=dev)  # seconds since the plan
        self.last_frame = None
        self.z_goal = torch.full((n,), nav.task.altitude, device=dev)
        latency = parse_latency(cfg.latency)
        self.latency = latency
        self.fixed_steps = None if latency in (None, "measured") else latency_steps(latency / 1000.0, self.dt)
        self.pending = torch.zeros_like(self.control)  # plans being "computed"
        self.countdown = torch.full((n,), -1, dtype=torch.long, device=dev)  # steps until ready; -1: none
        self.pending_age = torch.zeros(n, device=dev)  # its observation's age (s) when it takes over
        self.measured_ms: list[float] = []
        """Wall time (ms) of every replanning call (all envs of the call together)."""

    # -- the two planners differ only here ---------------------------------------------------
    def initial_points(self, start, goal, pos, vel):
        """``(init, reference)`` of the free control points ``(N, M - 3, 3)``."""
        raise NotImplementedError

    # ----------------------------------------------------------------------------------------
    def _world(self, state, yaw):
        c, s = torch.cos(yaw), torch.sin(yaw)

        def rot(v):
            return torch.stack([c * v[:, 0] - s * v[:, 1], s * v[:, 0] + c * v[:, 1], v[:, 2]], -1)

        return rot(state[:, :3]), rot(state[:, 3:6]), rot(state[:, 6:9])

    @torch.no_grad()
    def forward(self, td: TensorDictBase) -> TensorDictBase:
        cfg = self.config
        odometry, state = td.get("odometry"), td.get("state")
        pos, yaw = odometry[:, :3], odometry[:, 3]
        goal_rel, vel, acc = self._world(state, yaw)
        goal = pos + goal_rel
        fresh = td.get(("episode", "length")).reshape(-1) == 0
        newest = td.get("depth")[:, -1]
        if fresh.any():
            self.map.reset(fresh)
        self.fresh = fresh
        if self.latency is not None:
            self._arrive(fresh, pos)
        if self.last_frame is None:
            new_frame = torch.ones_like(fresh)
        else:
            new_frame = fresh | (newest != self.last_frame).flatten(1).any(1)
        self.last_frame = newest.clone()
        if new_frame.any():
            start = time.perf_counter()
            self.map.integrate(newest * self.far, pos, yaw, new_frame)
            self.map.update_window(pos)
            plan = new_frame if self.latency is None else new_frame & (self.countdown < 0)
            if plan.any():
                self._replan(plan, pos, vel, acc, goal)
            if newest.device.type == "cuda":
                torch.cuda.synchronize(newest.device)
            if plan.any():  # a call that planned nothing (map update only) is not a planning time
                self.measured_ms.append((time.perf_counter() - start) * 1000.0)
            if self.latency is not None and plan.any():
                steps = self.fixed_steps if self.fixed_steps is not None else latency_steps(
                    self.measured_ms[-1] / 1000.0, self.dt)
                self.countdown = torch.where(plan, torch.full_like(self.countdown, steps), self.countdown)
                self.pending_age = torch.where(plan, torch.full_like(self.pending_age, steps * self.dt),
                                               self.pending_age)
                if steps == 0:
                    self._arrive(torch.zeros_like(fresh), pos, tick=False)
        # Track the spline.
        t = (self.since + cfg.lookahead)[:, None]
        p_des = evaluate(self.control, cfg.knot, t)[:, 0]
        v_des = evaluate(self.control, cfg.knot, t, derivative=1)[:, 0]
        v_cmd = v_des + cfg.position_gain * (p_des - pos)
        speed_xy = v_cmd[:, :2].norm(dim=-1)
        heading = torch.where(speed_xy > 0.3, torch.atan2(v_cmd[:, 1], v_cmd[:, 0]),
                              torch.atan2(goal_rel[:, 1], goal_rel[:, 0]))
        error = torch.remainder(heading - yaw + math.pi, 2 * math.pi) - math.pi
        c, s = torch.cos(yaw), torch.sin(yaw)
        body = torch.stack([c * v_cmd[:, 0] + s * v_cmd[:, 1], -s * v_cmd[:, 0] + c * v_cmd[:, 1], v_cmd[:, 2]], -1)
        command = torch.cat([body, (cfg.yaw_gain * error)[:, None]], -1)
        td.set("action", command_to_action(command, self.dynamics))
        self.since = self.since + self.dt
        return td

    def _replan(self, envs, pos, vel, acc, goal):
        cfg = self.config
        to_goal = goal - pos
        dist = to_goal.norm(dim=-1, keepdim=True).clamp(min=1e-6)
        local = pos + to_goal / dist * dist.clamp(max=cfg.horizon)
        lo, hi = cfg.optimizer.z_limits
        local[:, 2] = goal[:, 2].clamp(lo, hi)
        p0, v0, a0 = self._start_state(envs, pos, vel)
        start = start_points(p0, v0, a0, cfg.knot)
        init, reference = self.initial_points(start, local, p0, v0)
        control = optimize(start, init, local, self.map.distance, cfg.knot, cfg.optimizer, reference)
        if self.latency is None:
            self.control = torch.where(envs[:, None, None], control, self.control)
            self.since = torch.where(envs, torch.zeros_like(self.since), self.since)
        else:  # ready later (_arrive)
            self.pending = torch.where(envs[:, None, None], control, self.pending)

    def _arrive(self, fresh, pos, tick=True):
        """With a latency, once per control step (``tick``): plans whose countdown ends now take
        over (at their observation's age); envs that just started forget the previous episode's
        plans and hover until their first."""
        if fresh.any():
            hover = pos[:, None, :].expand_as(self.control)
            self.control = torch.where(fresh[:, None, None], hover, self.control)
            self.countdown = torch.where(fresh, torch.full_like(self.countdown, -1), self.countdown)
            self.since = torch.where(fresh, torch.zeros_like(self.since), self.since)
        if tick:
            self.countdown = torch.where(self.countdown > 0, self.countdown - 1, self.countdown)
        ready = self.countdown == 0
        if ready.any():
            self.control = torch.where(ready[:, None, None], self.pending, self.control)
            self.since = torch.where(ready, self.pending_age, self.since)
            self.countdown = torch.where(ready, torch.full_like(self.countdown, -1), self.countdown)

    def _start_state(self, envs, pos, vel):
        """Position, velocity and acceleration a new plan starts from: the current plan's at this
        moment (EGO-Planner replans from its reference, not from the measured state: starting from
        the measured velocity and acceleration feeds the tracking lag back into the plan), or the
        measured position and velocity at rest acceleration where there is no plan yet or the
        drone is more than ``replan_divergence`` from it."""
        cfg = self.config
        t = self.since[:, None]
        p = evaluate(self.control, cfg.knot, t)[:, 0]
        v = evaluate(self.control, cfg.knot, t, derivative=1)[:, 0]
        a = evaluate(self.control, cfg.knot, t, derivative=2)[:, 0]
        lost = self.fresh | ((p - pos).norm(dim=-1) > cfg.replan_divergence)
        keep = (~lost)[:, None]
        return torch.where(keep, p, pos), torch.where(keep, v, vel), torch.where(keep, a, torch.zeros_like(a))


def _line(start, goal, count):
    """``count`` points evenly from the third fixed control point to ``goal``."""
    frac = torch.linspace(1.0 / count, 1.0, count, device=goal.device)[None, :, None]
    return start[:, 2:3] + frac * (goal[:, None] - start[:, 2:3])


class EGOPlanner(MapPlanner):
    """EGO-style planner, this project's implementation (after Zhou et al., RA-L 2021)."""

    method = "EGO-style planner"

    def initial_points(self, start, goal, pos, vel):
        return _line(start, goal, self.config.control_points - 3), None


class FastPlanner(MapPlanner):
    """FAST-style planner, this project's implementation (after Zhou et al., RA-L 2019): a
    kinodynamic primitive search, then B-spline optimisation near the searched path."""

    method = "FAST-style planner"

    def __init__(self, env, config: PlannerConfig = PlannerConfig()):
        from dataclasses import replace

        # The back end keeps the spline near the searched path; otherwise EGO's weights.
        config = replace(config, optimizer=replace(config.optimizer, w_reference=config.fast_reference_weight))
        super().__init__(env, config)
        m = config.control_points - 2
        if config.search.depth != m:
            raise ValueError(f"search.depth ({config.search.depth}) must equal control_points - 2 ({m}): "
                             "path node j guides control point j + 1, "
                             "the curve's point at knot j - 1")
        if abs(config.search.tau - config.knot) > 1e-9:
            raise ValueError(f"search.tau ({config.search.tau}) must equal knot ({config.knot})")

    def initial_points(self, start, goal, pos, vel):
        path = kinodynamic_search(pos, vel, goal, self.map.distance, self.config.search,
                                  self.config.optimizer.z_limits)
        # Curve point at knot j ~ control point j + 1: path nodes 2 .. depth guide the free points 3 ..
        reference = path[:, 2:]
        return reference, reference
