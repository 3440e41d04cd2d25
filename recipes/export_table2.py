"""Export a Table 2 grid folder into small result files (per-row metrics and episodes, commands.txt,
comparison.md with 95 % intervals, table2_sr.png, fig6_training_return.png, claims.md/json).

    python recipes/export_table2.py --grid runs/table2 --output results/table2
    python recipes/export_table2.py --grid runs/table2_laptop --output results/table2_laptop
    python recipes/export_table2.py --restore results/table2_laptop --grid runs/table2_laptop

``--restore`` goes the other way: the committed export written back into a grid folder (a new
machine continuing the grid: the same reproduce command then trains only the rows not yet done,
and the export that follows holds the old rows with the new; ``sacfae.table2_export.restore``).

Reads only; safe to run while the grid's trainings go on (it exports the rows evaluated so far).
What each file holds: :mod:`sacfae.table2_export`; the statistics: :mod:`sacfae.table2_stats`.
"""

import argparse
from pathlib import Path

from sacfae.table2_export import export, restore


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--grid", type=Path, required=True, help="the --output folder of reproduce_table2.py")
    p.add_argument("--output", type=Path, help="where the result files go")
    p.add_argument("--restore", type=Path, metavar="EXPORT",
                   help="write this export's rows and trainings back into --grid instead (no checkpoints)")
    p.add_argument("--resamples", type=int, default=10_000, help="bootstrap replicates (default 10,000)")
    p.add_argument("--window", type=int, default=25, help="Fig. 6: trailing-mean window in episodes (default 25)")
    args = p.parse_args(argv)
    if args.resamples < 100 or args.window < 1:
        p.error("--resamples must be >= 100 and --window >= 1")
    if args.restore is not None:
        if args.output is not None:
            p.error("--restore writes into --grid; --output is for exporting")
        try:
            restored, kept, unfinished = restore(args.restore, args.grid)
        except FileNotFoundError as err:
            p.error(str(err))
        print(f"restored {len(restored)} folders of {args.restore} into {args.grid}"
              + (f"; kept the grid's own {', '.join(kept)}" if kept else "")
              + (f"; left out {', '.join(unfinished)} (unfinished when exported: trained again)" if unfinished else ""))
        return
    if args.output is None:
        p.error("--output is required (or --restore EXPORT)")
    if not args.grid.is_dir():
        p.error(f"--grid {args.grid}: no such folder")
    try:
        export(args.grid, args.output, resamples=args.resamples, window=args.window)
    except (FileNotFoundError, ValueError) as err:
        p.error(str(err))


if __name__ == "__main__":
    main()
