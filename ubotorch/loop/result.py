"""The outcome of a BO run: its data, its answer and how the model rates every observed point."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import List, Optional

from torch import Tensor

from .records import EvaluationRecord

__all__ = ["Result"]


@dataclass
class Result:
    """Outcome of a run.

    Attributes:
        x_best: d, the incumbent (user units): argmax of the unscented outcome over the observed
            points, or the best observation, as the configuration's ``incumbent`` rule says.
        X: n x d evaluated points that entered the model (user units).
        Y: n their values.
        history: one :class:`~ubotorch.loop.records.EvaluationRecord` per evaluation (failures
            included).
        incumbent_index: index of ``x_best`` in ``X`` (-1 before any success).
        unscented_outcomes: n, the unscented outcome of every point of ``X`` under the final
            model (None before the first fit); the incumbent's is ``incumbent_uo``.
    """

    x_best: Tensor
    X: Tensor
    Y: Tensor
    history: List[EvaluationRecord] = field(default_factory=list)
    incumbent_index: int = -1
    unscented_outcomes: Optional[Tensor] = None

    @property
    def failures(self) -> List[EvaluationRecord]:
        """The history entries of failed evaluations."""
        return [h for h in self.history if h.failed]

    @property
    def incumbent_value(self) -> float:
        """The observed value at the incumbent (NaN before any success)."""
        return float(self.Y[self.incumbent_index]) if self.incumbent_index >= 0 else math.nan

    @property
    def incumbent_uo(self) -> Optional[float]:
        """The incumbent's unscented outcome (None before the first fit)."""
        if self.unscented_outcomes is None or self.incumbent_index < 0:
            return None
        return float(self.unscented_outcomes[self.incumbent_index])

    @property
    def best_index(self) -> int:
        """Index in ``X`` of the best observation (-1 before any success)."""
        return int(self.Y.argmax()) if len(self.Y) else -1
