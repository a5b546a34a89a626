"""Inference time grids: the times 0 = t_0 < t_1 < ... < t_n = 1 at which the ODE solver steps.

- "uniform": t_i = i / n, as the solvers used to do alone.
- "front_loaded": t_i = (i / n) ** p with `power` p > 1: short steps near the noise, where the sample's
  fate is decided, and a long last step that queries the velocity little near t = 1, where flow matching
  determines it worst (the solvers' module docstring, "heun").
- "jump": n - 1 uniform steps on [0, `jump`], then one step from `jump` to 1 (Dense-Jump's inference
  schedule, arXiv 2509.13574: the last stretch in one step, so no evaluation lands in it). With n = 1 it is
  the single step 0 -> 1.

Written as one string (a command-line value): "uniform", "front_loaded:<power>", "jump:<t>" (`time_grid_fields`).
"""

import torch
from torch import Tensor

TIME_GRIDS: tuple[str, ...] = ("uniform", "front_loaded", "jump")


def check_time_grid(kind: str, power: float, jump: float) -> None:
    """ValueError naming the field unless the grid `kind` with these parameters is well defined."""
    if kind not in TIME_GRIDS:
        raise ValueError(f"`time_grid` must be one of {TIME_GRIDS}, got {kind!r}: pass `--policy.time_grid=uniform`.")
    if not float(power) > 0:
        raise ValueError(f"`time_grid_power` must be > 0 (1 is the uniform grid), got {power!r}.")
    if not 0.0 < float(jump) < 1.0:
        raise ValueError(f"`time_grid_jump` must be in (0, 1), the time the last step starts at, got {jump!r}.")


def time_grid(
    kind: str,
    num_steps: int,
    *,
    power: float = 2.0,
    jump: float = 0.8,
    device: torch.device | str = "cpu",
    dtype: torch.dtype = torch.float32,
) -> Tensor:
    """(num_steps + 1,) increasing times from exactly 0 to exactly 1."""
    check_time_grid(kind, power, jump)
    if num_steps < 1:
        raise ValueError(f"num_steps must be >= 1, got {num_steps}.")
    fractions = torch.linspace(0.0, 1.0, num_steps + 1, dtype=torch.float64)
    if kind == "front_loaded":
        times = fractions**power
    elif kind == "jump" and num_steps > 1:
        before_jump = torch.linspace(0.0, jump, num_steps, dtype=torch.float64)
        times = torch.cat([before_jump, torch.ones(1, dtype=torch.float64)])
    else:
        times = fractions
    return times.to(device=device, dtype=dtype)


def time_grid_fields(spec: str) -> dict:
    """A grid written as one string, "uniform", "front_loaded:<power>" or "jump:<t>", -> the policy config fields
    it sets (`time_grid` and its parameter); ValueError naming the forms if malformed or out of range."""
    kind, _, value = spec.partition(":")
    if kind not in TIME_GRIDS or (kind == "uniform") != (value == ""):
        raise ValueError(f"A time grid is uniform, front_loaded:<power> or jump:<t>, got {spec!r}.")
    if kind == "uniform":
        return {"time_grid": "uniform"}
    parameter = "power" if kind == "front_loaded" else "jump"
    try:
        number = float(value)
    except ValueError:
        raise ValueError(f"A time grid is uniform, front_loaded:<power> or jump:<t>, got {spec!r}.") from None
    time_grid(kind, 1, **{parameter: number})  # ValueError naming the field if out of range
    return {"time_grid": kind, f"time_grid_{parameter}": number}
