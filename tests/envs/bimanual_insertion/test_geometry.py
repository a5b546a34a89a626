"""Peg and hole layout in the compiled model, the one orientation that fits, and that no other seats."""

import lerobot_tcfmp.envs  # noqa: F401, I001  (first: sets MUJOCO_GL, registers the gym id and EnvConfig)
import mujoco
import numpy as np
import pytest

from lerobot_tcfmp.envs.bimanual_insertion import geometry as g
from lerobot_tcfmp.envs.bimanual_insertion.rotations import rot_z


def test_peg_layout_and_clearance(state_env):
    np.testing.assert_array_equal(g.PEG_XY, [[0.0925, 0.13], [-0.0925, 0.33], [-0.0925, -0.33], [0.0925, -0.13]])
    m = state_env.model
    for k, (x, y) in enumerate(g.PEG_XY):
        gid = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"peg_{k}")
        assert m.geom_type[gid] == mujoco.mjtGeom.mjGEOM_CAPSULE
        assert m.geom_size[gid][0] == pytest.approx(0.005)
        np.testing.assert_allclose(m.geom_pos[gid][:2], [x, y], atol=1e-9)
        site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"peg_{k}")
        assert m.site_pos[site][2] == pytest.approx(g.STAND_TOP_Z)
    # Inscribed radius of each 16-box hole ring, read off the compiled model.
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "dynamic_adapter")
    geoms = [i for i in range(m.ngeom) if m.geom_bodyid[i] == body]
    for x, y in g.PEG_XY:
        inner = []
        for i in geoms:
            d = np.linalg.norm(m.geom_pos[i][:2] - [x, y])
            if d < 0.011 and m.geom_size[i][0] == pytest.approx(g.HOLE_RING_WIDTH / 2):
                inner.append(d - m.geom_size[i][0])
        assert len(inner) == 16
        np.testing.assert_allclose(inner, 0.0055, atol=1e-8)
    assert g.HOLE_RADIUS - g.PEG_RADIUS == pytest.approx(0.0005)


def test_only_one_orientation_fits():
    assert g.orientation_fits(np.eye(3))
    for deg in range(1, 360):
        assert not g.orientation_fits(rot_z(np.deg2rad(deg))), deg
    assert not g.orientation_fits(np.diag([-1.0, 1.0, 1.0]))  # turned over about y
    # Turned over about x (handles down) is the layout's only symmetry.
    assert g.orientation_fits(np.diag([1.0, -1.0, 1.0]))


def _drop_adapter(env, rot):
    env.reset(seed=0)
    for arm in env.arms:  # grippers out of the way
        env.robot.place(arm, np.array([1.5, 1.0 if arm == "left" else -1.0, 0.5]), np.eye(3))
    pos, _ = g.seated_adapter_pose()
    env.set_adapter_pose(pos + [0, 0, 0.03], rot)
    mujoco.mj_step(env.model, env.data, nstep=500)
    return env.adapter_pose()


def test_wrong_orientation_cannot_seat(state_env):
    pos, _ = _drop_adapter(state_env, np.eye(3))
    assert state_env.is_success(), state_env.peg_errors()
    for yaw in (np.pi, np.pi / 2, np.deg2rad(3.0)):
        pos, _ = _drop_adapter(state_env, rot_z(yaw))
        assert not state_env.is_success(), yaw
        assert np.max(np.linalg.norm(state_env.peg_errors()[:, :2], axis=1)) > 0.005
