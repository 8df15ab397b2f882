"""The input covariance of a run in its log: written with the config line, restored by ``resume``.

A fixed matrix is written as nested lists and read back exactly (float64 round-trips through
JSON); a callable (per-point noise, e.g. a physical pose-noise model) is written by its import
name, and a resumed run must be given the same callable again.
"""
from __future__ import annotations

from typing import Any

import torch
from torch import Tensor

__all__ = ["logged_covariance", "restored_covariance"]


def logged_covariance(covariance) -> Any:
    """The config line's form of ``input_covariance``: None, the matrix (d x d nested lists), or
    ``{"callable": "module.name"}``."""
    if covariance is None:
        return None
    if isinstance(covariance, Tensor):
        return covariance.double().tolist()
    name = getattr(covariance, "__qualname__", type(covariance).__qualname__)
    return {"callable": f"{getattr(covariance, '__module__', type(covariance).__module__)}.{name}"}


def restored_covariance(logged, passed, log_path: str):
    """The covariance a resumed run uses: the logged matrix, or the callable passed again.

    Args:
        logged: the config line's entry (:func:`logged_covariance`).
        passed: what ``resume`` was given (None, a matrix or a callable).
        log_path: the log, for the messages.

    Raises:
        ValueError: ``passed`` differs from the logged covariance, or a logged callable is missing.
    """
    where = f"(log {log_path!r})"
    if logged is None:
        if passed is not None:
            raise ValueError(f"input_covariance: the run had none, got one {where}")
        return None
    if isinstance(logged, dict):
        if passed is None or isinstance(passed, Tensor):
            raise ValueError(f"input_covariance: the run used the callable {logged['callable']}; pass it again {where}")
        if logged_covariance(passed) != logged:
            raise ValueError(f"input_covariance: the run used {logged['callable']}, got "
                             f"{logged_covariance(passed)['callable']} {where}")
        return passed
    matrix = torch.tensor(logged, dtype=torch.float64)
    if passed is not None and not (isinstance(passed, Tensor) and passed.shape == matrix.shape
                                   and torch.equal(passed.double(), matrix)):
        raise ValueError(f"input_covariance differs from the run's {matrix.tolist()} {where}; "
                         "leave it out to use the logged one")
    return matrix
