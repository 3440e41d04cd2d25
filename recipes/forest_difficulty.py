"""Draw the forests' difficulty curve: blind-flight success rate and blocked straight path vs density.

For each forest style (``wild``, the default, and ``sparse``, the forests of earlier releases) and
each density (obstacles per m²; the style's three presets are always included):

- the **blind success rate**: the goal-seeking controller, which never looks at the camera, flown
  on ``--episodes`` seeded episodes by ``sacfae.evaluation.evaluate`` (the episodes of scene
  ``medium`` at seed ``--seed``, flown at each density), with its Wilson 95 % interval;
- the **blocked share** of the straight home -> goal segment at the flight altitude
  (``sacfae.envs.difficulty.blocked_share`` over ``--forests`` seeded forests), and the share of
  straight paths with no blocked point.

Writes ``forest_difficulty.csv`` and ``forest_difficulty.png`` (two panels, shared density axis,
the preset densities marked) into ``--output``. The controller ignores the images, so the camera
renders at a tiny size here (its outcome does not depend on it; evaluation seeds do not either).

    python recipes/forest_difficulty.py --output docs/           # ~5 min on 2 CPU cores
    python recipes/forest_difficulty.py --episodes 20 --forests 10 --densities 0.02,0.1 --output /tmp/d
"""

from __future__ import annotations

import argparse
import csv
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import torch  # noqa: E402

from sacfae.envs.difficulty import blocked_share  # noqa: E402
from sacfae.envs.forest import FOREST_STYLES, PAPER_DENSITIES, ForestConfig, style_densities  # noqa: E402
from sacfae.evaluation import evaluate  # noqa: E402
from sacfae.policies import GoalSeekingPolicy, PolicyFactory  # noqa: E402

DEFAULT_DENSITIES = (0.01, 0.02, 0.04, 0.06, 0.09, 0.12, 0.15, 0.2, 0.25)
COLUMNS = ("style", "density_per_m2", "preset", "episodes", "blind_sr", "blind_sr_low", "blind_sr_high",
           "blind_cr", "blocked_share", "clear_paths", "forests")
TINY_CAMERA = {"camera.width": 8, "camera.height": 6, "camera.noise.variance": 0.0}


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--styles", default="wild,sparse", help="comma-separated forest styles")
    p.add_argument("--densities", default=",".join(map(str, DEFAULT_DENSITIES)),
                   help="comma-separated densities (obstacles per m²) besides each style's presets")
    p.add_argument("--episodes", type=int, default=100, help="blind-flight episodes per density")
    p.add_argument("--forests", type=int, default=100, help="forests per density for the blocked share")
    p.add_argument("--seed", type=int, default=0, help="evaluation seed (episodes) and forest seed")
    p.add_argument("--output", type=Path, required=True, help="folder for the CSV and the PNG")
    args = p.parse_args(argv)
    styles = [s.strip() for s in args.styles.split(",") if s.strip()]
    bad = [s for s in styles if s not in FOREST_STYLES]
    if bad or not styles:
        p.error(f"--styles {args.styles!r}: accepted styles are {', '.join(sorted(FOREST_STYLES))}")
    try:
        densities = sorted({float(d) for d in args.densities.split(",") if d.strip()})
    except ValueError:
        p.error(f"--densities {args.densities!r}: expected comma-separated numbers, e.g. 0.02,0.1")
    if any(not d >= 0 for d in densities):
        p.error(f"--densities {args.densities!r}: densities must be >= 0")
    for name in ("episodes", "forests"):
        if getattr(args, name) < 1:
            p.error(f"--{name} must be >= 1, got {getattr(args, name)}")
    if args.output.exists() and not args.output.is_dir():
        p.error(f"--output {args.output} is a file; give a folder")
    args.styles, args.densities = styles, densities
    return args


def measure(style: str, density: float, preset: str, args) -> dict:
    result = evaluate(PolicyFactory("GoalSeeking", GoalSeekingPolicy.from_env), scenes=["medium"],
                      episodes=args.episodes, seed=args.seed, env_overrides={**TINY_CAMERA, "forest.style": style},
                      record_forests=0, progress=False, densities={"medium": density})
    m = result.metrics["medium"]
    share = blocked_share(ForestConfig(density=density, style=style), forests=args.forests, seed=args.seed)
    return {"style": style, "density_per_m2": density, "preset": preset, "episodes": args.episodes,
            "blind_sr": m.success_rate.value, "blind_sr_low": m.success_rate.low,
            "blind_sr_high": m.success_rate.high, "blind_cr": m.crash_rate.value, **share,
            "forests": args.forests}


def plot(rows: list[dict], path: Path):
    """The two panels; returns the figure (closed, already saved) for tests of its layout."""
    fig, (ax_sr, ax_block) = plt.subplots(1, 2, figsize=(11, 4.8), layout="constrained")
    colours = {"wild": "#2ca02c", "sparse": "#8c564b"}
    for style in dict.fromkeys(r["style"] for r in rows):
        pts = sorted((r for r in rows if r["style"] == style), key=lambda r: r["density_per_m2"])
        x = [r["density_per_m2"] for r in pts]
        c = colours.get(style)
        sr = [r["blind_sr"] for r in pts]
        err = [[s - r["blind_sr_low"] for s, r in zip(sr, pts)], [r["blind_sr_high"] - s for s, r in zip(sr, pts)]]
        ax_sr.errorbar(x, sr, yerr=err, marker="o", ms=4, capsize=3, color=c, label=f"{style} style")
        ax_block.plot(x, [r["blocked_share"] for r in pts], marker="o", ms=4, color=c, label=f"{style}: blocked share")
        ax_block.plot(x, [r["clear_paths"] for r in pts], marker="s", ms=4, ls="--", color=c,
                      label=f"{style}: paths with no blocked point")
        # Preset names: one style's above its points, the other's below, so the two never collide.
        above = style == next(iter(dict.fromkeys(r["style"] for r in rows)))
        for r in pts:
            if r["preset"]:
                ax_sr.annotate(r["preset"], (r["density_per_m2"], r["blind_sr"]), textcoords="offset points",
                               xytext=(5, 6 if above else -12), fontsize=8, color=c)
    bands = ((0.40, 0.60, "simple"), (0.15, 0.30, "medium"), (0.0, 0.10, "complex"))
    for lo, hi, _ in bands:
        ax_sr.axhspan(lo, hi, color="0.85", alpha=0.5, lw=0)
    # The bands' names outside the plot, on a right-hand axis: never over a point or its label.
    names = ax_sr.twinx()
    names.set(ylim=(0, 1), yticks=[(lo + hi) / 2 for lo, hi, _ in bands])
    names.set_yticklabels([f"{name} target" for *_, name in bands], fontsize=7, color="0.4")
    names.tick_params(length=0)
    ax_sr.set(xlabel="density (obstacles per m²)", ylabel="blind success rate (Wilson 95 %)", ylim=(0, 1),
              title="Goal-seeking controller, no camera")
    ax_block.set(xlabel="density (obstacles per m²)", ylabel="share", ylim=(0, 1),
                 title="Straight home→goal path at 2 m (clearance < 0.3 m)")
    # Legends under their plots, not over the curves.
    ax_sr.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=2, frameon=False)
    ax_block.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.15), ncol=2, frameon=False)
    for ax in (ax_sr, ax_block):
        ax.grid(True, lw=0.3)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return fig


def main(argv=None) -> int:
    args = parse_args(argv)
    torch.set_num_threads(1)
    rows = []
    for style in args.styles:
        presets = style_densities(style)
        points = {d: "" for d in args.densities}
        points.update({presets[name]: name for name in PAPER_DENSITIES})
        for density, preset in sorted(points.items()):
            row = measure(style, density, preset, args)
            rows.append(row)
            print(f"{style:6s} {density:.4f}/m² {preset:8s} blind SR {row['blind_sr']:.2f} "
                  f"[{row['blind_sr_low']:.2f}, {row['blind_sr_high']:.2f}]  blocked {row['blocked_share']:.3f}  "
                  f"clear paths {row['clear_paths']:.2f}", flush=True)
    args.output.mkdir(parents=True, exist_ok=True)
    with open(args.output / "forest_difficulty.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    plot(rows, args.output / "forest_difficulty.png")
    print(f"wrote {args.output / 'forest_difficulty.csv'} and {args.output / 'forest_difficulty.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
