"""6D rotations (Gram-Schmidt), quaternions and axis-angle."""

import lerobot_tcfmp.envs  # noqa: F401, I001  (first: sets MUJOCO_GL, registers the gym id and EnvConfig)
import numpy as np
import pytest

from lerobot_tcfmp.envs.bimanual_insertion.rotations import (
    axis_angle_to_matrix,
    matrix_to_quat,
    matrix_to_sixd,
    quat_to_matrix,
    rot_z,
    sixd_to_matrix,
)


def random_rotation(rng):
    q = rng.normal(size=4)
    return quat_to_matrix(q / np.linalg.norm(q))


def test_sixd_layout_and_round_trip():
    rng = np.random.default_rng(0)
    for _ in range(50):
        rot = random_rotation(rng)
        six = matrix_to_sixd(rot)
        np.testing.assert_array_equal(six, [rot[0, 0], rot[0, 1], rot[1, 0], rot[1, 1], rot[2, 0], rot[2, 1]])
        np.testing.assert_allclose(sixd_to_matrix(six), rot, atol=1e-12)


def test_gram_schmidt_on_noisy_input():
    rng = np.random.default_rng(1)
    for _ in range(50):
        rot = random_rotation(rng)
        noisy = matrix_to_sixd(rot) * rng.uniform(0.5, 2.0) + rng.normal(scale=0.05, size=6)
        out = sixd_to_matrix(noisy)
        np.testing.assert_allclose(out.T @ out, np.eye(3), atol=1e-12)
        assert np.linalg.det(out) == pytest.approx(1.0, abs=1e-12)
        a1 = noisy.reshape(3, 2)[:, 0]
        a2 = noisy.reshape(3, 2)[:, 1]
        np.testing.assert_allclose(out[:, 0], a1 / np.linalg.norm(a1), atol=1e-12)  # first column kept
        assert abs(out[:, 1] @ np.cross(a1, a2)) < 1e-9 and out[:, 1] @ a2 > 0  # second in span(a1, a2)
        assert np.linalg.norm(out - rot) < 0.5
    with pytest.raises(ValueError, match="parallel"):
        sixd_to_matrix(np.array([1.0, 2.0, 0.0, 0.0, 0.0, 0.0]))


def test_quaternion_and_axis_angle_agree():
    rng = np.random.default_rng(2)
    for _ in range(20):
        rot = random_rotation(rng)
        np.testing.assert_allclose(quat_to_matrix(matrix_to_quat(rot)), rot, atol=1e-12)
    np.testing.assert_allclose(axis_angle_to_matrix(np.array([0, 0, 0.3])), rot_z(0.3), atol=1e-12)
