"""Typed config: presets, overrides, unknown keys and values rejected, JSON round trip."""

import json

import pytest

from sacfae.config import (PRESETS, Config, ConfigError, accepted_keys, load_config, make_config,
                           save_config)


def test_paper_preset_is_table_1():
    cfg = make_config("paper")
    assert (cfg.optim.lr, cfg.optim.batch_size, cfg.loss.gamma) == (3e-4, 256, 0.95)
    assert (cfg.replay.capacity, cfg.optim.updates_per_episode, cfg.train.episodes) == (25_600, 200, 1200)
    assert (cfg.loss.tau_encoder, cfg.loss.tau_qvalue, cfg.loss.target_update_interval) == (0.025, 0.005, 2)
    assert (cfg.env.max_steps, cfg.model.feature_dim, cfg.model.encoder) == (400, 384, "fae")
    assert cfg.loss.target_entropy == "auto" and cfg.loss.loss_function == "l2"


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_build_and_round_trip(name, tmp_path):
    cfg = make_config(name)
    assert cfg.preset == name
    save_config(cfg, tmp_path / "config.json")
    assert load_config(tmp_path / "config.json") == cfg
    assert json.loads((tmp_path / "config.json").read_text())["preset"] == name


def test_quick_and_smoke_use_an_empty_field():
    assert make_config("quick").env.density == "empty"
    assert make_config("smoke").train.episodes < make_config("quick").train.episodes


def test_overrides_dotted_and_nested():
    cfg = make_config("paper", {"env.num_envs": "3", "optim": {"lr": 1e-3}, "train.tensorboard": "true"})
    assert (cfg.env.num_envs, cfg.optim.lr, cfg.train.tensorboard) == (3, 1e-3, True)
    assert make_config("paper").env.num_envs == 16  # presets are not mutated


def test_unknown_key_lists_accepted():
    with pytest.raises(ConfigError, match="unknown config key 'env.num_env'.*env.num_envs"):
        make_config("paper", {"env.num_env": 4})
    with pytest.raises(ConfigError, match="unknown config key"):
        make_config("paper", {"nonsense": 1})


@pytest.mark.parametrize("key,value,match", [
    ("model.encoder", "resnet", "accepted: fae, rae, cnn, vit"),
    ("env.density", "jungle", "accepted: empty, simple, medium, complex"),
    ("replay.depth_dtype", "int4", "accepted: uint8"),
    ("device", "tpu", "accepted: auto, cpu"),
    ("env.num_envs", 0, "must be > 0"),
    ("loss.tau_qvalue", 1.5, r"\(0, 1\]"),
    ("optim.batch_size", "many", "expected a int"),
    ("loss.target_entropy", "high", "'auto' or a number"),
])
def test_bad_values_rejected(key, value, match):
    with pytest.raises(ConfigError, match=match):
        make_config("paper", {key: value})


def test_unknown_preset():
    with pytest.raises(ConfigError, match="accepted: paper, quick, laptop, smoke"):
        make_config("fast")


def test_every_field_has_a_docstring():
    """Docstrings per field: each dataclass field is followed by a string literal in config.py."""
    import ast
    import inspect

    import sacfae.config as mod

    tree = ast.parse(inspect.getsource(mod))
    documented = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ClassDef):
            body = node.body
            for a, b in zip(body, body[1:]):
                if isinstance(a, ast.AnnAssign) and isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant):
                    documented.add(a.target.id)
    leaves = {k.split(".")[-1] for k in accepted_keys()}
    assert leaves <= documented, leaves - documented
    assert Config().preset == "paper"
