"""Console scripts: ``sacfae-train`` (the recipe ``recipes/train_sac_fae.py``, same flags) and
``sacfae-evaluate`` (``sacfae.evaluation``).

Training flags map onto :class:`sacfae.config.Config`; ``--set KEY=VALUE`` reaches any other
field (dotted keys, e.g. ``--set optim.lr=1e-4``). Unknown keys or values are rejected with the
accepted ones. With no ``--preset`` the ``quick`` preset runs (it finishes in about 10 minutes on
a 2-core CPU, faster on a GPU) and says so; ``--preset paper`` is the paper's 1200 episodes.
"""

from __future__ import annotations

import argparse
import datetime
import importlib.util
import json
from pathlib import Path
from typing import Sequence

from .config import (DENSITIES, ENCODERS, PRESETS, Config, ConfigError, apply_overrides,
                     load_config, make_config)

DEFAULT_PRESET = "quick"
RESUME_MAY_CHANGE = ("episodes", "device", "tensorboard", "no_progress")


def build_train_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="sacfae-train",
                                description="Train SAC_FAE (paper Algorithm 1) in the forest env.")
    p.add_argument("--preset", choices=tuple(PRESETS), default=None,
                   help=f"config preset (default: {DEFAULT_PRESET}, which finishes in minutes)")
    p.add_argument("--encoder", choices=ENCODERS, default=None, help="image encoder")
    p.add_argument("--density", choices=DENSITIES, default=None, help="forest density")
    p.add_argument("--device", default=None, help="auto, cpu or cuda[:i]")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--num-envs", type=int, default=None, help="parallel environments")
    p.add_argument("--episodes", type=int, default=None, help="finished episodes to train for")
    p.add_argument("--output", default=None, help="run folder (default: runs/<name>-<time>)")
    p.add_argument("--resume", nargs="?", const=True, default=None, metavar="DIR",
                   help="continue the run in DIR (or in --output) from its checkpoint")
    p.add_argument("--tensorboard", action="store_true", help="also write TensorBoard logs")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="any other config field, e.g. --set optim.lr=1e-4 (repeatable)")
    return p


def _parse_set(items: Sequence[str]) -> dict:
    out = {}
    for item in items:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected KEY=VALUE, e.g. optim.lr=1e-4")
        key, value = item.split("=", 1)
        try:
            out[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            out[key.strip()] = value
    return out


def _flag_overrides(args) -> dict:
    pairs = {"model.encoder": args.encoder, "env.density": args.density, "device": args.device,
             "seed": args.seed, "env.num_envs": args.num_envs, "train.episodes": args.episodes}
    out = {k: v for k, v in pairs.items() if v is not None}
    if args.tensorboard:
        out["train.tensorboard"] = True
    if args.no_progress:
        out["train.progress"] = False
    return out


def parse_train_args(argv: Sequence[str] | None = None) -> tuple[Config, Path, bool]:
    """Flags -> (resolved config, run folder, resume?). Raises ``SystemExit`` on bad input."""
    parser = build_train_parser()
    args = parser.parse_args(argv)
    try:
        if args.resume is not None:
            folder = Path(args.output if args.resume is True else args.resume) \
                if (args.resume is not True or args.output) else None
            if folder is None:
                parser.error("--resume needs a folder: --resume DIR or --output DIR --resume")
            if not (folder / "config.json").exists():
                parser.error(f"--resume: {folder} has no config.json (not a run folder)")
            changed = [name for name in ("preset", "encoder", "density", "seed", "num_envs")
                       if getattr(args, name) is not None] + (["set"] if args.set else [])
            if changed:
                parser.error(f"--resume keeps the run's config; only --episodes, --device, "
                             f"--tensorboard, --no-progress may change (got {changed})")
            cfg = apply_overrides(load_config(folder / "config.json"), _flag_overrides(args))
            return cfg, folder, True
        preset = args.preset
        if preset is None:
            preset = DEFAULT_PRESET
            print(f"sacfae-train: no --preset given, using {preset!r} (a run that finishes in "
                  f"about 10 minutes on a CPU); use --preset paper for the paper's "
                  f"{make_config('paper').train.episodes} episodes")
        cfg = make_config(preset, {**_parse_set(args.set), **_flag_overrides(args)})
    except ConfigError as err:
        parser.error(str(err))
    if args.output:
        folder = Path(args.output)
    else:
        stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
        folder = Path("runs") / f"{cfg.preset}-{cfg.model.encoder}-{cfg.env.density}-s{cfg.seed}-{stamp}"
    if (folder / "checkpoint.pt").exists():
        parser.error(f"{folder} already holds a run; pass --resume to continue it or another "
                     "--output")
    return cfg, folder, False


def _recipe():
    path = Path(__file__).resolve().parents[1] / "recipes" / "train_sac_fae.py"
    if not path.exists():
        raise FileNotFoundError(f"sacfae-train runs {path}, which this installation lacks; "
                                "install the project from its source tree (pip install -e .)")
    spec = importlib.util.spec_from_file_location("sacfae_recipe_train", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def train_main(argv: Sequence[str] | None = None) -> int:
    """``sacfae-train``: exactly ``python recipes/train_sac_fae.py`` with the same flags."""
    _recipe().main(argv)
    return 0


def evaluate_main(argv: Sequence[str] | None = None) -> int:
    """``sacfae-evaluate``: see ``sacfae.evaluation``."""
    from .evaluation import main

    return main(argv)
