"""Self-describing checkpoints (docs/DESIGN.md §8.10): state dicts + resolved config + env specs + counters +
code version, written atomically (temp file in the same folder, then ``os.replace``), and
:func:`load_policy`, which rebuilds the acting policy (encoder + actor) from the folder alone.

Layout of a run folder::

    config.json        the resolved config (also inside the checkpoint)
    checkpoint.pt      the latest checkpoint (``torch.save`` of plain dicts and tensors)
    best_policy.pt     config, specs and policy of the best greedy evaluation so far

A checkpoint holds ``config``, ``specs``, ``policy`` (encoder and actor state dicts, all
``load_policy`` needs), ``loss`` (every network incl. targets, α), ``optimizer``,
``updater_calls``, ``counters``, ``best_eval`` and ``rng`` (torch generator states). It never
holds pickled objects (``torch.load(weights_only=True)`` reads it); the replay is not kept
(gigabytes).
"""

from __future__ import annotations

import os
import subprocess
from pathlib import Path
from typing import Any

import torch
from tensordict.nn import TensorDictModuleBase
from torchrl.envs.utils import ExplorationType, set_exploration_type

from . import __version__
from .config import ConfigError, config_from_dict

FORMAT = "sacfae-checkpoint"
FORMAT_VERSION = 1
CHECKPOINT_NAME = "checkpoint.pt"
BEST_POLICY_NAME = "best_policy.pt"


class CheckpointError(RuntimeError):
    """A checkpoint that is missing, corrupt, or from an incompatible format version."""


def code_version() -> str:
    """``sacfae.__version__`` plus the git commit of the source tree when there is one."""
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                                text=True, cwd=Path(__file__).parent, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        commit = ""
    return f"{__version__}+{commit}" if commit else __version__


def checkpoint_path(path: str | os.PathLike) -> Path:
    """``path`` itself if it is a file, else ``path/checkpoint.pt``."""
    path = Path(path)
    return path / CHECKPOINT_NAME if path.is_dir() or path.suffix != ".pt" else path


def save_checkpoint(path: str | os.PathLike, state: dict[str, Any]) -> Path:
    """Write ``state`` (plus format tags and the code version) atomically; returns the file."""
    target = checkpoint_path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    payload = {"format": FORMAT, "format_version": FORMAT_VERSION,
               "code_version": code_version(), **state}
    tmp = target.with_name(f".{target.name}.tmp-{os.getpid()}")
    try:
        torch.save(payload, tmp)
        os.replace(tmp, target)  # atomic on POSIX: readers see the old or the new file
    finally:
        if tmp.exists():
            tmp.unlink()
    return target


def load_checkpoint(path: str | os.PathLike, map_location="cpu") -> dict[str, Any]:
    """Read and validate a checkpoint; raises :class:`CheckpointError` with the reason."""
    target = checkpoint_path(path)
    if not target.exists():
        raise CheckpointError(f"no checkpoint at {target}")
    try:
        payload = torch.load(target, map_location=map_location, weights_only=True)
    except Exception as err:  # torch raises several types for truncated / foreign files
        raise CheckpointError(f"{target} is not a readable checkpoint ({type(err).__name__}: "
                              f"{err}); it may be truncated or corrupt") from err
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{target} is not a {FORMAT} file")
    version = payload.get("format_version")
    if version != FORMAT_VERSION:
        raise CheckpointError(f"{target} has format_version {version!r}; this code "
                              f"({code_version()}) reads format_version {FORMAT_VERSION}")
    for key in ("config", "specs", "policy"):
        if key not in payload:
            raise CheckpointError(f"{target} lacks {key!r}")
    return payload


class EvalPolicy(TensorDictModuleBase):
    """A trained policy for flying it: ``td["depth"], td["state"] -> td["action"]``, no gradients,
    networks in ``eval()`` mode, deterministic (tanh of the mean) unless ``deterministic=False``.
    (Training acts with ``sacfae.builders.build_policy``; deployment exports
    ``sacfae.modules.export.DeterministicPolicy``.) ``config`` is the run's config."""

    def __init__(self, policy: TensorDictModuleBase, config, deterministic: bool = True):
        super().__init__()
        self.policy = policy.eval()
        self.config = config
        self.deterministic = deterministic
        self.in_keys = ["depth", "state"]
        self.out_keys = ["action"]

    def forward(self, tensordict):
        mode = ExplorationType.DETERMINISTIC if self.deterministic else ExplorationType.RANDOM
        with torch.no_grad(), set_exploration_type(mode):
            return self.policy(tensordict)

    def act(self, depth: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        """Actions (B, 4) for depth (B, 4, H, W) in [0, 1] and state (B, 9)."""
        from tensordict import TensorDict

        td = TensorDict({"depth": depth, "state": state}, batch_size=depth.shape[:1])
        return self(td).get("action")


def load_policy(path: str | os.PathLike, device="cpu", deterministic: bool = True) -> EvalPolicy:
    """Rebuild the policy of a checkpoint on ``device``: a run folder (its ``best_policy.pt``
    when the run kept one, else its ``checkpoint.pt``) or a ``.pt`` file. ``policy.config`` is
    the run's config (its ``env`` section: what the policy was trained to see)."""
    from .builders import EnvSpecs, build_agent, build_policy

    path = Path(path)
    if path.is_dir() and (path / BEST_POLICY_NAME).exists():
        path = path / BEST_POLICY_NAME

    payload = load_checkpoint(path, map_location=device)
    try:
        cfg = config_from_dict(payload["config"])
    except ConfigError as err:
        raise CheckpointError(f"{checkpoint_path(path)}: its config is incompatible with this "
                              f"code: {err}") from err
    specs = EnvSpecs.from_dict(payload["specs"])
    agent = build_agent(cfg, specs, device)
    try:
        agent.encoder.load_state_dict(payload["policy"]["encoder"])
        agent.actor.load_state_dict(payload["policy"]["actor"])
    except (RuntimeError, KeyError) as err:
        raise CheckpointError(f"{checkpoint_path(path)}: policy weights do not fit the networks "
                              f"its config describes: {err}") from err
    return EvalPolicy(build_policy(agent.encoder, agent.actor), cfg, deterministic).to(device)
