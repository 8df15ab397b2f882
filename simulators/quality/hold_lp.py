"""The hold margin's block linear programme and its two HiGHS front ends.

``simulators.quality.hold_margin`` states the programme; here it becomes HiGHS's column-wise sparse
matrix and is solved by HiGHS itself, through ``highspy`` when it is installed (one solver
reused, ranged rows, no presolve: the programmes are small) or through SciPy's
``linprog(method="highs")``, which ships the same solver, otherwise.
"""

from __future__ import annotations

from typing import Optional, Tuple

import numpy as np
from scipy import sparse
from scipy.optimize import linprog

__all__ = ["block_matrix", "run_highs", "run_linprog", "solve"]

Solution = Tuple[bool, str, Optional[np.ndarray], Optional[np.ndarray]]


def block_matrix(grasp_matrix: np.ndarray, limited: np.ndarray, loads: np.ndarray):
    """Column-wise sparse ``A`` of the block programme: columns α, then λ_k per load; per load
    ``6 + R`` rows, its 6 equalities ``G λ_k + α w_k = 0`` then its R torque rows ``T λ_k``.

    Returns:
        ``(start, index, value, rows, columns)`` in HiGHS's column-wise format.
    """
    num_loads, height = len(loads), 6 + len(limited)
    dense = np.vstack([grasp_matrix, limited]).T  # columns as rows: C order walks column-wise
    nonzero = dense != 0.0
    block_rows, block_data = np.nonzero(nonzero)[1], dense[nonzero]
    block_counts = nonzero.sum(axis=1)
    alpha_rows = (height * np.arange(num_loads)[:, None] + np.arange(6)[None, :]).ravel()
    alpha_values = loads.ravel()
    alpha_rows, alpha_values = alpha_rows[alpha_values != 0.0], alpha_values[alpha_values != 0.0]
    index = np.concatenate([alpha_rows] + [block_rows + height * k for k in range(num_loads)])
    value = np.concatenate([alpha_values] + [block_data] * num_loads)
    counts = np.tile(block_counts, num_loads)
    start = np.concatenate([[0], len(alpha_rows) + np.concatenate([[0], np.cumsum(counts)])])
    return start, index, value, num_loads * height, 1 + num_loads * grasp_matrix.shape[1]


_HIGHS: list = []


def run_highs(start, index, value, num_rows, num_cols, row_bound, cap) -> Solution:
    """``(ok, message, x, row duals)`` from HiGHS's own Python interface, one solver reused."""
    import highspy

    if not _HIGHS:
        _HIGHS.append(highspy.Highs())
        _HIGHS[0].setOptionValue("output_flag", False)
        _HIGHS[0].setOptionValue("presolve", "off")
    solver = _HIGHS[0]
    lp = highspy.HighsLp()
    lp.num_col_, lp.num_row_ = num_cols, num_rows
    cost = np.zeros(num_cols)
    cost[0] = -1.0
    upper = np.full(num_cols, highspy.kHighsInf)
    upper[0] = cap
    lp.col_cost_, lp.col_lower_, lp.col_upper_ = cost, np.zeros(num_cols), upper
    lp.row_lower_, lp.row_upper_ = -row_bound, row_bound
    lp.a_matrix_.format_ = highspy.MatrixFormat.kColwise
    lp.a_matrix_.start_, lp.a_matrix_.index_, lp.a_matrix_.value_ = start, index, value
    solver.clearModel()
    solver.passModel(lp)
    solver.run()
    status = solver.getModelStatus()
    if status != highspy.HighsModelStatus.kOptimal:
        return False, solver.modelStatusToString(status), None, None
    solution = solver.getSolution()
    return True, "optimal", np.asarray(solution.col_value), np.asarray(solution.row_dual)


def run_linprog(start, index, value, num_rows, num_cols, row_bound, cap) -> Solution:
    """The same programme through SciPy's ``linprog(method="highs")`` (ranged rows split in two)."""
    matrix = sparse.csc_matrix((value, index, start), shape=(num_rows, num_cols)).tocsr()
    equal = row_bound == 0.0
    cost = np.zeros(num_cols)
    cost[0] = -1.0
    ranged = matrix[~equal]
    bounds = [(0.0, cap)] + [(0.0, None)] * (num_cols - 1)
    result = linprog(cost, A_ub=sparse.vstack([ranged, -ranged]) if ranged.shape[0] else None,
                     b_ub=np.concatenate([row_bound[~equal]] * 2) if ranged.shape[0] else None,
                     A_eq=matrix[equal], b_eq=np.zeros(int(equal.sum())), bounds=bounds, method="highs")
    if result.status != 0:
        return False, str(result.message), None, None
    duals = np.zeros(num_rows)
    duals[equal] = result.eqlin.marginals
    if ranged.shape[0]:
        upper, lower = np.split(result.ineqlin.marginals, 2)
        duals[~equal] = upper - lower
    return True, "optimal", result.x, duals


def solve(start, index, value, num_rows, num_cols, row_bound, cap) -> Solution:
    """``maximise x_0`` over ``0 <= x``, ``x_0 <= cap``, ``−b <= A x <= b`` (``b = row_bound``;
    0 on equality rows): ``(ok, message, x, row duals)``, by :func:`run_highs` or, without
    ``highspy``, :func:`run_linprog`."""
    try:
        return run_highs(start, index, value, num_rows, num_cols, row_bound, cap)
    except ImportError:  # highspy is optional: SciPy ships the same solver
        return run_linprog(start, index, value, num_rows, num_cols, row_bound, cap)
