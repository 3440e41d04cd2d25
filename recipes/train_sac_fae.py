"""Train SAC_FAE (paper Algorithm 1, Table 1) in the batched forest simulator.

    python recipes/train_sac_fae.py                       # 'laptop' preset: the medium forest on a CPU
    python recipes/train_sac_fae.py --preset paper --device cuda --encoder fae --density medium
    python recipes/train_sac_fae.py --resume runs/a        # continue after a crash or Ctrl-C

The same command as ``sacfae-train``. The run itself reads top to bottom in ``sacfae/train.py``
(config -> env -> modules -> loss -> replay -> loop -> closing comparison); the flags are parsed
by ``sacfae/cli.py``. ``sacfae.checkpoint.load_policy(folder)`` rebuilds the kept policy.
"""

from __future__ import annotations

import sys

from sacfae.cli import train_main  # sets OMP_WAIT_POLICY before torch loads (see sacfae/cli.py)

if __name__ == "__main__":
    sys.exit(train_main())
