"""Deployment: the deterministic policy (encoder + actor mean action) as one plain module, exported
to ONNX (run by onnxruntime, no PyTorch needed on the drone) or TorchScript.

``DeterministicPolicy(encoder, actor)(depth, state) -> action`` computes
``mid + half_range * tanh(loc)``, which is exactly what the ``ProbabilisticActor`` of
:func:`sacfae.modules.make_actor` returns under ``ExplorationType.DETERMINISTIC``; the encoder runs
in eval mode (BatchNorm on its running statistics). ``export_policy`` writes the file and
``load_exported`` gives back a callable with the same signature, so a test can compare the two.

Both exporters PyTorch 2.13 ships for this are the tracing ones (``torch.onnx.export(...,
dynamo=False)`` and ``torch.jit.trace``; both warn that they are deprecated): the dynamo-based ONNX
exporter needs ``onnxscript``, which is not a dependency. Tracing is sound here because the policy
has no data-dependent control flow; the shape checks in ``forward`` are fixed at export time.
"""

from __future__ import annotations

import copy
import statistics
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import torch
from tensordict.nn import TensorDictModuleBase
from torch import nn

from .factories import BatchFlatten
from .heads import ActorNet

__all__ = [
    "DeterministicPolicy",
    "export_policy",
    "load_exported",
    "ExportedPolicy",
    "measure_latency",
    "EXPORT_FORMATS",
]

EXPORT_FORMATS = ("onnx", "torchscript")
_SUFFIX = {".onnx": "onnx", ".pt": "torchscript", ".ts": "torchscript"}


def _plain_encoder(encoder: nn.Module) -> nn.Module:
    """The bare encoder inside a ``make_encoder_module`` TensorDictModule (or the module itself)."""
    if isinstance(encoder, TensorDictModuleBase):
        encoder = encoder.module
    if isinstance(encoder, BatchFlatten):
        encoder = encoder.net
    if not hasattr(encoder, "feature_dim"):
        raise TypeError(
            "expected an encoder from sacfae.modules (with feature_dim), got "
            f"{type(encoder).__name__}"
        )
    return encoder


def _actor_net(actor: nn.Module) -> ActorNet:
    nets = [m for m in actor.modules() if isinstance(m, ActorNet)]
    if len(nets) != 1:
        raise TypeError(
            f"expected an actor from sacfae.modules.make_actor (one ActorNet inside), found "
            f"{len(nets)} in {type(actor).__name__}"
        )
    return nets[0]


class DeterministicPolicy(nn.Module):
    """(depth (B, C, H, W) in [0, 1], state (B, S)) -> deterministic action (B, A).

    Holds eval-mode *copies* of the encoder and the actor's network, so building it (or exporting
    it) never changes the training modules' mode or weights."""

    def __init__(self, encoder: nn.Module, actor: nn.Module):
        super().__init__()
        self.encoder = copy.deepcopy(_plain_encoder(encoder)).eval()
        self.actor = copy.deepcopy(_actor_net(actor)).eval()
        self.in_shape = tuple(self.encoder.in_shape)
        self.state_dim = self.actor.measurement.in_dim
        self.action_dim = self.actor.action_dim

    def train(self, mode: bool = True):  # a deployment module stays in eval mode
        return super().train(False)

    def forward(self, depth: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        return self.actor.deterministic_action(self.encoder(depth), state)


def _require(module: str, what: str) -> None:
    import importlib.util

    if importlib.util.find_spec(module) is None:
        raise ModuleNotFoundError(f"to {what} install {module}: pip install -e \".[export]\" (or use a .pt "
                                  "TorchScript file, which needs nothing more)")


def _format(path: Path, fmt: str | None) -> str:
    fmt = _SUFFIX.get(path.suffix) if fmt is None else fmt
    if fmt not in EXPORT_FORMATS:
        raise ValueError(
            f"cannot tell the export format of {str(path)!r} (format={fmt!r}); pass "
            f"format in {EXPORT_FORMATS} or use a suffix in {sorted(_SUFFIX)}"
        )
    return fmt


@torch.no_grad()
def export_policy(
    encoder: nn.Module, actor: nn.Module, path: str | Path, format: str | None = None
) -> Path:
    """Write the :class:`DeterministicPolicy` of ``encoder`` + ``actor`` to ``path`` (CPU, float32,
    any batch size). ``format`` is "onnx" or "torchscript"; None infers it from the suffix
    (.onnx / .pt / .ts). Inputs are named "depth" and "state", the output "action"."""
    path = Path(path)
    fmt = _format(path, format)
    policy = DeterministicPolicy(encoder, actor).cpu()
    example = (torch.rand(2, *policy.in_shape), torch.zeros(2, policy.state_dim))
    path.parent.mkdir(parents=True, exist_ok=True)
    if fmt == "onnx":
        _require("onnx", "export to ONNX")
        torch.onnx.export(
            policy,
            example,
            str(path),
            dynamo=False,
            input_names=["depth", "state"],
            output_names=["action"],
            dynamic_axes={"depth": {0: "batch"}, "state": {0: "batch"}, "action": {0: "batch"}},
        )
    else:
        torch.jit.trace(policy, example).save(str(path))
    return path


class ExportedPolicy:
    """A loaded export: ``policy(depth, state) -> action`` on CPU torch tensors, like
    :class:`DeterministicPolicy`. ``threads`` limits onnxruntime / torch intra-op threads."""

    def __init__(self, path: str | Path, format: str | None = None, threads: int | None = None):
        self.path = Path(path)
        self.format = _format(self.path, format)
        if self.format == "onnx":
            _require("onnxruntime", "run an ONNX policy")
            import onnxruntime as ort

            opts = ort.SessionOptions()
            if threads is not None:
                opts.intra_op_num_threads = threads
                opts.inter_op_num_threads = threads
            self._session = ort.InferenceSession(
                str(self.path), opts, providers=["CPUExecutionProvider"]
            )
        else:
            if threads is not None:
                torch.set_num_threads(threads)
            self._module = torch.jit.load(str(self.path), map_location="cpu").eval()

    def __call__(self, depth: torch.Tensor, state: torch.Tensor) -> torch.Tensor:
        for name, x in (("depth", depth), ("state", state)):
            if not isinstance(x, torch.Tensor) or not x.is_floating_point():
                kind = x.dtype if isinstance(x, torch.Tensor) else type(x).__name__
                hint = " (uint8 frames: x.float() / 255 gives the [0, 1] depth)" if kind == torch.uint8 else ""
                raise ValueError(f"the exported policy takes float tensors; {name} is {kind}{hint}")
        if self.format == "onnx":
            feeds = {
                "depth": depth.detach().cpu().float().numpy(),
                "state": state.detach().cpu().float().numpy(),
            }
            return torch.from_numpy(self._session.run(["action"], feeds)[0])
        with torch.no_grad():
            return self._module(depth.float(), state.float())


def load_exported(path: str | Path, format: str | None = None, threads: int | None = None):
    """Load a file written by :func:`export_policy` as an :class:`ExportedPolicy`."""
    return ExportedPolicy(path, format, threads)


def measure_latency(
    fn: Callable[..., object],
    args: Sequence[object],
    warmup: int = 10,
    repeats: int = 50,
    sync: Callable[[], None] | None = None,
) -> dict[str, float]:
    """Median / p10 / p90 wall time of ``fn(*args)`` in milliseconds after ``warmup`` calls.
    ``sync`` (e.g. ``torch.cuda.synchronize``) is called after each call so GPU time is counted."""
    if warmup < 0 or repeats < 1:
        raise ValueError(f"need warmup >= 0 and repeats >= 1, got {warmup}, {repeats}")
    for _ in range(warmup):
        fn(*args)
    if sync is not None:
        sync()
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn(*args)
        if sync is not None:
            sync()
        times.append((time.perf_counter() - t0) * 1e3)
    times.sort()
    q = statistics.quantiles(times, n=10) if len(times) > 1 else [times[0]] * 9
    return {"median_ms": statistics.median(times), "p10_ms": q[0], "p90_ms": q[-1]}
