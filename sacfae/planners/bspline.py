"""Uniform cubic B-splines (the trajectory representation of EGO-Planner and FAST-Planner), batched.

Control points ``Q (N, M, 3)`` with knot interval ``dt``; the curve has ``M - 3`` segments, so it
lasts ``(M - 3) * dt``. On segment ``i`` at ``s in [0, 1)`` (basis matrix of the uniform cubic
B-spline; Qin 2000, "General matrix representations for B-splines")::

    p(s)  = [1, s, s^2, s^3] B [Q_i, Q_{i+1}, Q_{i+2}, Q_{i+3}]^T / 6
    B     = [[1, 4, 1, 0], [-3, 0, 3, 0], [3, -6, 3, 0], [-1, 3, -3, 1]]

Derivatives of the control polygon bound those of the curve (the convex-hull property the
planners' feasibility costs rely on): velocity control points ``(Q_{i+1} - Q_i) / dt`` and
acceleration control points ``(Q_{i+2} - 2 Q_{i+1} + Q_i) / dt^2``.
"""

from __future__ import annotations

import torch

__all__ = ["BASIS", "evaluate", "start_points", "velocity_points", "acceleration_points"]

BASIS = torch.tensor([[1.0, 4.0, 1.0, 0.0], [-3.0, 0.0, 3.0, 0.0], [3.0, -6.0, 3.0, 0.0],
                      [-1.0, 3.0, -3.0, 1.0]]) / 6.0


def evaluate(control: torch.Tensor, dt: float, t: torch.Tensor, derivative: int = 0) -> torch.Tensor:
    """Position (``derivative=0``), velocity (1) or acceleration (2) ``(N, T, 3)`` at times
    ``t (N, T)`` or ``(T,)`` seconds from the curve's start (clamped to its duration)."""
    n, m, _ = control.shape
    segments = m - 3
    if segments < 1:
        raise ValueError(f"a cubic B-spline needs >= 4 control points, got {m}")
    t = t.expand(n, -1) if t.dim() == 1 else t
    u = (t / dt).clamp(0.0, segments - 1e-6)
    i = u.floor().long()
    s = u - i
    ones, zeros = torch.ones_like(s), torch.zeros_like(s)
    if derivative == 0:
        powers = torch.stack([ones, s, s * s, s * s * s], -1)
    elif derivative == 1:
        powers = torch.stack([zeros, ones, 2 * s, 3 * s * s], -1) / dt
    elif derivative == 2:
        powers = torch.stack([zeros, zeros, 2 * ones, 6 * s], -1) / dt ** 2
    else:
        raise ValueError(f"derivative must be 0, 1 or 2, got {derivative}")
    weights = powers @ BASIS.to(control)  # (N, T, 4)
    idx = i[..., None] + torch.arange(4, device=control.device)  # (N, T, 4)
    points = torch.gather(control[:, None].expand(n, idx.shape[1], m, 3), 2, idx[..., None].expand(*idx.shape, 3))
    return (weights[..., None] * points).sum(2)


def start_points(pos: torch.Tensor, vel: torch.Tensor, acc: torch.Tensor, dt: float) -> torch.Tensor:
    """The first three control points ``(N, 3, 3)`` whose curve starts at ``pos`` with ``vel``
    and ``acc`` (so a replanned trajectory continues the current motion)."""
    q1 = pos - acc * dt * dt / 6.0
    total = acc * dt * dt + 2.0 * q1  # Q0 + Q2
    diff = 2.0 * dt * vel  # Q2 - Q0
    return torch.stack([(total - diff) / 2.0, q1, (total + diff) / 2.0], 1)


def velocity_points(control: torch.Tensor, dt: float) -> torch.Tensor:
    return (control[:, 1:] - control[:, :-1]) / dt


def acceleration_points(control: torch.Tensor, dt: float) -> torch.Tensor:
    return (control[:, 2:] - 2 * control[:, 1:-1] + control[:, :-2]) / dt ** 2
