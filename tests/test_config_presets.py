"""Typed config: presets, overrides, unknown keys and values rejected, JSON round trip."""

import json

import pytest

from sacfae.config import (PRESETS, Config, ConfigError, accepted_keys, config_to_dict, load_config, make_config,
                           save_config)


def test_paper_preset_is_table_1():
    cfg = make_config("paper")
    assert (cfg.optim.lr, cfg.optim.batch_size, cfg.loss.gamma) == (3e-4, 256, 0.95)
    assert (cfg.replay.capacity, cfg.optim.updates_per_episode, cfg.train.episodes) == (25_600, 200, 1200)
    assert (cfg.loss.tau_encoder, cfg.loss.tau_qvalue, cfg.loss.target_update_interval) == (0.025, 0.005, 2)
    assert (cfg.env.task.max_steps, cfg.model.feature_dim, cfg.model.encoder) == (400, 384, "fae")
    assert (cfg.env.forest.density, cfg.collect.num_envs) == ("medium", 16)
    assert cfg.loss.target_entropy == "auto" and cfg.loss.loss_function == "l2"


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_presets_build_and_round_trip(name, tmp_path):
    cfg = make_config(name)
    assert cfg.preset == name
    save_config(cfg, tmp_path / "config.json")
    assert load_config(tmp_path / "config.json") == cfg
    assert json.loads((tmp_path / "config.json").read_text())["preset"] == name


def test_quick_and_smoke_use_an_empty_field_laptop_the_medium_forest():
    assert make_config("quick").env.forest.density == "empty"
    assert make_config("smoke").train.episodes < make_config("quick").train.episodes
    assert make_config("laptop").env.forest.density == "medium"


def test_the_laptop_camera_casts_the_paper_ray_grid_pooled_to_32x24():
    laptop, paper = make_config("laptop").env.camera, make_config("paper").env.camera
    assert (laptop.width, laptop.height, laptop.supersample) == (32, 24, 5)
    assert (laptop.width * laptop.supersample, laptop.height * laptop.supersample) == (paper.width, paper.height)
    assert laptop.hfov_deg == paper.hfov_deg and paper.supersample == 1
    # The laptop Table 2 grid ran before supersampling became the default: one ray per pixel.
    assert make_config("laptop", {"env.camera.supersample": "1"}).env.camera.supersample == 1


def test_the_laptop_presets_train_at_lr_1e3_the_paper_at_table_1s_3e4():
    assert make_config("paper").optim.lr == 3e-4
    assert make_config("laptop").optim.lr == make_config("laptop-card").optim.lr == 1e-3
    # The runs before lr 1e-3 became the laptop default repeat with the old rate.
    assert make_config("laptop", {"optim.lr": "3e-4"}).optim.lr == 3e-4


def test_overrides_dotted_and_nested():
    cfg = make_config("paper", {"collect.num_envs": "3", "optim": {"lr": 1e-3}, "train.tensorboard": "true",
                                "env.camera.width": "64", "env": {"camera": {"height": 48}}})
    assert (cfg.collect.num_envs, cfg.optim.lr, cfg.train.tensorboard) == (3, 1e-3, True)
    assert (cfg.env.camera.width, cfg.env.camera.height) == (64, 48)
    assert make_config("paper").collect.num_envs == 16  # presets are not mutated


def test_unknown_key_lists_accepted():
    with pytest.raises(ConfigError, match="unknown config key 'collect.num_env'.*collect.num_envs"):
        make_config("paper", {"collect.num_env": 4})
    with pytest.raises(ConfigError, match="unknown config key 'env.camera.widht'.*env.camera.width"):
        make_config("paper", {"env.camera.widht": 4})
    with pytest.raises(ConfigError, match="unknown config key"):
        make_config("paper", {"nonsense": 1})


@pytest.mark.parametrize("key,value,match", [
    ("model.encoder", "resnet", "accepted: fae, rae, cnn, vit"),
    ("env.forest.density", "jungle", "accepted names: .*empty.*simple.*medium.*complex"),
    ("replay.depth_dtype", "int4", "accepted: uint8"),
    ("device", "tpu", "accepted: auto, cpu"),
    ("device", "cuda:abc", "accepted: auto, cpu, cuda, cuda:<index>"),
    ("device", "mps", "accepted: auto, cpu"),
    ("collect.num_envs", 0, "must be an integer >= 1"),
    ("loss.tau_qvalue", 1.5, r"\(0, 1\]"),
    ("loss.gamma", 2, r"loss.gamma=2.0 must lie in \(0, 1\)"),
    ("train.eval_episodes", -1, "train.eval_episodes|TrainConfig.eval_episodes=-1 must be an integer >= 0"),
    ("optim.batch_size", "many", "expected an integer"),
    ("loss.target_entropy", "high", "'auto' or a number"),
    ("optim.lr_end", 0, r"optim.lr_end=0.0 must be a finite number > 0, or null"),
    ("optim.lr_end", "fast", "expected a number or null"),
    ("optim.critic_lr", -1e-3, r"optim.critic_lr=-0.001 must be a finite number > 0, or null for optim.lr"),
    ("optim.alpha_lr", float("inf"), r"optim.alpha_lr=inf must be a finite number > 0, or null for optim.lr"),
    ("replay.shift", -1, "ReplayConfig.shift=-1 must be an integer >= 0"),
    ("replay.shift", 61, r"replay.shift=61 is more than half of the 160x120 image"),
])
def test_bad_values_rejected(key, value, match):
    with pytest.raises(ConfigError, match=match):
        make_config("paper", {key: value})


def test_the_lr_decays_linearly_to_lr_end_at_the_last_episode_and_stays():
    optim = make_config("laptop", {"optim.lr_end": 1e-4}).optim
    assert [optim.lr_at(e, 800) for e in (0, 400, 800, 1600)] == pytest.approx([1e-3, 5.5e-4, 1e-4, 1e-4])
    assert make_config("laptop").optim.lr_end is None and make_config("laptop").optim.lr_at(800, 800) == 1e-3


def test_group_rates_default_to_lr_and_follow_lr_ends_schedule():
    groups = ("encoder", "critic", "actor", "decoder", "alpha")
    assert make_config("laptop").optim.group_lrs() == {g: 1e-3 for g in groups}
    optim = make_config("laptop", {"optim.critic_lr": 2e-3, "optim.alpha_lr": 1e-4, "optim.lr_end": 5e-4}).optim
    assert optim.group_lrs() == pytest.approx({"encoder": 2e-3, "critic": 2e-3, "actor": 1e-3, "decoder": 1e-3,
                                               "alpha": 1e-4})
    # Half-way down from 1e-3 to 5e-4 every group is at 0.75 of its own rate; at the end at a half.
    assert optim.group_lrs(400, 800) == pytest.approx({"encoder": 1.5e-3, "critic": 1.5e-3, "actor": 7.5e-4,
                                                       "decoder": 7.5e-4, "alpha": 7.5e-5})
    assert optim.group_lrs(800, 800)["critic"] == pytest.approx(1e-3)
    # actor_lr moves the actor alone: the decoder keeps lr, the encoder critic_lr
    optim = make_config("laptop", {"optim.lr": 1e-3, "optim.actor_lr": 3e-4}).optim
    assert optim.group_lrs() == pytest.approx({"encoder": 1e-3, "critic": 1e-3, "actor": 3e-4, "decoder": 1e-3,
                                               "alpha": 1e-3})
    with pytest.raises(ConfigError, match=r"optim.actor_lr=0(\.0)? must be a finite number > 0, or null for optim.lr"):
        make_config("laptop", {"optim.actor_lr": 0})


def test_unknown_preset():
    with pytest.raises(ConfigError, match="accepted: paper, laptop, laptop-card, quick, smoke"):
        make_config("fast")


def test_every_field_of_the_tree_has_a_docstring():
    """Docstrings per field: each dataclass field of every section is followed by a string literal."""
    import ast
    import dataclasses
    import inspect
    import typing

    missing = []

    def visit(cls, prefix):
        tree = ast.parse(inspect.getsource(cls))
        body = tree.body[0].body
        documented = {a.target.id for a, b in zip(body, body[1:]) if isinstance(a, ast.AnnAssign)
                      and isinstance(b, ast.Expr) and isinstance(b.value, ast.Constant)}
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            if f.name not in documented:
                missing.append(prefix + f.name)
            if dataclasses.is_dataclass(hints[f.name]):
                visit(hints[f.name], f"{prefix}{f.name}.")

    visit(Config, "")
    assert not missing, missing
    assert len(accepted_keys()) > 100 and Config().preset == "paper"


def test_every_config_validator_raises_config_error():
    """One exception type for a rejected config value, whichever section rejects it (ConfigError
    is a ValueError, so callers catching ValueError still work)."""
    import ast
    import pathlib

    from sacfae.envs import CameraConfig, DynamicsConfig, ForestConfig, NoiseConfig, RewardConfig, TaskConfig

    assert issubclass(ConfigError, ValueError)
    for build in (lambda: CameraConfig(width=0), lambda: DynamicsConfig(latency_steps=-1),
                  lambda: ForestConfig(style="nope"), lambda: NoiseConfig(dropout=2.0),
                  lambda: RewardConfig(goal_reward=-1.0), lambda: TaskConfig(max_steps=0)):
        with pytest.raises(ConfigError):
            build()
    root = pathlib.Path(__file__).resolve().parents[1]
    plain = []
    for path in [*root.glob("envs/*.py"), root / "sacfae" / "config.py"]:
        for cls in ast.walk(ast.parse(path.read_text())):
            if not (isinstance(cls, ast.ClassDef) and cls.name.endswith("Config")):
                continue
            for fn in cls.body:
                if isinstance(fn, ast.FunctionDef) and fn.name in ("__post_init__", "_validate"):
                    plain += [f"{path.name}:{n.lineno}" for n in ast.walk(fn) if isinstance(n, ast.Raise)
                              and isinstance(n.exc, ast.Call) and getattr(n.exc.func, "id", "") == "ValueError"]
    assert not plain, f"config validators raising a plain ValueError: {plain}"


def test_the_card_schedule_preset_is_the_laptop_preset_with_its_replay_and_updates():
    laptop, card = config_to_dict(make_config("laptop")), config_to_dict(make_config("laptop-card"))
    differ = {f"{section}.{key}" for section in laptop if isinstance(laptop[section], dict)
              for key in laptop[section] if laptop[section][key] != card[section][key]}
    assert differ == {"replay.capacity", "optim.updates_per_episode", "optim.max_updates_per_round"}
    cfg = make_config("laptop-card")
    assert cfg.replay.capacity == 7_000 and cfg.optim.updates_per_episode == 200
    # a whole round of finished episodes gets its 200 updates each (4 per round)
    assert cfg.optim.max_updates_per_round >= cfg.collect.episodes_per_round * cfg.optim.updates_per_episode


def test_critic_layer_norm_puts_a_layer_norm_in_the_q_mlp_only():
    import torch

    from sacfae.builders import EnvSpecs, build_agent

    specs = EnvSpecs((4, 24, 32), 9, (-1.0,) * 4, (1.0,) * 4)
    norms = {}
    for flag in (False, True):
        agent = build_agent(make_config("smoke", {"model.critic_layer_norm": flag}), specs)
        norms[flag] = [sum(isinstance(m, torch.nn.LayerNorm) for m in net.modules())
                       for net in (agent.critic.module.mlp, agent.actor.module[0].module)]
    hidden_layers = make_config("smoke").model.mlp_depth
    assert norms == {False: [0, 0], True: [hidden_layers, 0]}
