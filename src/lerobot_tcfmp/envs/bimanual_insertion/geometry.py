"""Dimensions of the two adapters and the peg/hole layout (metres), pure numpy.

Frames: the stationary adapter frame is the world frame (origin on the floor). The dynamic
adapter frame has its origin at the centre of its bottom face, x across (0.15 m), y along
(0.70 m), z up. When seated, the dynamic adapter frame is the stationary frame lifted by
`STAND_TOP_Z`, so hole k sits on peg k.
"""

from __future__ import annotations

import numpy as np

# Peg centres in the stationary frame (x, y): a parallelogram, so only one orientation fits.
PEG_XY = np.array([[+0.0925, +0.13], [-0.0925, +0.33], [-0.0925, -0.33], [+0.0925, -0.13]])
# The far peg of each arm (the left arm holds the +y handle, the right arm the -y one).
FAR_PEG = {"left": 1, "right": 2}

PLATE_THICKNESS = 0.005
STAND_SIZE = (0.025, 0.025, 0.020)
STAND_TOP_Z = PLATE_THICKNESS + STAND_SIZE[2]  # 0.025: the "peg point" height
PEG_RADIUS = 0.005
PEG_HEIGHT = 0.020  # above the stand top, rounded tip included

HOLE_RADIUS = 0.0055  # inscribed radius of the 16-box ring: 0.5 mm radial clearance
HOLE_RING_SEGMENTS = 16
HOLE_RING_WIDTH = 0.008
TAB_THICKNESS = 0.010
TAB_SIZE = 0.040  # square tab around each hole

BASE_SIZE = (0.15, 0.70, 0.03)
HANDLE_SIZE = (0.09, 0.01, 0.05)
HANDLE_Y = {"left": +0.20, "right": -0.20}
# Grasp point (between the finger pads) in the dynamic adapter frame, per arm.
GRASP_Z = BASE_SIZE[2] + 0.035
GRASP_YAW = {"left": 0.0, "right": np.pi}

# Success tolerances on (peg point - hole point) of both far pegs.
SEATED_TOL_XY = 0.002
SEATED_TOL_Z = 0.0005


def peg_points() -> np.ndarray:
    """(4, 3) peg points (centre of each stand top) in the world frame."""
    return np.column_stack([PEG_XY, np.full(4, STAND_TOP_Z)])


def hole_points_local() -> np.ndarray:
    """(4, 3) hole points (centre of each hole on the bottom face) in the dynamic adapter frame."""
    return np.column_stack([PEG_XY, np.zeros(4)])


def seated_adapter_pose() -> tuple[np.ndarray, np.ndarray]:
    """(position, rotation) of the dynamic adapter frame when fully seated."""
    return np.array([0.0, 0.0, STAND_TOP_Z]), np.eye(3)


def orientation_fits(rot_z_only: np.ndarray, tol: float = HOLE_RADIUS - PEG_RADIUS) -> bool:
    """True if the holes, mapped in the plane by `rot_z_only` (2x2 or 3x3), can all sit on pegs.

    With the parallelogram layout the only in-plane rotation that fits is the identity: any
    other (with the best matching translation) leaves some hole further than `tol` from its
    peg. The layout is symmetric under y -> -y, i.e. the adapter turned upside down about its
    x axis, which the handles on top rule out.
    """
    r2 = np.asarray(rot_z_only)[:2, :2]
    holes = PEG_XY @ r2.T
    # Best translation is the mean offset for the nearest-peg matching.
    dists = np.linalg.norm(holes[:, None, :] - PEG_XY[None, :, :], axis=-1)
    match = dists.argmin(axis=1)
    if len(set(match.tolist())) < len(match):
        return False
    shift = (PEG_XY[match] - holes).mean(axis=0)
    return bool(np.all(np.linalg.norm(holes + shift - PEG_XY[match], axis=-1) <= tol))
