"""The planners' map: depth frames fused with the drone's pose into an occupancy grid per env,
and its signed distance field in a window that moves with the drone (torch, batched, any device).

- **Grid.** World-aligned voxels of ``voxel`` metres over the flight volume (the forest's square
  plus margin, 0 to ``z_max``), holding log-odds, 0 = unknown. Each new depth frame is
  back-projected through the camera model (z-depth, docs/DESIGN.md §2) from the drone's pose (position and
  heading: the camera is level, ``dynamics.camera_tilt=False``): every ``ray_stride``-th pixel's
  ray marks its end voxel occupied (``+hit``, when the ray returned before ``far``) and
  ``free_samples`` points before it free (``-miss``, up to ``free_range``). The camera's noise goes
  in unfiltered, as the learned agent gets it. Log-odds are clamped to ``clamp``; a voxel is
  occupied above ``0``. Unknown space counts as free (the planners are optimistic, as EGO-Planner).
- **Distance field.** :meth:`update_window` takes a ``window`` × ``window`` × (all heights) block
  of voxels centred on each drone, computes its distance field (``sacfae.planners.edt``: exact
  Euclidean distance to the nearest occupied voxel centre up to ``sdf_cap``, ``-voxel / 2`` inside
  occupied voxels), and :meth:`distance` reads it at
  any points by trilinear interpolation (``grid_sample``: differentiable in the points, which is
  what the trajectory optimiser needs). Outside the window the distance is ``sdf_cap``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F

from .edt import signed_distance

__all__ = ["MapConfig", "OccupancyMap"]


@dataclass(frozen=True)
class MapConfig:
    """The occupancy map's parameters (EGO-/FAST-Planner use log-odds grids of 0.1-0.2 m)."""

    voxel: float = 0.25
    """Voxel edge (m)."""
    ray_stride: int = 4
    """Fuse every this-many-th pixel of a frame in both directions (40 x 30 rays of 160 x 120)."""
    free_range: float = 8.0
    """Free space is carved along a ray up to this depth (m) or its hit, whichever is nearer."""
    free_samples: int = 32
    """Points per ray marked free (spacing free_range / free_samples <= one voxel)."""
    hit: float = 0.85
    """Log-odds added to a voxel a ray ends in."""
    miss: float = 0.4
    """Log-odds removed from a voxel a ray passes through."""
    clamp: tuple[float, float] = (-2.0, 3.5)
    """Log-odds bounds (so a voxel can change its mind after a few frames)."""
    window: int = 40
    """Edge of the distance-field window in voxels (10 m at 0.25 m), centred on the drone."""
    sdf_cap: float = 3.0
    """Distances are capped at this (m): beyond it nothing matters to the planners."""


class OccupancyMap:
    """Occupancy grids and distance-field windows of ``num_envs`` drones (module docstring).

    Args:
        num_envs: N.
        half_extent: half side (m) of the square the grid covers, centred on (0, 0).
        z_max: the grid covers heights 0 .. z_max (m).
        intrinsics: ``(fx, fy, cx, cy, near, far)`` of the depth camera (``DepthCamera.intrinsics``).
        image_size: ``(H, W)`` of the depth frames.
        config: :class:`MapConfig`.
        device: torch device of every tensor.
    """

    def __init__(self, num_envs: int, half_extent: float, z_max: float, intrinsics, image_size,
                 config: MapConfig = MapConfig(), device="cpu"):
        self.config, self.device, self.num_envs = config, torch.device(device), num_envs
        v = config.voxel
        self.origin = torch.tensor([-half_extent, -half_extent, 0.0], device=self.device)
        self.shape = (math.ceil(2 * half_extent / v), math.ceil(2 * half_extent / v), math.ceil(z_max / v))
        self.log_odds = torch.zeros(num_envs, *self.shape, device=self.device)
        fx, fy, cx, cy, self.near, self.far = intrinsics
        h, w = image_size
        s = config.ray_stride
        u = torch.arange(s // 2, w, s, device=self.device, dtype=torch.float32) + 0.5
        r = torch.arange(s // 2, h, s, device=self.device, dtype=torch.float32) + 0.5
        rr, uu = torch.meshgrid(r, u, indexing="ij")
        self._pixels = (rr.long().flatten(), uu.long().flatten())
        # Camera-frame rays (FLU) scaled so that their x component is 1: a z-depth d ends at d * ray.
        self._rays = torch.stack([torch.ones_like(uu), (cx - uu) / fx, (cy - rr) / fy], -1).reshape(-1, 3)
        self._fractions = (torch.arange(config.free_samples, device=self.device, dtype=torch.float32) + 0.5) \
            / config.free_samples
        self.sdf = torch.full((num_envs, config.window, config.window, self.shape[2]), config.sdf_cap,
                              device=self.device)
        self.window_origin = torch.zeros(num_envs, 3, device=self.device)

    def reset(self, mask: torch.Tensor) -> None:
        """Forget everything of the envs where ``mask (N,)`` is True (a new episode)."""
        self.log_odds[mask] = 0.0

    def _flat_index(self, points: torch.Tensor):
        """Flat grid indices of world points ``(N, P, 3)`` and their in-bounds mask."""
        idx = torch.floor((points - self.origin) / self.config.voxel).long()
        size = torch.tensor(self.shape, device=self.device)
        ok = ((idx >= 0) & (idx < size)).all(-1)
        idx = idx.clamp(min=torch.zeros_like(size), max=size - 1)
        env = torch.arange(self.num_envs, device=self.device)[:, None]
        flat = ((env * self.shape[0] + idx[..., 0]) * self.shape[1] + idx[..., 1]) * self.shape[2] + idx[..., 2]
        return flat, ok

    def integrate(self, depth: torch.Tensor, pos: torch.Tensor, yaw: torch.Tensor, envs: torch.Tensor) -> None:
        """Fuse z-depth frames ``(N, H, W)`` (metres) seen from ``pos (N, 3)``, ``yaw (N,)`` into
        the grids of the envs where ``envs (N,)`` is True."""
        cfg = self.config
        d = depth[:, self._pixels[0], self._pixels[1]]  # (N, R)
        c, s = torch.cos(yaw), torch.sin(yaw)
        rays = self._rays  # (R, 3) camera FLU = body FLU (level camera)
        world = torch.stack([c[:, None] * rays[:, 0] - s[:, None] * rays[:, 1],
                             s[:, None] * rays[:, 0] + c[:, None] * rays[:, 1],
                             rays[:, 2].expand(len(yaw), -1)], -1)  # (N, R, 3)
        ends = pos[:, None] + d[..., None] * world
        hit = (d < self.far - 0.5) & envs[:, None]
        reach = d.clamp(max=cfg.free_range)
        free = pos[:, None, None] + (reach[..., None, None] * self._fractions[:, None]) * world[:, :, None]
        # A free sample in the ray's last voxel would erase the hit: stop half a voxel short.
        keep = (reach[..., None] * self._fractions < d[..., None] - cfg.voxel) & envs[:, None, None]
        grid = self.log_odds.view(-1)
        flat, ok = self._flat_index(free.reshape(self.num_envs, -1, 3))
        m = ok & keep.reshape(self.num_envs, -1)
        grid.index_add_(0, flat[m], torch.full((int(m.sum()),), -cfg.miss, device=self.device))
        flat, ok = self._flat_index(ends)
        m = ok & hit
        grid.index_add_(0, flat[m], torch.full((int(m.sum()),), cfg.hit, device=self.device))
        self.log_odds.clamp_(*cfg.clamp)

    def occupied(self) -> torch.Tensor:
        """Occupancy ``(N, X, Y, Z)`` bool (log-odds > 0)."""
        return self.log_odds > 0

    def update_window(self, pos: torch.Tensor) -> None:
        """Recompute every env's distance-field window around its drone at ``pos (N, 3)``."""
        cfg, n = self.config, self.num_envs
        w = cfg.window
        centre = torch.floor((pos[:, :2] - self.origin[:2]) / cfg.voxel).long()
        start = (centre - w // 2).clamp(min=0)
        start = torch.minimum(start, torch.tensor(self.shape[:2], device=self.device) - w)
        ar = torch.arange(w, device=self.device)
        ix = (start[:, 0, None] + ar)[:, :, None, None]
        iy = (start[:, 1, None] + ar)[:, None, :, None]
        iz = torch.arange(self.shape[2], device=self.device)[None, None, None, :]
        block = self.occupied()[torch.arange(n, device=self.device)[:, None, None, None], ix, iy, iz]
        self.sdf = signed_distance(block, cfg.voxel, cfg.sdf_cap)
        self.window_origin = torch.cat([self.origin[:2] + start.float() * cfg.voxel,
                                        self.origin[2:].expand(n, 1)], -1)

    def distance(self, points: torch.Tensor) -> torch.Tensor:
        """Signed distance ``(N, P)`` (m) at world points ``(N, P, 3)``, trilinear in the current
        windows, ``sdf_cap`` outside them; differentiable in ``points``."""
        cfg = self.config
        extent = torch.tensor([self.sdf.shape[1], self.sdf.shape[2], self.sdf.shape[3]], device=self.device) * cfg.voxel
        # Voxel centres sit at (i + 0.5) * voxel: align_corners=False maps [-1, 1] to the edges.
        unit = (points - self.window_origin[:, None]) / extent * 2 - 1  # (N, P, 3) in x, y, z order
        grid = unit[:, :, None, None, :]  # (N, P, 1, 1, 3): grid_sample reads (x -> W, y -> H, z -> D)
        volume = self.sdf.permute(0, 3, 2, 1)[:, None]  # (N, 1, Z, Y, X)
        value = F.grid_sample(volume, grid, mode="bilinear", padding_mode="border", align_corners=False)
        value = value.reshape(self.num_envs, -1)
        inside = (unit.abs() <= 1).all(-1)
        return torch.where(inside, value, torch.full_like(value, cfg.sdf_cap))
