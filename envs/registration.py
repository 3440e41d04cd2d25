"""Gymnasium registration of ``sacfae/ForestNav-v0``, run by ``import sacfae.envs``.

Only strings are registered (entry points are resolved by Gymnasium at ``make`` time), so this
imports nothing heavier than Gymnasium itself: no torch, no Warp, no scene. Gymnasium 1.4 no
longer loads ``gymnasium.envs`` plugin entry points, hence registration on import.
"""

from __future__ import annotations

ENV_ID = "sacfae/ForestNav-v0"


def register_envs() -> None:
    """Register ``sacfae/ForestNav-v0`` (single and vector entry points); safe to call twice."""
    import gymnasium as gym

    if ENV_ID in gym.registry:
        return
    gym.register(
        id=ENV_ID,
        entry_point="sacfae.envs.gym_adapter:ForestNavGymEnv",
        vector_entry_point="sacfae.envs.gym_adapter:ForestNavVectorEnv",
    )
