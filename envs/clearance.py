"""Clearance query kernel: distance from a point per env to the nearest obstacle surface (docs/DESIGN.md §3).

Used by :meth:`sacfae.envs.Scene.clearance` for crash checks. Same discipline and acceleration
structures as ``envs/render.py``: the analytic geoms are found through the env's subtree of the
grouped ``wp.Bvh`` with an AABB query of half-side ``max_dist`` (so a forest's few hundred geoms
per env cost a handful of exact tests), planes through the per-env plane list, triangles through
the grouped triangle ``wp.Bvh``. Distances are exact per type (ellipsoids by bisection), signed
for analytic geoms and planes (negative inside / below), unsigned for triangles, and capped at
``max_dist`` ("nothing within max_dist").
"""

from __future__ import annotations

import warp as wp

from .geometry import GeomType
from .render import torch_stream

# ---------------------------------------------------------------- distance maths


@wp.func
def _ellipsoid_distance(p: wp.vec3, e: wp.vec3) -> float:
    """Signed distance from local point p to the ellipsoid with semi-axes e.

    Closest point x_i = e_i² p_i / (t + e_i²) where t solves Σ (e_i p_i / (t + e_i²))² = 1
    (Eberly, "Distance from a point to an ellipse, an ellipsoid, ..."), found by 60 bisection
    steps: exact to float precision outside; inside, t ∈ (−min e², 0) and the result is exact
    unless p lies on the plane through the shortest axis (then it is a bound, still negative).
    """
    y = wp.vec3(wp.abs(p[0]), wp.abs(p[1]), wp.abs(p[2]))
    f0 = (y[0] / e[0]) * (y[0] / e[0]) + (y[1] / e[1]) * (y[1] / e[1]) + (y[2] / e[2]) * (y[2] / e[2])
    emin2 = wp.min(wp.min(e[0] * e[0], e[1] * e[1]), e[2] * e[2])
    emax = wp.max(wp.max(e[0], e[1]), e[2])
    lo = float(0.0)
    hi = float(0.0)
    if f0 >= 1.0:
        hi = emax * wp.length(y)
    else:
        lo = -emin2
    for _ in range(60):
        t = 0.5 * (lo + hi)
        f = float(0.0)
        for i in range(3):
            q = e[i] * y[i] / wp.max(t + e[i] * e[i], 1.0e-20)
            f += q * q
        if f > 1.0:
            lo = t
        else:
            hi = t
    t = 0.5 * (lo + hi)
    x = wp.vec3(0.0)
    for i in range(3):
        x[i] = e[i] * e[i] * y[i] / wp.max(t + e[i] * e[i], 1.0e-20)
    dist = wp.length(x - y)
    if f0 < 1.0:
        return -dist
    return dist


@wp.func
def geom_distance(gtype: int, pos: wp.vec3, rot: wp.mat33, size: wp.vec3, p: wp.vec3) -> float:
    """Signed distance from world point p to a geom's surface (negative inside).

    Planes are half-spaces (their finite render extent is ignored, as in MuJoCo collisions).
    """
    lp = wp.transpose(rot) * (p - pos)
    if gtype == GeomType.PLANE:
        return lp[2]
    if gtype == GeomType.SPHERE:
        return wp.length(lp) - size[0]
    if gtype == GeomType.CAPSULE:
        z = wp.clamp(lp[2], -size[1], size[1])
        return wp.length(wp.vec3(lp[0], lp[1], lp[2] - z)) - size[0]
    if gtype == GeomType.CYLINDER:
        dr = wp.sqrt(lp[0] * lp[0] + lp[1] * lp[1]) - size[0]
        dz = wp.abs(lp[2]) - size[1]
        outside = wp.sqrt(wp.max(dr, 0.0) * wp.max(dr, 0.0) + wp.max(dz, 0.0) * wp.max(dz, 0.0))
        return outside + wp.min(wp.max(dr, dz), 0.0)
    if gtype == GeomType.BOX:
        q = wp.vec3(wp.abs(lp[0]) - size[0], wp.abs(lp[1]) - size[1], wp.abs(lp[2]) - size[2])
        qp = wp.vec3(wp.max(q[0], 0.0), wp.max(q[1], 0.0), wp.max(q[2], 0.0))
        return wp.length(qp) + wp.min(wp.max(wp.max(q[0], q[1]), q[2]), 0.0)
    if gtype == GeomType.ELLIPSOID:
        return _ellipsoid_distance(lp, size)
    return 1.0e30


@wp.func
def triangle_distance(p: wp.vec3, a: wp.vec3, b: wp.vec3, c: wp.vec3) -> float:
    """Unsigned distance from p to triangle abc (Ericson, Real-Time Collision Detection 5.1.5)."""
    ab = b - a
    ac = c - a
    ap = p - a
    d1 = wp.dot(ab, ap)
    d2 = wp.dot(ac, ap)
    if d1 <= 0.0 and d2 <= 0.0:
        return wp.length(ap)
    bp = p - b
    d3 = wp.dot(ab, bp)
    d4 = wp.dot(ac, bp)
    if d3 >= 0.0 and d4 <= d3:
        return wp.length(bp)
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        return wp.length(p - (a + ab * (d1 / (d1 - d3))))
    cp = p - c
    d5 = wp.dot(ab, cp)
    d6 = wp.dot(ac, cp)
    if d6 >= 0.0 and d5 <= d6:
        return wp.length(cp)
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        return wp.length(p - (a + ac * (d2 / (d2 - d6))))
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and (d4 - d3) >= 0.0 and (d5 - d6) >= 0.0:
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        return wp.length(p - (b + (c - b) * w))
    denom = 1.0 / (va + vb + vc)
    return wp.length(p - (a + ab * (vb * denom) + ac * (vc * denom)))


# ---------------------------------------------------------------- kernel and launcher


@wp.kernel
def clearance_kernel(
    # In:
    bvh_id: wp.uint64,
    tri_bvh_id: wp.uint64,
    env_root: wp.array2d(dtype=wp.int32),
    tri_verts: wp.array(dtype=wp.vec3),
    geom_type: wp.array(dtype=wp.int32),
    geom_pos: wp.array(dtype=wp.vec3),
    geom_rot: wp.array(dtype=wp.mat33),
    geom_size: wp.array(dtype=wp.vec3),
    plane_idx: wp.array2d(dtype=wp.int32),
    points: wp.array(dtype=wp.vec3),
    max_dist: float,
    # Out:
    clearance: wp.array(dtype=float),
):
    env = wp.tid()
    p = points[env]
    best = max_dist
    for k in range(plane_idx.shape[1]):
        g = plane_idx[env, k]
        if g >= 0:
            best = wp.min(best, geom_distance(GeomType.PLANE, geom_pos[g], geom_rot[g], geom_size[g], p))
    r = wp.vec3(max_dist)
    query = wp.bvh_query_aabb(bvh_id, p - r, p + r, env_root[env, 0])
    i = int(0)
    while wp.bvh_query_next(query, i):
        gt = geom_type[i]
        if gt >= GeomType.SPHERE and gt <= GeomType.BOX:
            best = wp.min(best, geom_distance(gt, geom_pos[i], geom_rot[i], geom_size[i], p))
    if env_root[env, 2] >= 0:
        tq = wp.bvh_query_aabb(tri_bvh_id, p - r, p + r, env_root[env, 2])
        j = int(0)
        while wp.bvh_query_next(tq, j):
            best = wp.min(best, triangle_distance(p, tri_verts[3 * j], tri_verts[3 * j + 1], tri_verts[3 * j + 2]))
    clearance[env] = best



def launch_clearance(scene, points: wp.array, max_dist: float, out: wp.array) -> None:
    """Distance from each env's point to the nearest obstacle surface of that env, into ``out``.

    Analytic per geom type (ellipsoids by bisection, see :func:`_ellipsoid_distance`), planes as
    half-spaces, triangles unsigned. Negative inside analytic geoms and below planes. Only geoms
    whose bounding box meets the cube of half-side ``max_dist`` about the point are examined, and
    the result is capped at ``max_dist`` ("nothing within max_dist").
    """
    w = scene.warp
    inputs = [w.bvh.id, w.tri_bvh_id, w.env_root, w.tri_verts, w.geom_type, w.geom_pos, w.geom_rot,
              w.geom_size, w.plane_idx, points, float(max_dist)]
    with torch_stream(w.device):
        wp.launch(clearance_kernel, dim=out.shape[0], inputs=inputs, outputs=[out], device=w.device)
