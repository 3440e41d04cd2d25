"""One picture convention for depth and outcomes, shared by every plot and video of the project
(evaluation reports, ``recipes/fly.py``, ``recipes/render_demo.py``).

Depth: z-depth in **metres**, colour map :data:`DEPTH_CMAP` (``turbo_r``): near = dark red,
far = dark blue, the range fixed to the camera's ``[near, far]`` (0.1-15 m by default) so colours
mean the same distance in every picture, always with a colour bar labelled "z-depth (m)".
Outcomes: :data:`OUTCOME_COLOURS` (success green, crash red, timeout orange).

matplotlib is imported on first use, with the file-only ``Agg`` backend.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["DEPTH_CMAP", "DEPTH_LABEL", "OUTCOME_COLOURS", "pyplot", "show_depth", "write_depth_gif"]

DEPTH_CMAP = "turbo_r"
"""Near = dark red, far = dark blue."""
DEPTH_LABEL = "z-depth (m)"
OUTCOME_COLOURS = {"success": "#1a9850", "crash": "#d73027", "timeout": "#fc8d59", "unknown": "#777777"}


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (files only; never needs a display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def show_depth(ax, depth_m: np.ndarray, near: float, far: float, colorbar: bool = True, title: str | None = None):
    """Draw a depth image (metres) on ``ax`` in the project's convention; returns the image."""
    im = ax.imshow(depth_m, cmap=DEPTH_CMAP, vmin=near, vmax=far, interpolation="nearest")
    if colorbar:
        bar = ax.figure.colorbar(im, ax=ax, fraction=0.046, pad=0.03)
        bar.set_label(DEPTH_LABEL)
    ax.set_xlabel("image column (px)")
    ax.set_ylabel("image row (px)")
    if title:
        ax.set_title(title, fontsize=9)
    return im


def write_depth_gif(frames: np.ndarray, path: str | Path, near: float, far: float, durations_ms: list[int],
                    title: str = "") -> Path:
    """A GIF of depth frames ``(T, H, W)`` in metres, each with the colour bar, playing for
    ``durations_ms[t]`` per frame."""
    import imageio.v3 as iio

    plt = pyplot()
    frames = np.asarray(frames, dtype=np.float32)
    h, w = frames.shape[1:]
    fig, ax = plt.subplots(figsize=(4.6, 4.6 * h / w + 0.7), layout="constrained")
    im = show_depth(ax, frames[0], near, far, title=title)
    images = []
    for frame in frames:
        im.set_data(frame)
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
    plt.close(fig)
    iio.imwrite(path, np.stack(images), duration=list(durations_ms), loop=0)
    return Path(path)
