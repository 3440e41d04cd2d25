"""DepthCamera: N pinhole z-depth cameras over a :class:`~sacfae.envs.Scene` (docs/DESIGN.md §2), as a
:class:`~sacfae.envs.nav_config.CameraConfig` (``NavConfig.camera``) describes them.

Intrinsics: square pixels, ``fx = fy = (W/2) / tan(hfov/2)``, ``cx = W/2``, ``cy = H/2``; rays
through pixel centres; row 0 is the top, column 0 the left. Defaults 160×120, 120° HFOV
(fx = 46.188 px, VFOV 104.82°), near 0.1 m, far 15 m. Camera frame FLU: optical axis = body +x,
image right = body −y, image up = body +z. Output: z-depth (distance along the optical axis),
float32 metres, ``(N, H, W)``; misses read ``far``, hits nearer than ``near`` read ``near`` and
still occlude. ``supersample = s > 1`` casts s×s rays per pixel (the intrinsics above scaled by
s) and keeps the nearest: a min-pool of the finer image, so thin obstacles do not fall between rays.

Poses are world poses of the camera: ``pos (N, 3)`` and ``quat (N, 4)`` wxyz (normalised in the
kernel), float32 tensors on the scene's device. The kernel writes straight into a torch buffer
through a zero-copy ``wp.from_torch`` view. On CUDA the launch is captured once in a CUDA graph
(poses are copied into fixed input buffers first; the graph is re-captured if the scene
reallocates its Warp buffers, see ``Scene.version``; BVH rebuilds happen outside the capture).

``validate=True`` (default) checks shapes, dtypes and devices (free) and that the poses are finite
(one ``torch.isfinite(...).all()``: a device-to-host sync on CUDA, a few microseconds; pass
``validate=False`` in a tight GPU loop whose poses you trust).
"""

from __future__ import annotations

import math
import warnings

import torch
import warp as wp

from . import render
from .nav_config import ACCELS, CameraConfig
from .noise import GaussianNoise
from .scene import Scene
from .screen_bins import ScreenBins

class DepthCamera:
    """Batched z-depth camera: one camera per env of ``scene``, as ``config`` describes it.

    ``config.noise`` is applied by :meth:`render` when a generator is passed (the env passes its
    own); ``config.depth_period`` / ``frame_stack`` are the env's business. ``validate``,
    ``cuda_graph``, ``bin_size`` and ``bin_capacity`` tune the renderer, not the image.
    """

    def __init__(self, scene: Scene, config: CameraConfig | None = None, *, validate: bool = True,
                 cuda_graph: bool = True, bin_size: tuple[int, int] = (16, 8), bin_capacity: int = 32):
        if not isinstance(scene, Scene):
            raise TypeError(f"scene must be a sacfae.envs.Scene, got {type(scene).__name__}")
        config = CameraConfig() if config is None else config
        if not isinstance(config, CameraConfig):
            raise TypeError(f"config must be a CameraConfig, got {type(config).__name__}")
        self.config = config
        width, height = config.width, config.height
        self.scene, self.width, self.height = scene, width, height
        self.hfov_deg, self.near, self.far, self.validate = config.hfov_deg, config.near, config.far, validate
        self.noise = GaussianNoise(config.noise) if config.noise.active else None
        self._fx = (width / 2.0) / math.tan(math.radians(config.hfov_deg) / 2.0)
        # The ray grid: s rays per pixel side with the same field of view (CameraConfig.supersample).
        s = self.supersample = config.supersample
        self._ray_shape = (height * s, width * s)
        N, dev = scene.num_envs, scene.device
        self._buf = torch.empty(N, *self._ray_shape, device=dev, dtype=torch.float32)
        self._pos = torch.zeros(N, 3, device=dev)
        self._quat = torch.zeros(N, 4, device=dev)
        self.accel = config.accel
        self.bins = (ScreenBins(N, scene.geom_type.shape[1], width * s, height * s, scene.warp.device, bin_size,
                                bin_capacity)
                     if self.accel == "bins" else None)
        self._use_graph = cuda_graph and dev.type == "cuda"
        self._graph = None
        self._graph_version = -1

    # ------------------------------------------------------------------ intrinsics (docs/DESIGN.md §2)

    @property
    def fx(self) -> float:
        """Focal length in pixels, horizontal."""
        return self._fx

    @property
    def fy(self) -> float:
        """Focal length in pixels, vertical (square pixels: = fx)."""
        return self._fx

    @property
    def cx(self) -> float:
        return self.width / 2.0

    @property
    def cy(self) -> float:
        return self.height / 2.0

    @property
    def hfov(self) -> float:
        """Horizontal field of view, radians."""
        return math.radians(self.hfov_deg)

    @property
    def vfov(self) -> float:
        """Vertical field of view, radians (104.82° = 1.8295 rad with the defaults)."""
        return 2.0 * math.atan(self.cy / self.fy)

    @property
    def intrinsics(self) -> tuple[float, float, float, float, float, float]:
        """``(fx, fy, cx, cy, near, far)`` of the output image (whatever ``supersample`` is)."""
        return (self.fx, self.fy, self.cx, self.cy, self.near, self.far)

    @property
    def _ray_intrinsics(self) -> tuple[float, float, float, float, float, float]:
        """The intrinsics of the ray grid: the output's scaled by ``supersample``. A pixel's s×s rays
        are centred on the pixel, so the pooled image keeps :attr:`intrinsics`."""
        s = self.supersample
        return (self.fx * s, self.fy * s, self.cx * s, self.cy * s, self.near, self.far)

    def _pool(self, rays: torch.Tensor, out: torch.Tensor) -> None:
        """Each pixel of ``out`` := the nearest of its s×s rays in ``rays`` (a copy when s = 1)."""
        n, h, w, s = out.shape[0], self.height, self.width, self.supersample
        if rays.data_ptr() == out.data_ptr():
            return
        if s == 1:
            out.copy_(rays)
        else:
            torch.amin(rays.view(n, h, s, w, s), dim=(2, 4), out=out)

    # ------------------------------------------------------------------ rendering

    def _check(self, name: str, t, cols: int) -> torch.Tensor:
        N = self.scene.num_envs
        if not isinstance(t, torch.Tensor):
            raise TypeError(f"{name} must be a torch.Tensor of shape ({N}, {cols}), got {type(t).__name__}")
        if tuple(t.shape) != (N, cols):
            raise ValueError(f"{name} must have shape ({N}, {cols}) (one camera per env), got {tuple(t.shape)}")
        if t.dtype != torch.float32:
            raise TypeError(f"{name} must be float32, got {t.dtype}")
        if t.device != self.scene.device:
            raise ValueError(f"{name} is on {t.device}, the scene on {self.scene.device}")
        return t.contiguous()

    def render(self, pos: torch.Tensor, quat: torch.Tensor, generator: torch.Generator | None = None,
               out: torch.Tensor | None = None) -> torch.Tensor:
        """Depth images ``(N, H, W)`` float32 metres for camera poses ``pos (N, 3)``, ``quat (N, 4)`` wxyz.

        With a ``generator`` the configured sensor noise is added (:meth:`add_noise_`); without
        one the image is clean. ``out``, if given, must be a contiguous float32 ``(N, H, W)``
        tensor on the scene's device and is filled and returned; otherwise a new tensor is returned.
        """
        pos = self._check("pos", pos, 3)
        quat = self._check("quat", quat, 4)
        if self.validate:
            finite = torch.isfinite(pos).all() & torch.isfinite(quat).all() & (quat.norm(dim=1) > 1e-6).all()
            if not bool(finite):
                raise ValueError("camera poses must be finite with non-zero quaternions; got "
                                 f"non-finite pos rows {torch.nonzero(~torch.isfinite(pos).all(1)).flatten().tolist()}, "
                                 f"bad quat rows {torch.nonzero(~(torch.isfinite(quat).all(1) & (quat.norm(dim=1) > 1e-6))).flatten().tolist()}")
        shape = (self.scene.num_envs, self.height, self.width)
        if out is not None:
            if (not isinstance(out, torch.Tensor) or tuple(out.shape) != shape or out.dtype != torch.float32
                    or out.device != self.scene.device or not out.is_contiguous()):
                raise ValueError(f"out must be a contiguous float32 tensor of shape {shape} on {self.scene.device}")
        else:
            out = torch.empty(shape, device=self.scene.device, dtype=torch.float32)
        if self._use_graph:
            self._render_graph(pos, quat)
            self._pool(self._buf, out)
        else:  # one ray per pixel renders straight into out
            rays = out if self.supersample == 1 else self._buf
            render.launch_depth(self.scene, wp.from_torch(pos, dtype=wp.vec3), wp.from_torch(quat, dtype=wp.vec4),
                                self._ray_intrinsics, wp.from_torch(rays), bins=self.bins)
            self._pool(rays, out)
        if generator is not None:
            self.add_noise_(out, generator)
        return out

    def add_noise_(self, depth: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
        """Add the configured sensor noise to clean ``depth`` (metres) in place, clipped to
        [near, far]; a no-op when the config has none."""
        if self.noise is not None:
            self.noise.apply_(depth, self.near, self.far, generator)
        return depth

    def _launch_buffers(self) -> None:
        render.launch_depth(self.scene, wp.from_torch(self._pos, dtype=wp.vec3),
                            wp.from_torch(self._quat, dtype=wp.vec4), self._ray_intrinsics, wp.from_torch(self._buf),
                            bins=self.bins)

    def _render_graph(self, pos: torch.Tensor, quat: torch.Tensor) -> None:
        """CUDA path: copy poses into the fixed inputs, replay (or first capture) the graph.

        The graph is torch's (``torch.cuda.CUDAGraph``): every Warp launch of this package runs on
        torch's current stream (``render.torch_stream``), so torch's capture records them, and a
        replay is ordered with the torch ops around it without host syncs. (Warp's own
        ``capture_begin`` on a stream taken from torch fails with "unknown stream", measured on an
        H100.)"""
        self._pos.copy_(pos)
        self._quat.copy_(quat)
        if self._graph is None or self._graph_version != self.scene.version:
            self._graph = None
            self._launch_buffers()  # loads the modules and warms up outside the capture
            try:
                graph = torch.cuda.CUDAGraph()
                with torch.cuda.graph(graph):
                    self._launch_buffers()
                self._graph, self._graph_version = graph, self.scene.version
                graph.replay()  # the capture itself did not run the launches
            except Exception as err:  # capture unsupported here: plain launches
                warnings.warn(f"CUDA graph capture failed ({err}); using plain launches", stacklevel=3)
                self._use_graph = False
                torch.cuda.synchronize(self.scene.device)
                self._launch_buffers()
            return
        self._graph.replay()

    def __repr__(self) -> str:
        rays = f", supersample={self.supersample}" if self.supersample > 1 else ""
        return (f"DepthCamera({self.width}x{self.height}{rays}, hfov={self.hfov_deg}°, near={self.near}, "
                f"far={self.far}, noise={self.config.noise}, accel={self.accel!r}, envs={self.scene.num_envs})")
