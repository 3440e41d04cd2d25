"""Kinodynamic search over motion primitives: the front end of the FAST-style planner.

FAST-Planner (Zhou et al., RA-L 2019) searches a hybrid-A* tree of constant-acceleration
primitives on its map. Hybrid A* expands one node at a time per env; here the same primitives are
expanded as a **beam search** batched over envs: from the drone's state ``(p, v)``, every one of
the ``beam`` best nodes is grown by each acceleration of ``{-a, 0, a}^2 x {-a_z, 0, a_z}`` for
``tau`` seconds (velocity clamped to ``v_max``), a node whose segment comes closer than
``safety`` to an obstacle (the map's distance field, sampled along the segment) is discarded,
and the ``beam`` nodes of lowest ``f = g + h`` survive, with ``g`` the elapsed time plus
``rho * |a|^2 * tau`` (FAST-Planner's cost) and ``h`` the straight-line time to the local goal at
``v_max``. After ``depth`` levels the best node's branch is the path. It is a greedy, bounded
version of the hybrid-A* search (no closed set, a fixed horizon), named so in every table.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import torch

__all__ = ["SearchConfig", "kinodynamic_search"]


@dataclass(frozen=True)
class SearchConfig:
    """Parameters of :func:`kinodynamic_search`."""

    tau: float = 0.4
    """Duration (s) of one primitive."""
    depth: int = 7
    """Primitives per path (7 x 0.4 s = 2.8 s ahead; the planners' control_points - 2)."""
    beam: int = 24
    """Nodes kept per env at each level."""
    a_xy: float = 3.0
    """Horizontal acceleration of the primitives (m/s²)."""
    a_z: float = 1.5
    """Vertical acceleration of the primitives (m/s²)."""
    v_max: float = 2.5
    """Speed limit (m/s)."""
    rho: float = 0.05
    """Weight of the control effort against time in g."""
    safety: float = 0.6
    """A segment closer than this (m) to an obstacle is discarded."""
    checks: int = 3
    """Points per segment checked against the distance field."""


def _accelerations(cfg: SearchConfig, device) -> torch.Tensor:
    axes = [(-cfg.a_xy, 0.0, cfg.a_xy), (-cfg.a_xy, 0.0, cfg.a_xy), (-cfg.a_z, 0.0, cfg.a_z)]
    return torch.tensor(list(itertools.product(*axes)), device=device)  # (27, 3)


def kinodynamic_search(pos: torch.Tensor, vel: torch.Tensor, goal: torch.Tensor, distance,
                       config: SearchConfig, z_limits: tuple[float, float]) -> torch.Tensor:
    """Positions ``(N, depth + 1, 3)`` along the best primitive branch from ``pos``/``vel`` toward
    ``goal`` (``(N, 3)`` each); ``distance(points (N, P, 3)) -> (N, P)`` is the signed distance
    field. If every branch of an env is blocked, its least-blocked one is returned."""
    cfg = config
    n, dev = pos.shape[0], pos.device
    acc = _accelerations(cfg, dev)
    k = acc.shape[0]
    p, v = pos[:, None], vel[:, None]  # (N, 1, 3)
    g = torch.zeros(n, 1, device=dev)
    blocked = torch.zeros(n, 1, device=dev)
    history = [p]
    parents = []
    frac = torch.linspace(1.0 / cfg.checks, 1.0, cfg.checks, device=dev)
    lo, hi = z_limits
    for _ in range(cfg.depth):
        b = p.shape[1]
        a = acc[None, None].expand(n, b, k, 3)
        p0, v0 = p[:, :, None], v[:, :, None]
        t = frac[:, None] * cfg.tau  # (C, 1)
        pts = p0[..., None, :] + v0[..., None, :] * t + 0.5 * a[..., None, :] * t * t  # (N, b, k, C, 3)
        d = distance(pts.reshape(n, -1, 3)).reshape(n, b, k, cfg.checks)
        z = pts[..., 2]
        violation = ((cfg.safety - d).clamp(min=0).sum(-1) + (lo - z).clamp(min=0).sum(-1)
                     + (z - hi).clamp(min=0).sum(-1))
        p1 = pts[..., -1, :]
        v1 = v0 + a * cfg.tau
        speed = v1.norm(dim=-1, keepdim=True)
        v1 = v1 * (cfg.v_max / speed.clamp(min=1e-6)).clamp(max=1.0)
        g1 = g[:, :, None] + cfg.tau + cfg.rho * a.pow(2).sum(-1) * cfg.tau
        h = (goal[:, None, None] - p1).norm(dim=-1) / cfg.v_max
        blocked1 = blocked[:, :, None] + violation
        f = g1 + h + 1e3 * blocked1  # blocked branches last, least-blocked first
        f, order = f.reshape(n, -1).topk(min(cfg.beam, b * k), largest=False)
        parent = torch.div(order, k, rounding_mode="floor")
        pick = lambda x: x.reshape(n, b * k, *x.shape[3:]).gather(  # noqa: E731
            1, order.reshape(n, -1, *([1] * (x.dim() - 3))).expand(n, order.shape[1], *x.shape[3:]))
        p, v = pick(p1), pick(v1)
        g, blocked = pick(g1[..., None])[..., 0], pick(blocked1[..., None])[..., 0]
        history.append(p)
        parents.append(parent)
    # Backtrack the best leaf.
    best = torch.zeros(n, dtype=torch.long, device=dev)  # topk sorted: index 0 is the best
    path = [history[-1].gather(1, best[:, None, None].expand(n, 1, 3))[:, 0]]
    for level in range(cfg.depth - 1, -1, -1):
        best = parents[level].gather(1, best[:, None])[:, 0]
        path.append(history[level].gather(1, best[:, None, None].expand(n, 1, 3))[:, 0])
    return torch.stack(path[::-1], 1)
