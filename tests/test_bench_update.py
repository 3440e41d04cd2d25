"""recipes/bench_update.py at the smoke preset: a measurement runs, and its profile counts the
encoder's convolutions exactly (three FAE passes per update: online on s, online and target on s′)."""

import pytest

from recipe_loader import load_recipe


@pytest.fixture(scope="module")
def bench():
    return load_recipe("bench_update")


def _fae_conv_macs(batch, channels, height, width, stages=3):
    """Hand count: stage s is a focus (4C channels at H/2 × W/2) then a 3×3 conv to 2C."""
    macs = 0
    for _ in range(stages):
        height, width = height // 2, width // 2
        macs += (2 * channels) * (4 * channels) * 9 * height * width * batch
        channels *= 2
    return macs


def test_measure_with_profile(bench):
    result = bench.measure("smoke", "fused-fp32", "cpu", None, 2, 1, "process", {}, profile=2)
    assert result["updates_per_s"] > 0 and result["batch_size"] == 8
    prof = result["profile"]
    c, h, w = result["depth_shape"]
    assert prof["conv2d_macs_per_update"] == 3 * _fae_conv_macs(8, c, h, w)
    shares = prof["group_share"]
    assert set(shares) == set(bench.OP_GROUPS)
    assert all(0 <= v <= 1 for v in shares.values()) and sum(shares.values()) <= 1 + 1e-9
    assert shares["convolution"] > 0 and shares["optimizer"] > 0
    assert prof["aten_ops_per_update"] > 100
    tops = [t["share"] for t in prof["top_ops"]]
    assert tops == sorted(tops, reverse=True) and len(tops) <= 15


def test_negative_profile_is_refused(bench, capsys):
    with pytest.raises(SystemExit) as err:
        bench.main(["--profile", "-1"])
    assert err.value.code == 2
    assert "--profile must be >= 0" in capsys.readouterr().err
