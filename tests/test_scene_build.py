"""Scene construction (MuJoCo inputs, geom groups, errors), batching, set_geoms and to_mjcf."""

import mujoco
import pytest
import torch

from sacfae.envs import GEOM_NONE, DepthCamera, Scene, UnsupportedGeomError

XML_A = """<mujoco><worldbody>
  <geom type="plane" size="0 0 1"/>
  <geom name="ball" type="sphere" pos="4 0 1" size="0.5" group="1"/>
  <geom name="ghost" type="box" pos="2 0 1" size="0.2 0.2 0.2" rgba="1 0 0 0"/>
</worldbody></mujoco>"""
XML_B = """<mujoco><worldbody>
  <geom type="box" pos="3 1 1" size="0.4 0.4 0.4" euler="0 0 30"/>
  <geom type="cylinder" pos="6 -1 1" size="0.3 2"/>
</worldbody></mujoco>"""
POSE = (torch.tensor([[0.0, 0.0, 1.0]]), torch.tensor([[1.0, 0.0, 0.0, 0.0]]))


def render(scene: Scene) -> torch.Tensor:
    n = scene.num_envs
    return DepthCamera(scene).render(POSE[0].repeat(n, 1), POSE[1].repeat(n, 1))


def test_model_inputs_are_equivalent(tmp_path):
    path = tmp_path / "a.xml"
    path.write_text(XML_A)
    model = mujoco.MjModel.from_xml_string(XML_A)
    depths = [render(Scene.from_mujoco(src)) for src in (XML_A, str(path), path, model)]
    for d in depths[1:]:
        assert torch.equal(d, depths[0])
    assert (depths[0] < 15).any()


def test_replicated_and_per_env_models():
    rep = Scene.from_mujoco(XML_A, num_envs=3)
    assert rep.num_envs == 3 and torch.equal(rep.geom_type[0], rep.geom_type[2])
    mixed = Scene.from_mujoco([XML_A, XML_B])
    d = render(mixed)
    assert torch.equal(d[0], render(Scene.from_mujoco(XML_A))[0])
    assert torch.equal(d[1], render(Scene.from_mujoco(XML_B))[0])
    assert not torch.equal(d[0], d[1])
    assert mixed.geom_type.shape == (2, 2)  # padded to the larger env
    assert (mixed.geom_type[1] != GEOM_NONE).all() and (mixed.geom_type[0] != GEOM_NONE).all()
    with pytest.raises(ValueError, match="one model per env"):
        Scene.from_mujoco([XML_A, XML_B], num_envs=3)


def test_triangles_stay_in_their_env():
    """Env 0 holds a mesh in front of the camera, env 1 none: env 1 must not see it."""
    with_mesh = """<mujoco><asset><mesh name="m" vertex="0 -1 0  0 1 0  0 0 2  0.3 0 1"/></asset>
      <worldbody><geom type="mesh" mesh="m" pos="2 0 0"/></worldbody></mujoco>"""
    mixed = Scene.from_mujoco([with_mesh, XML_B, with_mesh])
    d = render(mixed)
    assert torch.equal(d[1], render(Scene.from_mujoco(XML_B))[0])
    alone = render(Scene.from_mujoco(with_mesh))[0]
    assert torch.equal(d[0], alone) and torch.equal(d[2], alone) and (alone < 15).sum() > 500


def test_geomgroup_and_invisible_geoms_are_dropped_like_mj_ray():
    full = Scene.from_mujoco(XML_A)
    assert sorted(full.geom_type[0].tolist()) == [0, 2]  # the alpha-0 box is gone
    no_group1 = Scene.from_mujoco(XML_A, geomgroup=[1, 0, 1, 1, 1, 1])
    assert no_group1.geom_type[0].tolist().count(2) == 0
    with pytest.raises(ValueError, match="6 entries"):
        Scene.from_mujoco(XML_A, geomgroup=[1, 1])


def test_unsupported_geom_names_the_geom_and_can_be_excluded():
    model = mujoco.MjModel.from_xml_string(XML_A)
    model.geom_type[1] = mujoco.mjtGeom.mjGEOM_SDF
    with pytest.raises(UnsupportedGeomError, match=r"geom 1 \('ball'\).*mjGEOM_SDF"):
        Scene.from_mujoco(model)
    scene = Scene.from_mujoco(model, geomgroup=[1, 0, 1, 1, 1, 1])
    assert scene.geom_type[0].tolist() == [0]


def test_from_geoms_validation():
    t = torch.tensor([[2]], dtype=torch.int32)
    pos, rot, size = torch.zeros(1, 1, 3), torch.eye(3).expand(1, 1, 3, 3), torch.ones(1, 1, 3)
    with pytest.raises(UnsupportedGeomError, match="type 7"):
        Scene.from_geoms(torch.tensor([[7]]), pos, rot, size)
    with pytest.raises(ValueError, match="geom_pos must have shape"):
        Scene.from_geoms(t, torch.zeros(1, 2, 3), rot, size)
    with pytest.raises(TypeError, match="integer"):
        Scene.from_geoms(t.float(), pos, rot, size)
    with pytest.raises(ValueError, match="not finite"):
        Scene.from_geoms(t, torch.full((1, 1, 3), float("nan")), rot, size)
    with pytest.raises(ValueError, match="size entries > 0"):
        Scene.from_geoms(t, pos, rot, torch.zeros(1, 1, 3))
    with pytest.raises(ValueError, match="device"):
        Scene.from_geoms(t, pos, rot, size, device="tpu")


def random_cylinders(n: int, g: int, seed: int):
    gen = torch.Generator().manual_seed(seed)
    pos = torch.rand(n, g, 3, generator=gen) * torch.tensor([10.0, 10.0, 0.0]) + torch.tensor([1.0, -5.0, 1.0])
    size = torch.rand(n, g, 3, generator=gen) * 0.3 + torch.tensor([0.1, 2.0, 0.0])
    return torch.full((n, g), 5, dtype=torch.int32), pos, torch.eye(3).expand(n, g, 3, 3).clone(), size


def test_set_geoms_replaces_a_subset_and_rebuilds_the_bvh():
    t, p, r, s = random_cylinders(4, 20, seed=0)
    scene = Scene.from_geoms(t, p, r, s)
    before = render(scene)
    t2, p2, r2, s2 = random_cylinders(2, 20, seed=1)
    scene.set_geoms(torch.tensor([1, 3]), t2, p2, r2, s2)
    after = render(scene)
    fresh = render(Scene.from_geoms(t2, p2, r2, s2))
    assert torch.equal(after[0], before[0]) and torch.equal(after[2], before[2])
    assert torch.equal(after[1], fresh[0]) and torch.equal(after[3], fresh[1])
    # a plane appears in env 0: the per-env plane list grows
    t3 = t[:1].clone()
    t3[0, 0] = 0
    p3, r3, s3 = p[:1].clone(), r[:1].clone(), s[:1].clone()
    p3[0, 0] = 0.0
    s3[0, 0] = torch.tensor([0.0, 0.0, 1.0])  # infinite
    scene.set_geoms(torch.tensor([0]), t3, p3, r3, s3)
    assert (render(scene)[0, -1] < 15).all()
    with pytest.raises(ValueError, match="padded G"):
        scene.set_geoms(torch.tensor([0]), *random_cylinders(1, 5, seed=2))
    with pytest.raises(IndexError):
        scene.set_geoms(torch.tensor([7]), t2[:1], p2[:1], r2[:1], s2[:1])


@pytest.mark.parametrize("constructor", ["median", "sah"])
def test_bvh_constructors_render_the_same(constructor):
    t, p, r, s = random_cylinders(3, 30, seed=3)
    ref = render(Scene.from_geoms(t, p, r, s))
    scene = Scene.from_geoms(t, p, r, s, bvh_constructor=constructor)
    assert torch.equal(render(scene), ref)
    t2, p2, r2, s2 = random_cylinders(1, 30, seed=4)
    scene.set_geoms(torch.tensor([2]), t2, p2, r2, s2)
    assert torch.equal(render(scene)[2], render(Scene.from_geoms(t2, p2, r2, s2))[0])
    with pytest.raises(ValueError, match="bvh_constructor"):
        Scene.from_geoms(t, p, r, s, bvh_constructor="octree")


def test_to_mjcf_round_trip_renders_the_same():
    model = mujoco.MjModel.from_xml_string("""<mujoco><asset>
      <mesh name="tet" vertex="0 0 0 1 0 0 0 1 0 0 0 1"/></asset><worldbody>
      <geom type="plane" size="0 0 1"/>
      <geom type="capsule" pos="4 1 1" size="0.3 0.7" euler="30 40 0"/>
      <geom type="ellipsoid" pos="5 -1 1" size="0.3 0.5 0.7" euler="10 0 70"/>
      <geom type="mesh" mesh="tet" pos="3 0 0.8"/></worldbody></mujoco>""")
    scene = Scene.from_mujoco(model)
    again = Scene.from_mujoco(scene.to_mjcf(0))
    a, b = render(scene), render(again)
    assert (a < 15).sum() > 1000
    assert (torch.abs(a - b) <= 1e-4).float().mean() > 0.999


def test_forest_scene():
    scene = Scene.forest(3, density="simple", seed=0)
    assert scene.num_envs == 3 and (scene.geom_type == 0).sum() == 3  # one ground plane each
    same = Scene.forest(3, density="simple", seed=0)
    assert torch.equal(scene.geom_pos, same.geom_pos)
    with pytest.raises(ValueError, match="density"):
        Scene.forest(1, density="jungle")
