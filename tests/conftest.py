"""Shared test setup: double precision by default, a non-interactive matplotlib backend and MuJoCo's
display-free EGL, caches in a temporary folder, one thread per parallel worker, and a BoTorch twin
of a ubotorch GP for cross-checks against an independent library."""
import os
import shutil
import tempfile
from pathlib import Path

if os.environ.get("PYTEST_XDIST_WORKER"):
    # Each pytest-xdist worker is one process per core: threads inside it only compete with the
    # other workers (and subprocesses and notebook kernels inherit the setting).
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["MKL_NUM_THREADS"] = "1"

import pytest
import torch

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("MUJOCO_GL", "egl")  # read when mujoco is first imported: pictures without a display
if os.environ.get("PYTEST_XDIST_WORKER"):
    torch.set_num_threads(1)

#: Cache folders the library honours (resolved URDFs, V-HACD decompositions): the tests write them
#: under one temporary folder per test session, never into the user's ~/.cache.
CACHE_VARIABLES = {"UBOTORCH_CACHE": "", "UBOTORCH_VHACD_CACHE": "vhacd"}
_OWNED_CACHE = []


def pytest_configure(config):
    # The controller (or a serial run) makes the folder before any xdist worker starts; the
    # workers inherit the environment, so every worker of a run shares one cache.
    if os.environ.get("PYTEST_XDIST_WORKER"):
        return
    cache = Path(tempfile.mkdtemp(prefix="ubotorch-test-cache-"))
    _OWNED_CACHE.append(cache)
    for variable, below in CACHE_VARIABLES.items():
        os.environ[variable] = str(cache / below)


def pytest_unconfigure(config):
    for cache in _OWNED_CACHE:
        shutil.rmtree(cache, ignore_errors=True)


@pytest.fixture(autouse=True)
def _double_precision():
    previous = torch.get_default_dtype()
    torch.set_default_dtype(torch.float64)
    yield
    torch.set_default_dtype(previous)


@pytest.fixture
def botorch_twin():
    """A BoTorch SingleTaskGP configured to be the same model as a ubotorch GP.

    ubotorch standardises Y (ddof = 1) and uses the prior covariance s (C + σ² I) on that scale
    with a zero mean; the twin is given the same standardised y, a zero mean, a Matérn-5/2 ARD
    kernel scaled by s and Gaussian noise s σ². It predicts on the standardised scale, so the
    fixture returns ``make(gp) -> (twin, y mean, y std)`` to map its outputs back.
    """
    pytest.importorskip("botorch")
    return _botorch_twin


def _botorch_twin(gp):
    """(twin model, y mean, y std) for a ubotorch ``GP`` with a single lengthscale sample."""
    from botorch.models import SingleTaskGP
    from gpytorch.kernels import MaternKernel, ScaleKernel
    from gpytorch.likelihoods import GaussianLikelihood
    from gpytorch.means import ZeroMean

    X, Y = gp.train_X, gp.train_Y
    mean, std = Y.mean(), Y.std()
    s = gp.outputscale
    kernel = ScaleKernel(MaternKernel(nu=2.5, ard_num_dims=X.shape[-1]))
    likelihood = GaussianLikelihood()
    twin = SingleTaskGP(X, ((Y - mean) / std).unsqueeze(-1), likelihood=likelihood, covar_module=kernel,
                        mean_module=ZeroMean(), outcome_transform=None, input_transform=None).to(X)
    kernel.base_kernel.lengthscale = gp.kernel.lengthscale.detach().reshape(1, -1)
    kernel.outputscale = s
    likelihood.noise = s * gp.noise
    twin.eval()
    return twin, mean, std
