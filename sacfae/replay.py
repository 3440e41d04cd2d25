"""On-device replay of SAC transitions in a memory-conscious layout (paper §3.4, Table 1).

A TorchRL ``TensorDictReplayBuffer`` over a ``LazyTensorStorage`` on the training device, with a
transform that quantises the depth stacks on write and restores float32 on sample:

    ``uint8``   (default) depth ∈ [0, 1] stored as round(255·d): error ≤ 0.5/255 of the 15 m
                range (≈ 3 cm, a tenth of the sensor noise std of 0.316 m, docs/DESIGN.md §2); 1 byte a
                pixel, the layout SAC-AE uses for pixels.
    ``float16`` error ≤ 2⁻¹² of full scale (≤ 3.7 mm of the 15 m range); 2 bytes a pixel.
    ``float32`` exact; 4 bytes a pixel.

Each transition keeps the observation stack and the next-observation stack (4×120×160 each), so
the paper's 25,600 transitions take 25,600 × 153.7 kB ≈ 3.9 GB as uint8 (≈ 15.7 GB as float32);
:func:`bytes_per_transition` measures it from the storage itself. Rebuilding stacks from single
frames would save another ~8× but couples the buffer to the env's 10/20 Hz frame timing and
episode boundaries; at 3.9 GB on an 80 GB GPU the simpler layout wins.

Sampling is uniform with replacement (SAC-AE's ``randint`` sampling). Checkpoints do not keep
the replay (gigabytes); a resumed run refills it before updating again.

``shift > 0`` adds :class:`RandomShift` after the dequantisation: each sampled depth stack (the
observation and the next observation independently) is replicate-padded by ``shift`` pixels and
cropped back to its size at a random offset, DrQ's image augmentation (Kostrikov et al., 2020).
It is not in the paper; ``shift = 0`` (the default) leaves the sample untouched.
"""

from __future__ import annotations

from typing import Sequence

import torch
from tensordict import TensorDictBase
from torchrl.data import LazyTensorStorage, TensorDictReplayBuffer
from torchrl.data.replay_buffers import RandomSampler
from torchrl.envs.transforms import Compose, Transform

from .config import REPLAY_DTYPES

DEPTH_KEYS = ("depth", ("next", "depth"))


class QuantizeDepth(Transform):
    """Replay transform: store depth in ``dtype`` (on write, ``inv``), return float32 on sample.

    ``uint8`` maps [0, 1] to round(255·d) (inputs are clamped to [0, 1]); floats are cast.
    """

    def __init__(self, dtype: str = "uint8", keys: Sequence = DEPTH_KEYS):
        if dtype not in REPLAY_DTYPES:
            raise ValueError(f"depth dtype {dtype!r} is not accepted; accepted: "
                             f"{', '.join(REPLAY_DTYPES)}")
        keys = list(keys)
        super().__init__(in_keys=keys, out_keys=keys, in_keys_inv=keys, out_keys_inv=keys)
        self.dtype_name = dtype
        self.storage_dtype = getattr(torch, dtype)

    def _inv_apply_transform(self, depth: torch.Tensor) -> torch.Tensor:
        if self.storage_dtype == torch.uint8:
            from .envs.depth_codec import depth_to_uint8
            return depth_to_uint8(depth)
        return depth.to(self.storage_dtype)

    def _apply_transform(self, stored: torch.Tensor) -> torch.Tensor:
        if stored.dtype == torch.uint8:
            from .envs.depth_codec import uint8_to_depth
            return uint8_to_depth(stored)
        return stored.to(torch.float32)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict)


class RandomShift(Transform):
    """Sample-side transform: shift each image stack by up to ``pad`` pixels (DrQ's augmentation).

    Every ``(..., C, H, W)`` entry of ``keys`` is replicate-padded by ``pad`` pixels on each side
    and cropped back to ``H × W`` at an offset drawn uniformly from ``{0, …, 2·pad}²`` per
    sample (the C frames of one stack move together; each key draws its own offsets). Written
    entries pass through unchanged (no ``inv``).
    """

    def __init__(self, pad: int, keys: Sequence = DEPTH_KEYS):
        if not (isinstance(pad, int) and not isinstance(pad, bool) and pad >= 1):
            raise ValueError(f"pad={pad!r} must be an integer >= 1")
        keys = list(keys)
        super().__init__(in_keys=keys, out_keys=keys)
        self.pad = pad

    def _apply_transform(self, depth: torch.Tensor) -> torch.Tensor:
        c, h, w = depth.shape[-3:]
        if self.pad > min(h, w) // 2:
            raise ValueError(f"shift pad={self.pad} is more than half of the {h}x{w} image")
        x = depth.reshape(-1, c, h, w)
        n, p = x.shape[0], self.pad
        padded = torch.nn.functional.pad(x, (p, p, p, p), mode="replicate")
        dy = torch.randint(0, 2 * p + 1, (n, 1), device=x.device)
        dx = torch.randint(0, 2 * p + 1, (n, 1), device=x.device)
        rows = (torch.arange(h, device=x.device) + dy)[:, None, :, None].expand(n, c, h, w + 2 * p)
        cols = (torch.arange(w, device=x.device) + dx)[:, None, None, :].expand(n, c, h, w)
        return padded.gather(2, rows).gather(3, cols).reshape(depth.shape)

    def forward(self, tensordict: TensorDictBase) -> TensorDictBase:
        return self._call(tensordict)


def make_replay(
    capacity: int,
    batch_size: int,
    device: torch.device | str = "cpu",
    depth_dtype: str = "uint8",
    depth_keys: Sequence = DEPTH_KEYS,
    shift: int = 0,
) -> TensorDictReplayBuffer:
    """Replay of ``capacity`` transitions on ``device``; ``sample()`` returns ``batch_size``.

    Stored entries are TensorDicts with (at least) ``depth``, ``state``, ``action`` and
    ``("next", ·)`` for ``depth``, ``state``, ``reward``, ``done``, ``terminated``. The storage
    is allocated on the first ``extend`` (lazily, from the first batch's shapes). ``shift``:
    :class:`RandomShift`'s pad for every sample (0: none).
    """
    if capacity <= 0 or batch_size <= 0:
        raise ValueError(f"capacity={capacity} and batch_size={batch_size} must be > 0")
    if not (isinstance(shift, int) and not isinstance(shift, bool) and shift >= 0):
        raise ValueError(f"shift={shift!r} must be an integer >= 0")
    transform = QuantizeDepth(depth_dtype, depth_keys)
    if shift:
        transform = Compose(transform, RandomShift(shift, depth_keys))
    return TensorDictReplayBuffer(
        storage=LazyTensorStorage(capacity, device=torch.device(device)),
        sampler=RandomSampler(),
        batch_size=batch_size,
        transform=transform,
    )


def bytes_per_transition(replay: TensorDictReplayBuffer) -> int:
    """Bytes one stored transition occupies, measured from the allocated storage."""
    storage = replay.storage
    if not storage.initialized:
        raise RuntimeError("the replay's storage is allocated on the first extend(); "
                           "add data before measuring it")
    # Every leaf of the storage has the capacity as its leading dim, so one slot is a transition.
    slot = storage.get(0)
    return sum(t.numel() * t.element_size() for t in slot.values(include_nested=True, leaves_only=True))
