"""Warp kernels of the depth camera (z-depth ray casting), with one launcher per output.

Everything here follows MuJoCo Warp's discipline (docs/DESIGN.md §8.6): module-level ``@wp.kernel``s
whose parameters are grouped under ``# In:`` / ``# Out:`` (inputs are never written), the ray
maths of each geom type in its own ``@wp.func``, and one documented Python launcher per output
(:func:`launch_depth`, :func:`launch_group_roots`; the clearance query's kernel and launcher are
in ``envs/clearance.py``). The same code runs on CPU and CUDA.

Ray semantics match MuJoCo's ``mj_ray`` (``engine_ray.c``) type by type: a ray is
``o + t·d`` with ``t ≥ 0`` measured in multiples of ``|d|``; a ray that starts inside a convex
geom reports the distance to where it leaves it; planes are one-sided (hit only from their +z
side) and finite where ``size[0]``/``size[1]`` > 0; tangent rays miss. The camera casts the
un-normalised ray ``(1, y', z')`` in its body frame, so ``t`` *is* the z-depth (docs/DESIGN.md §2).

Acceleration, two levels: (1) per frame, screen-space bins (``envs/screen_bins.py``): each
camera's tiles list the analytic primitives that can be hit there, sorted by nearest depth, and a
ray tests its tile's list with an early exit (``trace_binned``); (2) the analytic primitives of
all envs in ONE grouped ``wp.Bvh`` (group = env index): a ray starts at its env's group root and
shrinks ``max_dist`` to the best hit so far (``trace_bvh``). Level 2 serves tiles whose list
overflowed, the ``accel="bvh"`` camera, and the clearance query. Both give the same image bit for
bit (same ray maths; tests/test_screen_bins.py). Planes are infinite, so they sit outside both in
a short per-env list. Meshes and height fields are world-frame triangles in a grouped ``wp.Mesh``
(ray queries) plus a grouped triangle ``wp.Bvh`` (clearance queries, because
``wp.mesh_query_point`` cannot start at a group root). Group roots are looked up once per
(re)build (:func:`launch_group_roots`), not per ray. Figures: ``recipes/bench_render.py``.
"""

from __future__ import annotations

import contextlib
import os

import torch
import warp as wp

from .geometry import GeomType



_warp_ready = False


def init_warp() -> None:
    """Initialise Warp once, on first use (never at import: importing this module for its kernels
    or launchers has no side effect). Quiet unless ``SACFAE_VERBOSE`` is set (the command lines'
    ``--verbose``): no banner, module-load lines or the native library's "no CUDA driver" warning
    on a CPU machine (printed by C code, hence the file-descriptor redirect). Idempotent."""
    global _warp_ready
    if _warp_ready:
        return
    if os.environ.get("SACFAE_VERBOSE"):
        wp.init()
    else:
        wp.config.log_level = wp.LOG_ERROR
        saved = os.dup(2)
        try:
            with open(os.devnull, "w") as null:
                os.dup2(null.fileno(), 2)
                wp.init()
        finally:
            os.dup2(saved, 2)
            os.close(saved)
    _warp_ready = True


# Geom codes: the kernels compare against geometry.GeomType's members as they are (Warp folds them
# into the code). Padding slots carry GeomType.NONE (-1), which every kernel skips because it is
# below PLANE / outside [SPHERE, BOX].

# Rays whose quadratic discriminant or direction component is below this miss (MuJoCo: mjMINVAL).
_MINVAL = wp.constant(1.0e-12)


# ---------------------------------------------------------------- ray maths (one per geom type)


@wp.func
def _ray_quad(a: float, b: float, c: float) -> float:
    """Smallest t ≥ 0 solving a t² + 2 b t + c = 0, else -1 (MuJoCo ``ray_quad``)."""
    det = b * b - a * c
    if det < _MINVAL:
        return -1.0
    det = wp.sqrt(det)
    x0 = (-b - det) / a
    if x0 >= 0.0:
        return x0
    x1 = (-b + det) / a
    if x1 >= 0.0:
        return x1
    return -1.0


@wp.func
def ray_plane(lp: wp.vec3, lv: wp.vec3, size: wp.vec3) -> float:
    """Plane z = 0 in local coordinates, hit from its +z side only; finite if size > 0."""
    if lv[2] > -_MINVAL:
        return -1.0
    x = -lp[2] / lv[2]
    if x < 0.0:
        return -1.0
    p0 = lp[0] + x * lv[0]
    p1 = lp[1] + x * lv[1]
    if (size[0] <= 0.0 or wp.abs(p0) <= size[0]) and (size[1] <= 0.0 or wp.abs(p1) <= size[1]):
        return x
    return -1.0


@wp.func
def ray_sphere(lp: wp.vec3, lv: wp.vec3, radius: float) -> float:
    """Sphere of ``radius`` about the local origin."""
    return _ray_quad(wp.dot(lv, lv), wp.dot(lv, lp), wp.dot(lp, lp) - radius * radius)


@wp.func
def ray_capsule(lp: wp.vec3, lv: wp.vec3, size: wp.vec3) -> float:
    """Capsule along local z: radius size[0], half-length size[1] (MuJoCo ``ray_capsule``)."""
    r = size[0]
    h = size[1]
    if ray_sphere(lp, lv, r + h) < 0.0:
        return -1.0
    x = float(-1.0)
    a = lv[0] * lv[0] + lv[1] * lv[1]
    if a > _MINVAL:
        sol = _ray_quad(a, lv[0] * lp[0] + lv[1] * lp[1], lp[0] * lp[0] + lp[1] * lp[1] - r * r)
        if sol >= 0.0 and wp.abs(lp[2] + sol * lv[2]) <= h:
            x = sol
    aa = wp.dot(lv, lv)
    for side in range(2):
        zc = h * (2.0 * float(side) - 1.0)  # bottom cap centre, then top
        ld = wp.vec3(lp[0], lp[1], lp[2] - zc)
        b = wp.dot(lv, ld)
        c = wp.dot(ld, ld) - r * r
        det = b * b - aa * c
        if det >= _MINVAL:
            det = wp.sqrt(det)
            for k in range(2):
                sol = (-b + (2.0 * float(k) - 1.0) * det) / aa
                z = lp[2] + sol * lv[2]
                on_cap = (side == 1 and z >= h) or (side == 0 and z <= -h)
                if sol >= 0.0 and on_cap and (x < 0.0 or sol < x):
                    x = sol
    return x


@wp.func
def ray_ellipsoid(lp: wp.vec3, lv: wp.vec3, size: wp.vec3) -> float:
    """Ellipsoid with semi-axes size, mapped to the unit sphere."""
    s = wp.vec3(1.0 / (size[0] * size[0]), 1.0 / (size[1] * size[1]), 1.0 / (size[2] * size[2]))
    a = s[0] * lv[0] * lv[0] + s[1] * lv[1] * lv[1] + s[2] * lv[2] * lv[2]
    b = s[0] * lv[0] * lp[0] + s[1] * lv[1] * lp[1] + s[2] * lv[2] * lp[2]
    c = s[0] * lp[0] * lp[0] + s[1] * lp[1] * lp[1] + s[2] * lp[2] * lp[2] - 1.0
    return _ray_quad(a, b, c)


@wp.func
def ray_cylinder(lp: wp.vec3, lv: wp.vec3, size: wp.vec3) -> float:
    """Cylinder along local z: radius size[0], half-height size[1] (flat caps + round side)."""
    r = size[0]
    h = size[1]
    x = float(-1.0)
    if wp.abs(lv[2]) > _MINVAL:
        for side in range(2):
            sol = (h * (2.0 * float(side) - 1.0) - lp[2]) / lv[2]
            if sol >= 0.0:
                p0 = lp[0] + sol * lv[0]
                p1 = lp[1] + sol * lv[1]
                if p0 * p0 + p1 * p1 <= r * r and (x < 0.0 or sol < x):
                    x = sol
    a = lv[0] * lv[0] + lv[1] * lv[1]
    if a > _MINVAL:
        sol = _ray_quad(a, lv[0] * lp[0] + lv[1] * lp[1], lp[0] * lp[0] + lp[1] * lp[1] - r * r)
        if sol >= 0.0 and wp.abs(lp[2] + sol * lv[2]) <= h and (x < 0.0 or sol < x):
            x = sol
    return x


@wp.func
def ray_box(lp: wp.vec3, lv: wp.vec3, size: wp.vec3) -> float:
    """Box with half-extents size: nearest face crossing with t ≥ 0 (exit face from inside)."""
    x = float(-1.0)
    for i in range(3):
        if wp.abs(lv[i]) > _MINVAL:
            j = (i + 1) % 3
            k = (i + 2) % 3
            for side in range(2):
                sol = (size[i] * (2.0 * float(side) - 1.0) - lp[i]) / lv[i]
                if sol >= 0.0:
                    pj = lp[j] + sol * lv[j]
                    pk = lp[k] + sol * lv[k]
                    if wp.abs(pj) <= size[j] and wp.abs(pk) <= size[k] and (x < 0.0 or sol < x):
                        x = sol
    return x


@wp.func
def ray_geom(gtype: int, pos: wp.vec3, rot: wp.mat33, size: wp.vec3, o: wp.vec3, d: wp.vec3) -> float:
    """Distance (in multiples of |d|) from o along d to one analytic geom, or -1 for a miss."""
    rt = wp.transpose(rot)
    lp = rt * (o - pos)
    lv = rt * d
    if gtype == GeomType.SPHERE:
        return ray_sphere(lp, lv, size[0])
    if gtype == GeomType.CAPSULE:
        return ray_capsule(lp, lv, size)
    if gtype == GeomType.ELLIPSOID:
        return ray_ellipsoid(lp, lv, size)
    if gtype == GeomType.CYLINDER:
        return ray_cylinder(lp, lv, size)
    if gtype == GeomType.BOX:
        return ray_box(lp, lv, size)
    if gtype == GeomType.PLANE:
        return ray_plane(lp, lv, size)
    return -1.0


@wp.func
def pixel_of(p: int, width: int, tile_w: int, tile_h: int) -> wp.vec2i:
    """(row, column) of a camera's p-th thread: row-major if tile_w == 0, else tile by tile.

    With tiles of tile_w × tile_h pixels (dividing the image), the 32 threads of a CUDA warp trace
    a compact 8×4 patch of rays instead of a 32×1 strip, so they traverse the BVH more alike.
    """
    if tile_w == 0:
        return wp.vec2i(p / width, p % width)
    lanes = tile_w * tile_h
    tile = p / lanes
    lane = p % lanes
    tiles_x = width / tile_w
    return wp.vec2i((tile / tiles_x) * tile_h + lane / tile_w, (tile % tiles_x) * tile_w + lane % tile_w)


@wp.func
def camera_ray(quat: wp.vec4, u: int, v: int, fx: float, fy: float, cx: float, cy: float) -> wp.vec3:
    """World direction of pixel (u, v) for a camera with world quaternion ``quat`` (wxyz).

    Body frame FLU: optical axis +x, image right −y, image up +z (docs/DESIGN.md §2); the body-frame ray
    is (1, y', z'), un-normalised, so a hit's ray parameter equals its z-depth.
    """
    q = wp.normalize(wp.quat(quat[1], quat[2], quat[3], quat[0]))
    d = wp.vec3(1.0, (cx - (float(u) + 0.5)) / fx, (cy - (float(v) + 0.5)) / fy)
    return wp.quat_rotate(q, d)


# ---------------------------------------------------------------- kernels


@wp.func
def trace_planes(
    geom_pos: wp.array(dtype=wp.vec3),
    geom_rot: wp.array(dtype=wp.mat33),
    geom_size: wp.array(dtype=wp.vec3),
    plane_idx: wp.array2d(dtype=wp.int32),
    env: int,
    o: wp.vec3,
    d: wp.vec3,
    best: float,
) -> float:
    """Nearest hit (< best) among an env's planes (infinite, so kept out of the BVH and bins)."""
    for k in range(plane_idx.shape[1]):
        g = plane_idx[env, k]
        if g >= 0:
            t = ray_geom(GeomType.PLANE, geom_pos[g], geom_rot[g], geom_size[g], o, d)
            if t >= 0.0 and t < best:
                best = t
    return best


@wp.func
def trace_bvh(
    bvh_id: wp.uint64,
    root: int,
    geom_type: wp.array(dtype=wp.int32),
    geom_pos: wp.array(dtype=wp.vec3),
    geom_rot: wp.array(dtype=wp.mat33),
    geom_size: wp.array(dtype=wp.vec3),
    o: wp.vec3,
    d: wp.vec3,
    best: float,
) -> float:
    """Nearest hit (< best) among the BVH primitives under ``root`` (one env's subtree)."""
    query = wp.bvh_query_ray(bvh_id, o, d, root)
    i = int(0)
    while wp.bvh_query_next(query, i, best):
        gt = geom_type[i]
        if gt >= GeomType.SPHERE and gt <= GeomType.BOX:
            t = ray_geom(gt, geom_pos[i], geom_rot[i], geom_size[i], o, d)
            if t >= 0.0 and t < best:
                best = t
    return best


@wp.func
def trace_binned(
    geom_type: wp.array(dtype=wp.int32),
    geom_pos: wp.array(dtype=wp.vec3),
    geom_rot: wp.array(dtype=wp.mat33),
    geom_size: wp.array(dtype=wp.vec3),
    tile_count: wp.array2d(dtype=wp.int32),
    tile_geom: wp.array3d(dtype=wp.int32),
    tile_zmin: wp.array3d(dtype=float),
    env: int,
    tile: int,
    o: wp.vec3,
    d: wp.vec3,
    best: float,
) -> float:
    """Nearest hit (< best) among the geoms of the ray's screen tile (``envs/screen_bins.py``),
    walked in ascending nearest depth and left at the first one that cannot beat ``best``."""
    for k in range(tile_count[env, tile]):
        if tile_zmin[env, tile, k] >= best:
            break
        i = tile_geom[env, tile, k]
        t = ray_geom(geom_type[i], geom_pos[i], geom_rot[i], geom_size[i], o, d)
        if t >= 0.0 and t < best:
            best = t
    return best


def _make_depth_kernel(with_triangles: bool, binned: bool):
    """The z-depth kernel in its four compiled forms (one source): with or without the triangle
    query (for scenes without triangles, i.e. forests, the inlined mesh traversal would cost
    registers, hence GPU occupancy, for nothing), and with the analytic geoms found through the
    screen bins (falling back to the BVH in overflowed tiles) or through the BVH alone."""

    @wp.kernel
    def depth_kernel(
        # In:
        bvh_id: wp.uint64,
        mesh_id: wp.uint64,
        env_root: wp.array2d(dtype=wp.int32),
        geom_type: wp.array(dtype=wp.int32),
        geom_pos: wp.array(dtype=wp.vec3),
        geom_rot: wp.array(dtype=wp.mat33),
        geom_size: wp.array(dtype=wp.vec3),
        plane_idx: wp.array2d(dtype=wp.int32),
        tile_count: wp.array2d(dtype=wp.int32),
        tile_geom: wp.array3d(dtype=wp.int32),
        tile_zmin: wp.array3d(dtype=float),
        bin_w: int,
        bin_h: int,
        tiles_x: int,
        cam_pos: wp.array(dtype=wp.vec3),
        cam_quat: wp.array(dtype=wp.vec4),
        fx: float,
        fy: float,
        cx: float,
        cy: float,
        near: float,
        far: float,
        tile_w: int,
        tile_h: int,
        # Out:
        depth: wp.array3d(dtype=float),
    ):
        """Planes, the analytic geoms (screen bins or grouped BVH), then the env's triangles."""
        env, p = wp.tid()
        px = pixel_of(p, depth.shape[2], tile_w, tile_h)
        o = cam_pos[env]
        d = camera_ray(cam_quat[env], px[1], px[0], fx, fy, cx, cy)
        # planes first: the ground bounds most downward rays early, so what follows prunes more
        best = trace_planes(geom_pos, geom_rot, geom_size, plane_idx, env, o, d, far)
        if wp.static(binned):
            tile = (px[0] / bin_h) * tiles_x + px[1] / bin_w
            if tile_count[env, tile] >= 0:
                best = trace_binned(geom_type, geom_pos, geom_rot, geom_size, tile_count, tile_geom, tile_zmin,
                                    env, tile, o, d, best)
            else:  # the tile overflowed its capacity: walk the BVH
                best = trace_bvh(bvh_id, env_root[env, 0], geom_type, geom_pos, geom_rot, geom_size, o, d, best)
        else:
            best = trace_bvh(bvh_id, env_root[env, 0], geom_type, geom_pos, geom_rot, geom_size, o, d, best)
        if wp.static(with_triangles):
            if env_root[env, 1] >= 0:
                hit = wp.mesh_query_ray(mesh_id, o, d, best, env_root[env, 1])
                if hit.result and hit.t < best:
                    best = hit.t
        depth[env, px[0], px[1]] = wp.max(best, near)

    return depth_kernel


DEPTH_KERNELS = {(tri, binned): _make_depth_kernel(tri, binned) for tri in (False, True) for binned in (False, True)}


@wp.kernel
def group_root_kernel(
    # In:
    bvh_id: wp.uint64,
    mesh_id: wp.uint64,
    tri_bvh_id: wp.uint64,
    env_has_tri: wp.array(dtype=wp.int32),
    # Out:
    env_root: wp.array2d(dtype=wp.int32),
):
    env = wp.tid()
    env_root[env, 0] = wp.bvh_get_group_root(bvh_id, env)
    env_root[env, 1] = -1
    env_root[env, 2] = -1
    if env_has_tri[env] != 0:
        env_root[env, 1] = wp.mesh_get_group_root(mesh_id, env)
        env_root[env, 2] = wp.bvh_get_group_root(tri_bvh_id, env)


# ---------------------------------------------------------------- launchers


def torch_stream(device: wp.context.Device):
    """Scope in which Warp work runs on torch's current CUDA stream (a no-op on CPU).

    Inputs come from torch ops and outputs go to torch ops: sharing torch's stream orders them
    without host syncs (and lets a CUDA-graph capture on that stream record the launch). No
    cross-stream sync on entry: all of this package's Warp work runs on torch's stream, and an
    event wait inserted into a capturing stream could break the capture.
    """
    if not device.is_cuda:
        return contextlib.nullcontext()
    return wp.ScopedStream(wp.stream_from_torch(torch.cuda.current_stream(device.ordinal)), sync_enter=False)



TILE = (8, 4)  # pixels per thread tile (w, h): one CUDA warp


_NO_BINS: dict = {}


def _no_bins(device) -> tuple:
    """One-element stand-ins for the bin arrays of the BVH-only kernels (never read)."""
    key = str(device)
    if key not in _NO_BINS:
        _NO_BINS[key] = (wp.zeros((1, 1), dtype=wp.int32, device=device),
                         wp.zeros((1, 1, 1), dtype=wp.int32, device=device),
                         wp.zeros((1, 1, 1), dtype=float, device=device), 1, 1, 1)
    return _NO_BINS[key]


def thread_tile(device: wp.context.Device, width: int, height: int) -> tuple[int, int]:
    """The (tile_w, tile_h) that :func:`launch_depth` maps threads to pixels with by default:
    ``TILE`` on CUDA when it divides the image, else (0, 0) (row by row; on CPU the tiling only
    costs integer divisions). Baselines that must trace rays in the same order use this too."""
    return TILE if device.is_cuda and width % TILE[0] == 0 and height % TILE[1] == 0 else (0, 0)


def launch_depth(scene, cam_pos: wp.array, cam_quat: wp.array, intrinsics: tuple, out: wp.array,
                 tiled: bool | None = None, bins=None) -> None:
    """Render z-depth for every env of ``scene`` into ``out`` (N, H, W) float32 metres.

    ``cam_pos`` (N,) vec3 and ``cam_quat`` (N,) vec4 (wxyz) are world camera poses;
    ``intrinsics`` = (fx, fy, cx, cy, near, far). Misses read ``far``; hits nearer than ``near``
    read ``near`` (and occlude what lies behind them). Launches on ``scene``'s Warp device, on
    torch's current stream (see :func:`torch_stream`), so it can be captured in a CUDA graph.
    ``tiled`` (default: :func:`thread_tile`) maps threads to pixels tile by tile (see
    :func:`pixel_of`). ``bins`` (a :class:`~sacfae.envs.screen_bins.ScreenBins`) first bins the analytic
    geoms per screen tile and traces through the bins; ``None`` walks the grouped BVH per ray.
    The image is the same either way.
    """
    fx, fy, cx, cy, near, far = intrinsics
    n, height, width = out.shape
    w = scene.warp
    if tiled is None:
        tiled = thread_tile(w.device, width, height) != (0, 0)
    if tiled and (width % TILE[0] or height % TILE[1]):
        raise ValueError(f"tiled rendering needs width % {TILE[0]} == 0 and height % {TILE[1]} == 0, "
                         f"got {width}x{height}")
    tile_w, tile_h = TILE if tiled else (0, 0)
    if bins is not None:
        if (bins.width, bins.height) != (width, height):
            raise ValueError(f"bins were made for {bins.width}x{bins.height} images, out is {width}x{height}")
        bins.launch(scene, cam_pos, cam_quat, intrinsics)
        bin_args = (bins.tile_count, bins.tile_geom, bins.tile_zmin, bins.bin_w, bins.bin_h, bins.tiles_x)
    else:
        bin_args = _no_bins(w.device)
    inputs = [w.bvh.id, w.mesh_id, w.env_root, w.geom_type, w.geom_pos, w.geom_rot, w.geom_size,
              w.plane_idx, *bin_args, cam_pos, cam_quat, float(fx), float(fy), float(cx), float(cy),
              float(near), float(far), tile_w, tile_h]
    kernel = DEPTH_KERNELS[(w.mesh is not None, bins is not None)]
    with torch_stream(w.device):
        wp.launch(kernel, dim=(n, height * width), inputs=inputs, outputs=[out], device=w.device)


def launch_group_roots(scene, out: wp.array) -> None:
    """Each env's subtree roots into ``out`` (N, 3) int32: analytic BVH, triangle mesh, triangle BVH
    (-1 where the env has no triangles).

    Looking a group root up costs two binary searches and a walk to the common ancestor; the
    renderer would pay it per ray, so the scene computes the roots once per (re)build instead.
    """
    w = scene.warp
    inputs = [w.bvh.id, w.mesh_id, w.tri_bvh_id, w.env_has_tri]
    with torch_stream(w.device):
        wp.launch(group_root_kernel, dim=out.shape[0], inputs=inputs, outputs=[out], device=w.device)
