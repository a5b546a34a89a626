"""Real-Time Chunking's inpainting guidance (Black et al. 2025, "Real-Time Execution of Action Chunking Flow
Policies"), in this package's convention: t = 0 noise, t = 1 data, `dx/dt = v(x, t)`.

While a chunk is computed, the robot keeps executing the previous one. The new chunk should agree with the
actions that will run before it arrives (the first `delay` of the previous chunk's leftover, which are certain)
and blend into them over the next ones. RTC steers the sampler towards that prefix: at each step the denoised
estimate `x_hat = x + (1 - t) v(x, t)` (where the straight path would land at t = 1) is compared with the
target `Y` (the leftover, placed at the chunk's positions), and the velocity is corrected by

    v_rtc = v + g(t) * W * (Y - x_hat),      g(t) = min(beta, (t^2 + (1 - t)^2) / (t (1 - t))),

with `W` the prefix weights (`prefix_weights`: 1 on the `delay` actions that will run anyway, decaying to 0 at
the end of the execution horizon) and `beta` the largest guidance weight. This is LeRobot's guided RTC
(`lerobot.policies.rtc.modeling_rtc.RTCProcessor.denoise_step`): its Jacobian of `x_hat` is the identity (the
velocity is not differentiated), so the correction costs no extra network pass. It is written here rather than
taken from LeRobot because LeRobot's runs in the opposite time convention (noise at t = 1) on the whole latent,
while a TC-FMP chunk starts H_o - 1 steps in the past (the prefix sits at an offset), and it must also run
under LeRobot 0.6.1, which has no RTC; `tests/flow/test_inpainting.py` pins both equal to LeRobot's.

A second way to the same end, `replacement_velocity` (`--policy.rtc_inpainting=replacement`): inpainting by
replacement, the standard way to inpaint with a diffusion or flow sampler (as RePaint, Lugmayr et al. 2022, does
for diffusion; for a straight path no resampling is needed). Where the weight is 1 the chunk moves on the
straight path from its own initial noise `x_0` to the target, `v = Y - x_0`, so at every step the network sees
those positions exactly where the path to `Y` puts them at time t (guidance instead pushes them towards `Y`
with a gain that is capped at the noise end, which leaves them off the path the network was trained on, and
classifier-free guidance amplifies how the two branches differ there); partial weights blend the two
velocities, `(1 - W) v + W (Y - x_0)`. No guidance weight, no extra pass.

Composed with classifier-free guidance, the correction applies to the guided velocity
`v_cfg = v_null + w (v_y - v_null)`. The correction is affine in `v`, so applying it to each branch and then
combining them gives the same field; with no prefix (`inpainting_velocity(..., target=None)`) the velocity is
returned unchanged, so the sampler is exactly today's.
"""

import math
from typing import Literal

import torch
from torch import Tensor

from lerobot_tcfmp.flow.solvers import VelocityFn

PrefixSchedule = Literal["ZEROS", "ONES", "LINEAR", "EXP"]
SCHEDULES: tuple[str, ...] = ("ZEROS", "ONES", "LINEAR", "EXP")
# How the prefix steers the sampler: RTC's guidance (LeRobot's) or replacement (module docstring).
INPAINTING_METHODS: tuple[str, ...] = ("guidance", "replacement")


def prefix_weights(delay: int, execution_horizon: int, length: int, schedule: str = "LINEAR") -> Tensor:
    """(length,) weights of the leftover prefix, as LeRobot's RTC builds them (`RTCAttentionSchedule`).

    ZEROS: 1 on the first min(delay, execution_horizon) positions only. ONES: 1 on the first
    `execution_horizon`. LINEAR: 1 on the first `delay`, then a linear ramp down to (not including) 0 at
    `execution_horizon`, 0 after it. EXP: the ramp r replaced by r (e^r - 1) / (e - 1).
    """
    if schedule not in SCHEDULES:
        raise ValueError(f"Unknown RTC prefix schedule {schedule!r}; choose one of {SCHEDULES}.")
    if delay < 0 or execution_horizon < 0 or length < 1:
        raise ValueError(
            f"delay and execution_horizon must be >= 0 and length >= 1, got {delay}, {execution_horizon}, {length}."
        )
    end = min(execution_horizon, length)
    start = min(delay, end)
    weights = torch.zeros(length)
    if schedule == "ZEROS":
        weights[:start] = 1.0
        return weights
    weights[:end] = 1.0
    if schedule == "ONES":
        return weights
    ramp = torch.linspace(1, 0, end - start + 2)[1:-1]  # strictly between 1 and 0
    if schedule == "EXP":
        ramp = ramp * torch.expm1(ramp) / (math.e - 1)
    weights[start:end] = ramp
    return weights


def guidance_weight(t: Tensor, max_guidance_weight: float) -> Tensor:
    """g(t) = min(beta, (t^2 + (1 - t)^2) / (t (1 - t))): large near the noise and near the data."""
    t = torch.as_tensor(t, dtype=torch.float64)
    g = (t**2 + (1 - t) ** 2) / (t * (1 - t))
    return torch.nan_to_num(g, posinf=max_guidance_weight).clamp(max=max_guidance_weight)


def inpainting_velocity(
    velocity: VelocityFn, target: Tensor | None, weights: Tensor, max_guidance_weight: float
) -> VelocityFn:
    """`velocity` steered towards `target` where `weights` are positive (module docstring).

    Args:
        velocity: `v(x, t)` for x (B, T, A), e.g. the CFG-combined field of one chunk.
        target: (B, T, A) or (T, A): the previous chunk's leftover at this chunk's positions (anything where
            the weight is 0); None returns `velocity` itself.
        weights: (T,) prefix weights (`prefix_weights`, shifted to the leftover's positions).
        max_guidance_weight: beta, the cap of g(t) (LeRobot's `RTCConfig.max_guidance_weight`).
    """
    if target is None:
        return velocity
    if max_guidance_weight <= 0:
        raise ValueError(f"max_guidance_weight must be > 0, got {max_guidance_weight}.")

    w = weights.to(target).reshape(1, -1, 1)  # (1, T, 1), once per chunk, not per solver step

    def rtc(x: Tensor, t: Tensor) -> Tensor:
        v = velocity(x, t)
        x_hat = x + (1 - t) * v  # where the straight path from x lands at t = 1
        g = guidance_weight(t, max_guidance_weight).to(x)
        return v + g * w * (target - x_hat)

    return rtc


def replacement_velocity(velocity: VelocityFn, target: Tensor | None, weights: Tensor, noise: Tensor) -> VelocityFn:
    """`velocity` with the prefix replaced by the straight path from `noise` to `target` (module docstring):
    `(1 - W) v + W (Y - x_0)`; where W = 1 the sampled chunk ends at `target` exactly (up to rounding), where
    W = 0 the velocity is `velocity`'s.

    Args:
        velocity: `v(x, t)` for x (B, T, A), e.g. the CFG-combined field of one chunk.
        target: (B, T, A) or (T, A): the previous chunk's leftover at this chunk's positions; None returns
            `velocity` itself.
        weights: (T,) prefix weights in [0, 1] (`prefix_weights`, shifted to the leftover's positions).
        noise: (B, T, A), the sampler's initial noise x_0 (t = 0), the start of each straight path.
    """
    if target is None:
        return velocity
    if bool(((weights < 0) | (weights > 1)).any()):
        raise ValueError(f"replacement weights must lie in [0, 1], got {weights.tolist()}.")
    w = weights.to(noise).reshape(1, -1, 1)
    path_velocity = target.to(noise) - noise  # constant along each straight path

    def replaced(x: Tensor, t: Tensor) -> Tensor:
        return (1 - w) * velocity(x, t) + w * path_velocity

    return replaced
