"""Reproduce the paper's Table 2: train SAC_FAE, SAC_RAE, SAC_CNN and SAC_ViT with the same
preset, budget and seeds on the medium forest, evaluate each on the three scenes over the same
seeded episodes, and write the comparison beside the paper's rows. ``recipes/reproduce_table2.py``
is its command line.

    python recipes/reproduce_table2.py --device cuda --output runs/table2          # the paper's budget
    python recipes/reproduce_table2.py --device cuda --episodes 300 --output runs/table2_300
    python recipes/reproduce_table2.py --preset smoke --eval-episodes 2 --output /tmp/t2   # seconds, CPU
    python recipes/reproduce_table2.py --dry-run                                   # print the plan
    python recipes/reproduce_table2.py --backend ray --device cuda --seeds 0,1,2    # the grid on Ray (all GPUs)
    python recipes/reproduce_table2.py --backend ray --address auto ...             # join a running cluster
    python recipes/reproduce_table2.py ... --only reference --planner-latency 50    # reference rows beside a grid
    python recipes/reproduce_table2.py ... --export results/table2                  # + the result files

Stages, in order, for each encoder and training seed:
  1. train   ``sacfae-train --preset P --encoder E --density medium --seed S --output OUT/E_seedS``
             (resumed with ``--resume`` when the folder holds an unfinished run, skipped when
             the run reached its episodes);
  2. eval    ``sacfae-evaluate --checkpoint OUT/E_seedS/checkpoint.pt|best_policy.pt --episodes K
             --seed 0 --num-envs 10 --output OUT/eval_E_seedS`` (skipped when its ``metrics.json`` exists).
Then the reference rows (``--references``, default all): the blind goal-seeking controller and
the EGO- and FAST-style map planners (``sacfae.planners``), flown on the same episodes in the env
the first run was trained with (``--env-from``: same start poses, goals, dynamics, sensor noise,
``task.initial_yaw``), ``OUT/eval_goal``; each planner once per ``--planner-cameras`` size
(default: the learned rows' size and 160x120, the paper's camera; ``--env camera.width=..
--env camera.height=.. --env camera.supersample=1`` on top of the run's env: one ray per pixel), ``OUT/eval_ego_32x24``, ``OUT/eval_ego_160x120``,
``OUT/eval_fast_...``; with ``--planner-latency MS|measured`` each of those once more with the
planner's compute latency (``OUT/eval_ego_32x24_latency60ms``; ``sacfae.planners.policy``).
``sacfae-evaluate --compare`` then writes ``OUT/comparison.md`` over every evaluation on disk,
and ``--export DIR`` the result files (``sacfae.table2_export``).

``--only reference`` runs only the reference rows (beside trainings another process runs; the
first run's ``config.json`` must exist); ``--only eval`` evaluates only finished trainings.
Every stage that runs records its command and git commit in ``OUT/provenance/<folder>.json``
(``sacfae.table2_stages``).

The same command continues an interrupted reproduction. Every method is evaluated with the same
``--eval-seed``, ``--eval-episodes``, ``--num-envs`` and device, so all rows fly the same forests
and goals (see ``sacfae.evaluation``). ``--policy last`` (default) scores the final policy, as the
paper does; ``--policy best`` the best greedy evaluation during training (chosen on the training
density with other seeds than the table's).

Backends: ``--backend local`` (default) runs the stages one after another in this process and
stops at the first failure; ``--backend ray`` (``sacfae.table2_ray``) runs each stage as a Ray
task with its resources, in parallel, retries failures, and reports every stage.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from .cli import check_ray_installed, evaluate_main
from .config import PRESETS, ConfigError, make_config
from .modules.factories import ENCODERS
from .planners.policy import parse_latency
from .table2_ray import run_on_ray
from .table2_stages import Stage, StageError, StageInterrupted, run_stage, run_state  # noqa: F401  (run_state: public before)
from .tables import SCENES

REFERENCES = ("goal", "ego", "fast")
"""Non-learned rows of the comparison: blind goal seeking and the two map planners."""
PLANNERS = ("ego", "fast")
KINDS = ("train", "eval", "reference")
"""Stage kinds (``--only``)."""


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="reproduce_table2.py", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--preset", choices=tuple(PRESETS), default="paper", help="training preset (default: paper)")
    p.add_argument("--encoders", default="fae,rae,cnn,vit",
                   help=f"comma list of {', '.join(ENCODERS)} (rae is Table 2's SAC_RAE; rae_deep a variant "
                        "that downsamples at every layer, sacfae.modules.rae)")
    p.add_argument("--seeds", default="0", help="comma list of training seeds (each a separate run)")
    p.add_argument("--train-density", default="medium", help="forest the agents train in (paper: medium)")
    p.add_argument("--episodes", type=int, default=None, help="training episodes (default: the preset's)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                   help="config override passed to every training run alike (repeatable)")
    p.add_argument("--scenes", default=",".join(SCENES), help="evaluation scenes (comma list)")
    p.add_argument("--eval-episodes", type=int, default=50, help="episodes per scene (paper: 50)")
    p.add_argument("--eval-seed", type=int, default=0)
    p.add_argument("--num-envs", type=int, default=10, help="parallel envs per evaluation wave (part of the episode set)")
    p.add_argument("--policy", choices=("last", "best"), default="last",
                   help="which policy of a run to score: the final one (paper) or best_policy.pt")
    p.add_argument("--references", default=",".join(REFERENCES),
                   help="non-learned reference rows flown on the same episodes, comma list of "
                        f"{', '.join(REFERENCES)} (goal: blind goal seeking; ego / fast: the map planners)")
    p.add_argument("--no-baseline", action="store_true", help="no reference rows (same as --references '')")
    p.add_argument("--planner-cameras", default="train,160x120",
                   help="image sizes the map planners fly at, one row each: 'train' (the learned rows' size, "
                        "from the first run's env) and/or WxH (default: train,160x120)")
    p.add_argument("--planner-latency", default=None, metavar="measured|MS",
                   help="also fly each planner row with this latency (sacfae-evaluate --planner-latency), as rows "
                        "of their own (eval_<planner>_<WxH>_latency<MS>ms); default: no latency rows")
    p.add_argument("--only", default=",".join(KINDS),
                   help="run only these stage kinds, comma list of train, eval, reference (e.g. --only reference "
                        "adds the reference rows beside trainings that another process runs); the comparison "
                        "then covers every evaluation already on disk")
    p.add_argument("--export", type=Path, default=None, metavar="DIR",
                   help="at the end, export the results (sacfae.table2_export: per-row metrics and episodes, "
                        "commands.txt, comparison.md, table2_sr.png, fig6_training_return.png, claims.md) to DIR")
    p.add_argument("--backend", choices=("local", "ray"), default="local",
                   help="local: the stages one after another in this process; ray: every stage a Ray task "
                        "(a GPU each with --device cuda), in parallel where the resources allow")
    p.add_argument("--address", default=None,
                   help="--backend ray: the Ray cluster to join (e.g. auto or ray://host:10001); default: "
                        "start Ray on this machine")
    p.add_argument("--retries", type=int, default=1,
                   help="--backend ray: times a failed stage is run again (a training resumes from its checkpoint)")
    p.add_argument("--cpus-per-stage", type=float, default=1.0, help="--backend ray: CPUs Ray reserves per stage")
    p.add_argument("--device", default="cpu")
    p.add_argument("--output", type=Path, default=Path("runs/table2"))
    p.add_argument("--dry-run", action="store_true", help="print the stages and their commands, run nothing")
    args = p.parse_args(argv)
    args.encoders = [e.strip() for e in args.encoders.split(",") if e.strip()]
    unknown = [e for e in args.encoders if e not in ENCODERS]
    if unknown or not args.encoders:
        p.error(f"--encoders: unknown {unknown or args.encoders!r}; accepted: {', '.join(ENCODERS)}")
    try:
        args.seeds = [int(s) for s in args.seeds.split(",")]
    except ValueError:
        p.error(f"--seeds must be a comma list of integers, got {args.seeds!r}")
    for name in ("eval_episodes", "num_envs"):
        if getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be >= 1, got {getattr(args, name)}")
    if args.episodes is not None and args.episodes < 1:
        p.error(f"--episodes must be >= 1, got {args.episodes}")
    args.references = [] if args.no_baseline else [r.strip() for r in args.references.split(",") if r.strip()]
    unknown = [r for r in args.references if r not in REFERENCES]
    if unknown:
        p.error(f"--references: unknown {unknown!r}; accepted: {', '.join(REFERENCES)}")
    if args.retries < 0:
        p.error(f"--retries must be >= 0, got {args.retries}")
    if not args.cpus_per_stage > 0:
        p.error(f"--cpus-per-stage must be > 0, got {args.cpus_per_stage}")
    if args.address is not None and args.backend != "ray":
        p.error("--address needs --backend ray")
    args.only = [k.strip() for k in args.only.split(",") if k.strip()]
    if not args.only or any(k not in KINDS for k in args.only):
        p.error(f"--only: accepted kinds are {', '.join(KINDS)}, got {args.only!r}")
    try:
        args.planner_latency = parse_latency(args.planner_latency)
    except ValueError as err:
        p.error(f"--planner-latency: {err}")
    for item in args.set:
        key = item.partition("=")[0].strip()
        if key in _FLAG_OF_SET_KEY and (key != "train.episodes" or args.episodes is not None):
            p.error(f"--set {item}: every training gets {key} from {_FLAG_OF_SET_KEY[key]}; use that flag")
    try:
        args.train_camera = _train_camera(args)
        args.planner_cameras = _cameras(args.planner_cameras, args.train_camera)
    except (ValueError, ConfigError) as err:
        p.error(str(err))
    if args.backend == "ray":
        try:
            check_ray_installed("--backend ray")
        except ConfigError as err:
            p.error(str(err))
    return args


_FLAG_OF_SET_KEY = {"model.encoder": "--encoders", "env.forest.density": "--train-density", "seed": "--seeds",
                    "device": "--device", "train.episodes": "--episodes"}
"""Config keys that this recipe's own flags set in the training commands (``--set`` may not;
``train.episodes`` only when ``--episodes`` is given)."""


def _train_camera(args) -> tuple[int, int]:
    """(width, height) of the learned rows' images: the preset's, with ``--set`` applied."""
    pairs = {}
    for item in args.set:
        key, sep, value = item.partition("=")
        if sep:
            pairs[key.strip()] = value.strip()
    camera = make_config(args.preset, {k: v for k, v in pairs.items() if k.startswith("env.camera.")}).env.camera
    return camera.width, camera.height


def _cameras(text: str, train: tuple[int, int]) -> list[tuple[int, int]]:
    out = []
    for item in (t.strip() for t in text.split(",")):
        if not item:
            continue
        if item == "train":
            size = train
        else:
            w, sep, h = item.lower().partition("x")
            if not (sep and w.isdigit() and h.isdigit() and int(w) > 0 and int(h) > 0):
                raise ValueError(f"--planner-cameras: {item!r} is neither 'train' nor WxH (e.g. 160x120)")
            size = (int(w), int(h))
        if size not in out:
            out.append(size)
    if not out:
        raise ValueError("--planner-cameras: give at least one of train, WxH")
    return out


def reference_rows(args) -> list[tuple[str, list[str]]]:
    """``(folder name, extra sacfae-evaluate arguments)`` of each reference row: ``eval_goal``
    (blind: its camera is the learned rows'), and per planner and camera size
    ``eval_<planner>_<W>x<H>`` (+ ``_latency<MS>ms`` / ``_latency_measured`` with
    ``--planner-latency``)."""
    rows = []
    for name in args.references:
        if name not in PLANNERS:
            rows.append((f"eval_{name}", ["--policy", name]))
            continue
        for w, h in args.planner_cameras:
            # Another size is that camera as such, one ray per pixel, whatever the learned rows'
            # supersampling (5x5 rays at 160x120 would be an 800x600 camera).
            camera = [] if (w, h) == args.train_camera else ["--env", f"camera.width={w}", "--env", f"camera.height={h}",
                                                             "--env", "camera.supersample=1"]
            base = f"eval_{name}_{w}x{h}"
            rows.append((base, ["--policy", name, *camera]))
            if args.planner_latency is not None:
                lat = args.planner_latency
                tag = "latency_measured" if lat == "measured" else f"latency{lat:g}ms"
                rows.append((f"{base}_{tag}", ["--policy", name, *camera, "--planner-latency",
                                                    "measured" if lat == "measured" else f"{lat:g}"]))
    return rows


def stages(args) -> list[Stage]:
    """Every stage of the reproduction, in order (``--only`` filters them in :func:`main`)."""
    out = args.output
    plan: list[Stage] = []
    for encoder in args.encoders:
        for seed in args.seeds:
            run = out / f"{encoder}_seed{seed}"
            train = ["--preset", args.preset, "--encoder", encoder, "--density", args.train_density,
                     "--seed", str(seed), "--device", args.device, "--output", str(run)]
            if args.episodes is not None:
                train += ["--episodes", str(args.episodes)]
            for item in args.set:
                train += ["--set", item]
            plan.append(Stage("train", run, train))
            ckpt = run / ("best_policy.pt" if args.policy == "best" else "checkpoint.pt")
            evaluation = out / f"eval_{encoder}_seed{seed}"
            plan.append(Stage("eval", evaluation, evaluation_argv(args, ["--checkpoint", str(ckpt)], evaluation),
                              after=run))
    first_run = next((st.folder for st in plan if st.kind == "train"), None)
    for name, source in reference_rows(args):
        folder = out / name
        argv = evaluation_argv(args, source, folder)
        if first_run is not None:  # fly the env the agents were trained in
            argv += ["--env-from", str(first_run)]
        plan.append(Stage("reference", folder, argv, after=first_run))
    return plan


def evaluation_argv(args, source: list[str], output: Path) -> list[str]:
    """An evaluation stage; ``--overwrite``: the pipeline owns its folders, and a stage runs again
    only when its results are missing or stale (a resumed training)."""
    return [*source, "--scenes", args.scenes, "--episodes", str(args.eval_episodes), "--seed", str(args.eval_seed),
            "--num-envs", str(args.num_envs), "--device", args.device, "--output", str(output), "--overwrite"]


def run_local(plan: list[Stage], args) -> None:
    """The stages one after another; the first failure stops the reproduction."""
    for i, stage in enumerate(plan, 1):
        label = f"[{i}/{len(plan)}]"
        if args.dry_run:
            print(f"{label} {stage.command} {shlex.join(stage.argv)}")
            continue
        try:
            run_stage(stage, label, args.episodes, args.device)
        except StageError as err:
            sys.exit(f"{err}; fix it and run the same command again")
        except StageInterrupted as stop:
            print(f"{stop}; run the same command again to continue", file=sys.stderr)
            sys.exit(stop.code)


def main(argv=None) -> Path:
    args = parse_args(argv)
    if args.backend == "ray":
        args.output = args.output.resolve()  # Ray workers may start in another directory
    full = stages(args)
    plan = [st for st in full if st.kind in args.only]
    if "train" not in args.only and not args.dry_run:
        # Trainings another process runs: a reference row needs the first run's config.json; an
        # evaluation waits for its training to finish (it would score an unfinished run).
        kept = []
        for st in plan:
            if st.kind == "reference" and st.after is not None and not (st.after / "config.json").is_file():
                sys.exit(f"{st.folder.name} flies the env of {st.after}, which holds no config.json yet: start "
                         "its training first (or run without --only)")
            if st.kind == "eval" and run_state(st.after, args.episodes) != "done":
                print(f"eval {st.folder}: skipped, its training {st.after} has not finished", flush=True)
                continue
            kept.append(st)
        plan = kept
    if not args.dry_run:
        args.output.mkdir(parents=True, exist_ok=True)
    if args.backend == "ray" and not args.dry_run:
        failed = run_on_ray(plan, args)
    else:
        run_local(plan, args)
        failed = []
    evals = [st.folder for st in full if st.kind != "train" and st.folder not in failed
             and (args.dry_run or (st.folder / "metrics.json").is_file())]
    if not args.dry_run:  # rows other processes of the same grid evaluated (split --encoders, --only)
        evals += [f for f in sorted(args.output.glob("eval_*")) if f not in evals and (f / "metrics.json").is_file()]
    # The planner rows at 160×120 differ from the learned rows in their camera by design (same
    # forests, starts and goals: tests/test_table2_export.py), which --compare would refuse.
    compare = ["--compare", *map(str, evals), "--allow-mismatch",
               "env.camera.width,env.camera.height,env.camera.supersample",
               "--output", str(args.output)]
    print(f"sacfae-evaluate {shlex.join(compare)}")
    if not args.dry_run and evals:
        evaluate_main(compare)
        print(f"wrote {args.output / 'comparison.md'}")
    if args.export is not None and not args.dry_run:
        from .table2_export import export

        export(args.output, args.export)
    if failed:
        sys.exit(f"{len(failed)} stage(s) failed (listed above); finished stages are kept: run the same command "
                 "again to retry the rest")
    return args.output / "comparison.md"
