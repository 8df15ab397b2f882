"""A facet's grasp landscape on a grid and its robust optimum under the input noise.

One code path for the main job's quality map, the robust-optimum benchmark and the committed
quality maps: the true quality on the (dx, dy) grid of cell centres (``simulators.quality.maps.
quality_grid``), failures scored as the grasp protocol says, and its exact expectation under the
noise: ``ubotorch.evaluation.expected_under_noise`` for the isotropic sigma_x, :func:`expected_under_covariance`
for a correlated Gaussian (a ``--noise`` job's parameter covariance).
"""
from __future__ import annotations

import dataclasses
from typing import Callable, List, Optional, Sequence

import numpy as np

from ubotorch.evaluation import FailureTolerant, expected_under_noise

from ubotorch.experiments.studies.protocols import GRASP_LOOP

__all__ = ["Landscape", "expected_under_covariance", "grasp_landscape"]


@dataclasses.dataclass
class Landscape:
    """Quality over a facet's (dx, dy) grid and its expectation under the input noise.

    Attributes:
        values: n x n true quality (rows dy, columns dx, cell centres (j + 0.5) / n).
        expected: n x n E q(x + eps) under the noise.
        std: the input noise sigma_x (normalised units); with ``covariance``, the root of its mean variance.
        failures: grid cells whose simulation failed (scored with the protocol's value).
        covariance: 2 x 2 covariance of the noise on (dx, dy), None for the isotropic sigma_x.
        noise: what the expectation was taken under, in words (``result.json`` records it).
    """

    values: np.ndarray
    expected: np.ndarray
    std: float
    failures: int = 0
    covariance: Optional[np.ndarray] = None
    noise: str = "isotropic sigma_x"

    @property
    def resolution(self) -> int:
        """Cells per side."""
        return self.values.shape[0]

    @property
    def robust_optimum(self) -> List[float]:
        """The cell centre (dx, dy) with the highest expected quality."""
        row, column = np.unravel_index(np.argmax(self.expected), self.expected.shape)
        n = self.resolution
        return [float((column + 0.5) / n), float((row + 0.5) / n)]

    @property
    def robust_optimum_value(self) -> float:
        """The highest expected quality on the grid."""
        return float(self.expected.max())


def expected_under_covariance(values: np.ndarray, covariance: Sequence[Sequence[float]]) -> np.ndarray:
    """E q(x + eps) on the grid of ``values`` for eps ~ N(0, covariance), the protocol's reset rule.

    As ``ubotorch.evaluation.expected_under_noise`` (q constant on each cell, a coordinate
    leaving [0, 1] reset to the query's) but with correlated (dx, dy) noise, so the kernel is
    not a product: per cell centre, the probability of each of the (n + 2)^2 rectangles that the
    cell edges and the two outside intervals of each axis make, from the bivariate normal CDF at
    the offsets edge - centre (one lattice shared by all centres), outside mass moved back to
    the query's own row or column.

    Args:
        values: rows (dy) x columns (dx) grid of the function at the cell centres.
        covariance: 2 x 2 covariance of (dx, dy), positive definite.

    Returns:
        The grid of expectations, same shape.

    Raises:
        ValueError: ``values`` not a 2-d grid or ``covariance`` not a 2 x 2 positive definite matrix.
    """
    from scipy.stats import multivariate_normal, norm

    values = np.asarray(values, dtype=float)
    covariance = np.asarray(covariance, dtype=float)
    if values.ndim != 2:
        raise ValueError(f"values must be a 2-d grid, got shape {values.shape}")
    if covariance.shape != (2, 2) or not np.allclose(covariance, covariance.T) or np.linalg.eigvalsh(covariance)[0] <= 0:
        raise ValueError(f"covariance must be a 2 x 2 positive definite matrix, got {covariance.tolist()}")
    rows, columns = values.shape

    def offsets(n: int) -> np.ndarray:
        # edge k - centre a = (k - a - 0.5) / n for k - a in -n + 1 .. n, between the two infinities
        return np.concatenate([[-np.inf], (np.arange(-n + 1, n + 1) - 0.5) / n, [np.inf]])

    ox, oy = offsets(columns), offsets(rows)
    cdf = np.zeros((ox.size, oy.size))  # F(ox[i], oy[j]) of eps = (dx, dy)
    inner_x, inner_y = np.meshgrid(ox[1:-1], oy[1:-1], indexing="ij")
    joint = multivariate_normal(mean=np.zeros(2), cov=covariance, abseps=1e-12, releps=1e-12)
    cdf[1:-1, 1:-1] = joint.cdf(np.stack([inner_x.ravel(), inner_y.ravel()], axis=1)).reshape(inner_x.shape)
    cdf[-1, 1:-1] = norm.cdf(oy[1:-1] / np.sqrt(covariance[1, 1]))
    cdf[1:-1, -1] = norm.cdf(ox[1:-1] / np.sqrt(covariance[0, 0]))
    cdf[-1, -1] = 1.0
    expected = np.empty_like(values)
    for column in range(columns):
        ix = np.concatenate([[0], np.arange(columns + 1) - column + columns, [2 * columns + 1]])
        for row in range(rows):
            iy = np.concatenate([[0], np.arange(rows + 1) - row + rows, [2 * rows + 1]])
            mass = np.diff(np.diff(cdf[np.ix_(ix, iy)], axis=0), axis=1)  # (columns + 2) x (rows + 2)
            mass[column + 1, :] += mass[0, :] + mass[-1, :]  # dx left [0, 1]: reset to the query's dx
            mass = mass[1:-1]
            mass[:, row + 1] += mass[:, 0] + mass[:, -1]
            expected[row, column] = float(np.sum(mass[:, 1:-1].T * values))
    return expected


def grasp_landscape(objective: Callable, resolution: int, std: float, dims: int = 2,
                    tick: Optional[Callable[[], None]] = None, covariance=None, noise: Optional[str] = None
                    ) -> Landscape:
    """Evaluate ``objective`` on the grid and its expectation under N(0, std^2 I) or N(0, covariance).

    Args:
        objective: a grasp objective (x in [0, 1]^dims -> quality); failures score the grasp
            protocol's ``on_failure`` value.
        resolution: cells per side.
        std: input noise sigma_x.
        dims: the objective's parameters (the trailing ones stay at 0.5).
        tick: called after every grasp (progress bars).
        covariance: 2 x 2 covariance of the noise on (dx, dy) (a ``--noise`` job's parameter
            covariance); None: the isotropic ``std``.
        noise: the landscape's description of the noise (default: from the arguments).

    Returns:
        The :class:`Landscape`.
    """
    from simulators.quality.maps import quality_grid

    tolerant = FailureTolerant(objective, GRASP_LOOP["on_failure"])

    def counted(x):
        value = tolerant(x)
        if tick is not None:
            tick()
        return value

    values = quality_grid(counted, resolution, dims)
    if covariance is None:
        return Landscape(values, expected_under_noise(values, std), float(std), tolerant.failures,
                         noise=noise or "isotropic sigma_x")
    covariance = np.asarray(covariance, dtype=float)[:2, :2]
    return Landscape(values, expected_under_covariance(values, covariance), float(np.sqrt(np.trace(covariance) / 2)),
                     tolerant.failures, covariance, noise or "Gaussian with the given covariance")
