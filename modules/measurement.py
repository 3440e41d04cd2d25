"""``MeasurementEncoder``: the state branch of the paper (§3.3, Fig. 3; docs/DESIGN.md §5) — a 2-layer MLP
that maps the measurement vector [goal in body frame, body velocity, body acceleration] (9 values
in the default env) to 128 features.

Paper Fig. 3: "Each linear layer is followed by a SiLU activation function", so both linear
layers are followed by SiLU here, the output one included (its output is concatenated with the
encoder's features and fed to further linear layers, so no bounded output is needed).

``state_scale`` (optional, one factor per entry) multiplies the state before the first layer:
the goal vector is metres up to the goal distance (20), velocities m/s, accelerations m/s², so
a fixed scale brings every entry to about [-1, 1] (``ForestNavEnv.state_scale`` gives one). It is
a buffer: saved in the state dict and exported with the network. The paper does not say how
its measurements were scaled.

``goal_direction=True`` (with ``state_scale``) feeds the goal as its unit direction and its
scaled distance instead of the scaled vector (``in_dim + 1`` inputs): the value of an action
depends on the goal's *direction* (progress ≈ velocity · direction), which an MLP reads off a
unit vector at once but must otherwise learn as a division; near the goal a raw vector shrinks
to zero and the policy's output with it.
"""

from __future__ import annotations

import torch
from torch import nn

__all__ = ["MeasurementEncoder"]


class MeasurementEncoder(nn.Module):
    """(..., in_dim) -> (..., out_dim): Linear -> SiLU -> Linear -> SiLU.

    Args:
        in_dim: length of the measurement vector (take it from the env's ``state`` spec).
        out_dim: feature size (paper: 128).
        hidden_dim: width of the hidden layer; defaults to ``out_dim``.
    """

    def __init__(self, in_dim: int, out_dim: int = 128, hidden_dim: int | None = None,
                 state_scale=None, goal_direction: bool = False):
        super().__init__()
        hidden_dim = out_dim if hidden_dim is None else hidden_dim
        for name, v in (("in_dim", in_dim), ("out_dim", out_dim), ("hidden_dim", hidden_dim)):
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise ValueError(f"MeasurementEncoder: {name} must be a positive int, got {v!r}")
        self.in_dim, self.feature_dim = in_dim, out_dim
        if goal_direction and (state_scale is None or in_dim < 3):
            raise ValueError("MeasurementEncoder: goal_direction needs a state_scale and a state that "
                             "starts with the 3-D goal vector")
        self.goal_direction = goal_direction
        self.net = nn.Sequential(
            nn.Linear(in_dim + int(goal_direction), hidden_dim), nn.SiLU(), nn.Linear(hidden_dim, out_dim), nn.SiLU()
        )
        if state_scale is None:
            self.state_scale = None
        else:
            scale = torch.as_tensor(state_scale, dtype=torch.float32).flatten()
            if scale.shape != (in_dim,) or not bool(torch.isfinite(scale).all() and (scale > 0).all()):
                raise ValueError(f"MeasurementEncoder: state_scale must hold {in_dim} finite values > 0, "
                                 f"got {state_scale!r}")
            self.register_buffer("state_scale", scale)

    def forward(self, state: torch.Tensor) -> torch.Tensor:
        if state.shape[-1] != self.in_dim:
            raise ValueError(
                f"MeasurementEncoder expects (..., {self.in_dim}), got shape {tuple(state.shape)}"
            )
        return self.net(self.prepare(state, self.state_scale))

    def prepare(self, state: torch.Tensor, state_scale: torch.Tensor | None) -> torch.Tensor:
        """The input of the first linear layer: ``state`` scaled by ``state_scale`` (broadcast:
        a stack of per-head scales gives a stack of inputs) and, with ``goal_direction``, the goal
        as unit direction and scaled distance. Parameter-free, so the stacked twin critic
        (:meth:`sacfae.modules.QNet.stacked_forward`) shares it."""
        if state_scale is not None:
            state = state * state_scale
        if self.goal_direction:
            goal = state[..., :3]
            dist = torch.linalg.vector_norm(goal, dim=-1, keepdim=True)
            state = torch.cat([goal / dist.clamp_min(1e-6), dist, state[..., 3:]], dim=-1)
        return state
