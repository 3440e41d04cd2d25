"""Geometry -> world-frame triangles ``(T, 3, 3)`` (torch, vectorised over geoms).

Used by :class:`sacfae.envs.Scene` for height fields (the only use on the render path: meshes
come as triangles already) and by ``recipes/bench_render.py`` for the Aerial-Gym-style baseline,
which renders every primitive as a triangle mesh.

Height fields follow MuJoCo's solid exactly as ``mj_rayHfield`` sees it: the elevation surface
(two triangles per grid cell with MuJoCo's diagonal), four side walls from the base bottom
``z = -size[3]`` up to the boundary elevation profile, the bottom face, and the (internal) top
face of the base box, which ``mj_rayHfield`` reports for rays starting inside the base.
"""

from __future__ import annotations

import math

import numpy as np
import torch

from .geometry import GeomType


def hfield_triangles(size, nrow: int, ncol: int, data) -> np.ndarray:
    """Local-frame triangles ``(T, 3, 3)`` of a MuJoCo height field.

    ``size`` = MuJoCo ``hfield_size`` (x half-extent, y half-extent, elevation scale, base depth);
    ``data`` = ``hfield_data`` (``nrow * ncol``, row-major, row index along y), elevation
    ``data * size[2]``.
    """
    sx, sy, sz, base = (float(v) for v in size)
    h = np.asarray(data, dtype=np.float64).reshape(nrow, ncol) * sz
    xs = np.linspace(-sx, sx, ncol)
    ys = np.linspace(-sy, sy, nrow)
    X, Y = np.meshgrid(xs, ys)  # (nrow, ncol), [r, c]
    V = np.stack([X, Y, h], axis=-1)
    a, b = V[:-1, :-1], V[1:, 1:]  # (r, c), (r+1, c+1): MuJoCo's shared diagonal
    c1, c2 = V[:-1, 1:], V[1:, :-1]  # (r, c+1), (r+1, c)
    tris = [np.stack([a, b, c1], -2).reshape(-1, 3, 3), np.stack([a, b, c2], -2).reshape(-1, 3, 3)]
    # Side walls: each boundary segment (p, q) gives the quad p, q, q_base, p_base.
    for edge in (V[0, :], V[-1, :], V[:, 0], V[:, -1]):
        p, q = edge[:-1], edge[1:]
        pb, qb = p.copy(), q.copy()
        pb[:, 2] = -base
        qb[:, 2] = -base
        tris += [np.stack([p, q, qb], 1), np.stack([p, qb, pb], 1)]
    corners = np.array([[-sx, -sy, -base], [sx, -sy, -base], [sx, sy, -base], [-sx, sy, -base]])
    tris.append(np.stack([corners[[0, 1, 2]], corners[[0, 2, 3]]]))
    # The top face of MuJoCo's base box (z = 0): hidden under the elevation surface from outside,
    # but mj_rayHfield reports it as the exit of a ray that starts inside the base box.
    corners[:, 2] = 0.0
    tris.append(np.stack([corners[[0, 1, 2]], corners[[0, 2, 3]]]))
    return np.concatenate(tris, 0)


def _uv_sphere(n_lat: int, n_lon: int) -> torch.Tensor:
    """Unit sphere triangles ``(T, 3, 3)``; latitude bands are split exactly at the equator."""
    th = torch.linspace(0, math.pi, n_lat + 1, dtype=torch.float64)
    ph = torch.linspace(0, 2 * math.pi, n_lon + 1, dtype=torch.float64)
    P = torch.stack([th.sin()[:, None] * ph.cos()[None], th.sin()[:, None] * ph.sin()[None],
                     th.cos()[:, None].expand(-1, n_lon + 1)], -1)
    a, b, c, d = P[:-1, :-1], P[:-1, 1:], P[1:, 1:], P[1:, :-1]
    tris = torch.cat([torch.stack([a, b, c], -2).reshape(-1, 3, 3), torch.stack([a, c, d], -2).reshape(-1, 3, 3)])
    area = torch.linalg.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]).norm(dim=-1)
    return tris[area > 1e-9]  # the pole bands' degenerate halves


def _unit_cylinder(n: int) -> torch.Tensor:
    """Cylinder of radius 1, z in [-1, 1]: side quads and two fan caps."""
    ph = torch.linspace(0, 2 * math.pi, n + 1, dtype=torch.float64)
    ring = torch.stack([ph.cos(), ph.sin(), torch.zeros_like(ph)], -1)
    up, dn = ring + torch.tensor([0, 0, 1.0], dtype=torch.float64), ring - torch.tensor([0, 0, 1.0], dtype=torch.float64)
    side = torch.cat([torch.stack([dn[:-1], dn[1:], up[1:]], 1), torch.stack([dn[:-1], up[1:], up[:-1]], 1)])
    top_c = torch.tensor([0, 0, 1.0], dtype=torch.float64).expand(n, 3)
    caps = torch.cat([torch.stack([top_c, up[:-1], up[1:]], 1), torch.stack([-top_c, dn[1:], dn[:-1]], 1)])
    return torch.cat([side, caps])


def _unit_box() -> torch.Tensor:
    c = torch.tensor([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=torch.float64)
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
             (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    return c[torch.tensor(faces)]


def primitive_triangles(geom_type: torch.Tensor, geom_pos: torch.Tensor, geom_rot: torch.Tensor,
                        geom_size: torch.Tensor, segments: int = 16) -> tuple[torch.Tensor, torch.Tensor]:
    """Tessellate analytic geoms ``(M,)`` into world triangles; returns (tris (T,3,3), geom index (T,)).

    Spheres, ellipsoids and capsules use a UV sphere of ``segments`` longitudes and
    ``segments // 2`` latitudes (capsule hemispheres shifted by ±half-length), cylinders a
    ``segments``-gon prism, boxes 12 triangles. Planes and padding are skipped. The facets are
    inscribed, so depth errors are of order ``r (1 - cos(pi / segments))``.
    """
    dev = geom_pos.device
    sphere = _uv_sphere(2 * max(1, segments // 4), segments)  # even: a ring on the equator
    cyl = _unit_cylinder(segments)
    capsule = torch.cat([sphere, cyl[: 2 * segments]])  # hemispheres + the round side
    templates = {GeomType.SPHERE: sphere, GeomType.ELLIPSOID: sphere, GeomType.CAPSULE: capsule,
                 GeomType.CYLINDER: _unit_cylinder(segments), GeomType.BOX: _unit_box()}
    out_tris, out_idx = [], []
    for code, tmpl in templates.items():
        idx = torch.nonzero(geom_type == code).flatten()
        if idx.numel() == 0:
            continue
        t = tmpl.to(dev, torch.float32)[None]  # (1, K, 3, 3)
        s = geom_size[idx].float()[:, None, None, :]  # (M, 1, 1, 3)
        if code == GeomType.SPHERE:
            local = t * s[..., :1]
        elif code in (GeomType.ELLIPSOID, GeomType.BOX):
            local = t * s
        elif code == GeomType.CYLINDER:
            local = t * torch.cat([s[..., :1], s[..., :1], s[..., 1:2]], -1)
        else:  # capsule: each hemisphere triangle moves by ±size[1] along z, the side stretches
            n_sph = sphere.shape[0]
            hemi = torch.sign(t[:, :n_sph].mean(-2, keepdim=True)[..., 2:3])  # (1, K, 1, 1)
            zero = torch.zeros_like(s[..., :2])
            caps = t[:, :n_sph] * s[..., :1] + hemi * torch.cat([zero, s[..., 1:2]], -1)
            side = t[:, n_sph:] * torch.cat([s[..., :1], s[..., :1], s[..., 1:2]], -1)
            local = torch.cat([caps, side], 1)
        world = torch.einsum("mij,mkvj->mkvi", geom_rot[idx].float(), local) + geom_pos[idx].float()[:, None, None]
        out_tris.append(world.reshape(-1, 3, 3))
        out_idx.append(idx.repeat_interleave(tmpl.shape[0]))
    if not out_tris:
        return torch.zeros(0, 3, 3, device=dev), torch.zeros(0, dtype=torch.long, device=dev)
    return torch.cat(out_tris), torch.cat(out_idx)
