"""``sacfae-evaluate``: evaluate a checkpoint or a non-learned controller from the command line.

    python recipes/evaluate.py --policy goal --episodes 50 --output eval_goal
    python recipes/evaluate.py --checkpoint runs/<run> --device cuda
    python recipes/evaluate.py --compare runs/<run>_eval_seed0 runs/eval_goal_seed0

Writes ``episodes.csv``, ``results.md`` (our Table 2 row with intervals, and the paper's Table 2
beside it), ``metrics.json``, ``trajectories_<scene>.png`` and ``videos/*.gif`` under
``--output``. Bad input (missing or incompatible checkpoint, unknown scene, non-positive counts,
an output folder inside the checkpoint folder) exits with status 2 and a message naming it;
nothing is ever written into the checkpoint folder.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, Sequence

import torch

from .evaluation import (DEFAULT_NUM_ENVS, EvaluationError, _check_count, _check_scenes, env_policy,
                         evaluate)
from .policies import GoalSeekingPolicy, RandomPolicy
from .report import read_metrics
from .tables import SCENES, format_table2

__all__ = ["build_parser", "main", "CONTROLLERS"]


def _parse_env_overrides(items: Sequence[str]) -> dict[str, Any]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise EvaluationError(f"--env expects KEY=VALUE (VALUE in JSON, e.g. depth_noise_variance=0), got {item!r}")
        try:
            out[key] = json.loads(value)
        except json.JSONDecodeError:
            out[key] = value  # a bare string such as initial_yaw=goal
    return out


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="sacfae-evaluate",
        description="Fly seeded episodes per scene with a checkpoint or a non-learned controller "
                    "and write the paper's Table 2 metrics, a per-episode CSV, plots and GIFs.")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--checkpoint", type=Path, help="checkpoint folder (sacfae.checkpoint)")
    source.add_argument("--policy", choices=sorted(CONTROLLERS), help="a non-learned controller")
    source.add_argument("--compare", type=Path, nargs="+", metavar="DIR",
                        help="fly nothing: print the paper's Table 2 with the rows of these earlier "
                             "evaluation folders (and write comparison.md under --output if given)")
    parser.add_argument("--scenes", default=",".join(SCENES), help="comma-separated: simple,medium,complex")
    parser.add_argument("--episodes", type=int, default=50, help="episodes per scene (paper: 50)")
    parser.add_argument("--seed", type=int, default=0, help="evaluation seed (same seed, same forests)")
    parser.add_argument("--output", type=Path, default=None,
                        help="output folder (default: <checkpoint>_eval_seed<S> beside it, "
                             "or runs/eval_<policy>_seed<S>); never inside the checkpoint")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--num-envs", type=int, default=None,
                        help=f"parallel envs per wave (default min({DEFAULT_NUM_ENVS}, episodes)); "
                             "keep it equal across methods")
    parser.add_argument("--videos", type=int, default=2, help="depth GIFs per scene")
    parser.add_argument("--plots", type=int, default=6, help="episodes per scene in the trajectory plot")
    parser.add_argument("--env", action="append", default=[], metavar="KEY=VALUE",
                        help="NavConfig override (repeatable), e.g. --env depth_noise_variance=0")
    parser.add_argument("--threads", type=int, default=None,
                        help="torch CPU threads (1 is fastest for small batches on a busy machine)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser


CONTROLLERS = {
    "goal": ("GoalSeeking", lambda env: GoalSeekingPolicy.from_env(env)),
    "random": ("Random", lambda env: RandomPolicy(env.action_spec)),
}


def _inside(path: Path, folder: Path) -> bool:
    path, folder = path.resolve(), folder.resolve()
    return path == folder or folder in path.parents


def main(argv: Sequence[str] | None = None) -> int:
    """``sacfae-evaluate`` / ``python recipes/evaluate.py``; returns 0, exits 2 on bad input."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.compare:
        return _compare(parser, args.compare, args.output)
    try:
        scenes = _check_scenes(args.scenes)
        _check_count(args.episodes, "--episodes")
        if args.num_envs is not None:
            _check_count(args.num_envs, "--num-envs")
        for value, flag in ((args.videos, "--videos"), (args.plots, "--plots")):
            if value < 0:
                raise EvaluationError(f"{flag} must be >= 0, got {value}")
        env_config = _parse_env_overrides(args.env)
        if args.threads is not None:
            _check_count(args.threads, "--threads")
            torch.set_num_threads(args.threads)
        if args.checkpoint is not None:
            ckpt = args.checkpoint
            if not ckpt.exists():
                raise EvaluationError(f"checkpoint {str(ckpt)!r} does not exist; pass a run's checkpoint "
                                      "folder (or its checkpoint.pt)")
            folder = ckpt if ckpt.is_dir() else ckpt.parent
            output = args.output or folder.resolve().parent / f"{folder.resolve().name}_eval_seed{args.seed}"
            if _inside(output, folder):
                raise EvaluationError(f"--output {str(output)!r} is inside the checkpoint folder "
                                      f"{str(folder)!r}; evaluation never writes there, choose another folder")
            policy, name, trained_env = _load_checkpoint(ckpt, args.device)
            env_config = {**trained_env, **env_config}  # --env overrides the training settings
        else:
            name, factory = CONTROLLERS[args.policy]
            policy = env_policy(factory)
            output = args.output or Path("runs") / f"eval_{args.policy}_seed{args.seed}"
        result = evaluate(policy, scenes=scenes, episodes=args.episodes, seed=args.seed,
                          device=args.device, num_envs=args.num_envs, env_config=env_config,
                          record_forests=args.plots, record_videos=args.videos, name=name,
                          progress=not args.no_progress)
    except EvaluationError as exc:
        parser.error(str(exc))
    written = result.write(output, videos=args.videos, plots=args.plots)
    print(result.table2())
    print(result.table())
    print(f"wrote {sum(len(v) for v in written.values())} files under {output}")
    return 0


_METHOD_NAMES = {"fae": "SAC_FAE", "rae": "SAC_RAE", "cnn": "SAC_CNN", "vit": "SAC_ViT"}


def _load_checkpoint(path: Path, device) -> tuple[Any, str, dict[str, Any]]:
    """The acting policy, its table name and the env settings it was trained with.

    The eval env takes the training run's ``env.max_steps`` and ``env.options`` (image size,
    noise, dynamics: what the policy was trained to see), but not its density or batch size.
    """
    from .checkpoint import CheckpointError, load_checkpoint, load_policy
    from .config import ConfigError, config_from_dict

    try:
        policy = load_policy(path, device=device)
        cfg = config_from_dict(load_checkpoint(path, map_location="cpu")["config"])
    except (CheckpointError, ConfigError) as exc:
        raise EvaluationError(f"cannot evaluate checkpoint {str(path)!r}: {exc}") from exc
    folder = path.resolve() if path.is_dir() else path.resolve().parent
    method = _METHOD_NAMES.get(cfg.model.encoder, f"SAC_{cfg.model.encoder}")
    return policy, f"{method} [{folder.name}]", {"max_steps": cfg.env.max_steps, **cfg.env.options}


def _compare(parser, folders: Sequence[Path], output: Path | None) -> int:
    """Table 2 with the rows of earlier evaluations (same seed and settings make them comparable)."""
    rows, settings = {}, {}
    for folder in folders:
        try:
            name, metrics, config = read_metrics(folder)
        except (FileNotFoundError, ValueError) as exc:
            parser.error(str(exc))
        name = name if name not in rows else f"{name} [{folder.name}]"
        rows[name] = metrics
        # What fixes the episode set (module docstring of sacfae.evaluation).
        settings[name] = {**{k: config.get(k) for k in ("seed", "episodes", "num_envs", "device")},
                          **(config.get("nav_config") or {})}
    text = format_table2(rows)
    print(text)
    keys = sorted({k for v in settings.values() for k in v})
    differ = [k for k in keys if len({json.dumps(v.get(k), sort_keys=True) for v in settings.values()}) > 1]
    if differ:
        detail = "; ".join(f"{k}: " + ", ".join(f"{n}={json.dumps(v.get(k))}" for n, v in settings.items())
                           for k in differ)
        print(f"warning: these evaluations flew different episode sets or settings ({detail})", file=sys.stderr)
    if output is not None:
        output.mkdir(parents=True, exist_ok=True)
        (output / "comparison.md").write_text(text)
    return 0
