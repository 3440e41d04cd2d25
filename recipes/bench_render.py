"""Benchmark the Warp depth camera against three baselines on seeded forests (issue #2).

Methods, all casting the same 160×120 z-depth rays from level cameras at flight altitude (1.5 m,
random position in the forest, random yaw):

  (a) warp-bins  this renderer (sacfae.envs.DepthCamera, its default accel="bins"): per frame, the
                 analytic primitives are binned by screen tile (envs/screen_bins.py), each ray
                 tests its tile's depth-sorted list; CUDA-graph replay on GPU
      warp-bvh   the same camera with accel="bvh": the grouped wp.Bvh walked per ray
  (b) mesh       Aerial-Gym style: each env's forest tessellated into its own wp.Mesh (primitives
                 as triangle meshes of --mesh-segments facets per circle, default 16; the ground
                 as two triangles), wp.mesh_query_ray
  (c) brute      every primitive of the env tested per ray, no acceleration structure
  (d) mujoco     mujoco.mj_multiRay on the CPU, one thread, on a sample of envs (rays/s only
                 depends on the scene, so a sample gives the rate)

Timing: one warm-up call (compiles/loads kernels, captures the graph), then ``--repeats`` timed
calls each ended by ``wp.synchronize_device``; the table reports the median. rays/s counts
N·H·W rays per call; frames/s counts N images per call; ``x(a)`` is the method's time over (a)'s;
``agree`` the fraction of pixels within max(1 mm, 1 % of depth) of (a)'s image (brute force
gives 1.000; the mesh baseline differs by its facets, mostly at silhouettes). ``--timer cpu`` times process CPU time instead of wall
time (CPU only): fair per-core numbers when other jobs share the machine.

    python recipes/bench_render.py                                  # CPU, small
    python recipes/bench_render.py --device cuda --num-envs 1,64,256,1024,4096 --csv bench.csv
"""

from __future__ import annotations

import argparse
import csv
import math
import statistics
import time

import mujoco
import numpy as np
import torch
import warp as wp

from sacfae.envs import CameraConfig, DepthCamera, Scene
from sacfae.envs.forest import ForestConfig
from sacfae.envs.geometry import GeomType, quat_to_matrix
from sacfae.envs.render import camera_ray, init_warp, pixel_of, ray_geom, thread_tile
from sacfae.envs.tessellate import primitive_triangles


@wp.kernel
def mesh_depth_kernel(
    # In:
    mesh_ids: wp.array(dtype=wp.uint64),
    cam_pos: wp.array(dtype=wp.vec3),
    cam_quat: wp.array(dtype=wp.vec4),
    fx: float, fy: float, cx: float, cy: float, near: float, far: float, tile_w: int, tile_h: int,
    # Out:
    depth: wp.array3d(dtype=float),
):
    env, p = wp.tid()
    px = pixel_of(p, depth.shape[2], tile_w, tile_h)
    v = px[0]
    u = px[1]
    o = cam_pos[env]
    d = camera_ray(cam_quat[env], u, v, fx, fy, cx, cy)
    best = far
    hit = wp.mesh_query_ray(mesh_ids[env], o, d, far)
    if hit.result:
        best = hit.t
    depth[env, v, u] = wp.max(best, near)


@wp.kernel
def brute_depth_kernel(
    # In:
    num_geoms: int,
    geom_type: wp.array(dtype=wp.int32),
    geom_pos: wp.array(dtype=wp.vec3),
    geom_rot: wp.array(dtype=wp.mat33),
    geom_size: wp.array(dtype=wp.vec3),
    cam_pos: wp.array(dtype=wp.vec3),
    cam_quat: wp.array(dtype=wp.vec4),
    fx: float, fy: float, cx: float, cy: float, near: float, far: float, tile_w: int, tile_h: int,
    # Out:
    depth: wp.array3d(dtype=float),
):
    env, p = wp.tid()
    px = pixel_of(p, depth.shape[2], tile_w, tile_h)
    v = px[0]
    u = px[1]
    o = cam_pos[env]
    d = camera_ray(cam_quat[env], u, v, fx, fy, cx, cy)
    best = far
    for g in range(num_geoms):
        i = env * num_geoms + g
        gt = geom_type[i]
        if gt >= GeomType.PLANE:
            t = ray_geom(gt, geom_pos[i], geom_rot[i], geom_size[i], o, d)
            if t >= 0.0 and t < best:
                best = t
    depth[env, v, u] = wp.max(best, near)


def camera_poses(scene: Scene, half_extent: float, seed: int = 0):
    gen = torch.Generator().manual_seed(seed)
    n = scene.num_envs
    xy = (torch.rand(n, 2, generator=gen) * 2 - 1) * 0.8 * half_extent
    pos = torch.cat([xy, torch.full((n, 1), 1.5)], 1)
    yaw = torch.rand(n, generator=gen) * 2 * math.pi
    quat = torch.stack([torch.cos(yaw / 2), torch.zeros(n), torch.zeros(n), torch.sin(yaw / 2)], 1)
    return pos.to(scene.device), quat.to(scene.device)


def timed(fn, repeats: int, device, clock=time.perf_counter) -> float:
    fn()
    wp.synchronize_device(device)
    times = []
    for _ in range(repeats):
        t0 = clock()
        fn()
        wp.synchronize_device(device)
        times.append(clock() - t0)
    return statistics.median(times)


def agreement(out: torch.Tensor, ref: torch.Tensor | None) -> float:
    """Fraction of pixels within max(1 mm, 1 % of depth) of (a)'s image (NaN without (a))."""
    if ref is None:
        return float("nan")
    return (torch.abs(out - ref) <= torch.clamp(0.01 * ref, min=1e-3)).float().mean().item()


def build_meshes(scene: Scene, ground_half: float, segments: int, chunk: int = 256) -> list[wp.Mesh]:
    """One wp.Mesh per env (Aerial Gym keeps one mesh per env and indexes them by id).

    Tessellated ``chunk`` envs at a time (one batched call each, so 4096 forests cost a few
    torch calls, not 4096; and 4096 complex forests, ~50 k triangles each, never sit in memory
    at once); the infinite ground plane becomes a square of half-side ``ground_half``.
    """
    h = ground_half
    ground = torch.tensor([[[-h, -h, 0], [h, -h, 0], [h, h, 0]], [[-h, -h, 0], [h, h, 0], [-h, h, 0]]],
                          device=scene.device)
    N, G = scene.geom_type.shape
    meshes = []
    for start in range(0, N, chunk):
        stop = min(N, start + chunk)
        tris, gidx = primitive_triangles(scene.geom_type[start:stop].reshape(-1), scene.geom_pos[start:stop].reshape(-1, 3),
                                         scene.geom_rot[start:stop].reshape(-1, 3, 3),
                                         scene.geom_size[start:stop].reshape(-1, 3), segments=segments)
        env = torch.div(gidx, G, rounding_mode="floor")
        order = torch.argsort(env, stable=True)
        tris, env = tris[order], env[order]
        counts = torch.bincount(env, minlength=stop - start).tolist()
        for e, part in enumerate(torch.split(tris, counts)):
            pts = torch.cat([part, ground]).reshape(-1, 3).contiguous()
            idx = torch.arange(pts.shape[0], dtype=torch.int32, device=scene.device)
            meshes.append(wp.Mesh(points=wp.from_torch(pts, dtype=wp.vec3), indices=wp.from_torch(idx, dtype=wp.int32)))
        del tris, env, order
    return meshes


def bench_mujoco(scene: Scene, cam: DepthCamera, pos, quat, sample: int, repeats: int,
                 clock=time.perf_counter) -> float:
    """Mean seconds per frame of mj_multiRay (one CPU thread) over the first ``sample`` envs (each
    env's median over repeats); with ``sample >= N`` the same views as (a) are timed."""
    U, V = np.meshgrid(np.arange(cam.width) + 0.5, np.arange(cam.height) + 0.5)
    body = np.stack([np.ones_like(U), (cam.cx - U) / cam.fx, (cam.cy - V) / cam.fy], -1).reshape(-1, 3)
    nray = body.shape[0]
    dist, geomid = np.zeros(nray), np.zeros(nray, np.int32)
    per_env = []
    for e in range(min(sample, scene.num_envs)):
        model = mujoco.MjModel.from_xml_string(scene.to_mjcf(e))
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        rot = quat_to_matrix(quat[e].double().cpu()).numpy()
        vec = (body @ rot.T).ravel()
        p = pos[e].double().cpu().numpy()
        times = []
        for _ in range(max(1, repeats // 2)):
            t0 = clock()
            mujoco.mj_multiRay(model, data, p, vec, None, 1, -1, geomid, dist, None, nray, 1e6)
            times.append(clock() - t0)
        per_env.append(statistics.median(times))
    return statistics.fmean(per_env)


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--num-envs", default=None, help="comma list; default 1,4,16 (CPU) or 1,64,256,1024,4096")
    parser.add_argument("--densities", default="simple,medium,complex")
    parser.add_argument("--styles", default="wild",
                        help="comma list of forest styles (wild, sparse): e.g. wild,sparse to time the new "
                             "forests beside those of earlier releases")
    parser.add_argument("--methods", default="warp-bins,warp-bvh,mesh,brute,mujoco",
                        help="comma list; x(a) and agree compare with the first of warp-bins / warp-bvh given")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--bvh-constructor", default=None, choices=("sah", "median", "lbvh"),
                        help="Warp BVH builder for (a); default Warp's (CPU sah, CUDA lbvh)")
    parser.add_argument("--mesh-segments", type=int, default=16, help="facets per circle in the mesh baseline")
    parser.add_argument("--mesh-max-envs", type=int, default=1024,
                        help="skip the mesh baseline above this many envs (4096 wild forests as triangle meshes "
                             "exceeded an H100's 80 GB)")
    parser.add_argument("--mujoco-sample", type=int, default=16, help="envs timed with mj_multiRay (first k)")
    parser.add_argument("--width", type=int, default=CameraConfig().width)
    parser.add_argument("--height", type=int, default=CameraConfig().height)
    parser.add_argument("--csv", default=None)
    parser.add_argument("--timer", choices=("wall", "cpu"), default="wall",
                        help="cpu: process CPU time (CPU device only; fair per-core numbers on a shared machine)")
    args = parser.parse_args(argv)
    device = torch.device(args.device)
    if device.type == "cuda" and device.index is None:  # Warp needs the ordinal
        device = torch.device("cuda", torch.cuda.current_device())
    clock = time.perf_counter
    if args.timer == "cpu":
        if device.type != "cpu":
            parser.error("--timer cpu needs --device cpu (GPU work does not show in process time)")
        clock = time.process_time
    init_warp()
    wp_device = wp.device_from_torch(device)
    default_envs = "1,4,16" if device.type == "cpu" else "1,64,256,1024,4096"
    env_counts = [int(n) for n in (args.num_envs or default_envs).split(",")]
    methods = args.methods.split(",")
    rows = []
    print(f"device={device} ({wp_device.name}), {args.width}x{args.height}, median of {args.repeats}, "
          f"{args.timer} clock; bvh {args.bvh_constructor or 'default'}; "
          f"mujoco = mj_multiRay, 1 CPU thread, first {args.mujoco_sample} env(s) timed")
    header = f"{'style':>6} {'density':>8} {'G':>4} {'envs':>6} {'method':>9} {'ms/call':>9} {'Mrays/s':>9} {'frames/s':>10} {'x(a)':>7} {'agree':>7}"
    print(header)
    print("-" * len(header))
    for style, density in [(st, d) for st in args.styles.split(",") for d in args.densities.split(",")]:
        config = ForestConfig(density=density, style=style)
        for n in env_counts:
            scene = Scene.forest(n, seed=0, device=device, config=config, bvh_constructor=args.bvh_constructor)
            half = config.half_extent
            cams = {m: DepthCamera(scene, CameraConfig(width=args.width, height=args.height, accel=m[5:]), validate=False)
                    for m in ("warp-bins", "warp-bvh") if m in methods}
            cam = next(iter(cams.values()), None) or DepthCamera(scene, CameraConfig(width=args.width, height=args.height))
            pos, quat = camera_poses(scene, half)
            out = torch.empty(n, args.height, args.width, device=device)
            wpos, wquat, wout = wp.from_torch(pos, dtype=wp.vec3), wp.from_torch(quat, dtype=wp.vec4), wp.from_torch(out)
            G = scene.geom_type.shape[1]
            # the baselines map threads to pixels exactly as (a) does (see render.pixel_of)
            tile = thread_tile(wp_device, args.width, args.height)
            results, agree = {}, {}
            ref = None
            for method, c in cams.items():
                results[method] = timed(lambda: c.render(pos, quat, out=out), args.repeats, wp_device, clock)
                agree[method] = agreement(out, ref) if ref is not None else 1.0
                ref = out.clone() if ref is None else ref
            if "mesh" in methods and n > args.mesh_max_envs:
                print(f"{style:>6} {density:>8} {G:>4} {n:>6} {'mesh':>9}  skipped: more envs than --mesh-max-envs")
            elif "mesh" in methods:
                meshes = build_meshes(scene, ground_half=half + 100.0, segments=args.mesh_segments)
                ids = wp.array([m.id for m in meshes], dtype=wp.uint64, device=wp_device)

                def run_mesh():
                    wp.launch(mesh_depth_kernel, dim=(n, args.height * args.width),
                              inputs=[ids, wpos, wquat, *cam.intrinsics, *tile], outputs=[wout], device=wp_device)

                results["mesh"] = timed(run_mesh, args.repeats, wp_device, clock)
                agree["mesh"] = agreement(out, ref)
            if "brute" in methods:
                w = scene.warp

                def run_brute():
                    wp.launch(brute_depth_kernel, dim=(n, args.height * args.width),
                              inputs=[G, w.geom_type, w.geom_pos, w.geom_rot, w.geom_size, wpos, wquat,
                                      *cam.intrinsics, *tile], outputs=[wout], device=wp_device)

                results["brute"] = timed(run_brute, args.repeats, wp_device, clock)
                agree["brute"] = agreement(out, ref)
            if "mujoco" in methods:
                results["mujoco"] = bench_mujoco(scene, cam, pos, quat, args.mujoco_sample, args.repeats, clock) * n
            base = next(iter(results.values())) if cams else None
            for method, sec in results.items():
                rays = n * args.width * args.height / sec
                ratio = sec / base if base else float("nan")
                same = agree.get(method, float("nan"))
                rows.append(dict(device=str(device), style=style, density=density, geoms=G, envs=n, method=method,
                                 ms_per_call=sec * 1e3, rays_per_s=rays, frames_per_s=n / sec, ratio_vs_a=ratio,
                                 agree_with_a=same))
                print(f"{style:>6} {density:>8} {G:>4} {n:>6} {method:>9} {sec * 1e3:>9.2f} {rays / 1e6:>9.2f} "
                      f"{n / sec:>10.1f} {ratio:>7.2f} {same:>7.3f}")
    if args.csv:
        with open(args.csv, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]))
            writer.writeheader()
            writer.writerows(rows)
        print(f"wrote {args.csv}")
    return rows


if __name__ == "__main__":
    main()
