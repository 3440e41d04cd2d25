"""End-to-end: ``sacfae-train`` (sacfae.cli.train_main, what the recipe runs) with the ``smoke``
preset into tmp_path (seconds), resume after a crash with no lost or duplicated log rows, and
the CLI's rejection of bad flags."""

import json

import pytest
import torch

from sacfae.checkpoint import load_checkpoint, load_policy
from sacfae.cli import EXIT_INTERRUPTED, parse_train_args, train_main
from sacfae.run_log import read_csv


def train(argv) -> dict:
    """Run the console script in-process; returns its summary.json (and checks the exit code)."""
    code = train_main(argv)
    folder = argv[argv.index("--output") + 1] if "--output" in argv else argv[argv.index("--resume") + 1]
    summary = json.loads((__import__("pathlib").Path(folder) / "summary.json").read_text())
    assert code == (EXIT_INTERRUPTED if summary["interrupted"] else 0)
    return summary


def test_smoke_run_then_resume(tmp_path):
    out = tmp_path / "run"
    summary = train(["--preset", "smoke", "--output", str(out), "--device", "cpu", "--tensorboard"])
    assert {"config.json", "progress.csv", "checkpoint.pt", "learning_curve.png", "summary.json"} <= {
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
    before = load_policy(out / "checkpoint.pt")
    assert train_main(["--resume", str(out), "--episodes", "8"]) == 0
    rows2 = read_csv(out / "progress.csv")
    assert [r["train/rounds"] for r in rows2] == list(range(1, len(rows2) + 1))  # no dup, no gap
    assert rows2[: len(rows)] == rows  # old rows kept as they were
    assert rows2[-1]["train/episodes"] >= 8
    assert rows2[-1]["train/updates"] > rows[-1]["train/updates"]
    after = load_checkpoint(out)
    assert after["counters"]["rounds"] == rows2[-1]["train/rounds"]
    depth, state = torch.rand(2, 4, 24, 32), torch.randn(2, 9)
    assert not torch.allclose(before.act(depth, state), load_policy(out / "checkpoint.pt").act(depth, state))


@pytest.mark.parametrize("argv,message", [
    (["--encoder", "resnet"], "invalid choice: 'resnet'"),
    (["--density", "jungle"], "unknown forest density 'jungle'"),
    (["--preset", "fast"], "invalid choice: 'fast'"),
    (["--set", "optim.lrr=1"], "unknown config key 'optim.lrr'"),
    (["--set", "loss.gamma=2"], "loss.gamma=2.0 must lie in (0, 1)"),
    (["--set", "train.eval_episodes=-1"], "TrainConfig.eval_episodes=-1 must be an integer >= 0"),
    (["--set", "optim.lr"], "--set 'optim.lr': expected KEY=VALUE"),
    (["--device", "tpu"], "accepted: auto, cpu"),
    (["--device", "cuda:abc"], "accepted: auto, cpu, cuda, cuda:<index>"),
    (["--device", "mps"], "accepted: auto, cpu"),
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
    cfg, folder, resume, restart, _ = parse_train_args(["--resume", str(tmp_path), "--episodes", "9"])
    assert resume and not restart and folder == tmp_path and cfg.train.episodes == 9 and cfg.preset == "smoke"
    with pytest.raises(SystemExit):
        parse_train_args(["--resume", str(tmp_path), "--output", str(tmp_path / "other")])
    assert "continues that folder; drop --output" in capsys.readouterr().err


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
    summary = train(["--preset", "smoke", "--output", str(out), "--device", "cpu", "--episodes", "12"])
    assert summary["interrupted"] and summary["counters"]["rounds"] == 2  # exit code 130 (train() checks)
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
