"""Fly one ForestNavEnv episode and look at it: a top-down trajectory plot and a depth video.

    python recipes/fly.py --policy goal --density medium --seed 0 --output runs/fly
    python recipes/fly.py --policy random
    python recipes/fly.py --policy checkpoint runs/<run> --density complex

Policies: ``random`` (uniform actions), ``goal`` (sacfae.policies.GoalSeekingPolicy: turn to the
goal and fly at it, no obstacle avoidance), ``checkpoint PATH`` (a run folder or checkpoint file
written by the trainer, rebuilt with ``sacfae.checkpoint.load_policy``; the episode is flown with
the env settings the run trained with — image size, goal distance, dynamics — and the forest of
``--density``). The episode is flown by ``sacfae.rollout.fly_wave`` (deterministic actions).
Writes to ``--output`` (created only once the episode has flown):

    trajectory.png   the forest from above (obstacles crossing the flight altitude dark, lower
                     ones medium, canopies above it light), the path coloured by speed, home, goal
    flight.gif       per camera frame (10 Hz): the top-down view with the drone so far, beside
                     the depth image the policy sees (newest frame of the stack, in metres)
    episode.json     the env's episode statistics
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from matplotlib.collections import PolyCollection
from matplotlib.patches import Circle

from sacfae.cli import Parser, check_device, quiet_libraries
from sacfae.envs.config_tree import ConfigError, override
from sacfae.envs.depth_codec import uint8_to_depth
from sacfae.envs.footprint import footprints
from sacfae.envs.navigation import ForestNavEnv
from sacfae.envs.nav_config import NavConfig
from sacfae.plotting import pyplot, show_depth
from sacfae.policies import GoalSeekingPolicy, RandomPolicy
from sacfae.rollout import PolicyError, fly_wave
from sacfae.run_folder import RunFolderError, check_output_folder

POLICIES = ("random", "goal", "checkpoint")
OUTPUTS = ("trajectory.png", "flight.gif", "episode.json")
"""What fly.py writes into ``--output`` (a folder holding anything else is refused)."""
TIER_COLOURS = {"above": "#d5e8cc", "below": "#9fbf8f", "crossing": "#2f4f24"}


def parse_args(argv=None) -> argparse.Namespace:
    p = Parser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", nargs="+", default=["goal"], metavar="KIND [PATH]",
                   help="random | goal | checkpoint PATH (default: goal)")
    p.add_argument("--density", default="medium", help="empty | simple | medium | complex, or obstacles per m²")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--output", type=Path, default=Path("runs/fly"))
    p.add_argument("--device", default="cpu", help="cpu, cuda or cuda:<index>")
    p.add_argument("--oracle", action="store_true", help="noise-free depth")
    p.add_argument("--verbose", action="store_true", help="show Warp's and TorchRL's messages")
    args = p.parse_args(argv)
    quiet_libraries(args.verbose)
    kind = args.policy[0]
    if kind not in POLICIES:
        p.error(f"--policy must be random, goal or checkpoint PATH; got {kind!r}")
    if kind == "checkpoint" and len(args.policy) != 2:
        p.error("--policy checkpoint needs the path of a run folder or checkpoint written by the trainer: "
                "--policy checkpoint PATH")
    if kind != "checkpoint" and len(args.policy) != 1:
        p.error(f"--policy {kind} takes no path")
    if kind == "checkpoint" and not Path(args.policy[1]).exists():
        p.error(f"--policy checkpoint {args.policy[1]}: no such run folder or file")
    if args.seed < 0:
        p.error(f"--seed must be >= 0, got {args.seed}")
    try:  # never into a training run's folder (it must stay resumable) nor one of other files
        check_output_folder(args.output, OUTPUTS)
    except RunFolderError as err:
        p.error(str(err))
    try:
        check_device(args.device)
    except ValueError as err:
        p.error(str(err))
    try:
        args.density = float(args.density)
    except ValueError:
        pass  # a name; the forest config checks it
    try:
        args.policy_obj, args.env_config = _policy_and_env(args)
    except (ConfigError, PolicyError, ValueError, RuntimeError) as err:
        p.error(str(err))
    return args


def _policy_and_env(args):
    """The policy and the env config to fly it in (a run's own settings for a checkpoint)."""
    base = NavConfig()
    policy = None
    if args.policy[0] == "checkpoint":
        from sacfae.checkpoint import CheckpointError, load_policy

        try:
            policy = load_policy(args.policy[1], device=args.device)
        except CheckpointError as err:
            raise ValueError(f"--policy checkpoint: {err}") from None
        base = policy.config.env
    overrides = {"forest.density": args.density, **({"camera.noise.variance": 0.0} if args.oracle else {})}
    return policy, override(base, overrides)


def forest_view(ax, forest, goal, altitude, half_extent, success_radius):
    """Env 0's obstacles from above: dark where they cross the flight altitude, medium below it
    (undergrowth), light above it (canopies)."""
    tiers = {"below": [], "above": [], "crossing": []}
    for poly, lo, hi in footprints(forest):
        tiers["below" if hi < altitude else "above" if lo > altitude else "crossing"].append(poly)
    for tier in ("above", "below", "crossing"):
        ax.add_collection(PolyCollection(tiers[tier], facecolors=TIER_COLOURS[tier], edgecolors="none"))
    ax.add_patch(Circle(goal[:2], success_radius, color="tab:red", alpha=0.5))
    ax.plot(0, 0, "k^", ms=8)
    ax.set_xlim(-half_extent, half_extent)
    ax.set_ylim(-half_extent, half_extent)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")


def legend_handles(altitude: float, crashed: bool):
    """What the marks of ``trajectory.png`` mean: start, end, goal, the obstacle shades."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    return [Line2D([], [], marker="^", color="k", ls="", ms=8, label="start (home)"),
            Line2D([], [], marker="x" if crashed else "o", color="r" if crashed else "k", ls="", ms=9,
                   label="end (crash)" if crashed else "end"),
            Patch(facecolor="tab:red", alpha=0.5, label="goal (success radius)"),
            Patch(facecolor=TIER_COLOURS["crossing"], label=f"obstacle crossing the flight altitude ({altitude:g} m)"),
            Patch(facecolor=TIER_COLOURS["below"], label="obstacle below it (undergrowth)"),
            Patch(facecolor=TIER_COLOURS["above"], label="obstacle above it (canopy)")]


def main(argv=None) -> None:
    args = parse_args(argv)
    env = ForestNavEnv(1, args.env_config, device=args.device, seed=args.seed)
    policy = (args.policy_obj if args.policy_obj is not None
              else RandomPolicy(env.action_spec, seed=args.seed) if args.policy[0] == "random"
              else GoalSeekingPolicy.from_env(env))
    try:
        flight, = fly_wave(env, policy, 1, trajectories=True, depth_slots=[0], forest_slots=[0])
    except PolicyError as err:
        raise SystemExit(f"fly.py: error: {err}") from None
    cfg = env.config
    stats, positions = flight.stats, flight.trajectory
    speeds = np.r_[0.0, np.linalg.norm(np.diff(positions, axis=0), axis=1) / cfg.dynamics.dt]
    title = (f"{args.policy[0]} policy, density {args.density}, seed {args.seed}: {flight.outcome} "
             f"after {stats['length']:.0f} steps, {stats['path_length']:.1f} m, max {stats['max_speed']:.1f} m/s")
    view = (flight.forest, flight.goal, cfg.task.altitude, cfg.forest.half_extent, cfg.task.success_radius)
    plt = pyplot()
    args.output.mkdir(parents=True, exist_ok=True)

    fig, ax = plt.subplots(figsize=(7, 7.6), layout="constrained")
    forest_view(ax, *view)
    sc = ax.scatter(positions[:, 0], positions[:, 1], c=speeds, s=6, cmap="viridis", zorder=3)
    ax.plot(positions[-1, 0], positions[-1, 1], "rx" if stats["crash"] else "ko", ms=9, zorder=4)
    if stats["crash"]:
        ax.annotate(f"crash at z {positions[-1, 2]:.1f} m", positions[-1, :2], textcoords="offset points",
                    xytext=(6, 6), fontsize=8, color="tab:red")
    fig.colorbar(sc, ax=ax, shrink=0.7, label="speed (m/s)")
    ax.legend(handles=legend_handles(cfg.task.altitude, bool(stats["crash"])), loc="upper center",
              bbox_to_anchor=(0.5, -0.08), ncol=3, fontsize=7, frameon=False)  # under the map, not over it
    ax.set_title(title, fontsize=9)
    fig.savefig(args.output / "trajectory.png", dpi=120)
    plt.close(fig)

    # One GIF frame per camera frame (every depth_period control steps), in metres.
    depth_m = uint8_to_depth(flight.depth, cfg.camera.far)
    steps = [t for t in range(len(depth_m)) if (t + 1) % cfg.camera.depth_period == 0] or [len(depth_m) - 1]
    fig, (ax_map, ax_depth) = plt.subplots(1, 2, figsize=(10.5, 4.6), gridspec_kw={"width_ratios": [1, 1.25]},
                                           layout="constrained")
    forest_view(ax_map, *view)
    path_line, = ax_map.plot([], [], "-", color="tab:blue", lw=1.5)
    dot, = ax_map.plot([], [], "o", color="tab:blue", ms=5)
    image = show_depth(ax_depth, depth_m[steps[0]], cfg.camera.near, cfg.camera.far)
    import imageio.v3 as iio

    images = []
    for t in steps:
        path_line.set_data(positions[: t + 2, 0], positions[: t + 2, 1])
        dot.set_data(positions[t + 1: t + 2, 0], positions[t + 1: t + 2, 1])
        image.set_data(depth_m[t])
        ax_depth.set_title(f"t = {(t + 1) * cfg.dynamics.dt:.1f} s, speed {speeds[t + 1]:.1f} m/s", fontsize=9)
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    plt.close(fig)
    iio.imwrite(args.output / "flight.gif", np.stack(images),
                duration=int(round(1000 * cfg.dynamics.dt * cfg.camera.depth_period)), loop=0)

    (args.output / "episode.json").write_text(json.dumps({"policy": args.policy, "density": args.density,
                                                          "seed": args.seed, "outcome": flight.outcome, **stats},
                                                         indent=2))
    print(title)
    print(f"wrote {args.output / 'trajectory.png'}, {args.output / 'flight.gif'}, {args.output / 'episode.json'}")


if __name__ == "__main__":
    main()
