"""Gradient-based B-spline trajectory optimisation, the core of EGO-Planner (Zhou et al., "EGO-
Planner: An ESDF-free Gradient-based Local Planner for Quadrotors", RA-L 2021) and of
FAST-Planner's back end (Zhou et al., "Robust and Efficient Quadrotor Trajectory Generation for
Fast Autonomous Flight", RA-L 2019), batched over envs with torch autograd.

The first three control points are fixed by the current position, velocity and acceleration
(:func:`sacfae.planners.bspline.start_points`); the others move to minimise

    J = w_s J_smooth + w_c J_collision + w_f J_feasibility + w_g J_goal + w_r J_reference + w_z J_altitude

- ``J_smooth``: squared acceleration control points (EGO-Planner's elastic-band smoothness);
- ``J_collision``: ``sum max(0, d_safe - d(p))^2`` over points sampled along the curve, ``d`` the
  map's signed distance field (differentiable in ``p``). EGO-Planner gets this gradient from
  A*-guided obstacle anchors because it keeps no ESDF; this implementation keeps a windowed ESDF
  (``OccupancyMap``), as FAST-Planner does, so the gradient comes straight from the field;
- ``J_feasibility``: ``sum max(0, |v| - v_max)^2 + max(0, |a| - a_max)^2`` on the velocity and
  acceleration control points (which bound the curve's, by the convex-hull property);
- ``J_goal``: squared distance of the last control point to the local goal (EGO-Planner fixes it
  there; a soft end lets the optimiser pull it out of an obstacle);
- ``J_reference``: squared distance of the control points to a reference path (FAST-Planner's
  front-end path; zero weight for EGO);
- ``J_altitude``: squared violation of the flight volume's floor and ceiling (the task's crash rule).

Adam on the free control points for ``iterations`` steps.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from .bspline import acceleration_points, evaluate, velocity_points

__all__ = ["OptimizerConfig", "optimize"]


@dataclass(frozen=True)
class OptimizerConfig:
    """Weights and limits of :func:`optimize` (defaults: this project's tuning, stated in REPRODUCTION.md)."""

    safety: float = 0.8
    """Keep this clearance (m) from obstacles: the crash distance 0.3 m + margin for map noise."""
    w_smooth: float = 0.02
    w_collision: float = 20.0
    w_feasibility: float = 2.0
    w_goal: float = 0.5
    w_reference: float = 0.0
    w_altitude: float = 20.0
    v_max: float = 2.5
    """Speed limit (m/s) of the trajectory (the commands allow 3 m/s forward)."""
    a_max: float = 4.0
    """Acceleration limit (m/s²) (the drone's horizontal limit is 6 m/s²)."""
    z_limits: tuple[float, float] = (0.8, 4.5)
    """Altitude band (m) the trajectory keeps inside (crash below 0.3 m / above 5 m)."""
    samples: int = 4
    """Collision points per curve segment."""
    iterations: int = 40
    lr: float = 0.08
    """Adam step (m) on the control points."""


def optimize(start: torch.Tensor, init: torch.Tensor, goal: torch.Tensor, distance, dt: float,
             config: OptimizerConfig, reference: torch.Tensor | None = None) -> torch.Tensor:
    """Optimised control points ``(N, M, 3)``: ``start (N, 3, 3)`` fixed, ``init (N, M - 3, 3)``
    the free points' initial values, ``goal (N, 3)`` the local goal, ``distance(points (N, P, 3))
    -> (N, P)`` the signed distance field, ``reference (N, M - 3, 3)`` a path to stay near."""
    cfg = config
    free = init.detach().clone().requires_grad_(True)
    opt = torch.optim.Adam([free], lr=cfg.lr)
    m = start.shape[1] + free.shape[1]
    t = torch.linspace(0.0, (m - 3) * dt, (m - 3) * cfg.samples + 1, device=start.device)[1:]
    lo, hi = cfg.z_limits
    with torch.enable_grad():
        for _ in range(cfg.iterations):
            control = torch.cat([start, free], 1)
            points = evaluate(control, dt, t)
            d = distance(points)
            collision = (cfg.safety - d).clamp(min=0).pow(2).sum(1)
            smooth = acceleration_points(control, dt).pow(2).sum((1, 2)) * dt ** 3
            v = velocity_points(control, dt).norm(dim=-1)
            a = acceleration_points(control, dt).norm(dim=-1)
            feasible = (v - cfg.v_max).clamp(min=0).pow(2).sum(1) + (a - cfg.a_max).clamp(min=0).pow(2).sum(1)
            end = (control[:, -1] - goal).pow(2).sum(-1)
            z = points[..., 2]
            altitude = ((lo - z).clamp(min=0).pow(2) + (z - hi).clamp(min=0).pow(2)).sum(1)
            total = (cfg.w_smooth * smooth + cfg.w_collision * collision + cfg.w_feasibility * feasible
                     + cfg.w_goal * end + cfg.w_altitude * altitude)
            if reference is not None and cfg.w_reference > 0:
                total = total + cfg.w_reference * (free - reference).pow(2).sum((1, 2))
            opt.zero_grad(set_to_none=True)
            total.sum().backward()
            opt.step()
    return torch.cat([start, free.detach()], 1)
