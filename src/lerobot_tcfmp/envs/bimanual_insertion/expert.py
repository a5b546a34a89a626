"""Scripted expert: follows the closed-form reference with feedback on the measured adapter pose.

At every step the expert picks the adapter pose it wants one step ahead and, for each arm,
commands the end-effector pose that keeps the current, measured grasp:
T_ee* = A* (A^-1 T_ee). The carry follows the reference. The insertion is a pursuit: the
adapter goes down with the reference (the end pressed `press_depth` below the seat) only
while the measured far-hole-to-peg xy error is within the capture range of the rounded
peg tips; otherwise it waits just above the tips (or lifts back there if it is resting on
them) and corrects xy first. An integral term removes a residual xy offset.

The expert reads the true simulator state (a privileged oracle): observation noise does not
affect it, action noise does (the env applies it to every action).
"""

from __future__ import annotations

import numpy as np

from lerobot_tcfmp.envs.bimanual_insertion import geometry as g
from lerobot_tcfmp.envs.bimanual_insertion.rotations import matrix_to_sixd


class InsertionExpert:
    """Args:
    press_depth: how far below the seated pose the descent aims (m).
    capture_radius: xy error (m) below which the adapter may go down onto the peg tips.
    hold_clearance: height (m) above the peg tips where the adapter waits while aligning.
    xy_integral_gain: per-step integral gain on the mean far-peg xy error near the pegs.
    xy_integral_limit: bound (m) of the integral correction.
    """

    def __init__(
        self,
        press_depth: float = 0.003,
        capture_radius: float = 0.003,
        hold_clearance: float = 0.004,
        xy_integral_gain: float = 0.05,
        xy_integral_limit: float = 0.003,
    ):
        self.press_depth = press_depth
        self.capture_radius = capture_radius
        self.hold_clearance = hold_clearance
        self.xy_integral_gain = xy_integral_gain
        self.xy_integral_limit = xy_integral_limit
        self._xy_int = np.zeros(2)

    def reset(self) -> None:
        self._xy_int = np.zeros(2)

    def act(self, env) -> np.ndarray:
        """The 18-D action for the env's current state (`env` may be wrapped)."""
        env = env.unwrapped
        ref = env.reference
        i = ref.index(env.step_index + 1)
        a_des = ref.adapter_pos[i].copy()
        r_des = ref.adapter_rot[i]
        a_pos, a_rot = env.adapter_pose()
        if i > ref.n_carry:
            seat_z = g.STAND_TOP_Z
            frac = (i - ref.n_carry) / (len(ref) - 1 - ref.n_carry)
            a_des[2] -= self.press_depth * frac
            err = env.peg_errors()[:, :2]  # peg - hole: where the adapter must go
            self._xy_int = np.clip(
                self._xy_int + self.xy_integral_gain * err.mean(axis=0),
                -self.xy_integral_limit,
                self.xy_integral_limit,
            )
            a_des[:2] += self._xy_int
            above_tips = a_pos[2] > seat_z + g.PEG_HEIGHT - 0.002
            if above_tips and np.max(np.linalg.norm(err, axis=1)) > self.capture_radius:
                a_des[2] = max(a_des[2], seat_z + g.PEG_HEIGHT + self.hold_clearance)
        out = []
        for arm in env.arms:
            p, r = env.robot.ee_pose(arm)
            g_pos = a_rot.T @ (p - a_pos)
            g_rot = a_rot.T @ r
            p_des = a_des + r_des @ g_pos
            rot_des = r_des @ g_rot
            out += [matrix_to_sixd(rot_des @ r.T), p_des - p]
        return np.concatenate(out).astype(np.float32)
