"""The Table 2 grid end to end on the smoke preset (2 encoders x 2 seeds, one scene, 2 episodes):
stages with provenance, then the export (per-row files, commands.txt, comparison.md, the SR figure,
Fig. 6, claims)."""

import csv
import json

import pytest
import torch

import sacfae.table2
from sacfae.table2_export import discover, training_curves

GRID = pytest.mark.integration  # the tests on the `grid` fixture: it trains and flies a smoke grid (~45 s)


@pytest.fixture(scope="module")
def grid(tmp_path_factory):
    root = tmp_path_factory.mktemp("grid")
    out, results = root / "t2", root / "results"
    sacfae.table2.main(["--preset", "smoke", "--encoders", "cnn,fae", "--seeds", "0,1", "--scenes", "simple",
                        "--eval-episodes", "2", "--num-envs", "2", "--references", "goal,ego",
                        "--planner-cameras", "train", "--planner-latency", "100", "--output", str(out),
                        "--export", str(results)])
    return out, results


@GRID
def test_export_writes_every_result_file(grid):
    out, results = grid
    rows = ["eval_cnn_seed0", "eval_cnn_seed1", "eval_fae_seed0", "eval_fae_seed1", "eval_goal",
            "eval_ego_32x24", "eval_ego_32x24_latency100ms"]
    for row in rows:
        for name in ("metrics.json", "episodes.csv", "provenance.json"):
            assert (results / row / name).is_file(), (row, name)
    for run in ("cnn_seed0", "fae_seed1"):
        for name in ("summary.json", "progress.csv", "config.json"):
            assert (results / run / name).is_file(), (run, name)
    for name in ("commands.txt", "comparison.md", "table2_sr.png", "table2_sr.csv", "fig6_training_return.png",
                 "fig6_training_return.csv", "claims.md", "claims.json", "latency.md", "latency.json"):
        assert (results / name).is_file(), name
    commands = (results / "commands.txt").read_text()
    assert "sacfae-train --preset smoke --encoder fae" in commands and "commit: " in commands
    assert "--planner-latency 100" in commands
    record = json.loads((out / "provenance" / "cnn_seed0.json").read_text())["runs"][0]
    assert record["exit_code"] == 0 and record["argv"][0] == "sacfae-train"
    assert not (out / "cnn_seed0" / "provenance.json").exists()  # run folders hold only their run's files
    text = (results / "comparison.md").read_text()
    for label in ("SAC_FAE (paper)", "**SAC_FAE, 2 seeds (mean)** (ours)", "SAC_FAE seed 0 (ours)",
                  "SAC_FAE seed 1 (ours)", "SAC_CNN seed 1 (ours)", "EGO-style planner (32x24, latency 100 ms) (ours)",
                  "blind goal seeking (ours)", "## simple (95 % intervals)"):
        assert label in text, label
    timing = json.loads((results / "eval_ego_32x24_latency100ms" / "metrics.json").read_text())["config"]
    assert timing["planner_timing"]["latency"] == 100.0 and timing["planner_timing"]["replanning_calls"] > 0


@GRID
def test_claims_pair_the_rows_and_give_a_verdict(grid):
    _, results = grid
    items = json.loads((results / "claims.json").read_text())
    by = {(c["claim"], c["scene"]): c for c in items}
    cnn = by[("SAC_FAE vs SAC_CNN", "simple")]
    assert cnn["paper_difference"] == pytest.approx(0.26) and cnn["seeds_fae"] == 2 and cnn["episodes"] == 2
    # smoke runs succeed nowhere (12-step episodes): a zero difference cannot be resolved
    assert cnn["difference"] == 0.0 and cnn["verdict"] == "not resolved at this scale"
    assert ("SAC_FAE vs EGO-style planner (32x24, latency 100 ms)", "simple") in by
    assert "Verdict" in (results / "claims.md").read_text()


@GRID
def test_fig6_is_the_mean_of_the_seeds_with_a_band(grid):
    out, results = grid
    curves = training_curves(out, window=2)
    assert set(curves) == {"fae", "cnn"} and curves["fae"]["runs"] == [0, 1]
    c = curves["fae"]
    assert (c["min"] <= c["mean"] + 1e-9).all() and (c["mean"] <= c["max"] + 1e-9).all()
    with open(results / "fig6_training_return.csv") as f:
        rows = list(csv.DictReader(f))
    assert {r["encoder"] for r in rows} == {"fae", "cnn"} and rows[0]["seeds"] == "2"
    assert [r.name for r in discover(out)][:4] == ["eval_fae_seed0", "eval_fae_seed1", "eval_cnn_seed0",
                                                   "eval_cnn_seed1"]


def test_every_camera_size_flies_the_same_starts_and_goals():
    """The planners at 160x120 fly the learned rows' episodes: forests, starts and goals do not
    depend on the image size (only the per-pixel noise does)."""
    from sacfae.envs import ForestNavEnv

    seen = []
    for w, h in ((32, 24), (160, 120)):
        env = ForestNavEnv(3, seed=5, forest={"density": "medium"}, camera={"width": w, "height": h},
                           task={"initial_yaw": "goal"})
        env.set_seed(11)
        env.reset()
        seen.append((env.goal.clone(), env.drone.pos.clone()))
    assert torch.equal(seen[0][0], seen[1][0]) and torch.equal(seen[0][1], seen[1][1])


def _row(name, seed, successes, episodes=100):
    """A hand-made evaluation row: episode i succeeds iff i < successes[scene] (rows paired)."""
    from pathlib import Path

    import numpy as np

    from sacfae.metrics import compute_metrics
    from sacfae.table2_export import Row, _reference_label

    eps, metrics = {}, {}
    idx = np.arange(episodes, dtype=float)
    for scene, k in successes.items():
        s = (idx < k).astype(float)
        l, p = np.full(episodes, 20.0), np.full(episodes, 25.0)
        t, top = p / 2.0, np.full(episodes, 3.0)
        eps[scene] = {"episode": idx, "env_seed": idx // 10, "slot": idx % 10, "success": s, "crash": 1 - s,
                      "timeout": 0 * s, "start_goal_distance": l, "path_length": p, "flight_time": t, "max_speed": top}
        metrics[scene] = compute_metrics(s, 1 - s, 0 * s, l, p, t, top, seed=0)
    family, label = (name.split("_")[1], name) if seed is not None else _reference_label(name)
    return Row(Path(name), family, seed, label=label, metrics=metrics, episodes=eps,
               config={"nav_config": {"camera": {"width": 32, "height": 24}}})


def test_claims_and_figure_on_hand_made_rows(tmp_path):
    from sacfae.table2_export import claims, comparison_markdown, plot_sr

    three = {"simple": 85, "medium": 70, "complex": 30}
    rows = [_row(f"eval_fae_seed{s}", s, three) for s in range(3)]
    rows += [_row(f"eval_rae_seed{s}", s, {k: v - 25 for k, v in three.items()}) for s in range(3)]
    rows += [_row("eval_ego_32x24", None, three)]  # exactly FAE's outcomes
    by = {(c["other"], c["scene"]): c for c in claims(rows, resamples=2000)}
    for scene in three:
        assert by[("rae", scene)]["difference"] == pytest.approx(0.25)
        assert by[("rae", scene)]["verdict"] == "reproduced"  # the paper has FAE above RAE everywhere
        ego = by[("eval_ego_32x24", scene)]
        assert ego["difference"] == 0 and ego["verdict"] == "not resolved at this scale"
    text = comparison_markdown(rows, resamples=500)
    assert "**SAC_FAE, 3 seeds (mean)** (ours) | 0.85 | 0.15 |" in text
    assert "| **SAC_RAE, 3 seeds (mean)** (ours) | 3 x 100 | 0.60 [0.5" in text  # +-0.1: 100 episodes
    assert plot_sr(rows, tmp_path / "sr.png", resamples=500).is_file() and (tmp_path / "sr.csv").is_file()


@GRID
def test_exported_files_name_no_path_of_this_machine(grid):
    folder, results = grid
    for path in results.rglob("*"):
        if path.suffix in (".json", ".csv", ".md", ".txt"):
            assert str(folder.resolve()) not in path.read_text(), path
    assert "<grid>/" in (results / "commands.txt").read_text()


@GRID
def test_each_trainings_summary_is_exported(grid):
    folder, results = grid
    runs = [run for run in folder.glob("*_seed*") if (run / "summary.json").is_file()]
    assert runs  # the smoke grid's trainings finished
    for run in runs:
        exported = json.loads((results / run.name / "summary.json").read_text())
        assert exported["counters"] == json.loads((run / "summary.json").read_text())["counters"]


def test_a_summary_left_by_an_earlier_stop_is_not_exported(tmp_path):
    """A training stopped (summary.json written), then resumed and still under way: its log has
    gone on, so its old summary would say the run ended at the stop. Only a current one counts."""
    from sacfae.table2_export import stale_summary

    run = tmp_path / "vit_seed0"
    run.mkdir()
    (run / "summary.json").write_text(json.dumps({"counters": {"episodes": 45}, "interrupted": True}))
    (run / "progress.csv").write_text("train/episodes,train/return\n40,1.0\n45,2.0\n")
    assert not stale_summary(run)
    with open(run / "progress.csv", "a") as f:
        f.write("223,5.0\n")
    assert stale_summary(run)


def test_latency_effect_pairs_each_latency_row_with_its_row_without():
    from sacfae.table2_export import latency_effects, latency_markdown

    rows = [_row("eval_ego_32x24", None, {"simple": 90, "medium": 60}),
            _row("eval_ego_32x24_latency97ms", None, {"simple": 90, "medium": 30}),
            _row("eval_fast_32x24_latency97ms", None, {"simple": 50})]  # no row without latency: skipped
    items = latency_effects(rows, resamples=1000)
    by = {(c["row"], c["scene"]): c for c in items}
    assert set(by) == {("eval_ego_32x24_latency97ms", "simple"), ("eval_ego_32x24_latency97ms", "medium")}
    medium = by[("eval_ego_32x24_latency97ms", "medium")]
    assert medium["difference"] == pytest.approx(-0.30) and medium["verdict"] == "latency costs SR"
    assert by[("eval_ego_32x24_latency97ms", "simple")]["verdict"] == "not resolved"
    assert "| 0.30 / 0.60 |" in latency_markdown(items)


def test_commands_say_a_training_under_way_is_in_progress(tmp_path):
    """A training still running has no provenance yet (its stage writes it at the end): commands.txt
    says so instead of calling it an old stage and rebuilding a command that may not be the one run."""
    from sacfae.table2_export import commands_text

    cfg = {"preset": "laptop", "seed": 1, "model": {"encoder": "rae"}, "env": {"forest": {"density": "medium"}},
           "train": {"episodes": 800}}
    for name in ("rae_seed1", "cnn_seed0"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "config.json").write_text(json.dumps(cfg))
    (tmp_path / "cnn_seed0" / "summary.json").write_text(json.dumps({"counters": {"episodes": 800}}))
    text = commands_text(tmp_path)
    running = text.split("[rae_seed1]")[1].split("\n\n")[0]
    finished = text.split("[cnn_seed0]")[1].split("\n\n")[0]
    assert "in progress" in running and "sacfae-train" not in running
    assert "sacfae-train" in finished and "commit: not recorded" in finished
    # resumed after a stop and still going: the old summary does not make it finished
    (tmp_path / "cnn_seed0" / "progress.csv").write_text("train/episodes,train/return\n800,1.0\n804,2.0\n")
    (tmp_path / "cnn_seed0" / "summary.json").write_text(json.dumps({"counters": {"episodes": 400}}))
    resumed = commands_text(tmp_path).split("[cnn_seed0]")[1].split("\n\n")[0]
    assert "in progress" in resumed and "sacfae-train" not in resumed


@GRID
def test_an_export_restored_into_a_new_grid_exports_the_same_files(grid, tmp_path):
    """A reproduction continued on another machine: the committed export written back into a new
    grid folder gives the same commands, claims and comparison when exported again."""
    from sacfae.table2_export import export, restore

    _, results = grid
    restored, kept, unfinished = restore(results, tmp_path / "t2")
    assert "fae_seed1" in restored and "eval_ego_32x24_latency100ms" in restored and not kept and not unfinished
    again = tmp_path / "again"
    export(tmp_path / "t2", again, resamples=500)
    assert (again / "commands.txt").read_text() == (results / "commands.txt").read_text()
    for name in ("claims.json", "fae_seed1/provenance.json", "eval_cnn_seed0/provenance.json"):
        assert json.loads((again / name).read_text()) == json.loads((results / name).read_text()), name


def test_restore_writes_the_rows_back_and_keeps_what_the_grid_has(tmp_path):
    from sacfae.table2_export import restore
    from sacfae.table2_stages import Stage, StageError, run_stage, run_state

    exported, grid = tmp_path / "export", tmp_path / "grid"
    cfg = {"train": {"episodes": 800}}
    for name, episodes in (("fae_seed0", 801), ("rae_seed2", 626), ("vit_seed1", None)):
        (exported / name).mkdir(parents=True)
        (exported / name / "config.json").write_text(json.dumps(cfg))
        if episodes is not None:  # vit_seed1: under way when exported (its log so far, no summary)
            (exported / name / "summary.json").write_text(json.dumps({"counters": {"episodes": episodes}}))
        (exported / name / "provenance.json").write_text(json.dumps({"runs": [{"command": f"train <grid>/{name}"}]}))
    (exported / "eval_fae_seed0").mkdir()
    (exported / "eval_fae_seed0" / "metrics.json").write_text('{"checkpoint": "<grid>/fae_seed0/best_policy.pt"}')
    (exported / "commands.txt").write_text("# the commands\n")
    (grid / "cnn_seed0").mkdir(parents=True)
    (exported / "cnn_seed0").mkdir()
    (exported / "cnn_seed0" / "config.json").write_text(json.dumps(cfg))
    (exported / "cnn_seed0" / "summary.json").write_text(json.dumps({"counters": {"episodes": 800}}))
    restored, kept, unfinished = restore(exported, grid)
    assert restored == ["eval_fae_seed0", "fae_seed0"] and kept == ["cnn_seed0"]
    assert unfinished == ["rae_seed2", "vit_seed1"] and not (grid / "rae_seed2").exists()
    assert str(grid.resolve()) + "/fae_seed0/best_policy.pt" in (grid / "eval_fae_seed0" / "metrics.json").read_text()
    record = json.loads((grid / "provenance" / "fae_seed0.json").read_text())["runs"][0]
    assert record["command"] == f"train {grid.resolve()}/fae_seed0"
    assert not (grid / "fae_seed0" / "provenance.json").exists()
    assert run_state(grid / "fae_seed0") == "done" and run_state(grid / "fae_seed0", 1600) == "restored"
    with pytest.raises(StageError, match="cannot be resumed"):  # asked for more episodes than it ran
        run_stage(Stage("train", grid / "fae_seed0", []), "[1/1]", 1600, "cpu")
    with pytest.raises(FileNotFoundError, match="not an export"):
        restore(tmp_path / "grid", tmp_path / "other")


def test_provenance_names_the_code_a_stage_ran_not_a_commit_made_while_it_ran(tmp_path, monkeypatch):
    """Stages run in-process on the modules loaded at the start: a commit to the checkout while a
    long training runs must not be recorded as the code it ran."""
    from sacfae import table2_stages
    from sacfae.table2_stages import Stage, StageError, run_stage

    heads = iter([{"commit": "a" * 40, "dirty": False}, {"commit": "b" * 40, "dirty": False}])
    monkeypatch.setattr(table2_stages, "git_commit", lambda: next(heads))
    monkeypatch.setattr(table2_stages, "_LOADED_CODE", None)
    for name in ("eval_fae_seed0", "eval_fae_seed1"):  # each exits 2 at once (a bad flag), after its record
        with pytest.raises(StageError, match="exited with 2"):
            run_stage(Stage("eval", tmp_path / name, ["--no-such-flag"]), "[1/2]", None, "cpu")
    for name in ("eval_fae_seed0", "eval_fae_seed1"):
        record = json.loads((tmp_path / "provenance" / f"{name}.json").read_text())["runs"][0]
        assert record["commit"] == "a" * 40 and record["exit_code"] == 2
