"""The folder of one training run: what may be written there, and by whom.

A run folder holds exactly :data:`RUN_FILES`. :func:`open_run_folder` decides, before anything is
written, whether a run may start or continue there, and takes an exclusive lock for the process's
lifetime, so no run is ever overwritten or mixed with another:

- a new run needs a missing or empty folder; a folder holding a run (``config.json``) is refused
  unless ``restart`` is given (then exactly the run's own files are removed first), and a folder
  holding anything else (a user's own ``progress.csv``, say) is always refused;
- ``resume`` needs a run folder with a checkpoint; a run killed before its first checkpoint has
  nothing to resume (``restart`` starts it over). Other files beside the run (an evaluation an
  earlier version let in) do not stop a resume, which writes only the run's own names;
- a second process on a locked folder is refused at once, naming the holder's pid;
- temporary files left by a process killed mid-write (``.checkpoint.pt.tmp-<pid>``, ...) are
  removed once the lock is held.

The other commands' outputs (evaluations, ``recipes/fly.py``) go through
:func:`check_output_folder`: never into a run folder or below one (it would stop being resumable,
as a folder with other files is refused), never into a folder holding files of another kind.
"""

from __future__ import annotations

import fcntl
import fnmatch
import os
import shutil
from pathlib import Path

__all__ = ["RUN_FILES", "RunFolderError", "RunFolder", "open_run_folder", "is_run_folder", "check_output_folder"]

RUN_FILES = ("config.json", "progress.csv", "checkpoint.pt", "best_policy.pt", "learning_curve.png",
             "summary.json", "tensorboard", "final_evaluation", ".lock")
"""Every name a run writes into its folder (``tensorboard`` and ``final_evaluation`` are folders)."""
_TEMP_PREFIXES = (".checkpoint.pt.tmp-", ".best_policy.pt.tmp-", "config.json.tmp", "progress.csv.tmp")


class RunFolderError(ValueError):
    """A run folder that this run may not write into; the message says what to do instead."""


def is_run_folder(path: Path) -> bool:
    """A training run's folder: its config beside its log, checkpoint or lock file, or a lock held
    now (a run that is starting has not written its config yet)."""
    if (path / "config.json").is_file() and any((path / n).exists() for n in (".lock", "progress.csv",
                                                                            "checkpoint.pt")):
        return True
    return _lock_holder(path) is not None


def _lock_holder(path: Path) -> str | None:
    """The pid a live run wrote into ``path/.lock`` while it holds the lock, else ``None``
    (nothing is created or changed)."""
    try:
        fd = os.open(path / ".lock", os.O_RDONLY)
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return os.read(fd, 32).decode(errors="replace").strip() or "?"
    else:
        fcntl.flock(fd, fcntl.LOCK_UN)
        return None
    finally:
        os.close(fd)


def check_output_path(path: str | os.PathLike, flag: str = "--output") -> None:
    """``RunFolderError`` if ``path`` can never be a folder: it, or a folder above it, is a file."""
    path = Path(path)
    for p in (path, *path.parents):
        if p.exists():
            if not p.is_dir():
                where = "is a file" if p == path else f"lies under {p}, which is a file"
                raise RunFolderError(f"{flag} {path} {where}; give a folder")
            return


def check_outside_runs(path: str | os.PathLike, flag: str = "--output") -> None:
    """``RunFolderError`` if ``path`` is a training run's folder or lies inside one (only the run
    writes there, so that it stays resumable)."""
    path = Path(path)
    for p in (path, *path.parents):
        if p.is_dir() and is_run_folder(p):
            where = "is" if p == path else f"lies inside {p}, which is"
            raise RunFolderError(f"{flag} {path} {where} a training run's folder; only the run writes there (so "
                                 "it stays resumable): choose another folder")


def check_output_folder(path: str | os.PathLike, own: tuple[str, ...], flag: str = "--output") -> None:
    """``RunFolderError`` (nothing written) unless ``path`` may take a command's files, whose
    names match the glob patterns ``own``: a new or empty folder, or one holding only such files;
    never a training run's folder or a folder inside one, never one under a file."""
    path = Path(path)
    check_output_path(path, flag)
    check_outside_runs(path, flag)
    if path.is_dir():
        foreign = sorted(e.name for e in path.iterdir()
                         if not any(fnmatch.fnmatch(e.name, pattern) for pattern in own))
        if foreign:
            raise RunFolderError(f"{flag} {path} holds other files ({', '.join(foreign[:3])}"
                                 f"{', ...' if len(foreign) > 3 else ''}); choose a new or empty folder")


class RunFolder:
    """An open, locked run folder (see :func:`open_run_folder`); :meth:`close` releases the lock."""

    def __init__(self, path: Path, lock_fd: int, resumed: bool):
        self.path, self._fd, self.resumed = path, lock_fd, resumed

    def close(self) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None

    def __enter__(self) -> "RunFolder":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _lock(path: Path) -> int:
    fd = os.open(path / ".lock", os.O_RDWR | os.O_CREAT, 0o644)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        holder = os.read(fd, 32).decode(errors="replace").strip() or "?"
        os.close(fd)
        raise RunFolderError(f"{path} is in use by another run (pid {holder}); wait for it or choose another "
                             "--output") from None
    os.ftruncate(fd, 0)
    os.write(fd, str(os.getpid()).encode())
    return fd


def _remove_temp_files(path: Path) -> None:
    for entry in path.iterdir():
        if entry.name.startswith(_TEMP_PREFIXES):
            entry.unlink()


def open_run_folder(path: str | os.PathLike, *, resume: bool = False, restart: bool = False) -> RunFolder:
    """Check and lock ``path`` for a new (``resume=False``) or continued run; see the module
    docstring. Raises :class:`RunFolderError` (nothing written) when the run may not go there."""
    path = Path(path)
    if resume and restart:
        raise RunFolderError("--resume and --restart contradict each other: continue the run or start it over")
    if path.exists() and not path.is_dir():
        raise RunFolderError(f"--output {path} is a file; give a folder for the run")
    entries = sorted(p.name for p in path.iterdir()) if path.is_dir() else []
    foreign = [name for name in entries if name not in RUN_FILES and not name.startswith(_TEMP_PREFIXES)]
    is_run = "config.json" in entries
    if foreign and not (resume and is_run):  # a resume writes only the run's names: others stay untouched
        what = "a run and other files" if is_run else "files that are not a sacfae run"
        raise RunFolderError(f"{path} holds {what} ({', '.join(foreign[:3])}{', ...' if len(foreign) > 3 else ''}); "
                             "choose another --output")
    if resume:
        if not is_run:
            raise RunFolderError(f"--resume: {path} holds no run (no config.json)")
        holder = _lock_holder(path)
        if holder is not None:
            raise RunFolderError(f"{path} is in use by another run (pid {holder}); wait for it or choose another "
                                 "--output")
        if "checkpoint.pt" not in entries:
            raise RunFolderError(f"--resume: {path} has no checkpoint yet (the run stopped before its first); "
                                 "start it over with --restart")
    elif is_run and not restart:
        state = "with a checkpoint" if "checkpoint.pt" in entries else "without a checkpoint yet"
        raise RunFolderError(f"{path} already holds a run ({state}); --resume to continue it, --restart to start "
                             "it over, or choose another --output")
    path.mkdir(parents=True, exist_ok=True)
    fd = _lock(path)
    try:
        _remove_temp_files(path)
        if restart:
            for name in RUN_FILES:
                target = path / name
                if name == ".lock" or not target.exists():
                    continue
                shutil.rmtree(target) if target.is_dir() else target.unlink()
    except BaseException:
        os.close(fd)
        raise
    return RunFolder(path, fd, resumed=resume)
