"""Reproduce the paper's Table 2: four encoders trained and evaluated alike, then the comparison.

    python recipes/reproduce_table2.py --device cuda --output runs/table2          # the paper's budget
    python recipes/reproduce_table2.py --preset smoke --eval-episodes 2 --output /tmp/t2   # seconds, CPU
    python recipes/reproduce_table2.py --dry-run                                   # print the plan

All options: ``--help``; the stages and their resume logic live in :mod:`sacfae.table2`.
"""

from sacfae.table2 import main

if __name__ == "__main__":
    main()
