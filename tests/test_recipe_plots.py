"""What the pictures say: titles, axes and labels that do not collide."""

import csv
import json

import matplotlib.figure
import pytest
from recipe_loader import load_recipe


def recipe(name):
    return load_recipe(name)


@pytest.fixture
def saved(monkeypatch):
    """The figures saved during the test."""
    figures = []
    original = matplotlib.figure.Figure.savefig

    def savefig(self, *args, **kwargs):
        figures.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", savefig)
    return figures


def test_the_learning_curve_names_its_run(tmp_path, saved):
    from sacfae.config import config_to_dict, make_config
    from sacfae.run_log import plot_learning_curve

    run = tmp_path / "laptop-fae-medium-s3"
    run.mkdir()
    (run / "config.json").write_text(json.dumps(config_to_dict(make_config("laptop", {"seed": 3}))))
    with open(run / "progress.csv", "w", newline="") as f:
        csv.writer(f).writerows([("train/rounds", "train/episodes", "train/return"), (1, 4, -3.0), (2, 8, 1.0)])
    plot_learning_curve(run / "progress.csv", run / "learning_curve.png")
    title = saved[-1]._suptitle.get_text()
    assert "laptop-fae-medium-s3" in title and "preset laptop" in title and "seed 3" in title


def test_one_validation_gets_a_time_axis_from_zero(tmp_path, saved):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text(json.dumps({"seed": 0, "train": {"eval_episodes": 64}}))
    with open(run / "progress.csv", "w", newline="") as f:
        csv.writer(f).writerows([("train/episodes", "time/elapsed_s", "eval/success_rate"), (50, 56.01, 0.25)])
    assert recipe("learning_time_curve").main([str(run), "--output", str(tmp_path / "out")]) == 0
    low, high = saved[-1].axes[0].get_xlim()
    assert low == 0.0 and high >= 1.0


def test_the_difficulty_plot_labels_do_not_overlap(tmp_path):
    rows = []
    for style, shift in (("wild", 0.0), ("sparse", 0.01)):
        for preset, density, sr in (("simple", 0.05, 0.5), ("medium", 0.12, 0.22), ("complex", 0.2, 0.05),
                                    ("", 0.3, 0.0)):
            rows.append({"style": style, "preset": preset, "density_per_m2": density + shift, "blind_sr": sr + shift,
                         "blind_sr_low": sr * 0.8, "blind_sr_high": min(1, sr * 1.2 + 0.02), "blocked_share": 0.1,
                         "clear_paths": 0.5})
    fig = recipe("forest_difficulty").plot(rows, tmp_path / "difficulty.png")
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    renderer = canvas.get_renderer()
    boxes = []
    for ax in fig.axes:
        boxes += [t.get_window_extent(renderer) for t in ax.texts if t.get_text()]
        boxes += [t.get_window_extent(renderer) for t in ax.get_yticklabels() if "target" in t.get_text()]
        if ax.get_legend() is not None:
            boxes.append(ax.get_legend().get_window_extent(renderer))
    assert len(boxes) >= 6 + 3 + 2
    overlaps = [(i, j) for i in range(len(boxes)) for j in range(i) if boxes[i].overlaps(boxes[j])]
    assert not overlaps
