"""Compare two training settings (presets, overrides) on the same training seeds and evaluation
episodes: per scene the SR of each, the SR difference with a seed-and-episode 95 % interval and a
verdict, and each training's wall time, updates and kept policy (:mod:`sacfae.settings_compare`).

Each setting is a grid folder of ``recipes/reproduce_table2.py`` evaluated with the same
``--eval-seed``, ``--eval-episodes`` and ``--num-envs``, e.g. the design card's schedule against
the laptop preset::

    python recipes/reproduce_table2.py --preset laptop-card --encoders fae --seeds 0,1,2 \\
        --eval-episodes 100 --policy best --no-baseline --output runs/card
    python recipes/compare_settings.py --a runs/card --b runs/table2_laptop --encoder fae --seeds 0,1,2 \\
        --names laptop-card,laptop --output results/card_vs_laptop

Writes ``<output>/comparison.md`` and ``comparison.json`` (refuses an existing output folder
unless ``--overwrite``) and copies each row's ``metrics.json`` and ``episodes.csv`` and each
run's ``summary.json`` beside them, under ``a/`` and ``b/``.
"""

import argparse
import json
import shutil
from pathlib import Path

from sacfae.settings_compare import compare, load_setting, markdown
from sacfae.table2_export import portable_text


def _seeds(text: str) -> list[int]:
    try:
        seeds = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(f"--seeds {text!r}: expected comma-separated integers, e.g. 0,1,2")
    if not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0:
        raise argparse.ArgumentTypeError(f"--seeds {text!r}: expected distinct non-negative integers, e.g. 0,1,2")
    return seeds


def main(argv=None) -> Path:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--a", type=Path, required=True, help="grid folder of setting A")
    p.add_argument("--b", type=Path, required=True, help="grid folder of setting B")
    p.add_argument("--encoder", default="fae", help="the encoder whose runs are compared (default fae)")
    p.add_argument("--seeds", type=_seeds, default=[0, 1, 2], help="training seeds, in both folders (default 0,1,2)")
    p.add_argument("--names", default="A,B", help="the two settings' names, comma-separated (default A,B)")
    p.add_argument("--resamples", type=int, default=10_000, help="bootstrap replicates (default 10,000)")
    p.add_argument("--output", type=Path, required=True, help="folder for comparison.md/json and the rows' files")
    p.add_argument("--overwrite", action="store_true", help="replace an existing --output folder")
    args = p.parse_args(argv)
    names = [n.strip() for n in args.names.split(",")]
    if len(names) != 2 or not all(names) or names[0] == names[1]:
        p.error(f"--names {args.names!r}: expected two different comma-separated names, e.g. laptop-card,laptop")
    if args.resamples < 100:
        p.error(f"--resamples {args.resamples}: must be >= 100")
    for flag, grid in (("--a", args.a), ("--b", args.b)):
        if not grid.is_dir():
            p.error(f"{flag} {grid}: no such folder")
    out = args.output.resolve()
    for flag, grid in (("--a", args.a), ("--b", args.b)):
        g = grid.resolve()
        if out == g or g in out.parents or out in g.parents:
            p.error(f"--output {args.output} overlaps {flag} {grid}; write the comparison elsewhere")
    if args.output.exists() and not args.output.is_dir():
        p.error(f"--output {args.output} is a file; give a folder")
    if args.output.exists() and not args.overwrite:
        p.error(f"--output {args.output} exists; pass --overwrite to replace it")
    try:
        (a, costs_a), (b, costs_b) = (load_setting(g, args.encoder, args.seeds, n)
                                      for g, n in ((args.a, names[0]), (args.b, names[1])))
        items = compare(a, b, resamples=args.resamples)
    except (FileNotFoundError, ValueError) as err:
        p.error(str(err))
    except (KeyError, json.JSONDecodeError) as err:
        p.error(f"an evaluation row's metrics.json or episodes.csv is malformed ({type(err).__name__}: {err})")
    if args.output.exists():
        shutil.rmtree(args.output)
    # The rows' files, with each grid's path written as <grid> (no path of this machine).
    for key, method, grid in (("a", a, args.a), ("b", b, args.b)):
        for row in method.rows:
            dest = args.output / key / row.folder.name
            dest.mkdir(parents=True)
            for name in ("metrics.json", "episodes.csv"):
                (dest / name).write_text(portable_text((row.folder / name).read_text(), grid))
            summary = grid / f"{args.encoder}_seed{row.seed}" / "summary.json"
            if summary.is_file():
                run = args.output / key / summary.parent.name
                run.mkdir(parents=True, exist_ok=True)
                (run / "summary.json").write_text(portable_text(summary.read_text(), grid))
    # The command with the two grids as <a> and <b>: no path of this machine in the result files.
    command = (f"python recipes/compare_settings.py --a <a> --b <b> --encoder {args.encoder} --seeds "
               f"{','.join(map(str, args.seeds))} --names {','.join(names)} --resamples {args.resamples}")
    result = {"names": names, "encoder": args.encoder, "seeds": args.seeds, "command": command,
              "scenes": items, "costs": {names[0]: costs_a, names[1]: costs_b}}
    (args.output / "comparison.json").write_text(json.dumps(result, indent=2))
    (args.output / "comparison.md").write_text(markdown(names, items, (costs_a, costs_b)))
    print((args.output / "comparison.md").read_text())
    return args.output


if __name__ == "__main__":
    main()
