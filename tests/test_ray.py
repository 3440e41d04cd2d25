"""Ray: distributed collection through TorchRL's RayCollector (sacfae.collect_ray) against the
local loop, and the Table 2 grid as Ray tasks (sacfae.table2_ray), on a local Ray of 2 CPUs."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

ray = pytest.importorskip("ray")
pytestmark = pytest.mark.integration  # starts Ray: its own CI step (-m integration)

from sacfae.builders import build_agent, build_env, build_policy, build_replay, env_specs  # noqa: E402
from sacfae.collect import BatchCollector  # noqa: E402
from sacfae.collect_ray import RayBatchCollector  # noqa: E402
from sacfae.config import make_config  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def local_ray():
    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    if started:
        ray.shutdown()


def _pieces(cfg, num_envs):
    env = build_env(cfg, "cpu", num_envs=num_envs)
    agent = build_agent(cfg, env_specs(env), "cpu")
    return env, build_policy(agent).eval(), build_replay(cfg, "cpu")


def _weight_sum(module):
    return sum(float(p.detach().double().sum()) for p in module.parameters())


def test_ray_collection_matches_the_local_loop_and_gets_the_learners_weights(local_ray):
    cfg = make_config("smoke", {"env.task.max_steps": 400, "collect.backend": "ray", "collect.workers": 2,
                                "collect.num_envs": 2, "collect.steps_per_batch": 4})
    # Local loop: 4 envs, 8 batched steps. Ray: 2 workers x 2 envs, 2 batches of 4 steps.
    env, policy, replay = _pieces(cfg, 4)
    local = BatchCollector(env, policy, replay, random_steps=0).collect(min_episodes=10 ** 6, max_steps=8)
    env_r, policy_r, replay_r = _pieces(cfg, 2)
    remote = RayBatchCollector(cfg, env_r, policy_r, replay_r, random_steps=0)
    try:
        got = remote.collect(min_episodes=10 ** 6, max_steps=8)
        assert (got.steps, got.transitions, len(replay_r)) == (local.steps, local.transitions, len(replay)) == (8, 32, 32)
        a, b = replay.sample(8), replay_r.sample(8)
        assert set(a.keys(True, True)) == set(b.keys(True, True))
        assert all(a.get(k).shape == b.get(k).shape for k in a.keys(True, True))
        assert set(got.reward_terms) == set(local.reward_terms)
        # The workers act with the learner's weights, and a change reaches them on sync.
        assert remote.collector.get_distant_attr("policy")
        sums = [_weight_sum(p) for p in remote.collector.get_distant_attr("policy")]
        assert sums == pytest.approx([_weight_sum(policy_r)] * 2)
        with torch.no_grad():
            for p in policy_r.parameters():
                p.add_(0.5)
        remote.sync_weights()
        sums = [_weight_sum(p) for p in remote.collector.get_distant_attr("policy")]
        assert sums == pytest.approx([_weight_sum(policy_r)] * 2)
        # The curriculum reaches every worker's env.
        remote.schedule(goal_radius=7.0)
        assert remote.collector.get_distant_attr("env.config.task.goal_radius") == [7.0, 7.0]
        # Episodes are counted: short episodes finish within a batch.
        finished = remote.collect(min_episodes=1, max_steps=400)
        assert len(finished.episodes) >= 1 and finished.steps % 4 == 0
    finally:
        remote.close()


def test_training_runs_with_ray_collection(local_ray, tmp_path):
    from sacfae.cli import train_main
    from sacfae.checkpoint import load_checkpoint

    out = tmp_path / "run"
    rc = train_main(["--preset", "smoke", "--output", str(out), "--no-progress", "--set", "collect.backend=ray",
                     "--set", "collect.workers=2", "--set", "collect.num_envs=1", "--set", "collect.steps_per_batch=4"])
    assert rc == 0
    counters = load_checkpoint(out)["counters"]
    assert counters["episodes"] >= 4 and counters["updates"] > 0 and counters["env_steps"] % 8 == 0


def test_bad_backend_is_refused():
    from sacfae.config import ConfigError

    with pytest.raises(ConfigError, match="accepted: local, ray"):
        make_config("smoke", {"collect.backend": "dask"})


def test_table2_grid_on_ray_survives_a_killed_stage(tmp_path):
    """The grid backend end to end on the smoke preset; the worker running the training is
    killed after its first checkpoint: Ray runs the stage again, which resumes the run, and
    every row ends in the comparison."""
    out = tmp_path / "t2"
    argv = [sys.executable, str(ROOT / "recipes" / "reproduce_table2.py"), "--backend", "ray", "--preset", "smoke",
            "--encoders", "cnn", "--scenes", "simple", "--eval-episodes", "1", "--num-envs", "1",
            "--episodes", "60", "--output", str(out), "--retries", "2"]
    env = {**os.environ, "RAY_ADDRESS": "", "PYTHONUNBUFFERED": "1"}
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env,
                            start_new_session=True)
    killed = False
    try:
        deadline = time.time() + 400
        while time.time() < deadline and proc.poll() is None:
            if (out / "cnn_seed0" / "checkpoint.pt").exists() and not killed:
                pids = subprocess.run(["pgrep", "-f", "ray::_stage_task"], capture_output=True, text=True).stdout.split()
                for pid in pids:
                    os.kill(int(pid), signal.SIGKILL)
                killed = bool(pids)
            time.sleep(0.2)
        output = proc.communicate(timeout=400)[0]
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert killed, output
    assert proc.returncode == 0, output
    assert f"sacfae-train --resume {out / 'cnn_seed0'}" in output  # the retried stage resumed
    text = (out / "comparison.md").read_text()
    for row in ("SAC_CNN [cnn_seed0] (ours)", "GoalSeeking (ours)", "EGO-style planner (ours)", "FAST-style planner (ours)"):
        assert row in text


def test_ray_backends_without_ray_are_refused_before_anything_is_written(tmp_path, monkeypatch, capsys):
    """A user without Ray gets one line naming the install, exit code 2, and no run folder."""
    import importlib.util

    from sacfae.cli import train_main
    from sacfae.table2 import main as table2_main

    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == "ray" else real(name, *a))
    for call, argv in ((train_main, ["--preset", "smoke", "--set", "collect.backend=ray", "--output", str(tmp_path / "run")]),
                       (table2_main, ["--backend", "ray", "--preset", "smoke", "--output", str(tmp_path / "t2")])):
        with pytest.raises(SystemExit) as exc:
            call(argv)
        assert exc.value.code == 2
        assert "needs Ray, which is not installed" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())
