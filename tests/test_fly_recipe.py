"""recipes/fly.py: where it may write, and what its trajectory plot explains."""

import pytest
from recipe_loader import load_recipe


def recipe():
    return load_recipe("fly")


def _snapshot(folder):
    return sorted((p.name, p.stat().st_size, p.stat().st_mtime_ns) for p in folder.rglob("*"))


@pytest.mark.parametrize("inside", ["", "fly"])
def test_fly_never_writes_into_a_training_run(tmp_path, capsys, inside):
    run = tmp_path / "run"
    run.mkdir()
    for name in ("config.json", "progress.csv", "checkpoint.pt", ".lock"):
        (run / name).write_text("{}")
    before = _snapshot(run)
    with pytest.raises(SystemExit) as info:
        recipe().parse_args(["--policy", "goal", "--output", str(run / inside)])
    err = capsys.readouterr().err
    assert info.value.code == 2 and len(err.strip().splitlines()) == 1
    assert "a training run's folder" in err and _snapshot(run) == before


def test_fly_refuses_a_folder_of_other_files(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(SystemExit):
        recipe().parse_args(["--output", str(tmp_path)])
    assert "holds other files (notes.txt)" in capsys.readouterr().err


def test_the_trajectory_plot_has_a_legend_for_every_mark():
    labels = [h.get_label() for h in recipe().legend_handles(1.5, crashed=True)]
    for word in ("start", "end", "goal", "crossing the flight altitude", "below", "above"):
        assert any(word in label for label in labels), (word, labels)
