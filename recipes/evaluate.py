"""Evaluate a checkpoint or a non-learned controller on the paper's three scenes (Table 2).

    python recipes/evaluate.py --checkpoint runs/<run> --device cuda --videos 3
    python recipes/evaluate.py --policy goal --episodes 50 --env-from runs/<run> --output runs/eval_goal
    python recipes/evaluate.py --compare runs/<run>_eval_seed0 runs/eval_goal

A checkpoint flies in the env it was trained in; a controller in the default env unless
``--env-from`` names a run (rows compare only when flown in the same env: ``--compare`` refuses
others unless ``--allow-mismatch``).

All options: ``python recipes/evaluate.py --help`` (the same command as ``sacfae-evaluate``); the
loop is :mod:`sacfae.evaluation`, the files :mod:`sacfae.report`, the flags :mod:`sacfae.cli`.
"""

import sys

from sacfae.cli import evaluate_main

if __name__ == "__main__":
    sys.exit(evaluate_main())
