"""The MJCF scene, generated from primitives: floor, stationary and dynamic adapters, cameras.

Collision groups (contype / conaffinity): fixture and floor 1 / 2, adapter body 2 / 1 (touches
the fixture), adapter handles 2 / 4 and robot pads 4 / 2 (touch each other only). Geoms of
the fixture are static, so they never collide among themselves.
"""

from __future__ import annotations

import numpy as np

from lerobot_tcfmp.envs.bimanual_insertion import geometry as g
from lerobot_tcfmp.envs.bimanual_insertion.constants import FRONT_CAMERA, PHYSICS_TIMESTEP
from lerobot_tcfmp.envs.bimanual_insertion.mjcf import fmt, look_at_xyaxes
from lerobot_tcfmp.envs.bimanual_insertion.robot import BimanualRobot

_FRONT_CAMERA_POS = np.array([0.6, -0.25, 0.9])
_FRONT_CAMERA_LOOKAT = np.array([-0.3, 0.0, 0.05])
ADAPTER_DENSITY = 250.0  # kg/m^3: about 0.9 kg in all


def _stationary_adapter() -> str:
    geoms = []
    # The X: two 40 mm wide bars joining opposite pegs.
    for a, b in ((0, 2), (3, 1)):
        pa, pb = g.PEG_XY[a], g.PEG_XY[b]
        mid, d = (pa + pb) / 2.0, pb - pa
        yaw = np.arctan2(d[1], d[0])
        geoms.append(
            f'<geom class="fixture" type="box"'
            f' size="{fmt(np.linalg.norm(d) / 2 + 0.02, 0.02, g.PLATE_THICKNESS / 2)}"'
            f' pos="{fmt(mid[0], mid[1], g.PLATE_THICKNESS / 2)}" euler="0 0 {yaw:.6g}"/>'
        )
    sx, sy, sz = g.STAND_SIZE
    for k, (x, y) in enumerate(g.PEG_XY):
        geoms.append(
            f'<geom name="stand_{k}" class="fixture" type="box" size="{fmt(sx / 2, sy / 2, sz / 2)}"'
            f' pos="{fmt(x, y, g.PLATE_THICKNESS + sz / 2)}"/>'
        )
        z0 = g.STAND_TOP_Z
        z1 = g.STAND_TOP_Z + g.PEG_HEIGHT - g.PEG_RADIUS
        geoms.append(
            f'<geom name="peg_{k}" class="fixture" type="capsule" size="{g.PEG_RADIUS}"'
            f' fromto="{fmt(x, y, z0, x, y, z1)}" rgba="0.25 0.25 0.25 1"/>'
        )
        geoms.append(f'<site name="peg_{k}" pos="{fmt(x, y, z0)}" size="0.003" group="4"/>')
    return "\n      ".join(geoms)


def _dynamic_adapter() -> str:
    bx, by, bz = g.BASE_SIZE
    parts = [
        f'<geom name="adapter_base" class="adapter" type="box" size="{fmt(bx / 2, by / 2, bz / 2)}"'
        f' pos="0 0 {bz / 2}"/>'
    ]
    n, r_in, w, t = g.HOLE_RING_SEGMENTS, g.HOLE_RADIUS, g.HOLE_RING_WIDTH, g.TAB_THICKNESS
    half_tan = (r_in + w) * np.tan(np.pi / n)
    for k, (hx, hy) in enumerate(g.PEG_XY):
        for i in range(n):
            th = 2.0 * np.pi * i / n
            c = (r_in + w / 2.0) * np.array([np.cos(th), np.sin(th)])
            parts.append(
                f'<geom class="adapter" type="box" size="{fmt(w / 2, half_tan, t / 2)}"'
                f' pos="{fmt(hx + c[0], hy + c[1], t / 2)}" euler="0 0 {th:.6g}"/>'
            )
        # A square frame around the ring makes a solid 40 x 40 mm tab that overlaps the base edge.
        for dx, dy, sx, sy in (
            (0.0, 0.016, 0.02, 0.004),
            (0.0, -0.016, 0.02, 0.004),
            (0.016, 0.0, 0.004, 0.012),
            (-0.016, 0.0, 0.004, 0.012),
        ):
            parts.append(
                f'<geom class="adapter" type="box" size="{fmt(sx, sy, t / 2)}" pos="{fmt(hx + dx, hy + dy, t / 2)}"/>'
            )
        parts.append(f'<site name="hole_{k}" pos="{fmt(hx, hy, 0.0)}" size="0.003" group="4"/>')
    hx, hy, hz = g.HANDLE_SIZE
    for arm, y in g.HANDLE_Y.items():
        parts.append(
            f'<geom name="handle_{arm}" class="handle" type="box" size="{fmt(hx / 2, hy / 2, hz / 2)}"'
            f' pos="{fmt(0.0, y, bz + hz / 2)}"/>'
        )
    return "\n        ".join(parts)


def build_mjcf(robot: BimanualRobot, offscreen_width: int = 640, offscreen_height: int = 480) -> str:
    """The complete MJCF string of the scene with `robot` in it."""
    rp = robot.mjcf()
    cam_xy = look_at_xyaxes(_FRONT_CAMERA_POS, _FRONT_CAMERA_LOOKAT)
    return f"""<mujoco model="bimanual_quad_peg_insertion">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{PHYSICS_TIMESTEP}" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <visual>
    <global offwidth="{max(offscreen_width, 64)}" offheight="{max(offscreen_height, 64)}"/>
    <quality shadowsize="1024"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.5 0.5 0.5"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" rgb1="0.62 0.55 0.45" rgb2="0.58 0.51 0.42"
             width="256" height="256"/>
    <material name="floor" texture="grid" texrepeat="6 6"/>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.55 0.65 0.8" rgb2="0.2 0.25 0.3"
             width="64" height="64"/>
  </asset>
  <default>
    <default class="fixture">
      <geom contype="1" conaffinity="2" rgba="0.05 0.05 0.05 1" friction="0.6 0.005 0.0001"/>
    </default>
    <default class="adapter">
      <geom contype="2" conaffinity="1" density="{ADAPTER_DENSITY}" rgba="0.95 0.95 0.95 1"
            friction="0.6 0.005 0.0001"/>
    </default>
    <default class="handle">
      <geom contype="2" conaffinity="4" density="{ADAPTER_DENSITY}" rgba="0.9 0.9 0.9 1"
            friction="1 0.02 0.0001"/>
    </default>
  </default>
  <worldbody>
    <light pos="0 0 2.5" dir="0 0 -1" diffuse="0.6 0.6 0.6" castshadow="false"/>
    <geom name="floor" type="plane" size="2 2 0.05" material="floor" contype="1" conaffinity="2"/>
    <camera name="{FRONT_CAMERA}" pos="{fmt(*_FRONT_CAMERA_POS)}" xyaxes="{cam_xy}" fovy="62"/>
    <body name="stationary_adapter">
      {_stationary_adapter()}
    </body>
    <body name="dynamic_adapter" pos="0 0 0.3">
      <freejoint name="adapter_free"/>
        {_dynamic_adapter()}
    </body>
    {rp.worldbody}
  </worldbody>
  <equality>
    {rp.equality}
  </equality>
  <actuator>
    {rp.actuator}
  </actuator>
  <sensor>
    {rp.sensor}
  </sensor>
</mujoco>
"""
