"""TimeEmbedding: (B,) flow times -> (B, dim), through a sinusoid of t * scale."""

import torch

from lerobot_tcfmp.nn.embeddings import TimeEmbedding


def test_shape_and_the_time_scale():
    torch.manual_seed(0)
    embedding = TimeEmbedding(dim=16)
    t = torch.tensor([0.0, 0.5, 1.0])
    out = embedding(t)
    assert out.shape == (3, 16) and torch.isfinite(out).all()
    assert not torch.allclose(out[0], out[1]) and not torch.allclose(out[1], out[2])
    unscaled = TimeEmbedding(dim=16, scale=1.0)
    unscaled.load_state_dict(embedding.state_dict())
    torch.testing.assert_close(unscaled(t * 100.0), out)  # the default scale is 100
