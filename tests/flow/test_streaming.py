"""The streaming flow of SFP: the piecewise-linear reference path and the stabilised conditional flow."""

import torch

from lerobot_tcfmp.flow import streaming


def test_piecewise_linear_hits_knots_and_slopes():
    knots = torch.tensor([[[0.0, 0.0], [1.0, 2.0], [1.0, 4.0]]])  # K = 2 segments
    for tau, pos, vel in [
        (0.0, [0, 0], [2, 4]),
        (0.25, [0.5, 1], [2, 4]),
        (0.5, [1, 2], [0, 4]),
        (0.75, [1, 3], [0, 4]),
        (1.0, [1, 4], [0, 4]),
    ]:
        xi, xi_dot = streaming.piecewise_linear(knots, torch.tensor([tau]))
        assert torch.allclose(xi, torch.tensor([pos], dtype=torch.float32)), tau
        assert torch.allclose(xi_dot, torch.tensor([vel], dtype=torch.float32)), tau


def test_conditional_velocity_generates_the_conditional_path():
    """d/dtau [xi + sigma0 e^{-k tau} eps] = xi' - k (a - xi): finite differences inside a segment, and
    Euler integration of the target field from a(0) lands on the closed-form a(1)."""
    torch.manual_seed(0)
    knots = torch.randn(4, 5, 3)
    eps = torch.randn(4, 3)
    sigma0, k = 0.3, 2.0
    tau = torch.full((4,), 0.37)
    h = 1e-3

    def a(t):
        return streaming.sample_conditional(streaming.piecewise_linear(knots, t)[0], t, sigma0, k, eps)

    fd = (a(tau + h) - a(tau - h)) / (2 * h)
    xi, xi_dot = streaming.piecewise_linear(knots, tau)
    assert torch.allclose(fd, streaming.target_velocity(a(tau), xi, xi_dot, k), atol=1e-2)

    n = 4000
    x = a(torch.zeros(4))
    for i in range(n):
        t = torch.full((4,), i / n)
        xi, xi_dot = streaming.piecewise_linear(knots, t)
        x = x + streaming.target_velocity(x, xi, xi_dot, k) / n
    assert torch.allclose(x, a(torch.ones(4)), atol=5e-3)
