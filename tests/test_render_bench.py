"""Smoke run of recipes/bench_render.py at a tiny size: every method runs, brute force and the BVH walk
agree with (a), the binned camera."""

import importlib.util
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "recipes" / "bench_render.py"


def load_bench():
    spec = importlib.util.spec_from_file_location("bench_render", BENCH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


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
