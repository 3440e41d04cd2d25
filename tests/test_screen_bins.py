"""Screen-space bins (envs/screen_bins.py): the same image as the BVH walk, bit for bit.

The bins only decide which geoms a ray tests and in which order it may stop; the ray maths are
the BVH path's. So the two images must be identical (not merely close) for any camera pose:
level and tumbling cameras, cameras inside and beside obstacles, any image and bin size, and
tiles that overflow their capacity (those fall back to the BVH). The MuJoCo oracle tests run the
default (binned) camera too.
"""

import math

import numpy as np
import pytest
import torch

from sacfae.envs import CameraConfig, DepthCamera, Scene
from sacfae.envs.screen_bins import ScreenBins


def tumbling_poses(scene: Scene, seed: int, inside: int = 0):
    """Random positions in the forest at 0.2-3 m, random full orientations; the first ``inside``
    cameras sit at (or within 5 cm of) an obstacle's centre."""
    gen = torch.Generator().manual_seed(seed)
    n = scene.num_envs
    pos = torch.cat([(torch.rand(n, 2, generator=gen) * 2 - 1) * 18, 0.2 + 2.8 * torch.rand(n, 1, generator=gen)], 1)
    for e in range(inside):
        solid = torch.nonzero(scene.geom_type[e] >= 2).flatten()
        g = solid[torch.randint(len(solid), (1,), generator=gen)]
        pos[e] = scene.geom_pos[e, g] + 0.05 * torch.randn(3, generator=gen)
    quat = torch.randn(n, 4, generator=gen)
    return pos, quat / quat.norm(dim=1, keepdim=True)


@pytest.mark.parametrize("density", ["simple", "medium", "complex"])
def test_bins_equal_bvh_on_forests(density):
    scene = Scene.forest(8, density, seed=3)
    bins, bvh = DepthCamera(scene), DepthCamera(scene, CameraConfig(accel="bvh"))
    assert bins.accel == "bins" and bvh.bins is None
    for seed in range(2):
        pos, quat = tumbling_poses(scene, seed, inside=3)
        a, b = bins.render(pos, quat), bvh.render(pos, quat)
        assert torch.equal(a, b), f"{(a != b).sum().item()} pixels differ"
        assert (a < bins.far).float().mean() > 0.3  # the views see obstacles, not only sky
    # Tumbling cameras inside clutter: a few tiles may overflow the capacity (they fall back to the
    # BVH, same pixels), most do not.
    assert (bins.bins.tile_count.numpy() < 0).mean() < 0.1


def test_level_camera_at_flight_height():
    scene = Scene.forest(6, "medium", seed=0)
    gen = torch.Generator().manual_seed(0)
    pos = torch.cat([(torch.rand(6, 2, generator=gen) * 2 - 1) * 15, torch.full((6, 1), 1.5)], 1)
    yaw = torch.rand(6, generator=gen) * 2 * math.pi
    quat = torch.stack([torch.cos(yaw / 2), 0 * yaw, 0 * yaw, torch.sin(yaw / 2)], 1)
    assert torch.equal(DepthCamera(scene).render(pos, quat), DepthCamera(scene, CameraConfig(accel="bvh")).render(pos, quat))


def test_overflowing_tiles_fall_back_to_the_bvh():
    scene = Scene.forest(6, "complex", seed=1)
    pos, quat = tumbling_poses(scene, 4, inside=2)
    small = DepthCamera(scene, bin_capacity=2)
    out = small.render(pos, quat)
    assert 0.05 < small.bins.overflow_fraction() < 1.0  # both paths are taken
    assert torch.equal(out, DepthCamera(scene, CameraConfig(accel="bvh")).render(pos, quat))


@pytest.mark.parametrize("size,bin_size", [((37, 23), (5, 3)), ((64, 48), (64, 48)), ((20, 10), (1, 1))])
def test_any_image_and_bin_size(size, bin_size):
    scene = Scene.forest(4, "medium", seed=2)
    pos, quat = tumbling_poses(scene, 7, inside=1)
    w, h = size
    a = DepthCamera(scene, CameraConfig(width=w, height=h, hfov_deg=100.0), bin_size=bin_size).render(pos, quat)
    b = DepthCamera(scene, CameraConfig(width=w, height=h, hfov_deg=100.0, accel="bvh")).render(pos, quat)
    assert torch.equal(a, b)


def test_scene_with_triangles_and_planes():
    """Meshes, a height field and a tilted finite plane stay outside the bins and still render."""
    from test_render_oracle import load, random_poses

    scene = Scene.from_mujoco(load(2), num_envs=6)
    pos, quat = random_poses(load(2), 6, seed=3)
    assert torch.equal(DepthCamera(scene).render(pos, quat), DepthCamera(scene, CameraConfig(accel="bvh")).render(pos, quat))


def test_tile_rectangle_of_a_sphere_by_hand():
    """Camera at the origin looking along +x; a sphere of radius 0.5 at 5 m ahead.

    Its AABB spans x in [4.5, 5.5], |y|, |z| <= 0.5, so its projection has |y/x|, |z/x| <= 1/9:
    u in 79.5 ± 46.188/9 = [74.37, 84.63], v in 59.5 ± 5.13 = [54.37, 64.63]; widened by the
    1 px margin and divided into 16x8 tiles: columns 73//16 = 4 .. 85//16 = 5, rows
    53//8 = 6 .. 65//8 = 8. Its nearest depth is 4.5.
    """
    scene = Scene.from_geoms(torch.tensor([[2]], dtype=torch.int32), torch.tensor([[[5.0, 0.0, 0.0]]]),
                             torch.eye(3)[None, None], torch.tensor([[[0.5, 0.0, 0.0]]]))
    cam = DepthCamera(scene)
    depth = cam.render(torch.zeros(1, 3), torch.tensor([[1.0, 0.0, 0.0, 0.0]]))
    assert cam.bins.geom_tiles.numpy()[0].tolist() == [4, 6, 5, 8]
    assert cam.bins.geom_zmin.numpy()[0] == pytest.approx(4.5, abs=1e-4)  # AABBs are padded by ~1e-5
    count = cam.bins.tile_count.numpy()[0].reshape(cam.bins.tiles_y, cam.bins.tiles_x)
    expected = np.zeros_like(count)
    expected[6:9, 4:6] = 1
    assert (count == expected).all()
    a = 1.0 + 2 * (0.5 / cam.fx) ** 2  # |d|² of pixel (60, 80)'s ray; it meets the sphere at t:
    assert depth[0, 60, 80].item() == pytest.approx((5.0 - math.sqrt(25.0 - a * 24.75)) / a, abs=1e-5)


def test_geoms_behind_or_beyond_far_are_in_no_tile_and_wrapping_ones_in_all():
    types = torch.tensor([[2, 2, 5]], dtype=torch.int32)
    pos = torch.tensor([[[-3.0, 0.0, 0.0], [20.0, 0.0, 0.0], [0.0, 0.0, 0.0]]])
    size = torch.tensor([[[0.5, 0, 0], [0.5, 0, 0], [1.0, 2.0, 0]]])
    scene = Scene.from_geoms(types, pos, torch.eye(3).expand(1, 3, 3, 3), size)
    cam = DepthCamera(scene)
    depth = cam.render(torch.zeros(1, 3), torch.tensor([[1.0, 0.0, 0.0, 0.0]]))
    rects = cam.bins.geom_tiles.numpy()
    assert rects[0, 0] > rects[0, 2] and rects[1, 0] > rects[1, 2]  # empty: behind, beyond far
    assert rects[2].tolist() == [0, 0, cam.bins.tiles_x - 1, cam.bins.tiles_y - 1]  # camera inside
    # pixel (60, 80) casts (1, -0.5/fx, -0.5/fy): it leaves the unit cylinder at 1/sqrt(1 + (0.5/fx)²)
    assert depth[0, 60, 80].item() == pytest.approx(1.0 / math.sqrt(1.0 + (0.5 / cam.fx) ** 2), abs=1e-6)


def test_bad_settings_are_rejected():
    scene = Scene.forest(1, "simple", seed=0)
    with pytest.raises(ValueError, match="accel must be one of"):
        DepthCamera(scene, CameraConfig(accel="grid"))
    with pytest.raises(ValueError, match="bin width must be an int >= 1"):
        DepthCamera(scene, bin_size=(0, 8))
    with pytest.raises(ValueError, match="capacity must be an int >= 1"):
        ScreenBins(1, 4, 160, 120, "cpu", capacity=0)
