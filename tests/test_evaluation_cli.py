"""The sacfae-evaluate command line: a tiny end-to-end run and every bad-input path."""

import json

import pytest
import torch

from sacfae.evaluation import main

TINY_ARGS = ["--env", "width=32", "--env", "height=24", "--env", "max_steps=60", "--env", "goal_radius=6.0",
             "--env", 'forest={"half_extent": 10.0}', "--threads", "1", "--no-progress"]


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
    assert metrics["config"]["env_config"]["max_steps"] == 60
    assert metrics["config"]["env_config"]["forest"] == {"half_extent": 10.0}
    assert list(metrics["scenes"]) == ["simple", "complex"]

    # --compare rebuilds Table 2 from saved folders without flying.
    assert main(["--compare", str(out), str(out), "--output", str(tmp_path / "cmp")]) == 0
    captured = capsys.readouterr()
    table = (tmp_path / "cmp" / "comparison.md").read_text()
    assert table == captured.out.rstrip("\n") + "\n"
    ours = [line for line in table.splitlines() if "(ours)" in line]
    assert [line.split("|")[1].strip() for line in ours] == ["GoalSeeking (ours)", "GoalSeeking [eval] (ours)"]
    sr = metrics["scenes"]["simple"]["SR"]["value"]
    assert ours[0].split("|")[2].strip() == f"{sr:.2f}"
    assert "different episode sets" not in captured.err
    other = tmp_path / "other"
    other.mkdir()
    changed = {**metrics, "config": {**metrics["config"], "seed": 1,
                                     "nav_config": {**metrics["config"]["nav_config"], "width": 64}}}
    (other / "metrics.json").write_text(json.dumps(changed))
    assert main(["--compare", str(out), str(other)]) == 0
    err = capsys.readouterr().err
    assert "different episode sets or settings" in err
    assert "seed: GoalSeeking=0, GoalSeeking [other]=1" in err and "width: GoalSeeking=32" in err
    assert "height" not in err
    err = _error(capsys, ["--compare", str(tmp_path / "nowhere")])
    assert "no evaluation metrics at" in err


@pytest.mark.parametrize("argv, message", [
    (["--policy", "goal", "--scenes", "simple,jungle"], "unknown scene 'jungle'; accepted scenes: simple, medium, complex"),
    (["--policy", "goal", "--episodes", "0"], "--episodes must be a positive integer, got 0"),
    (["--policy", "goal", "--episodes", "-5"], "--episodes must be a positive integer, got -5"),
    (["--policy", "goal", "--num-envs", "0"], "--num-envs must be a positive integer"),
    (["--policy", "goal", "--videos", "-1"], "--videos must be >= 0"),
    (["--policy", "goal", "--env", "max_steps"], "--env expects KEY=VALUE"),
    (["--policy", "planner"], "invalid choice: 'planner'"),
    (["--scenes", "simple"], "one of the arguments --checkpoint --policy --compare is required"),
])
def test_bad_arguments_exit_with_a_message(capsys, tmp_path, argv, message):
    err = _error(capsys, argv + ["--output", str(tmp_path / "out")])
    assert message in err
    assert not (tmp_path / "out").exists()


def test_unknown_env_key_is_reported(capsys, tmp_path):
    with pytest.raises(ValueError, match="unknown NavConfig key"):
        main(["--policy", "goal", "--scenes", "simple", "--episodes", "1", "--env", "warp_speed=9",
              "--output", str(tmp_path / "out"), "--no-progress"])


def test_missing_checkpoint(capsys, tmp_path):
    err = _error(capsys, ["--checkpoint", str(tmp_path / "nowhere"), "--output", str(tmp_path / "out")])
    assert "checkpoint folder" in err and "does not exist" in err and "nowhere" in err


def test_output_inside_the_checkpoint_is_refused(capsys, tmp_path):
    ckpt = tmp_path / "ckpt"
    ckpt.mkdir()
    (ckpt / "weights.pt").write_bytes(b"not really weights")
    before = sorted(p.name for p in ckpt.rglob("*"))
    for output in (ckpt, ckpt / "eval", ckpt / "a" / ".." / "b"):
        err = _error(capsys, ["--checkpoint", str(ckpt), "--output", str(output)])
        assert "inside the checkpoint folder" in err and "never writes there" in err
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
    from sacfae.checkpoint import save_checkpoint
    from sacfae.config import config_to_dict, make_config
    from sacfae.factories import env_specs, make_agent, make_env

    cfg = make_config("smoke", {"env.options": {"width": 32, "height": 24, "goal_radius": 6.0},
                                "model.hidden": 32})
    specs = env_specs(make_env(cfg, "cpu", num_envs=1))
    agent = make_agent(cfg, specs)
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
    env = metrics["config"]["env_config"]
    assert (env["width"], env["height"], env["max_steps"]) == (32, 24, 12)
    assert metrics["scenes"]["medium"]["SR"]["n"] == 2
    assert _snapshot(checkpoint) == before


def test_checkpoint_in_an_incompatible_env(checkpoint, capsys, tmp_path):
    err = _error(capsys, ["--checkpoint", str(checkpoint), "--scenes", "simple", "--episodes", "1",
                          "--env", "width=64", "--output", str(tmp_path / "out"), "--no-progress"])
    assert "cannot act on this env's observations (depth (1, 4, 24, 64)" in err
    assert not (tmp_path / "out").exists()
