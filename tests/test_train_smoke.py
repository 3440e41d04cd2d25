"""End-to-end: ``sacfae-train`` (sacfae.cli.train_main, what the recipe runs) with the ``smoke``
preset into tmp_path (seconds), resume after a crash with no lost or duplicated log rows, and
the CLI's rejection of bad flags."""

import json

import pytest
import torch

from sacfae.checkpoint import load_checkpoint, load_policy, save_checkpoint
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
    (["--set", "train.policy_average=1"], "TrainConfig.policy_average=1.0 must lie in [0, 1)"),
    (["--set", "train.revalidate_top=2"], "revalidate_top=2 and revalidate_episodes=0 must both be 0 (off)"),
    (["--set", "train.revalidate_top=2", "--set", "train.revalidate_episodes=4", "--set", "train.eval_episodes=0"],
     "it needs eval_episodes >= 1"),
    (["--device", "tpu"], "accepted: auto, cpu"),
    (["--device", "cuda:abc"], "accepted: auto, cpu, cuda, cuda:<index>"),
    (["--device", "mps"], "accepted: auto, cpu"),
    (["--density", "medium", "--set", "env.forest.density=0.146"],
     "--set env.forest.density=0.146 and --density both set env.forest.density"),
    (["--seed", "3", "--set", "seed=4"], "--set seed=4 and --seed both set seed"),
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

    before = signal.getsignal(signal.SIGINT)  # default_int_handler, or SIG_IGN under nohup / a background job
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
    assert signal.getsignal(signal.SIGINT) is before  # the caller's handler restored

    monkeypatch.setattr(BatchCollector, "collect", original)
    assert train_main(["--resume", str(out)]) == 0
    rows = read_csv(out / "progress.csv")
    assert [r["train/rounds"] for r in rows] == list(range(1, len(rows) + 1))
    assert rows[-1]["train/episodes"] >= 12


def test_resume_of_a_corrupt_checkpoint_is_one_clear_line(tmp_path, capsys):
    out = tmp_path / "run"
    assert train_main(["--preset", "smoke", "--output", str(out), "--no-progress"]) == 0
    (out / "checkpoint.pt").write_bytes(b"truncated")
    with pytest.raises(SystemExit) as info:
        train_main(["--resume", str(out)])
    assert info.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("sacfae-train: error: --resume:") and "not a readable checkpoint" in err[-1]
    assert "Traceback" not in "\n".join(err)


def test_a_log_row_cut_by_a_kill_and_tensorboard_after_a_resume(tmp_path):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    out = tmp_path / "run"
    assert train_main(["--preset", "smoke", "--output", str(out), "--no-progress", "--tensorboard"]) == 0
    rows = read_csv(out / "progress.csv")
    with open(out / "progress.csv", "a") as f:
        f.write("99,1.0,2")  # a kill mid-write: a short last line, no newline
    assert read_csv(out / "progress.csv") == rows  # skipped, not a crash
    assert train_main(["--resume", str(out), "--episodes", "8", "--no-progress"]) == 0
    rows2 = read_csv(out / "progress.csv")
    assert [r["train/rounds"] for r in rows2] == list(range(1, len(rows2) + 1))
    # TensorBoard holds each round once: the events after the checkpoint were purged on resume.
    steps = []
    for events in sorted((out / "tensorboard").glob("events.out.tfevents.*")):
        acc = EventAccumulator(str(events))
        acc.Reload()
        steps += [e.step for e in acc.Scalars("train/episodes")]
    assert sorted(set(steps)) == [int(r["train/rounds"]) for r in rows2]


def test_a_seeded_run_is_repeated_exactly_on_the_same_machine(tmp_path):
    """Same seed, config (train.threads fixed) and machine: the same log to the last bit, the
    clock columns aside. Across machines of another CPU or torch build it is not (BENCHMARKS.md)."""
    logs = []
    for name in ("a", "b"):
        out = tmp_path / name
        assert train_main(["--preset", "smoke", "--output", str(out), "--no-progress", "--set",
                           "train.threads=1"]) == 0
        logs.append([{k: v for k, v in r.items() if not k.startswith("time/")} for r in read_csv(out / "progress.csv")])
    assert logs[0] == logs[1]


def test_skipping_the_early_validations_leaves_training_unchanged(tmp_path):
    """``train.eval_after`` only drops validations: the training columns of the log are the same
    to the last bit, and the first validation row comes at the first crossing from eval_after on."""
    logs = {}
    for after in (0, 3):
        out = tmp_path / f"after{after}"
        assert train_main(["--preset", "smoke", "--output", str(out), "--no-progress", "--set", "train.threads=1",
                           "--set", "train.eval_every=1", "--set", "train.episodes=6",
                           "--set", f"train.eval_after={after}"]) == 0
        logs[after] = read_csv(out / "progress.csv")
    validated = {after: [r["train/episodes"] for r in rows if r.get("eval/success_rate") is not None]
                 for after, rows in logs.items()}
    assert validated[0][0] < 3 and min(validated[3]) >= 3 and len(validated[3]) < len(validated[0])

    def training(rows):
        return [{k: v for k, v in r.items() if k.startswith(("train/", "loss/", "reward/"))} for r in rows]
    assert training(logs[0]) == training(logs[3])


def test_a_run_from_before_a_config_key_existed_still_resumes(tmp_path):
    """A checkpoint and config.json written before ``train.eval_after`` existed resume with its
    default, as if the key had been there; the run goes on to the new episode count."""
    out = tmp_path / "run"
    assert train_main(["--preset", "smoke", "--output", str(out), "--no-progress"]) == 0
    state = load_checkpoint(out)
    del state["config"]["train"]["eval_after"]
    save_checkpoint(out, {k: v for k, v in state.items() if k not in ("format", "format_version", "code_version")})
    cfg = json.loads((out / "config.json").read_text())
    del cfg["train"]["eval_after"]
    (out / "config.json").write_text(json.dumps(cfg))
    summary = train(["--resume", str(out), "--episodes", "6", "--no-progress"])
    assert summary["counters"]["episodes"] >= 6 and not summary["interrupted"]


def test_the_closing_comparison_is_written_and_redone_after_a_resume(tmp_path):
    out = tmp_path / "run"
    argv = ["--preset", "smoke", "--output", str(out), "--no-progress", "--density", "simple",
            "--set", "train.final_episodes=2"]
    assert train_main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["final"]) == {"learned", "blind"}
    assert (out / "final_evaluation" / "blind" / "metrics.json").exists()
    assert train_main(["--resume", str(out), "--episodes", "6", "--no-progress"]) == 0
    assert json.loads((out / "summary.json").read_text())["counters"]["episodes"] >= 6


def _one_error_line(capsys, argv) -> str:
    """``train_main(argv)`` must exit 2 with one or two lines on stderr, nothing on stdout."""
    with pytest.raises(SystemExit) as info:
        train_main(argv)
    assert info.value.code == 2
    out, err = capsys.readouterr()
    assert out == "" and 1 <= len(err.strip().splitlines()) <= 2 and "Traceback" not in err, (out, err)
    return err


def test_output_under_a_file_is_one_line_and_no_banner(tmp_path, capsys):
    (tmp_path / "afile.txt").write_text("mine")
    err = _one_error_line(capsys, ["--output", str(tmp_path / "afile.txt" / "sub")])  # no --preset: no banner
    assert "afile.txt, which is a file" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile.txt"]


def test_a_hand_edited_or_broken_config_json_is_one_line(tmp_path, capsys):
    out = tmp_path / "run"
    assert train_main(["--preset", "smoke", "--output", str(out), "--no-progress"]) == 0
    capsys.readouterr()
    cfg = json.loads((out / "config.json").read_text())
    cfg["model"]["hidden"] = 128
    (out / "config.json").write_text(json.dumps(cfg))
    err = _one_error_line(capsys, ["--resume", str(out), "--episodes", "8"])
    assert "differs from its checkpoint: model.hidden=128" in err and "config.json" in err
    (out / "config.json").write_text('{"seed": 0,')
    err = _one_error_line(capsys, ["--resume", str(out)])
    assert f"{out / 'config.json'} is not valid JSON" in err


def test_sigterm_checkpoints_exits_143_and_a_second_signal_stops_at_once(tmp_path, monkeypatch, capsys):
    """SIGTERM (a scheduler, docker stop) is one Ctrl-C: the round ends, a checkpoint, exit 143;
    a second signal exits at once (130 for Ctrl-C) without a traceback; --resume continues."""
    import os
    import signal

    from sacfae.cli import EXIT_TERMINATED
    from sacfae.collect import BatchCollector

    original = BatchCollector.collect
    calls = []

    def collect_then(signals):
        def collect(self, *args, **kwargs):
            calls.append(1)
            out = original(self, *args, **kwargs)
            if len(calls) == 2:
                for sig in signals:
                    os.kill(os.getpid(), sig)
            return out
        return collect

    monkeypatch.setattr(BatchCollector, "collect", collect_then([signal.SIGTERM]))
    out = tmp_path / "run"
    argv = ["--preset", "smoke", "--output", str(out), "--episodes", "12", "--no-progress"]
    assert train_main(argv) == EXIT_TERMINATED
    summary = json.loads((out / "summary.json").read_text())
    assert summary["stopped_by"] == "SIGTERM" and summary["interrupted"]
    assert load_checkpoint(out)["counters"]["rounds"] == 2
    assert "SIGTERM: finishing this round" in capsys.readouterr().out

    calls.clear()
    monkeypatch.setattr(BatchCollector, "collect", collect_then([signal.SIGINT, signal.SIGINT]))
    with pytest.raises(SystemExit) as info:
        train_main(["--resume", str(out), "--no-progress"])
    assert info.value.code == EXIT_INTERRUPTED
    assert "SIGINT again: stopping now" in capsys.readouterr().out
    assert load_checkpoint(out)["counters"]["rounds"] <= 3  # not the round the signals came in
    monkeypatch.setattr(BatchCollector, "collect", original)
    assert train_main(["--resume", str(out), "--no-progress"]) == 0


def test_summary_is_strict_json_and_the_episode_overshoot_is_explained(tmp_path, capsys):
    out = tmp_path / "run"
    # No periodic evaluation: the best evaluation's return is -inf in memory.
    assert train_main(["--preset", "smoke", "--output", str(out), "--no-progress", "--episodes", "3",
                       "--set", "train.eval_episodes=0"]) == 0

    def refuse(name):
        raise ValueError(f"summary.json holds {name}")

    summary = json.loads((out / "summary.json").read_text(), parse_constant=refuse)
    assert summary["best_eval"]["return"] is None
    printed = capsys.readouterr().out
    assert summary["counters"]["episodes"] > 3
    assert "(3 asked: training stops after the round that reaches them" in printed


def test_resuming_a_finished_run_keeps_its_closing_comparison(tmp_path, monkeypatch, capsys):
    import sacfae.train as train_module

    out = tmp_path / "run"
    assert train_main(["--preset", "smoke", "--output", str(out), "--no-progress", "--density", "simple",
                       "--set", "train.final_episodes=1"]) == 0
    first = json.loads((out / "summary.json").read_text())
    final = first["final"]
    assert first["eval"] is not None

    def fly_again(*args, **kwargs):
        raise AssertionError("the closing comparison was flown again")

    monkeypatch.setattr(train_module, "final_comparison", fly_again)
    capsys.readouterr()
    assert train_main(["--resume", str(out), "--no-progress"]) == 0
    again = json.loads((out / "summary.json").read_text())
    assert again["final"] == final
    assert again["eval"] == first["eval"]  # no round ran, so the last validation is still the run's
    assert "closing comparison was kept" in capsys.readouterr().out


def test_a_camera_size_the_encoder_cannot_take_is_refused_before_anything_is_written(tmp_path, capsys):
    out = tmp_path / "run"
    err = _one_error_line(capsys, ["--preset", "smoke", "--set", "env.camera.width=8", "--set",
                                   "env.camera.height=6", "--output", str(out)])
    assert "env.camera.width=8, env.camera.height=6 do not fit model.encoder='fae'" in err
    assert "divisible by 8" in err and not out.exists()


def test_optim_lr_end_sets_adams_rate_of_every_round_from_the_episodes_done(tmp_path, monkeypatch):
    """``optim.lr_end``: before each round's updates every Adam group gets ``lr_at(episodes done)``,
    falling from ``lr`` towards ``lr_end``; the checkpoint keeps the last rate used."""
    from sacfae.trainer import Trainer

    seen, update = [], Trainer.update

    def recording(self, finished):
        result = update(self, finished)
        seen.append((self.counters["episodes"], {g["lr"] for g in self.optimizer.param_groups}))
        return result

    monkeypatch.setattr(Trainer, "update", recording)
    out = tmp_path / "run"
    assert train_main(["--preset", "smoke", "--output", str(out), "--no-progress", "--episodes", "6",
                       "--set", "optim.lr=1e-3", "--set", "optim.lr_end=1e-4"]) == 0
    assert len(seen) >= 2
    rates = []
    for episodes, lrs in seen:
        assert len(lrs) == 1, lrs  # every group, log alpha's too
        rates.append(lrs.pop())
        assert rates[-1] == pytest.approx(1e-3 + (1e-4 - 1e-3) * min(episodes / 6, 1.0))
    assert rates == sorted(rates, reverse=True) and rates[0] < 1e-3 and rates[-1] == pytest.approx(1e-4)
    saved = load_checkpoint(out)["optimizer"]["param_groups"]
    assert [g["lr"] for g in saved] == pytest.approx([rates[-1]] * len(saved))


def test_critic_and_alpha_rates_reach_their_adam_groups_through_the_schedule(tmp_path, monkeypatch):
    """``optim.critic_lr`` (Q heads and encoder) and ``optim.alpha_lr``: each group trains at its own
    rate, scaled with the others by ``optim.lr_end``'s schedule; the checkpoint keeps them."""
    from sacfae.trainer import Trainer

    seen, update = [], Trainer.update

    def recording(self, finished):
        result = update(self, finished)
        seen.append((self.counters["episodes"], {g["name"]: g["lr"] for g in self.optimizer.param_groups}))
        return result

    monkeypatch.setattr(Trainer, "update", recording)
    out = tmp_path / "run"
    assert train_main(["--preset", "smoke", "--output", str(out), "--no-progress", "--episodes", "6",
                       "--set", "optim.lr=1e-3", "--set", "optim.lr_end=5e-4", "--set", "optim.critic_lr=2e-3",
                       "--set", "optim.alpha_lr=1e-4"]) == 0
    assert len(seen) >= 2
    for episodes, lrs in seen:
        scale = 1.0 - 0.5 * min(episodes / 6, 1.0)
        assert lrs == pytest.approx({"encoder": 2e-3 * scale, "critic": 2e-3 * scale, "actor": 1e-3 * scale,
                                     "decoder": 1e-3 * scale, "alpha": 1e-4 * scale})
    saved = load_checkpoint(out)["optimizer"]["param_groups"]
    assert {g["name"]: g["lr"] for g in saved} == pytest.approx(seen[-1][1])


REVALIDATE = ["--preset", "smoke", "--no-progress", "--episodes", "8", "--set", "train.threads=1",
              "--set", "train.eval_every=1", "--set", "train.eval_episodes=3"]


def _same_state(a: dict, b: dict) -> bool:
    return all(a[m].keys() == b[m].keys() and all(torch.equal(a[m][k], b[m][k]) for k in a[m])
               for m in ("encoder", "actor"))


def test_revalidation_keeps_the_best_over_all_episodes_and_leaves_training_unchanged(tmp_path):
    """``train.revalidate_top``: the candidates are the best evaluations of the log; each flies
    the fresh episodes; ``best_policy.pt`` holds the one best over all its episodes; training and
    the last networks are those of the same run without it, to the last bit."""
    plain, checked = tmp_path / "plain", tmp_path / "revalidated"
    assert train_main([*REVALIDATE, "--output", str(plain)]) == 0
    summary = train([*REVALIDATE, "--output", str(checked), "--set", "train.revalidate_top=3",
                     "--set", "train.revalidate_episodes=4"])

    def training(folder):
        return [{k: v for k, v in r.items() if not k.startswith("time/")} for r in read_csv(folder / "progress.csv")]
    assert training(plain) == training(checked)
    state = load_checkpoint(checked)
    assert _same_state(state["policy"], load_checkpoint(plain)["policy"])  # the last policy, restored

    evaluations = [r for r in read_csv(checked / "progress.csv") if r.get("eval/success_rate") is not None]
    best = sorted(evaluations, key=lambda r: (-r["eval/success_rate"], -r["eval/return"], r["train/episodes"]))[:3]
    rows = summary["revalidation"]
    assert sorted(r["episodes"] for r in rows) == sorted(int(r["train/episodes"]) for r in best)
    assert [c["episodes"] for c in state["candidates"]] == [int(r["train/episodes"]) for r in best]
    assert sum(r["kept"] for r in rows) == 1 and rows[0]["kept"]
    for r in rows:
        assert 0.0 <= r["revalidation_success_rate"] <= 1.0 and r["episodes_flown"] == 7
        assert r["success_rate"] == pytest.approx((3 * r["evaluation_success_rate"] + 4 * r["revalidation_success_rate"]) / 7)
    assert [(r["success_rate"], r["return"]) for r in rows] == sorted(
        ((r["success_rate"], r["return"]) for r in rows), reverse=True)
    kept = next(c for c in state["candidates"] if c["episodes"] == rows[0]["episodes"])
    policy = load_checkpoint(checked / "best_policy.pt")
    assert _same_state(policy["policy"], kept["policy"])
    assert policy["counters"]["episodes"] == kept["episodes"]
    assert state["revalidation"] == rows


def test_a_run_stopped_before_its_revalidation_does_it_on_resume(tmp_path, capsys):
    """A checkpoint of a finished run whose re-validation had not run (killed in it): ``--resume``
    flies it, and gives what the uninterrupted run gave; the printout names the kept episode."""
    out = tmp_path / "run"
    argv = [*REVALIDATE, "--output", str(out), "--set", "train.revalidate_top=2", "--set", "train.revalidate_episodes=3"]
    first = train(argv)["revalidation"]
    state = load_checkpoint(out)
    state["revalidation"] = None
    save_checkpoint(out, {k: v for k, v in state.items() if k not in ("format", "format_version", "code_version")})
    (out / "best_policy.pt").unlink()
    capsys.readouterr()
    again = train(["--resume", str(out), "--no-progress"])["revalidation"]
    assert again == first
    assert load_checkpoint(out / "best_policy.pt")["counters"]["episodes"] == first[0]["episodes"]
    assert f"episode {first[0]['episodes']:5d}" in capsys.readouterr().out


def test_policy_average_is_the_hand_computed_moving_average():
    """Two updates of a module with BatchNorm: every float tensor is ``decay * avg + (1 - decay) *
    live``, the integer batch count is copied; the live module is untouched."""
    from sacfae.trainer import PolicyAverage

    net = torch.nn.Sequential(torch.nn.Linear(2, 3), torch.nn.BatchNorm1d(3))
    start = {k: v.clone() for k, v in net.state_dict().items()}
    average = PolicyAverage({"net": net}, decay=0.75)
    expected = {k: v.clone().double() for k, v in start.items() if v.is_floating_point()}
    for step in range(2):
        with torch.no_grad():
            for p in net.parameters():
                p.add_(torch.randn_like(p))
        net.train()
        net(torch.randn(5, 2))  # moves BatchNorm's running statistics and its batch count
        average.update()
        for k, v in net.state_dict().items():
            if v.is_floating_point():
                expected[k] = 0.75 * expected[k] + 0.25 * v.double()
    for k, v in average.state["net"].items():
        if v.is_floating_point():
            torch.testing.assert_close(v.double(), expected[k], rtol=1e-6, atol=1e-7)
        else:
            assert torch.equal(v, net.state_dict()[k]) and int(v) == 2
    assert not torch.equal(average.state["net"]["0.weight"], net.state_dict()["0.weight"])


AVERAGE = ["--preset", "smoke", "--no-progress", "--episodes", "6", "--set", "train.threads=1",
           "--set", "train.eval_every=2"]


def test_the_averaged_policy_is_flown_and_kept_while_training_stays_the_same(tmp_path, monkeypatch):
    """``train.policy_average``: training columns and the last networks as without it; with a
    decay of ~0 the average is the live policy, so the evaluations match the plain run's to the
    bit (the swap itself changes nothing); with 0.9 each evaluation flies the average of that
    moment, not the live networks, and the kept policy is the average of its evaluation."""
    from sacfae.trainer import Trainer

    flown, evaluate = {}, Trainer.evaluate

    def recording(self):
        if self.average is not None:
            flown[int(self.counters["episodes"])] = (self._policy_state(), {
                n: {k: v.detach().cpu().clone() for k, v in sd.items()} for n, sd in self.average.state.items()})
        return evaluate(self)

    monkeypatch.setattr(Trainer, "evaluate", recording)
    runs = {}
    for name, decay in (("plain", None), ("zero", 1e-12), ("slow", 0.9)):
        flown.clear()
        out = tmp_path / name
        extra = [] if decay is None else ["--set", f"train.policy_average={decay}"]
        assert train_main([*AVERAGE, "--output", str(out), *extra]) == 0
        runs[name] = out
    assert len(flown) >= 2

    def columns(folder, prefixes):
        return [{k: v for k, v in r.items() if k.startswith(prefixes)} for r in read_csv(folder / "progress.csv")]
    training = ("train/", "loss/", "reward/")
    assert columns(runs["plain"], training) == columns(runs["zero"], training) == columns(runs["slow"], training)
    assert columns(runs["plain"], ("eval/",)) == columns(runs["zero"], ("eval/",))
    last = load_checkpoint(runs["plain"])["policy"]
    assert _same_state(load_checkpoint(runs["slow"])["policy"], last)  # the live networks are back
    for acting, average in flown.values():
        assert _same_state(acting, average)
    kept = load_checkpoint(runs["slow"] / "best_policy.pt")
    assert _same_state(kept["policy"], flown[kept["counters"]["episodes"]][0])
    assert not _same_state(kept["policy"], last)


def test_a_resumed_run_goes_on_from_its_saved_average(tmp_path, monkeypatch):
    from sacfae.trainer import PolicyAverage

    out = tmp_path / "run"
    assert train_main([*AVERAGE, "--output", str(out), "--episodes", "4", "--set", "train.policy_average=0.9"]) == 0
    saved = load_checkpoint(out)["policy_average"]
    loaded, load = [], PolicyAverage.load_state_dict

    def recording(self, state):
        load(self, state)
        loaded.append({n: {k: v.clone() for k, v in sd.items()} for n, sd in self.state.items()})

    monkeypatch.setattr(PolicyAverage, "load_state_dict", recording)
    assert train_main(["--resume", str(out), "--episodes", "6", "--no-progress"]) == 0
    assert len(loaded) == 1 and _same_state(loaded[0], saved)
