"""Streaming flow (Streaming Flow Policy, Jiang et al., CoRL 2025): the action trajectory IS the flow.

Flow time tau in [0, 1] spans the executed part of an action chunk. For a demonstrated trajectory
xi(tau) the conditional flow starts at a(0) ~ N(xi(0), sigma0^2) and follows the stabilised velocity

    v(a, tau | xi) = xi'(tau) - k (a - xi(tau)),

whose solution is a(tau) = xi(tau) + sigma0 exp(-k tau) eps: the marginal at tau is
N(xi(tau), sigma0^2 exp(-2 k tau)), so integrating a learned v from the current action produces the
next actions themselves, one per Euler step, with no separate noise-to-chunk integration.

Here xi is the piecewise-linear interpolant of K + 1 demonstrated actions at knots tau_i = i / K.
"""

import torch
from torch import Tensor


def piecewise_linear(actions: Tensor, tau: Tensor) -> tuple[Tensor, Tensor]:
    """xi(tau) and xi'(tau) of the piecewise-linear trajectory through `actions`.

    Args:
        actions: (B, K + 1, A) knots at tau = 0, 1/K, ..., 1 (K >= 1).
        tau: (B,) times in [0, 1].
    Returns:
        position (B, A) and velocity (B, A) (d/dtau, the slope of the segment holding tau; at a knot,
        the segment that starts there, and at tau = 1 the last one).
    """
    n_segments = actions.shape[1] - 1
    if n_segments < 1:
        raise ValueError(f"A trajectory needs at least 2 knots, got actions of shape {tuple(actions.shape)}.")
    scaled = tau.clamp(0.0, 1.0) * n_segments
    seg = scaled.floor().long().clamp(max=n_segments - 1)  # (B,)
    frac = (scaled - seg.to(scaled.dtype)).unsqueeze(-1)  # (B, 1)
    idx = seg.view(-1, 1, 1).expand(-1, 1, actions.shape[-1])
    start = actions.gather(1, idx).squeeze(1)
    end = actions.gather(1, idx + 1).squeeze(1)
    return start + frac * (end - start), (end - start) * n_segments


def sample_conditional(xi: Tensor, tau: Tensor, sigma0: float, gain: float, eps: Tensor) -> Tensor:
    """a(tau) = xi(tau) + sigma0 exp(-gain tau) eps; xi, eps (B, A), tau (B,)."""
    return xi + sigma0 * torch.exp(-gain * tau).unsqueeze(-1) * eps


def target_velocity(a: Tensor, xi: Tensor, xi_dot: Tensor, gain: float) -> Tensor:
    """The stabilised conditional velocity xi'(tau) - gain (a - xi(tau)), all (B, A)."""
    return xi_dot - gain * (a - xi)
