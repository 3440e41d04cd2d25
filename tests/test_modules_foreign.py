"""sacfae.modules in another TorchRL project: the two traps of stock TorchRL are closed, and the
package docstring's foreign SAC pipeline runs (and learns its toy task)."""

import re

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded
from torchrl.objectives import SACLoss, SoftUpdate

import sacfae.modules as modules
from sacfae.modules import make_actor, make_critic, make_detach_module, make_encoder_module

FEATURES, STATE, ACTIONS, ENVS = 16, 9, 4, 4


def _batch(b=6):
    g = torch.Generator().manual_seed(0)
    done = torch.zeros(b, 1, dtype=torch.bool)
    return TensorDict({"depth": torch.rand(b, 4, 24, 32, generator=g), "state": torch.randn(b, STATE, generator=g),
                       "action": torch.rand(b, ACTIONS, generator=g) * 2 - 1,
                       "next": {"depth": torch.rand(b, 4, 24, 32, generator=g), "state": torch.randn(b, STATE, generator=g),
                                "reward": torch.randn(b, 1, generator=g), "done": done, "terminated": done.clone()}}, [b])


def test_make_actor_reduces_a_batched_spec_so_auto_target_entropy_is_minus_action_dims():
    batched = Bounded(-1.0, 1.0, shape=(ENVS, ACTIONS))  # what env.action_spec is on a batched env
    actor = make_actor(FEATURES, STATE, batched, hidden=32, depth=1, measurement_dim=8)
    assert tuple(actor.spec["action"].shape) == (ACTIONS,)
    critic = make_critic(FEATURES, STATE, ACTIONS, hidden=32, depth=1, measurement_dim=8)
    loss = SACLoss(actor, critic, num_qvalue_nets=2)
    assert float(loss.target_entropy) == -ACTIONS


def _encoder_grad(encoder) -> float:
    return sum(float(p.grad.abs().sum()) for p in encoder.parameters() if p.grad is not None)


def test_stock_sacloss_forward_with_a_shared_encoder_trains_it_only_through_the_q_loss():
    torch.manual_seed(0)
    encoder = make_encoder_module("fae", (4, 24, 32), FEATURES)
    actor = make_actor(FEATURES, STATE, Bounded(-1.0, 1.0, shape=(ACTIONS,)), hidden=32, depth=1, measurement_dim=8)
    critic = make_critic(FEATURES, STATE, ACTIONS, hidden=32, depth=1, measurement_dim=8)
    loss = SACLoss(actor, critic, num_qvalue_nets=2)
    SoftUpdate(loss, tau=0.005)  # a stock pipeline's target updater (SACLoss warns without one)
    td = _batch()
    encoder(td)
    make_detach_module()(td)
    with torch.no_grad():
        td["next", "latent"] = encoder(td["next"].clone())["latent"]
        td["next", "latent_detached"] = td["next", "latent"]
    out = loss(td)
    out["loss_actor"].backward(retain_graph=True)
    assert _encoder_grad(encoder) == 0.0  # the actor's loss never reaches the shared encoder
    actor_grad = sum(float(p.grad.abs().sum()) for p in loss.actor_network_params.values(True, True)
                     if isinstance(p, torch.Tensor) and p.grad is not None)
    assert actor_grad > 0
    out["loss_qvalue"].backward()
    assert _encoder_grad(encoder) > 0  # the critic's loss does


def test_trained_critic_holds_the_trained_q_head():
    from sacfae.loss import SACFAELoss, TargetUpdater, make_optimizer, total_loss

    torch.manual_seed(0)
    encoder = make_encoder_module("fae", (4, 24, 32), FEATURES)
    actor = make_actor(FEATURES, STATE, Bounded(-1.0, 1.0, shape=(ACTIONS,)), hidden=32, depth=1, measurement_dim=8)
    critic = make_critic(FEATURES, STATE, ACTIONS, hidden=32, depth=1, measurement_dim=8)
    loss = SACFAELoss(encoder, actor, critic, action_spec=actor.spec)
    TargetUpdater(loss, tau_encoder=0.025, tau_qvalue=0.005, interval=2)
    before = {k: v.clone() for k, v in critic.state_dict().items()}
    opt = make_optimizer(loss, lr=3e-4, decoder_weight_decay=1e-7)
    total_loss(loss(_batch())).backward()
    opt.step()
    trained = loss.trained_critic(1)
    assert all(torch.equal(before[k], v) for k, v in critic.state_dict().items())  # never trained
    head = loss.sac.qvalue_network_params[1]
    for name, value in trained.state_dict().items():
        assert torch.equal(value, head.get(tuple(name.split(".")))), name
    td = _batch()
    td["latent"] = encoder(td.clone())["latent"].detach()
    q1 = trained(td.clone())["state_action_value"]
    with head.to_module(loss.sac.qvalue_network):
        q2 = loss.sac.qvalue_network(td.clone())["state_action_value"]
    assert torch.allclose(q1, q2)
    with pytest.raises(ValueError, match="index"):
        loss.trained_critic(2)


def _example_source() -> str:
    doc = modules.__doc__
    match = re.search(r"Example: a foreign TorchRL SAC pipeline.*?::\n\n(.*?)(?:\n\S|\Z)", doc, re.S)
    assert match, "the modules docstring lost its example"
    lines = match.group(1).splitlines()
    return "\n".join(line[4:] for line in lines)


@pytest.mark.integration  # trains a toy task for tens of seconds: its own CI step
def test_the_docstring_example_runs_and_learns_its_toy_task():
    namespace: dict = {}
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # a tiny net: one thread is fastest, and immune to a busy machine
    try:
        exec(compile(_example_source(), "sacfae.modules example", "exec"), namespace)
    finally:
        torch.set_num_threads(threads)
    assert namespace["greedy_return"] > 0.8 * namespace["best_return"], (namespace["greedy_return"],
                                                                           namespace["best_return"])
    assert namespace["random_return"] < 0.3 * namespace["best_return"]
