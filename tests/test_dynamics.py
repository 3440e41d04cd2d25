"""Dynamics (envs/dynamics.py): action mapping, first-order tracking, limits, yaw, latency, tilt."""

import math

import pytest
import torch

from sacfae.envs.dynamics import (
    DroneState,
    DynamicsConfig,
    command_to_action,
    action_to_command,
    attitude_quat,
    body_to_world,
    step_dynamics,
    world_to_body,
)
from sacfae.envs.geometry import quat_rotate, yaw_quat


def params(**overrides):
    base = dict(dt=0.05, action_scale=1.0, vx_range=(-0.6, 3.0), vy_max=2.0, vz_max=2.0,
                yaw_rate_max=1.6, tau_xy=0.3, tau_z=0.3, tau_yaw=0.2, max_acc_xy=100.0,
                max_acc_z=100.0, max_yaw_acc=100.0, latency_steps=0)
    base.update(overrides)
    return DynamicsConfig(**base)


def rest(n=1, yaw=0.0, latency=0):
    return DroneState.at_rest(torch.zeros(n, 3), torch.full((n,), yaw), latency)


def test_action_mapping_paper_ranges():
    a = torch.tensor([[-1.0, -1.0, -1.0, -1.0], [1.0, 1.0, 1.0, 1.0], [0.0, 0.5, -0.25, 0.5]])
    cmd = action_to_command(a, params())
    expected = torch.tensor([[-0.6, -2.0, -2.0, -1.6], [3.0, 2.0, 2.0, 1.6], [1.2, 1.0, -0.5, 0.8]])
    torch.testing.assert_close(cmd, expected)
    # k scales every range (paper: k * 3 * [-0.2, 1.0]).
    torch.testing.assert_close(action_to_command(a, params(action_scale=2.0)), 2 * expected)


def test_first_order_tracking_matches_exponential():
    p = params()
    s = rest()
    cmd = torch.tensor([[2.0, -1.0, 0.5, 0.0]])
    for _ in range(10):
        s = step_dynamics(s, cmd, p)
    frac = 1 - math.exp(-10 * 0.05 / 0.3)
    torch.testing.assert_close(s.vel, cmd[:, :3] * frac)


def test_horizontal_and_vertical_acceleration_limits():
    p = params(tau_xy=0.01, tau_z=0.01, max_acc_xy=4.0, max_acc_z=2.0)
    s = rest()
    cmd = torch.tensor([[3.0, 2.0, 2.0, 0.0]])
    s = step_dynamics(s, cmd, p)
    torch.testing.assert_close(s.acc[:, :2].norm(dim=-1), torch.tensor([4.0]))
    # The horizontal limit keeps the direction of the commanded change.
    torch.testing.assert_close(s.acc[:, :2] / 4.0, torch.tensor([[3.0, 2.0]]) / math.sqrt(13.0))
    torch.testing.assert_close(s.acc[:, 2], torch.tensor([2.0]))
    torch.testing.assert_close(s.vel, s.acc * 0.05)
    # Trapezoid: p = a dt^2 / 2 from rest.
    torch.testing.assert_close(s.pos, 0.5 * s.acc * 0.05**2)


def test_body_command_rotates_with_yaw():
    p = params(tau_xy=1e-3)
    s = rest(yaw=math.pi / 2)
    s = step_dynamics(s, torch.tensor([[1.0, 0.0, 0.0, 0.0]]), p)
    torch.testing.assert_close(s.vel, torch.tensor([[0.0, 1.0, 0.0]]), atol=1e-6, rtol=0)
    v = torch.randn(5, 3)
    yaw = torch.randn(5)
    torch.testing.assert_close(world_to_body(yaw, body_to_world(yaw, v)), v)
    torch.testing.assert_close(body_to_world(yaw, v), quat_rotate(yaw_quat(yaw), v))


def test_yaw_integration_and_wrap():
    p = params(tau_yaw=1e-4)
    s = rest(yaw=3.0)
    cmd = torch.tensor([[0.0, 0.0, 0.0, 1.6]])
    for _ in range(4):
        s = step_dynamics(s, cmd, p)
    # Rate jumps to 1.6 in the first step (trapezoid gives half of it), then constant.
    expected = 3.0 + 0.05 * (0.8 + 3 * 1.6)
    expected = (expected + math.pi) % (2 * math.pi) - math.pi
    torch.testing.assert_close(s.yaw, torch.tensor([expected]))
    torch.testing.assert_close(s.yaw_rate, torch.tensor([1.6]))
    # Yaw acceleration limit.
    s = step_dynamics(rest(), cmd, params(tau_yaw=1e-4, max_yaw_acc=2.0))
    torch.testing.assert_close(s.yaw_rate, torch.tensor([0.1]))


def test_command_latency_delays_by_steps():
    p = params(latency_steps=2, tau_xy=1e-4)
    s = rest(latency=2)
    cmd = torch.tensor([[3.0, 0.0, 0.0, 0.0]])
    for _ in range(2):
        s = step_dynamics(s, cmd, p)
        torch.testing.assert_close(s.vel, torch.zeros(1, 3))
    s = step_dynamics(s, cmd, p)
    torch.testing.assert_close(s.vel[:, 0], torch.tensor([3.0]))


def test_tilt_pitches_camera_down_when_accelerating_forward():
    s = rest(yaw=0.7)
    torch.testing.assert_close(attitude_quat(s, tilt=True), yaw_quat(s.yaw), atol=1e-6, rtol=0)
    s.acc = 9.81 * torch.tensor([[math.cos(0.7), math.sin(0.7), 0.0]])  # forward: 45 degree pitch
    q = attitude_quat(s, tilt=True)
    axis = quat_rotate(q, torch.tensor([[1.0, 0.0, 0.0]]))
    expected = torch.tensor([[math.cos(0.7), math.sin(0.7), -1.0]]) / math.sqrt(2.0)
    torch.testing.assert_close(axis, expected, atol=1e-5, rtol=0)


def test_torch_where_selects_per_env():
    a, b = rest(3), DroneState.at_rest(torch.ones(3, 3), torch.ones(3), 0)
    out = torch.where(torch.tensor([True, False, True]), b, a)  # DroneState is a tensorclass
    assert isinstance(out, DroneState) and out.batch_size == (3,)
    torch.testing.assert_close(out.pos[:, 0], torch.tensor([1.0, 0.0, 1.0]))
    torch.testing.assert_close(out.yaw, torch.tensor([1.0, 0.0, 1.0]))


def test_bad_parameters_rejected():
    with pytest.raises(ValueError, match="tau_xy"):
        params(tau_xy=0.0)
    with pytest.raises(ValueError, match="vx_range"):
        params(vx_range=(1.0, -1.0))
    with pytest.raises(ValueError, match="latency_steps"):
        params(latency_steps=-1)


def test_command_to_action_inverts_the_action_map():
    a = torch.rand(64, 4, generator=torch.Generator().manual_seed(0)) * 2 - 1
    for k in (1.0, 0.5):
        p = params(action_scale=k)
        torch.testing.assert_close(command_to_action(action_to_command(a, p), p), a, atol=1e-6, rtol=0)
    # Commands beyond the ranges are clamped into [-1, 1].
    huge = torch.tensor([[10.0, -10.0, 10.0, -10.0]])
    assert command_to_action(huge, params()).abs().max() == 1.0
