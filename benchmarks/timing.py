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
