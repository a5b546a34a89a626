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


@pytest.mark.parametrize("method,order", [("euler", 1), ("heun", 2), ("midpoint", 2)])
def test_order_of_accuracy(method, order):
    errors = [_linear_ode_error(method, n) for n in (32, 64, 128, 256)]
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
    assert len(calls) == solvers.num_evaluations("heun", 3) == 6
    assert calls[-1] == pytest.approx(1.0)  # the paper's Heun evaluates the field at t = 1
    calls.clear()
    solvers.integrate(v, torch.zeros(1), 3, "euler")
    assert calls == pytest.approx([0.0, 1 / 3, 2 / 3])
    with pytest.raises(ValueError, match="Unknown ODE solver"):
        solvers.integrate(v, torch.zeros(1), 3, "rk4")
    with pytest.raises(ValueError, match="num_steps"):
        solvers.integrate(v, torch.zeros(1), 0, "euler")


def test_heun_final_euler_never_evaluates_at_t1():
    calls = []

    def v(x, t):
        calls.append(t.item())
        return torch.zeros_like(x)

    for method in ("heun_final_euler", "midpoint"):
        for n in (1, 2, 3, 5):
            calls.clear()
            solvers.integrate(v, torch.zeros(1), n, method)
            assert len(calls) == solvers.num_evaluations(method, n)
            assert max(calls) < 1.0 - 1e-9, (method, n, calls)
    calls.clear()
    solvers.integrate(v, torch.zeros(1), 3, "heun_final_euler")
    assert calls == pytest.approx([0, 1 / 3, 1 / 3, 2 / 3, 2 / 3])  # Heun, Heun, then Euler from 2/3


def test_heun_final_euler_is_heun_then_euler():
    """n steps = Heun over [0, 1 - 1/n] in n - 1 steps, then one Euler step. Still second order
    overall: the single Euler step adds a local error O(h^2), the size of Heun's global error."""

    def v(x, t):
        return -2 * x + torch.cos(3 * t)

    x0 = torch.ones(3, dtype=torch.float64)
    n = 4
    mid = solvers.integrate(v, x0, n - 1, "heun", t_end=(n - 1) / n)
    expected = solvers.euler_step(
        v, mid, torch.tensor((n - 1) / n, dtype=torch.float64), torch.tensor(1 / n, dtype=torch.float64)
    )
    assert torch.allclose(solvers.integrate(v, x0, n, "heun_final_euler"), expected)
    errors = [_linear_ode_error("heun_final_euler", k) for k in (32, 64, 128, 256)]
    rates = [math.log2(a / b) for a, b in zip(errors[:-1], errors[1:])]
    assert all(abs(r - 2) < 0.15 for r in rates), (errors, rates)
