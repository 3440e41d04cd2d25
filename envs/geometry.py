"""Rotation helpers shared by the scene, forest, camera and env code (docs/DESIGN.md §2 conventions).

All functions are batched over leading dimensions, differentiable, work on any torch device and
use MuJoCo's conventions: quaternions are ``wxyz`` (scalar first) and a rotation matrix ``R``
maps geom/body-frame vectors to the world frame (``v_world = R @ v_body``, MuJoCo's
``geom_xmat``/``xmat`` reshaped to 3x3). ``quat_rotate(q, v)`` equals ``quat_to_matrix(q) @ v``.
The test suite checks each one against ``mujoco.mju_*``.

:class:`GeomType` is the one owner of the geom codes: MuJoCo's ``mjtGeom`` values, read from
``mujoco.mjtGeom`` itself, plus ``NONE`` (-1, ``GEOM_NONE``), the project's marker for
padding/disabled slots in the padded geom tensors. It is deliberately not
``mujoco.mjtGeom.mjGEOM_NONE`` (1001): a negative code can never be mistaken for a real geom type.
:data:`ANALYTIC_GEOMS` beside it lists the types cast exactly (everything else a scene holds is
triangles). Warp kernels compare against the members directly (``gt == GeomType.SPHERE``), as MuJoCo
Warp does; Warp folds them into the generated code.
"""

from __future__ import annotations

import enum

import mujoco
import torch


class GeomType(enum.IntEnum):
    """Geom type codes of the scene tensors (``geom_type``): MuJoCo's ``mjtGeom``, and NONE."""

    NONE = -1
    PLANE = int(mujoco.mjtGeom.mjGEOM_PLANE)
    HFIELD = int(mujoco.mjtGeom.mjGEOM_HFIELD)
    SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
    CAPSULE = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
    ELLIPSOID = int(mujoco.mjtGeom.mjGEOM_ELLIPSOID)
    CYLINDER = int(mujoco.mjtGeom.mjGEOM_CYLINDER)
    BOX = int(mujoco.mjtGeom.mjGEOM_BOX)
    MESH = int(mujoco.mjtGeom.mjGEOM_MESH)


GEOM_NONE = int(GeomType.NONE)
"""Padding / disabled slot (``GeomType.NONE``)."""

ANALYTIC_GEOMS: tuple[GeomType, ...] = (GeomType.PLANE, GeomType.SPHERE, GeomType.CAPSULE,
                                        GeomType.ELLIPSOID, GeomType.CYLINDER, GeomType.BOX)
"""The geom types a scene's geom tensors hold and the kernels cast exactly, in code order. The
solid ones (all but PLANE) are the contiguous range ``SPHERE..BOX``, which the kernels test with
two comparisons; meshes and height fields become triangles."""


def _check_last_dim(name: str, t: torch.Tensor, size: int) -> None:
    if t.shape[-1:] != (size,):
        raise ValueError(f"{name} must have a last dimension of size {size}, got shape {tuple(t.shape)}")


def quat_normalize(q: torch.Tensor, eps: float = 1e-12) -> torch.Tensor:
    """Unit quaternion ``q / |q|`` (``(..., 4)`` wxyz)."""
    _check_last_dim("q", q, 4)
    return q / q.norm(dim=-1, keepdim=True).clamp_min(eps)


def quat_conjugate(q: torch.Tensor) -> torch.Tensor:
    """Conjugate ``(w, -x, -y, -z)``: the inverse rotation of a unit quaternion."""
    _check_last_dim("q", q, 4)
    return torch.cat([q[..., :1], -q[..., 1:]], dim=-1)


def quat_multiply(q1: torch.Tensor, q2: torch.Tensor) -> torch.Tensor:
    """Hamilton product ``q1 * q2`` (rotate by ``q2`` first, then ``q1``), like ``mju_mulQuat``."""
    _check_last_dim("q1", q1, 4)
    _check_last_dim("q2", q2, 4)
    w1, x1, y1, z1 = q1.unbind(-1)
    w2, x2, y2, z2 = q2.unbind(-1)
    return torch.stack(
        [
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2,
            w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
        ],
        dim=-1,
    )


def quat_rotate(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate vectors ``v (..., 3)`` from the body frame to the world frame (``mju_rotVecQuat``).

    ``q`` is a unit quaternion; uses ``v + 2 w (u x v) + 2 u x (u x v)`` with ``u = q.xyz``.
    """
    _check_last_dim("q", q, 4)
    _check_last_dim("v", v, 3)
    u, v = torch.broadcast_tensors(q[..., 1:], v)
    uv = torch.linalg.cross(u, v, dim=-1)
    return v + 2.0 * (q[..., :1] * uv + torch.linalg.cross(u, uv, dim=-1))


def quat_rotate_inverse(q: torch.Tensor, v: torch.Tensor) -> torch.Tensor:
    """Rotate world-frame vectors ``v (..., 3)`` into the body frame of unit quaternion ``q``."""
    return quat_rotate(quat_conjugate(q), v)


def quat_to_matrix(q: torch.Tensor) -> torch.Tensor:
    """World-from-body rotation matrix ``(..., 3, 3)`` of quaternion ``q (..., 4)`` (``mju_quat2Mat``).

    ``q`` is normalised first, so any non-zero quaternion gives a proper rotation.
    """
    w, x, y, z = quat_normalize(q).unbind(-1)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    rows = [
        torch.stack([1 - 2 * (yy + zz), 2 * (xy - wz), 2 * (xz + wy)], dim=-1),
        torch.stack([2 * (xy + wz), 1 - 2 * (xx + zz), 2 * (yz - wx)], dim=-1),
        torch.stack([2 * (xz - wy), 2 * (yz + wx), 1 - 2 * (xx + yy)], dim=-1),
    ]
    return torch.stack(rows, dim=-2)


def matrix_to_quat(rot: torch.Tensor) -> torch.Tensor:
    """Unit quaternion ``(..., 4)`` wxyz of rotation matrices ``rot (..., 3, 3)`` (``mju_mat2Quat``).

    Shepperd's method, branch-free for batches: of the four candidate formulas the one with the
    largest pivot (``4 w^2``, ``4 x^2``, ...) is used, which keeps it accurate near 180 degrees.
    The sign is fixed so that ``w >= 0`` (``q`` and ``-q`` are the same rotation).
    """
    if rot.shape[-2:] != (3, 3):
        raise ValueError(f"rot must have trailing shape (3, 3), got shape {tuple(rot.shape)}")
    m00, m01, m02 = rot[..., 0, 0], rot[..., 0, 1], rot[..., 0, 2]
    m10, m11, m12 = rot[..., 1, 0], rot[..., 1, 1], rot[..., 1, 2]
    m20, m21, m22 = rot[..., 2, 0], rot[..., 2, 1], rot[..., 2, 2]
    # Candidate (unnormalised) quaternions, each scaled by 4 * (its pivot component).
    candidates = torch.stack(
        [
            torch.stack([1 + m00 + m11 + m22, m21 - m12, m02 - m20, m10 - m01], dim=-1),
            torch.stack([m21 - m12, 1 + m00 - m11 - m22, m01 + m10, m02 + m20], dim=-1),
            torch.stack([m02 - m20, m01 + m10, 1 - m00 + m11 - m22, m12 + m21], dim=-1),
            torch.stack([m10 - m01, m02 + m20, m12 + m21, 1 - m00 - m11 + m22], dim=-1),
        ],
        dim=-2,
    )
    pivots = torch.stack([m00 + m11 + m22, m00 - m11 - m22, -m00 + m11 - m22, -m00 - m11 + m22], dim=-1)
    best = pivots.argmax(dim=-1, keepdim=True)
    q = torch.gather(candidates, -2, best[..., None].expand(*best.shape[:-1], 1, 4)).squeeze(-2)
    q = quat_normalize(q)
    return torch.where(q[..., :1] < 0, -q, q)


def yaw_quat(yaw: torch.Tensor) -> torch.Tensor:
    """Quaternion ``(..., 4)`` of a rotation by ``yaw`` radians about world +z."""
    half = 0.5 * yaw
    zeros = torch.zeros_like(half)
    return torch.stack([torch.cos(half), zeros, zeros, torch.sin(half)], dim=-1)


def yaw_matrix(yaw: torch.Tensor) -> torch.Tensor:
    """Rotation matrix ``(..., 3, 3)`` of a rotation by ``yaw`` radians about world +z."""
    c, s = torch.cos(yaw), torch.sin(yaw)
    zeros, ones = torch.zeros_like(yaw), torch.ones_like(yaw)
    return torch.stack(
        [
            torch.stack([c, -s, zeros], dim=-1),
            torch.stack([s, c, zeros], dim=-1),
            torch.stack([zeros, zeros, ones], dim=-1),
        ],
        dim=-2,
    )
