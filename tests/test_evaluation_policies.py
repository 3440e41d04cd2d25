"""The policy interface and the non-learned controllers (sacfae.policies)."""

import math

import pytest
import torch
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.data import Bounded

from sacfae.envs.dynamics import DynamicsConfig, action_to_command
from sacfae.envs.nav_config import NavConfig
from sacfae.policies import GoalSeekingPolicy, Policy, RandomPolicy, as_policy, from_callable


def _obs(goal_body, n=None):
    goal_body = torch.as_tensor(goal_body, dtype=torch.float32).reshape(-1, 3)
    n = goal_body.shape[0]
    state = torch.zeros(n, 9)
    state[:, :3] = goal_body
    return TensorDict(depth=torch.ones(n, 4, 6, 8), state=state, batch_size=[n])


def test_random_policy_in_bounds_and_reproducible():
    spec = Bounded(low=torch.tensor([-1.0, -0.5, 0.0, -2.0]), high=torch.tensor([1.0, 0.5, 0.1, 2.0]),
                   shape=(4,))
    a = RandomPolicy(spec, torch.Generator().manual_seed(3))(_obs(torch.zeros(500, 3)))["action"]
    b = RandomPolicy(spec, torch.Generator().manual_seed(3))(_obs(torch.zeros(500, 3)))["action"]
    c = RandomPolicy(spec, seed=4)(_obs(torch.zeros(500, 3)))["action"]
    assert a.shape == (500, 4)
    assert torch.equal(a, b) and not torch.equal(a, c)
    assert (a >= spec.space.low).all() and (a <= spec.space.high).all()
    # The whole box is used, not a corner of it.
    assert (a.amax(0) - a.amin(0) > 0.9 * (spec.space.high - spec.space.low)).all()


def test_random_policy_accepts_a_batched_env_spec():
    spec = Bounded(-1.0, 1.0, shape=(7, 4))
    out = RandomPolicy(spec)(_obs(torch.zeros(7, 3)))["action"]
    assert out.shape == (7, 4) and out.abs().max() <= 1.0
    with pytest.raises(TypeError, match="Bounded"):
        RandomPolicy("not a spec")


def test_goal_seeking_commands():
    policy = GoalSeekingPolicy(DynamicsConfig(), cruise_speed=2.0)
    ahead, left, behind, above, near = policy.commands(
        _obs([[20.0, 0, 0], [0, 5.0, 0], [-5.0, 0, 0], [20.0, 0, 1.5], [0.5, 0, 0]])["state"])
    assert ahead.tolist() == pytest.approx([2.0, 0.0, 0.0, 0.0])
    assert left[3] == pytest.approx(1.6) and left[0] == pytest.approx(0.0, abs=1e-6)  # turn left on the spot
    assert behind[0] == 0.0 and abs(behind[3]) == pytest.approx(1.6)
    assert above[2] == pytest.approx(1.5) and above[0] == pytest.approx(2.0)
    assert near[0] == pytest.approx(0.5)  # slows down near the goal
    assert (policy.commands(_obs([[3.0, 3.0, 0]])["state"])[0, 1] == 0).all()  # never sideways


def test_goal_seeking_action_inverts_the_env_action_map():
    params = DynamicsConfig(action_scale=0.8)
    policy = GoalSeekingPolicy(params)
    td = policy(_obs([[20.0, 0, 0], [0.3, 4.0, -0.7], [-5.0, -1.0, 0.2]]))
    action = td["action"]
    assert action.abs().max() <= 1.0
    command = action_to_command(action, params)
    expected = policy.commands(td["state"])
    torch.testing.assert_close(command, expected, atol=1e-5, rtol=0)


def test_goal_seeking_from_env_reads_the_env_config():
    class FakeEnv:
        config = NavConfig(dynamics=DynamicsConfig(yaw_rate_max=1.0, vx_range=(-0.3, 2.0)))

    policy = GoalSeekingPolicy.from_env(FakeEnv(), cruise_speed=1.5)
    assert policy.yaw_rate_max == 1.0 and (policy.vx_low, policy.vx_high) == (-0.3, 2.0)
    assert policy.cruise_speed == 1.5
    with pytest.raises(TypeError, match="DynamicsConfig"):
        GoalSeekingPolicy("not a config")
    with pytest.raises(ValueError, match="cruise_speed must be a finite number > 0"):
        GoalSeekingPolicy(DynamicsConfig(), cruise_speed=0.0)
    with pytest.raises(ValueError, match="vx_range"):
        DynamicsConfig(vx_range=(1.0, 1.0))


def test_plain_functions_are_wrapped_explicitly():
    def fn(depth, state):
        return torch.tanh(state[:, :4]) * depth.mean((1, 2, 3))[:, None]

    wrapped = from_callable(fn)
    assert isinstance(wrapped, TensorDictModule)
    out = wrapped(_obs([[1.0, 2.0, 3.0]]))
    torch.testing.assert_close(out["action"], torch.tanh(torch.tensor([[1.0, 2.0, 3.0, 0.0]])))
    module = from_callable(fn)
    assert as_policy(module) is module

    def td_policy(td):
        return td.set("action", torch.zeros(td.shape[0], 4))

    assert as_policy(td_policy) is td_policy
    goal = GoalSeekingPolicy(DynamicsConfig())
    assert isinstance(goal, Policy)
    with pytest.raises(TypeError, match="policy must be.*from_callable"):
        as_policy(42)
    assert math.isfinite(float(as_policy(goal)(_obs([[1.0, 1.0, 0.0]]))["action"].sum()))
