"""BoTorch's GPs with a lazy test covariance, so qNEI's cached root pays only for the candidate's rows.

With ``cache_root`` (its default), qNEI over a GP with ``InputPerturbation`` needs, per
candidate, the posterior mean at the N = (n + q) n_w perturbed points and the last q n_w rows
of their covariance. Three things evaluate all N x N instead (gpytorch 1.15.2, BoTorch 0.18.1):
``ExactGP._get_test_prior_mean_and_covariances`` evaluates K(test, test) whole (the slowdown of
cornellius-gp/gpytorch#2736), ``exact_prediction`` densifies both blocks when N is at most
``max_eager_kernel_size`` (512), and ``Standardize`` rescales the covariance as D K D with
diagonal operators, whose slices still multiply out the whole K. Here K(test, test) stays lazy,
``lazy_kernels()`` turns the eager threshold off, and ``ScalarStandardize`` rescales one output by
its variance, s^2 K, which slices lazily. The posterior is the same, to rounding; at n = 40,
d = 4, n_w = 32 and 8 sampled models one qNEI value took 0.05-0.1 s instead of 1.7-2.2 s
(``benchmarks/lazy_qnei.py``).
"""
from __future__ import annotations

import contextlib
from typing import Iterable, Iterator, Optional

import gpytorch
import torch
from botorch.models import SingleTaskGP
from botorch.models.fully_bayesian import FullyBayesianSingleTaskGP
from botorch.models.transforms.outcome import Standardize
from botorch.posteriors import GPyTorchPosterior, Posterior
from botorch.posteriors.fully_bayesian import GaussianMixturePosterior
from gpytorch.models import ExactGP
from torch import Tensor

__all__ = ["LazyFullyBayesianSingleTaskGP", "LazySingleTaskGP", "LazyTestCovariance", "ScalarStandardize",
           "lazy_kernels"]


class LazyTestCovariance:
    """Mixin for a single-output ``ExactGP``: the test prior's covariance is left lazy.

    Only K(test, train) is evaluated (prediction needs it whole); K(test, test) is evaluated
    where it is used, on the rows and columns asked for.
    """

    def _get_test_prior_mean_and_covariances(self, train_inputs: Iterable[Tensor], test_inputs: Iterable[Tensor],
                                             **kwargs):
        """The prior over [train || test]: (test mean, lazy K(test, test), K(test, train), batch, test shape, class)."""
        joint_inputs = []
        for train, test in zip(train_inputs, test_inputs, strict=True):
            batch = torch.broadcast_shapes(train.shape[:-2], test.shape[:-2])
            joint_inputs.append(torch.cat([train.expand(*batch, *train.shape[-2:]),
                                           test.expand(*batch, *test.shape[-2:])], dim=-2))
        joint = super(ExactGP, self).__call__(*joint_inputs, **kwargs)  # the prior: gpytorch.Module.__call__
        n = self.prediction_strategy.num_train
        covariance = joint.lazy_covariance_matrix
        test_shape = torch.Size([joint.event_shape[0] - n])
        return (joint.loc[..., n:], covariance[..., n:, n:], covariance[..., n:, :n].evaluate_kernel(),
                joint.batch_shape, test_shape, joint.__class__)


class LazySingleTaskGP(LazyTestCovariance, SingleTaskGP):
    """BoTorch's ``SingleTaskGP`` with the lazy test covariance (same arguments, same posterior)."""


class LazyFullyBayesianSingleTaskGP(LazyTestCovariance, FullyBayesianSingleTaskGP):
    """BoTorch's ``FullyBayesianSingleTaskGP`` with the lazy test covariance (same arguments, same posterior)."""


class ScalarStandardize(Standardize):
    """``Standardize`` whose posterior for one output is rescaled as mu + s mean, s^2 K (lazily sliceable).

    Other posteriors (several outputs, multi-task, output selection) go to ``Standardize``.
    """

    def untransform_posterior(self, posterior: Posterior, X: Optional[Tensor] = None) -> Posterior:
        """The posterior in the data's units: mean ``means + stdvs * mean``, covariance ``stdvs^2 * K``."""
        if (type(posterior) not in (GPyTorchPosterior, GaussianMixturePosterior) or posterior._is_mt
                or self._m != 1 or self._outputs is not None or not self._is_trained):
            return super().untransform_posterior(posterior, X)
        distribution = posterior.distribution
        mean = self.means.squeeze(-1) + self.stdvs.squeeze(-1) * distribution.mean  # means: batch x 1 x 1
        covariance = distribution.lazy_covariance_matrix.mul(self._stdvs_sq)
        return type(posterior)(type(distribution)(mean, covariance))


@contextlib.contextmanager
def lazy_kernels() -> Iterator[None]:
    """Within the block gpytorch never densifies a prediction's kernels up front (``max_eager_kernel_size`` 0)."""
    with gpytorch.settings.max_eager_kernel_size(0):
        yield
