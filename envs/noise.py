"""Depth sensor noise (paper §4.1, docs/DESIGN.md §2).

The paper adds zero-mean Gaussian noise of variance 0.1 m² to the depth images. Here it is
added in metres to the rendered z-depth and the result is clipped back to ``[near, far]``
(docs/DESIGN.md §2: "applied in metres before clipping"; the renderer already reports misses as ``far``
and too-near hits as ``near``, so clipping after the noise keeps the valid range). Optional
extras, off by default: a range-proportional Gaussian term (std = ``range_std_ratio`` · depth,
how stereo error grows with distance) and pixel dropout (each pixel independently replaced by
``dropout_value``, default ``far`` = "no return"). Every draw goes through the
``torch.Generator`` passed in (docs/DESIGN.md §8.3), on the depth's device.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch

from .config_tree import ConfigError


@dataclass(frozen=True)
class NoiseConfig:
    """Sensor noise settings; ``NoiseConfig()`` is the paper's (variance 0.1 m², nothing else)."""

    enabled: bool = True
    """Master switch; ``False`` returns the clean depth."""
    variance: float = 0.1
    """Variance (m²) of the additive Gaussian, paper §4.1."""
    range_std_ratio: float = 0.0
    """Extra Gaussian std per metre of depth (0 = off)."""
    dropout: float = 0.0
    """Probability that a pixel is dropped (0 = off)."""
    dropout_value: float | None = None
    """Value of dropped pixels (metres); None = the camera's ``far``."""

    def __post_init__(self):
        for name in ("variance", "range_std_ratio"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ConfigError(f"NoiseConfig.{name} must be a finite number >= 0, got {value!r}")
        if not isinstance(self.enabled, bool):
            raise ConfigError(f"NoiseConfig.enabled must be true or false, got {self.enabled!r}")
        if not (0.0 <= self.dropout < 1.0):
            raise ConfigError(f"NoiseConfig.dropout must lie in [0, 1), got {self.dropout!r}")
        if self.dropout_value is not None and not math.isfinite(self.dropout_value):
            raise ConfigError(f"NoiseConfig.dropout_value must be finite or None, got {self.dropout_value!r}")


    @property
    def active(self) -> bool:
        """Whether this config changes any pixel."""
        return self.enabled and (self.variance > 0 or self.range_std_ratio > 0 or self.dropout > 0)


class GaussianNoise:
    """Applies :class:`NoiseConfig` noise to depth images in place."""

    def __init__(self, config: NoiseConfig | None = None):
        if config is not None and not isinstance(config, NoiseConfig):
            raise TypeError(f"config must be a NoiseConfig or None, got {type(config).__name__}")
        self.config = config or NoiseConfig()

    def apply_(self, depth: torch.Tensor, near: float, far: float,
               generator: torch.Generator | None = None) -> torch.Tensor:
        """Add noise to ``depth`` (any shape, metres) in place, clip to [near, far], return it."""
        cfg = self.config
        if not cfg.enabled:
            return depth
        if generator is not None and generator.device.type != depth.device.type:
            raise ValueError(f"generator is on {generator.device}, depth on {depth.device}; "
                             f"pass a generator on the camera's device")
        noise = torch.randn(depth.shape, generator=generator, device=depth.device, dtype=depth.dtype)
        if cfg.range_std_ratio > 0:
            std = torch.sqrt(cfg.variance + (cfg.range_std_ratio * depth) ** 2)
            depth.addcmul_(noise, std)
        else:  # constant std: no per-pixel std tensor
            depth.add_(noise, alpha=math.sqrt(cfg.variance))
        depth.clamp_(near, far)
        if cfg.dropout > 0:
            drop = torch.rand(depth.shape, generator=generator, device=depth.device) < cfg.dropout
            depth.masked_fill_(drop, far if cfg.dropout_value is None else cfg.dropout_value)
        return depth

    def __repr__(self) -> str:
        return f"GaussianNoise({self.config})"
