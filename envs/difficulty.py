"""How hard a forest is to cross blind: the share of the straight home -> goal path that is blocked.

A point of the path is *blocked* when the scene's clearance there (distance to the nearest
obstacle surface, ``Scene.clearance``) is below the crash distance, so a drone flying the
straight segment at the flight altitude would crash there. :func:`straight_path_blocked` samples
the segment of each env; :func:`blocked_share` draws seeded forests with goals on the goal circle
(as the env does) and averages. ``recipes/forest_difficulty.py`` plots this beside the blind
controller's success rate; a test bounds it for each preset.
"""

from __future__ import annotations

import math

import torch

from .forest_config import ForestConfig

__all__ = ["straight_path_blocked", "blocked_share"]


def straight_path_blocked(scene, home: torch.Tensor, goal: torch.Tensor, safety_distance: float = 0.3,
                          samples: int = 201) -> torch.Tensor:
    """Blocked flags ``(N, samples)`` at evenly spaced points of each env's segment home -> goal.

    ``home`` and ``goal`` are world points ``(N, 3)`` on ``scene``'s device.
    """
    if home.shape != goal.shape or home.shape != (scene.num_envs, 3):
        raise ValueError(f"home and goal must both have shape ({scene.num_envs}, 3), got "
                         f"{tuple(home.shape)} and {tuple(goal.shape)}")
    if not (isinstance(samples, int) and samples >= 2):
        raise ValueError(f"samples must be an int >= 2, got {samples!r}")
    t = torch.linspace(0.0, 1.0, samples, device=home.device)
    flags = [scene.clearance((home + (goal - home) * ti).contiguous()) < safety_distance for ti in t]
    return torch.stack(flags, dim=1)


def blocked_share(config: ForestConfig, forests: int = 100, seed: int = 0, goal_radius: float = 20.0,
                  altitude: float = 2.0, safety_distance: float = 0.3, samples: int = 201) -> dict[str, float]:
    """Mean blocked share of the straight path, and the share of paths with no blocked point.

    ``forests`` forests of ``config`` are drawn from a CPU generator seeded with ``seed``, each
    with a goal at a uniform bearing on the circle of ``goal_radius`` (and its keep-out disc).
    """
    from .scene import Scene

    if not (isinstance(forests, int) and forests >= 1):
        raise ValueError(f"forests must be an int >= 1, got {forests!r}")
    gen = torch.Generator().manual_seed(int(seed))
    bearing = torch.rand(forests, generator=gen) * (2 * math.pi)
    goal_xy = torch.stack([goal_radius * torch.cos(bearing), goal_radius * torch.sin(bearing)], -1)
    from .forest import generate_forest

    scene = Scene.from_geoms(**generate_forest(forests, config, gen, goal_xy=goal_xy))
    z = torch.full((forests, 1), float(altitude))
    home = torch.cat([torch.zeros(forests, 2), z], -1)
    goal = torch.cat([goal_xy, z], -1)
    blocked = straight_path_blocked(scene, home, goal, safety_distance, samples)
    return {"blocked_share": float(blocked.float().mean()),
            "clear_paths": float((~blocked.any(1)).float().mean())}
