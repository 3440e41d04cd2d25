"""The command lines answer ``--help`` and flag mistakes before torch, Warp or TorchRL load."""

import subprocess
import sys

from sacfae import cli


def test_the_cli_names_are_the_packages_names():
    from sacfae.config import PRESETS
    from sacfae.evaluation import DEFAULT_NUM_ENVS, SCENES
    from sacfae.modules import ENCODERS

    assert cli.PRESET_NAMES == tuple(PRESETS)
    assert cli.ENCODER_NAMES == tuple(ENCODERS)
    assert cli.SCENE_NAMES == tuple(SCENES)
    assert cli.EVAL_NUM_ENVS == DEFAULT_NUM_ENVS


def test_help_loads_no_heavy_library():
    code = ("import sys, contextlib, io\n"
            "from sacfae.cli import train_main, evaluate_main\n"
            "for main in (train_main, evaluate_main):\n"
            "    with contextlib.redirect_stdout(io.StringIO()):\n"
            "        try: main(['--help'])\n"
            "        except SystemExit: pass\n"
            "print(sorted(m for m in ('torch', 'warp', 'torchrl', 'tensordict', 'mujoco') if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
