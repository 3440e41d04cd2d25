"""Scene: the static geometry of N environments on one torch device (docs/DESIGN.md §4).

A scene holds the padded analytic geoms of every env (the scene contract of ``envs/__init__``:
``geom_type (N, G)`` MuJoCo ``mjtGeom`` codes with ``GEOM_NONE`` = -1 padding, ``geom_pos``,
``geom_rot`` = world-from-geom, ``geom_size``, ``geom_rgba``) and the world-frame triangles of
meshes and height fields, plus the Warp acceleration structures the renderer and the clearance
query traverse (see ``envs/render.py``): one grouped ``wp.Bvh`` over the analytic primitives
(group = env), a per-env list of planes (infinite, so outside the BVH), and a grouped
``wp.Mesh`` + triangle ``wp.Bvh`` over the triangles. The Warp arrays are zero-copy views of
the torch tensors.

Mesh and height-field geoms live only in the triangles (their ``geom_type`` slots are not kept):
they are rendered through ``wp.mesh_query_ray`` and written back as one mesh by ``to_mjcf``.

Build one with :meth:`Scene.from_mujoco` (poses after ``mj_forward``: ``geom_xpos`` /
``geom_xmat``), :meth:`Scene.forest` (``envs/forest.py``) or :meth:`Scene.from_geoms`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
import torch
import warp as wp

from . import render
from .clearance import launch_clearance
from .geometry import ANALYTIC_GEOMS, GEOM_NONE, GeomType
from .mujoco_import import UnsupportedGeomError, extract_model_geoms, load_model

__all__ = ["GEOM_NONE", "Scene", "UnsupportedGeomError"]

# Size entries that must be positive per type (planes: 0 = infinite).
_SIZE_USED = {GeomType.SPHERE: 1, GeomType.CAPSULE: 2, GeomType.CYLINDER: 2,
              GeomType.ELLIPSOID: 3, GeomType.BOX: 3}


_BVH_CONSTRUCTORS = (None, "sah", "median", "lbvh")


def _torch_device(device) -> torch.device:
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError) as err:
        raise ValueError(f"device must be 'cpu' or a CUDA device, got {device!r}") from err
    if dev.type == "cuda" and dev.index is None:
        dev = torch.device("cuda", torch.cuda.current_device())
    if dev.type not in ("cpu", "cuda"):
        raise ValueError(f"device must be 'cpu' or a CUDA device, got {device!r}")
    return dev


@dataclass
class WarpScene:
    """Warp handles and zero-copy views the kernels read (flat over envs × geoms)."""

    device: wp.context.Device
    bvh: wp.Bvh
    geom_type: wp.array
    geom_pos: wp.array
    geom_rot: wp.array
    geom_size: wp.array
    geom_lower: wp.array  # world AABBs (the BVH's bounds; the screen bins project them)
    geom_upper: wp.array
    plane_idx: wp.array
    env_has_tri: wp.array
    env_root: wp.array
    tri_verts: wp.array
    mesh: wp.Mesh | None
    mesh_id: int
    tri_bvh: wp.Bvh | None
    tri_bvh_id: int


def geom_aabb(geom_type: torch.Tensor, geom_pos: torch.Tensor, geom_rot: torch.Tensor,
              geom_size: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """World AABBs ``(lower, upper)`` of analytic geoms, shapes ``(N, G, 3)``.

    Planes and padding get a zero-size box at the centroid of their env's other geoms, so
    they neither enlarge the env's BVH subtree nor get visited (the kernels skip them anyway).
    """
    s = geom_size
    axis = geom_rot[..., :, 2].abs()  # world components of the local z axis
    r0 = s[..., :1]
    ext = torch.zeros_like(geom_pos)
    ext = torch.where((geom_type == GeomType.SPHERE)[..., None], r0.expand_as(ext), ext)
    ext = torch.where((geom_type == GeomType.CAPSULE)[..., None], axis * s[..., 1:2] + r0, ext)
    cyl = axis * s[..., 1:2] + r0 * (1.0 - axis * axis).clamp_min(0.0).sqrt()
    ext = torch.where((geom_type == GeomType.CYLINDER)[..., None], cyl, ext)
    box = (geom_rot.abs() * s[..., None, :]).sum(-1)
    ext = torch.where((geom_type == GeomType.BOX)[..., None], box, ext)
    ell = ((geom_rot * s[..., None, :]) ** 2).sum(-1).sqrt()
    ext = torch.where((geom_type == GeomType.ELLIPSOID)[..., None], ell, ext)
    ext = ext * (1.0 + 1e-5) + 1e-6  # float round-off must never cull a true hit
    in_bvh = (geom_type >= GeomType.SPHERE) & (geom_type <= GeomType.BOX)
    count = in_bvh.sum(1, keepdim=True).clamp_min(1)
    anchor = (geom_pos * in_bvh[..., None]).sum(1, keepdim=True) / count[..., None]
    centre = torch.where(in_bvh[..., None], geom_pos, anchor.expand_as(geom_pos))
    ext = torch.where(in_bvh[..., None], ext, 0.0)
    return (centre - ext).contiguous(), (centre + ext).contiguous()


class Scene:
    """Static geometry of ``num_envs`` environments, with the Warp structures that render it.

    Attributes: ``num_envs``, ``device`` (torch), ``geom_type (N, G) int32``, ``geom_pos (N, G, 3)``,
    ``geom_rot (N, G, 3, 3)``, ``geom_size (N, G, 3)``, ``geom_rgba (N, G, 4)`` (float32),
    ``triangles (T, 3, 3)`` world-frame vertices with ``triangle_env (T,)``, ``version``
    (incremented whenever Warp buffers are reallocated, so captured CUDA graphs know to refresh).

    ``bvh_constructor`` (keyword, every constructor): Warp's BVH builder, None = Warp's default
    (CPU "sah", CUDA "lbvh"). "sah"/"median" on CUDA build on the host and copy the tree over
    (slower builds, possibly faster queries); ``set_geoms`` then builds a new tree instead of
    rebuilding in place (Warp rebuilds CUDA trees in place with "lbvh" only).
    """

    def __init__(self, geom_type, geom_pos, geom_rot, geom_size, geom_rgba=None, triangles=None,
                 device="cpu", *, bvh_constructor: str | None = None):
        self.device = _torch_device(device)
        if bvh_constructor not in _BVH_CONSTRUCTORS:
            raise ValueError(f"bvh_constructor must be one of {_BVH_CONSTRUCTORS}, got {bvh_constructor!r}")
        self.bvh_constructor = bvh_constructor
        self.version = 0
        types, pos, rot, size, rgba = self._check_geoms(geom_type, geom_pos, geom_rot, geom_size, geom_rgba)
        self.num_envs = types.shape[0]
        self.geom_type, self.geom_pos, self.geom_rot, self.geom_size, self.geom_rgba = types, pos, rot, size, rgba
        self.triangles, self.triangle_env = self._check_triangles(triangles)
        render.init_warp()  # idempotent; Warp must be up before its devices are named
        self._wp_device = wp.device_from_torch(self.device)
        self._build()

    # ------------------------------------------------------------------ constructors

    @classmethod
    def from_geoms(cls, geom_type, geom_pos, geom_rot, geom_size, geom_rgba=None, triangles=None,
                   device="cpu", *, bvh_constructor: str | None = None) -> Scene:
        """Scene from padded geom tensors ``(N, G, ...)`` (the scene contract).

        ``geom_type`` holds plane/sphere/capsule/ellipsoid/cylinder/box codes or ``GEOM_NONE``;
        ``triangles`` is ``None`` or a sequence of N world-frame ``(T_i, 3, 3)`` vertex tensors.
        """
        return cls(geom_type, geom_pos, geom_rot, geom_size, geom_rgba, triangles, device,
                   bvh_constructor=bvh_constructor)

    @classmethod
    def from_mujoco(cls, model, num_envs: int = 1, device="cpu", geomgroup=None, *,
                    bvh_constructor: str | None = None) -> Scene:
        """Scene from MuJoCo: an ``MjModel``, MJCF text, an MJCF path, or a list of those (one per env).

        Poses are MuJoCo's after ``mj_forward`` (``geom_xpos``, ``geom_xmat``). Geoms are dropped
        as ``mj_ray`` drops them: by ``geomgroup`` (6 flags, group ``clip(geom_group, 0, 5)``; None
        keeps all) and when invisible (alpha 0). A kept geom of a type this renderer cannot draw
        (e.g. SDF) raises :class:`UnsupportedGeomError`; exclude it by group to load the rest.
        A single model is replicated over ``num_envs``; a list must have ``num_envs`` entries
        (or ``num_envs`` may be left at 1 to take the list's length).
        """
        if geomgroup is not None:
            geomgroup = np.asarray(geomgroup).astype(bool).ravel()
            if geomgroup.shape != (mujoco.mjNGROUP,):
                raise ValueError(f"geomgroup must have {mujoco.mjNGROUP} entries (one per geom group), "
                                 f"got shape {geomgroup.shape}")
        if isinstance(model, (list, tuple)):
            if num_envs not in (1, len(model)):
                raise ValueError(f"got {len(model)} models for num_envs={num_envs}; pass one model per env")
            parts = [extract_model_geoms(load_model(m), geomgroup) for m in model]
        else:
            if not (isinstance(num_envs, int) and num_envs >= 1):
                raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
            parts = [extract_model_geoms(load_model(model), geomgroup)] * num_envs
        G = max(1, max(p["geom_type"].shape[0] for p in parts))
        N = len(parts)
        types = np.full((N, G), GEOM_NONE, np.int32)
        pos = np.zeros((N, G, 3), np.float32)
        rot = np.tile(np.eye(3, dtype=np.float32), (N, G, 1, 1))
        size = np.zeros((N, G, 3), np.float32)
        rgba = np.zeros((N, G, 4), np.float32)
        for i, p in enumerate(parts):
            k = p["geom_type"].shape[0]
            types[i, :k], pos[i, :k], rot[i, :k] = p["geom_type"], p["geom_pos"], p["geom_rot"]
            size[i, :k], rgba[i, :k] = p["geom_size"], p["geom_rgba"]
        tris = [torch.from_numpy(p["triangles"]) for p in parts]
        return cls(torch.from_numpy(types), torch.from_numpy(pos), torch.from_numpy(rot),
                   torch.from_numpy(size), torch.from_numpy(rgba), tris, device, bvh_constructor=bvh_constructor)

    @classmethod
    def forest(cls, num_envs: int, density: str | float = "medium", seed: int = 0, device="cpu", config=None,
               home_xy=None, goal_xy=None, *, generator: torch.Generator | None = None,
               bvh_constructor: str | None = None) -> Scene:
        """Seeded forests from ``envs/forest.py`` (docs/DESIGN.md §4): ``config`` (a ForestConfig; default one
        of ``density``), drawn from ``generator`` (default a CPU generator seeded with ``seed``), so
        the same seed gives the same forest on every device. The env builds its scene this way."""
        from .forest import generate_forest
        from .forest_config import ForestConfig

        if config is None:
            config = ForestConfig(density=density)  # validates the name or number
        gen = torch.Generator(device="cpu").manual_seed(int(seed)) if generator is None else generator
        g = generate_forest(num_envs, config, gen, device=device, home_xy=home_xy, goal_xy=goal_xy)
        return cls(g["geom_type"], g["geom_pos"], g["geom_rot"], g["geom_size"], g["geom_rgba"], None, device,
                   bvh_constructor=bvh_constructor)

    # ------------------------------------------------------------------ validation

    def _check_geoms(self, geom_type, geom_pos, geom_rot, geom_size, geom_rgba, num_envs=None):
        dev = self.device
        tensors = {"geom_type": geom_type, "geom_pos": geom_pos, "geom_rot": geom_rot, "geom_size": geom_size}
        if geom_rgba is not None:
            tensors["geom_rgba"] = geom_rgba
        out = {}
        for name, t in tensors.items():
            t = torch.as_tensor(t)
            if name == "geom_type":
                if t.dtype.is_floating_point or t.dtype == torch.bool or t.dim() != 2:
                    raise TypeError(f"geom_type must be an integer tensor of shape (N, G), got {t.dtype} "
                                    f"{tuple(t.shape)}")
                out[name] = t.to(dev, torch.int32).contiguous()
            else:
                if not t.dtype.is_floating_point:
                    raise TypeError(f"{name} must be a floating-point tensor, got {t.dtype}")
                out[name] = t.to(dev, torch.float32).contiguous()
        types = out["geom_type"]
        N, G = types.shape
        if N < 1 or G < 1 or (num_envs is not None and N != num_envs):
            raise ValueError(f"geom_type must have shape (N, G) with N, G >= 1"
                             f"{'' if num_envs is None else f' and N = {num_envs}'}, got {tuple(types.shape)}")
        tails = {"geom_pos": (3,), "geom_rot": (3, 3), "geom_size": (3,), "geom_rgba": (4,)}
        for name, tail in tails.items():
            if name in out and tuple(out[name].shape) != (N, G, *tail):
                raise ValueError(f"{name} must have shape {(N, G, *tail)} to match geom_type, "
                                 f"got {tuple(out[name].shape)}")
        if "geom_rgba" not in out:
            out["geom_rgba"] = torch.ones(N, G, 4, device=dev)
        allowed = torch.tensor((GEOM_NONE, *ANALYTIC_GEOMS), device=dev, dtype=torch.int32)
        bad = ~torch.isin(types, allowed)
        if bad.any():
            e, g = (int(v) for v in torch.nonzero(bad)[0])
            raise UnsupportedGeomError(
                f"geom {g} of env {e} has type {int(types[e, g])}; analytic geom tensors accept "
                f"{GEOM_NONE} (GEOM_NONE) and {', '.join(f'{int(c)} ({mujoco.mjtGeom(int(c)).name})' for c in ANALYTIC_GEOMS)}; "
                f"pass meshes and height fields as triangles")
        used = types != GEOM_NONE
        for name in ("geom_pos", "geom_rot", "geom_size"):
            finite = torch.isfinite(out[name]).flatten(2).all(-1)
            if (used & ~finite).any():
                e, g = (int(v) for v in torch.nonzero(used & ~finite)[0])
                raise ValueError(f"{name} of geom {g} in env {e} is not finite: {out[name][e, g].tolist()}")
        for code, n in _SIZE_USED.items():
            bad = (types == code) & (out["geom_size"][..., :n] <= 0).any(-1)
            if bad.any():
                e, g = (int(v) for v in torch.nonzero(bad)[0])
                raise ValueError(f"{mujoco.mjtGeom(code).name} geom {g} of env {e} needs its first {n} "
                                 f"size entries > 0, got {out['geom_size'][e, g].tolist()}")
        return types, out["geom_pos"], out["geom_rot"], out["geom_size"], out["geom_rgba"]

    def _check_triangles(self, triangles):
        N = self.num_envs
        if triangles is None:
            return torch.zeros(0, 3, 3, device=self.device), torch.zeros(0, dtype=torch.int32, device=self.device)
        if len(triangles) != N:
            raise ValueError(f"triangles must be a sequence of {N} (T_i, 3, 3) tensors (one per env), "
                             f"got {len(triangles)}")
        chunks, envs = [], []
        for i, t in enumerate(triangles):
            t = torch.as_tensor(t).to(self.device, torch.float32).reshape(-1, 3, 3) if t is not None else None
            if t is None or t.shape[0] == 0:
                continue
            if not torch.isfinite(t).all():
                raise ValueError(f"triangles of env {i} contain non-finite vertices")
            chunks.append(t)
            envs.append(torch.full((t.shape[0],), i, dtype=torch.int32, device=self.device))
        if not chunks:
            return self._check_triangles(None)
        return torch.cat(chunks).contiguous(), torch.cat(envs).contiguous()

    # ------------------------------------------------------------------ Warp structures

    def _plane_index(self) -> torch.Tensor:
        """(N, P) flat indices (env * G + g) of each env's planes, -1 padded, P >= 1."""
        N, G = self.geom_type.shape
        is_plane = self.geom_type == GeomType.PLANE
        count = is_plane.sum(1, keepdim=True)
        P = max(1, int(count.max()))
        order = torch.argsort((~is_plane).to(torch.int8), dim=1, stable=True)[:, :P]
        flat = order + torch.arange(N, device=self.device)[:, None] * G
        rank = torch.arange(P, device=self.device)[None]
        return torch.where(rank < count, flat, -1).to(torch.int32).contiguous()

    def _build(self) -> None:
        N, G = self.geom_type.shape
        dev = self._wp_device
        self._lowers, self._uppers = (t.view(-1, 3) for t in geom_aabb(self.geom_type, self.geom_pos,
                                                                       self.geom_rot, self.geom_size))
        self._groups = torch.arange(N, device=self.device, dtype=torch.int32).repeat_interleave(G)
        self._plane_idx = self._plane_index()
        with render.torch_stream(dev):  # the bounds were written by torch on its stream
            self._build_structures(dev)

    def _new_bvh(self) -> wp.Bvh:
        return wp.Bvh(wp.from_torch(self._lowers, dtype=wp.vec3), wp.from_torch(self._uppers, dtype=wp.vec3),
                      groups=wp.from_torch(self._groups, dtype=wp.int32), constructor=self.bvh_constructor)

    def _build_structures(self, dev) -> None:
        N = self.num_envs
        vec3 = wp.vec3
        bvh = self._new_bvh()
        T = self.triangles.shape[0]
        self._env_has_tri = torch.zeros(N, dtype=torch.int32, device=self.device)
        mesh = tri_bvh = None
        if T:
            self._env_has_tri[self.triangle_env.long()] = 1
            self._tri_points = self.triangles.view(-1, 3)
            self._tri_index = torch.arange(3 * T, dtype=torch.int32, device=self.device)
            self._tri_lower = self.triangles.amin(1).contiguous()
            self._tri_upper = self.triangles.amax(1).contiguous()
            groups = wp.from_torch(self.triangle_env, dtype=wp.int32)
            mesh = wp.Mesh(points=wp.from_torch(self._tri_points, dtype=vec3),
                           indices=wp.from_torch(self._tri_index, dtype=wp.int32), groups=groups)
            tri_bvh = wp.Bvh(wp.from_torch(self._tri_lower, dtype=vec3), wp.from_torch(self._tri_upper, dtype=vec3),
                             groups=groups)
            tri_verts = wp.from_torch(self._tri_points, dtype=vec3)
        else:
            tri_verts = wp.zeros(3, dtype=vec3, device=dev)
        self._env_root = torch.empty(N, 3, dtype=torch.int32, device=self.device)
        self.warp = WarpScene(
            device=dev, bvh=bvh,
            geom_type=wp.from_torch(self.geom_type.view(-1), dtype=wp.int32),
            geom_pos=wp.from_torch(self.geom_pos.view(-1, 3), dtype=vec3),
            geom_rot=wp.from_torch(self.geom_rot.view(-1, 3, 3), dtype=wp.mat33),
            geom_size=wp.from_torch(self.geom_size.view(-1, 3), dtype=vec3),
            geom_lower=wp.from_torch(self._lowers, dtype=vec3), geom_upper=wp.from_torch(self._uppers, dtype=vec3),
            plane_idx=wp.from_torch(self._plane_idx, dtype=wp.int32),
            env_has_tri=wp.from_torch(self._env_has_tri, dtype=wp.int32),
            env_root=wp.from_torch(self._env_root, dtype=wp.int32),
            tri_verts=tri_verts, mesh=mesh, mesh_id=mesh.id if mesh else 0,
            tri_bvh=tri_bvh, tri_bvh_id=tri_bvh.id if tri_bvh else 0,
        )
        render.launch_group_roots(self, self.warp.env_root)

    # ------------------------------------------------------------------ updates and queries

    def set_geoms(self, env_ids: torch.Tensor, geom_type, geom_pos, geom_rot, geom_size, geom_rgba=None) -> None:
        """Replace the analytic geoms of envs ``env_ids`` (K,) with ``(K, G, ...)`` tensors, same G.

        Vectorised (no loop over envs); the BVH is rebuilt in place from the new bounds, so its
        id (and any CUDA graph holding it) stays valid. Triangles are left as they are, and so are
        the colours when ``geom_rgba`` is None. Validation reads a few flags back to the host
        (a sync on CUDA): call it at resets, not every step.
        """
        env_ids = torch.as_tensor(env_ids, device=self.device)
        if env_ids.dtype.is_floating_point or env_ids.dtype == torch.bool or env_ids.dim() != 1:
            raise TypeError(f"env_ids must be a 1-D integer tensor, got {env_ids.dtype} {tuple(env_ids.shape)}")
        env_ids = env_ids.long()
        if env_ids.numel() and (env_ids.min() < 0 or env_ids.max() >= self.num_envs):
            raise IndexError(f"env_ids must lie in [0, {self.num_envs}), got {env_ids.tolist()}")
        K = env_ids.numel()
        types, pos, rot, size, rgba = self._check_geoms(geom_type, geom_pos, geom_rot, geom_size, geom_rgba,
                                                        num_envs=K)
        if types.shape[1] != self.geom_type.shape[1]:
            raise ValueError(f"set_geoms needs the scene's padded G = {self.geom_type.shape[1]}, got {types.shape[1]}")
        pairs = [(self.geom_type, types), (self.geom_pos, pos), (self.geom_rot, rot), (self.geom_size, size)]
        if geom_rgba is not None:  # colours are kept when not given
            pairs.append((self.geom_rgba, rgba))
        for dst, src in pairs:
            dst[env_ids] = src
        lower, upper = geom_aabb(self.geom_type, self.geom_pos, self.geom_rot, self.geom_size)
        self._lowers.copy_(lower.view(-1, 3))
        self._uppers.copy_(upper.view(-1, 3))
        with render.torch_stream(self._wp_device):
            if self.device.type == "cuda" and self.bvh_constructor in ("sah", "median"):
                self.warp.bvh = self._new_bvh()  # a new id: captured graphs must be refreshed
                self.version += 1
            else:
                self.warp.bvh.rebuild(self.bvh_constructor)  # in place: captured graphs stay valid
        render.launch_group_roots(self, self.warp.env_root)
        plane_idx = self._plane_index()
        if plane_idx.shape == self._plane_idx.shape:
            self._plane_idx.copy_(plane_idx)
        else:
            self._plane_idx = plane_idx
            self.warp.plane_idx = wp.from_torch(plane_idx, dtype=wp.int32)
            self.version += 1

    def clearance(self, points: torch.Tensor, max_distance: float = 10.0, validate: bool = True) -> torch.Tensor:
        """Distance ``(N,)`` from each env's point ``(N, 3)`` to the nearest obstacle surface of that
        env, ground plane included (for crash checks, docs/DESIGN.md §3).

        Exact per analytic type (ellipsoids to bisection precision), planes as half-spaces,
        triangles unsigned. Negative inside an analytic geom or below a plane. Geoms farther
        than ``max_distance`` are not examined: the result is capped at ``max_distance``.
        ``validate`` also checks that the points are finite (a host sync on CUDA).
        """
        pts = self._check_points(points)
        if validate and not bool(torch.isfinite(pts).all()):
            bad = torch.nonzero(~torch.isfinite(pts).all(1)).flatten().tolist()
            raise ValueError(f"points must be finite; rows {bad} are not")
        if not (math.isfinite(max_distance) and max_distance > 0):
            raise ValueError(f"max_distance must be a finite number > 0, got {max_distance!r}")
        out = torch.empty(self.num_envs, device=self.device, dtype=torch.float32)
        launch_clearance(self, wp.from_torch(pts, dtype=wp.vec3), float(max_distance),
                                wp.from_torch(out))
        return out

    def _check_points(self, points) -> torch.Tensor:
        if not isinstance(points, torch.Tensor):
            raise TypeError(f"points must be a torch.Tensor of shape ({self.num_envs}, 3), got {type(points).__name__}")
        if tuple(points.shape) != (self.num_envs, 3):
            raise ValueError(f"points must have shape ({self.num_envs}, 3), got {tuple(points.shape)}")
        if points.device != self.device:
            raise ValueError(f"points are on {points.device}, the scene on {self.device}")
        if not points.dtype.is_floating_point:
            raise TypeError(f"points must be floating point, got {points.dtype}")
        return points.to(torch.float32).contiguous()

    def to_mjcf(self, env_index: int) -> str:
        """MJCF text of env ``env_index`` (analytic geoms + its triangles as one mesh), via ``envs/mjcf.py``."""
        from .mjcf import geoms_to_mjcf

        if not (0 <= int(env_index) < self.num_envs):
            raise IndexError(f"env_index must lie in [0, {self.num_envs}), got {env_index}")
        e = int(env_index)
        tris = self.triangles[self.triangle_env == e]
        triangles = None
        if tris.shape[0]:
            triangles = (tris.reshape(-1, 3).cpu(), torch.arange(3 * tris.shape[0]).reshape(-1, 3))
        return geoms_to_mjcf(self.geom_type[e].cpu(), self.geom_pos[e].cpu(), self.geom_rot[e].cpu(),
                             self.geom_size[e].cpu(), self.geom_rgba[e].cpu(), triangles=triangles,
                             name=f"sacfae_env{e}")

    def __repr__(self) -> str:
        return (f"Scene(num_envs={self.num_envs}, geoms_per_env={self.geom_type.shape[1]}, "
                f"triangles={self.triangles.shape[0]}, device={self.device})")
