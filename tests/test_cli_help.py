"""The command lines answer ``--help`` and flag mistakes before torch, Warp or TorchRL load."""

import logging
import os
import subprocess
import sys
from pathlib import Path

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


def test_ray_is_started_quiet_unless_verbose(monkeypatch):
    import logging

    for name in ("SACFAE_VERBOSE", "RAY_SCHEDULER_EVENTS", "RAY_COLOR_PREFIX"):
        monkeypatch.delenv(name, raising=False)
    cli.quiet_libraries(False)
    assert os.environ["RAY_SCHEDULER_EVENTS"] == "0" and os.environ["RAY_COLOR_PREFIX"] == "0"
    assert cli.ray_init_options("auto") == {"address": "auto", "include_dashboard": False, "log_to_driver": False,
                                            "logging_level": logging.WARNING}
    monkeypatch.setenv("SACFAE_VERBOSE", "1")
    assert cli.ray_init_options()["log_to_driver"] and cli.ray_init_options()["logging_level"] == logging.INFO
    source = (Path(cli.__file__).parent / "collect_ray.py").read_text()
    assert "ray_init_config=ray_init_options(" in source  # the collector starts Ray with them


def test_torchrl_imported_after_the_cli_starts_stays_quiet():
    code = ("import logging\n"
            "from sacfae.cli import quiet_libraries\n"
            "quiet_libraries(False)\n"
            "import torchrl\n"
            "print(logging.getLogger('torchrl').getEffectiveLevel())\n")
    env = {k: v for k, v in os.environ.items() if k not in ("RL_LOGGING_LEVEL", "SACFAE_VERBOSE")}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, env=env)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == str(logging.WARNING)
