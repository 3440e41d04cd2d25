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
# A mistake must be answered with exit status 2 in one or two lines holding WANT, writing and
# deleting nothing (the repository and $runs are compared before and after).
snapshot() {
  find "$runs" "$root" \( -path "$root/.git" -o -name __pycache__ -o -name '*.egg-info' -o -name .pytest_cache \) \
    -prune -o -printf '%p %s %T@\n' 2>/dev/null | sort | md5sum
}
bad() {
  local want=$1 before out lines rc=0
  shift
  echo "== (bad input) $*"
  before=$(snapshot)
  out=$("$@" 2>&1) || rc=$?
  lines=$(printf '%s\n' "$out" | grep -c . || true)
  if [ "$rc" -ne 2 ] || [ "$lines" -gt 2 ] || ! grep -qF -- "$want" <<<"$out" || [ "$(snapshot)" != "$before" ]; then
    echo "not answered as a mistake should be (exit $rc, $lines lines, expected '$want', files changed?):"
    echo "$out"
    exit 1
  fi
}
step python recipes/train_sac_fae.py --episodes 8 --output "$runs/laptop" --no-progress
test -f "$runs/laptop/summary.json" && test -f "$runs/laptop/best_policy.pt"
step python recipes/train_sac_fae.py --resume "$runs/laptop" --episodes 12 --no-progress
step python recipes/render_demo.py --density complex --output "$runs/render_demo.png"
step python recipes/fly.py --policy goal --density medium --output "$runs/fly"
step python recipes/fly.py --policy checkpoint "$runs/laptop" --output "$runs/fly_run"
step python recipes/evaluate.py --checkpoint "$runs/laptop" --scenes simple,medium,complex --episodes 2 --no-progress
step python recipes/evaluate.py --policy goal --episodes 2 --env-from "$runs/laptop" --output "$runs/eval_goal" --no-progress
step python recipes/evaluate.py --policy ego --episodes 2 --env-from "$runs/laptop" --output "$runs/eval_ego" --no-progress
step sacfae-evaluate --compare "$runs/laptop_eval_seed0" "$runs/eval_goal"
step python recipes/render_demo.py --density simple --num-views 1 --output "$runs/pictures/"
test -f "$runs/pictures/render_demo.png" && test -f "$runs/pictures/render_demo.xml"

# The mistakes a newcomer makes (issue #25), each one line, exit 2, nothing written or deleted.
echo mine > "$work/afile.txt"
bad "a training run's folder" python recipes/evaluate.py --policy goal --episodes 2 --output "$runs/laptop" --no-progress
bad "a training run's folder" python recipes/fly.py --policy goal --output "$runs/laptop"
bad "a training run's folder" python recipes/fly.py --policy goal --output "$runs/laptop/fly"
bad "holds other files" python recipes/evaluate.py --policy goal --episodes 2 --output "$runs/pictures"
bad "which is a file" python recipes/train_sac_fae.py --output "$work/afile.txt/sub"
bad "which is a file" python recipes/evaluate.py --policy goal --output "$work/afile.txt/sub"
bad "do not fit model.encoder" python recipes/train_sac_fae.py --preset smoke --set env.camera.width=8 \
  --set env.camera.height=6 --output "$runs/tiny"
bad "unknown forest density 'foo'" python recipes/render_demo.py --density foo
bad "accepted image files end in" python recipes/render_demo.py --output "$runs/x.txt"
bad "neither a run folder nor a .pt checkpoint" python recipes/evaluate.py --checkpoint "$work/afile.txt" --output "$runs/e"
bad "unlike episode sets or envs" python - "$runs" <<'PY'
import json, sys
from pathlib import Path
from sacfae.cli import evaluate_main
runs = Path(sys.argv[1])  # an evaluation in another env than the run's, as metrics.json records it
data = json.loads((runs / "eval_goal" / "metrics.json").read_text())
data["config"]["nav_config"]["camera"]["width"] = 160
other = Path(sys.argv[1]).parent / "eval_default_env"
other.mkdir(exist_ok=True)
(other / "metrics.json").write_text(json.dumps(data))
sys.exit(evaluate_main(["--compare", str(runs / "laptop_eval_seed0"), str(other)]))
PY
cp -r "$runs/laptop" "$work/edited"
python - "$work/edited/config.json" <<'PY'
import json, sys
cfg = json.load(open(sys.argv[1]))
cfg["model"]["hidden"] = 128
json.dump(cfg, open(sys.argv[1], "w"))
PY
bad "differs from its checkpoint: model.hidden=128" python recipes/train_sac_fae.py --resume "$work/edited"
echo '{"seed": 0,' > "$work/edited/config.json"
bad "config.json is not valid JSON" python recipes/train_sac_fae.py --resume "$work/edited"
mkdir "$work/cut" && head -c 2000 "$runs/laptop/checkpoint.pt" > "$work/cut/checkpoint.pt"
bad "not a readable checkpoint" python recipes/export_policy.py --checkpoint "$work/cut" --output "$runs/export_cut"
mkdir "$work/held" && cp "$runs/laptop/config.json" "$work/held/" && touch "$work/held/progress.csv" "$work/held/.lock"
bad "in use by another run" flock "$work/held/.lock" python recipes/train_sac_fae.py --resume "$work/held"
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
