"""Timing helpers shared by the benchmarks: a median of repeats and one-thread execution."""
from __future__ import annotations

import contextlib
import statistics
import time
from typing import Callable, Iterator, List

__all__ = ["median_seconds", "single_thread", "seconds_of"]


def seconds_of(function: Callable[[], object]) -> float:
    """Wall-clock seconds of one call of ``function``."""
    start = time.perf_counter()
    function()
    return time.perf_counter() - start


def median_seconds(function: Callable[[], object], repeats: int, min_seconds: float = 0.0) -> float:
    """Median over ``repeats`` measurements of the seconds per call of ``function``.

    Each measurement calls ``function`` as often as needed to last ``min_seconds`` (at least
    once) and divides, so sub-millisecond calls are timed above the clock's resolution.

    Args:
        function: the work to time (called with no arguments).
        repeats: number of measurements (>= 1).
        min_seconds: least duration of one measurement.

    Returns:
        Median seconds per call.
    """
    if int(repeats) < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats!r}")
    function()  # warm-up: first-call costs (allocations, caches) stay out of the median
    calls = 1
    while calls < 1_000_000 and seconds_of(lambda: [function() for _ in range(calls)]) < min_seconds:
        calls *= 2
    samples: List[float] = []
    for _ in range(int(repeats)):
        start = time.perf_counter()
        for _ in range(calls):
            function()
        samples.append((time.perf_counter() - start) / calls)
    return statistics.median(samples)


@contextlib.contextmanager
def single_thread() -> Iterator[None]:
    """One torch intra-op thread and one BLAS thread inside the block (restored afterwards)."""
    import torch
    from threadpoolctl import threadpool_limits

    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        with threadpool_limits(limits=1):
            yield
    finally:
        torch.set_num_threads(previous)
