"""A FiLM-conditioned residual MLP: the velocity network of a single action (Streaming Flow Policy)."""

from torch import Tensor, nn


class FiLMBlock(nn.Module):
    """Linear -> LayerNorm -> FiLM (scale, bias from the conditioning vector) -> Mish, residual if widths match."""

    def __init__(self, dim_in: int, dim_out: int, cond_dim: int):
        super().__init__()
        self.linear = nn.Linear(dim_in, dim_out)
        self.norm = nn.LayerNorm(dim_out)
        self.film = nn.Linear(cond_dim, 2 * dim_out)
        self.act = nn.Mish()
        self.residual = dim_in == dim_out

    def forward(self, x: Tensor, cond: Tensor) -> Tensor:
        scale, bias = self.film(cond).chunk(2, dim=-1)
        h = self.act(self.norm(self.linear(x)) * (1 + scale) + bias)
        return x + h if self.residual else h


class FiLMMLP(nn.Module):
    """(B, in_dim) input and (B, cond_dim) conditioning -> (B, out_dim); the output layer starts at zero."""

    def __init__(self, in_dim: int, cond_dim: int, out_dim: int, hidden_dims: tuple[int, ...] = (256, 256, 256)):
        super().__init__()
        if not hidden_dims:
            raise ValueError("FiLMMLP needs at least one hidden width.")
        widths = [in_dim, *hidden_dims]
        self.blocks = nn.ModuleList(FiLMBlock(a, b, cond_dim) for a, b in zip(widths[:-1], widths[1:], strict=True))
        self.out = nn.Linear(hidden_dims[-1], out_dim)
        nn.init.zeros_(self.out.weight)
        nn.init.zeros_(self.out.bias)

    def forward(self, x: Tensor, cond: Tensor) -> Tensor:
        for block in self.blocks:
            x = block(x, cond)
        return self.out(x)
