"""Inpainting by replacement (`flow.inpainting.replacement_velocity`, `--policy.rtc_inpainting=replacement`):
where the weight is 1 the prefix runs on the straight path from its noise to the target and ends on it, where it
is 0 the sampler is untouched, and the network sees the prefix where that path puts it."""

import pytest
import torch

from lerobot_tcfmp.flow import inpainting, solvers


def _field(x, t):
    return torch.sin(3 * x) - 2 * t  # any field: the prefix must not depend on it


@pytest.mark.parametrize("method", ["euler", "heun", "midpoint"])
def test_fully_weighted_positions_end_on_the_target_and_the_rest_are_untouched(method):
    torch.manual_seed(0)
    x0, target = torch.randn(2, 6, 3), torch.rand(2, 6, 3) * 2 - 1
    weights = torch.tensor([0.0, 1.0, 1.0, 0.0, 0.0, 0.0])
    v = inpainting.replacement_velocity(_field, target, weights, x0)
    out = solvers.integrate(v, x0, num_steps=7, method=method)
    torch.testing.assert_close(out[:, 1:3], target[:, 1:3])
    # positions the field treats independently (this one is elementwise) are the plain sampler's
    plain = solvers.integrate(_field, x0, num_steps=7, method=method)
    torch.testing.assert_close(out[:, [0, 3, 4, 5]], plain[:, [0, 3, 4, 5]])


def test_the_network_sees_the_prefix_on_its_straight_path():
    """At every evaluation the replaced positions are (1 - t) x0 + t Y: where training puts a chunk Y at time t."""
    torch.manual_seed(1)
    x0, target = torch.randn(1, 4, 2), torch.rand(1, 4, 2)
    weights = torch.tensor([1.0, 1.0, 0.0, 0.0])
    seen = []

    def field(x, t):
        seen.append((x[:, :2].clone(), float(t)))
        return -x

    solvers.integrate(inpainting.replacement_velocity(field, target, weights, x0), x0, num_steps=5)
    assert len(seen) == 5
    for x, t in seen:
        torch.testing.assert_close(x, (1 - t) * x0[:, :2] + t * target[:, :2])


def test_partial_weights_blend_and_none_target_returns_the_velocity():
    x0, target = torch.zeros(1, 2, 1), torch.ones(1, 2, 1)
    v = inpainting.replacement_velocity(lambda x, t: torch.full_like(x, 3.0), target, torch.tensor([0.25, 0.0]), x0)
    torch.testing.assert_close(v(x0, torch.tensor(0.0)), torch.tensor([[[0.75 * 3 + 0.25 * 1], [3.0]]]))
    assert inpainting.replacement_velocity(_field, None, torch.ones(2), x0) is _field
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        inpainting.replacement_velocity(_field, target, torch.tensor([1.5, 0.0]), x0)
