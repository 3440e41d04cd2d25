"""Reproduce the paper's Table 2: train SAC_FAE, SAC_RAE, SAC_CNN and SAC_ViT with the same
preset, budget and seeds on the medium forest, evaluate each on the three scenes over the same
seeded episodes, and write the comparison beside the paper's rows. ``recipes/reproduce_table2.py``
is its command line.

    python recipes/reproduce_table2.py --device cuda --output runs/table2          # the paper's budget
    python recipes/reproduce_table2.py --device cuda --episodes 300 --output runs/table2_300
    python recipes/reproduce_table2.py --preset smoke --eval-episodes 2 --output /tmp/t2   # seconds, CPU
    python recipes/reproduce_table2.py --dry-run                                   # print the plan

Stages, in order, for each encoder and training seed:
  1. train   ``sacfae-train --preset P --encoder E --density medium --seed S --output OUT/E_seedS``
             (resumed with ``--resume`` when the folder holds an unfinished run, skipped when
             the run reached its episodes);
  2. eval    ``sacfae-evaluate --checkpoint OUT/E_seedS/checkpoint.pt|best_policy.pt --episodes K
             --seed 0 --num-envs 10 --output OUT/eval_E_seedS`` (skipped when its ``metrics.json`` exists).
Then the non-learned goal-seeking controller is evaluated on the same episodes, in the env the
first run was trained with (``--env-from``; a reference: it ignores the camera), and
``sacfae-evaluate --compare`` writes ``OUT/comparison.md``.

The same command continues an interrupted reproduction. Every method is evaluated with the same
``--eval-seed``, ``--eval-episodes``, ``--num-envs`` and device, so all rows fly the same forests
and goals (see ``sacfae.evaluation``). ``--policy last`` (default) scores the final policy, as the
paper does; ``--policy best`` the best greedy evaluation during training (chosen on the training
density with other seeds than the table's).
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from pathlib import Path

from .checkpoint import CheckpointError, load_checkpoint
from .cli import evaluate_main, train_main
from .config import PRESETS
from .modules.factories import ENCODERS
from .tables import SCENES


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
    p.add_argument("--no-baseline", action="store_true", help="skip the goal-seeking reference row")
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


def stages(args) -> list[tuple[str, Path, list[str]]]:
    """(kind, output folder, argv) of every stage, in order."""
    out = args.output
    plan = []
    for encoder in args.encoders:
        for seed in args.seeds:
            run = out / f"{encoder}_seed{seed}"
            train = ["--preset", args.preset, "--encoder", encoder, "--density", args.train_density,
                     "--seed", str(seed), "--device", args.device, "--output", str(run)]
            if args.episodes is not None:
                train += ["--episodes", str(args.episodes)]
            for item in args.set:
                train += ["--set", item]
            plan.append(("train", run, train))
            ckpt = run / ("best_policy.pt" if args.policy == "best" else "checkpoint.pt")
            evaluation = out / f"eval_{encoder}_seed{seed}"
            plan.append(("eval", evaluation, evaluation_argv(args, ["--checkpoint", str(ckpt)], evaluation)))
    if not args.no_baseline:
        plan.append(("baseline", out / "eval_goal", evaluation_argv(args, ["--policy", "goal"], out / "eval_goal")))
    return plan


def evaluation_argv(args, source: list[str], output: Path) -> list[str]:
    """An evaluation stage; ``--overwrite``: the pipeline owns its folders, and a stage runs again
    only when its results are missing or stale (a resumed training)."""
    return [*source, "--scenes", args.scenes, "--episodes", str(args.eval_episodes), "--seed", str(args.eval_seed),
            "--num-envs", str(args.num_envs), "--device", args.device, "--output", str(output), "--overwrite"]


def main(argv=None) -> Path:
    args = parse_args(argv)
    plan = stages(args)
    if not args.dry_run:
        args.output.mkdir(parents=True, exist_ok=True)
    evals = [folder for kind, folder, _ in plan if kind in ("eval", "baseline")]
    first_run = next((folder for kind, folder, _ in plan if kind == "train"), None)
    for i, (kind, folder, stage_argv) in enumerate(plan, 1):
        if kind == "train":
            state = run_state(folder, args.episodes)
            if state == "done":
                print(f"[{i}/{len(plan)}] train {folder}: finished earlier, kept")
                continue
            if state == "partial":
                stage_argv = ["--resume", str(folder), "--device", args.device]
                if args.episodes is not None:
                    stage_argv += ["--episodes", str(args.episodes)]
        elif (folder / "metrics.json").exists():
            print(f"[{i}/{len(plan)}] eval {folder}: done earlier, kept")
            continue
        elif kind == "baseline" and first_run is not None:
            stage_argv = stage_argv + ["--env-from", str(first_run)]
        command = "sacfae-train" if kind == "train" else "sacfae-evaluate"
        print(f"[{i}/{len(plan)}] {command} {shlex.join(stage_argv)}", flush=True)
        if args.dry_run:
            continue
        t0 = time.perf_counter()
        rc = train_main(stage_argv) if kind == "train" else evaluate_main(stage_argv)
        if rc and not (kind == "train" and rc == 130):
            sys.exit(f"stage {i} ({command}) exited with {rc}; fix it and run the same command again")
        print(f"[{i}/{len(plan)}] {kind} {folder}: {time.perf_counter() - t0:.0f} s", flush=True)
    compare = ["--compare", *map(str, evals), "--output", str(args.output)]
    print(f"sacfae-evaluate {shlex.join(compare)}")
    if not args.dry_run:
        evaluate_main(compare)
        print(f"wrote {args.output / 'comparison.md'}")
    return args.output / "comparison.md"
