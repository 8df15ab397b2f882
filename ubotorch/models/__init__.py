"""GP surrogate models: ARD kernels, exact GP regression, MAP fitting and slice sampling."""

from .fit import fit_map
from .gp import GP, LOG_LENGTHSCALE_BOUNDS, psd_cholesky
from .kernels import Matern52Kernel, RBFKernel, StationaryKernel, scaled_sqdist
from .slice_sampling import sample_hyperparameters, slice_sample

__all__ = [
    "GP",
    "LOG_LENGTHSCALE_BOUNDS",
    "Matern52Kernel",
    "RBFKernel",
    "StationaryKernel",
    "fit_map",
    "psd_cholesky",
    "sample_hyperparameters",
    "scaled_sqdist",
    "slice_sample",
]
