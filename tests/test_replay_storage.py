"""Replay layout: measured bytes per transition, storage dtype, quantisation error bounds."""

import pytest
import torch
from tensordict import TensorDict

from sacfae.replay import bytes_per_transition, make_replay

SHAPE = (4, 12, 16)


def transitions(n, seed=0):
    g = torch.Generator().manual_seed(seed)
    return TensorDict({
        "depth": torch.rand(n, *SHAPE, generator=g),
        "state": torch.randn(n, 9, generator=g),
        "action": torch.rand(n, 4, generator=g) * 2 - 1,
        "next": {"depth": torch.rand(n, *SHAPE, generator=g), "state": torch.randn(n, 9, generator=g),
                 "reward": torch.randn(n, 1, generator=g),
                 "done": torch.zeros(n, 1, dtype=torch.bool),
                 "terminated": torch.zeros(n, 1, dtype=torch.bool)},
    }, [n])


@pytest.mark.parametrize("dtype,pixel_bytes,tol", [("uint8", 1, 0.5 / 255 + 1e-7),
                                                    ("float16", 2, 2.0 ** -12),
                                                    ("float32", 4, 0.0)])
def test_storage_dtype_bytes_and_exactness(dtype, pixel_bytes, tol):
    rb = make_replay(capacity=32, batch_size=32, depth_dtype=dtype)
    data = transitions(32)
    rb.extend(data)
    stored = rb.storage.get(slice(0, 32))  # raw storage: the transform is not applied
    assert stored["depth"].dtype == getattr(torch, dtype)
    assert stored["next", "depth"].dtype == getattr(torch, dtype)
    pixels = 2 * torch.Size(SHAPE).numel()
    other = (9 + 4 + 9 + 1) * 4 + 2 + 8  # state, action, next state, reward (f32); 2 bools; index
    assert bytes_per_transition(rb) == pixels * pixel_bytes + other
    # every stored transition comes back within the quantisation bound, as float32
    back = rb[:32]
    assert back["depth"].dtype == torch.float32
    err = (back["depth"] - data["depth"]).abs().max()
    assert err <= tol
    assert torch.equal(back["state"], data["state"]) and torch.equal(back["action"], data["action"])
    assert (back["next", "depth"] - data["next", "depth"]).abs().max() <= tol


def test_uint8_grid_values_are_exact_and_range_clamped():
    rb = make_replay(capacity=4, batch_size=4)
    data = transitions(4)
    data["depth"] = torch.randint(0, 256, (4, *SHAPE)).float() / 255.0
    data["depth"][0, 0, 0, 0] = 1.5  # out of range -> clamped to 1
    rb.extend(data)
    back = rb[:4]["depth"]
    assert back[0, 0, 0, 0] == 1.0
    mask = torch.ones_like(back, dtype=torch.bool)
    mask[0, 0, 0, 0] = False
    assert torch.equal(back[mask], data["depth"][mask])


def test_sample_shape_and_ring_overwrite():
    rb = make_replay(capacity=10, batch_size=6)
    rb.extend(transitions(7, seed=1))
    rb.extend(transitions(7, seed=2))
    assert len(rb) == 10
    s = rb.sample()
    assert s.batch_size == torch.Size([6]) and s["depth"].shape == (6, *SHAPE)


def test_paper_layout_bytes():
    """At 4x120x160 the uint8 layout costs 153,702 B a transition: 3.93 GB (3.66 GiB) for 25,600."""
    rb = make_replay(capacity=2, batch_size=1)
    data = transitions(2)
    data = TensorDict({**{k: v for k, v in data.items() if k not in ("depth", "next")},
                       "depth": torch.rand(2, 4, 120, 160),
                       "next": {**data["next"].to_dict(), "depth": torch.rand(2, 4, 120, 160)}}, [2])
    rb.extend(data)
    assert bytes_per_transition(rb) == 2 * 4 * 120 * 160 + 102  # 153,702 B


def test_bad_dtype_rejected():
    with pytest.raises(ValueError, match="accepted: uint8, float16, float32"):
        make_replay(8, 4, depth_dtype="int8")


def test_random_shift_is_a_crop_of_the_replicate_padded_stack():
    """Each sampled stack equals the H x W window of its replicate-padded copy at some offset
    in {0..2·pad}², the C frames of a stack together; obs and next obs draw their own."""
    pad = 2
    rb = make_replay(capacity=64, batch_size=64, depth_dtype="float32", shift=pad)
    data = transitions(64)
    rb.extend(data)
    torch.manual_seed(3)
    batch = rb.sample()
    stored = rb.storage.get(batch["index"])
    offsets = {}
    for key in ("depth", ("next", "depth")):
        padded = torch.nn.functional.pad(stored[key], (pad,) * 4, mode="replicate")
        found = []
        for i in range(64):
            hits = [(dy, dx) for dy in range(2 * pad + 1) for dx in range(2 * pad + 1)
                    if torch.equal(batch[key][i], padded[i, :, dy:dy + SHAPE[1], dx:dx + SHAPE[2]])]
            assert hits, f"sample {i} of {key} is no crop of its padded stack"
            found.append(hits[0])
        offsets[key] = found
        assert len(set(found)) > 5  # the offsets vary over samples (25 possible)
    assert offsets["depth"] != offsets[("next", "depth")]
    # the storage keeps the unshifted stacks
    assert torch.equal(rb.storage.get(slice(0, 64))["depth"], data["depth"])


def test_shift_zero_leaves_samples_unchanged_and_bad_shifts_are_refused():
    rb = make_replay(capacity=8, batch_size=8, depth_dtype="float32")
    data = transitions(8)
    rb.extend(data)
    batch = rb.sample()
    assert torch.equal(batch["depth"], rb.storage.get(batch["index"])["depth"])
    with pytest.raises(ValueError, match="shift=-1"):
        make_replay(capacity=8, batch_size=8, shift=-1)
    big = make_replay(capacity=8, batch_size=8, shift=7)  # half of the 12-pixel height is 6
    big.extend(data)
    with pytest.raises(ValueError, match="more than half"):
        big.sample()


def test_the_trainer_replay_takes_the_configs_shift():
    from sacfae.builders import build_replay
    from sacfae.config import make_config
    from sacfae.replay import RandomShift

    def shifts(rb):
        return [t.pad for t in getattr(rb.transform, "transforms", [rb.transform]) if isinstance(t, RandomShift)]

    assert shifts(build_replay(make_config("smoke"), "cpu")) == []
    assert shifts(build_replay(make_config("smoke", {"replay.shift": 2}), "cpu")) == [2]
