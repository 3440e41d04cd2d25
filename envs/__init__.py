"""sacfae.envs — the batched forest simulator: scenes, the Warp depth camera, drone dynamics, the
TorchRL environment and a Gymnasium adapter.

Design (one concern per file; data flows top to bottom)::

    forest_config.py  ForestConfig and its styles (wild, sparse): kinds, sizes, densities
    forest.py      seeded, vectorised forest generator -> padded geom tensors (N, G, ...)
    difficulty.py  how hard a forest is to cross blind: the blocked share of the straight path
    mjcf.py        geom tensors <-> MJCF text (write a forest for MuJoCo's viewer)
    geometry.py    GeomType (from mujoco.mjtGeom, plus NONE = -1) and ANALYTIC_GEOMS, the one owner of
                   geom codes; quaternion / rotation helpers (wxyz, batched torch)
    mujoco_import.py  MjModel -> geom tensors + world-frame triangles (meshes, height fields)
    tessellate.py  height-field solids and primitive meshes (the triangle-mesh baseline)
    scene.py       Scene: the static geometry of N envs on one torch device, built from MuJoCo
                   (MjModel / MJCF string / path, one for all or one per env) or from forest.py;
                   owns the Warp acceleration structures (grouped BVH, grouped mesh)
    render.py      Warp ray-casting kernels (module level, # In: / # Out:) and the depth launcher;
                   per-geom-type ray maths in @wp.func, matching MuJoCo's mj_ray; init_warp()
                   (lazy: importing it initialises nothing)
    screen_bins.py per-frame screen-space bins: which geoms each image tile can see, sorted by
                   depth (the camera's first-level acceleration; BVH fallback in full tiles)
    clearance.py   clearance kernel + launcher: distance from N points to the nearest surface
    camera.py      CameraConfig; DepthCamera: intrinsics (docs/DESIGN.md §2), poses (N,3)+(N,4 wxyz) ->
                   depth (N,H,W) float32 metres, sensor noise; preallocated buffers, CUDA graph
    depth_codec.py the one depth <-> uint8 pair (round(255 d)) for everything stored or shown
    noise.py       sensor noise models (Gaussian per paper §4.1, range-proportional, dropout)
    config_tree.py the one config parser: typed dataclass trees overridden by dotted keys, JSON;
                   ConfigError, what every config validator raises
    nav_config.py  NavConfig: every env parameter as one typed tree (task, camera, dynamics,
                   reward, forest sections, each owned by its file), with presets
    dynamics.py    DynamicsConfig; DroneState (a tensorclass); first-order body-velocity / yaw-rate
                   tracking with limits
    rewards.py     RewardConfig; pure functions: the named reward terms of paper eq. (1)-(3)
    navigation.py  ForestNavEnv (TorchRL EnvBase, batch [N]); frame stacking and 10/20 Hz timing;
                   its live state is the EpisodeState tensorclass
    gym_adapter.py Gymnasium single and vector adapters
    registration.py  registers "sacfae/ForestNav-v0" on import (strings only: cheap)

Scene geometry contract (what scene.py, forest.py, mjcf.py and render.py share):
    geom_type  (N, G) int32    MuJoCo ``mjtGeom`` codes; ``GEOM_NONE`` (-1) marks padding/disabled
    geom_pos   (N, G, 3) f32   world position of each geom (MuJoCo ``geom_xpos``)
    geom_rot   (N, G, 3, 3)    world-from-geom rotation (MuJoCo ``geom_xmat`` reshaped)
    geom_size  (N, G, 3) f32   MuJoCo ``geom_size`` semantics per type
    triangles                  meshes and height fields, tessellated to world-frame triangles,
                               one Warp mesh (grouped by env) for the whole batch

Heavy names are imported lazily so that ``import sacfae.envs`` stays cheap; it registers the
Gymnasium id ``sacfae/ForestNav-v0`` (no torch or Warp import needed for that).
"""

from __future__ import annotations

import importlib

_LAZY = {
    "Scene": ".scene",
    "GEOM_NONE": ".scene",
    "UnsupportedGeomError": ".scene",
    "DepthCamera": ".camera",
    "CameraConfig": ".nav_config",
    "GaussianNoise": ".noise",
    "NoiseConfig": ".noise",
    "generate_forest": ".forest",
    "ForestConfig": ".forest_config",
    "DENSITY_NAMES": ".forest_config",
    "ForestNavEnv": ".navigation",
    "EPISODE_KEYS": ".navigation",
    "NavConfig": ".nav_config",
    "TaskConfig": ".nav_config",
    "DynamicsConfig": ".dynamics",
    "RewardConfig": ".rewards",
    "REWARD_TERMS": ".rewards",
    "ConfigError": ".config_tree",
}

__all__ = sorted(_LAZY)

from .registration import register_envs as _register_envs  # noqa: E402

_register_envs()


def __getattr__(name: str):
    if name in _LAZY:
        module = importlib.import_module(_LAZY[name], __name__)
        return getattr(module, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
