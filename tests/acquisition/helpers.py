"""A toy model with a closed-form posterior, for checking acquisitions against formulas."""
import torch
from torch import nn


class ToyModel(nn.Module):
    """m 'hyperparameter samples' with mean_i(x) = a_i sum(sin(3x)), var_i(x) = b_i (1 + sum(x^2)) / 10."""

    def __init__(self, m: int = 3, dim: int = 2):
        super().__init__()
        self.register_buffer("a", torch.linspace(0.5, 1.5, m))
        self.register_buffer("b", torch.linspace(0.2, 1.0, m))
        self.dim = dim
        self.calls = 0

    def posterior(self, X):
        self.calls += 1
        shape = (-1,) + (1,) * (X.dim() - 1)
        base_mean = torch.sin(3 * X).sum(-1)
        base_var = (1 + (X**2).sum(-1)) / 10
        return self.a.view(shape) * base_mean, self.b.view(shape) * base_var
