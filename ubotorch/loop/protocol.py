"""The loop protocol every BO loop of the project implements: ask / tell, run, result, resume.

:class:`Loop` is written once for ``BayesianOptimizer`` (``ubotorch.loop.bayesian_optimizer``) and BoTorch's
risk-averse loop (``ubotorch.experiments.loops.botorch_loop``): the initial design, the
exploration while every value is equal or failed, the failure policy (``on_failure``), the
JSON-lines log of one :class:`~ubotorch.loop.records.EvaluationRecord` per evaluation, ``run`` and the
replay a ``resume`` starts from. A loop adds how it proposes a point once the data say something
(``_propose``), what it does with an evaluation once the data hold it (``_told``: refit, choose the
incumbent, build the record) and its ``result``.
"""
from __future__ import annotations

import math
import time
from typing import Any, Callable, Iterable, List, Optional, Union

import torch
from torch import Tensor

from .config import LoopConfig
from ..design import latin_hypercube, sobol
from .records import EvaluationRecord, JsonLines
from .result import Result
from .seeding import Stream, stream_seed

__all__ = ["Loop"]


class Loop:
    """Ask / tell Bayesian optimisation in the unit cube, with its log, failure policy and exploration.

    A subclass calls :meth:`_start` from its ``__init__`` and implements ``_propose``, ``_told``
    and ``result``.

    Attributes:
        config: the run's ``LoopConfig``.
        bounds: 2 x d box of the search space (user units); ``dim`` its d.
        history: one ``EvaluationRecord`` per evaluation told, failures included.
        log_path: the JSON-lines log (None: no log).
    """

    config: LoopConfig
    bounds: Tensor
    dim: int

    def _start(self, config: LoopConfig, log_path: Optional[str], config_line: Callable[[], dict]) -> None:
        """The state every loop starts with; ``config_line()`` is the log's first line, written
        when the log does not exist yet (a resumed loop appends to its log)."""
        self._init_design = latin_hypercube(config.n_init, self.dim,
                                            seed=stream_seed(config.seed, 0, Stream.INITIAL_DESIGN))
        self._X: List[Tensor] = []  # unit-cube points that entered the model
        self._Y: List[float] = []  # their values, sign flipped when minimising
        self.history: List[EvaluationRecord] = []
        self._pending_acq_seconds = 0.0
        self._pending_phase = "bo"  # how the point being evaluated was chosen (set by ask)
        self.log_path = log_path
        self._log = None if log_path is None else JsonLines(log_path)
        # A compacted log (only its ``.xz`` twin exists) is an existing log: appending the config line
        # to it would inflate it and write a second config line after its evaluations.
        if self._log is not None and not self._log.existing_path().exists():
            self._log.append(config_line())

    @property
    def n_init(self) -> int:
        """Size of the initial design."""
        return self.config.n_init

    @property
    def num_evaluations(self) -> int:
        """Evaluations told so far, failures included."""
        return len(self.history)

    def ask(self) -> Tensor:
        """Next point to evaluate (user units): the LHS design first, then the loop's proposal.

        While every value so far is equal or failed, a proposal has nothing to work with; the
        point is then the one of ``raw_samples`` Sobol candidates farthest from all points tried.

        Returns:
            d tensor.
        """
        index, config = self.num_evaluations, self.config
        start = time.perf_counter()
        self._pending_phase = "bo"
        if index < config.n_init:
            x_unit = self._init_design[index]
        elif not self._Y or max(self._Y) == min(self._Y):
            # Nothing tells where to go: every evaluation failed, or all values are equal (no
            # grasp touched the object). A GP on constant data goes flat and EI drifts to the
            # corners, so look where nothing has been tried yet.
            self._pending_phase = "explore"
            x_unit = self._farthest_candidate(index)
        else:
            x_unit = self._propose(index)
        self._pending_acq_seconds = time.perf_counter() - start
        return self._to_user(x_unit.detach())

    def tell(self, x: Tensor, y: Union[float, Tensor, None], error: Optional[str] = None) -> EvaluationRecord:
        """Record an evaluation. A missing or non-finite ``y`` is a failure (see ``on_failure``).

        Args:
            x: d point in user units.
            y: its value (float or 0-d tensor); None or NaN marks a failure.
            error: the failure's message, if any.

        Returns:
            The history record appended (also written to the log).

        Raises:
            RuntimeError: for a failure when ``on_failure="raise"`` (after it is recorded).
        """
        record = self._tell(x, y, error)
        self._raise_if_fatal(record)
        return record

    def run(
        self,
        objective: Callable[[Tensor], Union[float, Tensor]],
        n_iter: int,
        progress: bool = True,
        callback: Optional[Callable[[Any, EvaluationRecord], None]] = None,
    ) -> Result:
        """Evaluate until n_init + n_iter evaluations exist (so a resumed run finishes the rest).

        Args:
            objective: takes one point (d tensor, user units), returns a float or 0-d tensor.
            n_iter: number of BO iterations after the initial design.
            progress: show a progress bar.
            callback: called as ``callback(optimizer, record)`` after every evaluation.

        Returns:
            The ``Result``.
        """
        from threadpoolctl import threadpool_limits
        from tqdm.auto import tqdm

        if not isinstance(n_iter, int) or n_iter < 0:
            raise ValueError(f"n_iter must be an int >= 0, got {n_iter!r}")
        total = self.config.n_init + n_iter
        # The loop's matrices are small: a threaded BLAS spends more time waking threads than
        # computing (L-BFGS-B steps ran 8x slower with OpenBLAS threads on a 2-core machine).
        with threadpool_limits(limits=1, user_api="blas"), tqdm(
            total=total, initial=min(self.num_evaluations, total), disable=not progress, desc="BO"
        ) as bar:
            while self.num_evaluations < total:
                x = self.ask()
                try:
                    y, error, cause = objective(x), None, None
                except Exception as exc:  # a failed evaluation is recorded, never lost
                    y, error, cause = None, f"{type(exc).__name__}: {exc}", exc
                record = self._tell(x, y, error)
                self._raise_if_fatal(record, cause)
                bar.update(1)
                if record.incumbent_uo is not None:
                    bar.set_postfix(best=f"{record.best_observed:.4g}", uo=f"{record.incumbent_uo:.4g}")
                if callback is not None:
                    callback(self, record)
        return self.result()

    def result(self) -> Result:
        """The run's ``Result`` so far."""
        raise NotImplementedError

    # ----------------------------------------------------------------------------------------
    # what a loop adds
    def _propose(self, index: int) -> Tensor:
        """The unit-cube point (d) of evaluation ``index`` once the data vary."""
        raise NotImplementedError

    def _told(self, index: int, x_unit: Tensor, value: Optional[float], failed: bool,
              error: Optional[str]) -> EvaluationRecord:
        """The record of evaluation ``index``, the data already holding it (refit, incumbent)."""
        raise NotImplementedError

    # ----------------------------------------------------------------------------------------
    # shared internals
    @property
    def _sign(self) -> float:
        return 1.0 if self.config.maximize else -1.0

    def _phase(self, index: int) -> str:
        """How evaluation ``index`` was chosen: ``init``, ``explore`` or ``bo``."""
        return self._pending_phase if index >= self.config.n_init else "init"

    def _farthest_candidate(self, index: int) -> Tensor:
        """Of ``raw_samples`` scrambled Sobol points, the one farthest from every point tried (d)."""
        candidates = sobol(self.config.raw_samples, self.dim, seed=stream_seed(self.config.seed, index, Stream.EXPLORE))
        tried = torch.tensor([r.x_unit for r in self.history], dtype=torch.float64)
        return candidates[torch.cdist(candidates, tried).min(dim=-1).values.argmax()]

    def _raise_if_fatal(self, record: EvaluationRecord, cause: Optional[BaseException] = None) -> None:
        if record.failed and self.config.on_failure == "raise":
            raise RuntimeError(f"evaluation {record.index} at x = {record.x} failed: {record.error}") from cause

    def _model_value(self, value: Optional[float]) -> Optional[float]:
        """What an evaluation enters into the model: its value, the failure value, or nothing."""
        if value is not None and math.isfinite(value):
            return value
        return None if self.config.on_failure in ("raise", "skip") else float(self.config.on_failure)

    def _tell(self, x: Tensor, y: Union[float, Tensor, None], error: Optional[str]) -> EvaluationRecord:
        x_unit = self._to_unit(x)
        value = None
        if y is not None:
            y_tensor = torch.as_tensor(y, dtype=torch.float64).detach()
            if y_tensor.numel() != 1:
                raise ValueError(f"y must be a float or a 0-d tensor, got shape {tuple(y_tensor.shape)}")
            value = float(y_tensor.reshape(()))
        failed = value is None or not math.isfinite(value)
        if failed and error is None:
            error = f"objective returned {value!r}"
        entered = self._model_value(value)
        if entered is not None:
            self._add_data(x_unit, entered)
        index = self.num_evaluations
        record = self._told(index, x_unit, value, failed, error)
        self._pending_acq_seconds, self._pending_phase = 0.0, "bo"
        self.history.append(record)
        if self._log is not None:
            self._log.append(record)
        return record

    def _to_unit(self, x: Tensor) -> Tensor:
        x = torch.as_tensor(x, dtype=torch.float64)
        if x.shape != (self.dim,):
            raise ValueError(f"x must have shape ({self.dim},), got {tuple(x.shape)}")
        if not torch.isfinite(x).all():
            raise ValueError(f"x must be finite, got {x.tolist()}")
        unit = (x - self.bounds[0]) / (self.bounds[1] - self.bounds[0])
        if ((unit < -1e-9) | (unit > 1 + 1e-9)).any():
            raise ValueError(f"x = {x.tolist()} lies outside bounds {self.bounds.tolist()}")
        return unit.clamp(0.0, 1.0)

    def _to_user(self, x_unit: Tensor) -> Tensor:
        return self.bounds[0] + x_unit * (self.bounds[1] - self.bounds[0])

    def _add_data(self, x_unit: Tensor, value: float) -> None:
        self._X.append(x_unit)
        self._Y.append(value * self._sign)

    def _replay(self, records: Iterable[EvaluationRecord]) -> None:
        """Re-apply logged evaluations (a resume) without re-fitting."""
        for record in records:
            entered = self._model_value(record.y)
            if entered is not None:
                self._add_data(torch.tensor(record.x_unit, dtype=torch.float64), entered)
            self.history.append(record)
