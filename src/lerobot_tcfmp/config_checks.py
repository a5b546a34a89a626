"""Range checks for the policy configs (`receding_horizon.configuration` and its subclasses), and a
way for their messages to survive LeRobot's CLI.

draccus turns any `ValueError` raised in a config's `__post_init__` into "Couldn't instantiate class
TCFMPConfig using the given arguments", and LeRobot's parser then prints only that (`lerobot-train`,
`tcfmp-train`, `lerobot-eval`). `report_config_errors` logs the real reason before re-raising.
"""

import logging
import math
import numbers
from collections.abc import Callable, Sequence

logger = logging.getLogger("lerobot_tcfmp.config")


def report_config_errors(validate: Callable[[], None], config_name: str) -> None:
    """Run `validate()`; log a `ValueError`'s message (so the CLIs show it), then re-raise it."""
    try:
        validate()
    except ValueError as e:
        logger.error("Invalid %s: %s", config_name, e)
        raise


def check_number(
    name: str,
    value,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
    integer: bool = False,
) -> None:
    """Raise a ValueError naming `--policy.<name>`, the value and the range unless `value` is a finite number
    in the range.

    `low`/`high` are inclusive unless `low_open`/`high_open`; `integer` also requires an int (a Python or
    numpy integer: not a float, even 4.0, and not a bool), as draccus does for an `int` field on the CLI.
    """
    low_b, high_b = ("(" if low_open or low is None else "["), (")" if high_open or high is None else "]")
    allowed = f"{low_b}{'-inf' if low is None else low}, {'inf' if high is None else high}{high_b}"
    kind = "an integer" if integer else "a finite number"
    is_number = isinstance(value, numbers.Real) and not isinstance(value, bool)
    ok = is_number and (not integer or isinstance(value, numbers.Integral))
    ok = ok and math.isfinite(value)
    if ok and low is not None:
        ok = value > low if low_open else value >= low
    if ok and high is not None:
        ok = value < high if high_open else value <= high
    if not ok:
        flag = name.split("[")[0]
        raise ValueError(f"`{name}` must be {kind} in {allowed}, got {value!r}: pass `--policy.{flag}=<value>`.")


def check_positive_ints(name: str, values: Sequence) -> None:
    """Every element of `values` (e.g. `down_dims`) a positive integer, and at least one."""
    if len(values) < 1 or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in values):
        raise ValueError(f"`{name}` must be one or more positive integers, got {values!r}.")
