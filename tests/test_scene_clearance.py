"""Scene.clearance against MuJoCo's mj_geomDistance (a tiny probe sphere at the point) and analytic values."""

import mujoco
import numpy as np
import pytest
import torch

from sacfae.envs import Scene

PROBE = 1e-3  # probe sphere radius; clearance = geom distance + PROBE
GROUND = '<geom type="plane" size="0 0 1"/>'

OBSTACLES = """
  <geom type="sphere" pos="0 0 2" size="0.5"/>
  <geom type="capsule" pos="3 0 2" size="0.3 0.8" euler="30 50 10"/>
  <geom type="ellipsoid" pos="0 3 2" size="0.3 0.9 0.5" euler="20 10 40"/>
  <geom type="cylinder" pos="3 3 2" size="0.4 0.7" euler="60 0 30"/>
  <geom type="box" pos="-3 0 2" size="0.3 0.6 0.4" euler="10 70 20"/>
"""


def mujoco_distances(points: np.ndarray, ground: bool) -> np.ndarray:
    xml = f"""<mujoco><worldbody>{GROUND if ground else ''}{OBSTACLES}
      <body name="probe" mocap="true"><geom name="probe" type="sphere" size="{PROBE}" contype="0" conaffinity="0"/></body>
      </worldbody></mujoco>"""
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    probe = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "probe")
    out = np.empty(len(points))
    for i, p in enumerate(points):
        data.mocap_pos[0] = p
        mujoco.mj_forward(model, data)
        out[i] = min(mujoco.mj_geomDistance(model, data, g, probe, 50.0, None)
                     for g in range(model.ngeom) if g != probe) + PROBE
    return out


@pytest.mark.parametrize("ground", [False, True])
def test_clearance_matches_mj_geom_distance(ground):
    rng = np.random.default_rng(0)
    points = np.concatenate([rng.uniform([-4, -1, 0.3], [4, 4, 4], (150, 3)),
                             rng.normal([3, 0, 2], 0.5, (30, 3)), rng.normal([0, 3, 2], 0.6, (30, 3))])
    ref = mujoco_distances(points, ground)
    outside = ref > 2e-3  # mj_geomDistance reports penetration depth inside; compare outside only
    xml = f"<mujoco><worldbody>{GROUND if ground else ''}{OBSTACLES}</worldbody></mujoco>"
    scene = Scene.from_mujoco(xml, num_envs=len(points))
    ours = scene.clearance(torch.tensor(points, dtype=torch.float32)).numpy()
    assert outside.sum() > 150
    np.testing.assert_allclose(ours[outside], ref[outside], atol=2e-3)
    assert (ours[~outside] <= 2e-3).all()  # inside (or touching) reads <= 0


def test_clearance_analytic_values_and_cap():
    scene = Scene.from_mujoco(f"<mujoco><worldbody><geom type='plane' size='0 0 1'/>{OBSTACLES}</worldbody></mujoco>",
                              num_envs=5)
    pts = torch.tensor([[0.0, 0.0, 2.0], [0.0, 0.0, 2.8], [-3.0, 0.0, 2.0], [20.0, 20.0, 1.5], [20.0, 20.0, 30.0]])
    c = scene.clearance(pts, max_distance=10.0)
    assert c[0] == pytest.approx(-0.5, abs=1e-5)  # sphere centre
    assert c[1] == pytest.approx(0.3, abs=1e-5)
    assert c[2] < 0  # inside the box
    assert c[3] == pytest.approx(1.5, abs=1e-5)  # only the ground is near
    assert c[4] == pytest.approx(10.0)  # nothing within max_distance


def test_clearance_triangles_and_bad_input():
    model = mujoco.MjModel.from_xml_string("""<mujoco><asset>
      <hfield name="hf" nrow="3" ncol="3" size="2 2 1 0.5"/></asset>
      <worldbody><geom type="hfield" hfield="hf"/></worldbody></mujoco>""")
    model.hfield_data[:] = 0.5  # flat top at z = 0.5
    scene = Scene.from_mujoco(model, num_envs=2)
    c = scene.clearance(torch.tensor([[0.0, 0.0, 1.5], [3.0, 0.0, 0.5]]))
    assert c.tolist() == pytest.approx([1.0, 1.0], abs=1e-5)
    with pytest.raises(ValueError, match="shape"):
        scene.clearance(torch.zeros(3, 3))
    with pytest.raises(TypeError):
        scene.clearance(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="finite"):
        scene.clearance(torch.tensor([[0.0, 0.0, float("inf")], [0.0, 0.0, 1.0]]))
