"""The robot: two floating 6-DoF parallel grippers, the replaceable part of the scene.

The task code talks to the robot only through `BimanualRobot`: MJCF fragments to build the
scene, then per-arm `ee_pose`, `command`, `wrench`, `place` and `close_on_handle`. Real arms
(e.g. a UR5e with a Robotiq 2F-85, with an IK or operational-space controller) can be added as
another subclass without touching `task.py` or `env.py`.

`FloatingGrippers`: each gripper is a free body welded to a mocap body (the commanded
end-effector pose). A joint-less wrist body carries the force/torque sensor site, so the
sensor reads everything the wrist holds (fingers and the grasped adapter). Two slide fingers
on position actuators close along the gripper's y axis; the tool axis is the gripper's -z,
so the identity rotation points the fingers down.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import mujoco
import numpy as np

from lerobot_tcfmp.envs.bimanual_insertion.constants import ARMS
from lerobot_tcfmp.envs.bimanual_insertion.mjcf import fmt, look_at_xyaxes
from lerobot_tcfmp.envs.bimanual_insertion.rotations import interpolate_rotation, matrix_to_quat

# Wrist camera, in the gripper frame: beside the palm, looking down and ahead along +y, where
# the arm's far hole and peg are when holding the adapter.
# The right arm is the mirror image of the left one (x -> -x in the gripper frame).
_WRIST_CAM_POS = np.array([-0.05, -0.03, 0.13])
_WRIST_CAM_TARGET = np.array([-0.08, 0.12, -0.07])
_MIRROR = {"left": np.array([1.0, 1.0, 1.0]), "right": np.array([-1.0, 1.0, 1.0])}


@dataclass(frozen=True)
class MJCFParts:
    """XML snippets a robot contributes to the scene."""

    worldbody: str
    equality: str = ""
    actuator: str = ""
    sensor: str = ""
    contact: str = ""


class BimanualRobot(abc.ABC):
    """Interface between the insertion task and a two-armed robot."""

    arms: tuple[str, ...] = ARMS

    @abc.abstractmethod
    def mjcf(self) -> MJCFParts:
        """MJCF fragments; geoms touching the adapter use contype 4 and conaffinity 2."""

    @abc.abstractmethod
    def bind(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        """Resolve names to ids once the model is compiled."""

    @property
    @abc.abstractmethod
    def camera_names(self) -> tuple[str, ...]:
        """Cameras the robot carries (one per wrist)."""

    @abc.abstractmethod
    def ee_pose(self, arm: str) -> tuple[np.ndarray, np.ndarray]:
        """Measured end-effector (position (3,), rotation (3, 3)) in the world frame (copies)."""

    @abc.abstractmethod
    def command(self, arm: str, pos: np.ndarray, rot: np.ndarray) -> None:
        """Set the end-effector pose target for the next physics steps."""

    @abc.abstractmethod
    def wrench(self, arm: str) -> tuple[np.ndarray, np.ndarray]:
        """Wrist force (3,) and torque (3,) in the world frame."""

    @abc.abstractmethod
    def place(self, arm: str, pos: np.ndarray, rot: np.ndarray) -> None:
        """Teleport the arm (state and target) to an end-effector pose (reset only)."""

    @abc.abstractmethod
    def close_on_handle(self, arm: str, handle_thickness: float) -> None:
        """Put the fingers against a handle of the given thickness and squeeze (reset only)."""


class FloatingGrippers(BimanualRobot):
    """Two mocap-driven floating parallel grippers (see the module docstring).

    Args:
        weld_timeconst: time constant (s) of the mocap weld; smaller is stiffer.
        grip_force: maximum squeeze force per finger (N).
        finger_friction: sliding friction of the finger pads.
        command_smoothing: fraction (0, 1] of the way from the previous commanded pose to a new
            target that the mocap moves per control step; below 1 it is a first-order low-pass
            filter standing in for the compliance of a real arm (1 = no filtering).
    """

    _FINGER_PAD = (0.012, 0.004, 0.015)  # half sizes
    _FINGER_CTRL_CLOSED = -0.01

    def __init__(
        self,
        weld_timeconst: float = 0.01,
        grip_force: float = 40.0,
        finger_friction: float = 1.5,
        command_smoothing: float = 0.3,
    ):
        if not 0.0 < command_smoothing <= 1.0:
            raise ValueError(f"command_smoothing must be in (0, 1], got {command_smoothing}")
        self.command_smoothing = command_smoothing
        self.weld_timeconst = weld_timeconst
        self.grip_force = grip_force
        self.finger_friction = finger_friction
        self._model: mujoco.MjModel | None = None
        self._data: mujoco.MjData | None = None

    @property
    def camera_names(self) -> tuple[str, ...]:
        return tuple(f"{arm}_wrist" for arm in self.arms)

    def mjcf(self) -> MJCFParts:
        bodies, eqs, acts, sens = [], [], [], []
        px, py, pz = self._FINGER_PAD
        for arm in self.arms:
            mirror = _MIRROR.get(arm, _MIRROR["left"])
            cam_pos = _WRIST_CAM_POS * mirror
            cam_xyaxes = look_at_xyaxes(cam_pos, _WRIST_CAM_TARGET * mirror)
            fingers = []
            for side, sign in (("a", 1), ("b", -1)):
                fingers.append(f"""
        <body name="{arm}_finger_{side}" pos="0 {sign * 0.005} 0" gravcomp="1">
          <joint name="{arm}_finger_{side}" type="slide" axis="0 {sign} 0" range="-0.004 0.04" damping="20"
                 armature="0.01"/>
          <geom name="{arm}_pad_{side}" type="box" size="{px} {py} {pz}" pos="0 {sign * py} 0" mass="0.05"
                friction="{self.finger_friction} 0.02 0.0001" condim="4" contype="4" conaffinity="2"
                rgba="0.15 0.15 0.15 1"/>
          <geom type="box" size="0.008 0.004 0.02" pos="0 {sign * py} 0.035" mass="0.02" contype="0"
                conaffinity="0" rgba="0.5 0.5 0.55 1"/>
        </body>""")
                acts.append(
                    f'<position name="{arm}_finger_{side}" joint="{arm}_finger_{side}" kp="4000" '
                    f'ctrlrange="-0.02 0.04" forcerange="-{self.grip_force} {self.grip_force}"/>'
                )
            bodies.append(f"""
    <body name="{arm}_target" mocap="true">
      <site name="{arm}_target" size="0.006" rgba="1 0.3 0.3 0.3" group="4"/>
    </body>
    <body name="{arm}_gripper" gravcomp="1">
      <freejoint name="{arm}_free"/>
      <inertial pos="0 0 0.08" mass="0.1" diaginertia="1e-4 1e-4 1e-4"/>
      <body name="{arm}_wrist" gravcomp="1">
        <site name="{arm}_ee" size="0.004" rgba="0 1 0 0.5" group="4"/>
        <site name="{arm}_ft" pos="0 0 0.12" size="0.01" group="4"/>
        <geom type="box" size="0.025 0.045 0.01" pos="0 0 0.065" mass="0.3" contype="0" conaffinity="0"
              rgba="0.5 0.5 0.55 1"/>
        <geom type="cylinder" size="0.03 0.03" pos="0 0 0.105" mass="0.2" contype="0" conaffinity="0"
              rgba="0.3 0.3 0.35 1"/>
        <camera name="{arm}_wrist" pos="{fmt(*cam_pos)}" xyaxes="{cam_xyaxes}" fovy="70"/>
        {"".join(fingers)}
      </body>
    </body>""")
            eqs.append(
                f'<weld name="{arm}_weld" body1="{arm}_target" body2="{arm}_gripper" '
                f'relpose="0 0 0 1 0 0 0" solref="{self.weld_timeconst} 1"/>'
            )
            sens.append(f'<force name="{arm}_force" site="{arm}_ft"/>')
            sens.append(f'<torque name="{arm}_torque" site="{arm}_ft"/>')
        return MJCFParts(
            worldbody="".join(bodies),
            equality="\n".join(eqs),
            actuator="\n".join(acts),
            sensor="\n".join(sens),
        )

    def bind(self, model: mujoco.MjModel, data: mujoco.MjData) -> None:
        self._model, self._data = model, data
        self._cmd: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        name = mujoco.mj_name2id
        o = mujoco.mjtObj
        self._mocap = {a: model.body_mocapid[name(model, o.mjOBJ_BODY, f"{a}_target")] for a in self.arms}
        self._ee_site = {a: name(model, o.mjOBJ_SITE, f"{a}_ee") for a in self.arms}
        self._ft_site = {a: name(model, o.mjOBJ_SITE, f"{a}_ft") for a in self.arms}
        free = {a: model.jnt_qposadr[name(model, o.mjOBJ_JOINT, f"{a}_free")] for a in self.arms}
        self._free_qpos = free
        self._free_dof = {a: model.jnt_dofadr[name(model, o.mjOBJ_JOINT, f"{a}_free")] for a in self.arms}
        self._finger_qpos = {
            a: [model.jnt_qposadr[name(model, o.mjOBJ_JOINT, f"{a}_finger_{s}")] for s in "ab"] for a in self.arms
        }
        self._finger_act = {a: [name(model, o.mjOBJ_ACTUATOR, f"{a}_finger_{s}") for s in "ab"] for a in self.arms}

        def sensor_slice(sensor_name: str) -> slice:
            sid = name(model, o.mjOBJ_SENSOR, sensor_name)
            adr = model.sensor_adr[sid]
            return slice(adr, adr + model.sensor_dim[sid])

        self._force = {a: sensor_slice(f"{a}_force") for a in self.arms}
        self._torque = {a: sensor_slice(f"{a}_torque") for a in self.arms}

    def ee_pose(self, arm: str) -> tuple[np.ndarray, np.ndarray]:
        sid = self._ee_site[arm]
        return self._data.site_xpos[sid].copy(), self._data.site_xmat[sid].reshape(3, 3).copy()

    def command(self, arm: str, pos: np.ndarray, rot: np.ndarray) -> None:
        beta = self.command_smoothing
        if beta < 1.0:
            prev_pos, prev_rot = self._cmd[arm]
            pos = prev_pos + beta * (pos - prev_pos)
            rot = interpolate_rotation(prev_rot, rot, beta)
        self._set_mocap(arm, pos, rot)

    def _set_mocap(self, arm: str, pos: np.ndarray, rot: np.ndarray) -> None:
        self._cmd[arm] = (np.array(pos, dtype=np.float64), np.array(rot, dtype=np.float64))
        mid = self._mocap[arm]
        self._data.mocap_pos[mid] = pos
        self._data.mocap_quat[mid] = matrix_to_quat(rot)

    def wrench(self, arm: str) -> tuple[np.ndarray, np.ndarray]:
        rot = self._data.site_xmat[self._ft_site[arm]].reshape(3, 3)
        sd = self._data.sensordata
        return rot @ sd[self._force[arm]], rot @ sd[self._torque[arm]]

    def place(self, arm: str, pos: np.ndarray, rot: np.ndarray) -> None:
        quat = matrix_to_quat(rot)
        adr = self._free_qpos[arm]
        self._data.qpos[adr : adr + 3] = pos
        self._data.qpos[adr + 3 : adr + 7] = quat
        dof = self._free_dof[arm]
        self._data.qvel[dof : dof + 6] = 0.0
        self._set_mocap(arm, pos, rot)

    def close_on_handle(self, arm: str, handle_thickness: float) -> None:
        # Pads start touching the handle faces (q = 0 puts the inner face at y = +-5 mm) and squeeze
        # at full force from the first step: no fast close that could tunnel through the handle.
        q0 = handle_thickness / 2.0 - 0.005
        for adr in self._finger_qpos[arm]:
            self._data.qpos[adr] = q0
        for aid in self._finger_act[arm]:
            self._data.ctrl[aid] = self._FINGER_CTRL_CLOSED
