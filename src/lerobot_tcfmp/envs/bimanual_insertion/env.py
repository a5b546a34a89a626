"""Gymnasium env of the bimanual quad-peg insertion task (MuJoCo, CPU rendering).

MuJoCo renders headless by default: `lerobot_tcfmp.envs`, imported before this module, sets `MUJOCO_GL`.
"""

from __future__ import annotations

import copy

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from lerobot_tcfmp.envs.bimanual_insertion import geometry as g, task as T
from lerobot_tcfmp.envs.bimanual_insertion.constants import (
    ACTION_DIM_PER_ARM,
    CAMERAS,
    FPS,
    FRONT_CAMERA,
    IMAGE_SIZE,
    OBS_TYPES,
    PHYSICS_TIMESTEP,
    STATE_DIM_PER_ARM,
    STATE_OBS_TYPES,
    TASK,
    VISUALIZATION_HEIGHT,
    VISUALIZATION_WIDTH,
)
from lerobot_tcfmp.envs.bimanual_insertion.noise import (
    NoiseSpec,
    get_noise_spec,
    perturb_vector,
    random_rotation,
)
from lerobot_tcfmp.envs.bimanual_insertion.prompts import P1, resolve_instruction
from lerobot_tcfmp.envs.bimanual_insertion.robot import BimanualRobot, FloatingGrippers
from lerobot_tcfmp.envs.bimanual_insertion.rotations import (
    axis_angle_to_matrix,
    matrix_to_axis_angle,
    matrix_to_quat,
    matrix_to_sixd,
    quat_error,
    sixd_to_matrix,
)
from lerobot_tcfmp.envs.bimanual_insertion.scene import build_mjcf

FT_EWMA_ALPHA = 0.05
SETTLE_STEPS = 50  # physics steps after placing the grasp, before the episode starts


class BimanualInsertionEnv(gym.Env):
    """Two floating grippers carry a dynamic adapter onto a stationary one and insert it.

    ## Description
    The dynamic adapter (0.15 x 0.70 x 0.03 m, four tabs with 11 mm holes, two handles) starts
    grasped by both grippers and lifted, 0.5-0.7 m from the stationary X-shaped adapter and
    yawed by 10-40 degrees. The four 10 mm pegs form a parallelogram, so only one orientation
    seats. Control at `metadata["render_fps"]` = 50 Hz (10 physics steps of 2 ms).

    ## Action Space
    `Box(-1, 1, (18,), float32)`, left arm then right arm, each 9 numbers: a 6D delta rotation
    (first two columns of dR, row-major 3x2, decoded by Gram-Schmidt) and a delta position
    dp (m, world frame). The end-effector target is `p + dp`, `dR @ R` for the measured pose
    (p, R); per step the robot limits |dp| to 3 cm and the rotation to 0.2 rad. The grippers
    stay closed. A 6D part that defines no frame (a first column of norm < 1e-6, or parallel
    columns, as in the all-zeros action) means "no rotation" (dR = I), so every finite action
    in the space is valid and all zeros holds the grippers still.

    ## Observation Space
    `agent_pos`: float32 (36,), per arm (left, right) 18 numbers: 6D of R_hover R_ee^T,
    p_hover - p_ee (m), the element-wise cube root of (far peg - its hole) (m^(1/3)), and the
    EWMA (alpha 0.05) of the wrist force (N, 3) and torque (N m, 3) in the world frame.
    `pixels` (obs_type "pixels_agent_pos" or "pixels"): dict camera -> uint8 (H, W, 3).
    `environment_state` (obs_type "environment_state_agent_pos"): a copy of `agent_pos`, for
    policies that refuse a state-only input (LeRobot's diffusion); same numbers, same noise.

    ## Rewards
    Sum over arms of [mean of exp(-10 e^2) over the 3 position and 3 quaternion-vector errors
    of the end effector against the closed-form reference at the same step, minus 1], so each
    step is in [-2, 0]; plus 100 on the step the adapter becomes seated. That step ends the
    episode, so the bonus is paid once.

    ## Success Criteria
    `info["is_success"]`: both far pegs within 2 mm of their holes in x and y and 0.5 mm in z
    (hole = bottom face of the adapter, peg point = top of its stand).

    ## Starting State
    Seeded from `np_random`: start position and yaw of the adapter; the grasp settles for
    0.1 s before the first observation.

    ## Episode Termination
    Terminated on success, or on a physics failure (non-finite state or a MuJoCo warning),
    which counts as failure with `info["failure_reason"]`. Stepping a terminated episode
    raises RuntimeError until `reset()` (LeRobot's vector envs reset a finished sub-env in the
    same step). Truncation comes from `max_episode_steps` (gym.make).

    ## Arguments
    obs_type: "pixels_agent_pos" (default), "state", "pixels" or "environment_state_agent_pos".
    cameras: camera names among "front", "left_wrist", "right_wrist".
    observation_width / observation_height: camera image size (96 x 96 default).
    visualization_width / visualization_height: size of `render()` frames.
    noise: "none", "low" or "high" (see `noise.NOISE_LEVELS`), or a custom `NoiseSpec`.
    instruction: "P1".."P4" or any instruction string (the `task_description`).
    robot: a `BimanualRobot` (default `FloatingGrippers()`).
    max_delta_pos / max_delta_rot: per-step limits of |dp| (m) and of the rotation (rad), > 0.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": FPS}

    def __init__(
        self,
        obs_type: str = "pixels_agent_pos",
        cameras: tuple[str, ...] | list[str] = CAMERAS,
        observation_width: int = IMAGE_SIZE,
        observation_height: int = IMAGE_SIZE,
        visualization_width: int = VISUALIZATION_WIDTH,
        visualization_height: int = VISUALIZATION_HEIGHT,
        render_mode: str = "rgb_array",
        noise: str | NoiseSpec = "none",
        instruction: str = P1,
        robot: BimanualRobot | None = None,
        max_delta_pos: float = 0.03,
        max_delta_rot: float = 0.2,
    ):
        if obs_type not in OBS_TYPES:
            raise ValueError(f"obs_type must be one of {OBS_TYPES}, got {obs_type!r}")
        if render_mode != "rgb_array":
            raise ValueError(f"render_mode must be 'rgb_array', got {render_mode!r}")
        sizes = {
            "observation_width": observation_width,
            "observation_height": observation_height,
            "visualization_width": visualization_width,
            "visualization_height": visualization_height,
        }
        _check_env_numbers({"max_delta_pos": max_delta_pos, "max_delta_rot": max_delta_rot}, sizes)
        self.obs_type = obs_type
        self.render_mode = render_mode
        self.noise_level = noise
        self._noise = get_noise_spec(noise)
        self.task_description = resolve_instruction(instruction)
        self.task = TASK
        self.robot = robot if robot is not None else FloatingGrippers()
        self.arms = self.robot.arms
        self.max_delta_pos = max_delta_pos
        self.max_delta_rot = max_delta_rot
        self.fps = self.metadata["render_fps"]

        self.model = mujoco.MjModel.from_xml_string(
            build_mjcf(
                self.robot,
                max(observation_width, visualization_width),
                max(observation_height, visualization_height),
            )
        )
        self.frame_skip = int(round(1.0 / (self.fps * PHYSICS_TIMESTEP)))
        self.data = mujoco.MjData(self.model)
        self.robot.bind(self.model, self.data)
        self._adapter_body = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, "dynamic_adapter")
        jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, "adapter_free")
        self._adapter_qpos = self.model.jnt_qposadr[jid]
        self._adapter_dof = self.model.jnt_dofadr[jid]

        all_cams = (FRONT_CAMERA, *self.robot.camera_names)
        self.cameras = tuple(cameras) if obs_type not in STATE_OBS_TYPES else ()
        for cam in self.cameras:
            if cam not in all_cams:
                raise ValueError(f"unknown camera {cam!r}; available: {all_cams}")
        if obs_type not in STATE_OBS_TYPES and not self.cameras:
            raise ValueError(f"obs_type {obs_type!r} needs at least one camera")
        self.observation_width, self.observation_height = observation_width, observation_height
        self.visualization_width, self.visualization_height = visualization_width, visualization_height

        n_arms = len(self.arms)
        self.action_space = spaces.Box(-1.0, 1.0, (ACTION_DIM_PER_ARM * n_arms,), np.float32)
        obs = {}
        if obs_type != "pixels":
            obs["agent_pos"] = spaces.Box(-np.inf, np.inf, (STATE_DIM_PER_ARM * n_arms,), np.float32)
        if obs_type == "environment_state_agent_pos":
            obs["environment_state"] = obs["agent_pos"]
        if self.cameras:
            img = spaces.Box(0, 255, (observation_height, observation_width, 3), np.uint8)
            obs["pixels"] = spaces.Dict({cam: img for cam in self.cameras})
        self.observation_space = spaces.Dict(obs)

        self._obs_renderer: mujoco.Renderer | None = None
        self._viz_renderer: mujoco.Renderer | None = None
        self.reference: T.Reference | None = None
        self.step_index = 0
        self._ft_ewma = np.zeros((n_arms, 6))
        self._last_obs: dict | None = None
        self._ended: str | None = None  # why the episode terminated; stepping then raises

    # ------------------------------------------------------------------ state access
    def adapter_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """Measured (position, rotation) of the dynamic adapter frame."""
        b = self._adapter_body
        return self.data.xpos[b].copy(), self.data.xmat[b].reshape(3, 3).copy()

    def set_adapter_pose(self, pos: np.ndarray, rot: np.ndarray) -> None:
        """Teleport the adapter at rest (tests and tools); runs `mj_forward`."""
        a = self._adapter_qpos
        self.data.qpos[a : a + 3] = pos
        self.data.qpos[a + 3 : a + 7] = matrix_to_quat(rot)
        self.data.qvel[self._adapter_dof : self._adapter_dof + 6] = 0.0
        mujoco.mj_forward(self.model, self.data)

    def peg_errors(self) -> np.ndarray:
        """(A, 3) far peg point minus hole point per arm."""
        return T.far_peg_errors(*self.adapter_pose())

    def is_success(self) -> bool:
        return T.is_seated(self.peg_errors())

    def noise_free_state(self) -> np.ndarray:
        """The 36-D `agent_pos` of the current state without observation noise (diagnostics: what the policy
        would see from a perfect sensor). Draws nothing from `np_random`, so calling it leaves the episode's
        noise sequence unchanged."""
        noise, self._noise = self._noise, None
        try:
            return self._state()
        finally:
            self._noise = noise

    def noise_free_copy(self) -> BimanualInsertionEnv:
        """A deep copy of the env in its current state, with the noise off (diagnostics: what a planner that
        knows the true state would predict for the next steps). Stepping the copy leaves this env, its
        simulation and its `np_random` untouched."""
        if self._obs_renderer is not None or self._viz_renderer is not None:
            raise RuntimeError("noise_free_copy() needs an env that has not rendered (obs_type 'state', no render())")
        sim = copy.deepcopy(self)
        sim._noise = None
        return sim

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        start_pos, start_rot = T.sample_start_pose(self.np_random)
        a = self._adapter_qpos
        d.qpos[a : a + 3] = start_pos
        d.qpos[a + 3 : a + 7] = matrix_to_quat(start_rot)
        for arm in self.arms:
            gp, gr = T.nominal_grasp(arm)
            self.robot.place(arm, start_pos + start_rot @ gp, start_rot @ gr)
            self.robot.close_on_handle(arm, handle_thickness=g.HANDLE_SIZE[1])
        mujoco.mj_forward(m, d)
        mujoco.mj_step(m, d, nstep=SETTLE_STEPS)
        self._warnings_seen = int(np.sum(d.warning.number))

        ad_pos, ad_rot = self.adapter_pose()
        grasps = {}
        for arm in self.arms:
            p, r = self.robot.ee_pose(arm)
            grasps[arm] = (ad_rot.T @ (p - ad_pos), ad_rot.T @ r)
        self.reference = T.build_reference(ad_pos, ad_rot, grasps, self.fps)
        hover_pos, hover_rot = T.hover_adapter_pose()
        self._hover = [(hover_pos + hover_rot @ gp, hover_rot @ gr) for gp, gr in grasps.values()]
        for k, arm in enumerate(self.arms):
            f, t = self.robot.wrench(arm)
            self._ft_ewma[k, :3], self._ft_ewma[k, 3:] = f, t
        self.step_index = 0
        self._ended = None
        obs = self._observation()
        self._last_obs = obs
        return obs, {"is_success": False}

    def _limit(self, d_rot: np.ndarray, dp: np.ndarray) -> tuple[np.ndarray, np.ndarray, tuple[bool, bool]]:
        """One arm's delta within the per-step limits: |dp| scaled down to `max_delta_pos`, the rotation angle to
        `max_delta_rot` (same axis); also whether each was limited."""
        n = np.linalg.norm(dp)
        pos_limited = n > self.max_delta_pos
        if pos_limited:
            dp = dp * (self.max_delta_pos / n)
        rotvec = matrix_to_axis_angle(d_rot)
        angle = np.linalg.norm(rotvec)
        rot_limited = angle > self.max_delta_rot
        if rot_limited:
            d_rot = axis_angle_to_matrix(rotvec * (self.max_delta_rot / angle))
        return d_rot, dp, (pos_limited, rot_limited)

    def clip_action(self, action) -> np.ndarray:
        """`action` (float32) with each arm's delta brought within the limits `step` applies: what the robot can
        execute in one step. An arm within both limits keeps its numbers exactly; a limited part is rewritten
        (dp scaled; the rotation as the 6D of the limited matrix). `step` limits again after the action noise.
        Demonstrations store this, so labels stay in the range the robot can act on.

        Raises:
            ValueError: for a malformed action (as `step`).
        """
        act = self._checked_action(action)
        out = act.astype(np.float32)
        for k, (d_rot, dp) in enumerate(self._decode_action(act)):
            d_rot, dp, (pos_limited, rot_limited) = self._limit(d_rot, dp)
            base = k * ACTION_DIM_PER_ARM
            if pos_limited:
                out[base + 6 : base + 9] = dp
            if rot_limited:
                out[base : base + 6] = matrix_to_sixd(d_rot)
        return out

    def _checked_action(self, action) -> np.ndarray:
        """`action` as float64, or a ValueError: real numbers (a float or integer dtype; not complex, whose
        imaginary part numpy would drop with only a warning, nor bool, strings or objects) of the action
        space's shape, all finite."""
        try:
            raw = np.asarray(action)
        except (TypeError, ValueError) as e:  # e.g. ragged nested lists
            raise ValueError(f"action must be numeric with shape {self.action_space.shape}: {e}") from e
        if raw.dtype.kind not in "iuf":
            why = " (numpy would drop the imaginary part with only a warning)" if raw.dtype.kind == "c" else ""
            raise ValueError(
                f"action must be numeric and real (a float or integer dtype) with shape {self.action_space.shape}, "
                f"got dtype {raw.dtype}{why}: pass the policy's float action (LeRobot's postprocessor gives float32)."
            )
        act = raw.astype(np.float64)
        if act.shape != self.action_space.shape:
            raise ValueError(f"action must have shape {self.action_space.shape}, got {act.shape}")
        if not np.all(np.isfinite(act)):
            bad = np.flatnonzero(~np.isfinite(act)).tolist()
            raise ValueError(f"action has non-finite values (NaN or inf) at indices {bad}")
        return act

    def _decode_action(self, act: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """Per arm (rotation delta, position delta) of an action checked by `_checked_action`."""
        out = []
        for k in range(len(self.arms)):
            a = act[k * ACTION_DIM_PER_ARM : (k + 1) * ACTION_DIM_PER_ARM]
            try:
                d_rot = sixd_to_matrix(a[:6])
            except ValueError:  # no frame defined (e.g. all zeros): no rotation, see Action Space
                d_rot = np.eye(3)
            out.append((d_rot, a[6:9].copy()))
        return out

    def step(self, action):
        if self.reference is None:
            raise RuntimeError("call reset() before step()")
        if self._ended is not None:
            raise RuntimeError(
                f"The episode terminated at step {self.step_index} ({self._ended}); call reset() before "
                "step(). Stepping on would pay the success bonus again or run on a failed simulation."
            )
        deltas = self._decode_action(self._checked_action(action))  # raises before the simulation is touched
        m, d = self.model, self.data
        rng, ns = self.np_random, self._noise
        for arm, (d_rot, dp) in zip(self.arms, deltas, strict=True):
            if ns is not None:
                dp = perturb_vector(dp, ns.action_scale, ns.action_bias, rng)
                d_rot = random_rotation(ns.action_rot_deg, rng) @ d_rot
            d_rot, dp, _ = self._limit(d_rot, dp)
            p, r = self.robot.ee_pose(arm)
            self.robot.command(arm, p + dp, d_rot @ r)
        mujoco.mj_step(m, d, nstep=self.frame_skip)
        self.step_index += 1

        n_warn = int(np.sum(d.warning.number))
        failure = None
        if n_warn != self._warnings_seen:
            failure = f"MuJoCo warning during step {self.step_index}: " + ", ".join(
                f"{mujoco.mjtWarning(i).name}" for i, w in enumerate(d.warning.number) if w
            )
            self._warnings_seen = n_warn
        elif not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            failure = f"non-finite simulation state at step {self.step_index}"
        if failure is not None:
            self._ended = f"physics failure: {failure}"
            info = {"is_success": False, "failure_reason": failure}
            return self._last_obs, -float(len(self.arms)), True, False, info

        for k, arm in enumerate(self.arms):
            f, t = self.robot.wrench(arm)
            self._ft_ewma[k, :3] += FT_EWMA_ALPHA * (f - self._ft_ewma[k, :3])
            self._ft_ewma[k, 3:] += FT_EWMA_ALPHA * (t - self._ft_ewma[k, 3:])
        peg_err = self.peg_errors()
        success = T.is_seated(peg_err)
        poses = [self.robot.ee_pose(arm) for arm in self.arms]
        i = self.reference.index(self.step_index)
        pos_err = np.empty((len(self.arms), 3))
        quat_err = np.empty((len(self.arms), 3))
        for k, (p, r) in enumerate(poses):
            pos_err[k] = p - self.reference.ee_pos[i, k]
            quat_err[k] = quat_error(self.reference.ee_rot[i, k], r)
        reward = T.tracking_reward(pos_err, quat_err) + (T.SUCCESS_BONUS if success else 0.0)
        obs = self._observation(peg_err, poses)
        self._last_obs = obs
        if success:
            self._ended = "success"
        return obs, reward, success, False, {"is_success": success}

    # ------------------------------------------------------------------ observations
    def _state(self, peg_err: np.ndarray | None = None, poses: list | None = None) -> np.ndarray:
        """The 36-D state; `peg_err` and `poses` (per-arm EE poses) are recomputed if not given."""
        ns, rng = self._noise, self.np_random
        if peg_err is None:
            peg_err = self.peg_errors()
        if poses is None:
            poses = [self.robot.ee_pose(arm) for arm in self.arms]
        parts = []
        for k, (p, r) in enumerate(poses):
            hp, hr = self._hover[k]
            rel_rot = hr @ r.T
            rel_pos = hp - p
            pe = peg_err[k]
            ft = self._ft_ewma[k]
            if ns is not None:
                rel_rot = random_rotation(ns.obs_rot_deg, rng) @ rel_rot
                rel_pos = perturb_vector(rel_pos, ns.obs_scale, ns.obs_bias, rng)
                pe = perturb_vector(pe, ns.obs_scale, ns.obs_bias, rng)
                ft = perturb_vector(ft, ns.ft_scale, ns.ft_bias, rng)
            parts += [matrix_to_sixd(rel_rot), rel_pos, np.cbrt(pe), ft]
        return np.concatenate(parts).astype(np.float32)

    def _observation(self, peg_err: np.ndarray | None = None, poses: list | None = None) -> dict:
        obs = {}
        if self.obs_type != "pixels":
            obs["agent_pos"] = self._state(peg_err, poses)
        if self.obs_type == "environment_state_agent_pos":
            obs["environment_state"] = obs["agent_pos"].copy()
        if self.cameras:
            if self._obs_renderer is None:
                self._obs_renderer = mujoco.Renderer(self.model, self.observation_height, self.observation_width)
            pixels = {}
            for cam in self.cameras:
                self._obs_renderer.update_scene(self.data, camera=cam)
                pixels[cam] = self._obs_renderer.render()
            obs["pixels"] = pixels
        return obs

    def render(self) -> np.ndarray:
        """uint8 (H, W, 3) frame of the front camera at the visualization size."""
        if self._viz_renderer is None:
            self._viz_renderer = mujoco.Renderer(self.model, self.visualization_height, self.visualization_width)
        self._viz_renderer.update_scene(self.data, camera=FRONT_CAMERA)
        return self._viz_renderer.render()

    def close(self) -> None:
        for r in (self._obs_renderer, self._viz_renderer):
            if r is not None:
                r.close()
        self._obs_renderer = self._viz_renderer = None


def _check_env_numbers(limits: dict, sizes: dict) -> None:
    """Per-step motion limits: finite and > 0; image sizes: positive integers (ValueError naming the argument)."""
    for name, value in limits.items():
        if isinstance(value, bool) or not isinstance(value, int | float) or not np.isfinite(value) or value <= 0:
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    for name, value in sizes.items():
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < 1:
            raise ValueError(f"{name} must be a positive integer, got {value!r}")
