"""Actor and critic factories: keys, bounds, log-probs, shapes, log-std squashing, SACLoss fit."""

import math

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded, Unbounded
from torchrl.envs.utils import ExplorationType, set_exploration_type
from torchrl.objectives import SACLoss

from sacfae.modules import ActorNet, MeasurementEncoder, make_actor, make_critic

LOW = torch.tensor([-0.6, -2.0, -2.0, -1.6])  # docs/DESIGN.md §3 command ranges: asymmetric on purpose
HIGH = torch.tensor([3.0, 2.0, 2.0, 1.6])


def _spec(batch=()):
    shape = (*batch, 4)
    return Bounded(low=LOW.expand(shape), high=HIGH.expand(shape), shape=shape)


def _td(b=16, latent=24, state=9, scale=1.0):
    return TensorDict(
        {
            "latent_detached": scale * torch.randn(b, latent),
            "latent": scale * torch.randn(b, latent),
            "state": scale * torch.randn(b, state),
        },
        [b],
    )


@pytest.mark.parametrize("batch", [(), (8,)], ids=["unbatched-spec", "batched-env-spec"])
def test_actor_actions_in_bounds_and_log_prob_finite(batch):
    torch.manual_seed(0)
    actor = make_actor(24, 9, _spec(batch), hidden=64)
    for scale in (1.0, 1e3):  # also with saturating inputs
        td = actor(_td(scale=scale))
        a = td["action"]
        assert a.shape == (16, 4)
        assert (a >= LOW).all() and (a <= HIGH).all()
        assert torch.isfinite(td["action_log_prob"]).all()
        assert td["action_log_prob"].shape == (16,)
        scale_ = td["scale"]
        assert (scale_ >= math.exp(-10) * 0.999).all() and (scale_ <= math.exp(2) * 1.001).all()


def test_actor_keys_and_deterministic_action():
    actor = make_actor(24, 9, _spec(), latent_key="z", state_key="s", hidden=64, depth=2)
    assert actor.in_keys == ["z", "s"]
    td = TensorDict({"z": torch.randn(5, 24), "s": torch.randn(5, 9)}, [5])
    with set_exploration_type(ExplorationType.DETERMINISTIC):
        a1 = actor(td.clone())["action"]
        a2 = actor(td.clone())["action"]
    assert torch.equal(a1, a2)
    net = actor.module[0].module
    assert isinstance(net, ActorNet)
    torch.testing.assert_close(a1, net.deterministic_action(td["z"], td["s"]), rtol=0, atol=1e-5)
    assert not torch.equal(actor(td.clone())["action"], a1)  # default interaction samples


def test_log_std_is_squashed_into_bounds():
    net = ActorNet(8, 3, LOW, HIGH, hidden=16, depth=1, log_std_bounds=(-10, 2))
    with torch.no_grad():
        net.mlp[-1].weight.zero_()
        net.mlp[-1].bias.copy_(torch.tensor([0.0] * 4 + [-1e4, 1e4, 0.0, 0.5]))
    _, scale = net(torch.zeros(1, 8), torch.zeros(1, 3))
    expected = [-10.0, 2.0, -4.0, -10 + 6 * (math.tanh(0.5) + 1)]  # lo + (hi-lo)(tanh+1)/2
    torch.testing.assert_close(scale.log()[0], torch.tensor(expected), rtol=0, atol=1e-5)


def test_mlp_layout_depth_hidden_silu():
    net = make_critic(384, 9, 4).module
    linears = [m for m in net.mlp.modules() if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [
        (384 + 128 + 4, 1024), (1024, 1024), (1024, 1024), (1024, 1024), (1024, 1)
    ]
    assert sum(isinstance(m, torch.nn.SiLU) for m in net.mlp.modules()) == 4
    assert isinstance(net.measurement, MeasurementEncoder) and net.measurement.feature_dim == 128


def test_critic_output_shape_and_keys():
    critic = make_critic(24, 9, 4, hidden=64, action_key="act")
    assert critic.in_keys == ["latent", "state", "act"]
    td = _td()
    td["act"] = torch.rand(16, 4)
    assert critic(td)["state_action_value"].shape == (16, 1)


@pytest.mark.filterwarnings("ignore:No target network updater")
def test_heads_fit_torchrl_sacloss_twin_q():
    torch.manual_seed(0)
    actor = make_actor(24, 9, _spec(), hidden=32, depth=2)
    critic = make_critic(24, 9, 4, hidden=32, depth=2)
    loss = SACLoss(actor, critic, num_qvalue_nets=2, action_spec=_spec())
    td = _td(b=8)
    td["action"] = torch.rand(8, 4) * (HIGH - LOW) + LOW
    flags = torch.zeros(8, 1, dtype=torch.bool)
    td["next"] = _td(b=8).update({"reward": torch.randn(8, 1), "done": flags, "terminated": flags})
    out = loss(td)
    for k in ("loss_actor", "loss_qvalue", "loss_alpha"):
        assert torch.isfinite(out[k])
    assert loss.qvalue_network_params.shape[0] == 2


def test_bad_specs_and_arguments_raise():
    with pytest.raises(TypeError, match="bounded action spec"):
        make_actor(8, 3, Unbounded(shape=(4,)))
    with pytest.raises(ValueError, match="log_std_bounds"):
        make_actor(8, 3, _spec(), log_std_bounds=(2, -10))
    with pytest.raises(ValueError, match="depth must be a positive int"):
        make_critic(8, 3, 4, depth=0)
    with pytest.raises(ValueError, match=r"expects \(\.\.\., 9\)"):
        MeasurementEncoder(9)(torch.zeros(2, 7))
    assert MeasurementEncoder(9)(torch.zeros(2, 3, 9)).shape == (2, 3, 128)


def test_gradients_reach_every_head_parameter():
    torch.manual_seed(0)
    actor = make_actor(24, 9, _spec(), hidden=32, depth=2)
    critic = make_critic(24, 9, 4, hidden=32, depth=2)
    td = actor(_td(b=8))
    (td["loc"].sum() + td["scale"].sum() + td["action_log_prob"].sum()).backward()
    q = critic(td.detach())["state_action_value"]
    q.sum().backward()
    for module in (actor, critic):
        missing = [n for n, p in module.named_parameters() if p.grad is None or not p.grad.any()]
        assert not missing, f"no gradient reached {missing}"


def test_actor_bounds_are_plain_numbers_when_shared_so_nothing_is_copied_per_call():
    """Found on the GPU: TanhNormal's bound tensors are no module buffers, so CPU tensors were
    copied to the GPU in every actor call (a host sync that also broke CUDA-graph capture)."""
    shared = make_actor(8, 9, Bounded(-1.0, 1.0, shape=(4,)), hidden=16, depth=1, measurement_dim=8)
    assert shared.module[1].distribution_kwargs == {"low": -1.0, "high": 1.0}
    per_dim = make_actor(8, 9, Bounded(torch.tensor([-1.0, 0.0]), torch.tensor([1.0, 2.0]), shape=(2,)),
                         hidden=16, depth=1, measurement_dim=8)
    assert isinstance(per_dim.module[1].distribution_kwargs["low"], torch.Tensor)
