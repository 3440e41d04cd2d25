"""Gymnasium adapters of :class:`sacfae.envs.ForestNavEnv`: ``"sacfae/ForestNav-v0"``.

- :class:`ForestNavGymEnv`: a single-env ``gymnasium.Env`` over ``ForestNavEnv(num_envs=1)``.
  Observation ``Dict(depth=Box(0, 1, (4, 120, 160), float32), state=Box((9,), float32))`` with
  finite state bounds from the env's config (``_state_bound``), action ``Box(-1, 1, (4,), float32)``; ``info`` holds ``reward_terms`` (the named
  reward terms of the step) and, at the end of an episode, ``episode`` (ForestNavEnv's
  statistics). ``render_mode="rgb_array"`` returns the newest depth frame as a grey image.
- :class:`ForestNavVectorEnv`: a ``gymnasium.vector.VectorEnv`` over ``ForestNavEnv(num_envs=N)``
  (one batched simulator, no sub-processes) with Gymnasium's default next-step autoreset: the
  step after an env finished resets it (its action is ignored, reward 0, not done).
  ``infos`` = ``{"reward_terms": {name: (N,)}, "episode": {key: (N,)}, "_episode": done (N,)}``.

Registration (``envs/registration.py``) runs on ``import sacfae.envs``: ``import sacfae.envs``
then ``gymnasium.make("sacfae/ForestNav-v0")``, or the self-importing form
``gymnasium.make("sacfae.envs:sacfae/ForestNav-v0")``; vector form
``gymnasium.make_vec("sacfae/ForestNav-v0", num_envs=N)``. Keyword arguments go to
ForestNavEnv (``device``, ``seed``, ``preset`` and NavConfig sections, e.g.
``forest={"density": "simple"}, task={"max_steps": 200}``).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv

from .depth_codec import depth_to_uint8
from .registration import ENV_ID, register_envs

__all__ = ["ENV_ID", "ForestNavGymEnv", "ForestNavVectorEnv", "register_envs"]


def _single_spaces(env) -> tuple[spaces.Dict, spaces.Box]:
    depth_shape = tuple(env.observation_spec["depth"].shape[1:])
    obs = spaces.Dict({
        "depth": spaces.Box(0.0, 1.0, depth_shape, np.float32),
        "state": spaces.Box(-_state_bound(env.config), _state_bound(env.config), dtype=np.float32),
    })
    act = spaces.Box(-1.0, 1.0, tuple(env.action_spec.shape[1:]), np.float32)
    return obs, act


def _state_bound(config) -> np.ndarray:
    """Finite bounds ``(9,)`` of ``state`` = [goal, velocity, acceleration] in the body frame, with
    a factor 2 of margin: the goal lies within the flight volume's diagonal; the first-order
    response never exceeds the largest command, nor the acceleration its limits."""
    task, dyn, half = config.task, config.dynamics, config.forest.half_extent + config.task.boundary_margin
    goal = 2.0 * float(np.hypot(2 * np.sqrt(2) * half, task.max_altitude))
    (lo, hi), vy, vz, _ = dyn.command_limits()
    speed = 2.0 * float(np.linalg.norm([max(abs(lo), abs(hi)), vy, vz]))
    acc = 2.0 * max(dyn.max_acc_xy, dyn.max_acc_z)
    return np.array([goal] * 3 + [speed] * 3 + [acc] * 3, dtype=np.float32)


def _numpy(t: torch.Tensor) -> np.ndarray:
    # A copy: the env may hand out the same stack tensor on consecutive steps.
    return t.detach().cpu().numpy().copy()


class ForestNavGymEnv(gym.Env):
    """Single-env Gymnasium view of ForestNavEnv (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(self, render_mode: str | None = None, **kwargs):
        from .navigation import ForestNavEnv

        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"render_mode must be None or one of {self.metadata['render_modes']}, got {render_mode!r}")
        if "num_envs" in kwargs:
            raise ValueError("ForestNavGymEnv wraps one env; use gymnasium.make_vec(..., num_envs=N) "
                             "or ForestNavVectorEnv for a batch")
        self.render_mode = render_mode
        self.env = ForestNavEnv(num_envs=1, **kwargs)
        self.observation_space, self.action_space = _single_spaces(self.env)
        self._td = None

    def _obs(self, td) -> dict[str, np.ndarray]:
        return {"depth": _numpy(td["depth"][0]), "state": _numpy(td["state"][0])}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.env.set_seed(seed)
        self._td = self.env.reset()
        return self._obs(self._td), {}

    def step(self, action):
        if self._td is None:
            raise RuntimeError("call reset() before step()")
        action = torch.as_tensor(np.asarray(action, dtype=np.float32), device=self.env.device)
        if action.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {tuple(action.shape)}")
        td = self._td.clone(False)
        td["action"] = action[None]
        out = self.env.step(td)["next"]
        self._td = out
        terminated, truncated = bool(out["terminated"][0, 0]), bool(out["truncated"][0, 0])
        info = {"reward_terms": {k: float(v[0, 0]) for k, v in out["reward_terms"].items()}}
        if terminated or truncated:
            info["episode"] = {k: float(v[0, 0]) for k, v in out["episode"].items()}
        return self._obs(out), float(out["reward"][0, 0]), terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array" or self._td is None:
            return None
        grey = depth_to_uint8(self._td["depth"][0, -1]).cpu().numpy()
        return np.repeat(grey[..., None], 3, axis=-1)

    def close(self):
        self._td = None


class ForestNavVectorEnv(VectorEnv):
    """Batched Gymnasium view of ForestNavEnv(num_envs=N), next-step autoreset."""

    metadata = {"render_modes": [], "autoreset_mode": AutoresetMode.NEXT_STEP}

    def __init__(self, num_envs: int = 1, **kwargs):
        from .navigation import ForestNavEnv

        self.env = ForestNavEnv(num_envs=num_envs, **kwargs)
        self.num_envs = num_envs
        self.single_observation_space, self.single_action_space = _single_spaces(self.env)
        self.observation_space = gym.vector.utils.batch_space(self.single_observation_space, num_envs)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, num_envs)
        self._td = None
        self._autoreset = np.zeros(num_envs, dtype=bool)

    def _obs(self, td) -> dict[str, np.ndarray]:
        return {"depth": _numpy(td["depth"]), "state": _numpy(td["state"])}

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        if seed is not None:
            self.env.set_seed(seed)
        self._td = self.env.reset()
        self._autoreset[:] = False
        return self._obs(self._td), {}

    def step(self, actions):
        if self._td is None:
            raise RuntimeError("call reset() before step()")
        actions = torch.as_tensor(np.asarray(actions, dtype=np.float32), device=self.env.device)
        if actions.shape != self.action_space.shape:
            raise ValueError(f"actions must have shape {self.action_space.shape}, got {tuple(actions.shape)}")
        resetting = torch.as_tensor(self._autoreset, device=self.env.device)
        # Envs that finished last step get a neutral action; their stepped state is reset below.
        actions = torch.where(resetting[:, None], torch.zeros_like(actions), actions)
        td = self._td.clone(False)
        td["action"] = actions
        out = self.env.step(td)["next"]
        rewards = _numpy(out["reward"][:, 0])
        terminated = _numpy(out["terminated"][:, 0])
        truncated = _numpy(out["truncated"][:, 0])
        if self._autoreset.any():
            out = out.clone(False)
            out["_reset"] = resetting[:, None]
            out = self.env.reset(out)
            rewards[self._autoreset] = 0.0
            terminated[self._autoreset] = False
            truncated[self._autoreset] = False
        self._td = out
        done = terminated | truncated
        infos = {
            "reward_terms": {k: _numpy(v[:, 0]) for k, v in out["reward_terms"].items()},
            "episode": {k: _numpy(v[:, 0]) for k, v in out["episode"].items()},
            "_episode": done.copy(),
        }
        self._autoreset = done
        return self._obs(out), rewards, terminated, truncated, infos

    def close_extras(self, **kwargs):
        self._td = None

