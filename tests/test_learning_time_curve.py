"""recipes/learning_time_curve.py: validation success against wall time, from run folders."""

import csv
import json
from pathlib import Path

import pytest
from recipe_loader import load_recipe


def recipe():
    return load_recipe("learning_time_curve")


def fake_run(folder: Path, seed: int, finished: bool) -> None:
    folder.mkdir(parents=True)
    (folder / "config.json").write_text(json.dumps({"seed": seed, "train": {"eval_episodes": 64}}))
    rows = [("train/episodes", "time/elapsed_s", "eval/success_rate"), (4, 10.0, ""), (50, 120.5, 0.25),
            (54, 130.0, ""), (100, 250.0, 0.5)]
    with open(folder / "progress.csv", "w", newline="") as f:
        csv.writer(f).writerows(rows)
    if finished:
        sr = lambda v: {"SR": {"value": v, "low": v - 0.1, "high": v + 0.1}}  # noqa: E731
        (folder / "summary.json").write_text(json.dumps({"counters": {"elapsed_s": 260.0},
                                                         "final": {"learned": sr(0.45), "blind": sr(0.13)}}))


def test_curve_rows_are_the_evaluations_of_every_run(tmp_path):
    fake_run(tmp_path / "a", 0, finished=True)
    fake_run(tmp_path / "b", 1, finished=False)  # a run still training is drawn without its closing markers
    assert recipe().main([str(tmp_path / "a"), str(tmp_path / "b"), "--output", str(tmp_path / "out")]) == 0
    with open(tmp_path / "out" / "learning_time_curve.csv") as f:
        rows = list(csv.DictReader(f))
    assert [(r["run"], r["episodes"], r["eval_success_rate"]) for r in rows] == [
        ("a", "50", "0.25"), ("a", "100", "0.5"), ("b", "50", "0.25"), ("b", "100", "0.5")]
    with open(tmp_path / "out" / "learning_time_curve_final.csv") as f:
        finals = list(csv.DictReader(f))  # only the finished run has a closing comparison
    assert [(r["run"], r["policy"], r["success_rate"], r["elapsed_s"]) for r in finals] == [
        ("a", "learned", "0.45", "260.0"), ("a", "blind", "0.13", "260.0")]
    assert (tmp_path / "out" / "learning_time_curve.png").stat().st_size > 10_000


def test_a_folder_that_is_no_run_is_refused(tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        recipe().main([str(tmp_path), "--output", str(tmp_path / "out")])
    assert exc.value.code == 2 and "is not a training run folder" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_an_output_under_a_file_is_one_line(tmp_path, capsys):
    fake_run(tmp_path / "a", 0, finished=False)
    (tmp_path / "afile.txt").write_text("mine")
    with pytest.raises(SystemExit) as exc:
        recipe().main([str(tmp_path / "a"), "--output", str(tmp_path / "afile.txt" / "curve")])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and len(err.strip().splitlines()) == 1 and "which is a file" in err


def test_labels_name_the_runs_in_order_in_legend_csvs_and_title(tmp_path, monkeypatch, capsys):
    fake_run(tmp_path / "a", 0, finished=True)
    fake_run(tmp_path / "b", 0, finished=True)  # the same seed in two settings: only the labels tell them apart
    for folder, preset, sr in ((tmp_path / "a", "laptop", 0.25), (tmp_path / "b", "laptop-card", 0.75)):
        cfg = json.loads((folder / "config.json").read_text())
        (folder / "config.json").write_text(json.dumps({**cfg, "preset": preset}))
        with open(folder / "progress.csv", "w", newline="") as f:
            csv.writer(f).writerows([("train/episodes", "time/elapsed_s", "eval/success_rate"), (50, 60.0, sr)])
    mod = recipe()
    seen = {}
    real = mod.plt.Axes.legend

    def spy(ax, *a, **k):
        handles, labels = ax.get_legend_handles_labels()
        seen["lines"] = {label: h for h, label in zip(handles, labels)}
        return real(ax, *a, **k)

    real_save = mod.plt.Figure.savefig

    def save_spy(fig, *a, **k):
        seen["title"] = fig.axes[0].get_title()
        return real_save(fig, *a, **k)

    monkeypatch.setattr(mod.plt.Axes, "legend", spy)
    monkeypatch.setattr(mod.plt.Figure, "savefig", save_spy)
    assert mod.main([str(tmp_path / "a"), str(tmp_path / "b"), "--labels", "short, long",
                     "--output", str(tmp_path / "out")]) == 0
    # each label on its own run's curve: run a validated at 0.25, run b at 0.75
    assert list(seen["lines"]["short: validation (64 episodes)"].get_ydata()) == [0.25]
    assert list(seen["lines"]["long: validation (64 episodes)"].get_ydata()) == [0.75]
    assert "long: kept policy, 100 held-out episodes" in seen["lines"]
    assert not any(label.startswith("seed ") for label in seen["lines"])
    assert seen["title"] == "laptop / laptop-card presets: success rate against wall time"
    with open(tmp_path / "out" / "learning_time_curve.csv") as f:
        assert [(r["label"], r["eval_success_rate"]) for r in csv.DictReader(f)] == [("short", "0.25"), ("long", "0.75")]
    with open(tmp_path / "out" / "learning_time_curve_final.csv") as f:
        assert [r["label"] for r in csv.DictReader(f)] == ["short", "short", "long", "long"]
    for bad in ("only-one", "a,", "a,b,c"):
        with pytest.raises(SystemExit) as exc:
            mod.main([str(tmp_path / "a"), str(tmp_path / "b"), "--labels", bad, "--output", str(tmp_path / "o2")])
        assert exc.value.code == 2 and "give 2 non-empty" in capsys.readouterr().err
    assert not (tmp_path / "o2").exists()
