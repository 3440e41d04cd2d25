"""envs/geometry.py against MuJoCo's own quaternion/matrix functions (``mju_*``)."""

import math

import mujoco
import numpy as np
import pytest
import torch

from sacfae.envs.geometry import (
    matrix_to_quat,
    quat_conjugate,
    quat_multiply,
    quat_rotate,
    quat_rotate_inverse,
    quat_to_matrix,
    yaw_matrix,
    yaw_quat,
)


def _random_quats(n, seed=0):
    q = torch.randn(n, 4, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)
    return q / q.norm(dim=-1, keepdim=True)


def test_quat_to_matrix_matches_mju_quat2mat():
    q = _random_quats(64)
    ours = quat_to_matrix(q).numpy()
    for i in range(len(q)):
        ref = np.zeros(9)
        mujoco.mju_quat2Mat(ref, q[i].numpy())
        np.testing.assert_allclose(ours[i].ravel(), ref, atol=1e-12)


def test_matrix_to_quat_matches_mju_mat2quat_up_to_sign():
    q = _random_quats(64, seed=1)
    # Include the hard cases: identity and 180-degree turns about each axis (w = 0 pivots).
    specials = torch.tensor([[1, 0, 0, 0], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1], [0, 0.6, 0.8, 0]],
                            dtype=torch.float64)
    q = torch.cat([q, specials])
    ours = matrix_to_quat(quat_to_matrix(q)).numpy()
    for i in range(len(q)):
        ref = np.zeros(4)
        mujoco.mju_mat2Quat(ref, quat_to_matrix(q[i]).numpy().ravel())
        sign = np.sign(np.dot(ours[i], ref))
        np.testing.assert_allclose(ours[i], sign * ref, atol=1e-10)
        assert ours[i][0] >= 0


def test_quat_multiply_matches_mju_mulquat():
    q1, q2 = _random_quats(32, seed=2), _random_quats(32, seed=3)
    ours = quat_multiply(q1, q2).numpy()
    for i in range(len(q1)):
        ref = np.zeros(4)
        mujoco.mju_mulQuat(ref, q1[i].numpy(), q2[i].numpy())
        np.testing.assert_allclose(ours[i], ref, atol=1e-12)


def test_quat_rotate_matches_mju_rotvecquat_and_inverse_undoes_it():
    q = _random_quats(32, seed=4)
    v = torch.randn(32, 3, generator=torch.Generator().manual_seed(5), dtype=torch.float64)
    ours = quat_rotate(q, v)
    for i in range(len(q)):
        ref = np.zeros(3)
        mujoco.mju_rotVecQuat(ref, v[i].numpy(), q[i].numpy())
        np.testing.assert_allclose(ours[i].numpy(), ref, atol=1e-12)
    torch.testing.assert_close(quat_rotate_inverse(q, ours), v, atol=1e-12, rtol=0)
    torch.testing.assert_close(ours, (quat_to_matrix(q) @ v[..., None])[..., 0], atol=1e-12, rtol=0)
    # Broadcasting: one quaternion, many vectors.
    torch.testing.assert_close(quat_rotate(q[0], v), (quat_to_matrix(q[0]) @ v.T).T, atol=1e-12, rtol=0)


def test_yaw_helpers_agree_with_mujoco_axis_angle():
    yaw = torch.tensor([0.0, 0.3, -2.0, math.pi], dtype=torch.float64)
    for i in range(len(yaw)):
        ref = np.zeros(4)
        mujoco.mju_axisAngle2Quat(ref, np.array([0.0, 0.0, 1.0]), float(yaw[i]))
        np.testing.assert_allclose(yaw_quat(yaw[i]).numpy(), ref, atol=1e-12)
    torch.testing.assert_close(yaw_matrix(yaw), quat_to_matrix(yaw_quat(yaw)), atol=1e-12, rtol=0)
    torch.testing.assert_close(quat_multiply(yaw_quat(yaw), quat_conjugate(yaw_quat(yaw)))[:, 0],
                               torch.ones(4, dtype=torch.float64))


def test_bad_shapes_raise_with_the_shape():
    with pytest.raises(ValueError, match="last dimension of size 4"):
        quat_to_matrix(torch.zeros(5, 3))
    with pytest.raises(ValueError, match=r"trailing shape \(3, 3\)"):
        matrix_to_quat(torch.zeros(2, 3, 4))
