#!/usr/bin/env bash
# One device call: the GPU tests and every benchmark, logs under $OUT (or ./gpu_out).
# Run from the project root on the GPU machine after `. .dwsmall/setup.sh` (see BENCHMARKS.md).
#   bash benchmarks/gpu_suite.sh [tests] [render] [env] [goaldraw] [update] [modules]   (default: all)
set -uo pipefail
out=${OUT:-gpu_out}; mkdir -p "$out"
export PYTHONUNBUFFERED=1
parts=${*:-tests render env goaldraw update modules}
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader | tee "$out/device.txt"
python3 -c "import torch, warp; print('torch', torch.__version__, 'warp', warp.__version__)" | tee -a "$out/device.txt"
for p in $parts; do
  echo "=== $p $(date -u +%T)"
  case $p in
    tests)   timeout 200 python3 -m pytest -q -m gpu -n 0 -p no:cacheprovider 2>&1 | tee "$out/gpu_tests.log" | tail -15 ;;
    render)  timeout 300 python3 recipes/bench_render.py --device cuda --num-envs 1,256,1024,4096 \
               --csv "$out/bench_render.csv" 2>&1 | tee "$out/bench_render.log" ;;
    env)     timeout 200 python3 recipes/bench_env.py --device cuda --sizes 256 1024 4096 --steps 100 --accel bins bvh \
               --no-validate 2>&1 | tee "$out/bench_env.log" ;;
    goaldraw) timeout 200 python3 recipes/bench_goal_draw.py --device cuda --sizes 1024 4096 2>&1 | tee "$out/bench_goal_draw.log"
             timeout 200 python3 recipes/bench_goal_draw.py --device cuda --sizes 4096 --steps 20 --warmup 20 \
               2>&1 | tee -a "$out/bench_goal_draw.log" ;;
    update)  timeout 300 python3 recipes/bench_update.py --device cuda --variants all 2>&1 | tee "$out/bench_update.log" ;;
    modules) timeout 120 python3 recipes/bench_modules.py --device cuda --batch-sizes 1 256 2>&1 | tee "$out/bench_modules.log" ;;
    *) echo "unknown part '$p' (accepted: tests render env goaldraw update modules)"; exit 2 ;;
  esac
done
