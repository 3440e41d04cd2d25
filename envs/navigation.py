"""ForestNavEnv: the batched forest-navigation task of the paper (§3.1-3.2, §4.1) as a TorchRL
``EnvBase`` with ``batch_size=[N]`` on one device (docs/DESIGN.md §3).

Keys (N envs; ``reset`` produces all but ``action`` and ``reward``, ``step`` reads ``action``
and writes the rest under ``"next"``; reward_terms and episode are declared observations)::

    depth                   (N, 4, 120, 160) float32  the 4 most recent depth frames, oldest
                                                      first, normalised by normalize_depth
    state                   (N, 9) float32   [goal in body frame (3), body velocity (3),
                                              body acceleration (3)]  (paper §3.2.1)
    odometry                (N, 4) float32   the drone's own pose: world position (3) and heading (1), for
                                              map-based planners (sacfae.planners); the learned agent
                                              does not read it
    action                  (N, 4) in [-1, 1]  (vx, vy, vz, yaw_rate), envs/dynamics.py
    reward                  (N, 1) float32   sum of the named terms below
    ("reward_terms", name)  (N, 1) float32   name in progress, time, blind, goal, crash
    done / terminated / truncated (N, 1) bool  terminated = success | crash; truncated = timeout
    ("episode", k)          (N, 1) float32   running statistics of the current episode, final
                                              at the step where done is True; k in EPISODE_KEYS

The stack is a fresh tensor whenever it changes (never written in place), so a tensordict the
env returned stays valid after later steps and resets.

Episode statistics: ``success``, ``crash``, ``timeout`` (1.0 at the ending step, else 0),
``start_goal_distance`` (m), ``path_length`` (m flown), ``flight_time`` (s, length * dt),
``mean_speed`` (path_length / flight_time, m/s), ``max_speed`` (largest speed seen, m/s),
``return`` (sum of rewards) and ``length`` (steps). They are the inputs of docs/DESIGN.md §7's metrics.
The env's own state behind them is an :class:`EpisodeState` tensorclass (``env.sim_state``).

Why not TorchRL's ``StepCounter`` and ``RewardSum`` for ``length``, the timeout and ``return``: the
task itself needs them. The time penalty of the reward is ``alpha / t_max`` and the timeout is the
task's own ending (``truncated``, so TD(0) bootstraps through it), so the env must count steps
whatever wraps it; and ``return`` is one of ten per-episode statistics that must all be final at
the same done step, for every consumer of the bare env (the local collector, the Ray workers, the
Gymnasium adapter, evaluation). A user who prefers the transforms can still append them: the
keys they write (``step_count``, ``episode_reward``) do not collide with these.

Timing (paper §4.1): control at 1/dt = 20 Hz; the camera runs at 10 Hz on a clock shared by all
envs (a new frame at every ``depth_period``-th step of the env's lifetime, whatever the episode
boundaries, as a real camera would); between frames the last one stays in the stack. A reset env
sees its start view at once and fills its stack with it (clean start views are cached per forest
when the start pose is fixed, see ``_start_frames``).

Termination (docs/DESIGN.md §3): success ``||g|| < success_radius``; crash when ``scene.clearance(pos) <
safety_distance``, the altitude leaves [min_altitude, max_altitude] or |x|, |y| exceed the forest
half extent + boundary_margin (a crash that is also within the success radius counts as a crash);
timeout (truncated only) at ``max_steps``.

Views for recorders, plots and tests: ``env.sim_state`` (the live per-env state), ``env.drone``
(DroneState: pos, vel, acc, yaw, ...), ``env.goal`` (N, 3), ``env.camera_quat`` (N, 4), ``env.scene``
(geometry), ``env.config``.

Host syncs: the step path has none except the action check (``validate_actions``, on by
default). Partial resets are masked tensor ops; only forest regeneration
(``regenerate_forest_on_reset``) needs the reset indices on the host.
"""

from __future__ import annotations

import dataclasses
import math

import torch
from tensordict import TensorDict, TensorDictBase, tensorclass
from torchrl.data import Bounded, Categorical, Composite, Unbounded
from torchrl.envs import EnvBase

from . import dynamics as dyn
from .camera import DepthCamera
from .forest import generate_forest
from .geometry import quat_rotate_inverse
from .nav_config import NavConfig, nav_config
from .rewards import REWARD_TERMS, blind_flight, camera_half_fovs, reward_terms
from .scene import Scene

__all__ = ["ACTION_DIM", "EPISODE_KEYS", "ForestNavEnv", "NavConfig", "STATE_DIM", "normalize_depth"]

STATE_DIM = 9
"""Entries of ``state``: goal in the body frame (3), body velocity (3), body acceleration (3). The
env's ``observation_spec`` is built from it; code without an env (benchmarks, export) reads it here."""
ACTION_DIM = 4
"""Entries of ``action``: (vx, vy, vz, yaw_rate) commands in [-1, 1] (``dynamics.action_to_command``)."""

_MIN_QUERY = 1e-3
"""Smallest clearance query (m) of the goal draw: ``goal_min_clearance`` may be 0, a query not."""

EPISODE_KEYS = ("success", "crash", "timeout", "start_goal_distance", "path_length", "flight_time",
                "mean_speed", "max_speed", "return", "length")


def normalize_depth(depth: torch.Tensor, far: float) -> torch.Tensor:
    """Network input normalisation (docs/DESIGN.md §2), the one place it happens: ``depth / far`` in [0, 1]."""
    return (depth / far).clamp_(0.0, 1.0)


@tensorclass
class EpisodeState:
    """The env's live per-env state, a tensordict ``tensorclass`` of batch size ``(N,)``.

    drone       DroneState        kinematics (envs/dynamics.py)
    goal        (N, 3)            world goal position of the current episode
    frames      (N, F, H, W)      the depth frames the observation shows, oldest first
    start_dist  (N,)              goal distance at the episode's start (g_0 of the reward)
    dist        (N,)              goal distance after the last step (||g_{t-1}|| of the next one)
    path        (N,)              metres flown in this episode
    max_speed   (N,)              largest speed seen in this episode
    ret         (N,)              sum of rewards in this episode
    steps       (N,) int64        control steps taken in this episode
    """

    drone: dyn.DroneState
    goal: torch.Tensor
    frames: torch.Tensor
    start_dist: torch.Tensor
    dist: torch.Tensor
    path: torch.Tensor
    max_speed: torch.Tensor
    ret: torch.Tensor
    steps: torch.Tensor


class ForestNavEnv(EnvBase):
    """Fly from home to a goal 20 m away through a forest, from depth images (paper §3.1).

    Args:
        num_envs: N, the batch size.
        config: the :class:`NavConfig` to start from (default ``NavConfig()``).
        device: torch device of every tensor (the scene and renderer live there too).
        seed: seeds the env's generator (forests, goals, noise); see :meth:`_set_seed`.
        preset: a :data:`sacfae.envs.nav_config.PRESETS` name applied to ``config`` first.
        scene: fly in this :class:`~sacfae.envs.Scene` (e.g. ``Scene.from_mujoco(...)`` of your
            own MJCF, ``num_envs`` envs on ``device``) instead of generated forests; it is never
            regenerated, and the flight volume's horizontal limit is still
            ``forest.half_extent`` (default 26 m) + ``task.boundary_margin``.
        **overrides: sections or fields of :class:`NavConfig`, e.g.
            ``forest={"density": "simple"}, camera={"width": 64, "height": 48}``; unknown keys and
            bad values raise ``ConfigError`` (a ``ValueError``) naming the accepted ones.
    """

    batch_locked = True

    def __init__(self, num_envs: int = 1, config: NavConfig | None = None, *, device="cpu", seed: int = 0,
                 preset: str = "paper", scene: Scene | None = None, **overrides):
        if not (isinstance(num_envs, int) and not isinstance(num_envs, bool) and num_envs >= 1):
            raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
        if torch.device(device).type == "cuda" and not torch.cuda.is_available():
            raise ValueError(f"device={device!r}: this torch build or machine has no CUDA device "
                             f"(torch {torch.__version__}); use device='cpu'")
        self.config = nav_config(preset, overrides, base=config)
        cfg = self.config
        super().__init__(device=device, batch_size=torch.Size([num_envs]))
        if scene is not None:
            if not isinstance(scene, Scene):
                raise TypeError(f"scene must be a sacfae.envs.Scene, got {type(scene).__name__}")
            if scene.num_envs != num_envs or scene.device != self.device:
                raise ValueError(f"scene has {scene.num_envs} envs on {scene.device}; the env needs "
                                 f"{num_envs} on {self.device}")
            if cfg.task.regenerate_forest_on_reset:
                raise ValueError("task.regenerate_forest_on_reset=True needs generated forests; it cannot be "
                                 "used with a scene passed in")
        self._user_scene = scene is not None
        self.scene = scene
        self.num_envs = num_envs
        self.forest_config = cfg.forest  # the forests drawn from now on (set_obstacle_fraction thins them)
        self._limit_xy = cfg.forest.half_extent + cfg.task.boundary_margin
        self._home = torch.tensor([0.0, 0.0, cfg.task.altitude], device=self.device).expand(num_envs, 3)
        self._make_spec()
        self._set_seed(seed)

    # ------------------------------------------------------------------ read-only views

    @property
    def drone(self) -> dyn.DroneState:
        """The current :class:`~sacfae.envs.dynamics.DroneState` of all N drones (world frame)."""
        self._require_reset()
        return self._state.drone

    @property
    def goal(self) -> torch.Tensor:
        """World goal positions ``(N, 3)`` of the current episodes."""
        self._require_reset()
        return self._state.goal

    @property
    def sim_state(self) -> EpisodeState:
        """The live per-env simulation state (:class:`EpisodeState`). Its tensors are the env's
        own, not copies: writing into one (as the tests do, to put a drone beside a trunk) changes
        the simulation. A full reset replaces it."""
        self._require_reset()
        return self._state

    @property
    def state_scale(self) -> torch.Tensor:
        """Factors ``(9,)`` that bring each ``state`` entry to about [-1, 1]: the goal vector by
        1 / goal_radius, the velocity by 1 / the largest velocity command, the acceleration by
        1 / the horizontal acceleration limit (for networks; the env never applies them)."""
        cfg, p = self.config, self.config.dynamics
        scales = ([1.0 / cfg.task.goal_radius] * 3 + [1.0 / p.max_speed()] * 3
                  + [1.0 / max(p.max_acc_xy, p.max_acc_z)] * 3)
        return torch.tensor(scales, dtype=torch.float32, device=self.device)

    @property
    def camera_quat(self) -> torch.Tensor:
        """World camera attitudes ``(N, 4)`` wxyz (the camera sits at ``drone.pos``)."""
        return dyn.attitude_quat(self.drone, self.config.dynamics.camera_tilt)

    def set_obstacle_fraction(self, fraction: float) -> None:
        """Keep only this share of each forest's obstacles in the forests drawn from now on (a
        density curriculum: ``ForestConfig.obstacle_fraction``; same geom slots, no scene rebuild).

        Needs ``regenerate_forest_on_reset=True``; the forests of envs already flying are kept
        until they reset.
        """
        if not self.config.task.regenerate_forest_on_reset:
            raise ValueError("set_obstacle_fraction needs task.regenerate_forest_on_reset=True (forests are "
                             "otherwise drawn once, at seeding)")
        if isinstance(fraction, bool) or not (isinstance(fraction, (int, float)) and 0.0 <= fraction <= 1.0):
            raise ValueError(f"obstacle fraction must be a number in [0, 1], got {fraction!r}")
        self.forest_config = dataclasses.replace(self.forest_config, obstacle_fraction=float(fraction))

    def set_goal_radius(self, radius: float) -> None:
        """Draw the goals of the episodes starting from now on at this distance (a goal-distance
        curriculum: ``task.goal_radius``); episodes already flying keep theirs."""
        if isinstance(radius, bool) or not (isinstance(radius, (int, float)) and math.isfinite(radius) and radius > 0):
            raise ValueError(f"goal radius must be a finite number > 0, got {radius!r}")
        task = dataclasses.replace(self.config.task, goal_radius=float(radius))
        self.config = dataclasses.replace(self.config, task=task)

    def _require_reset(self) -> None:
        if self._state is None:
            raise RuntimeError("ForestNavEnv has no episode yet (new or re-seeded): call env.reset() first")

    # ------------------------------------------------------------------ specs

    def _make_spec(self) -> None:
        cfg, n = self.config, self.num_envs
        scalar = lambda: Unbounded(shape=(n, 1), dtype=torch.float32, device=self.device)  # noqa: E731
        self.observation_spec = Composite(
            depth=Bounded(0.0, 1.0, shape=(n, cfg.camera.frame_stack, cfg.camera.height, cfg.camera.width),
                          dtype=torch.float32,
                          device=self.device),
            state=Unbounded(shape=(n, STATE_DIM), dtype=torch.float32, device=self.device),
            odometry=Unbounded(shape=(n, 4), dtype=torch.float32, device=self.device),
            reward_terms=Composite({k: scalar() for k in REWARD_TERMS}, shape=(n,), device=self.device),
            episode=Composite({k: scalar() for k in EPISODE_KEYS}, shape=(n,), device=self.device),
            shape=(n,), device=self.device,
        )
        self.action_spec = Bounded(-1.0, 1.0, shape=(n, ACTION_DIM), dtype=torch.float32, device=self.device)
        self.reward_spec = Unbounded(shape=(n, 1), dtype=torch.float32, device=self.device)
        flag = lambda: Categorical(2, shape=(n, 1), dtype=torch.bool, device=self.device)  # noqa: E731
        self.done_spec = Composite(done=flag(), terminated=flag(), truncated=flag(), shape=(n,),
                                   device=self.device)

    # ------------------------------------------------------------------ seeding and scene

    def _set_seed(self, seed: int | None) -> None:
        """Seed everything random in the env and redraw every env's forest (unless the scene
        was passed in).

        Goals, initial headings and sensor noise draw from ``self.rng`` on the env device; forests
        from a CPU generator (so the same seed gives the same forests on every device,
        envs/forest.py). ``None`` means seed 0: seeds never come from the clock.
        """
        seed = 0 if seed is None else int(seed)
        self.rng = torch.Generator(device=self.device).manual_seed(seed)
        self.forest_rng = torch.Generator(device="cpu").manual_seed(seed)
        if not self._user_scene:
            if self.scene is None:
                self.scene = Scene.forest(self.num_envs, config=self.forest_config, generator=self.forest_rng,
                                          device=self.device)
            else:
                geoms = generate_forest(self.num_envs, self.forest_config, self.forest_rng, device=self.device)
                self.scene.set_geoms(torch.arange(self.num_envs, device=self.device), **geoms)
        if getattr(self, "camera", None) is None:
            self._make_camera()
        self._state = None  # the next reset must be a full one
        self._start_cache = None

    def _make_camera(self) -> None:
        cam = self.config.camera
        # validate=False: the poses come from the dynamics of checked actions (no per-step sync).
        self.camera = DepthCamera(self.scene, cam, validate=False)
        self._half_hfov, self._half_vfov = camera_half_fovs(cam.width, cam.height, self.camera.fx, self.camera.fy)
        self._depth_buf = torch.empty(self.num_envs, cam.height, cam.width, device=self.device)

    def _render(self, drone: dyn.DroneState) -> torch.Tensor:
        """Normalised noisy depth ``(N, H, W)`` from the camera at the body origin (docs/DESIGN.md §2):
        the camera adds its sensor noise with the env's generator (paper §4.1)."""
        quat = dyn.attitude_quat(drone, self.config.dynamics.camera_tilt)
        depth = self.camera.render(drone.pos, quat, generator=self.rng, out=self._depth_buf)
        return normalize_depth(depth, self.camera.far)

    def _start_frames(self, start: dyn.DroneState) -> torch.Tensor:
        """Normalised depth of every env seen from its episode start pose ``start``.

        The renderer draws all N envs at once, and with batched collection some env resets at
        almost every step. When the start pose and the forest never change (heading "zero", no
        forest regeneration) the clean start views are rendered once per forest and cached, so a
        reset costs only the noise draw instead of a second full render.
        """
        cfg = self.config
        if cfg.task.initial_yaw != "zero" or cfg.task.regenerate_forest_on_reset:
            return self._render(start)
        if self._start_cache is None:
            quat = dyn.attitude_quat(start, cfg.dynamics.camera_tilt)
            self._start_cache = self.camera.render(start.pos, quat).clone()  # clean
        depth = self.camera.add_noise_(self._start_cache.clone(), self.rng)
        return normalize_depth(depth, self.camera.far)

    # ------------------------------------------------------------------ reset

    def _draw_episode_starts(self):
        """Home poses and goals for all N envs (drawn for all, used where reset: fixed shapes keep
        the random stream independent of which envs reset)."""
        cfg, n, dev = self.config.task, self.num_envs, self.device
        k = cfg.goal_candidates
        bearing = torch.rand(n, k, generator=self.rng, device=dev) * (2 * math.pi)
        yaw_draw = (torch.rand(n, generator=self.rng, device=dev) * 2 - 1) * math.pi
        home = self._home
        cand = torch.stack([cfg.goal_radius * torch.cos(bearing), cfg.goal_radius * torch.sin(bearing),
                            torch.full_like(bearing, cfg.altitude)], dim=-1)  # (N, K, 3)
        if cfg.regenerate_forest_on_reset:
            goal = cand[:, 0]  # the new forest keeps out a disc around it
        else:
            # Queried only up to the clearance asked for: a capped value still passes the test
            # and every value below the cap is exact, so the picks are those of the full 10 m
            # query, whose 20 m search box made these calls 3/4 of a 4,096-env step's GPU time
            # (BENCHMARKS.md, "Environment"). The candidates are finite by construction.
            cap = max(cfg.goal_min_clearance, _MIN_QUERY)
            clear = torch.stack([self.scene.clearance(cand[:, j].contiguous(), max_distance=cap, validate=False)
                                 for j in range(k)], dim=1)
            ok = clear >= cfg.goal_min_clearance
            # First acceptable candidate; if none is, the clearest one.
            pick = torch.where(ok.any(1), ok.float().argmax(1), clear.argmax(1))
            goal = cand[torch.arange(n, device=dev), pick]
        if cfg.initial_yaw == "zero":
            yaw = torch.zeros(n, device=dev)
        elif cfg.initial_yaw == "random":
            yaw = yaw_draw
        else:
            yaw = torch.atan2(goal[:, 1] - home[:, 1], goal[:, 0] - home[:, 0])
        return home, yaw, goal

    def _reset(self, tensordict: TensorDictBase | None = None, **kwargs) -> TensorDictBase:
        n, dev, cfg = self.num_envs, self.device, self.config
        task, cam = cfg.task, cfg.camera
        full = self._state is None or tensordict is None or "_reset" not in tensordict.keys()
        if full:
            mask = torch.ones(n, dtype=torch.bool, device=dev)
        else:
            mask = tensordict.get("_reset")
            if mask.numel() != n:
                raise ValueError(f"ForestNavEnv got a '_reset' mask of shape {tuple(mask.shape)}; expected "
                                 f"({n}, 1) or ({n},) booleans")
            if mask.dtype != torch.bool:  # 0/1 numbers are taken as booleans
                if mask.dtype.is_complex or not bool(((mask == 0) | (mask == 1)).all()):
                    raise ValueError(f"ForestNavEnv got a '_reset' mask of dtype {mask.dtype} with values "
                                     "other than 0 and 1; pass booleans (or numbers 0/1)")
                mask = mask != 0
            mask = mask.reshape(n).to(dev)
        home, yaw, goal = self._draw_episode_starts()
        if task.regenerate_forest_on_reset:
            ids = mask.nonzero().squeeze(1)
            if ids.numel():
                geoms = generate_forest(ids.numel(), self.forest_config, self.forest_rng, device=dev,
                                        home_xy=home[ids, :2], goal_xy=goal[ids, :2])
                self.scene.set_geoms(ids, **geoms)
        fresh = dyn.DroneState.at_rest(home, yaw, cfg.dynamics.latency_steps)
        if full:
            zeros = {key: torch.zeros(n, device=dev) for key in ("start_dist", "dist", "path", "max_speed", "ret")}
            self._state = EpisodeState(
                drone=fresh, goal=goal.clone(),
                frames=torch.zeros(n, cam.frame_stack, cam.height, cam.width, device=dev),
                steps=torch.zeros(n, dtype=torch.int64, device=dev), **zeros, batch_size=[n])
            self._clock = 0
        s = self._state
        s.drone = torch.where(mask, fresh, s.drone)
        s.goal = torch.where(mask[:, None], goal, s.goal)
        dist0 = (s.goal - s.drone.pos).norm(dim=-1)
        s.start_dist = torch.where(mask, dist0, s.start_dist)
        s.dist = torch.where(mask, dist0, s.dist)
        zero = torch.zeros(n, device=dev)
        s.path = torch.where(mask, zero, s.path)
        s.max_speed = torch.where(mask, zero, s.max_speed)
        s.ret = torch.where(mask, zero, s.ret)
        s.steps = torch.where(mask, torch.zeros_like(s.steps), s.steps)
        frame = self._start_frames(fresh)
        filled = frame[:, None].expand_as(s.frames)
        s.frames = torch.where(mask[:, None, None, None], filled, s.frames)

        flags = torch.zeros(n, 1, dtype=torch.bool, device=dev)
        out = self._observation()
        out.update({
            "reward_terms": TensorDict({k: torch.zeros(n, 1, device=dev) for k in REWARD_TERMS}, [n]),
            "episode": self._episode_stats(flags, flags, flags),
            "done": flags, "terminated": flags.clone(), "truncated": flags.clone(),
        })
        return out

    # ------------------------------------------------------------------ step

    def _check_action(self, action: torch.Tensor) -> torch.Tensor:
        expected = (self.num_envs, ACTION_DIM)
        if tuple(action.shape) != expected:  # shapes are host metadata: no sync
            raise ValueError(f"ForestNavEnv got an action of shape {tuple(action.shape)}; expected "
                             f"{expected} (num_envs, [vx, vy, vz, yaw_rate])")
        if self.config.validate_actions:
            bad = ~torch.isfinite(action)
            if not self.config.clip_actions:
                bad |= action.abs() > 1.0
            if bool(bad.any()):  # the one host sync of a step; the details only on failure
                row = action[bad.any(-1)][0].tolist()
                if not all(map(math.isfinite, row)):
                    raise ValueError(f"ForestNavEnv got a non-finite action {row}; actions must be finite "
                                     "values in [-1, 1]")
                raise ValueError(f"ForestNavEnv got an action outside [-1, 1]: {row}; pass values in "
                                 "[-1, 1] or construct the env with clip_actions=True")
        if self.config.clip_actions:
            action = action.clamp(-1.0, 1.0)
        return action

    def _step(self, tensordict: TensorDictBase) -> TensorDictBase:
        self._require_reset()
        cfg, s = self.config, self._state
        task, cam, rew, dyc = cfg.task, cfg.camera, cfg.reward, cfg.dynamics
        action = tensordict.get("action", None)
        if action is None:
            raise KeyError(f"step() needs an 'action' entry of shape ({self.num_envs}, {ACTION_DIM}) in [-1, 1]; the "
                           f"tensordict holds {sorted(str(k) for k in tensordict.keys())}")
        if not action.is_floating_point():
            raise TypeError(f"action has dtype {action.dtype}; expected a floating tensor in [-1, 1] "
                            "(float32), e.g. the output of a tanh policy")
        action = self._check_action(action.to(self.device, torch.float32))
        prev_pos = s.drone.pos
        drone = dyn.step_dynamics(s.drone, dyn.action_to_command(action, dyc), dyc)
        s.drone = drone
        s.steps = s.steps + 1
        dist = (s.goal - drone.pos).norm(dim=-1)
        speed = drone.vel.norm(dim=-1)

        pos = drone.pos
        clearance = self.scene.clearance(pos)
        crash = ((clearance < task.safety_distance) | (pos[:, 2] < task.min_altitude)
                 | (pos[:, 2] > task.max_altitude) | (pos[:, :2].abs() > self._limit_xy).any(-1))
        success = (dist < task.success_radius) & ~crash
        timeout = (s.steps >= task.max_steps) & ~success & ~crash

        cam_quat = dyn.attitude_quat(drone, dyc.camera_tilt)
        blind = blind_flight(quat_rotate_inverse(cam_quat, drone.vel), self._half_hfov, self._half_vfov,
                             rew.blind_speed_threshold)
        terms = reward_terms(s.dist, dist, s.start_dist, blind, success, crash,
                             goal_reward=rew.goal_reward, alpha=rew.alpha, beta=rew.beta,
                             max_steps=task.max_steps)
        reward = sum(terms.values())
        s.dist = dist
        s.path = s.path + (pos - prev_pos).norm(dim=-1)
        s.max_speed = torch.maximum(s.max_speed, speed)
        s.ret = s.ret + reward

        self._clock += 1
        new_frame = self._clock % cam.depth_period == 0
        if new_frame or cam.stack_every_step:
            frame = self._render(drone)[:, None] if new_frame else s.frames[:, -1:]
            s.frames = torch.cat([s.frames[:, 1:], frame], dim=1)

        n = self.num_envs
        terminated = (success | crash)[:, None]
        truncated = timeout[:, None]
        out = self._observation()
        out.update({
            "reward": reward[:, None],
            "reward_terms": TensorDict({k: v[:, None] for k, v in terms.items()}, [n]),
            "episode": self._episode_stats(success[:, None], crash[:, None], truncated),
            "done": terminated | truncated, "terminated": terminated, "truncated": truncated,
        })
        return out

    # ------------------------------------------------------------------ outputs

    def _observation(self) -> TensorDict:
        s = self._state
        drone = s.drone
        goal_body = dyn.world_to_body(drone.yaw, s.goal - drone.pos)
        state = torch.cat([goal_body, dyn.world_to_body(drone.yaw, drone.vel),
                           dyn.world_to_body(drone.yaw, drone.acc)], dim=-1)
        odometry = torch.cat([drone.pos, drone.yaw[:, None]], dim=-1)
        return TensorDict({"depth": s.frames, "state": state, "odometry": odometry}, batch_size=[self.num_envs],
                          device=self.device)

    def _episode_stats(self, success, crash, timeout) -> TensorDict:
        s = self._state
        steps = s.steps.to(torch.float32)
        flight_time = steps * self.config.dynamics.dt
        stats = {
            "success": success.float(), "crash": crash.float(), "timeout": timeout.float(),
            "start_goal_distance": s.start_dist[:, None], "path_length": s.path[:, None],
            "flight_time": flight_time[:, None],
            "mean_speed": (s.path / flight_time.clamp_min(1e-9))[:, None],
            "max_speed": s.max_speed[:, None], "return": s.ret[:, None], "length": steps[:, None],
        }
        return TensorDict(stats, batch_size=[self.num_envs], device=self.device)
