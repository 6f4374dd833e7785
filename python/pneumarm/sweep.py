"""Sweeps of independent simulations, on local processes or on a Dask cluster.

A sweep is a function ``task(shared, job)`` mapped over ``jobs``, where ``shared`` (the
description and whatever every task needs) travels once per worker: through the pool's
initializer locally, through ``Client.scatter(..., broadcast=True)`` on Dask. Results arrive as
they finish, in any order; the caller sorts them, so a sweep's output does not depend on where
or in which order its tasks ran.

Locally the workers are spawned processes (not forked: a forked child inherits the parent's
rayon pool and GL context only in name, and deadlocks on first use); they leave Ctrl-C and
SIGTERM to the parent, which terminates them and keeps what finished. On Dask
(``scheduler="tcp://HOST:PORT"``) a worker that dies mid-task has its task rerun on another
(Dask's own retry); an interrupt cancels what has not finished. Every Dask worker needs
pneumarm installed (the same version: a task is a pickled call into it).
"""

from __future__ import annotations

import multiprocessing
import os
import pickle
import signal
import tempfile
import threading
from concurrent.futures import CancelledError
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from tqdm import tqdm

_SHARED: Any = None

#: How long to try reaching a Dask scheduler before giving up.
CONNECT_TIMEOUT = "10s"

#: Times a Dask task whose input was lost with a worker is submitted again.
MAX_RESUBMITS = 3


def single_process_bars() -> None:
    """Progress bars locked within this process only. Workers draw no bars, so none need a lock
    across processes, and tqdm's default one is a multiprocessing semaphore that the spawn
    pool's resource tracker reports at exit as leaked ("There appear to be 1 leaked semaphore
    objects", then "No such file or directory" for it). Called first by every entry point that
    starts a pool (``pneumarm``, ``scripts/ship_gains.py``) and by every worker, before any bar
    takes the lock."""
    tqdm.set_lock(threading.RLock())


def run(task: Callable[[Any, Any], Any], shared: Any, jobs: Iterable[Any], on_result: Callable[[Any], None],
        workers: int | None = None, scheduler: str | None = None, label: str = "sweep", unit: str = "task",
        progress: bool = True) -> bool:
    """Calls ``on_result(task(shared, job))`` for every job as it finishes, with a progress
    bar; on ``scheduler`` (a Dask address) or in ``workers`` local processes (default: one per
    core). Returns True when interrupted (Ctrl-C, SIGTERM): what finished was passed on."""
    jobs = list(jobs)
    bar = tqdm(total=len(jobs), desc=label, unit=unit, disable=not progress)
    try:
        if scheduler is not None:
            return _dask(task, shared, jobs, on_result, scheduler, bar)
        return _local(task, shared, jobs, on_result, max(1, min(workers or os.cpu_count() or 1, len(jobs))), bar)
    finally:
        bar.close()


def _local(task, shared, jobs, on_result, workers, bar) -> bool:
    # ``shared`` goes by a file: megabytes of start-up arguments (a path's joint reference)
    # would block the pool's constructor in a pipe write until every child has imported
    # everything, and an interrupt there would escape the handling below.
    with tempfile.TemporaryDirectory(prefix="pneumarm-sweep-") as tmp:
        path = Path(tmp) / "shared.pickle"
        path.write_bytes(pickle.dumps(shared, protocol=pickle.HIGHEST_PROTOCOL))
        pool = None
        try:
            pool = multiprocessing.get_context("spawn").Pool(workers, initializer=_start_worker, initargs=(str(path),))
            for result in pool.imap_unordered(_call, [(task, job) for job in jobs]):
                on_result(result)
                bar.update()
            pool.close()
            pool.join()  # every worker ends by itself, its exit handlers run
            pool = None
            return False
        except KeyboardInterrupt:
            return True
        finally:
            if pool is not None:
                pool.terminate()
                pool.join()


def _start_worker(shared: str) -> None:
    global _SHARED
    single_process_bars()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _SHARED = pickle.loads(Path(shared).read_bytes())


def _call(item: tuple) -> Any:
    task, job = item
    return task(_SHARED, job)


def _dask(task, shared, jobs, on_result, scheduler, bar) -> bool:
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise ValueError(f"--scheduler {scheduler!r}: Dask's distributed is not installed "
                         "(pip install 'pneumarm[cluster]')") from None
    try:
        client = Client(scheduler, timeout=CONNECT_TIMEOUT)
    except (OSError, TimeoutError, ValueError) as exc:
        raise ValueError(f"--scheduler {scheduler!r}: cannot connect ({' '.join(str(exc).split())[:200]})") from None
    pending: dict = {}
    try:
        _check_workers(client, scheduler)
        remote = client.scatter(shared, broadcast=True)
        pending = {client.submit(task, remote, job, pure=False): (job, 0) for job in jobs}
        finished = as_completed(list(pending))
        for future in finished:
            job, retries = pending.pop(future)
            try:
                result = future.result()
            except CancelledError:
                # A worker that died holding the shared data can take it with it (the scheduler
                # then forgets the tasks that need it): scatter it again and rerun the task.
                if retries >= MAX_RESUBMITS:
                    raise
                remote = client.scatter(shared, broadcast=True)
                again = client.submit(task, remote, job, pure=False)
                pending[again] = (job, retries + 1)
                finished.add(again)
                continue
            on_result(result)
            bar.update()
        return False
    except KeyboardInterrupt:
        client.cancel(list(pending))
        return True
    finally:
        client.close()


def _version() -> str:
    from pneumarm import __version__
    return __version__


def _check_workers(client, scheduler: str) -> None:
    """Refuses, before any work, a cluster without workers or whose workers run another
    pneumarm (or numpy, or Python) than this process: their results would not be this
    version's."""
    import sys

    if not client.scheduler_info()["workers"]:
        raise ValueError(f"--scheduler {scheduler!r} has no workers (start some: dask worker {scheduler})")
    import numpy

    here = (_version(), numpy.__version__, sys.version.split()[0])
    for address, theirs in client.run(_environment).items():
        if tuple(theirs) != here:
            raise ValueError(f"--scheduler {scheduler!r}: worker {address} runs pneumarm {theirs[0]}, numpy "
                             f"{theirs[1]}, Python {theirs[2]}; this process pneumarm {here[0]}, numpy {here[1]}, "
                             f"Python {here[2]}: install the same versions on every worker")


def _environment() -> tuple[str, str, str]:
    import sys

    import numpy
    return _version(), numpy.__version__, sys.version.split()[0]
