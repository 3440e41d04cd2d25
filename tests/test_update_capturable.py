"""An update holds no host-to-device copy and no device-to-host read, so that a CUDA graph can
capture it.

On an H100 the eager update failed CUDA-graph capture with "Cannot copy between CPU and CUDA
tensors during CUDA graph capture": TorchRL's TanhNormal made its number bounds into tensors from
host memory in every actor call. On CPU the same mistake shows as ``aten.lift_fresh`` (a tensor
made from host data) inside the step, and a value read back to the host (a sync, which a graph
cannot hold either) as ``aten._local_scalar_dense``; this test records every op of one update and
fails on either.
"""

import traceback

import torch
from torchrl.modules import TanhNormal

from sacfae.builders import (build_agent, build_env, build_loss, build_optimizer, build_replay,
                             build_target_updater, env_specs)
from sacfae.collect import STORED_KEYS
from sacfae.modules.compat import HOST_READ_OP, TorchDispatchMode
from sacfae.config import make_config
from sacfae.trainer import make_update_step
from sacfae.modules.heads import DeviceTanhNormal


class HostTensors(TorchDispatchMode):
    """Records where tensors are made from host data (``aten.lift_fresh``) or read back to the
    host (``aten._local_scalar_dense``: ``bool(t)``, ``t.item()``)."""

    def __init__(self):
        super().__init__()
        self.sites = []

    def __torch_dispatch__(self, func, types, args=(), kwargs=None):
        if func in (torch.ops.aten.lift_fresh.default, HOST_READ_OP):
            frames = [f for f in traceback.extract_stack()[:-1] if "_python_dispatch" not in f.filename]
            self.sites.append(" <- ".join(f"{f.filename}:{f.lineno}" for f in frames[-3:][::-1]))
        return func(*args, **(kwargs or {}))


def test_an_update_makes_no_tensor_from_host_data_and_reads_nothing_back():
    torch.manual_seed(0)
    cfg = make_config("smoke")
    env = build_env(cfg, "cpu")
    agent = build_agent(cfg, env_specs(env, cfg.model.normalize_state), "cpu")
    loss = build_loss(cfg, agent)
    build_target_updater(cfg, loss)
    step = make_update_step(loss, build_optimizer(cfg, loss))
    replay = build_replay(cfg, "cpu")
    replay.extend(env.rollout(40, break_when_any_done=False).reshape(-1).select(*STORED_KEYS))
    loss.train()
    step(replay.sample())  # first call: lazy initialisation may make constants once
    batch = replay.sample()
    with HostTensors() as rec:
        step(batch)
    assert not rec.sites, rec.sites


def test_device_tanh_normal_is_torchrl_tanh_normal():
    gen = torch.Generator().manual_seed(3)
    loc, scale = torch.randn(64, 4, generator=gen), torch.rand(64, 4, generator=gen) + 0.1
    ours, theirs = DeviceTanhNormal(loc, scale, low=-1.0, high=1.0), TanhNormal(loc, scale, low=-1.0, high=1.0)
    torch.manual_seed(5)
    a = ours.rsample()
    torch.manual_seed(5)
    b = theirs.rsample()
    assert torch.equal(a, b)
    assert torch.equal(ours.log_prob(a), theirs.log_prob(a))
    assert torch.equal(ours.deterministic_sample, theirs.deterministic_sample)
    wide = DeviceTanhNormal(loc, scale, low=-2.0, high=3.0)  # non-trivial bounds: the affine map is kept
    assert torch.equal(wide.deterministic_sample, TanhNormal(loc, scale, low=-2.0, high=3.0).deterministic_sample)
