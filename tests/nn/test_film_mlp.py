"""FiLMMLP / FiLMBlock: shapes, the zero-initialised output layer, residual connections, and FiLM
conditioning (scale and shift from the conditioning vector) applied as documented."""

import pytest
import torch
from torch import nn

from lerobot_tcfmp.nn.film_mlp import FiLMBlock, FiLMMLP


def test_output_shape_and_zero_output_at_initialisation():
    torch.manual_seed(0)
    net = FiLMMLP(in_dim=3, cond_dim=5, out_dim=2, hidden_dims=(8, 8, 4))
    out = net(torch.randn(6, 3), torch.randn(6, 5))
    assert out.shape == (6, 2)
    assert torch.equal(out, torch.zeros(6, 2))  # the output layer starts at zero
    assert len(net.blocks) == 3 and [b.residual for b in net.blocks] == [False, True, False]
    with pytest.raises(ValueError, match="at least one hidden width"):
        FiLMMLP(in_dim=3, cond_dim=5, out_dim=2, hidden_dims=())


def test_the_conditioning_changes_the_output():
    torch.manual_seed(0)
    net = FiLMMLP(in_dim=3, cond_dim=5, out_dim=2, hidden_dims=(8, 8))
    nn.init.normal_(net.out.weight)
    x = torch.randn(4, 3)
    c1, c2 = torch.randn(4, 5), torch.randn(4, 5)
    assert not torch.allclose(net(x, c1), net(x, c2))
    assert torch.equal(net(x, c1), net(x, c1))
    # Row i of the output depends on row i of the conditioning only.
    mixed = torch.cat([c1[:2], c2[2:]])
    torch.testing.assert_close(net(x, mixed)[:2], net(x, c1)[:2])


def _set_film(block: FiLMBlock, scale: torch.Tensor, shift: torch.Tensor) -> None:
    """A FiLM layer that ignores the conditioning and gives this scale and shift."""
    with torch.no_grad():
        block.film.weight.zero_()
        block.film.bias.copy_(torch.cat([scale, shift]))


@pytest.mark.parametrize(("dim_in", "dim_out"), [(4, 6), (6, 6)])
def test_block_applies_scale_and_shift_then_mish(dim_in, dim_out):
    torch.manual_seed(0)
    block = FiLMBlock(dim_in, dim_out, cond_dim=3)
    scale, shift = torch.randn(dim_out), torch.randn(dim_out)
    _set_film(block, scale, shift)
    x, cond = torch.randn(5, dim_in), torch.randn(5, 3)
    h = nn.functional.mish(
        nn.functional.layer_norm(block.linear(x), (dim_out,), block.norm.weight, block.norm.bias) * (1 + scale) + shift
    )
    expected = x + h if dim_in == dim_out else h  # residual only when the widths match
    torch.testing.assert_close(block(x, cond), expected)
    _set_film(block, torch.zeros(dim_out), torch.zeros(dim_out))  # identity FiLM: a plain Linear-LayerNorm-Mish
    plain = nn.functional.mish(block.norm(block.linear(x)))
    torch.testing.assert_close(block(x, cond), x + plain if dim_in == dim_out else plain)
