"""envs/forest.py: determinism, density, keep-out discs, extent, sizes, batched regeneration,
both styles (wild and sparse), and the sparse style pinned to the forests of earlier releases."""

import hashlib
import math

import mujoco
import pytest
import torch

from sacfae.envs.forest import (
    DENSITY_NAMES,
    FOREST_STYLES,
    OBSTACLE_KINDS,
    PAPER_DENSITIES,
    ForestConfig,
    forest_geom_count,
    forest_layout,
    forest_obstacle_count,
    forest_obstacle_counts,
    generate_forest,
    style_densities,
)
from sacfae.envs.forest_config import WILD_BASE_PER_M2, WILD_CLUTTER_PER_M2
from sacfae.envs.geometry import GEOM_NONE

PLANE, SPHERE, CAPSULE, ELLIPSOID, CYLINDER, BOX = (
    int(getattr(mujoco.mjtGeom, f"mjGEOM_{n}")) for n in ("PLANE", "SPHERE", "CAPSULE", "ELLIPSOID", "CYLINDER", "BOX"))
KEYS = ("geom_type", "geom_pos", "geom_rot", "geom_size", "geom_rgba")


def _forest(num_envs=4, seed=0, **kwargs):
    goal_xy = kwargs.pop("goal_xy", None)
    config = ForestConfig(**kwargs)
    return config, generate_forest(num_envs, config, torch.Generator().manual_seed(seed), goal_xy=goal_xy)


def _footprint(forest):
    """Horizontal bounding radius of each geom about its centre, from type and size alone."""
    t, s, rot = forest["geom_type"], forest["geom_size"], forest["geom_rot"]
    r = torch.zeros(t.shape)
    r = torch.where(t == CYLINDER, s[..., 0], r)
    r = torch.where(t == SPHERE, s[..., 0], r)
    # Ellipsoid: an upright one (bush, canopy) reaches its largest horizontal semi-axis; a tilted
    # one (rock) is bounded by its largest semi-axis.
    upright = rot[..., 2, 2].abs() > 1 - 1e-6
    r = torch.where((t == ELLIPSOID) & upright, s[..., :2].amax(-1), r)
    r = torch.where((t == ELLIPSOID) & ~upright, s.amax(-1), r)
    r = torch.where(t == BOX, s.norm(dim=-1), r)
    # Capsule: segment half-length along the geom's z axis, projected on the ground, plus radius.
    axis_xy = rot[..., :2, 2].norm(dim=-1)
    r = torch.where(t == CAPSULE, s[..., 1] * axis_xy + s[..., 0], r)
    return r


def test_same_seed_same_forest_different_seed_different_forest():
    _, a = _forest(seed=7, density="medium", goal_xy=(20.0, 0.0))
    _, b = _forest(seed=7, density="medium", goal_xy=(20.0, 0.0))
    _, c = _forest(seed=8, density="medium", goal_xy=(20.0, 0.0))
    for key in KEYS:
        assert torch.equal(a[key], b[key]), key
    assert not torch.equal(a["geom_pos"], c["geom_pos"])
    # Envs of one batch are independent draws, not copies.
    assert not torch.equal(a["geom_pos"][0], a["geom_pos"][1])


def test_shapes_dtypes_and_fixed_geom_count():
    config, forest = _forest(num_envs=3, density="complex")
    g = forest_geom_count(config)
    assert forest["geom_type"].shape == (3, g) and forest["geom_type"].dtype == torch.int32
    assert forest["geom_pos"].shape == (3, g, 3) and forest["geom_rot"].shape == (3, g, 3, 3)
    assert forest["geom_size"].shape == (3, g, 3) and forest["geom_rgba"].shape == (3, g, 4)
    assert all(forest[k].dtype == torch.float32 for k in KEYS[1:])
    # Regenerating a subset of k envs: same G, written in place with no loop over envs.
    _, regen = _forest(num_envs=2, seed=1, density="complex")
    idx = torch.tensor([0, 2])
    for key in KEYS:
        forest[key][idx] = regen[key]
    assert torch.equal(forest["geom_pos"][2], regen["geom_pos"][1])
    # G does not depend on the number of envs or on home/goal.
    goal = torch.tensor([[20.0, 0.0], [0.0, -20.0]])
    _, with_goal = _forest(num_envs=2, density="complex", goal_xy=goal)
    assert with_goal["geom_type"].shape[1] == g


OBSTACLE_PARTS = ("trunk", "sapling_trunk", "bush", "leaning", "rock", "log")
"""One geom per obstacle (a tree's canopy and branches, a sapling's crown are parts of it)."""


@pytest.mark.parametrize("style", sorted(FOREST_STYLES))
@pytest.mark.parametrize("name", DENSITY_NAMES[1:])
def test_density_sets_the_obstacle_count(style, name):
    config, forest = _forest(num_envs=8, density=name, style=style, goal_xy=(0.0, 20.0))
    area = (2 * config.half_extent) ** 2
    nominal = forest_obstacle_count(config)
    assert nominal == round(style_densities(style)[name] * area)
    layout = forest_layout(config)
    enabled = sum((forest["geom_type"][:, layout[p]] != GEOM_NONE).sum(1) for p in OBSTACLE_PARTS)
    # Only obstacles near home/goal that failed every redraw are disabled: a few percent at most.
    assert (enabled <= nominal).all()
    assert (enabled >= math.floor(0.97 * nominal)).all(), (enabled, nominal)
    counts = forest_obstacle_counts(config)
    assert sum(counts.values()) == nominal
    for kind in OBSTACLE_KINDS:
        assert abs(counts[kind] - config.kind_fractions.get(kind, 0.0) * nominal) <= 1


def test_wild_densities_keep_the_papers_one_five_nine_in_the_clutter():
    wild = style_densities("wild")
    clutter = {name: wild[name] - WILD_BASE_PER_M2 for name in PAPER_DENSITIES}
    for name, paper in PAPER_DENSITIES.items():
        assert clutter[name] == pytest.approx(WILD_CLUTTER_PER_M2 * paper / 0.1)
    assert clutter["medium"] / clutter["simple"] == pytest.approx(5.0)
    assert clutter["complex"] / clutter["simple"] == pytest.approx(9.0)
    assert style_densities("sparse") == {"empty": 0.0, "simple": 0.01, "medium": 0.05, "complex": 0.09}
    assert forest_geom_count(ForestConfig(density="empty")) == 1  # an open field: the ground only


def _digest(forest) -> str:
    h = hashlib.sha256()
    for key in KEYS:
        h.update((forest[key].double() * 1e4).round().to(torch.int64).numpy().tobytes())
    return h.hexdigest()[:16]


@pytest.mark.parametrize("name,digest", [("simple", "eed92fd1806531ee"), ("medium", "7c619e81281fa73f"),
                                         ("complex", "c07fa8e877e5cd9f")])
def test_sparse_style_draws_the_forests_of_earlier_releases(name, digest):
    # Digests of generate_forest(3, ForestConfig(density=name), seed 5, goal (20, 0)) taken from the
    # generator before the wild style existed (values rounded to 0.1 mm, so float noise cannot
    # flip them): the sparse style must keep earlier figures reproducible.
    forest = generate_forest(3, ForestConfig(density=name, style="sparse"), torch.Generator().manual_seed(5),
                             goal_xy=(20.0, 0.0))
    assert _digest(forest) == digest


def test_unset_fields_take_the_styles_values_and_overrides_win():
    sparse = ForestConfig(style="sparse")
    assert sparse.kind_fractions == FOREST_STYLES["sparse"]["kind_fractions"]
    assert sparse.branches_per_tree == 0 and ForestConfig().branches_per_tree > 0
    own = ForestConfig(style="sparse", trunk_radius=(0.2, 0.3), kind_fractions={"tree": 1.0})
    assert own.trunk_radius == (0.2, 0.3) and own.kind_fractions == {"tree": 1.0}
    # Every field is concrete after construction, so the config round-trips through a dict.
    import dataclasses
    assert None not in dataclasses.asdict(ForestConfig()).values()
    assert ForestConfig(**dataclasses.asdict(sparse)) == sparse
    # The style's table is never shared with (or mutated through) a config.
    own.kind_fractions["tree"] = 0.5
    assert FOREST_STYLES["sparse"]["kind_fractions"]["tree"] == 0.6


def test_float_density_and_zero_density():
    config, forest = _forest(num_envs=2, density=0.02, half_extent=10.0)
    assert forest_obstacle_count(config) == 8
    config, forest = _forest(num_envs=2, density=0.0)
    assert forest_geom_count(config) == 1  # ground plane only
    assert forest["geom_type"][:, 0].eq(PLANE).all()


def test_keep_out_discs_respected_around_home_and_goal():
    goal = torch.tensor([[20.0, 0.0], [-14.1, 14.1], [0.0, -20.0], [3.0, 19.7]])
    home = torch.tensor([[0.0, 0.0], [1.0, -1.0], [0.0, 0.0], [-2.0, 0.5]])
    config = ForestConfig(density="complex", keep_out_radius=3.0)
    forest = generate_forest(4, config, torch.Generator().manual_seed(3), home_xy=home, goal_xy=goal)
    t = forest["geom_type"]
    obstacles = (t != GEOM_NONE) & (t != PLANE)
    reach = _footprint(forest) + config.keep_out_radius
    xy = forest["geom_pos"][..., :2]
    for centre in (home, goal):
        dist = (xy - centre[:, None, :]).norm(dim=-1)
        assert (dist[obstacles] > reach[obstacles] - 1e-5).all()
    # Without the goal disc, obstacles do appear near the goal in a dense forest.
    free = generate_forest(4, config, torch.Generator().manual_seed(3), home_xy=home)
    dist = (free["geom_pos"][..., :2] - goal[:, None, :]).norm(dim=-1)
    assert ((dist < config.keep_out_radius) & (free["geom_type"] != GEOM_NONE)
            & (free["geom_type"] != PLANE)).any()


@pytest.mark.parametrize("style", sorted(FOREST_STYLES))
def test_obstacles_inside_extent_with_valid_sizes_and_rotations(style):
    config, forest = _forest(num_envs=4, density="complex", style=style, goal_xy=(20.0, 0.0))
    t, pos, size, rot = forest["geom_type"], forest["geom_pos"], forest["geom_size"], forest["geom_rot"]
    on = (t != GEOM_NONE) & (t != PLANE)
    # Obstacles are placed inside the square; branches hang at most their reach beyond it.
    branch = forest_layout(config)["branch"]
    base = on.clone()
    base[:, branch] = False
    assert (pos[..., :2][base].abs() <= config.half_extent).all()
    reach = config.trunk_radius[1] + 2 * config.branch_half_length[1]
    assert (pos[:, branch, :2][on[:, branch]].abs() <= config.half_extent + reach).all()
    # Each type uses its size entries (positive) and leaves the rest at 0.
    used = {CYLINDER: 2, CAPSULE: 2, ELLIPSOID: 3, BOX: 3}
    if style == "wild":  # no rocks: no boxes
        used.pop(BOX)
    assert set(t[on].unique().tolist()) == set(used)
    for code, n in used.items():
        s = size[t == code]
        assert (s[:, :n] > 0).all() and (s[:, n:] == 0).all()
    eye = torch.eye(3).expand_as(rot)
    assert torch.allclose(rot @ rot.transpose(-1, -2), eye, atol=1e-5)
    assert torch.allclose(torch.linalg.det(rot), torch.ones(t.shape), atol=1e-5)
    # Disabled slots: zero size.
    assert (size[t == GEOM_NONE] == 0).all()
    rgba = forest["geom_rgba"][on]
    assert ((rgba >= 0) & (rgba <= 1)).all() and (rgba[:, 3] == 1).all()


def test_sparse_obstacle_kinds_are_shaped_as_documented():
    config, forest = _forest(num_envs=4, density="complex", style="sparse")
    layout = forest_layout(config)
    t, pos, size, rot = forest["geom_type"], forest["geom_pos"], forest["geom_size"], forest["geom_rot"]
    trunk = layout["trunk"]
    on = t[:, trunk] == CYLINDER
    # Trunks stand upright on the ground and rise above the 5 m flight ceiling.
    assert torch.allclose(pos[:, trunk, 2][on], size[:, trunk, 1][on])
    assert (2 * size[:, trunk, 1][on] > 5.0).all()
    assert torch.equal(rot[:, trunk][on], torch.eye(3).expand(int(on.sum()), 3, 3))
    canopy = layout["canopy"]
    has = t[:, canopy] == ELLIPSOID
    assert 0 < has.float().mean() < 1  # canopy is optional
    assert torch.equal(pos[:, canopy, :2][has], pos[:, trunk, :2][has])
    assert (pos[:, canopy, 2] - size[:, canopy, 2])[has].min() > 5.0  # canopy bottom above the ceiling
    # Logs lie horizontally on the ground: capsule axis (local z) has no vertical component.
    logs = layout["log"]
    on = t[:, logs] == CAPSULE
    assert rot[:, logs, 2, 2][on].abs().max() < 1e-6
    assert torch.allclose(pos[:, logs, 2][on], size[:, logs, 0][on])
    # Rocks are partly buried: their centres lie within one bounding radius of the ground.
    rocks = layout["rock"]
    on = t[:, rocks] != GEOM_NONE
    assert (pos[:, rocks, 2][on].abs() < size[:, rocks][on].norm(dim=-1)).all()
    assert (t[:, rocks][on] == BOX).any() and (t[:, rocks][on] == ELLIPSOID).any()


def test_wild_obstacle_kinds_fill_the_flight_band_as_documented():
    config, forest = _forest(num_envs=6, density="complex", goal_xy=(20.0, 0.0))
    layout = forest_layout(config)
    t, pos, size, rot = forest["geom_type"], forest["geom_pos"], forest["geom_size"], forest["geom_rot"]
    assert forest_obstacle_counts(config)["rock"] == forest_obstacle_counts(config)["log"] == 0
    # Trunk radii vary widely; trunks rise above the 5 m ceiling.
    trunk = layout["trunk"]
    on = t[:, trunk] == CYLINDER
    radius = size[:, trunk, 0][on]
    assert radius.min() < 0.12 and radius.max() > 0.4
    assert (2 * size[:, trunk, 1][on] > 5.0).all()
    # Branches: capsules whose inner end lies inside their trunk, leaving it at 1-5 m, at the
    # configured pitch, some of them crossing the flight band.
    b = config.branches_per_tree
    branch = layout["branch"]
    has = t[:, branch] == CAPSULE
    assert 0.4 < has.float().mean() < 0.8  # branch_probability 0.6
    axis = rot[:, branch, :, 2]  # capsule axis in world
    inner = pos[:, branch] - size[:, branch, 1:2] * axis
    owner = pos[:, trunk].repeat_interleave(b, dim=1)
    owner_radius = size[:, trunk, 0].repeat_interleave(b, dim=1)
    off_axis = (inner[..., :2] - owner[..., :2]).norm(dim=-1)
    assert (off_axis[has] <= owner_radius[has] + 1e-5).all()
    pitch = torch.rad2deg(torch.asin(axis[..., 2].clamp(-1, 1)))[has]
    lo, hi = config.branch_pitch_deg
    assert pitch.min() >= lo - 1e-3 and pitch.max() <= hi + 1e-3
    root_z = inner[..., 2] - 0.8 * owner_radius * axis[..., 2]
    assert root_z[has].min() >= config.branch_height[0] - 1e-4 and root_z[has].max() <= config.branch_height[1] + 1e-4
    # Saplings: a thin trunk from the ground up to a crown centred in the band.
    st, sc = layout["sapling_trunk"], layout["sapling_crown"]
    assert torch.allclose(pos[:, st, 2] * 2, pos[:, sc, 2], atol=1e-5)
    crown_z = pos[:, sc, 2][t[:, sc] == ELLIPSOID]
    assert crown_z.min() >= config.sapling_crown_height[0] - 1e-5 and crown_z.max() <= 4.5 + 1e-5
    assert torch.equal(pos[:, st, :2], pos[:, sc, :2])
    # Bushes: tops between 0.6 m and 2.4 m (centre + vertical semi-axis).
    bush = layout["bush"]
    top = (pos[:, bush, 2] + size[:, bush, 2])[t[:, bush] == ELLIPSOID]
    assert top.min() >= 0.6 - 1e-5 and top.max() <= 2.4 + 1e-5
    # Leaning trunks: the lower end of the segment on the ground, 20-60 degrees off vertical.
    lean = layout["leaning"]
    on = t[:, lean] == CAPSULE
    axis = rot[:, lean, :, 2][on]
    lower = pos[:, lean][on] - size[:, lean, 1][on, None] * axis
    assert lower[:, 2].abs().max() < 1e-5
    tilt = torch.rad2deg(torch.acos(axis[:, 2]))
    assert tilt.min() >= 20 - 1e-3 and tilt.max() <= 60 + 1e-3
    # Together they fill the flight band: geoms reach every 0.5 m slice of 0.3-5 m in each env.
    from sacfae.envs.scene import geom_aabb

    low, high = geom_aabb(t, pos, rot, size)
    solid = (t != GEOM_NONE) & (t != PLANE)
    for z in torch.arange(0.5, 5.01, 0.5):
        crossing = solid & (low[..., 2] <= z) & (high[..., 2] >= z)
        assert (crossing.sum(1) >= 50).all(), float(z)


def test_device_argument_places_the_tensors():
    config = ForestConfig(density="simple")
    cpu = generate_forest(2, config, torch.Generator().manual_seed(0), device="cpu")
    meta = generate_forest(2, config, torch.Generator().manual_seed(0), device="meta")
    assert meta["geom_pos"].device.type == "meta" and meta["geom_pos"].shape == cpu["geom_pos"].shape


@pytest.mark.gpu
def test_same_seed_same_forest_on_cuda_and_cpu():
    config = ForestConfig(density="complex")
    cpu = generate_forest(3, config, torch.Generator().manual_seed(0), device="cpu", goal_xy=(20.0, 0.0))
    cuda = generate_forest(3, config, torch.Generator().manual_seed(0), device="cuda",
                           goal_xy=torch.tensor([20.0, 0.0], device="cuda"))
    for key in KEYS:
        assert cuda[key].device.type == "cuda" and torch.equal(cuda[key].cpu(), cpu[key]), key
    # A CUDA generator is accepted (it seeds a CPU one): reproducible for the same CUDA seed.
    a = generate_forest(1, config, torch.Generator(device="cuda").manual_seed(4), device="cuda")
    b = generate_forest(1, config, torch.Generator(device="cuda").manual_seed(4), device="cuda")
    assert torch.equal(a["geom_pos"], b["geom_pos"])


def test_bad_inputs_raise_naming_accepted_values():
    with pytest.raises(ValueError, match=r"'dense'.*empty.*simple.*medium.*complex"):
        ForestConfig(density="dense")
    with pytest.raises(ValueError, match="density"):
        ForestConfig(density=-0.1)
    with pytest.raises(ValueError, match=r"'shrub'.*tree"):
        ForestConfig(kind_fractions={"tree": 0.5, "shrub": 0.5})
    with pytest.raises(ValueError, match="sum to 1"):
        ForestConfig(kind_fractions={"tree": 0.5, "bush": 0.4})
    with pytest.raises(ValueError, match="trunk_radius"):
        ForestConfig(trunk_radius=(0.5, 0.1))
    with pytest.raises(ValueError, match=r"'dense'.*sparse.*wild"):
        ForestConfig(style="dense")
    with pytest.raises(ValueError, match="leaning_tilt_deg"):
        ForestConfig(leaning_tilt_deg=(10.0, 100.0))
    with pytest.raises(ValueError, match="branches_per_tree"):
        ForestConfig(branches_per_tree=-1)
    gen = torch.Generator().manual_seed(0)
    with pytest.raises(ValueError, match=r"goal_xy.*\(3, 2\)"):
        generate_forest(3, ForestConfig(), gen, goal_xy=torch.zeros(2, 2))
    with pytest.raises(ValueError, match="num_envs"):
        generate_forest(0, ForestConfig(), gen)
    with pytest.raises(TypeError, match="Generator"):
        generate_forest(1, ForestConfig(), 0)
