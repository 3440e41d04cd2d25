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

Stages, in order, for each encoder and training seed:
  1. train   ``sacfae-train --preset P --encoder E --density medium --seed S --output OUT/E_seedS``
             (resumed with ``--resume`` when the folder holds an unfinished run, skipped when
             the run reached its episodes);
  2. eval    ``sacfae-evaluate --checkpoint OUT/E_seedS/checkpoint.pt|best_policy.pt --episodes K
             --seed 0 --num-envs 10 --output OUT/eval_E_seedS`` (skipped when its ``metrics.json`` exists).
Then the reference rows (``--references``, default all): the blind goal-seeking controller and
the EGO- and FAST-style map planners (``sacfae.planners``), flown on the same episodes in the env
the first run was trained with (``--env-from``), ``OUT/eval_goal|ego|fast``; and
``sacfae-evaluate --compare`` writes ``OUT/comparison.md``.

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
import json
import shlex
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from .checkpoint import CheckpointError, load_checkpoint
from .cli import EXIT_INTERRUPTED, check_ray_installed, evaluate_main, train_main
from .config import PRESETS, ConfigError
from .modules.factories import ENCODERS
from .tables import SCENES

REFERENCES = ("goal", "ego", "fast")
"""Non-learned rows of the comparison: blind goal seeking and the two map planners."""


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="reproduce_table2.py", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--preset", choices=tuple(PRESETS), default="paper", help="training preset (default: paper)")
    p.add_argument("--encoders", default="fae,rae,cnn,vit", help=f"comma list of {', '.join(ENCODERS)}")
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
    if args.backend == "ray":
        try:
            check_ray_installed("--backend ray")
        except ConfigError as err:
            p.error(str(err))
    return args


def run_state(folder: Path, episodes: int | None = None) -> str:
    """'new' (no run there), 'done' (reached ``episodes``, default its config's) or 'partial'
    (resume it)."""
    if not (folder / "checkpoint.pt").exists():
        return "new"
    try:
        payload = load_checkpoint(folder)
    except CheckpointError:
        return "partial"  # let --resume report what is wrong with it
    target = episodes or json.loads((folder / "config.json").read_text())["train"]["episodes"]
    return "done" if payload["counters"]["episodes"] >= target else "partial"


@dataclass(frozen=True)
class Stage:
    """One step of the plan: ``kind`` is ``train``, ``eval`` or ``reference``; ``after`` is the
    training folder whose run it needs first (an evaluation its checkpoint, a reference row the
    env config of the first run), or ``None``."""

    kind: str
    folder: Path
    argv: list[str]
    after: Path | None = None


class StageError(RuntimeError):
    """A stage's command exited with an error (the Ray backend retries these)."""


def stages(args) -> list[Stage]:
    """Every stage of the reproduction, in order."""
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
    for name in args.references:
        folder = out / f"eval_{name}"
        argv = evaluation_argv(args, ["--policy", name], folder)
        if first_run is not None:  # fly the env the agents were trained in
            argv += ["--env-from", str(first_run)]
        plan.append(Stage("reference", folder, argv, after=first_run))
    return plan


def evaluation_argv(args, source: list[str], output: Path) -> list[str]:
    """An evaluation stage; ``--overwrite``: the pipeline owns its folders, and a stage runs again
    only when its results are missing or stale (a resumed training)."""
    return [*source, "--scenes", args.scenes, "--episodes", str(args.eval_episodes), "--seed", str(args.eval_seed),
            "--num-envs", str(args.num_envs), "--device", args.device, "--output", str(output), "--overwrite"]


def run_stage(stage: Stage, label: str, episodes: int | None, device: str) -> float:
    """Run one stage unless its results exist (a finished training, an evaluation's
    ``metrics.json``); a training left unfinished resumes from its checkpoint. Returns the
    seconds it took (0 when kept); raises :class:`StageError` when its command fails."""
    argv = stage.argv
    if stage.kind == "train":
        state = run_state(stage.folder, episodes)
        if state == "done":
            print(f"{label} train {stage.folder}: finished earlier, kept", flush=True)
            return 0.0
        if state == "partial":
            argv = ["--resume", str(stage.folder), "--device", device]
            if episodes is not None:
                argv += ["--episodes", str(episodes)]
    elif (stage.folder / "metrics.json").exists():
        print(f"{label} eval {stage.folder}: done earlier, kept", flush=True)
        return 0.0
    command = "sacfae-train" if stage.kind == "train" else "sacfae-evaluate"
    print(f"{label} {command} {shlex.join(argv)}", flush=True)
    t0 = time.perf_counter()
    try:
        rc = train_main(argv) if stage.kind == "train" else evaluate_main(argv)
    except SystemExit as exc:  # argparse errors and explicit exits
        rc = exc.code if isinstance(exc.code, int) else 2
    if rc and not (stage.kind == "train" and rc == EXIT_INTERRUPTED):
        raise StageError(f"{label} {command} {shlex.join(argv)} exited with {rc}")
    seconds = time.perf_counter() - t0
    print(f"{label} {stage.kind} {stage.folder}: {seconds:.0f} s", flush=True)
    return seconds


def run_local(plan: list[Stage], args) -> None:
    """The stages one after another; the first failure stops the reproduction."""
    for i, stage in enumerate(plan, 1):
        label = f"[{i}/{len(plan)}]"
        if args.dry_run:
            print(f"{label} {'sacfae-train' if stage.kind == 'train' else 'sacfae-evaluate'} {shlex.join(stage.argv)}")
            continue
        try:
            run_stage(stage, label, args.episodes, args.device)
        except StageError as err:
            sys.exit(f"{err}; fix it and run the same command again")


def main(argv=None) -> Path:
    args = parse_args(argv)
    if args.backend == "ray":
        args.output = args.output.resolve()  # Ray workers may start in another directory
    plan = stages(args)
    if not args.dry_run:
        args.output.mkdir(parents=True, exist_ok=True)
    if args.backend == "ray" and not args.dry_run:
        from .table2_ray import run_on_ray

        failed = run_on_ray(plan, args)
    else:
        run_local(plan, args)
        failed = []
    evals = [st.folder for st in plan if st.kind != "train" and st.folder not in failed]
    compare = ["--compare", *map(str, evals), "--output", str(args.output)]
    print(f"sacfae-evaluate {shlex.join(compare)}")
    if not args.dry_run and evals:
        evaluate_main(compare)
        print(f"wrote {args.output / 'comparison.md'}")
    if failed:
        sys.exit(f"{len(failed)} stage(s) failed (listed above); finished stages are kept: run the same command "
                 "again to retry the rest")
    return args.output / "comparison.md"
