"""Smoke test of recipes/render_demo.py: one small forest, two views, PNG + MJCF written."""

from pathlib import Path

import imageio.v3 as iio
import mujoco
import numpy as np
from recipe_loader import load_recipe


def _load_recipe():
    return load_recipe("render_demo")


def test_render_demo_writes_a_readable_png_and_a_loadable_mjcf(tmp_path):
    demo = _load_recipe()
    out = demo.main(["--density", "simple", "--seed", "2", "--num-views", "2",
                     "--output", str(tmp_path / "demo.png"), "--mjcf", str(tmp_path / "forest.xml")])
    assert out == {"png": tmp_path / "demo.png", "mjcf": tmp_path / "forest.xml"}
    image = iio.imread(out["png"])
    assert image.ndim == 3 and image.shape[0] >= 600 and image.shape[1] >= 1000
    # Non-trivial content: many distinct colours (depth colour map, map, text), not a blank canvas.
    assert out["png"].stat().st_size > 50_000
    assert len(np.unique(image[..., :3].reshape(-1, 3), axis=0)) > 500
    model = mujoco.MjModel.from_xml_path(str(out["mjcf"]))
    assert model.ngeom > 10 and (model.geom_type == mujoco.mjtGeom.mjGEOM_PLANE).sum() == 1


def test_a_folder_as_output_gets_the_default_name_inside_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "runs").mkdir()
    for given in ("runs/", "runs", "new/"):
        args = _load_recipe().parse_args(["--output", given])
        folder = given.rstrip("/")
        assert args.output == Path(folder) / "render_demo.png" and args.mjcf == Path(folder) / "render_demo.xml"


def test_bad_density_and_output_are_one_line_and_write_nothing(tmp_path, capsys):
    import pytest

    (tmp_path / "afile.txt").write_text("mine")
    for argv, message in ((["--density", "foo"], "--density foo: unknown forest density 'foo'"),
                          (["--output", str(tmp_path / "x.txt")], "accepted image files end in .png, .pdf, .svg"),
                          (["--output", str(tmp_path / "afile.txt" / "d.png")], "which is a file"),
                          (["--mjcf", str(tmp_path / "forest.txt")], "an MJCF file ends in .xml")):
        with pytest.raises(SystemExit) as info:
            _load_recipe().parse_args(argv)
        err = capsys.readouterr().err
        assert info.value.code == 2 and len(err.strip().splitlines()) == 1 and message in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile.txt"]
