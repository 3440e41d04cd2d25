"""CUDA path of the renderer (CUDA-graph replay, in-place BVH rebuild, clearance): same answers as on CPU."""

import pytest
import torch

from sacfae.envs import CameraConfig, DepthCamera, Scene
from sacfae.envs.noise import NoiseConfig

pytestmark = pytest.mark.gpu


def poses(n: int, seed: int = 0):
    gen = torch.Generator().manual_seed(seed)
    pos = torch.cat([(torch.rand(n, 2, generator=gen) * 2 - 1) * 20, torch.full((n, 1), 1.5)], 1)
    yaw = torch.rand(n, generator=gen) * 6.283
    quat = torch.stack([torch.cos(yaw / 2), 0 * yaw, 0 * yaw, torch.sin(yaw / 2)], 1)
    return pos, quat


def close_fraction(a: torch.Tensor, b: torch.Tensor) -> float:
    return (torch.abs(a.cpu() - b.cpu()) <= 1e-3).float().mean().item()


def test_cuda_matches_cpu_and_graph_replays_new_poses():
    cpu = Scene.forest(64, "medium", seed=1)
    gpu = Scene.forest(64, "medium", seed=1, device="cuda")
    cam_cpu, cam_gpu = DepthCamera(cpu), DepthCamera(gpu)
    for seed in range(3):  # first call captures the graph, later calls replay it with new poses
        pos, quat = poses(64, seed)
        ref = cam_cpu.render(pos, quat)
        out = cam_gpu.render(pos.cuda(), quat.cuda())
        assert out.device.type == "cuda" and close_fraction(out, ref) >= 0.999
    assert cam_gpu._graph is not None  # the CUDA graph path was taken


def test_supersampled_graph_replays_match_cpu():
    cpu = Scene.forest(16, "medium", seed=3)
    gpu = Scene.forest(16, "medium", seed=3, device="cuda")
    config = CameraConfig(width=32, height=24, supersample=5)
    cam_cpu, cam_gpu = DepthCamera(cpu, config), DepthCamera(gpu, config)
    for seed in range(2):  # capture, then replay with new poses; the pooling runs after the graph
        pos, quat = poses(16, seed)
        out = cam_gpu.render(pos.cuda(), quat.cuda())
        assert out.shape == (16, 24, 32) and close_fraction(out, cam_cpu.render(pos, quat)) >= 0.999
    assert cam_gpu._graph is not None


def test_set_geoms_on_cuda_keeps_the_graph_valid():
    gpu = Scene.forest(8, "simple", seed=0, device="cuda")
    cam = DepthCamera(gpu)
    pos, quat = poses(8)
    cam.render(pos.cuda(), quat.cuda())
    other = Scene.forest(8, "simple", seed=5, device="cuda")
    ids = torch.tensor([2, 5], device="cuda")
    gpu.set_geoms(ids, other.geom_type[ids], other.geom_pos[ids], other.geom_rot[ids], other.geom_size[ids])
    out = cam.render(pos.cuda(), quat.cuda())
    ref = DepthCamera(other).render(pos.cuda(), quat.cuda())
    assert close_fraction(out[ids], ref[ids]) >= 0.999


def test_clearance_and_noise_on_cuda():
    cpu = Scene.forest(32, "complex", seed=2)
    gpu = Scene.forest(32, "complex", seed=2, device="cuda")
    pts, _ = poses(32, 3)
    assert torch.allclose(gpu.clearance(pts.cuda()).cpu(), cpu.clearance(pts), atol=1e-4)
    cam = DepthCamera(gpu, CameraConfig(noise=NoiseConfig()))
    pos, quat = poses(32)
    a = cam.render(pos.cuda(), quat.cuda(), generator=torch.Generator("cuda").manual_seed(0))
    b = cam.render(pos.cuda(), quat.cuda(), generator=torch.Generator("cuda").manual_seed(0))
    assert torch.equal(a, b)
    with pytest.raises(ValueError, match="scene on"):
        cam.render(pos, quat)


def test_host_built_bvh_on_cuda_recaptures_after_set_geoms():
    gpu = Scene.forest(8, "medium", seed=0, device="cuda", bvh_constructor="sah")
    cam = DepthCamera(gpu)
    pos, quat = poses(8)
    ref = DepthCamera(Scene.forest(8, "medium", seed=0)).render(pos, quat)
    assert close_fraction(cam.render(pos.cuda(), quat.cuda()), ref) >= 0.999
    other = Scene.forest(8, "medium", seed=5, device="cuda")
    ids = torch.tensor([1, 6], device="cuda")
    version = gpu.version
    gpu.set_geoms(ids, other.geom_type[ids], other.geom_pos[ids], other.geom_rot[ids], other.geom_size[ids])
    assert gpu.version == version + 1  # new tree id: the camera re-captures its graph
    out = cam.render(pos.cuda(), quat.cuda())
    assert close_fraction(out[ids], DepthCamera(other).render(pos.cuda(), quat.cuda())[ids]) >= 0.999


def test_bins_match_bvh_on_cuda_with_tumbling_cameras():
    from test_screen_bins import tumbling_poses

    for density in ("simple", "complex"):
        gpu = Scene.forest(64, density, seed=4, device="cuda")
        pos, quat = tumbling_poses(Scene.forest(64, density, seed=4), 1, inside=8)
        a = DepthCamera(gpu).render(pos.cuda(), quat.cuda())
        b = DepthCamera(gpu, CameraConfig(accel="bvh")).render(pos.cuda(), quat.cuda())
        small = DepthCamera(gpu, bin_capacity=2)
        c = small.render(pos.cuda(), quat.cuda())
        assert small.bins.overflow_fraction() > 0.0
        # Bins and BVH find the same hits. On CUDA the compiler fuses multiply-adds differently in
        # the two kernels, so a ray grazing a silhouette may hit in one and miss in the other:
        # measured on an H100, 1 pixel in 250,000 differed (on CPU the images are identical).
        assert close_fraction(a, b) >= 0.99999 and close_fraction(c, b) >= 0.99999
