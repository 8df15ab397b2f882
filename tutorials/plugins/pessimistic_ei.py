"""A ubotorch plug-in: a risk-averse expected improvement, and its unscented version.

Load it with ``ubotorch grasp --plugin tutorials/plugins/pessimistic_ei.py --acquisition upei``
or ``ubotorch.acquisition.load_plugin("tutorials/plugins/pessimistic_ei.py")``: importing it
registers "pei" and "upei". The code is the one written in tutorials/03_custom_acquisition.ipynb.
"""
import math

import torch
from torch import nn

from ubotorch.acquisition import Unscented, register_acquisition

__all__ = ["PessimisticEI", "UnscentedPessimisticEI"]


@register_acquisition("pei")
class PessimisticEI(nn.Module):
    """PEI(x) = 1/m sum_i E[(f(x) - margin sigma_i(x) - best_f)^+] = 1/m sum_i sigma_i h(z_i - margin).

    The expected improvement of the lower confidence bound mu - margin sigma: only improvements
    that survive a safety margin of ``margin`` posterior stds count (margin = 0 is EI).
    """

    def __init__(self, model, best_f, margin: float = 1.0):
        super().__init__()
        self.model, self.margin = model, float(margin)
        self.register_buffer("best_f", torch.as_tensor(best_f, dtype=torch.float64))

    def forward(self, X):  # X: b x 1 x d -> b
        mean, variance = self.model.posterior(X.squeeze(-2))  # m x b each (m hyperparameter samples)
        std = variance.clamp_min(1e-18).sqrt()
        z = (mean - self.best_f.to(mean)) / std - self.margin
        cdf, pdf = 0.5 * torch.erfc(-z / math.sqrt(2)), torch.exp(-0.5 * z * z) / math.sqrt(2 * math.pi)
        return (std * (z * cdf + pdf)).mean(0)  # the mean over the m samples, as the built-ins do


@register_acquisition("upei")
class UnscentedPessimisticEI(Unscented):
    """UPEI(x) = sum_j w_j PEI(x_j) over the unscented transform's sigma points x_j."""

    def __init__(self, model, best_f, transform, margin: float = 1.0):
        super().__init__(PessimisticEI(model, best_f, margin), transform)
