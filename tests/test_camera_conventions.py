"""DepthCamera conventions (docs/DESIGN.md §2): intrinsics, z-depth, image orientation, near/far, inputs."""

import math

import pytest
import torch

from sacfae.envs import CameraConfig, DepthCamera, Scene
from sacfae.envs.noise import GaussianNoise, NoiseConfig

IDENTITY = torch.tensor([[1.0, 0.0, 0.0, 0.0]])
PITCH_DOWN = torch.tensor([[math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0]])  # body +x -> world -z


def scene_from(xml_body: str, num_envs: int = 1) -> Scene:
    return Scene.from_mujoco(f"<mujoco><worldbody>{xml_body}</worldbody></mujoco>", num_envs=num_envs)


def test_default_intrinsics_match_spec():
    cam = DepthCamera(scene_from('<geom type="plane" size="0 0 1"/>'))
    assert (cam.width, cam.height, cam.near, cam.far) == (160, 120, 0.1, 15.0)
    assert cam.fx == pytest.approx(46.188, abs=1e-3) and cam.fy == cam.fx
    assert (cam.cx, cam.cy) == (80.0, 60.0)
    assert math.degrees(cam.vfov) == pytest.approx(104.82, abs=0.01)


@pytest.mark.parametrize("height", [0.5, 2.0, 7.0])
def test_looking_down_at_a_plane_gives_constant_depth(height):
    cam = DepthCamera(scene_from('<geom type="plane" size="0 0 1"/>'))
    depth = cam.render(torch.tensor([[0.3, -1.0, height]]), PITCH_DOWN)
    assert torch.allclose(depth, torch.full_like(depth, height), atol=1e-5)


def test_row_zero_is_the_top():
    """Looking level over a ground plane: the lower rows see ground, the upper rows sky (far)."""
    cam = DepthCamera(scene_from('<geom type="plane" size="0 0 1"/>'))
    depth = cam.render(torch.tensor([[0.0, 0.0, 1.0]]), IDENTITY)[0]
    assert (depth[: cam.height // 2] == cam.far).all()
    # z-depth of the ground in row v: h * fy / (v + 0.5 - cy), beyond far just below the horizon
    assert (depth[64:] < cam.far).all()
    v = torch.arange(cam.height // 2, cam.height)
    expected = torch.clamp(1.0 * cam.fy / (v + 0.5 - cam.cy), max=cam.far)
    assert torch.allclose(depth[v, 0], expected, rtol=1e-5)


def test_left_is_left():
    cam = DepthCamera(scene_from('<geom type="sphere" pos="5 2 1" size="0.5"/>'))
    depth = cam.render(torch.tensor([[0.0, 0.0, 1.0]]), IDENTITY)[0]
    cols = torch.nonzero(depth < cam.far)[:, 1]
    assert cols.numel() > 0 and cols.max() < cam.width // 2
    # centre column of the sphere: u + 0.5 = cx - fx * y / x
    assert cols.float().mean() + 0.5 == pytest.approx(cam.cx - cam.fx * 2 / 5, abs=1.0)


def test_near_clips_and_occludes_far_misses():
    cam = DepthCamera(scene_from('<geom type="box" pos="0.05 0 1" size="0.01 1 1"/><geom type="box" pos="3 0 1" size="0.1 5 5"/>'))
    depth = cam.render(torch.tensor([[0.0, 0.0, 1.0]]), IDENTITY)[0]
    assert depth[60, 80] == pytest.approx(cam.near)  # wall at 0.04 m reads near and hides the far wall
    empty = DepthCamera(scene_from('<geom type="sphere" pos="0 0 -50" size="1"/>'))
    assert (empty.render(torch.tensor([[0.0, 0.0, 1.0]]), IDENTITY) == empty.far).all()


def test_far_clips_by_depth_not_range():
    """A wall at z-depth 14 m is seen in the corners too (range there ≈ 30 m)."""
    cam = DepthCamera(scene_from('<geom type="box" pos="14.1 0 0" size="0.1 50 50"/>'))
    depth = cam.render(torch.tensor([[0.0, 0.0, 0.0]]), IDENTITY)
    assert torch.allclose(depth, torch.full_like(depth, 14.0), atol=1e-4)


def test_custom_intrinsics_and_out_buffer():
    cam = DepthCamera(scene_from('<geom type="plane" size="0 0 1"/>'), CameraConfig(width=32, height=8, hfov_deg=90.0, near=0.5, far=4.0))
    assert cam.fx == pytest.approx(16.0) and cam.cy == 4.0
    out = torch.empty(1, 8, 32)
    res = cam.render(torch.tensor([[0.0, 0.0, 0.2]]), PITCH_DOWN, out=out)
    assert res.data_ptr() == out.data_ptr() and torch.allclose(out, torch.full_like(out, 0.5))


def test_tiled_and_row_major_thread_maps_give_the_same_image():
    import warp as wp

    from sacfae.envs import render

    scene = Scene.forest(2, "complex", seed=4)
    cam = DepthCamera(scene)
    pos, quat = torch.tensor([[1.0, 2.0, 1.5], [-3.0, 0.5, 2.0]]), torch.tensor([[0.9, 0.1, 0.0, 0.4]] * 2)
    images = []
    for tiled in (False, True):
        out = torch.empty(2, 120, 160)
        render.launch_depth(scene, wp.from_torch(pos, dtype=wp.vec3), wp.from_torch(quat, dtype=wp.vec4),
                            cam.intrinsics, wp.from_torch(out), tiled=tiled)
        images.append(out)
    assert torch.equal(images[0], images[1]) and torch.equal(images[1], cam.render(pos, quat))
    assert (images[0] < cam.far).float().mean() > 0.3
    odd = DepthCamera(scene, CameraConfig(width=37, height=11))  # no tile divides it: row-major
    assert odd.render(pos, quat).shape == (2, 11, 37)


def test_bad_inputs_raise():
    cam = DepthCamera(scene_from('<geom type="plane" size="0 0 1"/>', num_envs=2))
    pos, quat = torch.zeros(2, 3), IDENTITY.repeat(2, 1)
    with pytest.raises(ValueError, match="shape"):
        cam.render(pos[:1], quat)
    with pytest.raises(TypeError, match="float32"):
        cam.render(pos.double(), quat)
    with pytest.raises(TypeError, match="torch.Tensor"):
        cam.render(pos.numpy(), quat)
    with pytest.raises(ValueError, match="finite"):
        cam.render(torch.tensor([[0.0, 0.0, float("nan")], [0.0, 0.0, 1.0]]), quat)
    with pytest.raises(ValueError, match="finite"):
        cam.render(pos, torch.zeros(2, 4))
    with pytest.raises(ValueError, match="out"):
        cam.render(pos, quat, out=torch.empty(2, 120, 161))
    with pytest.raises(ValueError, match="scene on cpu"):
        cam.render(pos.to("meta"), quat)
    with pytest.raises(ValueError, match="hfov"):
        DepthCamera(cam.scene, CameraConfig(hfov_deg=180.0))


def test_noise_is_seeded_and_clipped():
    scene = scene_from('<geom type="plane" size="0 0 1"/>')
    cam = DepthCamera(scene, CameraConfig(noise=NoiseConfig()))
    pos = torch.tensor([[0.0, 0.0, 5.0]])
    a = cam.render(pos, PITCH_DOWN, generator=torch.Generator().manual_seed(3))
    b = cam.render(pos, PITCH_DOWN, generator=torch.Generator().manual_seed(3))
    assert torch.equal(a, b)
    assert a.var().item() == pytest.approx(0.1, rel=0.05) and a.mean().item() == pytest.approx(5.0, abs=0.01)
    low = DepthCamera(scene, CameraConfig(noise=NoiseConfig(variance=4.0))).render(
        torch.tensor([[0.0, 0.0, 0.3]]), PITCH_DOWN, generator=torch.Generator().manual_seed(0))
    assert low.min() == pytest.approx(0.1) and low.max() <= 15.0
    # Without a generator the image is clean, whatever the config; a disabled noise adds nothing.
    clean = DepthCamera(scene).render(pos, PITCH_DOWN)
    assert torch.allclose(clean, torch.full_like(clean, 5.0), atol=1e-5)
    off = DepthCamera(scene, CameraConfig(noise=NoiseConfig(enabled=False))).render(
        pos, PITCH_DOWN, generator=torch.Generator().manual_seed(3))
    assert torch.allclose(off, torch.full_like(off, 5.0), atol=1e-5)


def test_noise_options():
    depth = torch.full((4, 120, 160), 10.0)
    gen = torch.Generator().manual_seed(1)
    GaussianNoise(NoiseConfig(variance=0.0, range_std_ratio=0.05)).apply_(depth, 0.1, 15.0, gen)
    assert depth.std().item() == pytest.approx(0.5, rel=0.05)
    depth = torch.full((4, 120, 160), 3.0)
    GaussianNoise(NoiseConfig(variance=0.0, dropout=0.2)).apply_(depth, 0.1, 15.0, gen)
    assert (depth == 15.0).float().mean().item() == pytest.approx(0.2, abs=0.01)
    with pytest.raises(ValueError, match="dropout"):
        NoiseConfig(dropout=1.5)
    with pytest.raises(ValueError, match="variance"):
        NoiseConfig(variance=-1.0)


def test_geom_type_codes_are_mujocos():
    import mujoco

    from sacfae.envs.geometry import GEOM_NONE, GeomType

    for code in GeomType:
        if code is not GeomType.NONE:
            assert int(getattr(mujoco.mjtGeom, f"mjGEOM_{code.name}")) == int(code), code
    assert GEOM_NONE == GeomType.NONE == -1


def test_analytic_geoms_sit_beside_geom_type_and_the_solid_ones_are_contiguous():
    from sacfae.envs.geometry import ANALYTIC_GEOMS, GeomType

    assert GeomType.PLANE in ANALYTIC_GEOMS and GeomType.MESH not in ANALYTIC_GEOMS
    assert GeomType.HFIELD not in ANALYTIC_GEOMS
    # The kernels test "solid analytic" as SPHERE <= t <= BOX: that must be exactly the set.
    solid = {int(g) for g in ANALYTIC_GEOMS if g != GeomType.PLANE}
    assert solid == set(range(int(GeomType.SPHERE), int(GeomType.BOX) + 1))


def test_importing_the_env_package_initialises_no_warp():
    import subprocess
    import sys

    code = ("import sacfae.envs.render, sacfae.envs.scene, sacfae.envs.navigation, sacfae.envs.geometry;"
            "import sacfae.envs.render as r; print(r._warp_ready)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
