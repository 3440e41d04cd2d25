#!/usr/bin/env bash
# A newcomer's first hour, as a script (run by .ci/run): a fresh venv, the README's install line,
# then every command the README shows that a CPU runs in minutes, with the small flags the README
# names (--episodes 8 for the main job). Fails on the first command that fails.
# tests/test_readme.py checks the README's commands themselves (every program and flag exists).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
python3 -m venv "$work/venv"
# shellcheck disable=SC1091
. "$work/venv/bin/activate"
python -m pip install -q --upgrade pip
step() { echo "== $*"; "$@"; }

# The README's install line, as written.
pip install -q torch==2.13.0 && pip install -q -e ".[test]"

runs="$work/runs"
step python recipes/train_sac_fae.py --episodes 8 --output "$runs/laptop" --no-progress
test -f "$runs/laptop/summary.json" && test -f "$runs/laptop/best_policy.pt"
step python recipes/train_sac_fae.py --resume "$runs/laptop" --episodes 12 --no-progress
step python recipes/render_demo.py --density complex --output "$runs/render_demo.png"
step python recipes/fly.py --policy goal --density medium --output "$runs/fly"
step python recipes/fly.py --policy checkpoint "$runs/laptop" --output "$runs/fly_run"
step python recipes/evaluate.py --checkpoint "$runs/laptop" --scenes simple,medium,complex --episodes 2 --no-progress
step python recipes/evaluate.py --policy goal --episodes 2 --output "$runs/eval_goal" --no-progress
step python recipes/evaluate.py --policy ego --episodes 2 --output "$runs/eval_ego" --no-progress
step sacfae-evaluate --compare "$runs/laptop_eval_seed0" "$runs/eval_goal"
step python recipes/reproduce_table2.py --dry-run --output "$runs/table2"
step python recipes/forest_difficulty.py --episodes 4 --forests 4 --densities 0.05 --output "$runs/difficulty"
step python recipes/export_policy.py --checkpoint "$runs/laptop" --output "$runs/export" --repeats 5 --warmup 1
step python recipes/learning_time_curve.py "$runs/laptop" --output "$runs/curve"
step python recipes/reproduce_table2.py --backend ray --preset smoke --encoders cnn --scenes simple --eval-episodes 2 --episodes 4 --output "$runs/t2_ray"
step python recipes/train_sac_fae.py --set collect.backend=ray --set collect.workers=2 --episodes 8 --output "$runs/ray_collect" --no-progress
step sacfae-train --preset smoke --output "$runs/smoke" --no-progress
# The default test command last: it must pass in exactly this environment (no extras installed).
cd "$root"
step python -m pytest -q -p no:cacheprovider
echo "README commands: all passed"
