"""Smoke run of recipes/bench_render.py at a tiny size: every method runs, brute force and the BVH walk
agree with (a), the binned camera."""

import pytest
from recipe_loader import load_recipe


def load_bench():
    return load_recipe("bench_render")


def test_bench_smoke(tmp_path, capsys):
    bench = load_bench()
    csv_path = tmp_path / "bench.csv"
    rows = bench.main(["--num-envs", "1,2", "--densities", "simple", "--repeats", "1", "--width", "40",
                       "--height", "32", "--csv", str(csv_path), "--mujoco-sample", "1"])
    assert {r["method"] for r in rows} == {"warp-bins", "warp-bvh", "mesh", "brute", "mujoco"}
    assert all(r["rays_per_s"] > 0 for r in rows)
    assert all(r["agree_with_a"] == pytest.approx(1.0) for r in rows if r["method"] in ("brute", "warp-bvh"))
    assert csv_path.read_text().startswith("device,style,density")
    assert "Mrays/s" in capsys.readouterr().out
