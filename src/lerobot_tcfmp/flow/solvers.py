"""Fixed-step ODE solvers for `dx/dt = v(x, t)` from t = 0 (noise) to t = 1 (data).

Written here rather than taken from `torchdiffeq`: with 1-10 fixed steps the solvers are a few
lines each, and a library call would add per-step overhead and a dependency for no accuracy gain.

- Euler: first order, one velocity evaluation per step.
- Heun (explicit trapezoidal rule): second order, two evaluations per step.
"""

from collections.abc import Callable
from typing import Literal

import torch
from torch import Tensor

VelocityFn = Callable[[Tensor, Tensor], Tensor]
"""`v(x, t)`: x of any shape (B, ...), t a 0-d tensor; returns a tensor shaped like x."""

SolverName = Literal["euler", "heun"]
SOLVERS: tuple[str, ...] = ("euler", "heun")


def evaluations_per_step(method: str) -> int:
    """Velocity evaluations one step of `method` costs."""
    if method == "euler":
        return 1
    if method == "heun":
        return 2
    raise ValueError(f"Unknown ODE solver {method!r}; choose one of {SOLVERS}.")


def euler_step(velocity: VelocityFn, x: Tensor, t: Tensor, dt: Tensor) -> Tensor:
    return x + dt * velocity(x, t)


def heun_step(velocity: VelocityFn, x: Tensor, t: Tensor, dt: Tensor) -> Tensor:
    k_1 = velocity(x, t)
    k_2 = velocity(x + dt * k_1, t + dt)
    return x + 0.5 * dt * (k_1 + k_2)


def integrate(
    velocity: VelocityFn,
    x_0: Tensor,
    num_steps: int,
    method: str = "heun",
    t_start: float = 0.0,
    t_end: float = 1.0,
) -> Tensor:
    """Integrate `dx/dt = velocity(x, t)` from `t_start` to `t_end` with `num_steps` uniform steps.

    Args:
        velocity: the velocity field, see `VelocityFn`.
        x_0: (B, ...) state at `t_start` (noise, for sampling).
        num_steps: number of uniform steps (>= 1).
        method: "euler" or "heun".
    Returns:
        (B, ...) state at `t_end`.
    """
    if num_steps < 1:
        raise ValueError(f"num_steps must be >= 1, got {num_steps}.")
    step = {"euler": euler_step, "heun": heun_step}.get(method)
    if step is None:
        raise ValueError(f"Unknown ODE solver {method!r}; choose one of {SOLVERS}.")
    times = torch.linspace(t_start, t_end, num_steps + 1, dtype=x_0.dtype, device=x_0.device)
    x = x_0
    for i in range(num_steps):
        x = step(velocity, x, times[i], times[i + 1] - times[i])
    return x
