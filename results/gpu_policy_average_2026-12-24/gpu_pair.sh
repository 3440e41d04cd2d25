#!/usr/bin/env bash
# scratch (not committed): policy_average paired with live selection on the GPU. usage: bash gpu_lever.sh train|resume|eval T0
set -u
phase=$1; t0=$2
export PYTHONSAFEPATH=1 PYTHONUNBUFFERED=1
left() { echo $(( ${BUDGET:-570} - ($(date +%s) - t0) )); }
mkdir -p /tmp/gruns /tmp/geval
nvidia-smi --query-gpu=name,memory.total,driver_version --format=csv,noheader > "$OUT/device_$phase.txt"
if [ "$phase" = train ] || [ "$phase" = resume ]; then
  T=$(left); echo "training for up to $T s"
  for s in ${SEEDS:-0 1 2}; do
    if [ -f /tmp/gruns/s$s/summary.json ] && python3 -c "import json,sys; sys.exit(json.load(open('/tmp/gruns/s$s/summary.json'))['interrupted'])"; then continue; fi
    if [ -d /tmp/gruns/s$s ]; then args="--resume /tmp/gruns/s$s"; else
      args="--device cuda --seed $s --set train.policy_average=0.9995 --set train.compile=true --set train.cudagraphs=true --output /tmp/gruns/s$s ${EXTRA:-}"; fi
    ( /usr/bin/time -v timeout -k 30 -s TERM $T python3 gpu_pair.py $args --no-progress ) >> /tmp/gruns/log$s.txt 2>&1 &
  done
  wait
fi
if [ "$phase" = eval ] || [ "$phase" = resume ]; then
  T=$(left); echo "evaluating for up to $T s"
  for s in ${SEEDS:-0 1 2}; do
    [ -f /tmp/gruns/s$s/best_live.pt ] || continue
    for kind in best_policy best_live; do
    [ -f /tmp/geval/s${s}_$kind/metrics.json ] && continue
    ( /usr/bin/time -v timeout -k 10 $T python3 recipes/evaluate.py --checkpoint /tmp/gruns/s$s/$kind.pt --scenes simple,medium,complex \
      --episodes 100 --seed 0 --num-envs 10 --device cpu --threads 2 --videos 0 --plots 0 --no-progress --overwrite --output /tmp/geval/s${s}_$kind ) > /tmp/geval/log${s}_$kind.txt 2>&1 &
    done
  done
  wait
fi
for s in ${SEEDS:-0 1 2}; do echo "== s$s"; tail -4 /tmp/gruns/log$s.txt; python3 -c "
import json; d=json.load(open('/tmp/gruns/s$s/summary.json')); print(d['counters'], d.get('final',{}).get('learned',{}).get('SR'), d.get('final',{}).get('blind',{}).get('SR'))" 2>/dev/null; done
tar czf "$OUT/gpu_lever_$phase.tgz" --exclude='checkpoint*.pt' --exclude='*replay*' --exclude='*.lock' -C /tmp gruns geval 2>/dev/null
ls -la "$OUT"
