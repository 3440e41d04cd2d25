"""Smoke test of recipes/render_demo.py: one small forest, two views, PNG + MJCF written."""

import importlib.util
from pathlib import Path

import imageio.v3 as iio
import mujoco
import numpy as np

RECIPE = Path(__file__).resolve().parents[1] / "recipes" / "render_demo.py"


def _load_recipe():
    spec = importlib.util.spec_from_file_location("render_demo", RECIPE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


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


def test_footprint_patches_match_the_geom_shadows():
    demo = _load_recipe()
    # A box rotated 45 degrees about z: its shadow is a square of half-diagonal sqrt(2).
    c, s = np.cos(np.pi / 4), np.sin(np.pi / 4)
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    patch = demo.footprint_patch(demo.BOX, np.array([1.0, 2.0, 0.5]), np.array([1.0, 1.0, 0.5]), rot)
    xy = patch.get_xy()
    np.testing.assert_allclose(np.abs(xy[:, 0] - 1.0).max(), np.sqrt(2), atol=1e-9)
    # A horizontal capsule along x: shadow spans half_len + radius along x, radius along y.
    lie = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])
    patch = demo.footprint_patch(demo.CAPSULE, np.zeros(3), np.array([0.3, 2.0, 0.0]), lie)
    xy = patch.get_xy()
    np.testing.assert_allclose([xy[:, 0].max(), xy[:, 1].max()], [2.3, 0.3], atol=1e-9)
    assert abs(demo.vertical_extent(demo.CAPSULE, np.array([0.3, 2.0, 0.0]), lie) - 0.3) < 1e-9
    # A yawed ellipsoid keeps its horizontal semi-axes.
    patch = demo.footprint_patch(demo.ELLIPSOID, np.zeros(3), np.array([2.0, 1.0, 0.5]), rot)
    np.testing.assert_allclose([patch.width, patch.height], [4.0, 2.0])
    assert abs(patch.angle % 180 - 45) < 1e-6  # the width (major axis) lies along the yawed local x
