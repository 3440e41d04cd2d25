"""ForestNavEnv (envs/navigation.py): specs, terminations, partial resets, timing, seeding, input checks."""

import math

import pytest
import torch
from torchrl.envs.utils import check_env_specs

from sacfae.envs import ForestNavEnv
from sacfae.envs.geometry import GeomType
from sacfae.envs.nav_config import TaskConfig, nav_config
from sacfae.envs.navigation import EPISODE_KEYS
from sacfae.envs.rewards import REWARD_TERMS

HOVER_VX = -1.0 + 2.0 * 0.6 / 3.6  # action a_x whose vx command is 0


def hover(n, **cmd):
    a = torch.zeros(n, 4)
    a[:, 0] = HOVER_VX
    for i, k in enumerate(("vx", "vy", "vz", "yaw")):
        if k in cmd:
            a[:, i] = cmd[k]
    return a


def step(env, td, action):
    td = td.clone()
    td["action"] = action
    return env.step(td)["next"]


@pytest.mark.parametrize("n", [1, 8])
def test_check_env_specs(n):
    env = ForestNavEnv(num_envs=n, seed=0, task={"max_steps": 20}, forest={"density": "simple"})
    check_env_specs(env, seed=0)
    spec = env.observation_spec
    assert spec["depth"].shape == (n, 4, 120, 160) and spec["state"].shape == (n, 9)
    assert env.action_spec.shape == (n, 4)
    assert set(spec["reward_terms"].keys()) == set(REWARD_TERMS)
    assert set(spec["episode"].keys()) == set(EPISODE_KEYS)


def test_reset_observation_and_reward_sum():
    env = ForestNavEnv(num_envs=3, seed=0, preset="oracle", task={"initial_yaw": "goal"}, forest={"density": 0.0})
    td = env.reset()
    depth, state = td["depth"], td["state"]
    assert depth.dtype == torch.float32 and 0 <= depth.min() and depth.max() <= 1
    assert torch.equal(depth[:, 0], depth[:, 3])  # stack filled with the first frame
    # Facing the goal: it lies 20 m straight ahead in the body frame; at rest.
    torch.testing.assert_close(state[:, :3], torch.tensor([[20.0, 0.0, 0.0]] * 3), atol=1e-4, rtol=0)
    assert torch.equal(state[:, 3:], torch.zeros(3, 6))
    out = step(env, td, hover(3, vx=1.0))
    total = sum(out["reward_terms", k] for k in REWARD_TERMS)
    torch.testing.assert_close(out["reward"], total)
    torch.testing.assert_close(out["reward_terms", "time"], torch.full((3, 1), -0.005))
    # Flying straight at the goal: progress = 20 * (decrease of distance) / 20.
    dx = env.drone.pos - torch.tensor([0.0, 0.0, 2.0])
    torch.testing.assert_close(out["reward_terms", "progress"][:, 0], dx.norm(dim=-1), atol=1e-4, rtol=0)


def test_success_terminates_with_goal_reward():
    env = ForestNavEnv(num_envs=2, seed=0, preset="oracle", forest={"density": 0.0})
    td = env.reset()
    env.goal[0] = env.drone.pos[0] + torch.tensor([0.5, 0.0, 0.0])
    out = step(env, td, hover(2))
    assert out["terminated"].squeeze(1).tolist() == [True, False]
    assert out["done"].squeeze(1).tolist() == [True, False]
    assert out["truncated"].any().item() is False
    assert out["reward_terms", "goal"].squeeze(1).tolist() == [20.0, 0.0]
    assert out["episode", "success"].squeeze(1).tolist() == [1.0, 0.0]
    assert out["episode", "length"].squeeze(1).tolist() == [1.0, 1.0]


def test_crash_on_obstacle_clearance():
    env = ForestNavEnv(num_envs=1, seed=0, preset="oracle", forest={"density": "simple"})
    td = env.reset()
    scene = env.scene
    trunks = (scene.geom_type[0] == GeomType.CYLINDER).nonzero().squeeze(1)
    g = int(trunks[0])
    centre, radius = scene.geom_pos[0, g], float(scene.geom_size[0, g, 0])
    env.drone.pos[0, :2] = centre[:2] + torch.tensor([radius + 0.2, 0.0])
    out = step(env, td, hover(1))
    assert out["terminated"].item() and out["episode", "crash"].item() == 1.0
    assert out["reward_terms", "crash"].item() == -20.0


def test_crash_leaving_flight_volume():
    env = ForestNavEnv(num_envs=3, seed=0, preset="oracle", forest={"density": 0.0})
    td = env.reset()
    limit = env.forest_config.half_extent + env.config.task.boundary_margin
    env.drone.pos[1, 0] = limit - 0.001  # leaves sideways
    env.drone.pos[2, 2] = 4.999 # leaves through the ceiling
    action = hover(3, vx=1.0)
    action[2, 2] = 1.0
    out = step(env, td, action)
    assert out["episode", "crash"].squeeze(1).tolist() == [0.0, 1.0, 1.0]
    # Descending at 2 m/s from 2 m ends below the 0.3 m floor (clearance to the ground crashes first).
    td = env.reset()
    for _ in range(40):
        td = step(env, td, hover(3, vz=-1.0))
        if td["done"].all():
            break
    assert td["episode", "crash"].squeeze(1).tolist() == [1.0, 1.0, 1.0]
    assert (env.drone.pos[:, 2] < 2.0 * 0.3 + 0.3).all()


def test_timeout_truncates_without_terminating():
    env = ForestNavEnv(num_envs=2, seed=0, task={"max_steps": 3}, forest={"density": 0.0})
    td = env.reset()
    for i in range(3):
        td = step(env, td, hover(2))
        assert td["done"].any().item() is (i == 2)
    assert td["truncated"].all() and not td["terminated"].any()
    assert td["episode", "timeout"].squeeze(1).tolist() == [1.0, 1.0]
    torch.testing.assert_close(td["episode", "flight_time"], torch.full((2, 1), 0.15))


def test_episode_statistics():
    env = ForestNavEnv(num_envs=1, seed=0, preset="oracle", task={"max_steps": 10}, forest={"density": 0.0})
    td = env.reset()
    positions = [env.drone.pos.clone()]
    for _ in range(10):
        td = step(env, td, hover(1, vx=1.0))
        positions.append(env.drone.pos.clone())
    path = sum((b - a).norm() for a, b in zip(positions, positions[1:]))
    ep = td["episode"]
    torch.testing.assert_close(ep["path_length"].squeeze(), path)
    torch.testing.assert_close(ep["mean_speed"].squeeze(), path / 0.5)
    torch.testing.assert_close(ep["max_speed"].squeeze(), env.drone.vel.norm())
    torch.testing.assert_close(ep["start_goal_distance"].squeeze(), torch.tensor(20.0))
    assert ep["length"].item() == 10.0


def test_depth_timing_new_frame_every_second_step():
    env = ForestNavEnv(num_envs=1, seed=0, preset="oracle", forest={"density": 0.0})
    td = env.reset()
    stacks = [td["depth"]]
    for _ in range(4):
        td = step(env, td, hover(1, vz=1.0))  # climbing: the ground recedes in every frame
        stacks.append(td["depth"])
    assert torch.equal(stacks[1], stacks[0])  # step 1: no new frame
    assert torch.equal(stacks[2][:, :3], stacks[1][:, 1:])  # step 2: shifted in a new one
    assert not torch.equal(stacks[2][:, 3], stacks[1][:, 3])
    assert torch.equal(stacks[3], stacks[2])
    assert torch.equal(stacks[4][:, :3], stacks[3][:, 1:])
    assert not torch.equal(stacks[4][:, 3], stacks[3][:, 3])


def test_partial_reset_leaves_other_envs_untouched():
    env = ForestNavEnv(num_envs=4, seed=0, forest={"density": "simple"})
    td = env.reset()
    for _ in range(3):
        td = step(env, td, hover(4, vx=0.5))
    before = env.sim_state.clone()  # an EpisodeState tensorclass
    pos_before = env.drone.pos.clone()
    td["_reset"] = torch.tensor([[True], [False], [False], [True]])
    out = env.reset(td)
    keep, reset = [1, 2], [0, 3]
    for key in ("goal", "frames", "dist", "path", "steps"):
        torch.testing.assert_close(getattr(env.sim_state[keep], key), getattr(before[keep], key))
    torch.testing.assert_close(env.drone.pos[keep], pos_before[keep])
    torch.testing.assert_close(out["depth"][keep], td["depth"][keep])
    torch.testing.assert_close(out["state"][keep], td["state"][keep])
    torch.testing.assert_close(env.drone.pos[reset], torch.tensor([[0.0, 0.0, 2.0]] * 2))
    assert env.sim_state.steps[reset].tolist() == [0, 0]
    goal_r = env.goal[reset]
    torch.testing.assert_close(goal_r[:, :2].norm(dim=-1), torch.full((2,), 20.0))


def test_regenerate_forest_on_reset_only_for_reset_envs():
    env = ForestNavEnv(num_envs=3, seed=0, task={"regenerate_forest_on_reset": True}, forest={"density": "simple"})
    td = env.reset()
    before = env.scene.geom_pos.clone()
    td["_reset"] = torch.tensor([[False], [True], [False]])
    env.reset(td)
    after = env.scene.geom_pos
    assert torch.equal(after[[0, 2]], before[[0, 2]])
    assert not torch.equal(after[1], before[1])
    # The new forest keeps its obstacles off the new goal.
    goal = env.goal[1:2]
    assert env.scene.clearance(torch.cat([goal, goal, goal]))[1] > 1.0


def _rollout(seed, actions):
    env = ForestNavEnv(num_envs=2, seed=seed, forest={"density": "simple"})
    td = env.reset()
    outs = [td["depth"].clone(), td["state"].clone()]
    for a in actions:
        td = step(env, td, a)
        outs += [td["depth"].clone(), td["state"].clone(), td["reward"].clone()]
    return env, outs


def test_same_seed_same_forest_goals_noise_and_trajectory():
    g = torch.Generator().manual_seed(0)
    actions = [torch.rand(2, 4, generator=g) * 2 - 1 for _ in range(4)]
    env_a, a = _rollout(7, actions)
    env_b, b = _rollout(7, actions)
    env_c, c = _rollout(8, actions)
    assert torch.equal(env_a.scene.geom_pos, env_b.scene.geom_pos)
    assert all(torch.equal(x, y) for x, y in zip(a, b))
    assert not torch.equal(env_a.scene.geom_pos, env_c.scene.geom_pos)
    assert not torch.equal(a[1], c[1])  # different goal
    # set_seed reproduces the construction seed's forest.
    env_c.set_seed(7)
    assert torch.equal(env_c.scene.geom_pos, env_a.scene.geom_pos)


def test_bad_actions_rejected_or_clipped():
    env = ForestNavEnv(num_envs=2, seed=0, forest={"density": 0.0})
    td = env.reset()
    bad = hover(2)
    bad[1, 2] = float("nan")
    with pytest.raises(ValueError, match="non-finite"):
        step(env, td, bad)
    with pytest.raises(ValueError, match=r"outside \[-1, 1\].*clip_actions=True"):
        step(env, td, hover(2, vx=1.5))
    env = ForestNavEnv(num_envs=2, seed=0, clip_actions=True, forest={"density": 0.0})
    td = env.reset()
    step(env, td, hover(2, vx=1.5))
    torch.testing.assert_close(env.drone.vel[:, 0], torch.full((2,), min(3.0 * (1 - math.exp(-0.2)), 6.0 * 0.05)))  # acceleration-limited


def test_config_keys_and_presets_checked():
    with pytest.raises(ValueError, match="unknown config key 'max_step'.*accepted keys.*task.max_steps"):
        ForestNavEnv(num_envs=1, max_step=10)
    with pytest.raises(ValueError, match="unknown config key 'task.max_step'.*accepted keys.*task.max_steps"):
        ForestNavEnv(num_envs=1, task={"max_step": 10})
    with pytest.raises(ValueError, match="unknown NavConfig preset 'fast'.*oracle"):
        ForestNavEnv(num_envs=1, preset="fast")
    with pytest.raises(ValueError, match="initial_yaw"):
        TaskConfig(initial_yaw="north")
    with pytest.raises(ValueError, match=r"accel must be one of \('bins', 'bvh'\), got 'grid'"):
        ForestNavEnv(num_envs=1, camera={"accel": "grid"})
    with pytest.raises(ValueError, match="unknown forest density"):
        ForestNavEnv(num_envs=1, forest={"density": "dense"})
    with pytest.raises(ValueError, match="unknown config key 'forest.radius'.*accepted.*forest.half_extent"):
        ForestNavEnv(num_envs=1, forest={"radius": 3.0})
    with pytest.raises(ValueError, match=r"task.max_steps='many' is not accepted; expected an integer"):
        ForestNavEnv(num_envs=1, task={"max_steps": "many"})
    assert nav_config("oracle").camera.noise.variance == 0.0
    env = ForestNavEnv(num_envs=1, preset="realistic", task={"max_steps": 9}, forest={"density": 0.0})
    assert env.config.dynamics.latency_steps == 1 and env.config.dynamics.camera_tilt and env.config.task.max_steps == 9
    # A whole config, then overrides on top of it.
    base = nav_config("paper", {"camera.width": 32, "camera.height": 24})
    env = ForestNavEnv(1, base, task={"max_steps": 5}, forest={"density": "empty"})
    assert (env.config.camera.width, env.config.task.max_steps) == (32, 5)


def test_start_view_matches_a_fresh_render_after_partial_reset():
    env = ForestNavEnv(num_envs=2, seed=0, preset="oracle", forest={"density": "medium"})
    td = env.reset()
    first = td["depth"].clone()
    pos, quat = env.drone.pos.clone(), env.camera_quat.clone()
    torch.testing.assert_close(first[:, -1], env.camera.render(pos, quat) / env.config.camera.far)
    for _ in range(4):
        td = step(env, td, hover(2, vx=1.0, yaw=0.5))
    td["_reset"] = torch.tensor([[False], [True]])
    out = env.reset(td)
    assert torch.equal(out["depth"][1], first[1])  # cached clean start view, oracle: no noise
    assert not torch.equal(out["depth"][0], first[0])


WALL_MJCF = """
<mujoco>
  <worldbody>
    <geom type="plane" size="0 0 1"/>
    <geom type="box" pos="3.1 0 2" size="0.1 5 3"/>
  </worldbody>
</mujoco>
"""


def test_user_mujoco_scene_depth_axis_and_crash():
    from sacfae.envs import Scene

    scene = Scene.from_mujoco(WALL_MJCF, num_envs=2)
    env = ForestNavEnv(num_envs=2, scene=scene, preset="oracle")
    td = env.reset()
    # The optical axis is body +x: the wall face at x = 3.0 fills the image centre at 3 m depth.
    centre = td["depth"][:, -1, 59:61, 79:81] * env.config.camera.far
    torch.testing.assert_close(centre, torch.full_like(centre, 3.0), atol=1e-4, rtol=0)
    for _ in range(60):
        td = step(env, td, hover(2, vx=1.0))
        if td["done"].all():
            break
    assert td["episode", "crash"].squeeze(1).tolist() == [1.0, 1.0]
    assert (env.drone.pos[:, 0] < 3.0 - 0.3 + 0.2).all()
    with pytest.raises(ValueError, match="regenerate_forest_on_reset"):
        ForestNavEnv(num_envs=2, scene=scene, task={"regenerate_forest_on_reset": True})


@pytest.mark.gpu
def test_cuda_env_specs_and_same_forests_as_cpu():
    cpu = ForestNavEnv(num_envs=8, seed=5, forest={"density": "medium"})
    gpu = ForestNavEnv(num_envs=8, seed=5, device="cuda", validate_actions=False, forest={"density": "medium"})
    assert torch.equal(cpu.scene.geom_pos, gpu.scene.geom_pos.cpu())
    check_env_specs(gpu, seed=0)
    td = gpu.reset()
    for _ in range(6):
        td["action"] = gpu.action_spec.rand()
        _, td = gpu.step_and_maybe_reset(td)
    assert td["depth"].device.type == "cuda" and torch.isfinite(td["state"]).all()


def test_goals_on_circle_clear_of_obstacles():
    # Wild complex forests leave little room at flight height: 1.2 m, with more bearings to try.
    env = ForestNavEnv(num_envs=8, seed=2, task={"goal_min_clearance": 1.2, "goal_candidates": 64}, forest={"density": "complex"})
    env.reset()
    goal = env.goal
    torch.testing.assert_close(goal[:, :2].norm(dim=-1), torch.full((8,), 20.0))
    torch.testing.assert_close(goal[:, 2], torch.full((8,), env.config.task.altitude))
    assert (env.scene.clearance(goal.contiguous()) >= 1.2).all()


@pytest.mark.parametrize("min_clearance", [0.0, 1.2])
def test_goal_draw_picks_what_the_full_clearance_query_picks(min_clearance):
    """The goal draw queries clearance only up to ``goal_min_clearance``: its goals must be those
    of the full (10 m) query, first candidate with the clearance asked for, else the clearest."""
    task = {"goal_min_clearance": min_clearance, "goal_candidates": 6}
    env = ForestNavEnv(num_envs=16, seed=3, task=task, forest={"density": "complex"})
    env.reset()
    state = env.rng.get_state()
    _, _, goal = env._draw_episode_starts()
    env.rng.set_state(state)
    n, k, radius, alt = 16, 6, env.config.task.goal_radius, env.config.task.altitude
    bearing = torch.rand(n, k, generator=env.rng) * (2 * math.pi)
    cand = torch.stack([radius * torch.cos(bearing), radius * torch.sin(bearing), torch.full_like(bearing, alt)], -1)
    clear = torch.stack([env.scene.clearance(cand[:, j].contiguous()) for j in range(k)], 1)
    ok = clear >= min_clearance
    pick = torch.where(ok.any(1), ok.float().argmax(1), clear.argmax(1))
    assert torch.equal(goal, cand[torch.arange(n), pick])
    if min_clearance > 0:  # the case where the cap matters: some candidates were refused
        assert (~ok).any() and ok.any()


def test_camera_acceleration_does_not_change_the_episode():
    """render_accel only changes how the camera finds obstacles: same observations, same rewards."""
    envs = [ForestNavEnv(num_envs=3, seed=5, camera={"accel": a}, forest={"density": "medium"}) for a in ("bins", "bvh")]
    assert [e.camera.accel for e in envs] == ["bins", "bvh"]
    tds = [e.reset() for e in envs]
    gen = torch.Generator().manual_seed(0)
    for _ in range(6):
        action = torch.rand(3, 4, generator=gen) * 2 - 1
        tds = [step(e, td, action) for e, td in zip(envs, tds)]
        assert torch.equal(tds[0]["depth"], tds[1]["depth"]) and torch.equal(tds[0]["reward"], tds[1]["reward"])


def test_actions_of_the_wrong_shape_and_numeric_reset_masks():
    env = ForestNavEnv(3, forest={"density": 0.0}, camera={"width": 16, "height": 12})
    td = env.reset()
    for shape in ((3, 5), (3, 3)):
        td["action"] = torch.zeros(shape)
        with pytest.raises(ValueError, match=rf"action of shape \({shape[0]}, {shape[1]}\); expected \(3, 4\)"):
            env.step(td)
    td["action"] = torch.zeros(3, 4)
    env.step(td)
    for mask in (torch.tensor([[1], [0], [1]]), torch.tensor([[1.0], [0.0], [1.0]])):
        out = env.reset(td.clone().set("_reset", mask))
        assert out["depth"].shape == (3, 4, 12, 16)
    with pytest.raises(ValueError, match="values other than 0 and 1"):
        env.reset(td.clone().set("_reset", torch.tensor([[2], [0], [1]])))
    with pytest.raises(ValueError, match=r"'_reset' mask of shape \(3, 2\)"):
        env.reset(td.clone().set("_reset", torch.ones(3, 2, dtype=torch.bool)))


def test_a_step_without_action_or_with_integer_actions_is_named():
    env = ForestNavEnv(num_envs=2, seed=0, forest={"density": 0.0})
    td = env.reset()
    with pytest.raises(KeyError, match="step\\(\\) needs an 'action' entry of shape \\(2, 4\\)"):
        env.step(td.clone())
    with pytest.raises(TypeError, match="action has dtype torch.int64; expected a floating tensor"):
        step(env, td, torch.zeros(2, 4, dtype=torch.int64))


@pytest.mark.skipif(torch.cuda.is_available(), reason="checks the answer of a torch without CUDA")
def test_cuda_on_a_cpu_torch_is_a_clear_error():
    with pytest.raises(ValueError, match="device='cuda': this torch build or machine has no CUDA device.*"
                                         "use device='cpu'"):
        ForestNavEnv(num_envs=1, device="cuda", forest={"density": "medium"})
