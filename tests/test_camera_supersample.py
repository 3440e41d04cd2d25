"""CameraConfig.supersample: s×s rays per pixel, each pixel the nearest of its rays (a min-pool).

Oracles: a camera s times finer over the same field of view, min-pooled by hand (the rays are the
same rays, so the images are equal), and a hand-placed thin trunk that falls between the rays of
one ray per pixel and is seen at its true depth with more.
"""

import math

import pytest
import torch

from sacfae.envs import CameraConfig, ConfigError, DepthCamera, Scene
from sacfae.envs.noise import NoiseConfig

IDENTITY = torch.tensor([[1.0, 0.0, 0.0, 0.0]])


def scene_from(xml_body: str) -> Scene:
    return Scene.from_mujoco(f"<mujoco><worldbody>{xml_body}</worldbody></mujoco>", num_envs=1)


@pytest.mark.parametrize("accel", ["bins", "bvh"])
@pytest.mark.parametrize("s", [2, 5])
def test_pooled_image_is_the_min_pool_of_the_finer_camera(accel, s):
    scene = Scene.forest(3, "medium", seed=4)
    gen = torch.Generator().manual_seed(0)
    pos = torch.cat([(torch.rand(3, 2, generator=gen) * 2 - 1) * 15, torch.full((3, 1), 1.5)], 1)
    yaw = torch.rand(3, generator=gen) * 6.283
    quat = torch.stack([torch.cos(yaw / 2), 0 * yaw, 0 * yaw, torch.sin(yaw / 2)], 1)
    pooled = DepthCamera(scene, CameraConfig(width=32, height=24, supersample=s, accel=accel)).render(pos, quat)
    fine = DepthCamera(scene, CameraConfig(width=32 * s, height=24 * s, accel=accel)).render(pos, quat)
    expected = fine.view(3, 24, s, 32, s).amin(dim=(2, 4))
    assert pooled.shape == (3, 24, 32)
    assert torch.equal(pooled, expected)
    if s % 2:  # an odd grid holds the pixel-centre ray of one ray per pixel: never further than it
        point = DepthCamera(scene, CameraConfig(width=32, height=24, accel=accel)).render(pos, quat)
        assert (pooled <= point + 1e-4).all() and (pooled < point - 0.5).any()


def test_a_trunk_between_the_rays_is_missed_by_one_ray_and_seen_by_five():
    # 32 px over 120°: ray columns every 3.75° (±0.33 m apart at 6 m). A 2 cm trunk 6 m ahead,
    # placed on the ray just left of the axis in the 5× finer (160-wide) grid, lies between the
    # centre rays of pixels 15 and 16: one ray per pixel misses it, 5 × 5 rays see it in pixel 15.
    fx5 = (160 / 2) / math.tan(math.radians(60))
    y = 6.0 * (0.5 / fx5)  # column 79 of the finer grid (u + 0.5 = cx - fx * y / x), at x = 6 m
    scene = scene_from(f'<geom type="cylinder" pos="6 {y:.6f} 0" size="0.02 50"/>')
    pos = torch.tensor([[0.0, 0.0, 1.5]])
    one = DepthCamera(scene, CameraConfig(width=32, height=24)).render(pos, IDENTITY)[0]
    five = DepthCamera(scene, CameraConfig(width=32, height=24, supersample=5)).render(pos, IDENTITY)[0]
    assert (one == 15.0).all()
    hit = five < 15.0
    assert hit[:, 15].all() and hit.sum() == 24  # pixel column 15 holds the finer columns 75-79
    # z-depth of the trunk's near face: 6 m minus its radius (the ray is ~0.5° off the x axis)
    assert five[:, 15] == pytest.approx(torch.full((24,), 6.0 - 0.02), abs=1e-3)


def test_intrinsics_stay_those_of_the_output_image_and_noise_is_added_after_pooling():
    scene = scene_from('<geom type="plane" size="0 0 1"/>')
    plain = DepthCamera(scene, CameraConfig(width=32, height=24))
    cam = DepthCamera(scene, CameraConfig(width=32, height=24, supersample=3, noise=NoiseConfig(variance=0.09)))
    assert cam.intrinsics == plain.intrinsics and (cam.width, cam.height) == (32, 24)
    assert "supersample=3" in repr(cam)
    looking_down = torch.tensor([[math.cos(math.pi / 4), 0.0, math.sin(math.pi / 4), 0.0]])
    clean = cam.render(torch.tensor([[0.0, 0.0, 2.0]]), looking_down)
    assert torch.allclose(clean, torch.full_like(clean, 2.0), atol=1e-5)
    noisy = cam.render(torch.tensor([[0.0, 0.0, 2.0]]), looking_down, generator=torch.Generator().manual_seed(0))
    assert 0.2 < (noisy - 2.0).std().item() < 0.4  # one noise draw per output pixel, not a min of s² noisy rays


@pytest.mark.parametrize("bad", [0, -2, 1.5, True])
def test_supersample_must_be_a_positive_int(bad):
    with pytest.raises(ConfigError, match="supersample"):
        CameraConfig(supersample=bad)
