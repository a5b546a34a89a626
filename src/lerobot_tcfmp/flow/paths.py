"""The straight (optimal-transport) conditional probability path of flow matching.

Convention, used everywhere in this package (the TC-FMP paper's, and Lipman et al.'s):
time runs from t = 0 (noise, `x_0 ~ N(0, I)`) to t = 1 (data, `x_1` = a demonstrated action
chunk). LeRobot's own pi0/smolvla helpers use the opposite direction; do not mix them.

    x_t = t * x_1 + (1 - t) * x_0,        d/dt x_t = x_1 - x_0   (the regression target).
"""

from torch import Tensor


def interpolate(x_0: Tensor, x_1: Tensor, t: Tensor) -> Tensor:
    """Point of the straight path at time t.

    Args:
        x_0: (B, ...) noise sample.
        x_1: (B, ...) data sample.
        t: (B,) times in [0, 1].
    Returns:
        (B, ...) x_t = t x_1 + (1 - t) x_0.
    """
    t = t.reshape(-1, *([1] * (x_1.ndim - 1)))  # (B,) -> (B, 1, ..., 1)
    return t * x_1 + (1 - t) * x_0


def target_velocity(x_0: Tensor, x_1: Tensor) -> Tensor:
    """Conditional velocity of the straight path (constant in t): `x_1 - x_0` (the paper's `z - eps`)."""
    return x_1 - x_0
