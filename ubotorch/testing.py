"""The acquisition contract, as a function users call from their own test suites.

>>> from ubotorch.testing import check_acquisition
>>> check_acquisition(MyAcquisition)             # raises AssertionError naming a broken property

An acquisition is any ``nn.Module`` with ``forward(X: batch x 1 x d) -> batch`` (larger is
better) that reads a model through ``posterior(X: ... x d) -> (mean: m x ..., variance: m x ...)``.
``check_acquisition`` builds it with ``build_acquisition`` from the same context the BO loop
passes (model, best_f, transform, maximize, beta) on a small fixed GP (or the model given) and
checks, for each input dimension d, the properties in ``PROPERTIES``.
"""
from __future__ import annotations

import contextlib
import copy
import math
from typing import Any, Callable, Iterator, List, Mapping, Optional, Sequence, Tuple, Union

import torch
from torch import Tensor, nn

from .acquisition.registry import build_acquisition, get_acquisition
from .acquisition.unscented import Unscented
from .models import GP
from .unscented import UnscentedTransform

__all__ = ["check_acquisition", "make_test_gp", "PROPERTIES"]

#: The contract's properties, in the order they are checked (the names used in the errors).
PROPERTIES: Tuple[str, ...] = (
    "module",  # builds to an nn.Module
    "shape",  # batch x 1 x d -> batch, for every batch shape in ``batch_shapes``
    "finite",  # finite values, at random points and at the training points
    "deterministic",  # same values on a second call and from a second instance
    "batch consistency",  # a batch equals its rows one at a time (and any reshaping of them)
    "gradient",  # the output is differentiable w.r.t. X, with finite gradients
    "gradcheck",  # analytic gradients equal finite differences (float64)
    "hyperparameter samples",  # m samples: invariant to their order; mean (etc.) of single-sample values
    "unscented",  # Unscented(acq, rule) equals the rule's weighted sum computed by hand
    "float32",  # runs in float32 (model and X), returns float32, close to float64
)

_REDUCTIONS = ("mean", "logmeanexp", None)


def make_test_gp(dim: int, num_samples: int = 3, dtype: torch.dtype = torch.float64, seed: int = 0) -> GP:
    """A small fixed GP on [0, 1]^d: n = 6 + 3d seeded points, y = sum_j sin(6 x_j) + x_0.

    Lengthscale sample i, dimension j: (0.2 + 0.15 i)(1 + 0.2 j); nugget 1e-4.

    Args:
        dim: input dimension d >= 1.
        num_samples: number m of hyperparameter (lengthscale) samples.
        dtype: floating dtype of the model.
        seed: seed of the training inputs.

    Returns:
        A ``ubotorch.models.GP`` with m lengthscale samples.
    """
    g = torch.Generator().manual_seed(int(seed))
    X = torch.rand(6 + 3 * dim, dim, generator=g, dtype=torch.float64)
    Y = torch.sin(6.0 * X).sum(-1) + X[:, 0]
    gp = GP(X.to(dtype), Y.to(dtype), noise=1e-4)
    i = torch.arange(num_samples, dtype=torch.float64).unsqueeze(-1)
    j = torch.arange(dim, dtype=torch.float64)
    gp.kernel.lengthscale = ((0.2 + 0.15 * i) * (1.0 + 0.2 * j)).to(dtype)
    return gp


def _label(acquisition: Any) -> str:
    if isinstance(acquisition, str):
        return f"acquisition {acquisition!r}"
    return f"acquisition {getattr(acquisition, '__qualname__', repr(acquisition))}"


@contextlib.contextmanager
def _checking(prop: str, label: str, where: str) -> Iterator[None]:
    """Re-raise any failure inside as an AssertionError naming the property."""
    try:
        yield
    except Exception as error:  # AssertionError included: one message format for all failures
        raise AssertionError(
            f"{label} fails the contract property {prop!r} ({where}): {type(error).__name__}: {error}"
        ) from error


def _close(actual: Tensor, expected: Tensor, rtol: float, what: str) -> None:
    """assert |a - e| <= rtol (|e| + max |e|) elementwise (the scale term covers tiny values)."""
    scale = float(expected.detach().abs().max()) if expected.numel() else 0.0
    error = (actual.detach() - expected.detach()).abs()
    bound = rtol * (expected.detach().abs() + scale + 1e-30)
    if not bool((error <= bound).all()):
        worst = int((error - bound).argmax())
        raise AssertionError(
            f"{what}: got {actual.detach().flatten().tolist()}, expected {expected.detach().flatten().tolist()} "
            f"(entry {worst} differs by {float(error.flatten()[worst]):.3g})"
        )


def _model_dim(model: Any) -> Optional[int]:
    dim = getattr(model, "dim", None)
    if isinstance(dim, int):
        return dim
    train_X = getattr(model, "train_X", None)
    return int(train_X.shape[-1]) if isinstance(train_X, Tensor) else None


def _with_lengthscale(gp: GP, lengthscale: Tensor) -> GP:
    twin = copy.deepcopy(gp)
    twin.kernel.lengthscale = lengthscale
    return twin


def check_acquisition(
    acquisition: Union[str, Callable[..., nn.Module]],
    model: Optional[nn.Module] = None,
    *,
    dims: Sequence[int] = (1, 2, 3),
    context: Optional[Mapping[str, Any]] = None,
    hyperparameter_reduction: Optional[str] = "mean",
    batch_shapes: Sequence[Tuple[int, ...]] = ((1,), (5,), (2, 3)),
    dtypes: Sequence[torch.dtype] = (torch.float64, torch.float32),
    seed: int = 0,
) -> List[str]:
    """Check the acquisition contract; raise ``AssertionError`` naming the first broken property.

    For each d in ``dims`` the acquisition is built as the loop builds it,
    ``build_acquisition(acquisition, model=gp, best_f=max(y), transform=UT(d, 0.05, unit box),
    maximize=True, beta=2.0, **context)``, and evaluated at seeded points X in [0.1, 0.9]^d.

    Args:
        acquisition: a registry name, a class or a factory (called with the context keys it declares).
        model: the model to check on; default ``make_test_gp(d, num_samples=3)`` per d. With a model
            given, d is its dimension (``model.dim`` or ``model.train_X``) and ``dims`` is ignored;
            the "hyperparameter samples" property needs a ``ubotorch.models.GP`` with m >= 2.
        dims: input dimensions to check (default model only).
        context: extra or overriding build arguments (e.g. ``{"beta": 0.5}``).
        hyperparameter_reduction: how the acquisition combines its m per-sample values:
            "mean" (value = 1/m sum_i value_i, the built-ins' eq. (2)), "logmeanexp" (log-space
            acquisitions such as LogEI) or None (then only invariance to the samples' order and
            to duplicating a sample is checked).
        batch_shapes: batch shapes B checked for ``X: B x 1 x d -> B``; drop multi-dimensional ones
            if the acquisition supports one batch dimension only.
        dtypes: dtypes to run in; float64 runs the gradcheck, float32 is compared with float64.
        seed: seed of the query points.

    Returns:
        The names of the properties that were checked (a subset of ``PROPERTIES``).

    Raises:
        AssertionError: "<acquisition> fails the contract property '<name>' (d = .., dtype): ...".
    """
    if hyperparameter_reduction not in _REDUCTIONS:
        raise ValueError(f"hyperparameter_reduction must be one of {_REDUCTIONS}, got {hyperparameter_reduction!r}")
    if isinstance(acquisition, str):
        get_acquisition(acquisition)  # KeyError listing the registered names
    elif not callable(acquisition):
        raise TypeError(f"acquisition must be a registry name, a class or a factory, got {acquisition!r}")
    label = _label(acquisition)
    if model is not None:
        dim = _model_dim(model)
        if dim is None:
            if len(dims) != 1:
                raise ValueError("model has no dim or train_X; pass dims=(d,) with its input dimension")
            dim = int(dims[0])
        dims = (dim,)
    checked: List[str] = []
    for d in dims:
        for prop in _check_dim(acquisition, label, model, int(d), dict(context or {}),
                               hyperparameter_reduction, batch_shapes, dtypes, seed):
            if prop not in checked:
                checked.append(prop)
    return [p for p in PROPERTIES if p in checked]


def _check_dim(acquisition, label, model, d, extra, reduction, batch_shapes, dtypes, seed) -> List[str]:
    """All properties for one input dimension d; returns the names checked."""
    given = model
    base = given if given is not None else make_test_gp(d)
    unit_box = torch.stack([torch.zeros(d), torch.ones(d)]).double()
    rule = UnscentedTransform(d, std=0.05, bounds=unit_box)
    train_Y = getattr(base, "train_Y", None)
    best_f = float(train_Y.max()) if isinstance(train_Y, Tensor) else 0.0

    def convert(m: Any, dtype: torch.dtype) -> Any:
        return copy.deepcopy(m).to(dtype) if isinstance(m, nn.Module) else m

    def build(m: Any, dtype: torch.dtype = torch.float64) -> nn.Module:
        context = dict(model=m, best_f=best_f, transform=copy.deepcopy(rule).to(dtype), maximize=True, beta=2.0)
        context.update(extra)
        return build_acquisition(acquisition, **context)

    g = torch.Generator().manual_seed(seed)
    X = 0.1 + 0.8 * torch.rand(8, 1, d, generator=g, dtype=torch.float64)
    checked: List[str] = []
    where = f"d = {d}, float64"
    model64 = convert(base, torch.float64)

    with _checking("module", label, where):
        acq = build(model64)
        assert isinstance(acq, nn.Module), f"built a {type(acq).__name__}, not an nn.Module"
    checked.append("module")

    with _checking("shape", label, where):
        for shape in batch_shapes:
            shape = tuple(int(s) for s in shape)
            n = math.prod(shape)
            out = acq(X[:n].reshape(*shape, 1, d) if n <= 8 else X[torch.arange(n) % 8].reshape(*shape, 1, d))
            assert isinstance(out, Tensor), f"returned a {type(out).__name__}, not a Tensor"
            assert tuple(out.shape) == shape, f"X of shape {(*shape, 1, d)} gave {tuple(out.shape)}, expected {shape}"
    checked.append("shape")

    with _checking("finite", label, where):
        with torch.no_grad():
            values = acq(X)
            assert values.dtype == torch.float64, f"float64 inputs and model gave {values.dtype}"
            assert torch.isfinite(values).all(), f"non-finite values {values.tolist()} at random points"
            train_X = getattr(base, "train_X", None)
            if isinstance(train_X, Tensor):
                at_data = acq(train_X.to(torch.float64).unsqueeze(-2))
                assert torch.isfinite(at_data).all(), f"non-finite values {at_data.tolist()} at the training points"
    checked.append("finite")

    with _checking("deterministic", label, where):
        with torch.no_grad():
            again, fresh = acq(X), build(model64)(X)
        assert torch.equal(again, values), "a second call on the same X gave other values"
        assert torch.equal(fresh, values), "a second instance on the same model gave other values"
    checked.append("deterministic")

    with _checking("batch consistency", label, where):
        with torch.no_grad():
            alone = torch.cat([acq(X[i : i + 1]).reshape(1) for i in range(X.shape[0])])
            _close(values, alone, 1e-7, "a batch differs from its rows evaluated one at a time")
            for shape in batch_shapes:
                if len(shape) > 1 and math.prod(shape) <= 8:
                    n = math.prod(shape)
                    reshaped = acq(X[:n].reshape(*shape, 1, d))
                    _close(reshaped, values[:n].reshape(shape), 1e-7, f"batch shape {tuple(shape)} reorders the rows")
    checked.append("batch consistency")

    with _checking("gradient", label, where):
        Xg = X.clone().requires_grad_(True)
        out = acq(Xg)
        assert out.requires_grad, "the output does not depend on X through autograd (detached, no_grad or NumPy?)"
        (grad,) = torch.autograd.grad(out.sum(), Xg, allow_unused=True)
        assert grad is not None, "the output's graph does not reach X"
        assert torch.isfinite(grad).all(), f"non-finite gradients {grad.flatten().tolist()}"
    checked.append("gradient")

    if torch.float64 in dtypes:
        with _checking("gradcheck", label, where):
            X3 = X[:3].clone().requires_grad_(True)
            torch.autograd.gradcheck(acq, (X3,), eps=1e-6, atol=1e-6, rtol=1e-4)
        checked.append("gradcheck")


    if isinstance(model64, GP) and model64.num_samples >= 2:
        with _checking("hyperparameter samples", label, where):
            lengthscale = model64.kernel.lengthscale.detach()
            m = lengthscale.shape[0]
            with torch.no_grad():
                single = torch.stack([build(_with_lengthscale(model64, lengthscale[i : i + 1]))(X) for i in range(m)])
                flipped = build(_with_lengthscale(model64, lengthscale.flip(0)))(X)
                repeated = build(_with_lengthscale(model64, lengthscale[:1].expand(m, -1)))(X)
            _close(flipped, values, 1e-9, "reordering the m hyperparameter samples changed the values")
            _close(repeated, single[0], 1e-9, "m copies of one sample differ from that sample alone")
            if reduction == "mean":
                _close(values, single.mean(0), 1e-9, f"values are not the mean of the {m} single-sample values")
            elif reduction == "logmeanexp":
                expected = torch.logsumexp(single, 0) - math.log(m)
                _close(values, expected, 1e-9, f"values are not the log-mean-exp of the {m} single-sample values")
        checked.append("hyperparameter samples")

    with _checking("unscented", label, where):
        wrapped = Unscented(acq, rule)
        with torch.no_grad():
            got = wrapped(X[:3])
            points = rule.sigma_points(X[:3].squeeze(-2))  # 3 x P x d
            by_hand = torch.stack([
                sum(w * acq(p.view(1, 1, d)).reshape(()) for w, p in zip(rule.weights, points[b]))
                for b in range(points.shape[0])
            ])
        _close(got, by_hand, 1e-7, "Unscented(acq, rule) differs from sum_i w_i acq(x_i) computed point by point")
    checked.append("unscented")

    if torch.float32 in dtypes:
        where32 = f"d = {d}, float32"
        with _checking("float32", label, where32):
            with torch.no_grad():
                out32 = build(convert(base, torch.float32), torch.float32)(X.float())
            assert out32.dtype == torch.float32, f"float32 inputs and model gave {out32.dtype}"
            assert torch.isfinite(out32).all(), f"non-finite float32 values {out32.tolist()}"
            _close(out32.double(), values, 1e-2, "float32 values far from the float64 ones")
        checked.append("float32")
    return checked
