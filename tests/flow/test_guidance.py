"""Classifier-free guidance: the combination rule, and batched CFG equal to two passes (or skipped)."""

import torch

from lerobot_tcfmp.flow import guidance


def test_cfg_combination_algebra():
    v_u, v_c = torch.randn(3, 8, 2), torch.randn(3, 8, 2)
    for w in (0.0, 1.0, 3.0, -0.5):
        # the paper's form: (1 - w) u(null) + w u(y)
        assert torch.allclose(guidance.combine(v_u, v_c, w), (1 - w) * v_u + w * v_c, atol=1e-6)
    assert torch.allclose(guidance.combine(v_u, v_c, 1.0), v_c, atol=1e-6)
    assert torch.equal(guidance.combine(v_u, v_c, 0.0), v_u)


class _CountingNet(torch.nn.Module):
    """A deterministic nonlinear toy network with a call counter."""

    def __init__(self):
        super().__init__()
        torch.manual_seed(0)
        self.lin = torch.nn.Linear(2 + 1 + 5, 2)
        self.calls = 0
        self.batch_sizes = []

    def forward(self, x, t, cond):
        self.calls += 1
        self.batch_sizes.append(x.shape[0])
        b, T, _ = x.shape
        feats = torch.cat([x, t[:, None, None].expand(b, T, 1), cond[:, None].expand(b, T, 5)], -1)
        return torch.tanh(self.lin(feats))


def test_batched_cfg_equals_two_passes():
    net = _CountingNet()
    cond, null = torch.randn(3, 5), torch.randn(3, 5)
    x, t = torch.randn(3, 16, 2), torch.tensor(0.3)
    batched = guidance.guided_velocity(net, cond, null, 3.0, batched=True)
    two_pass = guidance.guided_velocity(net, cond, null, 3.0, batched=False)
    v_b = batched(x, t)
    assert net.calls == 1 and net.batch_sizes == [6]  # one pass of batch 2B
    v_2 = two_pass(x, t)
    assert net.calls == 3
    assert torch.allclose(v_b, v_2, atol=1e-6)
    manual = (1 - 3.0) * net(x, t.expand(3), null) + 3.0 * net(x, t.expand(3), cond)
    assert torch.allclose(v_b, manual, atol=1e-6)


def test_guidance_skipped_without_null_or_with_unit_scale():
    net = _CountingNet()
    cond = torch.randn(2, 5)
    x, t = torch.randn(2, 16, 2), torch.tensor(0.5)
    v = guidance.guided_velocity(net, cond, None, 3.0)(x, t)
    assert net.calls == 1 and net.batch_sizes == [2]
    v1 = guidance.guided_velocity(net, cond, torch.randn(2, 5), 1.0)(x, t)
    assert net.calls == 2 and net.batch_sizes[-1] == 2
    assert torch.equal(v, v1)
