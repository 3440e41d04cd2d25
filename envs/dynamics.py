"""Drone dynamics: body-frame velocity / yaw-rate commands tracked by a first-order response with
acceleration limits (docs/DESIGN.md §3; the behaviour of AirSim's velocity mode used by the paper, §4.1).

Pure torch functions over a small state dataclass, batched over N envs on any device. Every
parameter, with its default, is a field of :class:`DynamicsConfig` (``NavConfig.dynamics``).

Model (per env, world frame z up, body frame FLU, level body with yaw only)::

    u        = action_to_command(a)                     a in [-1, 1]^4 -> (vx, vy, vz, yaw_rate)
    u_k      = u delayed by ``latency_steps`` control steps (0 = applied at once)
    v_cmd    = R_z(yaw) [vx, vy, vz]                    body command -> world frame
    a_des    = (v_cmd - v) (1 - exp(-dt / tau)) / dt    exact first-order step per axis
    a        = a_des, horizontal norm <= max_acc_xy, |a_z| <= max_acc_z
    v'       = v + a dt;  p' = p + (v + v') dt / 2       (trapezoid: exact for constant a)
    r'       = r + clamp((r_cmd - r)(1 - exp(-dt / tau_yaw)) / dt, ±max_yaw_acc) dt
    yaw'     = wrap(yaw + (r + r') dt / 2)

Using ``1 - exp(-dt/tau)`` instead of ``dt/tau`` makes the unconstrained response the exact
sampled first-order lag for any ``tau`` (stable even for ``tau < dt``).

The reported acceleration is the kinematic acceleration (what AirSim's
``kinematics.linear_acceleration`` reports), not an IMU specific force; gravity is not added.
Realism ladder (off by default): ``latency_steps`` delays commands, and
:func:`attitude_quat` with ``tilt=True`` tilts the body (and the camera mounted on it) the way a
quadrotor must tilt its thrust vector to produce the horizontal acceleration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
from tensordict import tensorclass

from .config_tree import ConfigError
from .geometry import matrix_to_quat, yaw_quat

GRAVITY = 9.81


@dataclass(frozen=True)
class DynamicsConfig:
    """The drone's command map and response (the ``dynamics`` section of ``NavConfig``)."""

    dt: float = 0.05
    """Control period (s): 20 Hz (paper §4.1)."""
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

    def __post_init__(self):
        for name in ("dt", "action_scale", "vy_max", "vz_max", "yaw_rate_max", "tau_xy", "tau_z",
                     "tau_yaw", "max_acc_xy", "max_acc_z", "max_yaw_acc"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ConfigError(f"DynamicsConfig.{name} must be a finite number > 0, got {value!r}")
        lo, hi = self.vx_range
        if not lo < hi:
            raise ConfigError(f"DynamicsConfig.vx_range must be (low, high) with low < high, got {self.vx_range!r}")
        if not (isinstance(self.latency_steps, int) and self.latency_steps >= 0):
            raise ConfigError(f"DynamicsConfig.latency_steps must be an int >= 0, got {self.latency_steps!r}")

    def command_limits(self) -> tuple[tuple[float, float], float, float, float]:
        """The physical command ranges with k applied: ``(vx_low, vx_high), vy_max, vz_max, yaw_rate_max``."""
        k = self.action_scale
        return (k * self.vx_range[0], k * self.vx_range[1]), k * self.vy_max, k * self.vz_max, k * self.yaw_rate_max

    def max_speed(self) -> float:
        """The largest velocity command on any axis (m/s), k applied."""
        (lo, hi), vy, vz, _ = self.command_limits()
        return max(abs(lo), abs(hi), vy, vz)


@tensorclass
class DroneState:
    """Batched kinematic state of N drones (all tensors on one device, float32), a tensordict
    ``tensorclass`` of batch size ``(N,)``: per-env selection is ``torch.where(mask, a, b)``,
    indexing ``state[ids]``, moving ``state.to(device)``.

    pos (N,3) world position [m]; vel (N,3) world velocity [m/s]; acc (N,3) world kinematic
    acceleration of the last step [m/s²]; yaw (N,) heading [rad] in (-pi, pi]; yaw_rate (N,)
    [rad/s]; cmd_queue (N, latency_steps, 4) commands waiting to be applied (oldest first).
    """

    pos: torch.Tensor
    vel: torch.Tensor
    acc: torch.Tensor
    yaw: torch.Tensor
    yaw_rate: torch.Tensor
    cmd_queue: torch.Tensor

    @classmethod
    def at_rest(cls, pos: torch.Tensor, yaw: torch.Tensor, latency_steps: int) -> "DroneState":
        """Hovering drones at ``pos (N,3)`` with heading ``yaw (N,)`` and an empty (zero) queue."""
        n = pos.shape[0]
        zeros3 = torch.zeros_like(pos)
        return cls(pos=pos.clone(), vel=zeros3.clone(), acc=zeros3.clone(), yaw=yaw.clone(),
                   yaw_rate=torch.zeros_like(yaw),
                   cmd_queue=pos.new_zeros((n, latency_steps, 4)), batch_size=[n])


def action_to_command(action: torch.Tensor, params: DynamicsConfig) -> torch.Tensor:
    """Map actions ``a (N,4) in [-1,1]`` to body commands ``(vx, vy, vz, yaw_rate)`` (paper §3.2.2).

    vx is the affine map of [-1, 1] onto ``k * vx_range`` (k·3·[-0.2, 1.0] = [-0.6, 3.0] m/s for
    k = 1), vy and vz are ``a * k * 2`` m/s, yaw_rate is ``a * k * 1.6`` rad/s.
    """
    (lo, hi), vy_max, vz_max, yaw_max = params.command_limits()
    vx = lo + 0.5 * (action[..., 0] + 1.0) * (hi - lo)
    return torch.stack([vx, vy_max * action[..., 1], vz_max * action[..., 2], yaw_max * action[..., 3]], dim=-1)


def command_to_action(command: torch.Tensor, params: DynamicsConfig) -> torch.Tensor:
    """Inverse of :func:`action_to_command`, clamped into ``[-1, 1]`` (for scripted controllers)."""
    (lo, hi), vy_max, vz_max, yaw_max = params.command_limits()
    vx = 2.0 * (command[..., 0] - lo) / (hi - lo) - 1.0
    action = torch.stack([vx, command[..., 1] / vy_max, command[..., 2] / vz_max, command[..., 3] / yaw_max], dim=-1)
    return action.clamp(-1.0, 1.0)


def body_to_world(yaw: torch.Tensor, v_body: torch.Tensor) -> torch.Tensor:
    """Rotate ``v_body (N,3)`` by the heading ``yaw (N,)`` about world z."""
    c, s = torch.cos(yaw), torch.sin(yaw)
    x, y, z = v_body.unbind(-1)
    return torch.stack([c * x - s * y, s * x + c * y, z], dim=-1)


def world_to_body(yaw: torch.Tensor, v_world: torch.Tensor) -> torch.Tensor:
    """Inverse of :func:`body_to_world`: world vectors into the (level) body frame."""
    c, s = torch.cos(yaw), torch.sin(yaw)
    x, y, z = v_world.unbind(-1)
    return torch.stack([c * x + s * y, -s * x + c * y, z], dim=-1)


def wrap_angle(angle: torch.Tensor) -> torch.Tensor:
    """Wrap angles to (-pi, pi]."""
    return torch.remainder(angle + math.pi, 2.0 * math.pi) - math.pi


def _first_order_gain(tau: float, dt: float) -> float:
    # Fraction of the error a first-order lag removes in one step of length dt, divided by dt so
    # that it reads as an acceleration gain.
    return (1.0 - math.exp(-dt / tau)) / dt


def step_dynamics(state: DroneState, command: torch.Tensor, params: DynamicsConfig) -> DroneState:
    """Advance ``state`` by one control step of ``params.dt`` under body ``command (N,4)``.

    See the module docstring for the model. Returns a new :class:`DroneState`; ``state`` is not
    modified.
    """
    if params.latency_steps > 0:
        queue = torch.cat([state.cmd_queue, command[:, None, :]], dim=1)
        applied, queue = queue[:, 0], queue[:, 1:]
    else:
        applied, queue = command, state.cmd_queue
    dt = params.dt

    v_cmd = body_to_world(state.yaw, applied[:, :3])
    err = v_cmd - state.vel
    acc_xy = err[:, :2] * _first_order_gain(params.tau_xy, dt)
    acc_z = err[:, 2:] * _first_order_gain(params.tau_z, dt)
    norm_xy = acc_xy.norm(dim=-1, keepdim=True)
    acc_xy = acc_xy * (params.max_acc_xy / norm_xy.clamp_min(1e-9)).clamp(max=1.0)
    acc_z = acc_z.clamp(-params.max_acc_z, params.max_acc_z)
    acc = torch.cat([acc_xy, acc_z], dim=-1)
    vel = state.vel + acc * dt
    pos = state.pos + 0.5 * (state.vel + vel) * dt

    yaw_acc = ((applied[:, 3] - state.yaw_rate) * _first_order_gain(params.tau_yaw, dt)).clamp(
        -params.max_yaw_acc, params.max_yaw_acc
    )
    yaw_rate = state.yaw_rate + yaw_acc * dt
    yaw = wrap_angle(state.yaw + 0.5 * (state.yaw_rate + yaw_rate) * dt)
    return DroneState(pos=pos, vel=vel, acc=acc, yaw=yaw, yaw_rate=yaw_rate, cmd_queue=queue,
                      batch_size=state.batch_size)


def attitude_quat(state: DroneState, tilt: bool) -> torch.Tensor:
    """Body attitude ``(N,4)`` wxyz: yaw only (level body) by default.

    With ``tilt=True`` the body z axis is aligned with the thrust direction ``acc + g e_z`` a
    quadrotor needs for the current acceleration (differential flatness, Mellinger & Kumar 2011)
    while keeping the heading ``yaw``: accelerating forward pitches the nose (and camera) down.
    """
    if not tilt:
        return yaw_quat(state.yaw)
    thrust = state.acc.clone()
    thrust[:, 2] += GRAVITY
    # A free fall (thrust ~ 0) has no defined attitude; keep the body level then.
    z_b = thrust / thrust.norm(dim=-1, keepdim=True).clamp_min(1e-6)
    heading = torch.stack([torch.cos(state.yaw), torch.sin(state.yaw), torch.zeros_like(state.yaw)], -1)
    y_b = torch.linalg.cross(z_b, heading, dim=-1)
    y_b = y_b / y_b.norm(dim=-1, keepdim=True).clamp_min(1e-9)
    x_b = torch.linalg.cross(y_b, z_b, dim=-1)
    return matrix_to_quat(torch.stack([x_b, y_b, z_b], dim=-1))
