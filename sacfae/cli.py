"""The command lines: ``sacfae-train`` (= ``python recipes/train_sac_fae.py``) and
``sacfae-evaluate`` (= ``python recipes/evaluate.py``).

Training flags map onto :class:`sacfae.config.Config`; ``--set KEY=VALUE`` reaches any other
field (dotted keys, e.g. ``--set optim.lr=1e-4``); evaluation's ``--env KEY=VALUE`` reaches any
``NavConfig`` field (``--env camera.noise.variance=0``). Both go through the one config parser.
With no ``--preset`` the ``laptop`` preset runs and says so.

Every mistake is answered in one line naming the value and what is accepted, with exit status 2
and nothing written (argparse's convention, without its usage block); a run stopped by Ctrl-C or
SIGTERM exits with 130 / 143 after its checkpoint. Warp's, TorchRL's and Ray's messages are
silenced unless ``--verbose``. Only light modules load before the input is checked, so ``--help``
and mistakes take well under a second.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
from pathlib import Path
from typing import Any, Sequence

# Before torch loads OpenMP (the imports below load torch): spinning idle OpenMP threads slow CPU
# updates ~15x on a shared, oversubscribed machine (measured); passive waiting costs nothing when
# the cores are free.
os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

# Only light imports here: ``--help`` and every flag mistake are answered before torch, Warp or
# TorchRL load (seconds on a busy machine); the commands import them once the input is checked.
from .envs.config_tree import ConfigError  # noqa: E402
from .envs.forest_config import PAPER_DENSITIES  # noqa: E402

from .quiet import quiet_libraries, ray_init_options
from .run_folder import check_outside_runs, check_output_path  # standard library only: --help stays fast

__all__ = ["DEFAULT_PRESET", "Parser", "train_main", "evaluate_main", "parse_train_args", "check_device",
           "quiet_libraries", "ray_init_options"]

DEFAULT_PRESET = "laptop"
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143
METHOD_NAMES = {"fae": "SAC_FAE", "rae": "SAC_RAE", "cnn": "SAC_CNN", "vit": "SAC_ViT",
                "rae_deep": "SAC_RAE (deep variant)"}
ENCODER_NAMES = tuple(METHOD_NAMES)
"""``--encoder`` choices; equal to ``sacfae.modules.ENCODERS`` (a test checks it), named here so
that ``--help`` needs no torch."""
PRESET_NAMES = ("paper", "laptop", "laptop-card", "quick", "smoke")
"""``--preset`` choices; equal to ``sacfae.config.PRESETS`` (a test checks it), for the same reason."""
SCENE_NAMES = tuple(PAPER_DENSITIES)
EVAL_NUM_ENVS = 10
"""``sacfae.evaluation.DEFAULT_NUM_ENVS`` (a test checks it), for ``--help``."""


class Parser(argparse.ArgumentParser):
    """``argparse.ArgumentParser`` whose mistakes are one line, ``<prog>: error: <what>``, exit
    status 2 (argparse's own usage block would bury the line that matters; ``--help`` shows it)."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n")


def check_device(device: str) -> str:
    """``device`` if this machine can use it (``auto``, ``cpu``, ``cuda``, ``cuda:<i>``), else
    ``ValueError`` naming what is accepted and what this machine has."""
    import torch

    kind, _, index = device.partition(":")
    if device == "auto" or device == "cpu":
        return device
    if kind != "cuda" or (index and not index.isdigit()):
        raise ValueError(f"device {device!r} is not accepted; accepted: auto, cpu, cuda, cuda:<index>")
    if not torch.cuda.is_available():
        raise ValueError(f"device {device!r}: this torch build or machine has no CUDA device "
                         f"(torch {torch.__version__}); use cpu or auto")
    if index and int(index) >= torch.cuda.device_count():
        raise ValueError(f"device {device!r}: this machine has {torch.cuda.device_count()} CUDA device(s)")
    return device


def _parse_pairs(items: Sequence[str], flag: str) -> dict[str, Any]:
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"{flag} {item!r}: expected KEY=VALUE, e.g. {flag} "
                              + ("optim.lr=1e-4" if flag == "--set" else "camera.noise.variance=0"))
        out[key.strip()] = value  # the config parser reads the value by the field's type
    return out


# ---------------------------------------------------------------------------- training

def build_train_parser() -> argparse.ArgumentParser:
    p = Parser(prog="sacfae-train", description="Train SAC_FAE (paper Algorithm 1) in the forest env.")
    p.add_argument("--preset", choices=PRESET_NAMES, default=None,
                   help=f"config preset (default: {DEFAULT_PRESET}: learns to fly through the medium forest on a CPU)")
    p.add_argument("--encoder", choices=ENCODER_NAMES, default=None, help="image encoder")
    p.add_argument("--density", default=None, help="forest density: empty, simple, medium, complex or obstacles per m²")
    p.add_argument("--device", default=None, help="auto, cpu, cuda or cuda:<index>")
    p.add_argument("--seed", type=int, default=None)
    p.add_argument("--num-envs", type=int, default=None, help="parallel environments")
    p.add_argument("--episodes", type=int, default=None, help="finished episodes to train for")
    p.add_argument("--output", default=None, help="run folder (default: runs/<preset>-<encoder>-<density>-s<seed>-<time>)")
    p.add_argument("--resume", nargs="?", const=True, default=None, metavar="DIR",
                   help="continue the run in DIR (or in --output) from its checkpoint")
    p.add_argument("--restart", action="store_true", help="start the run in --output over, deleting its files")
    p.add_argument("--tensorboard", action="store_true", help="also write TensorBoard logs")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--verbose", action="store_true", help="show Warp's and TorchRL's messages")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="any other config field, e.g. --set optim.lr=1e-4 (repeatable)")
    return p


_FLAG_OF_KEY = {"model.encoder": "--encoder", "env.forest.density": "--density", "device": "--device",
                "seed": "--seed", "collect.num_envs": "--num-envs", "train.episodes": "--episodes",
                "train.tensorboard": "--tensorboard", "train.progress": "--no-progress"}
"""Config key of each ``sacfae-train`` flag; ``--set`` naming one of these beside its flag is refused."""


def _flag_overrides(args) -> dict:
    out = {}
    for key, flag in _FLAG_OF_KEY.items():
        value = getattr(args, flag[2:].replace("-", "_"))
        if flag in ("--tensorboard", "--no-progress"):  # switches: only when given
            if value:
                out[key] = flag == "--tensorboard"
        elif value is not None:
            out[key] = value
    return out


def parse_train_args(argv: Sequence[str] | None = None):
    """Flags -> ``(config, folder, resume, restart, verbose)``; bad input exits with status 2."""
    return _parse_train_args(argv)[1:]


def _parse_train_args(argv):
    parser = build_train_parser()
    args = parser.parse_args(argv)
    quiet_libraries(args.verbose)
    from .config import apply_overrides, make_config

    try:
        if args.resume is not None:
            if args.resume is not True and args.output and Path(args.output) != Path(args.resume):
                parser.error(f"--resume {args.resume} continues that folder; drop --output {args.output} "
                             "(a resumed run stays in its folder)")
            folder = Path(args.output if args.resume is True else args.resume) if (
                args.resume is not True or args.output) else None
            if folder is None:
                parser.error("--resume needs a folder: --resume DIR or --output DIR --resume")
            if not (folder / "config.json").is_file():
                parser.error(f"--resume: {folder} holds no run (no config.json)")
            changed = [name for name in ("preset", "encoder", "density", "seed", "num_envs")
                       if getattr(args, name) is not None] + (["set"] if args.set else [])
            if changed:
                parser.error(f"--resume keeps the run's config; only --episodes, --device, --tensorboard, "
                             f"--no-progress may change (got {', '.join('--' + c.replace('_', '-') for c in changed)})")
            cfg = apply_overrides(read_run_config(folder), _flag_overrides(args))
        else:
            preset = DEFAULT_PRESET if args.preset is None else args.preset
            sets, flags = _parse_pairs(args.set, "--set"), _flag_overrides(args)
            both = [key for key in sets if key in flags]
            if both:
                raise ConfigError(f"--set {both[0]}={sets[both[0]]} and {_FLAG_OF_KEY[both[0]]} both set "
                                  f"{both[0]}; give it once (the flag)")
            cfg = make_config(preset, {**sets, **flags})
            folder = Path(args.output) if args.output else (
                Path("runs") / f"{cfg.preset}-{cfg.model.encoder}-{cfg.env.forest.density}-s{cfg.seed}-"
                               f"{datetime.datetime.now().strftime('%Y%m%d-%H%M%S')}")
        check_output_path(folder, "--resume" if args.resume is not None else "--output")
        check_image_size(cfg)
        check_device(cfg.device)
        if cfg.collect.backend == "ray":
            check_ray_installed("collect.backend='ray'")
    except (ConfigError, ValueError, OSError) as err:
        parser.error(str(err))
    return args, cfg, folder, args.resume is not None, args.restart, args.verbose


def default_preset_banner() -> str:
    """What ``sacfae-train`` says when it runs without ``--preset`` (once the input is accepted)."""
    from .config import make_config

    return (f"sacfae-train: no --preset given, using {DEFAULT_PRESET!r} (the paper's algorithm at CPU scale in the "
            f"medium forest; see BENCHMARKS.md for its time and results); --preset paper is Table 1 "
            f"({make_config('paper').train.episodes} episodes, a GPU job)")


def read_run_config(folder: Path):
    """The config of the run in ``folder`` (its ``config.json``); ``ConfigError`` naming the file
    when it is not valid JSON or not a config (a hand edit, a cut write)."""
    from .config import load_config

    path = Path(folder) / "config.json"
    try:
        return load_config(path)
    except json.JSONDecodeError as err:
        raise ConfigError(f"{path} is not valid JSON ({err}); restore it or start over with --restart") from None
    except ConfigError as err:
        raise ConfigError(f"{path}: {err}") from None


def check_image_size(cfg) -> None:
    """``ConfigError`` naming the camera size if ``cfg.model.encoder`` cannot take its images
    (the focus stages halve H and W three times): the networks are built once on the CPU here,
    before anything is written, with the message of the encoder's own check."""
    from .modules.factories import make_decoder, make_encoder

    cam = cfg.env.camera
    shape = (cam.frame_stack, cam.height, cam.width)
    try:
        make_encoder(cfg.model.encoder, shape, cfg.model.feature_dim)
        make_decoder(cfg.model.encoder, shape, cfg.model.feature_dim)
    except ValueError as err:
        raise ConfigError(f"env.camera.width={cam.width}, env.camera.height={cam.height} do not fit "
                          f"model.encoder={cfg.model.encoder!r}: {err}") from None


def check_ray_installed(option: str) -> None:
    """``option`` (a Ray backend) needs Ray importable: say so before anything is written."""
    import importlib.util

    if importlib.util.find_spec("ray") is None:
        raise ConfigError(f"{option} needs Ray, which is not installed: pip install -e \".[ray]\" (or pip install ray)")


def train_main(argv: Sequence[str] | None = None) -> int:
    """``sacfae-train``: parse, lock the run folder, train, print the summary; returns the exit code
    (0; 130 / 143 after a SIGINT / SIGTERM, with a checkpoint; 2 on bad input)."""
    args, cfg, folder, resume, restart, _ = _parse_train_args(argv)
    from .checkpoint import CheckpointError
    from .run_folder import RunFolderError, open_run_folder

    parser = build_train_parser()
    try:
        run = open_run_folder(folder, resume=resume, restart=restart)
    except RunFolderError as err:
        parser.error(str(err))
    with run:
        try:
            if resume:
                _check_config_matches_checkpoint(folder)
        except (CheckpointError, ConfigError) as err:
            parser.error(f"--resume: {err}")
        if not resume and args.preset is None:
            print(default_preset_banner())
        print(f"training preset={cfg.preset} encoder={cfg.model.encoder} density={cfg.env.forest.density} "
              f"envs={cfg.collect.num_envs} episodes={cfg.train.episodes} -> {folder}")
        from .train import print_summary, train

        try:
            summary = train(cfg, run)
        except CheckpointError as err:
            parser.error(f"--resume: {err}")
        except KeyboardInterrupt:  # outside the training loop (building, the closing comparison)
            print(f"interrupted; --resume {folder} continues from the last checkpoint", file=sys.stderr)
            return EXIT_INTERRUPTED
    print_summary(summary)
    if summary.get("stopped_by") == "SIGTERM":
        return EXIT_TERMINATED
    return EXIT_INTERRUPTED if summary["interrupted"] or summary.get("stopped_by") else 0


RESUMABLE_KEYS = ("train.episodes", "device", "train.tensorboard", "train.progress")
"""What ``--resume`` may change; every other key of ``config.json`` must equal its checkpoint's."""


def _flat(tree: Any, prefix: str = "") -> dict[str, Any]:
    if isinstance(tree, dict):
        out = {}
        for k, v in tree.items():
            out.update(_flat(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: tree}


def _check_config_matches_checkpoint(folder: Path) -> None:
    """A hand-edited ``config.json`` (``model.hidden=128``) cannot continue the checkpoint's
    networks: ``ConfigError`` naming the keys that differ."""
    from .checkpoint import load_checkpoint
    from .config import config_from_dict, config_to_dict

    # Read through the Config tree, as config.json is: a key newer than the checkpoint is its default.
    saved = _flat(config_to_dict(config_from_dict(load_checkpoint(folder)["config"])))
    now = _flat(config_to_dict(read_run_config(folder)))
    differ = [k for k in sorted(set(saved) | set(now))
              if k not in RESUMABLE_KEYS and saved.get(k) != now.get(k)]
    if differ:
        shown = ", ".join(f"{k}={now.get(k)!r} (checkpoint: {saved.get(k)!r})" for k in differ[:3])
        raise ConfigError(f"{folder / 'config.json'} differs from its checkpoint: {shown}"
                          f"{', ...' if len(differ) > 3 else ''}; undo the edit, or --restart to train anew")


# ---------------------------------------------------------------------------- evaluation

def build_evaluate_parser() -> argparse.ArgumentParser:
    parser = Parser(
        prog="sacfae-evaluate",
        description="Fly seeded episodes per scene with a checkpoint or a non-learned controller and write the "
                    "paper's Table 2 metrics, a per-episode CSV, plots and GIFs.")
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--checkpoint", type=Path, help="a run folder (its kept policy) or a checkpoint .pt file")
    source.add_argument("--policy", choices=sorted(CONTROLLERS), help="a non-learned controller")
    source.add_argument("--compare", type=Path, nargs="+", metavar="DIR",
                        help="fly nothing: print the paper's Table 2 with the rows of these earlier evaluation "
                             "folders (and write comparison.md under --output if given)")
    parser.add_argument("--scenes", default=",".join(SCENE_NAMES), help="comma-separated: simple,medium,complex")
    parser.add_argument("--episodes", type=int, default=50, help="episodes per scene (paper: 50)")
    parser.add_argument("--seed", type=int, default=0, help="evaluation seed (same seed, same forests)")
    parser.add_argument("--output", type=Path, default=None,
                        help="output folder (default: <checkpoint>_eval_seed<S> beside it, or runs/eval_<policy>_seed<S>)")
    parser.add_argument("--overwrite", action="store_true", help="replace the evaluation files already in --output")
    parser.add_argument("--allow-mismatch", nargs="?", const="*", default=None, metavar="KEYS",
                        help="--compare rows flown with unlike seeds, episode counts or envs (refused otherwise); "
                             "with a comma list of dotted keys (env.camera.width,...), only those may differ")
    parser.add_argument("--device", default="cpu", help="cpu, cuda or cuda:<index>")
    parser.add_argument("--num-envs", type=int, default=None,
                        help=f"parallel envs per wave (default min({EVAL_NUM_ENVS}, episodes)); keep it equal "
                             "across methods")
    parser.add_argument("--videos", type=int, default=2, help="depth GIFs per scene")
    parser.add_argument("--plots", type=int, default=6, help="episodes per scene in the trajectory plot")
    parser.add_argument("--env", action="append", default=[], metavar="KEY=VALUE",
                        help="NavConfig override (repeatable), e.g. --env camera.noise.variance=0")
    parser.add_argument("--env-from", type=Path, default=None, metavar="RUN",
                        help="fly in the env a training run used (its config.json), e.g. a controller beside "
                             "that run's policy; --checkpoint does this by itself")
    parser.add_argument("--planner-latency", default=None, metavar="measured|MS",
                        help="--policy ego|fast: a plan acts only once computed, MS milliseconds (or each call's "
                             "measured time) after its observation (sacfae.planners.policy); default: the "
                             "simulation waits for the planner")
    parser.add_argument("--threads", type=int, default=None,
                        help="torch CPU threads (1 is fastest for small batches on a busy machine)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.add_argument("--verbose", action="store_true", help="show Warp's and TorchRL's messages")
    return parser


def _controllers(planner_latency=None):
    from functools import partial

    from .planners import EGOPlanner, FastPlanner, PlannerConfig
    from .planners.policy import parse_latency
    from .policies import GoalSeekingPolicy, PolicyFactory, RandomPolicy

    latency = parse_latency(planner_latency)
    config = PlannerConfig(latency=latency)
    tag = "" if latency is None else f", latency {'measured' if latency == 'measured' else f'{latency:g} ms'}"
    built = _BUILT_PLANNERS
    built.clear()

    def planner(cls, env):
        built.append(cls(env, config=config))
        return built[-1]

    return {"goal": PolicyFactory("GoalSeeking", GoalSeekingPolicy.from_env),
            "random": PolicyFactory("Random", lambda env: RandomPolicy(env.action_spec)),
            "ego": PolicyFactory(EGOPlanner.method + tag, partial(planner, EGOPlanner)),
            "fast": PolicyFactory(FastPlanner.method + tag, partial(planner, FastPlanner))}


_BUILT_PLANNERS: list = []
"""The planners the last ``_controllers()`` built (one per scene): their measured replanning times
go into the evaluation's metrics.json (``config.planner_timing``)."""


CONTROLLERS = ("goal", "random", "ego", "fast")
"""``--policy`` choices: blind goal seeking, random actions, and the map planners (``sacfae.planners``)."""


def _load_checkpoint(path: Path, device):
    """The acting policy, its table name and the env config it was trained with."""
    from .checkpoint import CheckpointError, load_policy
    from .evaluation import EvaluationError

    try:
        policy = load_policy(path, device=device)
    except (CheckpointError, ConfigError) as exc:
        raise EvaluationError(f"cannot evaluate checkpoint {str(path)!r}: {exc}") from exc
    folder = path.resolve() if path.is_dir() else path.resolve().parent
    cfg = policy.config
    method = METHOD_NAMES.get(cfg.model.encoder, f"SAC_{cfg.model.encoder}")
    return policy, f"{method} [{folder.name}]", cfg.env


def evaluate_main(argv: Sequence[str] | None = None) -> int:
    """``sacfae-evaluate`` / ``python recipes/evaluate.py``; returns 0, exits 2 on bad input."""
    parser = build_evaluate_parser()
    args = parser.parse_args(argv)
    quiet_libraries(args.verbose)
    if args.compare:
        return _compare(parser, args.compare, args.output, args.allow_mismatch)
    import torch

    from .envs.config_tree import override
    from .envs.nav_config import NavConfig
    from .evaluation import EvaluationError, check_count, check_scenes, evaluate
    from .report import OUTPUT_FILES, existing_outputs, write_outputs
    from .run_folder import check_output_folder

    try:
        scenes = check_scenes(args.scenes)
        check_count(args.episodes, "--episodes")
        if args.num_envs is not None:
            check_count(args.num_envs, "--num-envs")
        for value, flag in ((args.videos, "--videos"), (args.plots, "--plots")):
            if value < 0:
                raise EvaluationError(f"{flag} must be >= 0, got {value}")
        if args.device == "auto":
            raise EvaluationError("--device must name a device (cpu, cuda, cuda:<index>): evaluations compare "
                                  "only on the same device")
        check_device(args.device)
        env_overrides = _parse_pairs(args.env, "--env")
        if args.threads is not None:
            check_count(args.threads, "--threads")
        if args.checkpoint is not None:
            ckpt = args.checkpoint
            if not ckpt.exists():
                raise EvaluationError(f"checkpoint {str(ckpt)!r} does not exist; pass a run folder or a .pt file "
                                      "written by sacfae-train")
            if ckpt.is_file() and ckpt.suffix != ".pt":
                raise EvaluationError(f"--checkpoint {ckpt} is neither a run folder nor a .pt checkpoint; pass "
                                      "what sacfae-train wrote (runs/<run> or runs/<run>/best_policy.pt)")
            folder = ckpt if ckpt.is_dir() else ckpt.parent
            output = args.output or folder.resolve().parent / f"{folder.resolve().name}_eval_seed{args.seed}"
            resolved, run = output.resolve(), folder.resolve()
            if resolved == run or run in resolved.parents:
                raise EvaluationError(f"--output {str(output)!r} is inside the run folder {str(folder)!r}; "
                                      "evaluation never writes there, choose another folder")
        else:
            output = args.output or Path("runs") / f"eval_{args.policy}_seed{args.seed}"
        check_output_folder(output, OUTPUT_FILES)
        old = existing_outputs(output)
        if old and not args.overwrite:
            raise EvaluationError(f"--output {output} already holds an evaluation ({old[0].name}, ...); choose "
                                  "another folder or pass --overwrite to replace it")
        override(NavConfig(), env_overrides)  # validates the keys before anything flies
        if args.threads is not None:
            torch.set_num_threads(args.threads)
        if args.checkpoint is not None:
            if args.planner_latency is not None:
                raise EvaluationError("--planner-latency applies to --policy ego or fast only")
            policy, name, env_config = _load_checkpoint(args.checkpoint, args.device)
        else:
            if args.planner_latency is not None and args.policy not in ("ego", "fast"):
                raise EvaluationError("--planner-latency applies to --policy ego or fast only")
            policy = _controllers(args.planner_latency)[args.policy]
            name = policy.name
            env_config = None
            if args.env_from is not None:
                if not (args.env_from / "config.json").is_file():
                    raise EvaluationError(f"--env-from {args.env_from}: no config.json there (not a run folder)")
                env_config = read_run_config(args.env_from).env
        result = evaluate(policy, scenes=scenes, episodes=args.episodes, seed=args.seed, device=args.device,
                          num_envs=args.num_envs, env_config=env_config, env_overrides=env_overrides,
                          record_forests=args.plots, record_videos=args.videos, name=name,
                          progress=not args.no_progress)
        if args.checkpoint is None and args.policy in ("ego", "fast") and _BUILT_PLANNERS:
            calls = [ms for p in _BUILT_PLANNERS for ms in p.measured_ms]
            result.config["planner_timing"] = {
                "latency": _BUILT_PLANNERS[0].latency, "replanning_calls": len(calls),
                "mean_ms": round(sum(calls) / len(calls), 2) if calls else None,
                "max_ms": round(max(calls), 2) if calls else None}
    except (EvaluationError, ConfigError, ValueError) as exc:
        parser.error(str(exc))
    except KeyboardInterrupt:
        print("sacfae-evaluate: interrupted; no evaluation written", file=sys.stderr)
        return EXIT_INTERRUPTED
    from .tables import format_table, format_table2

    written = write_outputs(result, output, videos=args.videos, plots=args.plots, replace=args.overwrite)
    print(format_table2(result))
    print(format_table(result, result.policy))
    print(f"wrote {sum(len(v) for v in written.values())} files under {output}")
    return 0


COMPARED_SETTINGS = ("seed", "episodes", "num_envs", "device")
"""What fixes the episode set besides the env config (module docstring of ``sacfae.evaluation``)."""


def _compare(parser, folders: Sequence[Path], output: Path | None, allow_mismatch: str | None = None) -> int:
    """Table 2 with the rows of earlier evaluations; refused when they flew unlike episode sets or
    envs (image size, goal, dynamics, ...) unless ``allow_mismatch`` allows it (``"*"``: any
    difference; a comma list of dotted keys: only those), then with a one-line warning."""
    from .report import read_metrics
    from .tables import format_table2

    rows, settings = {}, {}
    for folder in folders:
        try:
            name, metrics, config = read_metrics(folder)
        except (FileNotFoundError, ValueError) as exc:
            parser.error(str(exc))
        name = name if name not in rows else f"{name} [{folder.name}]"
        rows[name] = metrics
        flat = {k: config.get(k) for k in COMPARED_SETTINGS}
        flat.update(_flat(config.get("nav_config") or {}, "env."))
        flat.pop("env.forest.density", None)  # the scene of the row sets it
        settings[name] = flat
    if output is not None:
        try:
            check_output_path(output)
            check_outside_runs(output)
        except ValueError as exc:
            parser.error(str(exc))
    keys = sorted({k for v in settings.values() for k in v})
    differ = [k for k in keys if len({json.dumps(v.get(k), sort_keys=True) for v in settings.values()}) > 1]
    if differ:
        shown = ", ".join(differ[:6]) + (f", ... ({len(differ)} in all)" if len(differ) > 6 else "")
        allowed = set() if allow_mismatch is None else None if allow_mismatch == "*" else \
            {k.strip() for k in allow_mismatch.split(",") if k.strip()}
        if allowed is not None and not set(differ) <= allowed:
            shown = ", ".join(k for k in differ if k not in allowed)
            parser.error(f"--compare: these evaluations flew unlike episode sets or envs ({shown}); evaluate "
                         "alike (a controller with --env-from RUN) or pass --allow-mismatch")
    text = format_table2(rows)
    print(text)
    if differ:
        print(f"warning: rows flown in unlike settings ({shown}), compared as asked (--allow-mismatch)",
              file=sys.stderr)
    if output is not None:
        output.mkdir(parents=True, exist_ok=True)
        (output / "comparison.md").write_text(text)
    return 0
