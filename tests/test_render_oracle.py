"""The Warp depth camera against MuJoCo's own ray caster (mj_multiRay and the camera rangefinder).

Scenes hold every supported geom type at random orientations (plane, finite tilted plane, sphere,
capsule, ellipsoid, cylinder, box, a mesh, a height field with filled data); cameras sit at random
poses, some close to and inside obstacles. Target (issue #2): |Δz| ≤ 1e-3 m on ≥ 99.9 % of the
pixels and the same hit/miss on ≥ 99.9 %.
"""

import mujoco
import numpy as np
import pytest
import torch

from sacfae.envs import CameraConfig, DepthCamera, Scene
from sacfae.envs.geometry import quat_to_matrix

FAR, NEAR = 15.0, 0.1


def random_mjcf(seed: int) -> str:
    rng = np.random.default_rng(seed)
    geoms = ['<geom type="plane" size="0 0 1"/>',
             '<geom type="plane" size="2 1.5 0.1" pos="9 0 1.5" euler="0 -80 10"/>']
    kinds = {"sphere": 1, "capsule": 2, "ellipsoid": 3, "cylinder": 2, "box": 3}
    for i in range(30):
        kind = list(kinds)[i % len(kinds)]
        size = " ".join(f"{s:.3f}" for s in rng.uniform(0.15, 0.8, kinds[kind]))
        pos = " ".join(f"{p:.3f}" for p in (rng.uniform(1, 8), rng.uniform(-4, 4), rng.uniform(0, 3)))
        euler = " ".join(f"{a:.1f}" for a in rng.uniform(-180, 180, 3))
        geoms.append(f'<geom type="{kind}" size="{size}" pos="{pos}" euler="{euler}"/>')
    verts = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]]) * 0.6
    verts = verts * rng.uniform(0.7, 1.3, (6, 1))
    faces = [0, 2, 4, 2, 1, 4, 1, 3, 4, 3, 0, 4, 2, 0, 5, 1, 2, 5, 3, 1, 5, 0, 3, 5]
    return f"""<mujoco><asset>
      <mesh name="oct" vertex="{' '.join(f'{v:.4f}' for v in verts.ravel())}" face="{' '.join(map(str, faces))}"/>
      <hfield name="hf" nrow="15" ncol="15" size="2.5 2.5 0.8 0.3"/>
    </asset><worldbody>
      {''.join(geoms)}
      <geom type="mesh" mesh="oct" pos="4 -2 1.2" euler="20 30 40"/>
      <geom type="hfield" hfield="hf" pos="6 3 0.05" euler="0 0 25"/>
    </worldbody></mujoco>"""


def load(seed: int) -> mujoco.MjModel:
    model = mujoco.MjModel.from_xml_string(random_mjcf(seed))
    rng = np.random.default_rng(seed + 100)
    r, c = np.meshgrid(np.linspace(0, 3, 15), np.linspace(0, 3, 15), indexing="ij")
    model.hfield_data[:] = (0.5 + 0.3 * np.sin(2 * r + rng.uniform()) * np.cos(3 * c) + 0.1 * rng.random(r.shape)).ravel()
    return model


def random_poses(model: mujoco.MjModel, n: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Cameras in the scene volume; a third of them placed at (or just beside) a geom centre."""
    rng = np.random.default_rng(seed)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    pos = np.stack([rng.uniform(-1, 8, n), rng.uniform(-4, 4, n), rng.uniform(0.2, 3, n)], 1)
    inside = rng.choice(np.arange(2, model.ngeom - 2), n // 3, replace=False)
    pos[: n // 3] = data.geom_xpos[inside] + rng.normal(0, 0.05, (n // 3, 3))
    quat = rng.normal(size=(n, 4))
    quat /= np.linalg.norm(quat, axis=1, keepdims=True)
    return torch.tensor(pos, dtype=torch.float32), torch.tensor(quat, dtype=torch.float32)


def mujoco_depth(model, pos, quat, camera: DepthCamera, geomgroup=None) -> np.ndarray:
    """z-depth images from mj_multiRay with the un-normalised camera rays (distance = z-depth)."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    H, W = camera.height, camera.width
    U, V = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    body = np.stack([np.ones_like(U), (camera.cx - U) / camera.fx, (camera.cy - V) / camera.fy], -1).reshape(-1, 3)
    rot = quat_to_matrix(quat.double()).numpy()
    out = np.empty((pos.shape[0], H, W))
    dist = np.zeros(H * W)
    geomid = np.zeros(H * W, np.int32)
    for i in range(pos.shape[0]):
        vec = (body @ rot[i].T).ravel()
        mujoco.mj_multiRay(model, data, pos[i].double().numpy(), vec, geomgroup, 1, -1, geomid, dist, None, H * W, 1e6)
        out[i] = np.where((dist < 0) | (dist >= FAR), FAR, np.maximum(dist, NEAR)).reshape(H, W)
    return out


def agreement(ours: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    hit_ours, hit_ref = ours < FAR, ref < FAR
    same_hit = float((hit_ours == hit_ref).mean())
    close = float((np.abs(ours - ref) <= 1e-3).mean())
    return same_hit, close


@pytest.fixture(scope="module")
def oracle_case():
    model = load(0)
    scene = Scene.from_mujoco(model, num_envs=12)
    camera = DepthCamera(scene, CameraConfig(near=NEAR, far=FAR))
    pos, quat = random_poses(model, 12, seed=1)
    return model, scene, camera, pos, quat


def test_every_geom_type_is_in_the_scene(oracle_case):
    model, scene, *_ = oracle_case
    assert set(scene.geom_type[0].tolist()) == {0, 2, 3, 4, 5, 6}
    assert scene.triangles.shape[0] > 0  # mesh + height field
    assert set(model.geom_type.tolist()) == {0, 1, 2, 3, 4, 5, 6, 7}


def test_matches_mj_multiray(oracle_case):
    model, scene, camera, pos, quat = oracle_case
    ours = camera.render(pos, quat).numpy()
    ref = mujoco_depth(model, pos, quat, camera)
    same_hit, close = agreement(ours, ref)
    assert same_hit >= 0.999, f"hit/miss agreement {same_hit:.5f}"
    assert close >= 0.999, f"|dz| <= 1e-3 on {close:.5f} of pixels"
    # The scene is busy: most pixels hit something, several cameras start inside geoms.
    assert (ref < FAR).mean() > 0.5
    assert (ref[:4] <= 1.0).mean() > 0.05


def test_matches_mujoco_rangefinder():
    """MuJoCo's camera rangefinder (its own z-depth image) for an FLU camera in its own body."""
    base = random_mjcf(3)
    rng = np.random.default_rng(7)
    for trial in range(2):
        p = np.array([rng.uniform(-1, 3), rng.uniform(-2, 2), rng.uniform(0.5, 2.5)])
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        cam_body = (f'<body pos="{" ".join(map(str, p))}" quat="{" ".join(map(str, q))}">'
                    '<camera name="cam" xyaxes="0 -1 0 0 0 1" fovy="104.8218" resolution="160 120"/></body>')
        xml = base.replace("</worldbody>", cam_body + "</worldbody>").replace(
            "</mujoco>", '<sensor><rangefinder camera="cam" data="depth"/></sensor></mujoco>')
        model = mujoco.MjModel.from_xml_string(xml)
        model.hfield_data[:] = 0.4
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        img = data.sensordata.reshape(120, 160)
        ref = np.where((img < 0) | (img >= FAR), FAR, np.maximum(img, NEAR))
        scene = Scene.from_mujoco(model)
        ours = DepthCamera(scene).render(torch.tensor(p[None], dtype=torch.float32),
                                         torch.tensor(q[None], dtype=torch.float32))[0].numpy()
        same_hit, close = agreement(ours, ref)
        assert same_hit >= 0.999 and close >= 0.999, (trial, same_hit, close)


def test_geomgroup_mask_matches_mj_multiray():
    """Geoms in groups 0..5 (planes, the mesh and the height field included), half masked out."""
    model = load(5)
    model.geom_group[:] = np.arange(model.ngeom) % 6
    mask = np.array([1, 0, 1, 0, 1, 1], np.uint8)
    scene = Scene.from_mujoco(model, num_envs=4, geomgroup=mask)
    camera = DepthCamera(scene)
    pos, quat = random_poses(model, 4, seed=6)
    ref = mujoco_depth(model, pos, quat, camera, geomgroup=mask)
    full = mujoco_depth(model, pos, quat, camera)
    same_hit, close = agreement(camera.render(pos, quat).numpy(), ref)
    assert same_hit >= 0.999 and close >= 0.999, (same_hit, close)
    assert (np.abs(ref - full) > 1e-3).mean() > 0.05  # the mask matters in this scene


def test_wild_forest_matches_mj_multiray_on_every_part_kind():
    """A generated wild forest written as MJCF: each of its part kinds (trunks, canopies, branches,
    sapling trunks and crowns, bushes, leaning trunks) is hit by some pixels, and the Warp image
    equals MuJoCo's there."""
    from sacfae.envs.forest import ForestConfig, forest_layout, generate_forest
    from sacfae.envs.geometry import GEOM_NONE
    from sacfae.envs.mjcf import geoms_to_mjcf

    config = ForestConfig(density="complex")
    forest = generate_forest(1, config, torch.Generator().manual_seed(2), goal_xy=(20.0, 0.0))
    one = {k: v[0] for k, v in forest.items()}
    model = mujoco.MjModel.from_xml_string(geoms_to_mjcf(**one))
    n = 24
    rng = np.random.default_rng(4)
    pos = np.stack([rng.uniform(-18, 18, n), rng.uniform(-18, 18, n), rng.uniform(0.5, 4.5, n)], 1)
    yaw = rng.uniform(-np.pi, np.pi, n)
    pitch = rng.uniform(-0.3, 0.5, n)  # level-ish cameras looking at the band, some up at canopies
    quat = np.stack([np.cos(yaw / 2) * np.cos(pitch / 2), np.sin(yaw / 2) * np.sin(pitch / 2),
                     np.cos(yaw / 2) * np.sin(pitch / 2), np.sin(yaw / 2) * np.cos(pitch / 2)], 1)
    pos, quat = torch.tensor(pos, dtype=torch.float32), torch.tensor(quat, dtype=torch.float32)
    # The env's own path: the generator's tensors (not the MJCF) in a Scene, one forest per camera.
    scene = Scene.from_geoms(**{k: v[None].expand(n, *v.shape).contiguous() for k, v in one.items()})
    camera = DepthCamera(scene, CameraConfig(near=NEAR, far=FAR))
    ours = camera.render(pos, quat).numpy()
    ref = mujoco_depth(model, pos, quat, camera)
    same_hit, close = agreement(ours, ref)
    assert same_hit >= 0.999 and close >= 0.999, (same_hit, close)
    # Which part each MuJoCo geom is: the MJCF keeps the enabled slots in order.
    slots = np.flatnonzero(one["geom_type"].numpy() != GEOM_NONE)
    part_of_slot = np.empty(one["geom_type"].shape[0], dtype=object)
    for part, sl in forest_layout(config).items():
        part_of_slot[sl] = part
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    H, W = camera.height, camera.width
    U, V = np.meshgrid(np.arange(W) + 0.5, np.arange(H) + 0.5)
    body = np.stack([np.ones_like(U), (camera.cx - U) / camera.fx, (camera.cy - V) / camera.fy], -1).reshape(-1, 3)
    rot = quat_to_matrix(quat.double()).numpy()
    geomid, dist = np.zeros(H * W, np.int32), np.zeros(H * W)
    hit_parts = set()
    for i in range(n):
        mujoco.mj_multiRay(model, data, pos[i].double().numpy(), (body @ rot[i].T).ravel(), None, 1, -1,
                           geomid, dist, None, H * W, 1e6)
        hit = geomid[(geomid >= 0) & (dist < FAR)]
        hit_parts |= set(part_of_slot[slots[np.unique(hit)]])
    assert {"ground", "trunk", "canopy", "branch", "sapling_trunk", "sapling_crown", "bush",
            "leaning"} <= hit_parts, hit_parts


@pytest.mark.slow
def test_matches_mj_multiray_many_scenes():
    for seed in range(1, 5):
        model = load(seed)
        scene = Scene.from_mujoco(model, num_envs=32)
        camera = DepthCamera(scene)
        pos, quat = random_poses(model, 32, seed=seed + 10)
        same_hit, close = agreement(camera.render(pos, quat).numpy(), mujoco_depth(model, pos, quat, camera))
        assert same_hit >= 0.999 and close >= 0.999, (seed, same_hit, close)
