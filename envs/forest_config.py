"""ForestConfig: the parameters of the forest generator (``envs/forest.py``), grouped in *styles*.

A style is a complete set of generator values plus its own table of named densities; every field
a caller leaves at ``None`` takes its style's value, so the values of each style are written in
exactly one place (:data:`FOREST_STYLES`) and ``ForestConfig(style="sparse")`` is today's forest
of an earlier release while ``ForestConfig()`` is the default.

``wild`` (the default) — paper §4.4's "intricate wild" forests, clutter at every height of the
flight band (0.3-5 m), every piece a MuJoCo primitive so the depth camera stays exact:

- ``tree``: a vertical cylinder trunk of widely varied radius (0.08-0.5 m) reaching above the
  5 m ceiling, a high canopy ellipsoid (above the band, seen as sky cover), and up to
  ``branches_per_tree`` branches: thin capsules leaving the trunk at 1-5 m at a random azimuth
  and pitch;
- ``sapling``: a young, low-crowned tree: a thin trunk under a crown ellipsoid centred at
  2-4.5 m, so leaves fill the middle and top of the band;
- ``bush``: undergrowth, an ellipsoid whose top is at 0.6-2.4 m, partly sunk in the ground;
- ``leaning``: a dead trunk standing on the ground at 20-60° from the vertical (a capsule),
  crossing the band obliquely.

Rocks and logs stay on the ground below 0.3 m of clearance of anything flying, so they never
mattered to flight; ``wild`` has none.

``sparse`` — the forests of releases before the wild style (kept so earlier figures stay
reproducible): trunks with canopies above 6 m, bushes, rocks and fallen logs, at 0.01 / 0.05 /
0.09 obstacles per m² (the paper's 0.1 / 0.5 / 0.9 read as obstacles per 10 m²).

How the paper's densities map to counts (``wild``). The paper gives 0.1 / 0.5 / 0.9 for its
simple / medium / complex UE4 scenes in a unit ("m⁻³") that cannot be taken literally, and its
scenes are known by difficulty only. So the wild presets are calibrated by blind flight: the
goal-seeking controller, which never looks at the camera, succeeds in 0.40-0.60 / 0.15-0.30 /
≤ 0.10 of 100 seeded episodes (``recipes/forest_difficulty.py``; figures in BENCHMARKS.md). The
paper's 1 : 5 : 9 ratio is kept in the undergrowth: a wild forest of paper density ``d`` holds
``WILD_BASE_PER_M2`` obstacles per m² of standing trees (the same in all three scenes) plus
``WILD_CLUTTER_PER_M2 · d / 0.1`` per m² of clutter, shared between the kinds by
``kind_fractions``; the clutter per m² of simple / medium / complex is thus exactly 1 : 5 : 9.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from .config_tree import ConfigError

OBSTACLE_KINDS = ("tree", "sapling", "bush", "leaning", "rock", "log")
"""Every obstacle kind the generator can draw (a style gives each a share)."""

DENSITY_NAMES = ("empty", "simple", "medium", "complex")
"""Named densities: an open field (no obstacles) and the paper's three scenes (§4.4), which each
style maps to obstacles per m²."""

PAPER_DENSITIES = {"simple": 0.1, "medium": 0.5, "complex": 0.9}
"""The paper's density numbers for its three scenes (§4.4), in its own (unusable) unit."""

WILD_BASE_PER_M2 = 0.02
"""Wild style: obstacles per m² present in every scene, whatever its paper density."""
WILD_CLUTTER_PER_M2 = 0.018
"""Wild style: obstacles per m² per 0.1 of paper density (so 1 : 5 : 9 across the scenes)."""


def _wild_densities() -> dict[str, float]:
    scenes = {name: WILD_BASE_PER_M2 + WILD_CLUTTER_PER_M2 * d / 0.1 for name, d in PAPER_DENSITIES.items()}
    return {"empty": 0.0, **scenes}


_SHARED_SHAPES: dict = {
    "trunk_height": (8.0, 16.0),
    "canopy_probability": 0.7,
    "canopy_half_height": (1.0, 2.0),
    "branch_radius": (0.04, 0.1),
    "branch_half_length": (0.4, 1.2),
    "branch_height": (1.0, 5.0),
    "branch_pitch_deg": (-15.0, 40.0),
    "sapling_trunk_radius": (0.04, 0.12),
    "sapling_crown_height": (2.0, 4.5),
    "sapling_crown_radius": (0.6, 1.4),
    "sapling_crown_half_height": (0.6, 1.5),
    "leaning_radius": (0.08, 0.25),
    "leaning_half_length": (2.0, 4.5),
    "leaning_tilt_deg": (20.0, 60.0),
    "rock_size": (0.2, 0.8),
    "rock_box_fraction": 0.5,
    "rock_emergence": (0.3, 0.8),
    "log_radius": (0.15, 0.35),
    "log_half_length": (1.0, 3.0),
}
"""Generator values both styles share (a style sets only what differs)."""

FOREST_STYLES: dict[str, dict] = {
    "wild": {
        **_SHARED_SHAPES,
        "densities": _wild_densities(),
        "kind_fractions": {"tree": 0.35, "sapling": 0.25, "bush": 0.3, "leaning": 0.1},
        "trunk_radius": (0.08, 0.5),
        "canopy_radius": (1.5, 3.0),
        "branches_per_tree": 4,
        "branch_probability": 0.6,
        "bush_radius": (0.4, 1.1),
        "bush_half_height": (0.4, 1.2),
        "bush_emergence": (0.5, 1.0),
    },
    "sparse": {
        **_SHARED_SHAPES,
        "densities": {"empty": 0.0, "simple": 0.01, "medium": 0.05, "complex": 0.09},
        "kind_fractions": {"tree": 0.6, "bush": 0.2, "rock": 0.1, "log": 0.1},
        "trunk_radius": (0.15, 0.45),
        "canopy_radius": (1.0, 2.5),
        "branches_per_tree": 0,
        "branch_probability": 0.0,
        "bush_radius": (0.4, 1.2),
        "bush_half_height": (0.6, 1.6),
        "bush_emergence": (0.6, 1.0),
    },
}
"""Every generator value of each style, and its density names in obstacles per m²."""

_RANGES_POSITIVE = ("trunk_radius", "trunk_height", "canopy_radius", "canopy_half_height", "branch_radius",
                    "branch_half_length", "branch_height", "sapling_trunk_radius", "sapling_crown_height",
                    "sapling_crown_radius", "sapling_crown_half_height", "bush_radius", "bush_half_height",
                    "leaning_radius", "leaning_half_length", "rock_size", "log_radius",
                    "log_half_length")
_RANGES_UNIT = ("rock_emergence", "bush_emergence")
_RANGES_ANGLE = {"branch_pitch_deg": (-90.0, 90.0), "leaning_tilt_deg": (0.0, 90.0)}
_PROBABILITIES = ("canopy_probability", "branch_probability", "rock_box_fraction", "obstacle_fraction")


@dataclass
class ForestConfig:
    """Parameters of the forest generator; ranges are ``(low, high)`` drawn uniformly.

    Fields left at ``None`` take the value of ``style`` (:data:`FOREST_STYLES`); after
    construction every field holds a concrete value, so ``dataclasses.asdict`` records them all.
    """

    density: str | float = "medium"
    """Obstacles per m²: a name in :data:`DENSITY_NAMES` (resolved by the style) or a number >= 0."""
    style: str = "wild"
    """``wild`` (clutter filling the flight band, the default) or ``sparse`` (the older forests)."""
    half_extent: float = 26.0
    """Half side (m) of the square forest centred on (0, 0): goal radius 20 m + 6 m margin."""
    keep_out_radius: float = 2.0
    """No obstacle footprint comes closer than this (m) to home or goal (horizontal)."""
    resample_rounds: int = 8
    """Redraws of an obstacle centre inside a keep-out disc before the obstacle is disabled."""
    kind_fractions: dict | None = None
    """Share of each kind in :data:`OBSTACLE_KINDS`; non-negative, summing to 1 (a missing kind: 0)."""
    trunk_radius: tuple[float, float] | None = None
    """Tree trunk cylinder radius (m)."""
    trunk_height: tuple[float, float] | None = None
    """Tree trunk height (m); above the flight ceiling (5 m) so flying over is no way out."""
    canopy_probability: float | None = None
    """Probability that a tree has a canopy ellipsoid on its top."""
    canopy_radius: tuple[float, float] | None = None
    """Horizontal semi-axes (m) of a tree's canopy, drawn independently, at a random yaw."""
    canopy_half_height: tuple[float, float] | None = None
    """Vertical semi-axis (m) of the canopy; its centre is the trunk top."""
    branches_per_tree: int | None = None
    """Branch slots per tree (geoms reserved even when a branch is not drawn)."""
    branch_probability: float | None = None
    """Probability that a branch slot holds a branch."""
    branch_radius: tuple[float, float] | None = None
    """Radius (m) of a branch capsule."""
    branch_half_length: tuple[float, float] | None = None
    """Half length (m) of a branch's cylindrical part; it starts inside the trunk surface."""
    branch_height: tuple[float, float] | None = None
    """Height (m) at which a branch leaves the trunk axis."""
    branch_pitch_deg: tuple[float, float] | None = None
    """Branch elevation above the horizontal (degrees; negative droops)."""
    sapling_trunk_radius: tuple[float, float] | None = None
    """Radius (m) of a sapling's trunk, which runs from the ground to its crown centre."""
    sapling_crown_height: tuple[float, float] | None = None
    """Height (m) of a sapling's crown centre."""
    sapling_crown_radius: tuple[float, float] | None = None
    """Horizontal semi-axes (m) of a sapling's crown ellipsoid, at a random yaw."""
    sapling_crown_half_height: tuple[float, float] | None = None
    """Vertical semi-axis (m) of a sapling's crown."""
    bush_radius: tuple[float, float] | None = None
    """Horizontal semi-axes (m) of a bush ellipsoid, drawn independently, at a random yaw."""
    bush_half_height: tuple[float, float] | None = None
    """Vertical semi-axis (m) of a bush."""
    bush_emergence: tuple[float, float] | None = None
    """Bush centre height as a fraction of its vertical semi-axis (the rest is below ground), so
    its top is at (1 + this) times the semi-axis."""
    leaning_radius: tuple[float, float] | None = None
    """Radius (m) of a leaning dead trunk (capsule)."""
    leaning_half_length: tuple[float, float] | None = None
    """Half length (m) of a leaning trunk's cylindrical part; its lower end rests on the ground."""
    leaning_tilt_deg: tuple[float, float] | None = None
    """Angle (degrees) of a leaning trunk from the vertical, at a random azimuth."""
    rock_size: tuple[float, float] | None = None
    """Semi-axes / half-sizes (m) of a rock, each drawn independently."""
    rock_box_fraction: float | None = None
    """Probability that a rock is a box (else an ellipsoid)."""
    rock_emergence: tuple[float, float] | None = None
    """Fraction of a rock's vertical extent above the ground."""
    log_radius: tuple[float, float] | None = None
    """Radius (m) of a fallen log (capsule resting on the ground)."""
    log_half_length: tuple[float, float] | None = None
    """Half length (m) of the log's cylindrical part."""
    obstacle_fraction: float = 1.0
    """Share of the drawn obstacles kept (each independently); the others are disabled. The geom
    slots stay, so a density curriculum can thin a forest without rebuilding the scene."""
    ground_plane: bool = True
    """Put a ground plane (z = 0) as geom 0."""
    ground_half_size: float = 0.0
    """Half size (m) of the ground plane; 0 means infinite (MuJoCo plane semantics)."""
    colour_jitter: float = 0.06
    """Colour variation between obstacles (brightness +- 2x this, tint +- 0.3x), for MuJoCo's viewer."""

    def __post_init__(self) -> None:
        if self.style not in FOREST_STYLES:
            raise ConfigError(f"unknown forest style {self.style!r}; accepted: {sorted(FOREST_STYLES)}")
        values = FOREST_STYLES[self.style]
        for f in dataclasses.fields(self):
            if getattr(self, f.name) is None and f.name in values:
                value = values[f.name]
                setattr(self, f.name, dict(value) if isinstance(value, dict) else value)
        for name, value in vars(self).items():
            if isinstance(value, list):  # JSON round trips turn tuples into lists
                setattr(self, name, tuple(value))
        _ = self.density_per_m2  # raises on an unknown name or a bad number
        self._validate()

    def _validate(self) -> None:
        if not self.half_extent > 0:
            raise ConfigError(f"ForestConfig.half_extent must be > 0, got {self.half_extent!r}")
        for name in ("keep_out_radius", "ground_half_size", "colour_jitter"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"ForestConfig.{name} must be >= 0, got {getattr(self, name)!r}")
        for name in ("resample_rounds", "branches_per_tree"):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 0):
                raise ConfigError(f"ForestConfig.{name} must be an int >= 0, got {value!r}")
        for name in _PROBABILITIES:
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(f"ForestConfig.{name} must be in [0, 1], got {getattr(self, name)!r}")
        if not isinstance(self.kind_fractions, dict):
            raise ConfigError(f"ForestConfig.kind_fractions must be a dict, got {self.kind_fractions!r}")
        unknown = sorted(set(self.kind_fractions) - set(OBSTACLE_KINDS))
        if unknown:
            raise ConfigError(f"unknown obstacle kind(s) {unknown} in kind_fractions; accepted: {list(OBSTACLE_KINDS)}")
        shares = list(self.kind_fractions.values())
        if any(not v >= 0 for v in shares) or not math.isclose(sum(shares), 1.0, abs_tol=1e-6):
            raise ConfigError(f"kind_fractions must be >= 0 and sum to 1, got {self.kind_fractions!r}")
        for name in _RANGES_POSITIVE + _RANGES_UNIT + tuple(_RANGES_ANGLE):
            value = getattr(self, name)
            bound = "0 < low <= high"
            ok = isinstance(value, tuple) and len(value) == 2
            if ok and name in _RANGES_ANGLE:
                lo, hi = _RANGES_ANGLE[name]
                ok, bound = lo <= value[0] <= value[1] <= hi, f"{lo:g} <= low <= high <= {hi:g}"
            elif ok:
                ok = 0 < value[0] <= value[1] and (name not in _RANGES_UNIT or value[1] <= 1)
                bound = "0 < low <= high <= 1" if name in _RANGES_UNIT else bound
            if not ok:
                raise ConfigError(f"ForestConfig.{name} must be a (low, high) pair with {bound}, got {value!r}")

    def config_replace(self, **changes) -> "ForestConfig":
        """``dataclasses.replace``, except that a change of ``style`` resets every field the
        style sets (to the new style's values) unless ``changes`` names it too."""
        if "style" in changes and changes["style"] != self.style:
            styled = set(FOREST_STYLES.get(changes["style"], {}))
            kept = {f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name not in styled}
            return ForestConfig(**{**kept, **changes})
        return dataclasses.replace(self, **changes)

    @property
    def density_per_m2(self) -> float:
        """The density resolved to obstacles per m² (names through the style's table)."""
        if isinstance(self.density, str):
            table = FOREST_STYLES[self.style]["densities"]
            if self.density not in table:
                raise ConfigError(f"unknown forest density {self.density!r}; accepted names: "
                                 f"{list(DENSITY_NAMES)} or a number of obstacles per m^2")
            return table[self.density]
        value = float(self.density)
        if isinstance(self.density, bool) or not (math.isfinite(value) and value >= 0):
            raise ConfigError(f"forest density must be a finite number >= 0 per m^2, got {self.density!r}")
        return value


def style_densities(style: str = "wild") -> dict[str, float]:
    """The named densities (obstacles per m²) of a style."""
    if style not in FOREST_STYLES:
        raise ConfigError(f"unknown forest style {style!r}; accepted: {sorted(FOREST_STYLES)}")
    return dict(FOREST_STYLES[style]["densities"])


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
    """Nominal number of obstacles (before keep-out disabling); a tree and its parts count once."""
    return sum(forest_obstacle_counts(config).values())


PARTS = ("ground", "trunk", "canopy", "branch", "sapling_trunk", "sapling_crown", "bush", "leaning", "rock", "log")
"""The geom groups along ``G``, in order (see :func:`forest_layout`)."""


def forest_layout(config: ForestConfig) -> dict[str, slice]:
    """Slices along ``G`` of each part in :data:`PARTS`. ``trunk[i]``, ``canopy[i]`` and branches
    ``branch[i*B:(i+1)*B]`` belong to tree ``i`` (``B = branches_per_tree``); ``sapling_trunk[i]``
    and ``sapling_crown[i]`` to sapling ``i``."""
    counts = forest_obstacle_counts(config)
    sizes = {"ground": int(config.ground_plane), "trunk": counts["tree"], "canopy": counts["tree"],
             "branch": counts["tree"] * config.branches_per_tree, "sapling_trunk": counts["sapling"],
             "sapling_crown": counts["sapling"], "bush": counts["bush"], "leaning": counts["leaning"],
             "rock": counts["rock"], "log": counts["log"]}
    layout, start = {}, 0
    for part in PARTS:
        layout[part] = slice(start, start + sizes[part])
        start += sizes[part]
    return layout


def forest_geom_count(config: ForestConfig) -> int:
    """``G``, the fixed number of geom slots per env for this config."""
    return forest_layout(config)[PARTS[-1]].stop
