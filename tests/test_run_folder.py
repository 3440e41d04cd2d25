"""sacfae.run_folder and sacfae-train's folder handling: no run is ever overwritten or mixed."""

import os
import subprocess
import sys

import pytest

from sacfae.cli import train_main
from sacfae.run_folder import RunFolderError, open_run_folder

SMOKE = ["--preset", "smoke", "--device", "cpu"]


def _error(capsys, argv) -> str:
    with pytest.raises(SystemExit) as info:
        train_main(argv)
    assert info.value.code == 2
    return capsys.readouterr().err


def _files(folder):
    return sorted((p.name, p.read_bytes()) for p in folder.rglob("*") if p.is_file())


def test_a_run_without_checkpoint_is_not_overwritten_and_cannot_be_resumed(tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "config.json").write_text("{}")
    (run / "progress.csv").write_text("train/rounds\n1\n")
    before = _files(run)
    err = _error(capsys, [*SMOKE, "--output", str(run)])
    assert "already holds a run (without a checkpoint yet)" in err and "--restart" in err
    err = _error(capsys, ["--resume", str(run)])
    assert "holds no run" in err or "no checkpoint yet" in err
    assert _files(run) == before  # nothing written


def test_a_folder_with_foreign_files_is_refused_even_with_restart(tmp_path, capsys):
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "progress.csv").write_text("my own numbers")
    (mine / "notes.txt").write_text("do not touch")
    before = _files(mine)
    for extra in ([], ["--restart"]):
        err = _error(capsys, [*SMOKE, "--output", str(mine), *extra])
        assert "not a sacfae run" in err and "notes.txt" in err
    assert _files(mine) == before


def test_output_that_is_a_file_is_refused(tmp_path, capsys):
    target = tmp_path / "run"
    target.write_text("a file")
    err = _error(capsys, [*SMOKE, "--output", str(target)])
    assert "is a file" in err and target.read_text() == "a file"


def test_restart_starts_over_and_resume_continues(tmp_path, capsys):
    run = tmp_path / "run"
    assert train_main([*SMOKE, "--output", str(run), "--no-progress"]) == 0
    err = _error(capsys, [*SMOKE, "--output", str(run)])
    assert "already holds a run (with a checkpoint)" in err
    # A process killed mid-checkpoint leaves a temporary file: removed when the folder is next opened.
    (run / ".checkpoint.pt.tmp-12345").write_bytes(b"partial")
    assert train_main([*SMOKE, "--output", str(run), "--restart", "--no-progress"]) == 0
    assert not (run / ".checkpoint.pt.tmp-12345").exists()
    rows = (run / "progress.csv").read_text().splitlines()
    assert rows[1].startswith("1,")  # a new log, not appended to the old one
    err = _error(capsys, ["--resume", str(run), "--restart"])
    assert "contradict" in err


def test_two_runs_into_one_folder_at_once(tmp_path):
    run = tmp_path / "run"
    holder = subprocess.Popen([sys.executable, "-c",
                               "import sys, time\nfrom sacfae.run_folder import open_run_folder\n"
                               "f = open_run_folder(sys.argv[1])\nprint('locked', flush=True)\ntime.sleep(30)\n",
                               str(run)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(RunFolderError, match=rf"in use by another run \(pid {holder.pid}\)"):
            open_run_folder(run, restart=True)
    finally:
        holder.kill()
        holder.wait()
    # The lock dies with its process: the folder can be opened again.
    open_run_folder(run, restart=True).close()


def test_partial_temp_file_of_a_dead_writer_is_removed_on_resume(tmp_path):
    run = tmp_path / "run"
    assert train_main([*SMOKE, "--output", str(run), "--no-progress"]) == 0
    (run / f".checkpoint.pt.tmp-{os.getpid() + 1}").write_bytes(b"x")
    assert train_main(["--resume", str(run), "--episodes", "6", "--no-progress"]) == 0
    assert not any(p.name.startswith(".checkpoint.pt.tmp-") for p in run.iterdir())


def test_resume_of_a_folder_another_run_holds_names_the_holder(tmp_path):
    run = tmp_path / "run"
    with open_run_folder(run):  # a run that has not reached its first checkpoint yet
        (run / "config.json").write_text("{}")
        with pytest.raises(RunFolderError, match=f"in use by another run \\(pid {os.getpid()}\\)"):
            open_run_folder(run, resume=True)
    with pytest.raises(RunFolderError, match="no checkpoint yet"):
        open_run_folder(run, resume=True)


def test_a_run_with_other_files_beside_it_stays_resumable(tmp_path):
    run = tmp_path / "run"
    with open_run_folder(run):
        for name in ("config.json", "checkpoint.pt", "progress.csv"):
            (run / name).write_text("{}")
    (run / "metrics.json").write_text("an evaluation written here by an earlier version")
    with open_run_folder(run, resume=True) as folder:
        assert folder.resumed
    assert (run / "metrics.json").read_text().startswith("an evaluation")
    with pytest.raises(RunFolderError, match="holds a run and other files \\(metrics.json\\)"):
        open_run_folder(run, restart=True)
