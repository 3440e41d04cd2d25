"""Gradient routing of SACFAELoss (docs/DESIGN.md §8.5, paper §3.3): each loss term, backpropagated alone,
reaches exactly its parameter groups. Also: soft-update rates, the target encoder, the decoder's
weight decay group. Small inputs and nets from the project's own factories."""

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded

from sacfae.loss import LOSS_KEYS, SACFAELoss, TargetUpdater, make_optimizer, set_learning_rate, total_loss
from sacfae.modules import factories as mf
from sacfae.modules.heads import make_actor, make_critic

IN_SHAPE = (4, 16, 24)
STATE_DIM, ACTION_DIM, FEATURES = 9, 4, 16


def build(name="fae"):
    torch.manual_seed(0)
    spec = Bounded(-1.0, 1.0, (ACTION_DIM,))
    encoder = mf.make_encoder_module(name, IN_SHAPE, FEATURES, **({"stages": 2} if name == "fae" else {}))
    decoder = mf.make_decoder_module(name, IN_SHAPE, FEATURES, **({"stages": 2} if name == "fae" else {}))
    actor = make_actor(FEATURES, STATE_DIM, spec, hidden=32, depth=2, measurement_dim=8)
    critic = make_critic(FEATURES, STATE_DIM, ACTION_DIM, hidden=32, depth=2, measurement_dim=8)
    loss = SACFAELoss(encoder, actor, critic, decoder, action_spec=spec)
    # SACLoss expects a target updater before its first call (it warns otherwise).
    loss.updater = TargetUpdater(loss, tau_encoder=0.025, tau_qvalue=0.005, interval=2)
    return loss


def batch(b=8):
    g = torch.Generator().manual_seed(1)
    return TensorDict({
        "depth": torch.rand(b, *IN_SHAPE, generator=g),
        "state": torch.randn(b, STATE_DIM, generator=g),
        "action": torch.rand(b, ACTION_DIM, generator=g) * 2 - 1,
        "next": {
            "depth": torch.rand(b, *IN_SHAPE, generator=g),
            "state": torch.randn(b, STATE_DIM, generator=g),
            "reward": torch.randn(b, 1, generator=g),
            "done": torch.zeros(b, 1, dtype=torch.bool),
            "terminated": torch.zeros(b, 1, dtype=torch.bool),
        },
    }, [b])


def grad_groups(loss, term):
    loss.zero_grad(set_to_none=True)
    for p in loss.sac.parameters():
        p.grad = None
    out = loss(batch())
    out[term].backward()
    got = set()
    for name, params in loss.parameter_groups().items():
        if any(p.grad is not None and p.grad.abs().sum() > 0 for p in params):
            got.add(name)
    target_params = list(loss.target_encoder.parameters()) + list(
        loss.sac.target_qvalue_network_params.values(True, True))
    assert all(p.grad is None for p in target_params), "a target network received gradient"
    return got


EXPECTED = {
    "loss_actor": {"actor"},
    "loss_qvalue": {"critic", "encoder"},
    "loss_reconstruction": {"encoder", "decoder"},
    "loss_alpha": {"alpha"},
}


@pytest.mark.parametrize("term", sorted(EXPECTED))
def test_each_term_reaches_only_its_groups(term):
    assert grad_groups(build("fae"), term) == EXPECTED[term]


def test_cnn_has_no_reconstruction_and_same_routing():
    loss = build("cnn")
    assert loss.decoder is None and loss.parameter_groups()["decoder"] == []
    assert grad_groups(loss, "loss_actor") == {"actor"}
    assert grad_groups(loss, "loss_qvalue") == {"critic", "encoder"}
    assert float(loss(batch())["loss_reconstruction"]) == 0.0


def test_actor_loss_would_reach_encoder_without_the_shield():
    """The routing test can fail: with the critic's shield off, feeding SACLoss's actor loss the
    live latent (what a naive ``SACLoss.forward`` does) leaks gradient into the encoder; with the
    shield (the default) the same call leaves the encoder alone."""
    for shield, leaks in ((False, True), (True, False)):
        torch.manual_seed(0)
        spec = Bounded(-1.0, 1.0, (ACTION_DIM,))
        encoder = mf.make_encoder_module("fae", IN_SHAPE, FEATURES, stages=2)
        actor = make_actor(FEATURES, STATE_DIM, spec, hidden=32, depth=2, measurement_dim=8)
        critic = make_critic(FEATURES, STATE_DIM, ACTION_DIM, hidden=32, depth=2, measurement_dim=8,
                             shield_encoder=shield)
        loss = SACFAELoss(encoder, actor, critic, action_spec=spec)
        TargetUpdater(loss, tau_encoder=0.025, tau_qvalue=0.005, interval=2)
        td = loss.encode(batch())
        loss_actor, _ = loss.sac.actor_loss(td)
        loss_actor.backward()
        reached = any(p.grad is not None and p.grad.abs().sum() > 0 for p in loss.encoder.parameters())
        assert reached == leaks, shield


def test_groups_are_disjoint_and_cover_every_trainable_parameter():
    loss = build("rae")
    groups = loss.parameter_groups()
    ids = [id(p) for ps in groups.values() for p in ps]
    assert len(ids) == len(set(ids))
    trainable = {id(p) for p in loss.parameters() if p.requires_grad}
    assert trainable == set(ids)
    total_loss(loss(batch())).backward()  # all four terms together: no error, finite
    assert all(k in loss(batch()).keys() for k in LOSS_KEYS)


def test_soft_update_rates_and_interval():
    loss = build("fae")
    updater = TargetUpdater(loss, tau_encoder=0.025, tau_qvalue=0.005, interval=2)
    enc = dict(loss.encoder.named_parameters())
    tgt = dict(loss.target_encoder.named_parameters())
    with torch.no_grad():  # move the online nets away from their targets
        for p in enc.values():
            p.add_(1.0)
        for p in loss.sac.qvalue_network_params.values(True, True):
            p.add_(1.0)
    before_enc = {k: v.clone() for k, v in tgt.items()}
    q_src = loss.sac.qvalue_network_params.clone()
    q_before = loss.sac.target_qvalue_network_params.clone()
    assert updater.step() is False  # first call: no update (every 2)
    assert all(torch.equal(tgt[k], before_enc[k]) for k in tgt)
    assert updater.step() is True
    for k in tgt:
        torch.testing.assert_close(tgt[k], before_enc[k] + 0.025 * (enc[k] - before_enc[k]))
    q_after = loss.sac.target_qvalue_network_params
    for key, value in q_after.items(True, True):
        torch.testing.assert_close(value, q_before[key] + 0.005 * (q_src[key] - q_before[key]))


def test_batchnorm_statistics_follow_the_encoder():
    loss = build("fae")
    updater = TargetUpdater(loss, tau_encoder=0.025, tau_qvalue=0.005, interval=1)
    loss.encoder(TensorDict({"depth": torch.rand(8, *IN_SHAPE) + 3.0}, [8]))  # shift running mean
    bn_src = {k: b.clone() for k, b in loss.encoder.named_buffers() if b.is_floating_point()}
    bn_tgt = {k: b.clone() for k, b in loss.target_encoder.named_buffers() if b.is_floating_point()}
    assert bn_src, "the FAE encoder has BatchNorm buffers"
    updater.step()
    for k, b in loss.target_encoder.named_buffers():
        if b.is_floating_point():
            torch.testing.assert_close(b, bn_tgt[k] + 0.025 * (bn_src[k] - bn_tgt[k]))


def test_optimizer_decoder_weight_decay_only():
    loss = build("fae")
    opt = make_optimizer(loss, lr=3e-4, decoder_weight_decay=1e-7)
    decay = {g["name"]: g["weight_decay"] for g in opt.param_groups}
    assert decay == {"encoder": 0, "actor": 0, "critic": 0, "alpha": 0, "decoder": 1e-7}
    assert all(g["lr"] == 3e-4 for g in opt.param_groups)


def test_optimizer_takes_a_rate_per_group_and_names_a_missing_one():
    loss = build("fae")
    rates = {"encoder": 2e-3, "critic": 2e-3, "actor": 1e-3, "decoder": 1e-3, "alpha": 1e-4}
    opt = make_optimizer(loss, lr=rates, decoder_weight_decay=1e-7)
    assert {g["name"]: g["lr"] for g in opt.param_groups} == rates
    set_learning_rate(opt, {k: v / 2 for k, v in rates.items()})
    assert {g["name"]: g["lr"] for g in opt.param_groups} == {k: v / 2 for k, v in rates.items()}
    with pytest.raises(ValueError, match="no learning rate for parameter group 'decoder'"):
        make_optimizer(loss, lr={k: v for k, v in rates.items() if k != "decoder"}, decoder_weight_decay=1e-7)


def test_one_update_changes_the_policy_and_keeps_targets():
    loss = build("fae")
    updater = TargetUpdater(loss, tau_encoder=0.025, tau_qvalue=0.005, interval=2)
    opt = make_optimizer(loss, lr=3e-4, decoder_weight_decay=1e-7)
    actor_before = [p.clone() for p in loss.parameter_groups()["actor"]]
    tgt_before = [p.clone() for p in loss.target_encoder.parameters()]
    opt.zero_grad()
    total_loss(loss(batch())).backward()
    opt.step()
    updater.step()  # first of 2: target untouched
    assert any(not torch.equal(a, b) for a, b in zip(actor_before, loss.parameter_groups()["actor"]))
    assert all(torch.equal(a, b) for a, b in zip(tgt_before, loss.target_encoder.parameters()))


def test_rejects_actor_reading_the_critic_latent():
    spec = Bounded(-1.0, 1.0, (ACTION_DIM,))
    encoder = mf.make_encoder_module("cnn", IN_SHAPE, FEATURES)
    actor = make_actor(FEATURES, STATE_DIM, spec, latent_key="latent", hidden=8, depth=1)
    critic = make_critic(FEATURES, STATE_DIM, ACTION_DIM, hidden=8, depth=1)
    with pytest.raises(ValueError, match="latent_detached"):
        SACFAELoss(encoder, actor, critic, None, action_spec=spec)
