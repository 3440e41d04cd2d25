"""sacfae.table2 (recipes/reproduce_table2.py) on the smoke preset: train -> evaluate -> compare,
then the same command continues (finished stages kept, a longer budget resumes the runs), and bad
flags."""

import json

import pytest

import sacfae.table2
from sacfae.checkpoint import load_checkpoint


def recipe():
    return sacfae.table2


@pytest.mark.integration  # trains, evaluates, compares and resumes (~25 s): its own CI step
def test_pipeline_then_continue(tmp_path, capsys):
    out = tmp_path / "t2"
    argv = ["--preset", "smoke", "--encoders", "cnn", "--scenes", "simple", "--eval-episodes", "1",
            "--num-envs", "1", "--output", str(out), "--episodes", "2"]
    table = recipe().main(argv)
    text = table.read_text()
    assert "SAC_CNN [cnn_seed0] (ours)" in text and "GoalSeeking (ours)" in text and "SAC_FAE (paper)" in text
    assert "EGO-style planner (ours)" in text and "FAST-style planner (ours)" in text  # the map planners' rows
    assert load_checkpoint(out / "cnn_seed0")["counters"]["episodes"] >= 2
    # the controller flew the env the checkpoint is evaluated in (smoke: 32x24 images, short episodes)
    goal = json.loads((out / "eval_goal" / "metrics.json").read_text())["config"]["nav_config"]
    trained = json.loads((out / "cnn_seed0" / "config.json").read_text())["env"]
    assert goal["camera"] == trained["camera"] and goal["task"]["max_steps"] == trained["task"]["max_steps"]
    err = capsys.readouterr().err
    # only the planners' 160x120 camera differs, on purpose, and the comparison says so
    assert "rows flown in unlike settings (env.camera.height, env.camera.width)" in err
    assert (out / "eval_ego_160x120" / "metrics.json").is_file() and (out / "eval_fast_32x24" / "metrics.json").is_file()

    recipe().main(argv)  # same command: everything kept
    printed = capsys.readouterr().out
    assert "train" in printed and "finished earlier, kept" in printed and "sacfae-train --preset" not in printed

    (out / "eval_cnn_seed0" / "metrics.json").unlink()
    recipe().main([*argv[:-1], "4"])  # a larger budget: the run resumes, its evaluation is redone
    printed = capsys.readouterr().out
    assert f"sacfae-train --resume {out / 'cnn_seed0'}" in printed and "--episodes 4" in printed
    assert load_checkpoint(out / "cnn_seed0")["counters"]["episodes"] >= 4
    assert (out / "eval_cnn_seed0" / "metrics.json").exists()


def test_dry_run_prints_the_plan_and_writes_nothing(tmp_path, capsys):
    out = tmp_path / "plan"
    recipe().main(["--dry-run", "--output", str(out), "--seeds", "0,1", "--device", "cuda", "--policy", "best"])
    printed = capsys.readouterr().out
    assert not out.exists()
    assert printed.count("sacfae-train --preset paper") == 8  # 4 encoders x 2 seeds
    assert f"--checkpoint {out / 'vit_seed1' / 'best_policy.pt'}" in printed
    assert "--policy goal" in printed and "--compare" in printed


def test_set_train_episodes_without_the_episodes_flag_is_passed_on(tmp_path, capsys):
    recipe().main(["--dry-run", "--encoders", "fae", "--no-baseline", "--set", "train.episodes=7",
                   "--output", str(tmp_path / "g")])
    assert "--set train.episodes=7" in capsys.readouterr().out


@pytest.mark.parametrize("argv,message", [
    (["--encoders", "fae,resnet"], "unknown ['resnet']; accepted: fae"),
    (["--seeds", "a"], "--seeds must be a comma list of integers"),
    (["--eval-episodes", "0"], "--eval-episodes must be >= 1"),
    (["--set", "env.forest.density=0.146"], "gets env.forest.density from --train-density; use that flag"),
    (["--set", "seed=3"], "gets seed from --seeds; use that flag"),
    (["--episodes", "9", "--set", "train.episodes=8"], "gets train.episodes from --episodes; use that flag"),
])
def test_bad_flags(argv, message, capsys):
    with pytest.raises(SystemExit):
        recipe().parse_args(argv)
    assert message in capsys.readouterr().err


def test_dry_run_lists_the_reference_rows_at_both_cameras_and_with_latency(tmp_path, capsys):
    out = tmp_path / "plan"
    recipe().main(["--dry-run", "--preset", "laptop", "--encoders", "fae,rae_deep", "--output", str(out),
                   "--planner-latency", "60"])
    printed = capsys.readouterr().out
    for row in ("eval_goal", "eval_ego_32x24", "eval_ego_160x120", "eval_fast_32x24", "eval_fast_160x120",
                "eval_ego_32x24_latency60ms", "eval_fast_160x120_latency60ms"):
        assert f"--output {out / row} " in printed, row
    # the laptop preset's 5x5 rays per pixel stay with the learned rows' camera: 160x120 is one ray each
    assert "--env camera.width=160 --env camera.height=120 --env camera.supersample=1" in printed
    ego_32 = next(line for line in printed.splitlines() if f"--output {out / 'eval_ego_32x24'} " in line)
    assert "camera.supersample" not in ego_32
    assert "--planner-latency 60 " in printed and f"--env-from {out / 'fae_seed0'}" in printed
    assert "--encoder rae_deep" in printed


def test_only_reference_waits_for_the_first_runs_config(tmp_path, capsys):
    with pytest.raises(SystemExit, match="holds no config.json yet"):
        recipe().main(["--preset", "smoke", "--encoders", "cnn", "--only", "reference", "--output", str(tmp_path)])


def test_ray_stages_asking_for_a_gpu_the_cluster_lacks_fail_at_once(capsys):
    """--device cuda on a cluster without GPUs: one line, exit 2, nothing submitted (Ray would
    otherwise wait forever for a GPU node)."""
    import sys
    import types

    from sacfae.table2_ray import check_resources, run_on_ray

    submitted = []
    fake = types.SimpleNamespace(is_initialized=lambda: True, cluster_resources=lambda: {"CPU": 2.0},
                                 remote=lambda **kw: submitted.append(kw))
    args = types.SimpleNamespace(device="cuda", cpus_per_stage=1.0, retries=0, address=None, episodes=None)
    saved = sys.modules.get("ray")
    sys.modules["ray"] = fake
    try:
        with pytest.raises(SystemExit) as exc:
            run_on_ray([], args)
    finally:
        if saved is None:
            del sys.modules["ray"]
        else:
            sys.modules["ray"] = saved
    assert exc.value.code == 2 and not submitted
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "1 GPU" in err and "0 GPUs" in err
    check_resources({"CPU": 2.0, "GPU": 1.0}, 1.0, 1, "cuda")  # enough: returns
    with pytest.raises(SystemExit):
        check_resources({"CPU": 2.0}, 4.0, 0, "cpu")


def test_no_import_cycle_between_the_grid_and_its_ray_backend():
    import ast
    from pathlib import Path

    source = Path(recipe().__file__).with_name("table2_ray.py").read_text()
    imported = {n.module for n in ast.walk(ast.parse(source)) if isinstance(n, ast.ImportFrom)}
    assert "table2" not in imported and "sacfae.table2" not in imported


@pytest.mark.parametrize("code", [130, 143])
def test_a_training_stopped_by_a_signal_stops_the_grid_before_its_evaluation(tmp_path, monkeypatch, capsys, code):
    import sacfae.table2_stages as stages

    ran = []
    monkeypatch.setattr(stages, "train_main", lambda argv: ran.append("train") or code)
    monkeypatch.setattr(stages, "evaluate_main", lambda argv: ran.append("eval") or 0)
    argv = ["--preset", "smoke", "--encoders", "cnn", "--scenes", "simple", "--eval-episodes", "1",
            "--no-baseline", "--output", str(tmp_path / "t2")]
    with pytest.raises(SystemExit) as stop:
        recipe().main(argv)
    assert stop.value.code == code and ran == ["train"]  # the unfinished run is never scored
    assert "run the same command again to continue" in capsys.readouterr().err
