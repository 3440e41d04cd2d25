"""The kept policy's validation SR against its medium SR on the grid's 100 evaluation episodes, for
every lever run under results/*/a/ (run from the repository root: python results/validation_gap/make.py)."""
import csv
import glob
import json
import os
import statistics as st

rows = []
for summary in sorted(glob.glob("results/*/a/fae_seed*/summary.json")):
    run = os.path.dirname(summary)
    grid, seed = os.path.dirname(run), run.rsplit("seed", 1)[1]
    metrics = os.path.join(grid, f"eval_fae_seed{seed}", "metrics.json")
    if not os.path.exists(metrics):
        continue
    medium = json.load(open(metrics))["scenes"]["medium"]["SR"]["value"]
    kept = json.load(open(summary))["best_eval"]["success_rate"]
    rows.append({"lever": grid.split("/")[1], "seed": int(seed), "kept_validation_sr": round(kept, 4),
                 "evaluation_medium_sr": round(medium, 4), "difference": round(medium - kept, 4)})
out = os.path.dirname(__file__)
with open(os.path.join(out, "pairs.csv"), "w", newline="") as f:
    w = csv.DictWriter(f, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
d = [r["difference"] for r in rows]
x, y = [r["kept_validation_sr"] for r in rows], [r["evaluation_medium_sr"] for r in rows]
corr = st.correlation(x, y)
summary = {"runs": len(rows), "mean_difference": round(st.mean(d), 4), "sd_difference": round(st.stdev(d), 4),
           "runs_below": sum(v < 0 for v in d), "correlation": round(corr, 3)}
json.dump(summary, open(os.path.join(out, "summary.json"), "w"), indent=2)
print(summary)
