"""Experiment runs in threads that a Ctrl-C or SIGTERM cancels (``track``, the safety scenarios).

Threads, not processes: the MuJoCo closed loop releases the GIL (:func:`pneumarm.plants.run_mujoco`),
so the runs share the cores without the second or so a spawned process spends importing, nor the
copies of their inputs. A signal reaches only the main thread; each run is therefore handed a
``cancelled`` callback that it asks between chunks of periods, and that turns true once the main
thread leaves the wait for any reason (an interrupt, a run's error), so the rest stop at their
next chunk instead of running to their end.
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Hashable, Iterable
from concurrent.futures import ThreadPoolExecutor, as_completed
from typing import TypeVar

K = TypeVar("K", bound=Hashable)
T = TypeVar("T")


def run_cancellable(run: Callable[[K, Callable[[], bool]], T], keys: Iterable[K], workers: int, name: str,
                    done: Callable[[], object] = lambda: None) -> dict[K, T]:
    """``run(key, cancelled)`` of every key on ``workers`` threads (named ``name``), in the keys'
    order whichever finishes first; ``done()`` after each (a progress bar's ``update``). The first
    run's error, or an interrupt of the main thread, sets every other run's ``cancelled`` and
    waits for them to stop (the runs not started are not started) before it propagates."""
    keys = list(keys)
    stop = threading.Event()
    results: dict[K, T] = {}
    pool = ThreadPoolExecutor(workers, thread_name_prefix=name)
    try:
        futures = {pool.submit(run, key, stop.is_set): key for key in keys}
        for future in as_completed(futures):
            results[futures[future]] = future.result()
            done()
    finally:
        stop.set()   # a no-op once every run is in; else (an interrupt, an error) the rest stop
        pool.shutdown(wait=True, cancel_futures=True)
    return {key: results[key] for key in keys}
