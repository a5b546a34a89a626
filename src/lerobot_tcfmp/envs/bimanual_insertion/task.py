"""Task logic, independent of the robot: start poses, reference trajectory, success, reward.

The reference is the closed-form plan the scripted expert follows: a minimum-jerk carry of
the dynamic adapter from its start pose to the hover pose (holes `HOVER_HEIGHT` above the
peg points) in `CARRY_S`, then a minimum-jerk descent to the seated pose in `DESCENT_S`,
then hold. Each arm's end-effector reference is the adapter reference composed with that
arm's grasp (measured at reset), so the reward is defined for any start pose.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lerobot_tcfmp.envs.bimanual_insertion import geometry as g
from lerobot_tcfmp.envs.bimanual_insertion.constants import ARMS
from lerobot_tcfmp.envs.bimanual_insertion.rotations import interpolate_rotation, matrix_to_quat, rot_z

CARRY_S = 2.5
DESCENT_S = 1.0
HOVER_HEIGHT = 0.05
# Start pose of the lifted adapter relative to the hover pose: 0.5-0.7 m away in the plane,
# toward the robot side (-x) within +-45 degrees, 0-8 cm higher, yawed by 10-40 degrees.
START_DISTANCE = (0.5, 0.7)
START_BEARING = (np.pi - np.pi / 4, np.pi + np.pi / 4)
START_EXTRA_HEIGHT = (0.0, 0.08)
START_YAW = (np.deg2rad(10.0), np.deg2rad(40.0))
REWARD_GAMMA = 10.0
SUCCESS_BONUS = 100.0


def min_jerk(s: np.ndarray) -> np.ndarray:
    """Minimum-jerk time scaling 10 s^3 - 15 s^4 + 6 s^5 on s in [0, 1]."""
    s = np.clip(s, 0.0, 1.0)
    return s**3 * (10.0 - 15.0 * s + 6.0 * s**2)


def hover_adapter_pose() -> tuple[np.ndarray, np.ndarray]:
    pos, rot = g.seated_adapter_pose()
    return pos + np.array([0.0, 0.0, HOVER_HEIGHT]), rot


def nominal_grasp(arm: str) -> tuple[np.ndarray, np.ndarray]:
    """End-effector pose of `arm` in the dynamic adapter frame when holding its handle."""
    return np.array([0.0, g.HANDLE_Y[arm], g.GRASP_Z]), rot_z(g.GRASP_YAW[arm])


def sample_start_pose(rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """A random lifted start pose (position, rotation) of the dynamic adapter."""
    hover_pos, hover_rot = hover_adapter_pose()
    dist = rng.uniform(*START_DISTANCE)
    bearing = rng.uniform(*START_BEARING)
    dz = rng.uniform(*START_EXTRA_HEIGHT)
    yaw = rng.uniform(*START_YAW) * rng.choice([-1.0, 1.0])
    pos = hover_pos + np.array([dist * np.cos(bearing), dist * np.sin(bearing), dz])
    return pos, rot_z(yaw) @ hover_rot


@dataclass
class Reference:
    """Closed-form reference, indexed by control step (index 0 = the start pose).

    Attributes:
        adapter_pos: (N, 3), adapter_rot: (N, 3, 3): the adapter plan.
        ee_pos: (N, A, 3), ee_rot: (N, A, 3, 3), ee_quat: (N, A, 4): per-arm end-effector plan.
        n_carry: index where the carry ends (hover reached).
    """

    adapter_pos: np.ndarray
    adapter_rot: np.ndarray
    ee_pos: np.ndarray
    ee_rot: np.ndarray
    ee_quat: np.ndarray
    n_carry: int

    def __len__(self) -> int:
        return len(self.adapter_pos)

    def index(self, step: int) -> int:
        return min(step, len(self) - 1)


def build_reference(
    start_pos: np.ndarray, start_rot: np.ndarray, grasps: dict[str, tuple[np.ndarray, np.ndarray]], fps: int
) -> Reference:
    """Min-jerk carry to hover, min-jerk descent to seated; `grasps` = arm -> EE pose in adapter frame."""
    n_carry = int(round(CARRY_S * fps))
    n_desc = int(round(DESCENT_S * fps))
    hover_pos, hover_rot = hover_adapter_pose()
    seat_pos, seat_rot = g.seated_adapter_pose()
    n = n_carry + n_desc + 1
    a_pos = np.empty((n, 3))
    a_rot = np.empty((n, 3, 3))
    s_carry = min_jerk(np.arange(n_carry + 1) / n_carry)
    for i, s in enumerate(s_carry):
        a_pos[i] = start_pos + s * (hover_pos - start_pos)
        a_rot[i] = interpolate_rotation(start_rot, hover_rot, s)
    s_desc = min_jerk(np.arange(1, n_desc + 1) / n_desc)
    for j, s in enumerate(s_desc, start=n_carry + 1):
        a_pos[j] = hover_pos + s * (seat_pos - hover_pos)
        a_rot[j] = seat_rot
    arms = list(grasps)
    ee_pos = np.empty((n, len(arms), 3))
    ee_rot = np.empty((n, len(arms), 3, 3))
    ee_quat = np.empty((n, len(arms), 4))
    for k, arm in enumerate(arms):
        gp, gr = grasps[arm]
        ee_pos[:, k] = a_pos + a_rot @ gp  # (N, 3, 3) @ (3,) -> (N, 3)
        ee_rot[:, k] = a_rot @ gr
        for i in range(n):
            ee_quat[i, k] = matrix_to_quat(ee_rot[i, k])
    return Reference(a_pos, a_rot, ee_pos, ee_rot, ee_quat, n_carry)


def far_peg_errors(adapter_pos: np.ndarray, adapter_rot: np.ndarray) -> np.ndarray:
    """(A, 3) peg point minus hole point of each arm's far peg, world frame."""
    idx = [g.FAR_PEG[arm] for arm in ARMS]
    holes = adapter_pos + g.hole_points_local()[idx] @ adapter_rot.T
    return g.peg_points()[idx] - holes


def is_seated(peg_errors: np.ndarray) -> bool:
    """Both far pegs within 2 mm in x and y and 0.5 mm in z of their holes."""
    return bool(
        np.all(np.abs(peg_errors[:, :2]) < g.SEATED_TOL_XY) and np.all(np.abs(peg_errors[:, 2]) < g.SEATED_TOL_Z)
    )


def tracking_reward(pos_err: np.ndarray, quat_err: np.ndarray) -> float:
    """Sum over arms of [mean of exp(-gamma e^2) over 3 position and 3 quaternion errors] - 1.

    Args:
        pos_err: (A, 3) end-effector position minus reference (m).
        quat_err: (A, 3) vector part of the error quaternion.

    Returns:
        A value in [-A, 0].
    """
    err = np.concatenate([pos_err, quat_err], axis=1)  # (A, 6)
    return float(np.sum(np.mean(np.exp(-REWARD_GAMMA * err**2), axis=1) - 1.0))
