"""The benchmarks' one timing rule: the median over repeats of the time per call."""

from __future__ import annotations

import statistics
import time

REPEATS = 7


def per_call(fn, n: int, repeats: int = REPEATS) -> float:
    """Median over ``repeats`` runs of ``fn()`` of its time divided by ``n`` (s)."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append((time.perf_counter() - t0) / n)
    return statistics.median(times)


def cpu_per_call(fn, n: int, repeats: int = REPEATS) -> float:
    """Median over ``repeats`` runs of ``fn()`` of the process's CPU time (every thread,
    user and system) divided by ``n`` (s): for a call over all cores this is the cost per
    item per core, and unlike wall time it does not count waits for a core on a shared
    machine."""
    times = []
    for _ in range(repeats):
        t0 = time.process_time()
        fn()
        times.append((time.process_time() - t0) / n)
    return statistics.median(times)
