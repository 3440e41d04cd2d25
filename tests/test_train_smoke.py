"""End-to-end: the recipe's main() with the ``smoke`` preset into tmp_path (seconds), resume
after a crash with no lost or duplicated log rows, and the CLI's rejection of bad flags."""

import importlib.util
import json
from pathlib import Path

import pytest
import torch

from sacfae.checkpoint import load_checkpoint, load_policy
from sacfae.cli import parse_train_args, train_main
from sacfae.logging import read_csv

RECIPE = Path(__file__).resolve().parents[1] / "recipes" / "train_sac_fae.py"


def recipe():
    spec = importlib.util.spec_from_file_location("train_recipe", RECIPE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_smoke_run_then_resume(tmp_path):
    out = tmp_path / "run"
    summary = recipe().main(["--preset", "smoke", "--output", str(out), "--device", "cpu",
                             "--tensorboard"])
    assert {"config.json", "progress.csv", "checkpoint.pt", "learning_curve.png"} <= {
        p.name for p in out.iterdir()}
    assert any((out / "tensorboard").glob("events.out.tfevents.*"))
    assert load_policy(out / "best_policy.pt").act(torch.rand(1, 4, 24, 32), torch.randn(1, 9)).shape == (1, 4)
    cfg = json.loads((out / "config.json").read_text())
    assert cfg["preset"] == "smoke" and cfg["model"]["encoder"] == "fae"
    rows = read_csv(out / "progress.csv")
    assert [r["train/rounds"] for r in rows] == list(range(1, len(rows) + 1))
    assert rows[-1]["train/episodes"] >= 4 and rows[-1]["train/updates"] > 0
    assert "eval/success_rate" in rows[-1] and "loss/loss_qvalue" in rows[-1]
    assert all(k.split("/")[0] in ("train", "eval", "loss", "reward", "time") for k in rows[0])
    counters = load_checkpoint(out)["counters"]
    assert counters["episodes"] == summary["counters"]["episodes"]

    # A crash after the checkpoint: a row the checkpoint does not know about is on disk.
    with open(out / "progress.csv", "a") as f:
        f.write(f"{int(counters['rounds']) + 1}" + ",9" * (len(rows[0]) - 1) + "\n")
    before = load_policy(out)
    summary2 = train_main(["--resume", str(out), "--episodes", "8"])  # the console script
    assert summary2 == 0
    rows2 = read_csv(out / "progress.csv")
    assert [r["train/rounds"] for r in rows2] == list(range(1, len(rows2) + 1))  # no dup, no gap
    assert rows2[: len(rows)] == rows  # old rows kept as they were
    assert rows2[-1]["train/episodes"] >= 8
    assert rows2[-1]["train/updates"] > rows[-1]["train/updates"]
    after = load_checkpoint(out)
    assert after["counters"]["rounds"] == rows2[-1]["train/rounds"]
    depth, state = torch.rand(2, 4, 24, 32), torch.randn(2, 9)
    assert not torch.allclose(before.act(depth, state), load_policy(out).act(depth, state))


def test_existing_run_needs_resume(tmp_path):
    (tmp_path / "checkpoint.pt").write_bytes(b"x")
    with pytest.raises(SystemExit):
        parse_train_args(["--preset", "smoke", "--output", str(tmp_path)])


@pytest.mark.parametrize("argv,message", [
    (["--encoder", "resnet"], "invalid choice: 'resnet'"),
    (["--density", "jungle"], "invalid choice: 'jungle'"),
    (["--preset", "fast"], "invalid choice: 'fast'"),
    (["--set", "optim.lrr=1"], "unknown config key 'optim.lrr'"),
    (["--device", "tpu"], "accepted: auto, cpu"),
])
def test_bad_flags_are_rejected_with_accepted_values(argv, message, capsys):
    with pytest.raises(SystemExit):
        parse_train_args(["--preset", "smoke", *argv])
    assert message in capsys.readouterr().err


def test_resume_refuses_config_changes(tmp_path, capsys):
    from sacfae.config import make_config, save_config

    save_config(make_config("smoke"), tmp_path / "config.json")
    with pytest.raises(SystemExit):
        parse_train_args(["--resume", str(tmp_path), "--encoder", "rae"])
    assert "keeps the run's config" in capsys.readouterr().err
    cfg, folder, resume = parse_train_args(["--resume", str(tmp_path), "--episodes", "9"])
    assert resume and folder == tmp_path and cfg.train.episodes == 9 and cfg.preset == "smoke"


def test_ctrl_c_finishes_the_round_and_checkpoints(tmp_path, monkeypatch, capsys):
    """The first SIGINT stops the run after its round with a log row and a checkpoint that agree;
    --resume then carries on to the end."""
    import os
    import signal

    from sacfae.collect import BatchCollector

    calls = []
    original = BatchCollector.collect

    def collect_then_interrupt(self, *args, **kwargs):
        calls.append(1)
        out = original(self, *args, **kwargs)
        if len(calls) == 2:
            os.kill(os.getpid(), signal.SIGINT)  # as a Ctrl-C would, mid-round
        return out

    monkeypatch.setattr(BatchCollector, "collect", collect_then_interrupt)
    out = tmp_path / "run"
    summary = recipe().main(["--preset", "smoke", "--output", str(out), "--device", "cpu", "--episodes", "12"])
    assert summary["interrupted"] and summary["counters"]["rounds"] == 2
    printed = capsys.readouterr()
    assert "finishing this round" in printed.out + printed.err
    rows = read_csv(out / "progress.csv")
    ckpt = load_checkpoint(out)["counters"]
    assert ckpt["rounds"] == rows[-1]["train/rounds"] == 2
    assert ckpt["episodes"] == rows[-1]["train/episodes"] == summary["counters"]["episodes"] < 12
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler  # handler restored

    monkeypatch.setattr(BatchCollector, "collect", original)
    assert train_main(["--resume", str(out)]) == 0
    rows = read_csv(out / "progress.csv")
    assert [r["train/rounds"] for r in rows] == list(range(1, len(rows) + 1))
    assert rows[-1]["train/episodes"] >= 12
