"""Evaluate a checkpoint or a non-learned controller on the paper's three scenes (Table 2).

    python recipes/evaluate.py --policy goal --episodes 50 --output eval_goal
    python recipes/evaluate.py --checkpoint runs/sac_fae/checkpoint --device cuda --videos 3

All options: ``python recipes/evaluate.py --help`` (the same as ``sacfae-evaluate``); the logic
lives in :mod:`sacfae.evaluation` and :mod:`sacfae.evaluation_cli`.
"""

import sys

from sacfae.evaluation import main

if __name__ == "__main__":
    sys.exit(main())
