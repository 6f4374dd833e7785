"""The benchmarks' one timing rule: the median over repeats of the time per call."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable

REPEATS = 7


def _median_per_call(fn, n: int, repeats: int, clock: Callable[[], float]) -> float:
    """Median over ``repeats`` runs of ``fn()`` of the time ``clock`` measures, divided by ``n``."""
    times = []
    for _ in range(repeats):
        t0 = clock()
        fn()
        times.append((clock() - t0) / n)
    return statistics.median(times)


def per_call(fn, n: int, repeats: int = REPEATS) -> float:
    """Median over ``repeats`` runs of ``fn()`` of its time divided by ``n`` (s)."""
    return _median_per_call(fn, n, repeats, time.perf_counter)


def cpu_per_call(fn, n: int, repeats: int = REPEATS) -> float:
    """Median over ``repeats`` runs of ``fn()`` of the process's CPU time (every thread,
    user and system) divided by ``n`` (s): for a call over all cores this is the cost per
    item per core, and unlike wall time it does not count waits for a core on a shared
    machine."""
    return _median_per_call(fn, n, repeats, time.process_time)
