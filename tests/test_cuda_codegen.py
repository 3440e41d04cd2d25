"""The Warp kernels compile for Hopper (sm_90) through NVRTC, even on a machine without a GPU.

The gpu-marked tests run the CUDA path; this one catches CUDA-only code generation errors
early on CPU machines whose Warp build carries NVRTC (Warp's Linux wheels do). Slow: about 25 s.
"""

import importlib

import pytest
import warp as wp

pytestmark = pytest.mark.slow

MODULES = ["sacfae.envs.render", "sacfae.envs.screen_bins", "sacfae.envs.clearance"]


@pytest.mark.parametrize("name", MODULES)
def test_module_compiles_to_sm90_ptx(name, tmp_path):
    wp.init()
    module = importlib.import_module(name)
    try:
        paths = wp.compile_aot_module(module, arch=90, use_ptx=True, module_dir=tmp_path)
    except RuntimeError as err:
        if "nvrtc" in str(err).lower() or "not supported" in str(err).lower():
            pytest.skip(f"this Warp build cannot compile CUDA here: {err}")
        raise
    ptx = [p for p in paths if str(p).endswith(".ptx")]
    assert ptx and all(p.stat().st_size > 1000 for p in ptx)
    assert ".target sm_90" in ptx[0].read_text()[:4000]
