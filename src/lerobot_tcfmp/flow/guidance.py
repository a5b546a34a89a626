"""Classifier-free guidance (CFG) for a velocity field conditioned on an optional text embedding.

The TC-FMP paper writes `u = (1 - w) u(y = null) + w u(y)`, which equals
`u_null + w (u_y - u_null)`: w = 1 is the plain conditional field, w = 0 the unconditional one.
"""

import torch
from torch import Tensor

from lerobot_tcfmp.flow.solvers import VelocityFn


def combine(v_uncond: Tensor, v_cond: Tensor, guidance_scale: float) -> Tensor:
    """CFG combination `v_uncond + w (v_cond - v_uncond)` (= `(1 - w) v_uncond + w v_cond`)."""
    return v_uncond + guidance_scale * (v_cond - v_uncond)


def guided_velocity(
    network,
    cond: Tensor,
    null_cond: Tensor | None,
    guidance_scale: float,
    batched: bool = True,
) -> VelocityFn:
    """Build `v(x, t)` with classifier-free guidance from a network `network(x, t, cond)`.

    Args:
        network: callable `(x (B, T, A), t (B,), cond (B, C)) -> (B, T, A)`.
        cond: (B, C) conditioning with the text embedding.
        null_cond: (B, C) the same conditioning with the null text embedding, or None for no guidance.
        guidance_scale: w. With w == 1 or `null_cond is None` only the conditional pass runs.
        batched: evaluate the conditional and unconditional fields in one network pass of batch 2B
            (the default: on small batches one pass costs far less than two). False runs two passes
            (kept for benchmarks and for the equality test).
    Returns:
        The velocity function for an ODE solver; each call costs one network pass.
    """
    batch_size = cond.shape[0]

    if null_cond is None or guidance_scale == 1.0:

        def conditional(x: Tensor, t: Tensor) -> Tensor:
            return network(x, t.expand(batch_size), cond)

        return conditional

    if batched:
        pair_cond = torch.cat([cond, null_cond], dim=0)  # (2B, C), built once per chunk

        def batched_cfg(x: Tensor, t: Tensor) -> Tensor:
            v = network(torch.cat([x, x], dim=0), t.expand(2 * batch_size), pair_cond)
            v_cond, v_uncond = v.chunk(2, dim=0)
            return combine(v_uncond, v_cond, guidance_scale)

        return batched_cfg

    def two_pass_cfg(x: Tensor, t: Tensor) -> Tensor:
        t_b = t.expand(batch_size)
        return combine(network(x, t_b, null_cond), network(x, t_b, cond), guidance_scale)

    return two_pass_cfg
