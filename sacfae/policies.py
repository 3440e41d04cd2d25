"""The policy interface of evaluation and the non-learned controllers scored beside SAC_FAE.

A *policy* maps a TensorDict holding ``"depth"`` ``(N, 4, H, W)`` and ``"state"`` ``(N, 9)``
(docs/DESIGN.md §3) to one holding ``"action"`` ``(N, 4)`` in ``[-1, 1]``: a TorchRL actor
(``TensorDictModule``), one of the controllers here, or a plain function ``fn(depth, state) ->
action`` wrapped by :func:`from_callable`. A policy that needs the env to be built (its action
spec, its command ranges) is given as a :class:`PolicyFactory`.

The controllers are ``TensorDictModuleBase`` subclasses, so they also work with
``env.rollout`` and TorchRL collectors:

- :class:`RandomPolicy` draws uniform actions from the action spec's box with its own generator.
- :class:`GoalSeekingPolicy` turns toward the goal (from the body-frame goal vector, the first
  three entries of ``"state"``), holds the goal altitude and flies forward; it never looks at the
  depth image, so it has no obstacle avoidance. It is the "what does ignoring the trees give"
  row of the results table; it only flies in the camera's field of view (no blind flight).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase

from .envs.dynamics import DynamicsConfig, command_to_action
from .modules.heads import action_bounds

__all__ = ["Policy", "PolicyFactory", "as_policy", "from_callable", "RandomPolicy", "GoalSeekingPolicy"]


@runtime_checkable
class Policy(Protocol):
    """Anything called on an observation TensorDict that returns it with ``"action"`` written."""

    def __call__(self, tensordict: TensorDictBase) -> TensorDictBase: ...


@dataclass(frozen=True)
class PolicyFactory:
    """A policy built from the env it will fly in: ``build(env) -> policy``, called once per env."""

    name: str
    """The method's name in tables."""
    build: Callable


def from_callable(
    fn: Callable[..., torch.Tensor],
    in_keys: tuple[str, ...] = ("depth", "state"),
    out_key: str = "action",
) -> TensorDictModule:
    """Wrap ``fn(depth, state) -> action`` (plain tensors) as a TensorDict policy."""
    if not callable(fn):
        raise TypeError(f"expected a callable fn(depth, state) -> action, got {type(fn).__name__}")
    return TensorDictModule(fn, in_keys=list(in_keys), out_keys=[out_key])


def as_policy(policy) -> Policy:
    """``policy`` if it is a TensorDict module or a callable ``td -> td``; plain functions of
    ``(depth, state)`` must be wrapped with :func:`from_callable` first."""
    if isinstance(policy, TensorDictModuleBase) or callable(policy):
        return policy
    raise TypeError(
        f"policy must be a TensorDictModule or a callable(tensordict) -> tensordict (wrap a "
        f"fn(depth, state) -> action with sacfae.policies.from_callable); got {type(policy).__name__}"
    )


class RandomPolicy(TensorDictModuleBase):
    """Uniform random actions in the action spec's box, drawn from its own ``torch.Generator``.

    Args:
        action_spec: the env's ``Bounded`` action spec (batched or not).
        generator: the source of every draw; default a fresh generator on the spec's device
            seeded with ``seed`` (never the global RNG, so evaluation stays reproducible).
        seed: seed of the default generator.
    """

    in_keys = ["state"]
    out_keys = ["action"]

    def __init__(self, action_spec, generator: torch.Generator | None = None, seed: int = 0):
        super().__init__()
        low, high = action_bounds(action_spec)
        self.register_buffer("low", low)
        self.register_buffer("high", high)
        if generator is None:
            generator = torch.Generator(device=low.device).manual_seed(seed)
        self.generator = generator

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        shape = tensordict.batch_size + self.low.shape
        u = torch.rand(shape, generator=self.generator, device=self.generator.device)
        u = u.to(self.low.device)
        tensordict.set("action", self.low + u * (self.high - self.low))
        return tensordict


class GoalSeekingPolicy(TensorDictModuleBase):
    """Turn toward the goal, hold its altitude and fly forward; no obstacle avoidance.

    With ``g = state[..., :3]`` the goal in the body frame (FLU) and ``b = atan2(g_y, g_x)`` its
    bearing, the body commands are::

        yaw_rate = clamp(yaw_gain * b, ±yaw_rate_max)
        vx       = min(cruise_speed, approach_gain * |g_xy|) * max(cos b, 0)
        vy       = 0
        vz       = clamp(climb_gain * g_z, ±vz_max)

    i.e. it turns on the spot when the goal is behind and slows down near the goal so it does
    not orbit it. Commands go back to ``[-1, 1]`` through the inverse of the env's action map
    (``sacfae.envs.dynamics.command_to_action`` with the env's ``DynamicsConfig``);
    :meth:`from_env` reads that config from an env. The gains are this controller's own.
    """

    in_keys = ["state"]
    out_keys = ["action"]

    def __init__(self, dynamics: DynamicsConfig, *, cruise_speed: float = 2.0, yaw_gain: float = 2.0,
                 approach_gain: float = 1.0, climb_gain: float = 1.0):
        super().__init__()
        if not isinstance(dynamics, DynamicsConfig):
            raise TypeError(f"dynamics must be a DynamicsConfig, got {type(dynamics).__name__}")
        for name, value in (("cruise_speed", cruise_speed), ("yaw_gain", yaw_gain),
                            ("approach_gain", approach_gain), ("climb_gain", climb_gain)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"GoalSeekingPolicy {name} must be a finite number > 0, got {value!r}")
        self.dynamics = dynamics
        self.cruise_speed = cruise_speed
        self.yaw_gain = yaw_gain
        self.approach_gain = approach_gain
        self.climb_gain = climb_gain
        (self.vx_low, self.vx_high), _, self.vz_max, self.yaw_rate_max = dynamics.command_limits()

    @classmethod
    def from_env(cls, env, **gains) -> "GoalSeekingPolicy":
        """Build with the command map of ``env`` (a ``ForestNavEnv``); ``gains`` as in ``__init__``."""
        return cls(env.config.dynamics, **gains)

    def commands(self, state: torch.Tensor) -> torch.Tensor:
        """Body commands ``(vx, vy, vz, yaw_rate)`` for a batch of ``state (..., 9)`` vectors."""
        if state.shape[-1] < 3:
            raise ValueError(f"state must start with the 3-D body-frame goal vector, got shape {tuple(state.shape)}")
        g = state[..., :3]
        bearing = torch.atan2(g[..., 1], g[..., 0])
        yaw_rate = (self.yaw_gain * bearing).clamp(-self.yaw_rate_max, self.yaw_rate_max)
        dist_xy = torch.linalg.vector_norm(g[..., :2], dim=-1)
        speed = (self.approach_gain * dist_xy).clamp(max=self.cruise_speed)
        vx = (speed * torch.cos(bearing).clamp(min=0.0)).clamp(self.vx_low, self.vx_high)
        vz = (self.climb_gain * g[..., 2]).clamp(-self.vz_max, self.vz_max)
        return torch.stack([vx, torch.zeros_like(vx), vz, yaw_rate], dim=-1)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict.set("action", command_to_action(self.commands(tensordict.get("state")), self.dynamics))
        return tensordict
