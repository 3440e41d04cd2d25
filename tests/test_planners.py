"""The map planners (sacfae.planners): distance transform against brute force, the map against the
scene's true clearance, B-spline algebra, and flights past a single trunk that keep their distance
without ever reading the scene."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from sacfae.envs import DepthCamera, ForestNavEnv, Scene
from sacfae.envs.geometry import yaw_quat
from sacfae.planners import EGOPlanner, FastPlanner, MapConfig, OccupancyMap
from sacfae.planners.bspline import evaluate, start_points
from sacfae.planners.edt import signed_distance, squared_edt

TRUNKS = [(4.0, 0.0, 0.3), (5.0, 1.5, 0.25), (6.0, -1.2, 0.4)]  # x, y, radius: vertical, 0..8 m


def _trunk_xml(trunks, ground=False):
    geoms = "".join(f'<geom type="cylinder" pos="{x} {y} 4" size="{r} 4"/>' for x, y, r in trunks)
    plane = '<geom type="plane" size="0 0 1"/>' if ground else ""
    return f"<mujoco><worldbody>{plane}{geoms}</worldbody></mujoco>"


def test_edt_matches_brute_force():
    gen = torch.Generator().manual_seed(0)
    occupied = torch.rand(2, 14, 11, 9, generator=gen) < 0.03
    occupied[1] = False
    occupied[1, 3, 4, 5] = True  # a lone voxel: distances grow to the far corner
    spacing, cap = 0.25, 1.5
    got = signed_distance(occupied, spacing, cap)
    centres = torch.stack(torch.meshgrid(*[torch.arange(s, dtype=torch.float64) for s in occupied.shape[1:]],
                                         indexing="ij"), -1).reshape(-1, 3) * spacing
    for b in range(2):
        marked = centres[occupied[b].reshape(-1)]
        brute = torch.cdist(centres, marked).amin(1).clamp(max=cap).reshape(occupied.shape[1:])
        brute = torch.where(occupied[b], -spacing / 2, brute)
        torch.testing.assert_close(got[b].double(), brute, atol=1e-5, rtol=0)
    # Unbanded is exact everywhere (squared, in spacing units).
    full = squared_edt(occupied[1:], 1.0, band=None)[0]
    assert full[3, 4, 5] == 0 and full[13, 10, 0] == pytest.approx(10 ** 2 + 6 ** 2 + 5 ** 2)


def test_edt_rejects_bad_input():
    with pytest.raises(ValueError, match="bool tensor"):
        squared_edt(torch.zeros(4, 4, 4, dtype=torch.bool))


def test_map_of_a_wall_is_hand_computable():
    """A flat wall 4 m ahead fills every pixel with z-depth 4: the distance field 2 m before it
    is 2 m (to the wall's voxel centres, within half a voxel), for either heading; 4 m before
    it, beyond the cap, it reads the cap."""
    cam = SimpleNamespace(intrinsics=(80.0, 80.0, 80.0, 60.0, 0.05, 10.0))
    cfg = MapConfig()
    m = OccupancyMap(2, 12.0, 5.0, cam.intrinsics, (120, 160), cfg)
    depth = torch.full((2, 120, 160), 4.0)
    pos = torch.tensor([[0.0, 0.0, 2.0], [0.0, 0.0, 2.0]])
    yaw = torch.tensor([0.0, math.pi / 2])
    m.integrate(depth, pos, yaw, torch.ones(2, dtype=torch.bool))
    m.update_window(pos)
    probe = torch.tensor([[[2.0, 0.0, 2.0], [0.0, 0.0, 2.0]], [[0.0, 2.0, 2.0], [0.0, 0.0, 2.0]]])
    d = m.distance(probe)
    assert d[:, 0].tolist() == pytest.approx([2.0, 2.0], abs=cfg.voxel / 2 + 1e-3)
    assert (d[:, 1] == cfg.sdf_cap).all()  # 4 m from the wall: beyond the cap
    behind = m.distance(torch.tensor([[[-3.0, 0.0, 2.0]], [[0.0, -3.0, 2.0]]]))
    assert (behind == cfg.sdf_cap).all()  # nothing seen there


def test_map_distance_matches_the_scenes_clearance_where_it_was_seen():
    """Depth frames rendered by the Warp camera in a hand-made MuJoCo scene of three trunks: the
    map's distance field agrees with Scene.clearance (the scene's exact distance) in front of the
    trunks, to the map's resolution."""
    n = 2
    scene = Scene.from_mujoco(_trunk_xml(TRUNKS), num_envs=n)
    camera = DepthCamera(scene)
    # Env 0 looks along +x at them; env 1 stands beside them and looks along -y.
    pos = torch.tensor([[1.5, 0.0, 2.0], [5.0, 4.5, 2.0]])
    yaw = torch.tensor([0.0, -math.pi / 2])
    depth = camera.render(pos, yaw_quat(yaw))
    cfg = MapConfig()
    m = OccupancyMap(n, 12.0, 5.0, camera.intrinsics, depth.shape[1:], cfg)
    m.integrate(depth, pos, yaw, torch.ones(n, dtype=torch.bool))
    m.update_window(pos)  # 10 m windows: every trunk inside
    gen = np.random.default_rng(0)
    pts0 = gen.uniform([2.5, -1.0, 1.5], [3.6, 1.0, 2.5], (300, 3))  # between camera 0 and the trunks
    pts1 = gen.uniform([3.5, 2.0, 1.5], [6.5, 3.5, 2.5], (300, 3))  # between camera 1 and the trunks
    pts = torch.tensor(np.stack([pts0, pts1]), dtype=torch.float32)
    probe = Scene.from_mujoco(_trunk_xml(TRUNKS), num_envs=pts.shape[1])  # clearance: one point per env
    truth = torch.stack([probe.clearance(p) for p in pts])
    mapped = m.distance(pts)
    near = (truth > 0.3) & (truth < 1.5)  # inside the cap, outside the trunks
    assert near.sum() > 150
    error = (mapped - truth)[near].abs()
    # Occupied voxel centres lie within half a voxel diagonal of the surface.
    assert error.max() < cfg.voxel * math.sqrt(3) / 2, error.max()
    assert error.mean() < cfg.voxel / 2


def test_start_points_continue_the_motion():
    pos, vel, acc = torch.tensor([[1.0, 2.0, 3.0]]), torch.tensor([[0.5, -1.0, 0.2]]), torch.tensor([[0.3, 0.0, -2.0]])
    dt = 0.4
    start = start_points(pos, vel, acc, dt)
    control = torch.cat([start, start[:, -1:] + torch.zeros(1, 1, 3)], 1)  # 4 points: one segment
    t = torch.zeros(1)
    torch.testing.assert_close(evaluate(control, dt, t)[:, 0], pos)
    torch.testing.assert_close(evaluate(control, dt, t, derivative=1)[:, 0], vel)
    torch.testing.assert_close(evaluate(control, dt, t, derivative=2)[:, 0], acc)


def test_bspline_velocity_is_the_derivative_of_position():
    gen = torch.Generator().manual_seed(1)
    control = torch.randn(3, 8, 3, generator=gen)
    t = torch.linspace(0.05, 1.9, 40)
    h = 1e-5
    numeric = (evaluate(control.double(), 0.4, t.double() + h) - evaluate(control.double(), 0.4, t.double() - h)) / (2 * h)
    torch.testing.assert_close(evaluate(control.double(), 0.4, t.double(), derivative=1), numeric, atol=1e-5, rtol=0)


class _SensorOnly:
    """What a planner may know of the env: its sensor model, command map and batch; no scene."""

    def __init__(self, env):
        self.config, self.batch_size, self.device = env.config, env.batch_size, env.device
        self.camera = SimpleNamespace(intrinsics=env.camera.intrinsics)


def _fly_past_trunk(build):
    """Fly 2 envs whose trunk (radius 0.3 m) stands midway on the line home -> goal; returns
    ``(success (2,), nearest clearance (2,), env)``."""
    n = 2
    scene = Scene.from_mujoco(_trunk_xml([(0.0, 30.0, 0.3)]), num_envs=n)  # parked far away for now
    env = ForestNavEnv(n, scene=scene, seed=0, task={"goal_radius": 12.0}, camera={"noise": {"variance": 0.0}})
    env.set_seed(5)
    td = env.reset()
    mid = (env.drone.pos + env.goal) / 2
    geoms = {k: getattr(scene, k).clone() for k in ("geom_type", "geom_pos", "geom_rot", "geom_size")}
    geoms["geom_pos"][:, 0, :2] = mid[:, :2]
    scene.set_geoms(torch.arange(n), **geoms)
    policy = build(env)
    nearest = torch.full((n,), float("inf"))
    alive = torch.ones(n, dtype=torch.bool)
    success = torch.zeros(n, dtype=torch.bool)
    for _ in range(env.config.task.max_steps):
        td = env.step(policy(td))["next"]
        nearest = torch.where(alive, torch.minimum(nearest, scene.clearance(env.drone.pos)), nearest)
        done = td["done"].reshape(-1)
        success |= alive & td["episode", "success"].reshape(-1).bool()
        alive &= ~done
        if not alive.any():
            break
    return success, nearest, env


@pytest.mark.parametrize("planner", [EGOPlanner, FastPlanner])
def test_planner_flies_past_a_trunk_on_its_line_keeping_its_distance(planner):
    """The planner reaches the goal and never comes nearer the trunk than the crash distance plus
    a margin; it is built from the sensor model alone (no scene), so it can only know the trunk
    from its depth frames."""
    success, nearest, env = _fly_past_trunk(lambda env: planner(_SensorOnly(env)))
    assert success.all(), f"{planner.__name__}: success {success.tolist()}, nearest {nearest.tolist()}"
    safety = env.config.task.safety_distance
    assert (nearest > safety + 0.2).all(), nearest
    assert (nearest < 3.0).all()  # it did pass the trunk


def test_the_trunk_blocks_blind_flight():
    """The control of the test above: flying straight at the goal hits the trunk."""
    from sacfae.policies import GoalSeekingPolicy

    success, nearest, env = _fly_past_trunk(GoalSeekingPolicy.from_env)
    assert not success.any() and (nearest <= env.config.task.safety_distance + 1e-3).all(), nearest


def test_planner_checks_its_env():
    env = ForestNavEnv(1, dynamics={"camera_tilt": True})
    with pytest.raises(ValueError, match="level camera"):
        EGOPlanner(env)
    with pytest.raises(ValueError, match="search.depth"):
        from dataclasses import replace

        from sacfae.planners import PlannerConfig
        from sacfae.planners.search import SearchConfig

        FastPlanner(ForestNavEnv(1), replace(PlannerConfig(), search=SearchConfig(depth=3)))


def _actions(latency, steps=12, camera=None):
    """Actions of an EGO-style planner over ``steps`` control steps of 2 small envs (32x24, no
    noise), with the given latency."""
    from sacfae.planners import PlannerConfig

    env = ForestNavEnv(2, seed=0, forest={"density": "medium"},
                       camera={"width": 32, "height": 24, "noise": {"variance": 0.0}, **(camera or {})})
    env.set_seed(3)
    td = env.reset()
    policy = EGOPlanner(env, PlannerConfig(latency=latency))
    out = []
    for _ in range(steps):
        td = policy(td)
        out.append(td["action"].clone())
        td = env.step(td)["next"]
    return torch.stack(out), policy


def test_planner_latency_zero_is_the_waiting_planner_and_a_fixed_latency_is_deterministic():
    waiting, _ = _actions(None)
    zero, _ = _actions(0)
    assert torch.equal(waiting, zero)
    late, policy = _actions(100.0)  # 100 ms = 2 control steps
    again, _ = _actions(100.0)
    assert torch.equal(late, again)  # fixed latency: deterministic
    assert policy.fixed_steps == 2 and len(policy.measured_ms) > 0
    # no plan in the first 2 steps: the drone holds its position (zero velocity command; it may
    # turn toward the goal); then the first plan acts
    from sacfae.envs.dynamics import command_to_action

    hover = command_to_action(torch.zeros(2, 4), policy.dynamics)
    assert torch.allclose(late[:2, :, :3], hover[:, :3].expand(2, 2, 3), atol=1e-6)
    assert not torch.allclose(late[2, :, :3], hover[:, :3], atol=1e-3)
    assert not torch.equal(late, waiting)


def test_planner_latency_steps_and_parsing():
    from sacfae.planners.policy import latency_steps, parse_latency

    assert latency_steps(0.0, 0.05) == 0 and latency_steps(0.046, 0.05) == 1
    assert latency_steps(0.05, 0.05) == 1 and latency_steps(0.081, 0.05) == 2
    assert latency_steps(0.15000000001, 0.05) == 3
    assert parse_latency("measured") == "measured" and parse_latency("60") == 60.0 and parse_latency(None) is None
    for bad in ("-1", "soon", float("nan")):
        with pytest.raises(ValueError, match="planner latency"):
            parse_latency(bad)


def test_planner_latency_measured_uses_each_calls_time(monkeypatch):
    """'measured': k follows the wall time of the call (here faked: 120 ms -> 3 steps)."""
    import sacfae.planners.policy as module

    clock = iter(range(10_000))
    monkeypatch.setattr(module.time, "perf_counter", lambda: next(clock) * 0.12)
    late, policy = _actions("measured", steps=5)
    assert policy.latency == "measured" and policy.measured_ms[0] == pytest.approx(120.0)
    # the first plan is 3 steps late: the drone hovers for steps 0-2 and follows it from step 3
    from sacfae.envs.dynamics import command_to_action

    hover = command_to_action(torch.zeros(2, 4), policy.dynamics)
    assert torch.allclose(late[:3, :, :3], hover[:, :3].expand(3, 2, 3), atol=1e-6)
    assert not torch.allclose(late[3, :, :3], hover[:, :3], atol=1e-3)


def test_evaluate_planner_latency_flag_is_for_the_planners_only(tmp_path, capsys):
    from sacfae.cli import evaluate_main

    for argv in (["--policy", "goal", "--planner-latency", "50"], ["--policy", "ego", "--planner-latency", "soon"]):
        with pytest.raises(SystemExit) as exc:
            evaluate_main([*argv, "--episodes", "1", "--output", str(tmp_path / "x")])
        assert exc.value.code == 2
    err = capsys.readouterr().err
    assert "applies to --policy ego or fast only" in err and "planner latency must be" in err
