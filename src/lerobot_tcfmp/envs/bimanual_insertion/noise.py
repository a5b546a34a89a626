"""Action and observation noise: x <- x * U(1 - scale, 1 + scale) + U(-bias, bias) per axis,
orientations pre-multiplied by a random roll/pitch/yaw of U(-rot, rot) per axis, fresh
every step, drawn from the env's `np_random`.

`ORIGINAL_NOISE` is the table of Drolet et al. (RA-L 2024), whose compliant UR5 at 111 Hz
filters per-step perturbations. A stiff mocap weld passes them straight to the adapter (the
expert then fails at "high"), so this robot was re-tuned instead of the numbers: the
floating grippers low-pass filter their commanded pose (`FloatingGrippers.command_smoothing`
= 0.3) and `NOISE_LEVELS` keeps the original values. See docs/bimanual_insertion.md.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from lerobot_tcfmp.envs.bimanual_insertion.rotations import rpy_to_matrix


@dataclass(frozen=True)
class NoiseSpec:
    """Half-widths of the uniform noise; angles in degrees, biases in metres (F/T: N, N m)."""

    action_scale: float = 0.0
    action_bias: float = 0.0
    action_rot_deg: float = 0.0
    obs_scale: float = 0.0
    obs_bias: float = 0.0
    obs_rot_deg: float = 0.0
    ft_scale: float = 0.0
    ft_bias: float = 0.0


ORIGINAL_NOISE: dict[str, NoiseSpec] = {
    "low": NoiseSpec(0.1, 0.01, 3.0, 0.05, 0.01, 2.0, 0.05, 0.01),
    "high": NoiseSpec(0.3, 0.02, 6.5, 0.1, 0.02, 5.0, 0.1, 0.02),
}

NOISE_LEVELS: dict[str, NoiseSpec | None] = {
    "none": None,
    "low": ORIGINAL_NOISE["low"],
    "high": ORIGINAL_NOISE["high"],
}


def get_noise_spec(level: str | NoiseSpec) -> NoiseSpec | None:
    """The spec of a named level (None for "none"); a `NoiseSpec` is returned as is.

    Raises:
        ValueError: for an unknown level.
    """
    if isinstance(level, NoiseSpec):
        return level
    if level not in NOISE_LEVELS:
        raise ValueError(f"noise must be one of {list(NOISE_LEVELS)}, got {level!r}")
    return NOISE_LEVELS[level]


def split_noise(spec: NoiseSpec) -> tuple[NoiseSpec, NoiseSpec]:
    """(action noise only, observation noise only) of `spec`: the two halves of a level, to measure which one
    costs a policy more. The observation half keeps the F/T noise (the F/T reading is part of the observation)."""
    action = NoiseSpec(action_scale=spec.action_scale, action_bias=spec.action_bias, action_rot_deg=spec.action_rot_deg)
    observation = replace(spec, action_scale=0.0, action_bias=0.0, action_rot_deg=0.0)
    return action, observation


def perturb_vector(x: np.ndarray, scale: float, bias: float, rng: np.random.Generator) -> np.ndarray:
    return x * rng.uniform(1.0 - scale, 1.0 + scale, size=x.shape) + rng.uniform(-bias, bias, size=x.shape)


def random_rotation(max_deg: float, rng: np.random.Generator) -> np.ndarray:
    return rpy_to_matrix(np.deg2rad(rng.uniform(-max_deg, max_deg, size=3)))
