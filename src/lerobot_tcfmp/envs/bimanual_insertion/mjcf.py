"""Writing numbers into the generated MJCF (`scene.py`, `robot.py`)."""

from __future__ import annotations

import numpy as np


def fmt(*vals: float) -> str:
    """Numbers as an MJCF attribute value: space-separated, 9 significant digits."""
    return " ".join(f"{v:.9g}" for v in vals)


def look_at_xyaxes(pos: np.ndarray, target: np.ndarray) -> str:
    """The `xyaxes` of a camera at `pos` looking at `target` with the world's +z up in its image."""
    fwd = target - pos
    fwd /= np.linalg.norm(fwd)
    x = np.cross(fwd, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(x, fwd)
    return " ".join(f"{v:.4f}" for v in (*x, *y))
