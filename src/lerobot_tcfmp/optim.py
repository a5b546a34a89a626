"""The optimiser preset of the TC-FMP and SFP policies: LeRobot's AdamW with torch's fused kernel.

Same algorithm and hyper-parameters as `lerobot.optim.AdamWConfig`; only the implementation differs.
On the CPU, torch's default AdamW runs a Python loop over the parameter tensors; the fused kernel
(`torch.optim.AdamW(fused=True)`, CPU and CUDA) does one pass. Measured on the project's 2-core CPU,
state-based PushT U-Net (2.07 M parameters, batch 64, gradient clipping with `foreach`): 72.8 -> 66.0 ms
per training step (`python experiments/train_step_speed.py`, benchmarks/results/train_step_speed.json). Where the
parameters' device has no fused kernel the default implementation is used.
"""

from dataclasses import asdict, dataclass

import torch

from lerobot.optim import AdamWConfig
from lerobot.optim.optimizers import OptimizerConfig


@OptimizerConfig.register_subclass("tcfmp_adamw")
@dataclass
class FusedAdamWConfig(AdamWConfig):
    """`AdamWConfig` plus `fused` (default true: torch's single-kernel AdamW where supported)."""

    fused: bool = True

    def build(self, params) -> torch.optim.Optimizer:
        kwargs = asdict(self)
        kwargs.pop("grad_clip_norm")
        fused = kwargs.pop("fused")
        params = list(params)  # may be a generator: it is read twice if the fused kernel is refused
        if fused:
            try:
                return torch.optim.AdamW(params, fused=True, **kwargs)
            except RuntimeError:  # a device (or dtype) without the fused kernel
                pass
        return torch.optim.AdamW(params, **kwargs)
