"""What integrating over the input noise costs: UEI against EI, forward and backward.

UEI evaluates EI at the P = 2d + 1 sigma points of every candidate in one batched call, so P is
the floor of its cost relative to EI once the work, not the per-call overhead, dominates.
"""
from __future__ import annotations

from typing import Dict, List, Sequence

import torch

from .timing import median_seconds

__all__ = ["acquisition_costs"]


def _model(d: int, n: int, num_samples: int, seed: int):
    """A GP on n Sobol points of the benchmark objective, with fixed lengthscales (m samples)."""
    from ubotorch import GP, sobol

    from .iteration import objective

    X = sobol(n, d, seed=seed)
    gp = GP(X, objective(X), noise=1e-6)
    gp.kernel.lengthscale = torch.linspace(0.2, 0.4, num_samples, dtype=torch.float64)[:, None].expand(-1, d)
    return gp


def acquisition_costs(
    dims: Sequence[int] = (2, 6),
    candidates: Sequence[int] = (1, 4, 16, 64, 256, 1024),
    n: int = 100,
    num_samples: int = 1,
    repeats: int = 5,
    input_noise_std: float = 0.05,
    seed: int = 0,
    min_seconds: float = 0.02,
) -> List[Dict[str, float]]:
    """Seconds of EI and UEI (forward + backward) for b candidates, and their ratio.

    Args:
        dims: input dimensions d.
        candidates: batch sizes b (candidates per call, ``b x 1 x d``).
        n: training points of the GP.
        num_samples: hyperparameter samples m of the GP.
        repeats: measurements per median.
        input_noise_std: sigma_x of the unscented transform.
        seed: seed of the data and the candidates.
        min_seconds: least duration of one measurement.

    Returns:
        One row per (d, b): d, points (P = 2d + 1), candidates, ei_seconds, uei_seconds, ratio.
    """
    from ubotorch import UnscentedTransform, build_acquisition

    rows = []
    for d in dims:
        gp = _model(int(d), int(n), int(num_samples), seed)
        box = torch.stack([torch.zeros(d), torch.ones(d)]).double()
        transform = UnscentedTransform(int(d), std=input_noise_std, bounds=box)
        best_f = float(gp.train_Y.max())
        acquisitions = {name: build_acquisition(name, model=gp, best_f=best_f, transform=transform, maximize=True)
                        for name in ("ei", "uei")}
        for b in candidates:
            X = torch.rand(int(b), 1, int(d), generator=torch.Generator().manual_seed(seed), dtype=torch.float64)
            seconds = {}
            for name, acquisition in acquisitions.items():
                def forward_backward(acquisition=acquisition):
                    Xg = X.clone().requires_grad_(True)
                    torch.autograd.grad(acquisition(Xg).sum(), Xg)

                seconds[name] = median_seconds(forward_backward, repeats, min_seconds=min_seconds)
            rows.append(dict(d=int(d), points=transform.num_points,
                             candidates=int(b), ei_seconds=seconds["ei"], uei_seconds=seconds["uei"],
                             ratio=seconds["uei"] / seconds["ei"]))
    return rows
