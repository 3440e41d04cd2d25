"""The policy interface of evaluation and the non-learned controllers scored beside SAC_FAE.

A *policy* is anything that maps a TensorDict holding ``"depth"`` ``(N, 4, H, W)`` and
``"state"`` ``(N, 9)`` (SPEC §3) to one holding ``"action"`` ``(N, 4)`` in ``[-1, 1]``:
a TorchRL actor (``TensorDictModule``), one of the controllers here, or a plain function
``fn(depth, state) -> action`` wrapped by :func:`from_callable`. :func:`as_policy` accepts all
three, so learned policies and planners are scored by the same :func:`sacfae.evaluation.evaluate`.

The controllers are ``TensorDictModuleBase`` subclasses, so they also work with
``env.rollout`` and TorchRL collectors:

- :class:`RandomPolicy` draws uniform actions from the action spec's box with its own generator.
- :class:`GoalSeekingPolicy` turns toward the goal (from the body-frame goal vector, the first
  three entries of ``"state"``), holds the goal altitude and flies forward; it never looks at the
  depth image, so it has no obstacle avoidance. It is the "what does ignoring the trees give"
  row of the results table; it only flies in the camera's field of view (no blind flight).
"""

from __future__ import annotations

import inspect
import math
from typing import Callable, Protocol, runtime_checkable

import torch
from tensordict import TensorDictBase
from tensordict.nn import TensorDictModule, TensorDictModuleBase

__all__ = ["Policy", "as_policy", "from_callable", "RandomPolicy", "GoalSeekingPolicy"]


@runtime_checkable
class Policy(Protocol):
    """Anything called on an observation TensorDict that returns it with ``"action"`` written."""

    def __call__(self, tensordict: TensorDictBase) -> TensorDictBase: ...


def from_callable(
    fn: Callable[..., torch.Tensor],
    in_keys: tuple[str, ...] = ("depth", "state"),
    out_key: str = "action",
) -> TensorDictModule:
    """Wrap ``fn(depth, state) -> action`` (plain tensors) as a TensorDict policy."""
    if not callable(fn):
        raise TypeError(f"expected a callable fn(depth, state) -> action, got {type(fn).__name__}")
    return TensorDictModule(fn, in_keys=list(in_keys), out_keys=[out_key])


def _required_positional(fn) -> int | None:
    try:
        params = inspect.signature(fn).parameters.values()
    except (TypeError, ValueError):  # builtins without a signature
        return None
    kinds = (inspect.Parameter.POSITIONAL_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    return sum(1 for p in params if p.kind in kinds and p.default is inspect.Parameter.empty)


def as_policy(policy) -> Policy:
    """Return ``policy`` as a TensorDict -> TensorDict policy.

    TensorDict modules are returned unchanged; a callable with two required positional
    parameters is taken as ``fn(depth, state) -> action`` and wrapped; any other callable of one
    argument is taken to map a TensorDict to a TensorDict.
    """
    if isinstance(policy, TensorDictModuleBase):
        return policy
    if not callable(policy):
        raise TypeError(
            f"policy must be a TensorDictModule, a callable(tensordict) -> tensordict or a "
            f"callable(depth, state) -> action; got {type(policy).__name__}"
        )
    n = _required_positional(policy)
    if n == 2:
        return from_callable(policy)
    if n not in (None, 1):
        raise TypeError(
            f"policy callable takes {n} required positional arguments; expected 1 "
            "(tensordict) or 2 (depth, state)"
        )
    return policy


def _bounds(action_spec) -> tuple[torch.Tensor, torch.Tensor]:
    """Per-dimension low/high of a Bounded action spec, reduced to the action dimension."""
    space = getattr(action_spec, "space", None)
    if space is None or not hasattr(space, "low"):
        raise TypeError(f"action_spec must be a torchrl Bounded spec, got {type(action_spec).__name__}")
    low, high = space.low, space.high
    dim = low.shape[-1]
    low, high = low.reshape(-1, dim), high.reshape(-1, dim)
    # A batched env repeats one box per env; keep one row so any batch size can be served.
    if not (torch.equal(low, low[:1].expand_as(low)) and torch.equal(high, high[:1].expand_as(high))):
        raise ValueError("action_spec bounds differ between envs; RandomPolicy needs one box for all")
    return low[0].clone(), high[0].clone()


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
        low, high = _bounds(action_spec)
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
    not orbit it. Commands are mapped back to ``[-1, 1]`` by inverting the env's action map
    (``sacfae.envs.dynamics.action_to_command``: vx affine onto ``k·vx_range``, the others
    ``a·k·max``); :meth:`from_env` reads those bounds from an env.
    """

    in_keys = ["state"]
    out_keys = ["action"]

    def __init__(
        self,
        cruise_speed: float = 2.0,
        yaw_gain: float = 2.0,
        approach_gain: float = 1.0,
        climb_gain: float = 1.0,
        vx_range: tuple[float, float] = (-0.6, 3.0),
        vy_max: float = 2.0,
        vz_max: float = 2.0,
        yaw_rate_max: float = 1.6,
        action_scale: float = 1.0,
    ):
        super().__init__()
        for name, value in (("cruise_speed", cruise_speed), ("yaw_gain", yaw_gain),
                            ("approach_gain", approach_gain), ("climb_gain", climb_gain),
                            ("vy_max", vy_max), ("vz_max", vz_max), ("yaw_rate_max", yaw_rate_max),
                            ("action_scale", action_scale)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"GoalSeekingPolicy {name} must be a finite number > 0, got {value!r}")
        lo, hi = vx_range
        if not lo < hi:
            raise ValueError(f"vx_range must be (low, high) with low < high, got {vx_range!r}")
        self.cruise_speed = cruise_speed
        self.yaw_gain = yaw_gain
        self.approach_gain = approach_gain
        self.climb_gain = climb_gain
        # Physical command limits (k applied), used both to clamp and to normalise.
        k = action_scale
        self.vx_low, self.vx_high = k * lo, k * hi
        self.vy_max, self.vz_max, self.yaw_rate_max = k * vy_max, k * vz_max, k * yaw_rate_max

    @classmethod
    def from_env(cls, env, **kwargs) -> "GoalSeekingPolicy":
        """Build with the command bounds of ``env`` (a ``ForestNavEnv``); ``kwargs`` set the gains."""
        config = getattr(env, "config", None)
        if not hasattr(config, "dynamics_params"):
            raise TypeError(f"{type(env).__name__} has no NavConfig at env.config; pass the bounds explicitly")
        params = config.dynamics_params()
        return cls(vx_range=tuple(params.vx_range), vy_max=params.vy_max, vz_max=params.vz_max,
                   yaw_rate_max=params.yaw_rate_max, action_scale=params.action_scale, **kwargs)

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

    def command_to_action(self, command: torch.Tensor) -> torch.Tensor:
        """Inverse of the env's action map: body commands -> actions in ``[-1, 1]``."""
        vx = 2.0 * (command[..., 0] - self.vx_low) / (self.vx_high - self.vx_low) - 1.0
        action = torch.stack([vx, command[..., 1] / self.vy_max, command[..., 2] / self.vz_max,
                              command[..., 3] / self.yaw_rate_max], dim=-1)
        return action.clamp(-1.0, 1.0)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        tensordict.set("action", self.command_to_action(self.commands(tensordict.get("state"))))
        return tensordict
