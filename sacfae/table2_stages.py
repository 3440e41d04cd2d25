"""One stage of the Table 2 grid and how it runs: shared by the local loop (:mod:`sacfae.table2`)
and the Ray backend (:mod:`sacfae.table2_ray`), so neither imports the other's module for it.

A stage is a ``sacfae-train`` or ``sacfae-evaluate`` command and the folder it fills. Running one
(:func:`run_stage`) skips it when its results exist (a finished training, an evaluation's
``metrics.json``), resumes an unfinished training, and otherwise runs the command in this process.

Provenance: every stage that runs appends a record (the command, the git commit of the code it ran
and whether that work tree had uncommitted changes, as of the process's first stage
(:func:`loaded_code`), the time, the host, the exit code) to
``OUT/provenance/<stage folder name>.json``, so a resumed training lists every commit it ran at.
It lives beside the stage folders, not in them, because a run folder may hold only its run's own
files (``sacfae.run_folder``: anything else there stops ``--resume``). Stages kept from an earlier
run are not touched. ``sacfae.table2_export`` copies these into ``commands.txt``.
"""

from __future__ import annotations

import datetime
import json
import platform
import shlex
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from .checkpoint import CheckpointError, load_checkpoint
from .cli import EXIT_INTERRUPTED, EXIT_TERMINATED, evaluate_main, train_main

__all__ = ["Stage", "StageError", "StageInterrupted", "run_state", "run_stage", "git_commit", "loaded_code", "provenance_path", "write_provenance",
           "PROVENANCE"]

PROVENANCE = "provenance"
"""The folder, beside the stage folders, of the stages' provenance records (module docstring)."""

_ROOT = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Stage:
    """One step of the plan: ``kind`` is ``train``, ``eval`` or ``reference``; ``after`` is the
    training folder whose run it needs first (an evaluation its checkpoint, a reference row the
    env config of the first run), or ``None``."""

    kind: str
    folder: Path
    argv: list[str]
    after: Path | None = None

    @property
    def command(self) -> str:
        return "sacfae-train" if self.kind == "train" else "sacfae-evaluate"


class StageError(RuntimeError):
    """A stage's command exited with an error (the Ray backend retries these)."""


class StageInterrupted(RuntimeError):
    """A training stopped by Ctrl-C or SIGTERM after its checkpoint: nothing after it may run (an
    evaluation would score an unfinished run); the same command resumes it. ``code`` is its exit
    status (130 / 143)."""

    def __init__(self, message: str, code: int):
        super().__init__(message)
        self.code = code


def run_state(folder: Path, episodes: int | None = None) -> str:
    """'new' (no run there), 'done' (reached ``episodes``, default its config's), 'partial'
    (resume it) or 'restored': a run folder brought back from an export
    (:func:`sacfae.table2_export.restore`: its ``summary.json`` and ``config.json``, no
    checkpoint) short of ``episodes``, which cannot be resumed. A restored run that reached
    ``episodes`` is 'done' (its evaluation is kept)."""
    if not (folder / "checkpoint.pt").exists():
        if (folder / "summary.json").is_file() and (folder / "config.json").is_file():
            counted = json.loads((folder / "summary.json").read_text()).get("counters", {}).get("episodes", 0)
            return "done" if counted >= _target(folder, episodes) else "restored"
        return "new"
    try:
        payload = load_checkpoint(folder)
    except CheckpointError:
        return "partial"  # let --resume report what is wrong with it
    return "done" if payload["counters"]["episodes"] >= _target(folder, episodes) else "partial"


def _target(folder: Path, episodes: int | None) -> int:
    return episodes or json.loads((folder / "config.json").read_text())["train"]["episodes"]


def git_commit(root: Path = _ROOT) -> dict:
    """``{"commit": <sha or None>, "dirty": <bool or None>}`` of the checkout this package runs
    from (``None`` where it is not a git work tree or git is missing)."""
    def git(*args):
        return subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True, timeout=20)

    try:
        head = git("rev-parse", "HEAD")
        if head.returncode:
            return {"commit": None, "dirty": None}
        status = git("status", "--porcelain", "--untracked-files=no")
        return {"commit": head.stdout.strip(), "dirty": bool(status.stdout.strip())}
    except (OSError, subprocess.SubprocessError):
        return {"commit": None, "dirty": None}


_LOADED_CODE: dict | None = None


def loaded_code() -> dict:
    """:func:`git_commit` as of this process's first stage: the code the stages run (modules are
    loaded once), even when the checkout is committed to while they run."""
    global _LOADED_CODE
    if _LOADED_CODE is None:
        _LOADED_CODE = git_commit()
    return _LOADED_CODE


def provenance_path(folder: Path) -> Path:
    """Where the provenance of the stage filling ``folder`` goes: ``<parent>/provenance/<name>.json``."""
    return folder.parent / PROVENANCE / f"{folder.name}.json"


def write_provenance(folder: Path, command: str, argv: list[str], seconds: float | None = None,
                     exit_code: int | None = None, code: dict | None = None) -> Path:
    """Append one record (command line, git commit, time, host) to :func:`provenance_path`.
    ``code``: the :func:`git_commit` of the code the stage ran (default: the checkout's now)."""
    path = provenance_path(folder)
    path.parent.mkdir(parents=True, exist_ok=True)
    records = []
    if path.is_file():
        try:
            records = json.loads(path.read_text())["runs"]
        except (ValueError, KeyError, TypeError):
            records = []
    records.append({"command": f"{command} {shlex.join(argv)}", "argv": [command, *argv], **(code or git_commit()),
                    "finished_utc": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                    "seconds": None if seconds is None else round(seconds, 1), "exit_code": exit_code,
                    "host": platform.node(), "python": sys.version.split()[0]})
    path.write_text(json.dumps({"runs": records}, indent=2) + "\n")
    return path


def run_stage(stage: Stage, label: str, episodes: int | None, device: str) -> float:
    """Run one stage unless its results exist (a finished training, an evaluation's
    ``metrics.json``); a training left unfinished resumes from its checkpoint. Returns the
    seconds it took (0 when kept); raises :class:`StageError` when its command fails and
    :class:`StageInterrupted` when a training stopped on a signal. A stage that ran records its
    provenance (module docstring)."""
    argv = stage.argv
    if stage.kind == "train":
        state = run_state(stage.folder, episodes)
        if state == "done":
            print(f"{label} train {stage.folder}: finished earlier, kept", flush=True)
            return 0.0
        if state == "restored":
            raise StageError(f"{label} train {stage.folder}: restored from an export without its checkpoint, "
                             f"short of {_target(stage.folder, episodes)} episodes: it cannot be resumed (move the "
                             "folder away to train it again)")
        if state == "partial":
            argv = ["--resume", str(stage.folder), "--device", device]
            if episodes is not None:
                argv += ["--episodes", str(episodes)]
    elif (stage.folder / "metrics.json").exists():
        print(f"{label} eval {stage.folder}: done earlier, kept", flush=True)
        return 0.0
    command = stage.command
    print(f"{label} {command} {shlex.join(argv)}", flush=True)
    code = loaded_code()  # the checkout may move on while a long stage runs
    t0 = time.perf_counter()
    try:
        rc = train_main(argv) if stage.kind == "train" else evaluate_main(argv)
    except SystemExit as exc:  # argparse errors and explicit exits
        rc = 0 if exc.code is None else exc.code if isinstance(exc.code, int) else 2
    seconds = time.perf_counter() - t0
    write_provenance(stage.folder, command, argv, seconds, rc, code=code)
    if stage.kind == "train" and rc in (EXIT_INTERRUPTED, EXIT_TERMINATED):
        raise StageInterrupted(f"{label} {stage.folder.name} stopped after its checkpoint", rc)
    if rc:
        raise StageError(f"{label} {command} {shlex.join(argv)} exited with {rc}")
    print(f"{label} {stage.kind} {stage.folder}: {seconds:.0f} s", flush=True)
    return seconds
