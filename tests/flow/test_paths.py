"""The OT path (t = 0 noise, t = 1 data) and its velocity target."""

import torch

from lerobot_tcfmp.flow import paths


def test_path_endpoints_and_target():
    x_0, x_1 = torch.randn(4, 16, 2), torch.randn(4, 16, 2)
    assert torch.equal(paths.interpolate(x_0, x_1, torch.zeros(4)), x_0)  # t = 0 is noise
    assert torch.allclose(paths.interpolate(x_0, x_1, torch.ones(4)), x_1)  # t = 1 is data
    t = torch.rand(4)
    x_t = paths.interpolate(x_0, x_1, t)
    # The straight path's time derivative is the regression target z - eps, whatever t.
    h = 1e-3
    fd = (paths.interpolate(x_0, x_1, t + h) - x_t) / h
    assert torch.allclose(fd, paths.target_velocity(x_0, x_1), atol=1e-2)
    assert torch.allclose(paths.target_velocity(x_0, x_1), x_1 - x_0)
