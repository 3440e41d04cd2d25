"""End-to-end evaluation on tiny settings: seeded episodes, exact counts, same forests for two
policies, deterministic acting, output files, bad input (sacfae.evaluation)."""

import csv
import dataclasses
import json

import imageio.v3 as iio
import numpy as np
import pytest
import torch
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, exploration_type

from sacfae.evaluation import EvaluationError, evaluate, wave_seed
from sacfae.policies import GoalSeekingPolicy, PolicyFactory, RandomPolicy, from_callable
from sacfae.report import write_outputs

# Small images, a 6 m goal circle in a 20 m forest and 70-step episodes: successes and failures
# both occur, and all evaluations here take a few CPU seconds on one core.
TINY = {"camera.width": 32, "camera.height": 24, "task.max_steps": 70, "task.goal_radius": 6.0,
        "forest.half_extent": 10.0}


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    # Tiny batches run far faster on one thread, above all on a shared, busy machine.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


def _goal_seeking():
    return PolicyFactory("GoalSeeking", GoalSeekingPolicy.from_env)


@pytest.fixture(scope="module")
def goal_result():
    return evaluate(_goal_seeking(), episodes=3, num_envs=2, env_overrides=TINY, record_forests=3,
                    record_videos=1, name="GoalSeeking", progress=False)


@pytest.fixture(scope="module")
def random_result():
    # Other scene order and subset: episodes depend on (seed, scene, wave), not on what else runs.
    return evaluate(PolicyFactory("Random", lambda env: RandomPolicy(env.action_spec, seed=1)), scenes="complex,medium",
                    episodes=3, num_envs=2, env_overrides=TINY, record_forests=3, progress=False)


def test_exact_episode_counts_and_identities(goal_result):
    assert goal_result.scenes == ("simple", "medium", "complex")
    for scene, episodes in goal_result.episodes.items():
        assert [e.index for e in episodes] == [0, 1, 2]
        assert [(e.wave, e.slot) for e in episodes] == [(0, 0), (0, 1), (1, 0)]
        assert [e.env_seed for e in episodes] == [wave_seed(0, scene, w) for w in (0, 0, 1)]
        for e in episodes:
            assert e.stats["success"] + e.stats["crash"] + e.stats["timeout"] == 1.0
            assert 1 <= e.stats["length"] <= TINY["task.max_steps"]
            assert e.trajectory.shape == (int(e.stats["length"]) + 1, 3)
            # The trajectory is the flown path: its length is the env's path length.
            flown = np.linalg.norm(np.diff(e.trajectory, axis=0), axis=1).sum()
            assert flown == pytest.approx(e.stats["path_length"], rel=1e-4, abs=1e-4)
            assert e.forest is not None
            assert (e.depth is not None) == (e.index == 0)
        assert episodes[0].depth.shape == (int(episodes[0].stats["length"]), 24, 32)
        assert goal_result.metrics[scene].n == 3
        sr = np.mean([e.stats["success"] for e in episodes])
        assert goal_result.metrics[scene].success_rate.value == pytest.approx(sr)
    outcomes = {e.outcome for eps in goal_result.episodes.values() for e in eps}
    assert "success" in outcomes and len(outcomes) >= 2


def test_two_policies_see_the_same_forests_and_goals(goal_result, random_result):
    differing_paths = 0
    for scene in ("medium", "complex"):
        for a, b in zip(goal_result.episodes[scene], random_result.episodes[scene], strict=True):
            assert a.env_seed == b.env_seed
            for key in ("geom_type", "geom_pos", "geom_rot", "geom_size"):
                np.testing.assert_array_equal(a.forest[key], b.forest[key])
            np.testing.assert_array_equal(a.goal, b.goal)
            np.testing.assert_array_equal(a.trajectory[0], b.trajectory[0])
            assert a.stats["start_goal_distance"] == b.stats["start_goal_distance"]
            differing_paths += not np.array_equal(a.trajectory[:5], b.trajectory[:5])
    assert differing_paths == 6  # the policies did fly differently
    # Different episodes of a scene have different forests and goals.
    eps = goal_result.episodes["medium"]
    assert not np.array_equal(eps[0].forest["geom_pos"], eps[1].forest["geom_pos"])
    assert not np.array_equal(eps[0].forest["geom_pos"], eps[2].forest["geom_pos"])
    assert not np.array_equal(eps[0].goal, eps[2].goal)


def test_a_second_run_is_identical(goal_result):
    again = evaluate(_goal_seeking(), scenes=["medium"], episodes=3, num_envs=2, env_overrides=TINY,
                     record_forests=0, progress=False)
    assert [e.row() for e in again.episodes["medium"]] == [e.row() for e in goal_result.episodes["medium"]]
    assert all(e.forest is None and e.depth is None for e in again.episodes["medium"])


def test_files_written(goal_result, tmp_path):
    out = tmp_path / "out"
    with open(write_outputs(goal_result, out, videos=0, plots=0)["csv"][0]) as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 9
    assert {"scene", "episode", "env_seed", "outcome", "success", "path_length", "max_speed"} <= set(rows[0])
    assert [r["scene"] for r in rows] == ["simple"] * 3 + ["medium"] * 3 + ["complex"] * 3
    md = (out / "results.md").read_text()
    assert "| GoalSeeking |" in md and "SAC_FAE (paper)" in md and "GoalSeeking (ours)" in md
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["scenes"]["medium"]["SR"]["n"] == 3 and metrics["config"]["num_envs"] == 2
    camera = metrics["config"]["nav_config"]["camera"]
    assert camera["width"] == 32 and camera["frame_stack"] == 4
    assert list(metrics["config"]["wall_seconds"]) == ["simple", "medium", "complex"]
    # Plots and GIFs (matplotlib is slow to start: one scene only).
    simple = dataclasses.replace(goal_result, episodes={"simple": goal_result.episodes["simple"]},
                                 metrics={"simple": goal_result.metrics["simple"]})
    with pytest.raises(FileExistsError, match="already holds an evaluation.*--overwrite"):
        write_outputs(simple, out, videos=1, plots=2)
    (out / "videos").mkdir()
    (out / "videos" / "stale_policy.gif").write_bytes(b"GIF89a")
    (out / "trajectories_complex.png").write_bytes(b"old")
    written = write_outputs(simple, out, videos=1, plots=2, replace=True)
    # Replacing removed every earlier evaluation file: nothing of the previous policy survives.
    assert not (out / "videos" / "stale_policy.gif").exists() and not (out / "trajectories_complex.png").exists()
    assert [p.name for p in written["plots"]] == ["trajectories_simple.png"]
    image = iio.imread(written["plots"][0])
    assert image.ndim == 3 and image.shape[0] > 100 and image.std() > 0
    assert len(written["videos"]) == 1
    first = goal_result.episodes["simple"][0]
    gif = iio.imread(out / "videos" / f"simple_000_{first.outcome}.gif")
    # One GIF frame per camera frame (10 Hz), each shown for as long as the policy saw it.
    distinct = 1 + np.any(first.depth[1:] != first.depth[:-1], axis=(1, 2)).sum()
    assert gif.shape[0] == distinct
    assert int(first.stats["length"]) / 2 <= distinct <= int(first.stats["length"]) / 2 + 1
    # In colour (the project's depth colour map) with a colour bar: larger than the 32x24 image.
    assert gif.ndim == 4 and gif.shape[-1] == 3 and gif.shape[1] > 100 and gif.shape[2] > 100
    assert np.abs(gif[0, ..., 0].astype(int) - gif[0, ..., 2]).mean() > 1  # not grey


class _Probe(TensorDictModuleBase):
    """Acts with zeros and records the mode it is called in."""

    in_keys, out_keys = ["state"], ["action"]

    def __init__(self, action=None):
        super().__init__()
        self.layer = torch.nn.BatchNorm1d(9)
        self.seen = []
        self.action = action

    def forward(self, td):
        self.seen.append((exploration_type(), self.training, torch.is_grad_enabled()))
        n = td.batch_size[0]
        td.set("action", torch.zeros(n, 4) if self.action is None else self.action(n))
        return td


def test_policies_act_deterministically_in_eval_mode():
    probe = _Probe()
    probe.train()
    result = evaluate(probe, scenes="simple", episodes=1, num_envs=1, env_overrides={**TINY, "task.max_steps": 5},
                      record_forests=0, progress=False)
    assert result.policy == "_Probe" and len(result.episodes["simple"]) == 1
    assert len(probe.seen) == 5
    assert set(probe.seen) == {(ExplorationType.DETERMINISTIC, False, False)}
    assert probe.training  # restored afterwards


@pytest.mark.parametrize("kwargs, match", [
    (dict(scenes="simple,forest"), "unknown scene 'forest'; accepted scenes: simple, medium, complex"),
    (dict(scenes=[]), "no scene given"),
    (dict(scenes=["simple", "simple"]), "listed twice"),
    (dict(episodes=0), "episodes must be a positive integer, got 0"),
    (dict(episodes=-3), "episodes must be a positive integer, got -3"),
    (dict(episodes=True), "episodes must be a positive integer"),
    (dict(episodes=2.5), "episodes must be a positive integer"),
    (dict(num_envs=0), "num_envs must be a positive integer"),
    (dict(record_videos=-1), "record_videos must be an integer >= 0"),
    (dict(seed=-1), "seed must be an integer >= 0"),
])
def test_bad_arguments_raise(kwargs, match):
    with pytest.raises(EvaluationError, match=match):
        evaluate(_goal_seeking(), **{"env_overrides": TINY, "progress": False, **kwargs})


@pytest.mark.parametrize("action, match", [
    (lambda n: torch.zeros(n, 3), r"action has shape \(1, 3\); the env expects \(1, 4\)"),
    (lambda n: torch.full((n, 4), float("nan")), "non-finite action"),
])
def test_bad_policy_output_raises(action, match):
    with pytest.raises(EvaluationError, match=match):
        evaluate(_Probe(action), scenes="simple", episodes=1, env_overrides=TINY, progress=False)


def test_policy_that_cannot_read_the_observation_raises():
    def no_action(td):
        return td

    with pytest.raises(EvaluationError, match="did not write 'action'"):
        evaluate(no_action, scenes="simple", episodes=1, env_overrides=TINY, progress=False)
    wrong = torch.nn.Linear(12, 4)  # trained on another state size

    def mismatched(depth, state):
        return wrong(state)

    with pytest.raises(EvaluationError, match=r"cannot act on this env's observations .*state \(1, 9\)"):
        evaluate(from_callable(mismatched), scenes="simple", episodes=1, env_overrides=TINY, progress=False)
