"""Deployment export: ONNX and TorchScript policies give the eager deterministic action."""

import importlib.util
import warnings

import pytest
import torch
from tensordict import TensorDict
from torchrl.data import Bounded
from torchrl.envs.utils import ExplorationType, set_exploration_type

from sacfae.modules import make_actor, make_detach_module, make_encoder_module
from sacfae.modules.export import DeterministicPolicy, export_policy, load_exported

IN_SHAPE = (4, 120, 160)  # the real observation, so the check covers the deployed shapes


@pytest.fixture(scope="module")
def agent():
    torch.manual_seed(0)
    spec = Bounded(low=torch.tensor([-0.6, -2, -2, -1.6]), high=torch.tensor([3.0, 2, 2, 1.6]),
                   shape=(4,))
    encoder = make_encoder_module("fae", IN_SHAPE)
    actor = make_actor(encoder.module.net.feature_dim, 9, spec, hidden=256)
    # a few train-mode passes so BatchNorm has non-trivial running statistics
    with torch.no_grad():
        for _ in range(3):
            encoder(TensorDict({"depth": torch.rand(8, *IN_SHAPE)}, [8]))
    return encoder, actor


def _eager_action(encoder, actor, depth, state):
    encoder.eval()
    td = TensorDict({"depth": depth, "state": state}, [depth.shape[0]])
    with torch.no_grad(), set_exploration_type(ExplorationType.DETERMINISTIC):
        encoder(td)
        make_detach_module()(td)
        actor(td)
    encoder.train()
    return td["action"]


HAVE_ONNX = all(importlib.util.find_spec(m) is not None for m in ("onnx", "onnxruntime"))
ONNX = pytest.param(".onnx", marks=pytest.mark.skipif(not HAVE_ONNX, reason='needs the export extra: pip install -e ".[export]"'))


@pytest.mark.parametrize("suffix", [ONNX, ".pt"])
def test_exported_policy_matches_eager(agent, tmp_path, suffix):
    encoder, actor = agent
    depth, state = torch.rand(3, *IN_SHAPE), torch.randn(3, 9)
    expected = _eager_action(encoder, actor, depth, state)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the tracing exporters announce their deprecation
        path = export_policy(encoder, actor, tmp_path / f"policy{suffix}")
        policy = load_exported(path, threads=1)
    torch.testing.assert_close(policy(depth, state), expected, rtol=0, atol=1e-5)
    # batch size is dynamic: one observation at a time, as on the drone
    torch.testing.assert_close(policy(depth[:1], state[:1]), expected[:1], rtol=0, atol=1e-5)
    assert encoder.training, "exporting must not switch the training encoder to eval"


def test_deterministic_policy_is_a_frozen_copy(agent):
    encoder, actor = agent
    policy = DeterministicPolicy(encoder, actor)
    policy.train()
    assert not policy.training and not policy.encoder.training
    assert policy.encoder is not encoder.module.net
    assert (policy.in_shape, policy.state_dim, policy.action_dim) == (IN_SHAPE, 9, 4)


def test_export_rejects_unknown_format(agent, tmp_path):
    with pytest.raises(ValueError, match="cannot tell the export format"):
        export_policy(*agent, tmp_path / "policy.bin")
    with pytest.raises(TypeError, match="ActorNet"):
        DeterministicPolicy(agent[0], torch.nn.Linear(2, 2))


def test_exported_policy_refuses_integer_depth(agent, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        policy = load_exported(export_policy(*agent, tmp_path / "policy.pt"))
    depth = (torch.rand(1, *IN_SHAPE) * 255).to(torch.uint8)
    with pytest.raises(ValueError, match=r"depth is torch.uint8.*float\(\) / 255"):
        policy(depth, torch.zeros(1, 9))


@pytest.mark.skipif(HAVE_ONNX, reason="checks the message shown when the export extra is missing")
def test_onnx_export_without_onnx_says_what_to_install(agent, tmp_path):
    with pytest.raises(ModuleNotFoundError, match=r"pip install -e \"\.\[export\]\""):
        export_policy(*agent, tmp_path / "policy.onnx")
    assert not (tmp_path / "policy.onnx").exists()
