"""Seeded, vectorised forest generator (docs/DESIGN.md §4, paper §4.4) -> padded geom tensors ``(N, G, ...)``.

A forest is a square of side ``2 * half_extent`` metres centred on home, filled with obstacles of
the kinds of ``envs/forest_config.py`` (its docstring describes the two styles, ``wild`` and
``sparse``, and how the paper's densities map to counts), each made of MuJoCo primitives:

- ``tree``: a vertical cylinder trunk standing on the ground, with probability
  ``canopy_probability`` an ellipsoid canopy centred on the trunk top, and ``branches_per_tree``
  branch slots, each holding with probability ``branch_probability`` a capsule that leaves the
  trunk axis at ``branch_height`` (starting inside the bark) at a random azimuth and pitch;
- ``sapling``: a thin cylinder trunk from the ground to an ellipsoid crown centred on its top;
- ``bush``: an ellipsoid near the ground at a random yaw, its lower part sunk into the ground;
- ``leaning``: a capsule whose lower end rests on the ground, tilted from the vertical;
- ``rock``: an ellipsoid or a box at a uniformly random orientation, partly buried;
- ``log``: a fallen tree, a capsule lying horizontally on the ground at a random yaw.

The number of obstacles is ``round(density * (2 * half_extent)^2)``, split between the kinds by
``kind_fractions`` (largest remainder). The count is *fixed* for a config, so the geom count ``G``
is fixed too and a subset of envs can be regenerated in place by calling :func:`generate_forest`
for those envs only. Obstacles whose footprint (its horizontal reach, branches included) would
touch a keep-out disc (home and, if given, goal) are redrawn up to ``resample_rounds`` times; one
still touching a disc after that is disabled (all its geoms become ``GEOM_NONE``), so the enabled
count can be slightly below the nominal one near home/goal. Trees without canopy and empty branch
slots are ``GEOM_NONE`` too. Geom layout along ``G``: ``forest_config.forest_layout``.

Determinism: every draw goes through the passed generator, on the CPU, in an order and with
shapes that depend only on ``num_envs`` and the config (never on the values drawn), and the
result is moved to ``device`` at the end. Hence the same CPU generator state gives bit-identical
forests on every device. A generator on another device is used once to seed a private CPU
generator: reproducible, but a CUDA generator and a CPU generator with the same seed give
different forests (their streams differ) — pass a CPU generator for cross-device equality.
A kind with no obstacles draws nothing, so the ``sparse`` style draws exactly what the generator
of earlier releases drew (same forests for the same seed; a test pins them).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch

from .forest_config import (DENSITY_NAMES, FOREST_STYLES, OBSTACLE_KINDS, PAPER_DENSITIES, PARTS, ForestConfig,
                            forest_geom_count, forest_layout, forest_obstacle_count, forest_obstacle_counts,
                            style_densities)
from .geometry import GEOM_NONE, GeomType, quat_to_matrix, yaw_matrix

__all__ = ["DENSITY_NAMES", "FOREST_STYLES", "OBSTACLE_KINDS", "PAPER_DENSITIES", "PARTS",
           "ForestConfig", "forest_geom_count", "forest_layout", "forest_obstacle_count",
           "forest_obstacle_counts", "generate_forest", "style_densities"]


# Base colours (RGBA) of each part; each obstacle's colour is jittered by ``colour_jitter``.
_COLOURS = {
    "ground": (0.36, 0.42, 0.26, 1.0),
    "trunk": (0.40, 0.27, 0.16, 1.0),
    "canopy": (0.20, 0.45, 0.18, 1.0),
    "branch": (0.35, 0.25, 0.15, 1.0),
    "crown": (0.27, 0.55, 0.22, 1.0),
    "bush": (0.25, 0.52, 0.20, 1.0),
    "leaning": (0.48, 0.40, 0.30, 1.0),
    "rock": (0.50, 0.50, 0.48, 1.0),
    "log": (0.45, 0.32, 0.20, 1.0),
}
_GROUND_GRID = 1.0  # MuJoCo planes need a positive grid spacing (size[2]); rendering only.


def _uniform(gen: torch.Generator, bounds: tuple[float, float], shape: tuple[int, ...]) -> torch.Tensor:
    low, high = bounds
    return low + (high - low) * torch.rand(shape, generator=gen)


def _as_xy(value, num_envs: int, name: str) -> torch.Tensor:
    xy = torch.as_tensor(value, dtype=torch.float32).detach().to("cpu")
    if xy.shape == (2,):
        xy = xy.expand(num_envs, 2)
    if xy.shape != (num_envs, 2):
        raise ValueError(f"{name} must have shape (2,) or (num_envs, 2) = ({num_envs}, 2), got {tuple(xy.shape)}")
    return xy


def _cpu_generator(generator: torch.Generator) -> torch.Generator:
    if not isinstance(generator, torch.Generator):
        raise TypeError(f"generator must be a torch.Generator, got {type(generator).__name__}")
    if generator.device.type == "cpu":
        return generator
    seed = torch.randint(0, 2**62, (1,), generator=generator, device=generator.device)
    return torch.Generator().manual_seed(int(seed.item()))


def _place(gen, footprint, discs, config):
    """Centres ``(N, n, 2)`` uniform in the square, redrawn while a footprint touches a keep-out disc.

    All ``resample_rounds + 1`` candidate rounds are drawn at once (fixed generator consumption);
    each obstacle takes its first admissible candidate. Returns the centres and an enabled mask
    (with ``obstacle_fraction < 1`` each obstacle is also kept with that probability).
    """
    num_envs, n = footprint.shape
    rounds = config.resample_rounds + 1
    xy = (2.0 * torch.rand((rounds, num_envs, n, 2), generator=gen) - 1.0) * config.half_extent
    min_dist2 = (config.keep_out_radius + footprint) ** 2
    ok = torch.ones((rounds, num_envs, n), dtype=torch.bool)
    for disc in discs:  # home, goal: (N, 2)
        dist2 = (xy - disc[None, :, None, :]).square().sum(-1)
        ok &= dist2 > min_dist2
    first = ok.to(torch.uint8).argmax(dim=0)  # first admissible round (0 if none: masked below)
    xy = xy.gather(0, first[None, :, :, None].expand(1, num_envs, n, 2)).squeeze(0)
    enabled = ok.any(dim=0)
    if config.obstacle_fraction < 1.0:  # thinned forest (density curricula): drawn only then
        enabled &= torch.rand((num_envs, n), generator=gen) < config.obstacle_fraction
    return xy, enabled


def _colour(gen, part: str, shape: tuple[int, ...], jitter: float) -> torch.Tensor:
    # Mostly a brightness change (keeps bark brown and leaves green), plus a faint tint.
    base = torch.tensor(_COLOURS[part])
    noise = 2.0 * torch.rand((*shape, 4), generator=gen) - 1.0
    rgb = base[:3] * (1.0 + 2.0 * jitter * noise[..., :1]) + 0.3 * jitter * noise[..., 1:]
    return torch.cat([rgb.clamp(0.0, 1.0), base[3:].expand(*shape, 1)], dim=-1)


def _block(geom_type, pos, rot, size, rgba):
    return {"geom_type": geom_type.to(torch.int32), "geom_pos": pos, "geom_rot": rot, "geom_size": size,
            "geom_rgba": rgba}


def _pitch_matrix(angle: torch.Tensor) -> torch.Tensor:
    """Rotation about the local y axis by ``angle``: maps local z to ``(sin a, 0, cos a)``."""
    c, s = torch.cos(angle), torch.sin(angle)
    zero, one = torch.zeros_like(angle), torch.ones_like(angle)
    return torch.stack([torch.stack([c, zero, s], -1), torch.stack([zero, one, zero], -1),
                        torch.stack([-s, zero, c], -1)], -2)


def _axis_matrix(azimuth: torch.Tensor, from_vertical: torch.Tensor) -> torch.Tensor:
    """World-from-geom rotation whose local z axis points at ``azimuth``, ``from_vertical`` off +z."""
    return yaw_matrix(azimuth) @ _pitch_matrix(from_vertical)


def _trees(gen, shape, discs, config):
    radius = _uniform(gen, config.trunk_radius, shape)
    height = _uniform(gen, config.trunk_height, shape)
    has_canopy = torch.rand(shape, generator=gen) < config.canopy_probability
    canopy_axes = torch.stack([_uniform(gen, config.canopy_radius, shape), _uniform(gen, config.canopy_radius, shape),
                               _uniform(gen, config.canopy_half_height, shape)], dim=-1)
    canopy_yaw = _uniform(gen, (-math.pi, math.pi), shape)
    # Branches: (N, n, B) draws; none at all with B = 0 (the sparse style's stream is unchanged).
    bshape = (*shape, config.branches_per_tree)
    has_branch = torch.rand(bshape, generator=gen) < config.branch_probability
    b_radius = _uniform(gen, config.branch_radius, bshape)
    b_half = _uniform(gen, config.branch_half_length, bshape)
    b_height = _uniform(gen, config.branch_height, bshape)
    b_pitch = torch.deg2rad(_uniform(gen, config.branch_pitch_deg, bshape))
    b_azimuth = _uniform(gen, (-math.pi, math.pi), bshape)
    has_branch &= b_height < height[..., None]  # a branch leaves the trunk below its top
    b_start = 0.8 * radius[..., None]  # from the axis, inside the bark, so the branch looks attached
    b_reach = b_start * torch.cos(b_pitch) + 2 * b_half * torch.cos(b_pitch) + b_radius
    footprint = torch.where(has_canopy, torch.maximum(radius, canopy_axes[..., :2].amax(-1)), radius)
    if config.branches_per_tree:
        footprint = torch.maximum(footprint, torch.where(has_branch, b_reach, 0.0).amax(-1))
    xy, enabled = _place(gen, footprint, discs, config)
    zeros = torch.zeros(shape)
    trunk = _block(torch.full(shape, GeomType.CYLINDER), torch.stack([xy[..., 0], xy[..., 1], 0.5 * height], -1),
                   torch.eye(3).expand(*shape, 3, 3), torch.stack([radius, 0.5 * height, zeros], -1),
                   _colour(gen, "trunk", shape, config.colour_jitter))
    canopy = _block(torch.where(has_canopy, GeomType.ELLIPSOID, GEOM_NONE), torch.stack([xy[..., 0], xy[..., 1], height], -1),
                    yaw_matrix(canopy_yaw), canopy_axes, _colour(gen, "canopy", shape, config.colour_jitter))
    # Capsule axis = local z, pointing (cos p cos a, cos p sin a, sin p): pi/2 - p off the vertical.
    rot = _axis_matrix(b_azimuth, 0.5 * math.pi - b_pitch)
    direction = rot[..., :, 2]
    root = torch.cat([xy[..., None, :].expand(*bshape, 2), b_height[..., None]], -1)
    centre = root + (b_start + b_half)[..., None] * direction
    branch = _block(torch.where(has_branch, GeomType.CAPSULE, GEOM_NONE), centre, rot,
                    torch.stack([b_radius, b_half, torch.zeros(bshape)], -1),
                    _colour(gen, "branch", bshape, config.colour_jitter))
    n, b = shape[-1], config.branches_per_tree
    branch = {k: v.reshape(shape[0], n * b, *v.shape[3:]) for k, v in branch.items()}
    branch_enabled = enabled[..., None].expand(*bshape).reshape(shape[0], n * b)
    return [(trunk, enabled), (canopy, enabled), (branch, branch_enabled)]


def _saplings(gen, shape, discs, config):
    radius = _uniform(gen, config.sapling_trunk_radius, shape)
    crown_z = _uniform(gen, config.sapling_crown_height, shape)
    axes = torch.stack([_uniform(gen, config.sapling_crown_radius, shape),
                        _uniform(gen, config.sapling_crown_radius, shape),
                        _uniform(gen, config.sapling_crown_half_height, shape)], dim=-1)
    yaw = _uniform(gen, (-math.pi, math.pi), shape)
    xy, enabled = _place(gen, torch.maximum(radius, axes[..., :2].amax(-1)), discs, config)
    trunk = _block(torch.full(shape, GeomType.CYLINDER), torch.cat([xy, 0.5 * crown_z[..., None]], -1),
                   torch.eye(3).expand(*shape, 3, 3), torch.stack([radius, 0.5 * crown_z, torch.zeros(shape)], -1),
                   _colour(gen, "trunk", shape, config.colour_jitter))
    crown = _block(torch.full(shape, GeomType.ELLIPSOID), torch.cat([xy, crown_z[..., None]], -1), yaw_matrix(yaw), axes,
                   _colour(gen, "crown", shape, config.colour_jitter))
    return [(trunk, enabled), (crown, enabled)]


def _leaning(gen, shape, discs, config):
    radius = _uniform(gen, config.leaning_radius, shape)
    half = _uniform(gen, config.leaning_half_length, shape)
    tilt = torch.deg2rad(_uniform(gen, config.leaning_tilt_deg, shape))
    azimuth = _uniform(gen, (-math.pi, math.pi), shape)
    # Placed by the centre of its ground shadow; the segment's lower end is on the ground.
    xy, enabled = _place(gen, half * torch.sin(tilt) + radius, discs, config)
    rot = _axis_matrix(azimuth, tilt)
    pos = torch.cat([xy, (half * torch.cos(tilt))[..., None]], -1)
    trunk = _block(torch.full(shape, GeomType.CAPSULE), pos, rot, torch.stack([radius, half, torch.zeros(shape)], -1),
                   _colour(gen, "leaning", shape, config.colour_jitter))
    return [(trunk, enabled)]


def _bushes(gen, shape, discs, config):
    axes = torch.stack([_uniform(gen, config.bush_radius, shape), _uniform(gen, config.bush_radius, shape),
                        _uniform(gen, config.bush_half_height, shape)], dim=-1)
    z = axes[..., 2] * _uniform(gen, config.bush_emergence, shape)
    yaw = _uniform(gen, (-math.pi, math.pi), shape)
    xy, enabled = _place(gen, axes[..., :2].amax(-1), discs, config)
    bush = _block(torch.full(shape, GeomType.ELLIPSOID), torch.cat([xy, z[..., None]], -1), yaw_matrix(yaw), axes,
                  _colour(gen, "bush", shape, config.colour_jitter))
    return [(bush, enabled)]


def _rocks(gen, shape, discs, config):
    half = torch.stack([_uniform(gen, config.rock_size, shape) for _ in range(3)], dim=-1)
    is_box = torch.rand(shape, generator=gen) < config.rock_box_fraction
    # A normalised 4-D Gaussian is a uniformly distributed rotation (Shoemake / Marsaglia).
    rot = quat_to_matrix(torch.randn((*shape, 4), generator=gen))
    # Vertical half-extent of the rotated shape: support function along world z.
    row_z = rot[..., 2, :] * half
    extent_z = torch.where(is_box, row_z.abs().sum(-1), row_z.norm(dim=-1))
    emergence = _uniform(gen, config.rock_emergence, shape)
    z = extent_z * (2.0 * emergence - 1.0)
    footprint = torch.where(is_box, half.norm(dim=-1), half.amax(-1))  # bounding-sphere radius
    xy, enabled = _place(gen, footprint, discs, config)
    rock = _block(torch.where(is_box, GeomType.BOX, GeomType.ELLIPSOID), torch.cat([xy, z[..., None]], -1), rot, half,
                  _colour(gen, "rock", shape, config.colour_jitter))
    return [(rock, enabled)]


def _logs(gen, shape, discs, config):
    radius = _uniform(gen, config.log_radius, shape)
    half_length = _uniform(gen, config.log_half_length, shape)
    yaw = _uniform(gen, (-math.pi, math.pi), shape)
    # Capsule axis is the geom's local z; pitch it onto world x, then yaw it.
    lie_down = torch.tensor([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    rot = yaw_matrix(yaw) @ lie_down
    xy, enabled = _place(gen, half_length + radius, discs, config)
    log = _block(torch.full(shape, GeomType.CAPSULE), torch.cat([xy, radius[..., None]], -1), rot,
                 torch.stack([radius, half_length, torch.zeros(shape)], -1),
                 _colour(gen, "log", shape, config.colour_jitter))
    return [(log, enabled)]


_KIND_BUILDERS = {"tree": _trees, "sapling": _saplings, "bush": _bushes, "leaning": _leaning, "rock": _rocks,
                  "log": _logs}
assert tuple(_KIND_BUILDERS) == OBSTACLE_KINDS  # blocks come out in the order of PARTS


def generate_forest(
    num_envs: int,
    config: ForestConfig,
    generator: torch.Generator,
    device: torch.device | str = "cpu",
    home_xy: Sequence[float] | torch.Tensor | None = None,
    goal_xy: Sequence[float] | torch.Tensor | None = None,
) -> dict[str, torch.Tensor]:
    """Draw ``num_envs`` independent forests as padded geom tensors (scene contract, ``envs/__init__``).

    Args:
        num_envs: number of forests ``N`` (>= 1).
        config: the :class:`ForestConfig`.
        generator: source of every random draw (see the module docstring on devices).
        device: where the returned tensors live.
        home_xy: keep-out centre, ``(2,)`` or ``(N, 2)``; default ``(0, 0)``.
        goal_xy: optional second keep-out centre per env, ``(2,)`` or ``(N, 2)``.

    Returns:
        ``geom_type (N, G) int32`` (``mujoco.mjtGeom`` codes, ``GEOM_NONE`` = -1 for disabled
        slots), ``geom_pos (N, G, 3)``, ``geom_rot (N, G, 3, 3)`` (world-from-geom),
        ``geom_size (N, G, 3)`` (MuJoCo size semantics, unused entries 0) and
        ``geom_rgba (N, G, 4)``, all float32 except the type, with ``G = forest_geom_count(config)``.
        Disabled slots have zero position and size and an identity rotation.
    """
    if not isinstance(config, ForestConfig):
        raise TypeError(f"config must be a ForestConfig, got {type(config).__name__}")
    if not (isinstance(num_envs, int) and num_envs >= 1):
        raise ValueError(f"num_envs must be an int >= 1, got {num_envs!r}")
    gen = _cpu_generator(generator)
    discs = [_as_xy((0.0, 0.0) if home_xy is None else home_xy, num_envs, "home_xy")]
    if goal_xy is not None:
        discs.append(_as_xy(goal_xy, num_envs, "goal_xy"))

    blocks = []
    if config.ground_plane:
        shape = (num_envs, 1)
        half = config.ground_half_size
        ground = _block(torch.full(shape, GeomType.PLANE), torch.zeros(*shape, 3), torch.eye(3).expand(*shape, 3, 3),
                        torch.tensor([half, half, _GROUND_GRID]).expand(*shape, 3),
                        torch.tensor(_COLOURS["ground"]).expand(*shape, 4))
        blocks.append((ground, torch.ones(shape, dtype=torch.bool)))
    for kind, n in forest_obstacle_counts(config).items():
        blocks.extend(_KIND_BUILDERS[kind](gen, (num_envs, n), discs, config))

    out = {}
    enabled = torch.cat([mask for _, mask in blocks], dim=1)
    for key in ("geom_type", "geom_pos", "geom_rot", "geom_size", "geom_rgba"):
        out[key] = torch.cat([block[key] for block, _ in blocks], dim=1)
    enabled &= out["geom_type"] != GEOM_NONE
    out["geom_type"] = torch.where(enabled, out["geom_type"], GEOM_NONE).to(torch.int32)
    for key in ("geom_pos", "geom_size", "geom_rgba"):
        out[key] = torch.where(enabled[..., None], out[key], 0.0).float()
    eye = torch.eye(3).expand_as(out["geom_rot"])
    out["geom_rot"] = torch.where(enabled[..., None, None], out["geom_rot"], eye).float()
    return {key: value.contiguous().to(device) for key, value in out.items()}
