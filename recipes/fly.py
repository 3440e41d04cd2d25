"""Fly one ForestNavEnv episode and look at it: a top-down trajectory plot and a depth video.

    python recipes/fly.py --policy goal --density medium --seed 0 --output runs/fly
    python recipes/fly.py --policy random
    python recipes/fly.py --policy checkpoint runs/train/checkpoint --density complex

Policies: ``random`` (uniform actions), ``goal`` (sacfae.policies.GoalSeekingPolicy: turn to the
goal and fly at it, no obstacle avoidance), ``checkpoint PATH`` (a policy saved by the trainer,
rebuilt with ``sacfae.checkpoint.load_policy``). Writes to ``--output``:

    trajectory.png   the forest from above (obstacles crossing the flight altitude dark, lower
                     ones medium, canopies above it light), the path coloured by speed, home, goal
    flight.gif       per camera frame (10 Hz): the top-down view with the drone so far, beside
                     the depth image the policy sees (newest frame of the stack)
    episode.json     the env's episode statistics (("episode", k) at the final step)
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import imageio.v2 as imageio
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from matplotlib.collections import PolyCollection  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

from sacfae.envs import ForestNavEnv  # noqa: E402
from sacfae.policies import GoalSeekingPolicy, RandomPolicy  # noqa: E402
from sacfae.report import footprints  # noqa: E402


def parse_args(argv=None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", nargs="+", default=["goal"], metavar="KIND [PATH]",
                   help="random | goal | checkpoint PATH (default: goal)")
    p.add_argument("--density", default="medium", help="simple | medium | complex, or obstacles per m²")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--output", type=Path, default=Path("runs/fly"))
    p.add_argument("--device", default="cpu")
    p.add_argument("--oracle", action="store_true", help="noise-free depth")
    args = p.parse_args(argv)
    kind = args.policy[0]
    if kind not in ("random", "goal", "checkpoint"):
        p.error(f"--policy must be random, goal or checkpoint PATH; got {kind!r}")
    if kind == "checkpoint" and len(args.policy) != 2:
        p.error("--policy checkpoint needs the path of a checkpoint written by the trainer: "
                "--policy checkpoint PATH")
    if kind != "checkpoint" and len(args.policy) != 1:
        p.error(f"--policy {kind} takes no path")
    try:
        args.density = float(args.density)
    except ValueError:
        pass
    return args


def make_policy(args, env):
    kind = args.policy[0]
    if kind == "random":
        return RandomPolicy(env.action_spec, seed=args.seed)
    if kind == "goal":
        return GoalSeekingPolicy.from_env(env)
    try:
        from sacfae.checkpoint import load_policy
    except ImportError as err:
        raise SystemExit(f"--policy checkpoint needs sacfae.checkpoint.load_policy, which is not "
                         f"available in this install ({err})") from err
    return load_policy(args.policy[1], device=env.device)


def fly(env, policy):
    """One episode; returns the per-step positions, speeds, camera frames and final statistics."""
    td = env.reset()
    positions, speeds = [env.drone.pos[0].cpu().numpy().copy()], [0.0]
    frames = [td["depth"][0, -1].cpu().numpy().copy()]
    frame_steps = [0]
    with torch.no_grad():
        for t in range(1, env.config.max_steps + 1):
            td = policy(td)
            td["action"] = td["action"].clamp(-1.0, 1.0)
            td = env.step(td)["next"]
            positions.append(env.drone.pos[0].cpu().numpy().copy())
            speeds.append(float(env.drone.vel[0].norm()))
            if t % env.config.depth_period == 0 or td["done"].item():
                frames.append(td["depth"][0, -1].cpu().numpy().copy())
                frame_steps.append(t)
            if td["done"].item():
                break
    stats = {k: float(v) for k, v in td["episode"][0].items()}
    return np.array(positions), np.array(speeds), frames, frame_steps, stats


def forest_view(ax, env, goal, altitude):
    """Draw env 0's obstacles from above: dark where they cross the flight altitude, medium below
    it (bushes, rocks, logs), light above it (canopies)."""
    scene = env.scene
    forest = {k: getattr(scene, k)[0].cpu().numpy() for k in ("geom_type", "geom_pos", "geom_rot", "geom_size")}
    tiers = {"below": [], "above": [], "crossing": []}
    for poly, lo, hi in footprints(forest):
        tiers["below" if hi < altitude else "above" if lo > altitude else "crossing"].append(poly)
    for tier, colour in (("above", "#d5e8cc"), ("below", "#9fbf8f"), ("crossing", "#2f4f24")):
        ax.add_collection(PolyCollection(tiers[tier], facecolors=colour, edgecolors="none"))
    ax.add_patch(Circle(goal[:2], env.config.success_radius, color="tab:red", alpha=0.5))
    ax.plot(0, 0, "k^", ms=8)
    lim = env.forest_config.half_extent
    ax.set_xlim(-lim, lim)
    ax.set_ylim(-lim, lim)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def outcome(stats) -> str:
    for k in ("success", "crash", "timeout"):
        if stats[k] > 0.5:
            return k
    return "running"


def main(argv=None) -> None:
    args = parse_args(argv)
    args.output.mkdir(parents=True, exist_ok=True)
    env = ForestNavEnv(num_envs=1, density=args.density, device=args.device, seed=args.seed,
                       preset="oracle" if args.oracle else "paper")
    policy = make_policy(args, env)
    positions, speeds, frames, frame_steps, stats = fly(env, policy)
    goal = env.goal[0].cpu().numpy()
    title = (f"{args.policy[0]} policy, density {args.density}, seed {args.seed}: {outcome(stats)} "
             f"after {stats['length']:.0f} steps, {stats['path_length']:.1f} m, "
             f"max {stats['max_speed']:.1f} m/s")

    fig, ax = plt.subplots(figsize=(7, 7))
    forest_view(ax, env, goal, env.config.altitude)
    sc = ax.scatter(positions[:, 0], positions[:, 1], c=speeds, s=6, cmap="viridis", zorder=3)
    ax.plot(positions[-1, 0], positions[-1, 1], "rx" if stats["crash"] else "ko", ms=9, zorder=4)
    fig.colorbar(sc, ax=ax, shrink=0.7, label="speed [m/s]")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(args.output / "trajectory.png", dpi=120)
    plt.close(fig)

    fig, (ax_map, ax_depth) = plt.subplots(1, 2, figsize=(10, 4.4), gridspec_kw={"width_ratios": [1, 1.2]})
    forest_view(ax_map, env, goal, env.config.altitude)
    path_line, = ax_map.plot([], [], "-", color="tab:blue", lw=1.5)
    dot, = ax_map.plot([], [], "o", color="tab:blue", ms=5)
    image = ax_depth.imshow(frames[0], cmap="magma_r", vmin=0.0, vmax=1.0)
    ax_depth.set_axis_off()
    fig.colorbar(image, ax=ax_depth, shrink=0.8, label=f"depth / far (far = {env.config.far:g} m)")
    writer = imageio.get_writer(args.output / "flight.gif", mode="I",
                                duration=env.config.dt * env.config.depth_period)
    for frame, step in zip(frames, frame_steps):
        path_line.set_data(positions[: step + 1, 0], positions[: step + 1, 1])
        dot.set_data(positions[step : step + 1, 0], positions[step : step + 1, 1])
        image.set_data(frame)
        ax_depth.set_title(f"t = {step * env.config.dt:.1f} s, speed {speeds[step]:.1f} m/s", fontsize=9)
        fig.canvas.draw()
        writer.append_data(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    writer.close()
    plt.close(fig)

    (args.output / "episode.json").write_text(json.dumps({"policy": args.policy, "density": args.density,
                                                          "seed": args.seed, **stats}, indent=2))
    print(title)
    print(f"wrote {args.output / 'trajectory.png'}, {args.output / 'flight.gif'}, {args.output / 'episode.json'}")


if __name__ == "__main__":
    main()
