"""Seeded, vectorised forest generator (SPEC §4, paper §4.4) -> padded geom tensors ``(N, G, ...)``.

A forest is a square of side ``2 * half_extent`` metres centred on home, filled with obstacles of
four kinds, each made of MuJoCo primitives:

- ``tree``: a vertical cylinder trunk standing on the ground (z from 0 to its height, taller than
  the 5 m flight ceiling of SPEC §3) and, with probability ``canopy_probability``, an ellipsoid
  canopy centred on the trunk top (above the flight ceiling with the defaults);
- ``bush``: an ellipsoid near the ground at a random yaw, its lower part sunk into the ground;
- ``rock``: an ellipsoid or a box at a uniformly random orientation, partly buried;
- ``log``: a fallen tree, a capsule lying horizontally on the ground at a random yaw.

Density (paper §4.4 gives 0.1 / 0.5 / 0.9 for simple / medium / complex; SPEC §4 reads these as
obstacles per 10 m^2) sets the number of obstacles: ``round(density * (2 * half_extent)^2)``,
split between the kinds by ``kind_fractions`` (largest remainder). The count is *fixed* for a
config, so the geom count ``G`` is fixed too and a subset of envs can be regenerated in place by
calling :func:`generate_forest` for those envs only. Obstacles whose footprint would touch a
keep-out disc (home and, if given, goal) are redrawn up to ``resample_rounds`` times; one still
touching a disc after that is disabled (all its geoms become ``GEOM_NONE``), so the enabled count
can be slightly below the nominal one near home/goal. Trees without canopy also leave their canopy
slot ``GEOM_NONE``.

Geom layout along ``G`` (see :func:`forest_layout`): ``[ground plane?] trunks canopies bushes
rocks logs``; ``trunks[i]`` and ``canopies[i]`` belong to the same tree.

Determinism: every draw goes through the passed generator, on the CPU, in an order and with
shapes that depend only on ``num_envs`` and the config (never on the values drawn), and the
result is moved to ``device`` at the end. Hence the same CPU generator state gives bit-identical
forests on every device. A generator on another device is used once to seed a private CPU
generator: reproducible, but a CUDA generator and a CPU generator with the same seed give
different forests (their streams differ) — pass a CPU generator for cross-device equality.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import mujoco
import torch

from .geometry import GEOM_NONE, quat_to_matrix, yaw_matrix

DENSITIES = {"simple": 0.01, "medium": 0.05, "complex": 0.09}
"""Obstacles per m^2 for the paper's three scenes (SPEC §4: paper's values per 10 m^2)."""

OBSTACLE_KINDS = ("tree", "bush", "rock", "log")

_PLANE = int(mujoco.mjtGeom.mjGEOM_PLANE)
_SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
_CAPSULE = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
_ELLIPSOID = int(mujoco.mjtGeom.mjGEOM_ELLIPSOID)
_CYLINDER = int(mujoco.mjtGeom.mjGEOM_CYLINDER)
_BOX = int(mujoco.mjtGeom.mjGEOM_BOX)

# Base colours (RGBA) of each part; each obstacle's colour is jittered by ``colour_jitter``.
_COLOURS = {
    "ground": (0.36, 0.42, 0.26, 1.0),
    "trunk": (0.40, 0.27, 0.16, 1.0),
    "canopy": (0.20, 0.45, 0.18, 1.0),
    "bush": (0.25, 0.52, 0.20, 1.0),
    "rock": (0.50, 0.50, 0.48, 1.0),
    "log": (0.45, 0.32, 0.20, 1.0),
}
_GROUND_GRID = 1.0  # MuJoCo planes need a positive grid spacing (size[2]); rendering only.


def _default_fractions() -> dict[str, float]:
    return {"tree": 0.6, "bush": 0.2, "rock": 0.1, "log": 0.1}


@dataclass
class ForestConfig:
    """Parameters of the forest generator; ranges are ``(low, high)`` drawn uniformly."""

    density: str | float = "medium"
    """Obstacles per m^2: a name in :data:`DENSITIES` or a non-negative number."""
    half_extent: float = 26.0
    """Half side (m) of the square forest centred on (0, 0): goal radius 20 m + 6 m margin."""
    keep_out_radius: float = 2.0
    """No obstacle footprint comes closer than this (m) to home or goal (horizontal)."""
    resample_rounds: int = 8
    """Redraws of an obstacle centre inside a keep-out disc before the obstacle is disabled."""
    kind_fractions: dict[str, float] = field(default_factory=_default_fractions)
    """Share of each kind in :data:`OBSTACLE_KINDS`; non-negative, summing to 1 (a missing kind: 0)."""
    trunk_radius: tuple[float, float] = (0.15, 0.45)
    """Trunk cylinder radius (m)."""
    trunk_height: tuple[float, float] = (8.0, 16.0)
    """Trunk height (m); keep it above the flight ceiling (5 m) so flying over is no way out."""
    canopy_probability: float = 0.7
    """Probability that a tree has a canopy ellipsoid on its top."""
    canopy_radius: tuple[float, float] = (1.0, 2.5)
    """Horizontal semi-axes (m) of the canopy, drawn independently, at a random yaw."""
    canopy_half_height: tuple[float, float] = (1.0, 2.0)
    """Vertical semi-axis (m) of the canopy; its bottom is at trunk height minus this."""
    bush_radius: tuple[float, float] = (0.4, 1.2)
    """Horizontal semi-axes (m) of a bush ellipsoid, drawn independently, at a random yaw."""
    bush_half_height: tuple[float, float] = (0.6, 1.6)
    """Vertical semi-axis (m) of a bush. With ``bush_emergence`` the tops reach 1-3.2 m, so about
    half the bushes stand in the default 2 m flight band: undergrowth the camera must see, not only
    trunks (with bushes below the flight altitude a goal-seeker that ignores the camera succeeded
    as often as the paper's SAC_FAE)."""
    bush_emergence: tuple[float, float] = (0.6, 1.0)
    """Bush centre height as a fraction of its vertical semi-axis (the rest is below ground)."""
    rock_size: tuple[float, float] = (0.2, 0.8)
    """Semi-axes / half-sizes (m) of a rock, each drawn independently."""
    rock_box_fraction: float = 0.5
    """Probability that a rock is a box (else an ellipsoid)."""
    rock_emergence: tuple[float, float] = (0.3, 0.8)
    """Fraction of a rock's vertical extent above the ground."""
    log_radius: tuple[float, float] = (0.15, 0.35)
    """Radius (m) of a fallen log (capsule resting on the ground)."""
    log_half_length: tuple[float, float] = (1.0, 3.0)
    """Half length (m) of the log's cylindrical part."""
    ground_plane: bool = True
    """Put a ground plane (z = 0) as geom 0."""
    ground_half_size: float = 0.0
    """Half size (m) of the ground plane; 0 means infinite (MuJoCo plane semantics)."""
    colour_jitter: float = 0.06
    """Colour variation between obstacles (brightness +- 2x this, tint +- 0.3x), for MuJoCo's viewer."""

    def __post_init__(self) -> None:
        _ = self.density_per_m2  # raises on an unknown name or a bad number
        if not self.half_extent > 0:
            raise ValueError(f"ForestConfig.half_extent must be > 0, got {self.half_extent!r}")
        for name in ("keep_out_radius", "ground_half_size", "colour_jitter"):
            if not getattr(self, name) >= 0:
                raise ValueError(f"ForestConfig.{name} must be >= 0, got {getattr(self, name)!r}")
        if not (isinstance(self.resample_rounds, int) and self.resample_rounds >= 0):
            raise ValueError(f"ForestConfig.resample_rounds must be an int >= 0, got {self.resample_rounds!r}")
        for name in ("canopy_probability", "rock_box_fraction"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"ForestConfig.{name} must be in [0, 1], got {getattr(self, name)!r}")
        unknown = sorted(set(self.kind_fractions) - set(OBSTACLE_KINDS))
        if unknown:
            raise ValueError(f"unknown obstacle kind(s) {unknown} in kind_fractions; accepted: {list(OBSTACLE_KINDS)}")
        values = list(self.kind_fractions.values())
        if any(not v >= 0 for v in values) or not math.isclose(sum(values), 1.0, abs_tol=1e-6):
            raise ValueError(f"kind_fractions must be >= 0 and sum to 1, got {self.kind_fractions!r}")
        positive = ("trunk_radius", "trunk_height", "canopy_radius", "canopy_half_height", "bush_radius",
                    "bush_half_height", "rock_size", "log_radius", "log_half_length")
        unit = ("bush_emergence", "rock_emergence")
        for name in positive + unit:
            low, high = getattr(self, name)
            if not 0 < low <= high or (name in unit and high > 1):
                bound = "0 < low <= high <= 1" if name in unit else "0 < low <= high"
                raise ValueError(f"ForestConfig.{name} must satisfy {bound}, got {(low, high)!r}")

    @property
    def density_per_m2(self) -> float:
        """The density resolved to obstacles per m^2."""
        if isinstance(self.density, str):
            if self.density not in DENSITIES:
                raise ValueError(f"unknown forest density {self.density!r}; accepted names: {sorted(DENSITIES)} "
                                 "or a number of obstacles per m^2")
            return DENSITIES[self.density]
        value = float(self.density)
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"forest density must be a finite number >= 0 per m^2, got {self.density!r}")
        return value


def forest_obstacle_counts(config: ForestConfig) -> dict[str, int]:
    """Nominal number of obstacles of each kind: ``round(density * area)`` split by largest remainder."""
    total = round(config.density_per_m2 * (2.0 * config.half_extent) ** 2)
    shares = [config.kind_fractions.get(kind, 0.0) * total for kind in OBSTACLE_KINDS]
    counts = [math.floor(s) for s in shares]
    by_remainder = sorted(range(len(shares)), key=lambda i: (counts[i] - shares[i], i))
    for i in by_remainder[: total - sum(counts)]:
        counts[i] += 1
    return dict(zip(OBSTACLE_KINDS, counts))


def forest_obstacle_count(config: ForestConfig) -> int:
    """Nominal number of obstacles (before keep-out disabling); a tree counts once."""
    return sum(forest_obstacle_counts(config).values())


def forest_layout(config: ForestConfig) -> dict[str, slice]:
    """Slices along ``G`` of each part: ``ground`` (maybe empty), ``trunk``, ``canopy``, ``bush``, ``rock``, ``log``."""
    counts = forest_obstacle_counts(config)
    sizes = [("ground", int(config.ground_plane)), ("trunk", counts["tree"]), ("canopy", counts["tree"]),
             ("bush", counts["bush"]), ("rock", counts["rock"]), ("log", counts["log"])]
    layout, start = {}, 0
    for part, n in sizes:
        layout[part] = slice(start, start + n)
        start += n
    return layout


def forest_geom_count(config: ForestConfig) -> int:
    """``G``, the fixed number of geom slots per env for this config."""
    return forest_layout(config)["log"].stop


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
    each obstacle takes its first admissible candidate. Returns the centres and an enabled mask.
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
    return xy, ok.any(dim=0)


def _colour(gen, part: str, shape: tuple[int, ...], jitter: float) -> torch.Tensor:
    # Mostly a brightness change (keeps bark brown and leaves green), plus a faint tint.
    base = torch.tensor(_COLOURS[part])
    noise = 2.0 * torch.rand((*shape, 4), generator=gen) - 1.0
    rgb = base[:3] * (1.0 + 2.0 * jitter * noise[..., :1]) + 0.3 * jitter * noise[..., 1:]
    return torch.cat([rgb.clamp(0.0, 1.0), base[3:].expand(*shape, 1)], dim=-1)


def _block(geom_type, pos, rot, size, rgba):
    return {"geom_type": geom_type.to(torch.int32), "geom_pos": pos, "geom_rot": rot, "geom_size": size,
            "geom_rgba": rgba}


def _trees(gen, shape, discs, config):
    radius = _uniform(gen, config.trunk_radius, shape)
    height = _uniform(gen, config.trunk_height, shape)
    has_canopy = torch.rand(shape, generator=gen) < config.canopy_probability
    canopy_axes = torch.stack([_uniform(gen, config.canopy_radius, shape), _uniform(gen, config.canopy_radius, shape),
                               _uniform(gen, config.canopy_half_height, shape)], dim=-1)
    canopy_yaw = _uniform(gen, (-math.pi, math.pi), shape)
    footprint = torch.where(has_canopy, torch.maximum(radius, canopy_axes[..., :2].amax(-1)), radius)
    xy, enabled = _place(gen, footprint, discs, config)
    zeros = torch.zeros(shape)
    trunk = _block(torch.full(shape, _CYLINDER), torch.stack([xy[..., 0], xy[..., 1], 0.5 * height], -1),
                   torch.eye(3).expand(*shape, 3, 3), torch.stack([radius, 0.5 * height, zeros], -1),
                   _colour(gen, "trunk", shape, config.colour_jitter))
    canopy = _block(torch.where(has_canopy, _ELLIPSOID, GEOM_NONE), torch.stack([xy[..., 0], xy[..., 1], height], -1),
                    yaw_matrix(canopy_yaw), canopy_axes, _colour(gen, "canopy", shape, config.colour_jitter))
    return [(trunk, enabled), (canopy, enabled)]


def _bushes(gen, shape, discs, config):
    axes = torch.stack([_uniform(gen, config.bush_radius, shape), _uniform(gen, config.bush_radius, shape),
                        _uniform(gen, config.bush_half_height, shape)], dim=-1)
    z = axes[..., 2] * _uniform(gen, config.bush_emergence, shape)
    yaw = _uniform(gen, (-math.pi, math.pi), shape)
    xy, enabled = _place(gen, axes[..., :2].amax(-1), discs, config)
    bush = _block(torch.full(shape, _ELLIPSOID), torch.cat([xy, z[..., None]], -1), yaw_matrix(yaw), axes,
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
    rock = _block(torch.where(is_box, _BOX, _ELLIPSOID), torch.cat([xy, z[..., None]], -1), rot, half,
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
    log = _block(torch.full(shape, _CAPSULE), torch.cat([xy, radius[..., None]], -1), rot,
                 torch.stack([radius, half_length, torch.zeros(shape)], -1),
                 _colour(gen, "log", shape, config.colour_jitter))
    return [(log, enabled)]


_KIND_BUILDERS = {"tree": _trees, "bush": _bushes, "rock": _rocks, "log": _logs}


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
        ground = _block(torch.full(shape, _PLANE), torch.zeros(*shape, 3), torch.eye(3).expand(*shape, 3, 3),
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
