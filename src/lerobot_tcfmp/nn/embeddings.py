"""Embedding of the flow time t in [0, 1] for FiLM conditioning."""

from torch import Tensor, nn

from lerobot.policies.diffusion.modeling_diffusion import DiffusionSinusoidalPosEmb


class TimeEmbedding(nn.Module):
    """Sinusoidal embedding of `t * scale` followed by an MLP (Linear-Mish-Linear), as in Diffusion Policy.

    The sinusoid's highest frequency is 1 rad per unit, so t in [0, 1] is scaled (default 100, the
    span of Diffusion Policy's integer timesteps) to give the embedding a useful range of phases.
    """

    def __init__(self, dim: int, scale: float = 100.0):
        super().__init__()
        self.scale = scale
        self.net = nn.Sequential(
            DiffusionSinusoidalPosEmb(dim),
            nn.Linear(dim, dim * 4),
            nn.Mish(),
            nn.Linear(dim * 4, dim),
        )

    def forward(self, t: Tensor) -> Tensor:
        """(B,) times in [0, 1] -> (B, dim)."""
        return self.net(t * self.scale)
