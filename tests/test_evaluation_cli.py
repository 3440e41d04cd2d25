"""The sacfae-evaluate command line: a tiny end-to-end run and every bad-input path."""

import json

import pytest
import torch

from sacfae.cli import evaluate_main as main

TINY_ARGS = ["--env", "camera.width=32", "--env", "camera.height=24", "--env", "task.max_steps=60",
             "--env", "task.goal_radius=6.0", "--env", "forest.half_extent=10.0", "--threads", "1", "--no-progress"]


@pytest.fixture(autouse=True)
def restore_threads():
    threads = torch.get_num_threads()
    yield
    torch.set_num_threads(threads)


def _error(capsys, argv) -> str:
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    return capsys.readouterr().err


@pytest.mark.integration  # flies, plots and encodes videos (~20 s): its own CI step
def test_goal_policy_end_to_end(tmp_path, capsys):
    out = tmp_path / "eval"
    rc = main(["--policy", "goal", "--scenes", "simple,complex", "--episodes", "2", "--num-envs", "2",
               "--output", str(out), "--videos", "1", "--plots", "2", *TINY_ARGS])
    assert rc == 0
    printed = capsys.readouterr().out
    assert "GoalSeeking (ours)" in printed and "SAC_FAE (paper)" in printed
    names = sorted(p.relative_to(out).as_posix() for p in out.rglob("*") if p.is_file())
    assert names[:5] == ["episodes.csv", "metrics.json", "results.md", "trajectories_complex.png",
                         "trajectories_simple.png"]
    assert len([n for n in names if n.startswith("videos/")]) == 2
    metrics = json.loads((out / "metrics.json").read_text())
    nav = metrics["config"]["nav_config"]
    assert nav["task"]["max_steps"] == 60 and nav["forest"]["half_extent"] == 10.0
    assert list(metrics["scenes"]) == ["simple", "complex"]
    # The folder now holds an evaluation: a second one there is refused unless --overwrite.
    err = _error(capsys, ["--policy", "goal", "--scenes", "simple", "--episodes", "1", "--output", str(out),
                          *TINY_ARGS])
    assert "already holds an evaluation" in err and "--overwrite" in err

    # --compare rebuilds Table 2 from saved folders without flying.
    assert main(["--compare", str(out), str(out), "--output", str(tmp_path / "cmp")]) == 0
    captured = capsys.readouterr()
    table = (tmp_path / "cmp" / "comparison.md").read_text()
    assert table == captured.out.rstrip("\n") + "\n"
    ours = [line for line in table.splitlines() if "(ours)" in line]
    assert [line.split("|")[1].strip() for line in ours] == ["GoalSeeking (ours)", "GoalSeeking [eval] (ours)"]
    sr = metrics["scenes"]["simple"]["SR"]["value"]
    assert ours[0].split("|")[2].strip() == f"{sr:.2f}"
    assert captured.err == ""
    other = tmp_path / "other"
    other.mkdir()
    changed = {**metrics, "config": {**metrics["config"], "seed": 1,
                                     "nav_config": {**nav, "camera": {**nav["camera"], "width": 64}}}}
    (other / "metrics.json").write_text(json.dumps(changed))
    # Rows of unlike episode sets or envs: refused in one line naming the settings, unless asked.
    err = _error(capsys, ["--compare", str(out), str(other), "--output", str(tmp_path / "cmp2")])
    assert len(err.strip().splitlines()) == 1 and len(err) < 300
    assert "unlike episode sets or envs (env.camera.width, seed)" in err and "--env-from" in err
    assert not (tmp_path / "cmp2").exists()
    assert main(["--compare", str(out), str(other), "--allow-mismatch"]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "(env.camera.width, seed)" in err
    err = _error(capsys, ["--compare", str(tmp_path / "nowhere")])
    assert "no evaluation metrics at" in err


@pytest.mark.parametrize("argv, message", [
    (["--policy", "goal", "--scenes", "simple,jungle"], "unknown scene 'jungle'; accepted scenes: simple, medium, complex"),
    (["--policy", "goal", "--episodes", "0"], "--episodes must be a positive integer, got 0"),
    (["--policy", "goal", "--episodes", "-5"], "--episodes must be a positive integer, got -5"),
    (["--policy", "goal", "--num-envs", "0"], "--num-envs must be a positive integer"),
    (["--policy", "goal", "--videos", "-1"], "--videos must be >= 0"),
    (["--policy", "goal", "--env", "max_steps"], "--env 'max_steps': expected KEY=VALUE"),
    (["--policy", "goal", "--env", "warp_speed=9"], "unknown config key 'warp_speed'; accepted keys: task.altitude"),
    (["--policy", "goal", "--env", "task.max_steps=many"], "task.max_steps='many' is not accepted; expected an integer"),
    (["--policy", "goal", "--device", "bogus"], "device 'bogus' is not accepted; accepted: auto, cpu, cuda"),
    (["--policy", "goal", "--device", "cuda"], "has no CUDA device"),
    (["--policy", "planner"], "invalid choice: 'planner'"),
    (["--scenes", "simple"], "one of the arguments --checkpoint --policy --compare is required"),
])
def test_bad_arguments_exit_with_a_message(capsys, tmp_path, argv, message):
    err = _error(capsys, argv + ["--output", str(tmp_path / "out")])
    assert message in err
    assert not (tmp_path / "out").exists()


def test_output_that_is_a_file_is_refused(capsys, tmp_path):
    (tmp_path / "out").write_text("mine")
    err = _error(capsys, ["--policy", "goal", "--output", str(tmp_path / "out")])
    assert "is a file" in err and (tmp_path / "out").read_text() == "mine"


def test_missing_checkpoint(capsys, tmp_path):
    err = _error(capsys, ["--checkpoint", str(tmp_path / "nowhere"), "--output", str(tmp_path / "out")])
    assert "run folder" in err and "does not exist" in err and "nowhere" in err


def test_output_inside_the_checkpoint_is_refused(capsys, tmp_path):
    ckpt = tmp_path / "ckpt"
    ckpt.mkdir()
    (ckpt / "weights.pt").write_bytes(b"not really weights")
    before = sorted(p.name for p in ckpt.rglob("*"))
    for output in (ckpt, ckpt / "eval", ckpt / "a" / ".." / "b"):
        err = _error(capsys, ["--checkpoint", str(ckpt), "--output", str(output)])
        assert "inside the run folder" in err and "never writes there" in err
    assert sorted(p.name for p in ckpt.rglob("*")) == before


def test_unreadable_checkpoint(capsys, tmp_path):
    ckpt = tmp_path / "ckpt"
    ckpt.mkdir()
    (ckpt / "checkpoint.pt").write_text('{"not": "a sacfae checkpoint"}')
    before = sorted(p.name for p in ckpt.rglob("*"))
    err = _error(capsys, ["--checkpoint", str(ckpt), "--output", str(tmp_path / "out")])
    assert "cannot evaluate checkpoint" in err and "not a readable checkpoint" in err
    assert sorted(p.name for p in ckpt.rglob("*")) == before
    assert not (tmp_path / "out").exists()


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    """A real (untrained) checkpoint of tiny networks trained on 32x24 depth, 12-step episodes."""
    from sacfae.builders import build_agent, build_env, env_specs
    from sacfae.checkpoint import save_checkpoint
    from sacfae.config import config_to_dict, make_config

    cfg = make_config("smoke", {"env.camera.width": 32, "env.camera.height": 24, "env.task.goal_radius": 6.0,
                                "model.hidden": 32})
    specs = env_specs(build_env(cfg, "cpu", num_envs=1))
    agent = build_agent(cfg, specs)
    folder = tmp_path_factory.mktemp("run") / "checkpoint"
    save_checkpoint(folder, {"config": config_to_dict(cfg), "specs": specs.to_dict(),
                             "policy": {"encoder": agent.encoder.state_dict(),
                                        "actor": agent.actor.state_dict()}})
    return folder


def _snapshot(folder):
    return sorted((p.name, p.stat().st_size, p.stat().st_mtime_ns) for p in folder.rglob("*"))


def test_checkpoint_is_evaluated_in_its_training_env_and_left_untouched(checkpoint, capsys):
    before = _snapshot(checkpoint)
    rc = main(["--checkpoint", str(checkpoint), "--scenes", "medium", "--episodes", "2", "--videos", "1",
               "--threads", "1", "--no-progress"])
    assert rc == 0
    assert "SAC_FAE [checkpoint] (ours)" in capsys.readouterr().out
    out = checkpoint.parent / "checkpoint_eval_seed0"  # beside the checkpoint, never inside
    metrics = json.loads((out / "metrics.json").read_text())
    env = metrics["config"]["nav_config"]
    assert (env["camera"]["width"], env["camera"]["height"], env["task"]["max_steps"]) == (32, 24, 12)
    assert metrics["scenes"]["medium"]["SR"]["n"] == 2
    assert _snapshot(checkpoint) == before


def test_checkpoint_in_an_incompatible_env(checkpoint, capsys, tmp_path):
    err = _error(capsys, ["--checkpoint", str(checkpoint), "--scenes", "simple", "--episodes", "1",
                          "--env", "camera.width=64", "--output", str(tmp_path / "out"), "--no-progress"])
    assert "cannot act on this env's observations (depth (1, 4, 24, 64)" in err
    assert not (tmp_path / "out").exists()


def _a_run_folder(tmp_path, locked=False):
    """A training run's folder as sacfae-train leaves it (config, log, checkpoint, lock file)."""
    run = tmp_path / "run"
    run.mkdir()
    for name in ("config.json", "progress.csv", "checkpoint.pt"):
        (run / name).write_text("{}")
    (run / ".lock").write_text("123")
    return run


@pytest.mark.parametrize("inside", ["", "eval"])
def test_evaluation_never_writes_into_or_below_a_training_run(capsys, tmp_path, inside):
    run = _a_run_folder(tmp_path)
    before = _snapshot(run)
    err = _error(capsys, ["--policy", "goal", "--episodes", "2", "--output", str(run / inside), *TINY_ARGS])
    assert len(err.strip().splitlines()) == 1 and "a training run's folder" in err and "resumable" in err
    assert _snapshot(run) == before


def test_evaluation_refuses_a_folder_of_other_files_and_paths_under_a_file(capsys, tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    err = _error(capsys, ["--policy", "goal", "--output", str(tmp_path), *TINY_ARGS])
    assert "holds other files (notes.txt)" in err
    err = _error(capsys, ["--policy", "goal", "--output", str(tmp_path / "notes.txt" / "sub"), *TINY_ARGS])
    assert "lies under" in err and "which is a file" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


def test_a_checkpoint_that_is_neither_folder_nor_pt_is_named_as_such(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "afile.txt").write_text("mine")
    err = _error(capsys, ["--checkpoint", "afile.txt", "--output", "runs/x"])
    assert "afile.txt is neither a run folder nor a .pt checkpoint" in err and "inside" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile.txt"]


def test_env_from_a_broken_config_names_the_file(capsys, tmp_path):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text("{ not json")
    err = _error(capsys, ["--policy", "goal", "--env-from", str(run), "--output", str(tmp_path / "out")])
    assert f"{run / 'config.json'} is not valid JSON" in err


def test_ctrl_c_during_an_evaluation_is_one_line_and_exit_130(capsys, tmp_path, monkeypatch):
    import sacfae.evaluation

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(sacfae.evaluation, "evaluate", interrupted)
    assert main(["--policy", "goal", "--episodes", "2", "--output", str(tmp_path / "out"), *TINY_ARGS]) == 130
    err = capsys.readouterr().err
    assert err.strip() == "sacfae-evaluate: interrupted; no evaluation written"
    assert not (tmp_path / "out").exists()
