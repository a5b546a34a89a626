"""ConditionalUnet1D: (B, T, A) in, (B, T, A) out, for every horizon divisible by the down-sampling."""

import pytest
import torch

from lerobot_tcfmp.nn.unet1d import ConditionalUnet1D


@pytest.mark.parametrize("horizon", [8, 16, 32])
@pytest.mark.parametrize("down_dims", [(16,), (16, 32), (16, 32, 64)])
def test_unet_output_shape(horizon, down_dims):
    net = ConditionalUnet1D(action_dim=3, cond_dim=10, down_dims=down_dims, kernel_size=5, n_groups=4)
    out = net(torch.randn(2, horizon, 3), torch.randn(2, 10))
    assert out.shape == (2, horizon, 3)
