"""Exact Euclidean distance transform of batched 3-D voxel grids, in torch.

The squared Euclidean distance to the nearest marked voxel is separable: with
``f_0 = 0`` on marked voxels and ``inf`` elsewhere, the transform along one axis
``f_k(x) = min_q (x - q)^2 + f_{k-1}(q)`` applied along x, then y, then z gives the exact squared
distance (Felzenszwalb & Huttenlocher, "Distance transforms of sampled functions", 2012). Each 1-D
pass is done here by brute force over a band of ``±band`` voxels around each voxel (an
``L x (2 band + 1)`` minimum per line), which vectorises over the batch and every other axis. It
is exact for every distance up to ``band`` voxels (each axis offset of such a nearest voxel is
within the band); larger distances come out at least ``band`` voxels, which is all a capped
distance field needs (``band=None``: the whole line, exact everywhere).
"""

from __future__ import annotations

import torch

__all__ = ["squared_edt", "signed_distance"]


def _pass(f: torch.Tensor, dim: int, spacing: float, band: int | None) -> torch.Tensor:
    """One 1-D pass along ``dim`` of a batched grid of squared distances."""
    f = f.movedim(dim, -1)
    n = f.shape[-1]
    if band is None or 2 * band + 1 >= n:
        q = torch.arange(n, device=f.device, dtype=f.dtype) * spacing
        out = (f[..., None, :] + (q[:, None] - q[None, :]) ** 2).amin(-1)  # min over q for every x
    else:
        offsets = torch.arange(-band, band + 1, device=f.device, dtype=f.dtype) * spacing
        padded = torch.nn.functional.pad(f, (band, band), value=float("inf"))
        out = (padded.unfold(-1, 2 * band + 1, 1) + offsets ** 2).amin(-1)  # (..., n)
    return out.movedim(-1, dim)


def squared_edt(marked: torch.Tensor, spacing: float = 1.0, band: int | None = None) -> torch.Tensor:
    """Squared distance ``(B, X, Y, Z)`` from every voxel centre to the nearest ``marked`` voxel
    centre, in units of ``spacing``; ``inf`` where nothing is marked (within the band)."""
    if marked.dim() != 4 or marked.dtype != torch.bool:
        raise ValueError(f"marked must be a bool tensor (B, X, Y, Z), got {marked.dtype} {tuple(marked.shape)}")
    f = torch.where(marked, 0.0, float("inf")).to(torch.float32)
    for dim in (1, 2, 3):
        f = _pass(f, dim, spacing, band)
    return f


def signed_distance(occupied: torch.Tensor, spacing: float, cap: float) -> torch.Tensor:
    """Signed distance (metres) between voxel centres and the occupied set, capped at ``cap``:
    in free space the distance to the nearest occupied voxel centre (exact up to the cap), inside
    an occupied voxel ``-spacing / 2`` (the planners only need the field's slope at the surface,
    which trilinear interpolation between these values gives)."""
    band = int(cap / spacing) + 1
    outside = squared_edt(occupied, spacing, band).sqrt().clamp(max=cap)
    return torch.where(occupied, torch.full_like(outside, -0.5 * spacing), outside)
