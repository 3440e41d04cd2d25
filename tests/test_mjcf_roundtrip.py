"""envs/mjcf.py: geom tensors -> MJCF -> MjModel reproduces the same world geoms."""

import mujoco
import numpy as np
import pytest
import torch

from sacfae.envs.forest import ForestConfig, forest_layout, generate_forest
from sacfae.envs.geometry import GEOM_NONE, quat_to_matrix
from sacfae.envs.mjcf import geoms_to_mjcf

KEYS = ("geom_type", "geom_pos", "geom_rot", "geom_size")
SIZE_USED = {int(mujoco.mjtGeom.mjGEOM_PLANE): 3, int(mujoco.mjtGeom.mjGEOM_SPHERE): 1,
             int(mujoco.mjtGeom.mjGEOM_CAPSULE): 2, int(mujoco.mjtGeom.mjGEOM_ELLIPSOID): 3,
             int(mujoco.mjtGeom.mjGEOM_CYLINDER): 2, int(mujoco.mjtGeom.mjGEOM_BOX): 3}


def _load(xml):
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, data


def _assert_same_geoms(one, model, data):
    keep = (one["geom_type"] != GEOM_NONE).numpy()
    types = one["geom_type"].numpy()[keep]
    assert model.ngeom == keep.sum()
    np.testing.assert_array_equal(model.geom_type, types)
    np.testing.assert_allclose(data.geom_xpos, one["geom_pos"].numpy()[keep], atol=1e-5, rtol=0)
    np.testing.assert_allclose(data.geom_xmat, one["geom_rot"].numpy()[keep].reshape(-1, 9), atol=1e-5, rtol=0)
    size = one["geom_size"].numpy()[keep]
    for g, code in enumerate(types):
        n = SIZE_USED[int(code)]
        np.testing.assert_allclose(model.geom_size[g, :n], size[g, :n], atol=1e-5, rtol=0)
    if "geom_rgba" in one:
        solid = types != mujoco.mjtGeom.mjGEOM_PLANE
        np.testing.assert_allclose(model.geom_rgba[solid], one["geom_rgba"].numpy()[keep][solid], atol=1e-5)


@pytest.mark.parametrize("style", ["wild", "sparse"])
def test_forest_round_trip_through_mujoco(style):
    config = ForestConfig(density="complex", style=style)
    forest = generate_forest(2, config, torch.Generator().manual_seed(5), goal_xy=(0.0, 20.0))
    one = {key: value[1] for key, value in forest.items()}
    assert (one["geom_type"] == GEOM_NONE).any()  # disabled canopies/branches are skipped, not written
    if style == "wild":  # every wild part is in the scene: branches, saplings, leaning trunks
        layout = forest_layout(config)
        for part in ("branch", "sapling_trunk", "sapling_crown", "bush", "leaning"):
            assert (one["geom_type"][layout[part]] != GEOM_NONE).any(), part
    model, data = _load(geoms_to_mjcf(**one, name="forest_env1"))
    _assert_same_geoms(one, model, data)
    assert model.nmat >= 1 and model.ntex >= 2 and model.ncam == 1 and model.nlight >= 1


def test_all_primitive_types_from_numpy_with_random_rotations():
    q = torch.randn(6, 4, generator=torch.Generator().manual_seed(1), dtype=torch.float64)
    codes = sorted(SIZE_USED)
    one = {
        "geom_type": torch.tensor(codes + [GEOM_NONE], dtype=torch.int32),
        "geom_pos": torch.randn(7, 3, generator=torch.Generator().manual_seed(2)),
        "geom_rot": torch.cat([quat_to_matrix(q), torch.eye(3, dtype=torch.float64)[None]]).float(),
        "geom_size": torch.tensor([[5.0, 6.0, 0.5], [0.3, 0, 0], [0.2, 0.9, 0], [0.3, 0.4, 0.5],
                                   [0.25, 1.5, 0], [0.1, 0.2, 0.3], [0, 0, 0]]),
    }
    model, data = _load(geoms_to_mjcf(*(one[k].numpy() for k in KEYS)))
    _assert_same_geoms(one, model, data)


def test_triangles_become_a_mesh_with_the_same_world_vertices():
    vertices = np.array([[2.0, 1.0, 0.0], [3.0, 1.0, 0.0], [2.0, 2.5, 0.0], [2.2, 1.4, 1.3]])
    faces = np.array([[0, 2, 1], [0, 1, 3], [1, 2, 3], [2, 0, 3]])
    empty = {k: np.zeros((0,) + s) for k, s in (("geom_pos", (3,)), ("geom_rot", (3, 3)), ("geom_size", (3,)))}
    xml = geoms_to_mjcf(np.zeros(0, dtype=np.int32), **empty, triangles=(vertices, faces))
    model, data = _load(xml)
    assert model.ngeom == 1 and model.geom_type[0] == mujoco.mjtGeom.mjGEOM_MESH
    local = model.mesh_vert[: model.mesh_vertnum[0]]
    world = data.geom_xpos[0] + local @ data.geom_xmat[0].reshape(3, 3).T
    # Compare as vertex sets: the compiler may reorder or merge vertices.
    dist = np.linalg.norm(world[:, None, :] - vertices[None, :, :], axis=-1)
    assert dist.min(axis=1).max() < 1e-5 and dist.min(axis=0).max() < 1e-5


def test_bad_geoms_raise_naming_the_geom_and_accepted_types():
    one = {"geom_type": np.array([int(mujoco.mjtGeom.mjGEOM_MESH)]), "geom_pos": np.zeros((1, 3)),
           "geom_rot": np.eye(3)[None], "geom_size": np.ones((1, 3))}
    with pytest.raises(ValueError, match=r"geom 0 has type 7.*accepted.*box.*triangles"):
        geoms_to_mjcf(**one)
    one["geom_type"] = np.array([int(mujoco.mjtGeom.mjGEOM_SPHERE)])
    one["geom_size"] = np.zeros((1, 3))
    with pytest.raises(ValueError, match="sphere geom 0 needs positive sizes"):
        geoms_to_mjcf(**one)
    with pytest.raises(ValueError, match=r"geom_pos must have shape \(G, 3\)"):
        geoms_to_mjcf(one["geom_type"], np.zeros((1, 2)), one["geom_rot"], np.ones((1, 3)))
    with pytest.raises(ValueError, match="geom_size has 2 geoms but geom_type has 1"):
        geoms_to_mjcf(one["geom_type"], one["geom_pos"], one["geom_rot"], np.ones((2, 3)))
