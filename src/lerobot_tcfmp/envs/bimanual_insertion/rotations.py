"""Rotation helpers: the 6D representation, quaternions (w, x, y, z), axis-angle.

The 6D representation of a rotation matrix `R` is its first two columns written row-major
as a 3x2 block: `[R00, R01, R10, R11, R20, R21]`. `sixd_to_matrix` reads the same layout and
rebuilds `R` by Gram-Schmidt, so `sixd_to_matrix(matrix_to_sixd(R)) == R` for any rotation.

Quaternion conversions are MuJoCo's (`mju_mat2Quat`, `mju_quat2Mat`, `mju_axisAngle2Quat`,
`mju_quat2Vel`), wrapped to take and return numpy arrays (MuJoCo's write into an output array).
Every helper here takes one rotation, not a batch, as MuJoCo's functions do.
"""

from __future__ import annotations

import mujoco
import numpy as np

_EPS = 1e-9


def matrix_to_sixd(rot: np.ndarray) -> np.ndarray:
    """(3, 3) rotation matrix -> (6,) first two columns, row-major 3x2."""
    return np.ascontiguousarray(rot[:, :2]).reshape(6)


def sixd_to_matrix(sixd: np.ndarray) -> np.ndarray:
    """(6,) 6D vector (row-major 3x2) -> (3, 3) rotation matrix by Gram-Schmidt.

    Raises:
        ValueError: if the two columns are (near) zero or parallel, so no frame is defined.
    """
    cols = np.asarray(sixd, dtype=np.float64).reshape(3, 2)  # (6,) -> (3, 2): columns a1, a2
    a1, a2 = cols[:, 0], cols[:, 1]
    n1 = np.linalg.norm(a1)
    if n1 < 1e-6:
        raise ValueError(f"6D rotation has a near-zero first column (norm {n1:.3g})")
    b1 = a1 / n1
    u2 = a2 - np.dot(b1, a2) * b1
    n2 = np.linalg.norm(u2)
    if n2 < 1e-6:
        raise ValueError("6D rotation has parallel or near-zero columns: no frame is defined")
    b2 = u2 / n2
    b3 = np.cross(b1, b2)
    return np.stack([b1, b2, b3], axis=1)


def rot_x(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rpy_to_matrix(rpy: np.ndarray) -> np.ndarray:
    """Roll, pitch, yaw (rad, extrinsic x then y then z) -> R = Rz(yaw) Ry(pitch) Rx(roll)."""
    return rot_z(rpy[2]) @ rot_y(rpy[1]) @ rot_x(rpy[0])


def skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def axis_angle_to_matrix(rotvec: np.ndarray) -> np.ndarray:
    """Rotation vector (axis * angle) -> (3, 3) matrix (first order below 1e-9 rad)."""
    rotvec = np.asarray(rotvec, dtype=np.float64)
    angle = float(np.linalg.norm(rotvec))
    if angle < _EPS:
        return np.eye(3) + skew(rotvec)
    quat = np.empty(4)
    mujoco.mju_axisAngle2Quat(quat, rotvec / angle, angle)
    return quat_to_matrix(quat)


def matrix_to_axis_angle(rot: np.ndarray) -> np.ndarray:
    """(3, 3) matrix -> rotation vector (angle in [0, pi]), via the quaternion (stable near 0 and pi)."""
    rotvec = np.empty(3)
    mujoco.mju_quat2Vel(rotvec, matrix_to_quat(rot), 1.0)  # the rotation per unit time: axis * angle
    return rotvec


def matrix_to_quat(rot: np.ndarray) -> np.ndarray:
    """(3, 3) matrix -> unit quaternion (w, x, y, z) with w >= 0."""
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.asarray(rot, dtype=np.float64).reshape(9))  # row-major, as numpy's
    return -quat if quat[0] < 0.0 else quat


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """Quaternion (w, x, y, z), normalised first -> (3, 3) matrix."""
    q = np.asarray(q, dtype=np.float64)
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, q / np.linalg.norm(q))
    return mat.reshape(3, 3)


def quat_error(rot_ref: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """Vector part (3,) of the error quaternion q(R_ref^T R), sign chosen so that w >= 0."""
    return matrix_to_quat(rot_ref.T @ rot)[1:]


def interpolate_rotation(rot0: np.ndarray, rot1: np.ndarray, s: float) -> np.ndarray:
    """Geodesic interpolation: R0 at s=0, R1 at s=1."""
    return rot0 @ axis_angle_to_matrix(s * matrix_to_axis_angle(rot0.T @ rot1))
