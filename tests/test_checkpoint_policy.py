"""Checkpoints: atomic writes, clear errors for corrupt / incompatible files, and load_policy
rebuilding the acting policy in a fresh process (same action for the same input)."""

import subprocess
import sys

import pytest
import torch

from sacfae import checkpoint as ck
from sacfae.checkpoint import CheckpointError, EvalPolicy, load_checkpoint, load_policy, save_checkpoint
from sacfae.config import config_to_dict, make_config
from sacfae.builders import EnvSpecs, build_agent, build_policy

SPECS = EnvSpecs((4, 24, 32), 9, (-1.0,) * 4, (1.0,) * 4)


def write_policy_checkpoint(folder, seed=0):
    cfg = make_config("smoke")
    torch.manual_seed(seed)
    agent = build_agent(cfg, SPECS)
    state = {"config": config_to_dict(cfg), "specs": SPECS.to_dict(),
             "policy": {"encoder": agent.encoder.state_dict(), "actor": agent.actor.state_dict()}}
    save_checkpoint(folder, state)
    return agent


def inputs():
    g = torch.Generator().manual_seed(3)
    return torch.rand(5, *SPECS.depth_shape, generator=g), torch.randn(5, 9, generator=g)


def test_load_policy_in_a_fresh_process_gives_the_same_action(tmp_path):
    agent = write_policy_checkpoint(tmp_path)
    depth, state = inputs()
    expected = EvalPolicy(build_policy(agent), make_config("smoke")).act(depth, state)
    torch.save({"depth": depth, "state": state}, tmp_path / "inputs.pt")
    code = (
        "import sys, torch\n"
        "from sacfae.checkpoint import load_policy\n"
        "p = load_policy(sys.argv[1])\n"
        "x = torch.load(sys.argv[1] + '/inputs.pt')\n"
        "torch.save(p.act(x['depth'], x['state']), sys.argv[1] + '/actions.pt')\n"
        "open(sys.argv[1] + '/warp_loaded.txt', 'w').write(str('warp' in sys.modules))\n"
    )
    subprocess.run([sys.executable, "-c", code, str(tmp_path)], check=True, timeout=120)
    got = torch.load(tmp_path / "actions.pt")
    # a policy needs no simulator: loading and acting import no Warp (the env stack stays unloaded)
    assert (tmp_path / "warp_loaded.txt").read_text() == "False"
    assert got.shape == (5, 4) and bool((got.abs() <= 1).all())
    torch.testing.assert_close(got, expected, rtol=0, atol=1e-6)
    # deterministic: same input, same action; stochastic mode differs
    policy = load_policy(tmp_path)
    torch.testing.assert_close(policy.act(depth, state), got, rtol=0, atol=1e-6)
    assert not torch.allclose(load_policy(tmp_path, deterministic=False).act(depth, state), got)


def test_different_weights_give_different_actions(tmp_path):
    """The fresh-process check above can fail: a checkpoint of other weights acts differently."""
    write_policy_checkpoint(tmp_path / "a", seed=0)
    write_policy_checkpoint(tmp_path / "b", seed=1)
    depth, state = inputs()
    assert not torch.allclose(load_policy(tmp_path / "a").act(depth, state),
                              load_policy(tmp_path / "b").act(depth, state))


def test_atomic_write_keeps_the_old_checkpoint_on_a_crash(tmp_path, monkeypatch):
    save_checkpoint(tmp_path, {"config": {}, "specs": {}, "policy": {}, "counters": {"rounds": 1}})

    def crash(obj, f, *a, **k):
        with open(f, "wb") as fh:
            fh.write(b"partial")
        raise KeyboardInterrupt

    monkeypatch.setattr(ck.torch, "save", crash)
    with pytest.raises(KeyboardInterrupt):
        save_checkpoint(tmp_path, {"config": {}, "specs": {}, "policy": {}, "counters": {"rounds": 2}})
    monkeypatch.undo()
    assert load_checkpoint(tmp_path)["counters"] == {"rounds": 1}
    assert [p.name for p in tmp_path.iterdir()] == ["checkpoint.pt"]  # no temp file left


def test_corrupt_and_incompatible_checkpoints_raise_clear_errors(tmp_path):
    with pytest.raises(CheckpointError, match="no checkpoint"):
        load_checkpoint(tmp_path)
    (tmp_path / "checkpoint.pt").write_bytes(b"\x00garbage")
    with pytest.raises(CheckpointError, match="truncated or corrupt"):
        load_checkpoint(tmp_path)
    torch.save({"weights": torch.zeros(1)}, tmp_path / "checkpoint.pt")
    with pytest.raises(CheckpointError, match="not a sacfae-checkpoint"):
        load_checkpoint(tmp_path)
    torch.save({"format": ck.FORMAT, "format_version": 99}, tmp_path / "checkpoint.pt")
    with pytest.raises(CheckpointError, match="format_version 99"):
        load_checkpoint(tmp_path)
    write_policy_checkpoint(tmp_path)
    payload = torch.load(tmp_path / "checkpoint.pt")
    payload["config"]["model"]["encoder"] = "resnet"
    torch.save(payload, tmp_path / "checkpoint.pt")
    with pytest.raises(CheckpointError, match="incompatible.*resnet"):
        load_policy(tmp_path)
    write_policy_checkpoint(tmp_path)
    payload = torch.load(tmp_path / "checkpoint.pt")
    payload["config"]["model"]["hidden"] = 48  # weights no longer fit the described networks
    torch.save(payload, tmp_path / "checkpoint.pt")
    with pytest.raises(CheckpointError, match="do not fit"):
        load_policy(tmp_path)
