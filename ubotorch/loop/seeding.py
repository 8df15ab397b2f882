"""The seed scheme: every random choice of an experiment derives from named parts.

Two levels, one rule each:

- :func:`derive_seed` names a seed by any printable parts (``"rkhs", run, base_seed``): the run
  seed of an experiment, the perturbations of a robustness measure. A hash, so equal parts give
  equal seeds in every process.
- :func:`stream_seed` splits one run seed into the loop's random streams, per evaluation
  (:class:`Stream`): a counter, cheap to compute at every step.
"""
from __future__ import annotations

import enum
import hashlib
from typing import Any

__all__ = ["Stream", "derive_seed", "robustness_seed", "stream_seed"]


class Stream(enum.IntEnum):
    """The BO loop's random streams."""

    INITIAL_DESIGN = 0
    EXPLORE = 1
    ACQUISITION = 2
    HYPERPARAMETERS = 3


def derive_seed(*parts: Any) -> int:
    """A stable 31-bit seed from any printable parts (unlike ``hash``, equal across processes)."""
    digest = hashlib.sha256(":".join(map(str, parts)).encode()).digest()
    return int.from_bytes(digest[:4], "little") & 0x7FFFFFFF


def robustness_seed(seed_key: str, run: int, base_seed: int, final: bool) -> int:
    """Seed of a run's robustness perturbations: common to every iteration (and to BO and UBO of
    one run index), with its own for the last iteration's larger sample."""
    return derive_seed(seed_key, run, base_seed, "robustness", "final" if final else "every")


def stream_seed(seed: int, index: int, stream: Stream) -> int:
    """Seed of ``stream`` at evaluation ``index`` of the run seeded ``seed``.

    ``(seed * 1_000_003 + index * 7_919 + stream) mod (2^63 - 1)``.
    """
    return (int(seed) * 1_000_003 + int(index) * 7_919 + int(stream)) % (2**63 - 1)
