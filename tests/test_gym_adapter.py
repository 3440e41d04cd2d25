"""Gymnasium adapters (envs/gym_adapter.py): registration, check_env, vector autoreset."""

import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from sacfae.envs.gym_adapter import ENV_ID, ForestNavGymEnv, ForestNavVectorEnv, register_envs


def test_register_is_idempotent_and_cheap():
    register_envs()
    register_envs()
    spec = gym.spec(ENV_ID)
    assert spec.entry_point.endswith(":ForestNavGymEnv")
    assert spec.vector_entry_point.endswith(":ForestNavVectorEnv")


def test_single_env_passes_gymnasium_check_env():
    env = gym.make(ENV_ID, forest={"density": "simple"}, task={"max_steps": 50})
    check_env(env.unwrapped)
    obs, _ = env.reset(seed=3)
    assert obs["depth"].shape == (4, 120, 160) and obs["depth"].dtype == np.float32
    assert obs["state"].shape == (9,)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert set(info["reward_terms"]) == {"progress", "time", "blind", "goal", "crash"}
    assert np.isclose(reward, sum(info["reward_terms"].values()), atol=1e-5)
    frame = ForestNavGymEnv(render_mode="rgb_array", forest={"density": 0.0})
    frame.reset(seed=0)
    assert frame.render().shape == (120, 160, 3)


def test_self_importing_id_form():
    env = gym.make("sacfae.envs:" + ENV_ID, forest={"density": 0.0})
    assert isinstance(env.unwrapped, ForestNavGymEnv)


def test_importing_the_package_registers_without_heavy_imports():
    # A fresh interpreter: `import sacfae.envs` alone registers the id, and imports neither torch
    # nor Warp to do so; gymnasium.make then builds the env.
    code = (
        "import sys, gymnasium as gym, sacfae.envs\n"
        "assert 'sacfae/ForestNav-v0' in gym.registry\n"
        "assert 'torch' not in sys.modules and 'warp' not in sys.modules, sorted(sys.modules)\n"
        "env = gym.make('sacfae/ForestNav-v0', forest={'density': 0.0}, task={'max_steps': 5})\n"
        "obs, _ = env.reset(seed=0)\n"
        "assert obs['depth'].shape == (4, 120, 160)\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=300)


def test_single_env_rejects_num_envs():
    with pytest.raises(ValueError, match="make_vec"):
        ForestNavGymEnv(num_envs=2)


def test_vector_env_next_step_autoreset():
    envs = gym.make_vec(ENV_ID, num_envs=3, forest={"density": 0.0}, task={"max_steps": 2}, preset="oracle")
    assert isinstance(envs, ForestNavVectorEnv)
    obs, _ = envs.reset(seed=0)
    assert obs["depth"].shape == (3, 4, 120, 160) and obs["state"].shape == (3, 9)
    hover = np.zeros((3, 4), np.float32)
    hover[:, 0] = -1.0 + 2.0 * 0.6 / 3.6
    envs.step(hover)
    obs, rewards, term, trunc, infos = envs.step(hover)
    assert trunc.all() and not term.any() and infos["_episode"].all()
    np.testing.assert_allclose(infos["episode"]["length"], 2.0)
    # Next step: every env restarts at home; reward 0 and not done.
    obs, rewards, term, trunc, infos = envs.step(hover)
    assert not (term | trunc).any() and (rewards == 0).all()
    np.testing.assert_allclose(infos["episode"]["length"], 0.0)
    np.testing.assert_allclose(np.linalg.norm(obs["state"][:, :3], axis=1), 20.0, rtol=1e-5)


def test_render_rounds_depth_to_uint8_like_every_other_consumer():
    frame = ForestNavGymEnv(render_mode="rgb_array", forest={"density": 0.0})
    obs, _ = frame.reset(seed=0)
    grey = frame.render()[..., 0]
    scaled = np.clip(obs["depth"][-1], 0.0, 1.0) * np.float32(255.0)
    np.testing.assert_array_equal(grey, np.round(scaled).astype(np.uint8))
    assert (np.floor(scaled) != np.round(scaled)).any()  # truncation would have differed here
