"""sacfae.table2 (recipes/reproduce_table2.py) on the smoke preset: train -> evaluate -> compare,
then the same command continues (finished stages kept, a longer budget resumes the runs), and bad
flags."""

import json

import pytest

import sacfae.table2
from sacfae.checkpoint import load_checkpoint


def recipe():
    return sacfae.table2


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
    assert "different episode sets" not in capsys.readouterr().err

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


@pytest.mark.parametrize("argv,message", [
    (["--encoders", "fae,resnet"], "unknown ['resnet']; accepted: fae"),
    (["--seeds", "a"], "--seeds must be a comma list of integers"),
    (["--eval-episodes", "0"], "--eval-episodes must be >= 1"),
])
def test_bad_flags(argv, message, capsys):
    with pytest.raises(SystemExit):
        recipe().parse_args(argv)
    assert message in capsys.readouterr().err
