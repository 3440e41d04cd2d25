"""Top-down footprints of geoms: the outline of each geom's vertical projection (numpy only).

Used by every top-down plot (evaluation trajectories, ``recipes/fly.py``, ``recipes/render_demo.py``).
A footprint is the support polygon of points on the geom's surface, in angular order: exact for
boxes, sampled (48 directions) for round primitives; all primitives are convex, so their
projection is too. Meshes and height fields are drawn from their triangles; planes (the ground)
have none. Each footprint comes with the geom's height range, so a plot can tell the obstacles in
the flight band from canopies above and rocks below.
"""

from __future__ import annotations

import numpy as np

from .geometry import GeomType

__all__ = ["footprints"]

_DIRECTIONS = 48  # support directions of a footprint polygon


def _unit_sphere(n_az: int = 24, n_el: int = 11) -> np.ndarray:
    az = np.linspace(0, 2 * np.pi, n_az, endpoint=False)
    el = np.linspace(-np.pi / 2, np.pi / 2, n_el)
    a, e = np.meshgrid(az, el)
    return np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)


_SPHERE_PTS = _unit_sphere()
_CIRCLE = np.stack([np.cos(np.linspace(0, 2 * np.pi, 48, endpoint=False)),
                    np.sin(np.linspace(0, 2 * np.pi, 48, endpoint=False)), np.zeros(48)], -1)
_CORNERS = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)


def _local_points(kind: int, size: np.ndarray) -> np.ndarray | None:
    """Points on the surface of one geom in its own frame (MuJoCo size semantics)."""
    if kind == GeomType.SPHERE:
        return _SPHERE_PTS * size[0]
    if kind == GeomType.ELLIPSOID:
        return _SPHERE_PTS * size[:3]
    if kind == GeomType.CAPSULE:  # radius size[0], half-length size[1] along local z
        pts = _SPHERE_PTS * size[0]
        return np.concatenate([pts + [0, 0, size[1]], pts - [0, 0, size[1]]])
    if kind == GeomType.CYLINDER:
        ring = _CIRCLE * size[0]
        return np.concatenate([ring + [0, 0, size[1]], ring - [0, 0, size[1]]])
    if kind == GeomType.BOX:
        return _CORNERS * size[:3]
    return None  # planes (the ground), meshes and height fields (drawn from triangles), none


def footprints(forest: dict[str, np.ndarray]) -> list[tuple[np.ndarray, float, float]]:
    """``(polygon (K, 2), z_min, z_max)`` for every drawable geom of one env's geometry
    (``geom_type``, ``geom_pos``, ``geom_rot``, ``geom_size`` of one env, and optionally
    ``triangles (T, 3, 3)``), in the order of the geoms, then the triangles."""
    out = []
    directions = np.stack([np.cos(np.linspace(0, 2 * np.pi, _DIRECTIONS, endpoint=False)),
                           np.sin(np.linspace(0, 2 * np.pi, _DIRECTIONS, endpoint=False))], -1)
    for kind, pos, rot, size in zip(forest["geom_type"], forest["geom_pos"], forest["geom_rot"],
                                    forest["geom_size"]):
        local = _local_points(int(kind), np.asarray(size, dtype=float))
        if local is None:
            continue
        world = np.asarray(pos, dtype=float) + local @ np.asarray(rot, dtype=float).T
        xy = world[:, :2]
        support = xy[np.argmax(xy @ directions.T, axis=0)]  # (directions, 2), in angular order
        # Neighbouring directions often share a support point (box corners): drop repeats,
        # the wrap-around one included.
        keep = np.any(np.abs(support - np.roll(support, 1, axis=0)) > 1e-9, axis=1)
        keep[0] |= not keep.any()
        out.append((support[keep], float(world[:, 2].min()), float(world[:, 2].max())))
    triangles = forest.get("triangles")
    if triangles is not None:
        for tri in np.asarray(triangles, dtype=float):
            out.append((tri[:, :2], float(tri[:, 2].min()), float(tri[:, 2].max())))
    return out
