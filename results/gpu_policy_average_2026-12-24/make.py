"""Pairs each periodic validation of the moving-average policy (progress.csv, what the trainer
flew with train.policy_average=0.9995) with the live policy's validation at the same moment on
the same 64 episodes (live_evals.csv, written by gpu_pair.py). Writes pairs.csv and summary.json.

    python results/gpu_policy_average_2026-12-24/make.py
"""
import csv
import json
import statistics
from pathlib import Path

HERE = Path(__file__).parent


def main() -> None:
    pairs = []
    for seed in (0, 1, 2):
        folder = HERE / f"seed{seed}"
        average = {int(float(r["train/episodes"])): float(r["eval/success_rate"])
                   for r in csv.DictReader(open(folder / "progress.csv")) if r.get("eval/success_rate")}
        live = {int(row[0]): float(row[1]) for row in csv.reader(open(folder / "live_evals.csv"))}
        pairs += [{"seed": seed, "episodes": e, "live_sr": live[e], "average_sr": average[e],
                   "difference": average[e] - live[e]} for e in sorted(average) if e in live]
    with open(HERE / "pairs.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(pairs[0]))
        writer.writeheader()
        writer.writerows({k: round(v, 4) if isinstance(v, float) else v for k, v in p.items()} for p in pairs)
    diffs = [p["difference"] for p in pairs]
    summary = {"pairs": len(pairs), "mean_live_sr": round(statistics.mean(p["live_sr"] for p in pairs), 4),
               "mean_average_sr": round(statistics.mean(p["average_sr"] for p in pairs), 4),
               "mean_difference": round(statistics.mean(diffs), 4), "sd_difference": round(statistics.stdev(diffs), 4),
               "average_higher": sum(d > 0 for d in diffs), "average_lower": sum(d < 0 for d in diffs),
               "sd_of_live_sr": round(statistics.stdev(p["live_sr"] for p in pairs), 4),
               "sd_of_average_sr": round(statistics.stdev(p["average_sr"] for p in pairs), 4),
               "worst_live_sr_after_500": min(p["live_sr"] for p in pairs if p["episodes"] >= 500),
               "worst_average_sr_after_500": min(p["average_sr"] for p in pairs if p["episodes"] >= 500)}
    (HERE / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2))


if __name__ == "__main__":
    main()
