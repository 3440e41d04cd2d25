"""Encoders and decoders: shapes on two resolutions, gradients to every parameter, BatchNorm
train/eval behaviour, eval determinism, decoder output shape and range, and clear errors."""

import pytest
import torch
from tensordict import TensorDict

from sacfae.modules import (
    ENCODERS,
    CNNEncoder,
    FocusDecoder,
    FocusEncoder,
    RAEDecoder,
    RAEEncoder,
    ViTEncoder,
    make_decoder,
    make_decoder_module,
    make_encoder,
    make_encoder_module,
)

# (name, kwargs) for every encoder/decoder family the package offers
CASES = [
    ("fae", {}),
    ("fae", {"variant": "release"}),
    ("rae", {}),
    ("cnn", {}),
    ("vit", {}),
    ("vit", {"pooling": "mean"}),
]
IDS = ["fae", "fae-release", "rae", "cnn", "vit-cls", "vit-mean"]
SHAPES = [(4, 120, 160), (4, 64, 96)]


def _grad_check(module, out):
    (out * torch.randn_like(out)).sum().backward()
    missing = [n for n, p in module.named_parameters() if p.grad is None or not p.grad.any()]
    assert not missing, f"no gradient reached {missing}"


@pytest.mark.parametrize("in_shape", SHAPES, ids=["120x160", "64x96"])
@pytest.mark.parametrize(("name", "kw"), CASES, ids=IDS)
def test_encoder_shapes(name, kw, in_shape):
    torch.manual_seed(0)
    enc = make_encoder(name, in_shape, feature_dim=384, **kw)
    assert enc.feature_dim == 384
    with torch.no_grad():
        z = enc(torch.rand(2, *in_shape))
    assert z.shape == (2, 384)
    assert z.abs().max() < 1.0  # tanh head


@pytest.mark.parametrize(("name", "kw"), CASES, ids=IDS)
def test_gradients_reach_every_encoder_parameter(name, kw):
    torch.manual_seed(0)
    enc = make_encoder(name, (4, 64, 96), feature_dim=32, **kw)
    _grad_check(enc, enc(torch.rand(4, 4, 64, 96)))


AE_CASES, AE_IDS = [c for c in CASES if c[0] in ("fae", "rae")], IDS[:3]


@pytest.mark.parametrize("in_shape", SHAPES, ids=["120x160", "64x96"])
@pytest.mark.parametrize(("name", "kw"), AE_CASES, ids=AE_IDS)
def test_decoder_output_matches_input(name, kw, in_shape):
    torch.manual_seed(0)
    enc = make_encoder(name, in_shape, feature_dim=16, **kw)
    dec = make_decoder(name, in_shape, feature_dim=16, **kw)
    x = torch.rand(2, *in_shape)
    with torch.no_grad():
        rec = dec(enc(x))
    assert rec.shape == x.shape
    assert 0.0 < rec.min() and rec.max() < 1.0  # sigmoid output, the input's range


@pytest.mark.parametrize(("name", "kw"), AE_CASES, ids=AE_IDS)
def test_gradients_reach_every_decoder_parameter(name, kw):
    torch.manual_seed(0)
    dec = make_decoder(name, (4, 64, 96), feature_dim=16, **kw)
    _grad_check(dec, dec(torch.randn(2, 16)))


def test_release_variant_layout_is_the_authors():
    enc = FocusEncoder((4, 120, 160), variant="release")
    assert enc.conv_output_shape == (64, 30, 40)
    assert enc.head[1].in_features == 76_800  # docs/DESIGN.md §5: the release's 76,800 -> feature Linear
    assert any(isinstance(m, torch.nn.SELU) for m in enc.modules())


def test_paper_fae_stage_layout():
    enc = FocusEncoder((4, 120, 160))
    assert enc.stages == 3
    assert enc.conv_output_shape == (32, 15, 20)  # C * 2**s channels at H/2**s x W/2**s
    convs = [m for m in enc.modules() if isinstance(m, torch.nn.Conv2d)]
    assert [(c.in_channels, c.out_channels, c.kernel_size) for c in convs] == [
        (16, 8, (3, 3)),
        (32, 16, (3, 3)),
        (64, 32, (3, 3)),
    ]
    assert sum(isinstance(m, torch.nn.BatchNorm2d) for m in enc.modules()) == 3
    assert sum(isinstance(m, torch.nn.SiLU) for m in enc.modules()) == 3


@pytest.mark.parametrize("variant", ["paper", "release"])
def test_batchnorm_eval_independent_of_batch_and_train_updates_stats(variant):
    torch.manual_seed(0)
    enc = FocusEncoder((4, 64, 96), feature_dim=16, variant=variant)
    bn = next(m for m in enc.modules() if isinstance(m, torch.nn.BatchNorm2d))
    x = torch.rand(6, 4, 64, 96)
    before = bn.running_mean.clone()
    enc.train()
    train_full = enc(x)
    assert not torch.equal(bn.running_mean, before), "train mode must update running stats"
    assert bn.num_batches_tracked.item() == 1
    # in train mode a sample's output depends on the rest of its batch (batch statistics) ...
    assert not torch.allclose(enc(x[:3])[0], train_full[0], atol=1e-4)
    enc.eval()
    stats = bn.running_mean.clone()
    with torch.no_grad():
        full, part, again = enc(x), enc(x[[0, 4]]), enc(x)
    # ... in eval mode it does not, the output is deterministic, and the stats stay put
    torch.testing.assert_close(part[0], full[0], rtol=0, atol=1e-5)
    torch.testing.assert_close(part[1], full[4], rtol=0, atol=1e-5)
    assert torch.equal(full, again)
    assert torch.equal(bn.running_mean, stats)


@pytest.mark.parametrize(("name", "kw"), CASES, ids=IDS)
def test_eval_is_deterministic(name, kw):
    enc = make_encoder(name, (4, 64, 96), feature_dim=16, **kw).eval()
    x = torch.rand(2, 4, 64, 96)
    with torch.no_grad():
        assert torch.equal(enc(x), enc(x))


def test_flatten_sizes_follow_the_resolution():
    for cls in (RAEEncoder, CNNEncoder):
        assert cls((4, 120, 160), feature_dim=2).conv_output_shape == (32, 53, 73)
        assert cls((4, 64, 96), feature_dim=2).conv_output_shape == (32, 25, 41)
    rae = RAEEncoder((4, 120, 160), feature_dim=2, strides=(2, 2, 2, 1))
    assert rae.conv_output_shape == (32, 12, 17)
    assert ViTEncoder((4, 64, 96), feature_dim=2).grid == (8, 12)
    assert FocusEncoder((1, 64, 96), feature_dim=2, stages=4).conv_output_shape == (16, 4, 6)


def test_tensordict_wrappers_take_leading_batch_dims_and_keys():
    enc = make_encoder_module("fae", (4, 64, 96), feature_dim=16, in_key="img", out_key="z")
    dec = make_decoder_module("fae", (4, 64, 96), feature_dim=16, in_key="z", out_key="rec")
    td = TensorDict({"img": torch.rand(2, 3, 4, 64, 96)}, [2, 3])
    enc.eval()(td)
    dec(td)
    assert td["z"].shape == (2, 3, 16)
    assert td["rec"].shape == (2, 3, 4, 64, 96)
    with torch.no_grad():
        torch.testing.assert_close(td["z"][1, 2], enc.module.net(td["img"][1, 2:3])[0])
    assert make_decoder_module("cnn", (4, 64, 96)) is None
    assert make_decoder_module("vit", (4, 64, 96)) is None


def test_bad_arguments_raise_with_accepted_values():
    with pytest.raises(ValueError, match="accepted: \\('fae', 'rae', 'cnn', 'vit', 'rae_deep'\\)"):
        make_encoder("resnet", (4, 64, 96))
    assert ENCODERS == ("fae", "rae", "cnn", "vit", "rae_deep")
    with pytest.raises(ValueError, match="4 focus stages need .* at most 3 stages"):
        FocusEncoder((4, 120, 160), stages=4)
    with pytest.raises(ValueError, match="divisible by 4"):
        FocusDecoder((4, 122, 160), variant="release")
    with pytest.raises(ValueError, match="does not apply"):
        FocusEncoder((4, 120, 160), variant="release", stages=2)
    with pytest.raises(ValueError, match="unknown variant 'yolo'"):
        FocusEncoder((4, 120, 160), variant="yolo")
    with pytest.raises(ValueError, match="patch_size=7"):
        ViTEncoder((4, 120, 160), patch_size=7)
    with pytest.raises(ValueError, match="too small"):
        RAEDecoder((4, 8, 8))
    with pytest.raises(ValueError, match="in_shape must be three positive ints"):
        RAEEncoder((120, 160))
    enc = FocusEncoder((4, 64, 96), feature_dim=8)
    with pytest.raises(ValueError, match=r"built for input \(B, 4, 64, 96\), got shape \(2, 4, 12"):
        enc(torch.zeros(2, 4, 120, 160))


@pytest.mark.parametrize("dtype, hint", [(torch.uint8, r"float\(\) / 255"), (torch.float64, "float64")])
def test_encoders_refuse_depth_of_another_dtype(dtype, hint):
    from sacfae.modules import make_encoder

    for name in ("fae", "rae", "vit"):
        enc = make_encoder(name, (4, 24, 32), 16)
        with pytest.raises(ValueError, match=rf"takes torch.float32 depth in \[0, 1\].*{hint}"):
            enc(torch.zeros(2, 4, 24, 32, dtype=dtype))


@pytest.mark.parametrize("shape, strides, feature_map", [((4, 24, 32), (2, 2, 1, 2), (32, 1, 2)),
                                                         ((4, 120, 160), (2, 2, 2, 2), (32, 6, 9))])
def test_deep_rae_downsamples_at_every_layer_the_resolution_allows(shape, strides, feature_map):
    """The rae_deep variant (several stride-2 convs) at the laptop and the paper resolution; its
    decoder mirrors it back to the input shape; the default rae is unchanged (one stride-2 conv)."""
    from sacfae.modules.rae import DeepRAEDecoder, DeepRAEEncoder, deep_strides

    assert deep_strides(shape) == strides
    enc = make_encoder("rae_deep", shape, feature_dim=8)
    dec = make_decoder("rae_deep", shape, feature_dim=8)
    assert isinstance(enc, DeepRAEEncoder) and isinstance(dec, DeepRAEDecoder)
    assert enc.strides == strides and enc.conv_output_shape == feature_map
    x = torch.rand(2, *shape)
    z = enc(x)
    assert z.shape == (2, 8) and dec(z).shape == (2, *shape)
    assert dec.strides == enc.strides
    assert make_encoder("rae", shape, feature_dim=8).strides == (2, 1, 1, 1)


def test_deep_rae_trains_in_the_smoke_config():
    from sacfae.builders import build_agent, build_env, env_specs
    from sacfae.config import make_config

    cfg = make_config("smoke", {"model.encoder": "rae_deep"})
    env = build_env(cfg, "cpu", num_envs=1)
    agent = build_agent(cfg, env_specs(env), "cpu")
    assert agent.decoder is not None and agent.encoder.module.net.strides == (2, 2, 1, 2)
