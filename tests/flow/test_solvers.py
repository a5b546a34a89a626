import math

import pytest
import torch

from lerobot_tcfmp.flow import solvers


def _linear_ode_error(method: str, n: int) -> float:
    """dx/dt = -2 x + cos(3 t), x(0) = 1, integrated to t = 1 against the closed form."""

    def v(x, t):
        return -2 * x + torch.cos(3 * t)

    x0 = torch.ones(1, dtype=torch.float64)
    x1 = solvers.integrate(v, x0, num_steps=n, method=method)
    # x(t) = (2 cos 3t + 3 sin 3t) / 13 + C e^{-2t}, C = 1 - 2/13
    exact = (2 * math.cos(3) + 3 * math.sin(3)) / 13 + (1 - 2 / 13) * math.exp(-2)
    return abs(x1.item() - exact)


@pytest.mark.parametrize("method,order", [("euler", 1), ("heun", 2)])
def test_order_of_accuracy(method, order):
    errors = [_linear_ode_error(method, n) for n in (16, 32, 64, 128)]
    rates = [math.log2(e1 / e2) for e1, e2 in zip(errors[:-1], errors[1:])]
    for r in rates:
        assert abs(r - order) < 0.15, (method, errors, rates)


def test_exact_cases():
    # Euler is exact for a constant velocity, Heun for a velocity linear in t.
    x0 = torch.randn(2, 3, dtype=torch.float64)
    c = torch.randn(2, 3, dtype=torch.float64)
    assert torch.allclose(solvers.integrate(lambda x, t: c, x0, 1, "euler"), x0 + c)
    out = solvers.integrate(lambda x, t: c * t, x0, 1, "heun")
    assert torch.allclose(out, x0 + 0.5 * c)


def test_evaluation_counts_and_errors():
    calls = []

    def v(x, t):
        calls.append(t.item())
        return torch.zeros_like(x)

    solvers.integrate(v, torch.zeros(1), 3, "heun")
    assert len(calls) == 3 * solvers.evaluations_per_step("heun") == 6
    calls.clear()
    solvers.integrate(v, torch.zeros(1), 3, "euler")
    assert calls == pytest.approx([0.0, 1 / 3, 2 / 3])
    with pytest.raises(ValueError, match="Unknown ODE solver"):
        solvers.integrate(v, torch.zeros(1), 3, "rk4")
    with pytest.raises(ValueError, match="num_steps"):
        solvers.integrate(v, torch.zeros(1), 0, "euler")
