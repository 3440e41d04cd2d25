"""sacfae.settings_compare and recipes/compare_settings.py: the paired SR difference of two settings,
its verdict, the refusal of rows that flew other episodes, and the recipe's files and errors."""

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from recipe_loader import load_recipe
from sacfae.settings_compare import compare
from sacfae.table2_export import Method, Row

ROWS = Path(__file__).resolve().parents[1] / "results" / "table2_laptop"


def _row(seed, successes, episodes=100, shift=0):
    eps = {}
    idx = np.arange(episodes, dtype=float)
    for scene, k in successes.items():
        s = (idx < k).astype(float)
        eps[scene] = {"episode": idx, "env_seed": idx // 10 + shift, "slot": idx % 10, "success": s,
                      "crash": 1 - s, "timeout": 0 * s, "start_goal_distance": np.full(episodes, 20.0),
                      "path_length": np.full(episodes, 25.0), "flight_time": np.full(episodes, 10.0),
                      "max_speed": np.full(episodes, 3.0)}
    return Row(Path(f"eval_fae_seed{seed}"), "fae", seed, episodes=eps)


def test_a_clear_difference_is_resolved_and_a_tie_is_not():
    a = Method("a", "A", "fae", [_row(s, {"simple": 90, "medium": 60}) for s in range(3)])
    b = Method("b", "B", "fae", [_row(s, {"simple": 90, "medium": 30}) for s in range(3)])
    by = {x["scene"]: x for x in compare(a, b, resamples=1000)}
    assert by["medium"]["difference"] == pytest.approx(0.30) and by["medium"]["verdict"] == "A ahead"
    assert by["medium"]["a"]["SR"]["per_seed"] == [0.6, 0.6, 0.6]
    assert by["simple"]["difference"] == 0 and by["simple"]["verdict"] == "not resolved"
    assert [x["scene"] for x in compare(a, b, resamples=200)] == ["simple", "medium"]  # Table 2's order
    swapped = {x["scene"]: x for x in compare(b, a, resamples=1000)}
    assert swapped["medium"]["verdict"] == "B ahead"


def test_rows_evaluated_in_unlike_settings_are_refused():
    a, b = _row(0, {"medium": 60}), _row(0, {"medium": 30})
    a.config = {"seed": 0, "nav_config": {"forest": {"density": "medium"}}}
    b.config = {"seed": 0, "nav_config": {"forest": {"density": "complex"}}}
    with pytest.raises(ValueError, match=r"unlike settings \(nav_config.forest.density\)"):
        compare(Method("a", "A", "fae", [a]), Method("b", "B", "fae", [b]), resamples=200)


def test_rows_that_flew_other_episodes_are_refused():
    a = Method("a", "A", "fae", [_row(0, {"medium": 60})])
    b = Method("b", "B", "fae", [_row(0, {"medium": 30}, shift=1)])
    with pytest.raises(ValueError, match="flew different episodes in medium"):
        compare(a, b, resamples=200)


def _grid(root, rows):
    """A grid folder whose eval_fae_seed<S> are copies of committed evaluation rows."""
    for seed, source in enumerate(rows):
        shutil.copytree(ROWS / source, root / f"eval_fae_seed{seed}")
    return root


def test_recipe_writes_the_comparison(tmp_path):
    recipe = load_recipe("compare_settings")
    a = _grid(tmp_path / "a", ["eval_rae_seed0"])
    b = _grid(tmp_path / "b", ["eval_fae_seed0"])
    (b / "fae_seed0").mkdir()
    (b / "fae_seed0" / "summary.json").write_text(json.dumps({"folder": str(b / "fae_seed0"),
                                                               "counters": {"episodes": 8, "updates": 16}}))
    out = recipe.main(["--a", str(a), "--b", str(b), "--seeds", "0", "--names", "x,y", "--resamples", "500",
                       "--output", str(tmp_path / "out")])
    result = json.loads((out / "comparison.json").read_text())
    complex_ = next(x for x in result["scenes"] if x["scene"] == "complex")
    assert complex_["difference"] == pytest.approx(0.39 - 0.22)  # the committed rows' SRs
    assert (out / "a" / "eval_fae_seed0" / "episodes.csv").is_file()
    assert "<a>" in result["command"] and str(tmp_path) not in (out / "comparison.json").read_text()
    summary = json.loads((out / "b" / "fae_seed0" / "summary.json").read_text())
    assert summary["folder"] == "<grid>/fae_seed0" and result["costs"]["y"][0]["updates"] == 16
    assert "| complex |" in (out / "comparison.md").read_text()


@pytest.mark.parametrize("argv, message", [
    (["--seeds", "0,0"], "distinct"),
    (["--names", "one"], "two different comma-separated names"),
    (["--names", "x,x"], "two different comma-separated names"),
    (["--seeds", "1"], "seed 1 not evaluated"),
])
def test_recipe_refuses_bad_input(tmp_path, capsys, argv, message):
    recipe = load_recipe("compare_settings")
    a = _grid(tmp_path / "a", ["eval_rae_seed0"])
    with pytest.raises(SystemExit) as err:
        recipe.main(["--a", str(a), "--b", str(a), "--output", str(tmp_path / "out"), *argv])
    assert err.value.code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_the_run_cost_names_the_policy_flown_and_its_validation(tmp_path):
    from sacfae.settings_compare import _run_cost, flown_policy

    grid = tmp_path / "g"
    run = grid / "fae_seed0"
    run.mkdir(parents=True)
    (run / "progress.csv").write_text(
        "train/episodes,time/elapsed_s,eval/success_rate,eval/return\n"
        "50,100,0.2,1.0\n100,200,0.5,2.0\n150,300,0.5,3.0\n200,400,0.4,9.0\n")
    (run / "summary.json").write_text(json.dumps({"counters": {"episodes": 200, "updates": 900, "elapsed_s": 401}}))
    (grid / "provenance").mkdir()
    (grid / "provenance" / "eval_fae_seed0.json").write_text(json.dumps(
        {"runs": [{"argv": ["sacfae-evaluate", "--checkpoint", "x/fae_seed0/best_policy.pt"]}]}))
    assert flown_policy(grid, "eval_fae_seed0") == "best" and flown_policy(grid, "eval_fae_seed1") is None
    best = _run_cost(run, "best")
    assert best["kept"] == {"episodes": 150, "elapsed_s": 300, "validation_success_rate": 0.5}  # SR, then return
    assert best["updates"] == 900 and len(best["validation"]) == 4
    assert _run_cost(run, "last")["kept"]["episodes"] == 200
    assert "kept" not in _run_cost(run, None)
    with open(run / "progress.csv", "a") as f:  # the run went on after that summary: not read
        f.write("250,500,0.6,1.0\n")
    assert "updates" not in _run_cost(run, "best")


def test_a_revalidated_run_names_the_policy_its_revalidation_kept(tmp_path):
    """``train.revalidate_top``: the kept policy is the re-validation's choice, not the best
    periodic validation, and its SR is the one over all the episodes it flew."""
    from sacfae.settings_compare import _run_cost

    run = tmp_path / "fae_seed0"
    run.mkdir()
    (run / "progress.csv").write_text(
        "train/episodes,time/elapsed_s,eval/success_rate,eval/return\n50,100,0.7,1.0\n100,200,0.6,2.0\n")
    (run / "summary.json").write_text(json.dumps({"counters": {"episodes": 100}, "revalidation": [
        {"episodes": 100, "success_rate": 0.65, "episodes_flown": 160, "kept": True},
        {"episodes": 50, "success_rate": 0.55, "episodes_flown": 160, "kept": False}]}))
    assert _run_cost(run, "best")["kept"] == {"episodes": 100, "elapsed_s": 200, "validation_success_rate": 0.65,
                                              "revalidation_episodes": 160}
    assert _run_cost(run, "last")["kept"]["episodes"] == 100


def test_recipe_refuses_an_output_inside_an_input(tmp_path, capsys):
    recipe = load_recipe("compare_settings")
    a = _grid(tmp_path / "a", ["eval_rae_seed0"])
    with pytest.raises(SystemExit) as err:
        recipe.main(["--a", str(a), "--b", str(a), "--seeds", "0", "--output", str(a / "cmp"), "--overwrite"])
    assert err.value.code == 2 and "overlaps --a" in capsys.readouterr().err
    assert (a / "eval_fae_seed0" / "episodes.csv").is_file() and not (a / "cmp").exists()
