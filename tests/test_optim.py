"""The policies' optimiser preset: LeRobot's AdamW hyper-parameters on torch's fused kernel."""

import torch

from lerobot.optim.optimizers import OptimizerConfig

from lerobot_tcfmp.optim import FusedAdamWConfig
from lerobot_tcfmp.sfp.configuration_sfp import SFPConfig

from policy_helpers import tiny_config


def _params(seed: int = 0) -> list[torch.nn.Parameter]:
    g = torch.Generator().manual_seed(seed)
    return [torch.nn.Parameter(torch.randn(5, 3, generator=g)), torch.nn.Parameter(torch.randn(7, generator=g))]


def test_presets_are_fused_adamw_with_the_config_hyperparameters():
    for cfg in (tiny_config(optimizer_lr=3e-4), SFPConfig(optimizer_lr=3e-4)):
        preset = cfg.get_optimizer_preset()
        assert isinstance(preset, FusedAdamWConfig) and preset.lr == 3e-4
        opt = preset.build(_params())
        assert isinstance(opt, torch.optim.AdamW) and opt.defaults["fused"] is True
        assert opt.defaults["betas"] == tuple(cfg.optimizer_betas)
    assert OptimizerConfig.get_choice_class("tcfmp_adamw") is FusedAdamWConfig  # what train_config.json names


def test_fused_steps_match_torch_default_adamw():
    cfg = FusedAdamWConfig(lr=1e-2, betas=(0.95, 0.999), weight_decay=1e-3)
    fused, plain = _params(), _params()
    opt_f = cfg.build(fused)
    opt_p = torch.optim.AdamW(plain, lr=1e-2, betas=(0.95, 0.999), weight_decay=1e-3)
    for step in range(5):
        for ps in (fused, plain):
            for i, p in enumerate(ps):
                p.grad = torch.full_like(p, 0.1 * (step + 1) * (i + 1)) + p.detach() ** 2
        opt_f.step()
        opt_p.step()
    for a, b in zip(fused, plain, strict=True):
        torch.testing.assert_close(a, b, rtol=1e-6, atol=1e-7)


def test_falls_back_when_the_fused_kernel_is_refused(monkeypatch):
    real_adamw = torch.optim.AdamW

    def adamw_without_fused_kernel(params, fused=None, **kwargs):
        if fused:
            raise RuntimeError("`fused=True` requires all the params to be floating point Tensors of supported devices")
        return real_adamw(params, **kwargs)

    monkeypatch.setattr(torch.optim, "AdamW", adamw_without_fused_kernel)
    opt = FusedAdamWConfig(fused=True).build(iter(_params()))  # a generator: build must read it once only
    assert len(opt.param_groups[0]["params"]) == 2 and not opt.defaults["fused"]
