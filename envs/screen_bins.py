"""Screen-space bins: per camera and per frame, which analytic geoms each image tile can see.

A forest seen from a level camera is mostly vertical trunks, each covering a narrow band of
columns. Before tracing, two small kernels project every geom's world AABB into each env's
camera and list, per tile of ``bin_w × bin_h`` pixels, the geoms whose projected box overlaps
the tile, sorted by their nearest camera depth (``zmin``, the smallest optical-axis coordinate
of the AABB's corners). A ray then tests only its tile's list, in that order, and stops at the
first geom whose ``zmin`` is not nearer than its best hit so far (nothing further down can be
nearer: a hit point lies inside the geom's AABB, and its ray parameter *is* its optical-axis
coordinate, docs/DESIGN.md §2). The rays of a tile test the same short list, so this also keeps the
threads of a CUDA warp coherent.

Exactness (nothing is culled that a ray could hit):
  - a geom entirely behind the camera or beyond ``far`` is listed nowhere (such hits are
    never reported: ``t >= 0`` is needed and hits at ``t >= far`` read ``far``);
  - a hit at ``t < ZMIN_EPS`` lies within ``ZMIN_EPS·|d|max`` of the camera (``|d|max``: the
    longest pixel ray, un-normalised), so a geom whose AABB comes that close (the camera is in
    or on it) is listed in every tile;
  - every other hit has ``ZMIN_EPS <= t < far``, so it lies in the AABB clipped to that depth
    slab: a convex polytope in front of the camera, whose projection lies in the bounding
    rectangle of its projected vertices (the corners inside the slab and the crossings of the
    box's 12 edges with the slab's planes); that rectangle is widened by ``MARGIN_PX`` pixels
    against round-off before it is mapped to tiles;
  - a tile whose list would hold more than ``capacity`` geoms is marked ``-1`` and its rays
    fall back to the grouped BVH walk (``render.trace_bvh``), so capacity costs speed, never
    correctness.

Planes are not binned (they are infinite; the ray kernel tests them first), nor are triangle
meshes (their own ``wp.Mesh`` query follows). Data flow per frame::

    camera poses ─► bin_geoms_kernel (env, geom) ─► geom_tiles (tile rectangle), geom_zmin
                ─► bin_tiles_kernel (env, tile)  ─► tile_count (N, T), tile_geom / tile_zmin (N, T, K)
                ─► render.depth kernel (env, pixel) reads its tile's list
"""

from __future__ import annotations

import warp as wp

from . import render
from .geometry import GeomType

# Near side of the depth slab the AABBs are clipped to (metres along the optical axis); geoms
# within ZMIN_EPS·|d|max of the camera are listed in every tile instead.
ZMIN_EPS = wp.constant(1.0e-4)
# Widening of the projected rectangle (pixels), against float round-off of the projection.
MARGIN_PX = wp.constant(1.0)


@wp.kernel
def bin_geoms_kernel(
    # In:
    geoms_per_env: int,
    geom_type: wp.array(dtype=wp.int32),
    geom_lower: wp.array(dtype=wp.vec3),
    geom_upper: wp.array(dtype=wp.vec3),
    cam_pos: wp.array(dtype=wp.vec3),
    cam_quat: wp.array(dtype=wp.vec4),
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    far: float,
    width: int,
    height: int,
    bin_w: int,
    bin_h: int,
    # Out:
    geom_tiles: wp.array(dtype=wp.vec4i),
    geom_zmin: wp.array(dtype=float),
):
    """Tile rectangle (tx0, ty0, tx1, ty1), inclusive, and nearest depth of each geom in its env's
    camera; an empty rectangle (tx0 > tx1) where the geom cannot be hit."""
    env, g = wp.tid()
    i = env * geoms_per_env + g
    geom_tiles[i] = wp.vec4i(1, 1, 0, 0)
    geom_zmin[i] = far
    gt = geom_type[i]
    if gt < GeomType.SPHERE or gt > GeomType.BOX:
        return
    q = wp.normalize(wp.quat(cam_quat[env][1], cam_quat[env][2], cam_quat[env][3], cam_quat[env][0]))
    o = cam_pos[env]
    lo = geom_lower[i]
    hi = geom_upper[i]
    tiles_x = (width + bin_w - 1) / bin_w
    tiles_y = (height + bin_h - 1) / bin_h
    # the eight corners in camera FLU (x along the optical axis), and the depth range
    corners = wp.matrix(shape=(8, 3), dtype=float)
    zmin = float(1.0e30)
    zmax = float(-1.0e30)
    for c in range(8):
        lc = wp.quat_rotate_inv(q, wp.vec3(wp.where(c & 1 != 0, hi[0], lo[0]), wp.where(c & 2 != 0, hi[1], lo[1]),
                                           wp.where(c & 4 != 0, hi[2], lo[2])) - o)
        corners[c, 0] = lc[0]
        corners[c, 1] = lc[1]
        corners[c, 2] = lc[2]
        zmin = wp.min(zmin, lc[0])
        zmax = wp.max(zmax, lc[0])
    if zmax < 0.0 or zmin >= far:
        return
    # a hit at t < ZMIN_EPS lies within ZMIN_EPS·|d|max of the camera: such geoms go everywhere
    ry = wp.max(cx, float(width) - cx) / fx
    rz = wp.max(cy, float(height) - cy) / fy
    dmax = wp.sqrt(1.0 + ry * ry + rz * rz)
    gap = wp.length(wp.max(wp.max(lo - o, o - hi), wp.vec3(0.0)))
    if gap <= ZMIN_EPS * dmax * 1.001:
        geom_tiles[i] = wp.vec4i(0, 0, tiles_x - 1, tiles_y - 1)
        geom_zmin[i] = zmin
        return
    # every other hit has t >= ZMIN_EPS and t < far: it lies in the AABB clipped to that depth
    # slab, a convex polytope whose vertices are the corners inside the slab and the crossings of
    # the box's 12 edges with the slab's two planes; bound their projections (inverse of
    # render.camera_ray: pixel (u, v) casts (1, (cx - u - 0.5)/fx, (cy - v - 0.5)/fy))
    umin = float(1.0e30)
    umax = float(-1.0e30)
    vmin = float(1.0e30)
    vmax = float(-1.0e30)
    for c in range(8):
        if corners[c, 0] >= ZMIN_EPS and corners[c, 0] <= far:
            u = cx - fx * corners[c, 1] / corners[c, 0] - 0.5
            v = cy - fy * corners[c, 2] / corners[c, 0] - 0.5
            umin = wp.min(umin, u)
            umax = wp.max(umax, u)
            vmin = wp.min(vmin, v)
            vmax = wp.max(vmax, v)
        for k in range(3):
            bit = 1 << k
            if c & bit == 0:
                e = c | bit
                xa = corners[c, 0]
                xb = corners[e, 0]
                for s in range(2):
                    plane = wp.where(s == 0, ZMIN_EPS, far)
                    if (xa - plane) * (xb - plane) < 0.0:
                        f = (plane - xa) / (xb - xa)
                        y = corners[c, 1] + f * (corners[e, 1] - corners[c, 1])
                        z = corners[c, 2] + f * (corners[e, 2] - corners[c, 2])
                        u = cx - fx * y / plane - 0.5
                        v = cy - fy * z / plane - 0.5
                        umin = wp.min(umin, u)
                        umax = wp.max(umax, u)
                        vmin = wp.min(vmin, v)
                        vmax = wp.max(vmax, v)
    umin -= MARGIN_PX
    umax += MARGIN_PX
    vmin -= MARGIN_PX
    vmax += MARGIN_PX
    if umax < 0.0 or vmax < 0.0 or umin > float(width - 1) or vmin > float(height - 1):
        return
    tx0 = int(wp.floor(wp.max(umin, 0.0))) / bin_w
    tx1 = wp.min(int(wp.floor(wp.min(umax, float(width - 1)))) / bin_w, tiles_x - 1)
    ty0 = int(wp.floor(wp.max(vmin, 0.0))) / bin_h
    ty1 = wp.min(int(wp.floor(wp.min(vmax, float(height - 1)))) / bin_h, tiles_y - 1)
    geom_tiles[i] = wp.vec4i(tx0, ty0, tx1, ty1)
    geom_zmin[i] = zmin


@wp.kernel
def bin_tiles_kernel(
    # In:
    geoms_per_env: int,
    tiles_x: int,
    geom_tiles: wp.array(dtype=wp.vec4i),
    geom_zmin: wp.array(dtype=float),
    # Out:
    tile_count: wp.array2d(dtype=wp.int32),
    tile_geom: wp.array3d(dtype=wp.int32),
    tile_zmin: wp.array3d(dtype=float),
):
    """Each tile's geoms in ascending ``zmin`` (insertion sort, stable: ties keep geom order);
    count -1 when more than ``capacity = tile_geom.shape[2]`` overlap it."""
    env, tile = wp.tid()
    tx = tile % tiles_x
    ty = tile / tiles_x
    capacity = tile_geom.shape[2]
    n = int(0)
    for g in range(geoms_per_env):
        i = env * geoms_per_env + g
        r = geom_tiles[i]
        if tx >= r[0] and tx <= r[2] and ty >= r[1] and ty <= r[3]:
            if n == capacity:
                n = -1
                break
            z = geom_zmin[i]
            k = n
            while k > 0 and tile_zmin[env, tile, k - 1] > z:
                tile_geom[env, tile, k] = tile_geom[env, tile, k - 1]
                tile_zmin[env, tile, k] = tile_zmin[env, tile, k - 1]
                k -= 1
            tile_geom[env, tile, k] = i
            tile_zmin[env, tile, k] = z
            n += 1
    tile_count[env, tile] = n


class ScreenBins:
    """Per-frame bin buffers for one :class:`~sacfae.envs.DepthCamera` (Warp arrays on its device).

    ``bin_size = (bin_w, bin_h)`` pixels per tile; ``capacity`` geoms per tile before the tile
    falls back to the BVH. Memory: ``N · T · capacity · 8`` bytes with ``T`` tiles per image
    (4096 envs, 160×120, 16×8 tiles, capacity 32: 157 MB).
    """

    def __init__(self, num_envs: int, geoms_per_env: int, width: int, height: int, device,
                 bin_size: tuple[int, int] = (16, 8), capacity: int = 32):
        bin_w, bin_h = bin_size
        for name, value in (("bin width", bin_w), ("bin height", bin_h), ("capacity", capacity)):
            if not (isinstance(value, int) and value >= 1):
                raise ValueError(f"{name} must be an int >= 1, got {value!r}")
        self.bin_w, self.bin_h, self.capacity = bin_w, bin_h, capacity
        self.tiles_x = (width + bin_w - 1) // bin_w
        self.tiles_y = (height + bin_h - 1) // bin_h
        self.width, self.height, self.geoms_per_env = width, height, geoms_per_env
        T = self.tiles_x * self.tiles_y
        self.geom_tiles = wp.empty(num_envs * geoms_per_env, dtype=wp.vec4i, device=device)
        self.geom_zmin = wp.empty(num_envs * geoms_per_env, dtype=float, device=device)
        self.tile_count = wp.zeros((num_envs, T), dtype=wp.int32, device=device)
        self.tile_geom = wp.zeros((num_envs, T, capacity), dtype=wp.int32, device=device)
        self.tile_zmin = wp.zeros((num_envs, T, capacity), dtype=float, device=device)

    def launch(self, scene, cam_pos: wp.array, cam_quat: wp.array, intrinsics: tuple) -> None:
        """Fill the bins for camera poses ``cam_pos`` / ``cam_quat`` (on torch's current stream)."""
        fx, fy, cx, cy, _near, far = intrinsics
        w = scene.warp
        N = scene.num_envs
        with render.torch_stream(w.device):
            wp.launch(bin_geoms_kernel, dim=(N, self.geoms_per_env),
                      inputs=[self.geoms_per_env, w.geom_type, w.geom_lower, w.geom_upper, cam_pos, cam_quat,
                              float(fx), float(fy), float(cx), float(cy), float(far), self.width, self.height,
                              self.bin_w, self.bin_h],
                      outputs=[self.geom_tiles, self.geom_zmin], device=w.device)
            wp.launch(bin_tiles_kernel, dim=(N, self.tiles_x * self.tiles_y),
                      inputs=[self.geoms_per_env, self.tiles_x, self.geom_tiles, self.geom_zmin],
                      outputs=[self.tile_count, self.tile_geom, self.tile_zmin], device=w.device)

    def overflow_fraction(self) -> float:
        """Share of tiles (last frame) that overflowed ``capacity`` and used the BVH (host sync)."""
        return float((self.tile_count.numpy() < 0).mean())
