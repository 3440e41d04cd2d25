"""The depth launch is graph-capturable: replays see new poses and in-place scene updates (CPU capture).

DepthCamera captures a CUDA graph on GPU (tests/test_render_gpu.py); Warp's CPU capture checks
the same property here, in the default suite: nothing in the launch reads back to the host or
allocates, and ``Scene.set_geoms`` keeps every captured buffer and handle valid.
"""

import pytest
import torch
import warp as wp

from sacfae.envs import CameraConfig, DepthCamera, Scene, render


@pytest.mark.parametrize("accel", ["bins", "bvh"])
def test_captured_launch_replays_new_poses_and_set_geoms(accel):
    scene = Scene.forest(3, "simple", seed=0)
    cam = DepthCamera(scene, CameraConfig(accel=accel))
    pos = torch.tensor([[0.0, 0.0, 1.5], [3.0, 1.0, 1.5], [-4.0, 2.0, 1.0]])
    quat = torch.tensor([[1.0, 0.0, 0.0, 0.0]] * 3)
    buf = torch.empty(3, cam.height, cam.width)
    args = (wp.from_torch(pos, dtype=wp.vec3), wp.from_torch(quat, dtype=wp.vec4), cam.intrinsics, wp.from_torch(buf))
    render.launch_depth(scene, *args, bins=cam.bins)  # load the modules outside the capture
    wp.capture_begin(device="cpu")
    render.launch_depth(scene, *args, bins=cam.bins)
    graph = wp.capture_end(device="cpu")

    pos[0, 0] = 6.0
    quat[1] = torch.tensor([0.7071, 0.0, 0.0, 0.7071])
    wp.capture_launch(graph)
    assert torch.equal(buf, cam.render(pos, quat))

    other = Scene.forest(3, "simple", seed=9)
    ids = torch.tensor([1])
    scene.set_geoms(ids, other.geom_type[ids], other.geom_pos[ids], other.geom_rot[ids], other.geom_size[ids])
    wp.capture_launch(graph)
    expected = DepthCamera(other).render(pos, quat)
    assert torch.equal(buf[1], expected[1]) and not torch.equal(buf[0], expected[0])
