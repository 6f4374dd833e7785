"""Figures drawn beside the work that makes their data (``pneumarm reproduce``; ``track``'s few
figures gain less than a second interpreter costs, so it draws them in place).

Matplotlib holds the GIL for the whole of a figure's layout and rasterising (a tracking
figure's 0.3 s of CPU, the 19 safety figures' 3 s), so a thread cannot overlap it with
anything; a process can. Inside :func:`background` one spawned process (not forked: the
parent's rayon pool and threads would be copies in name only) imports matplotlib at once,
while the caller computes, and draws what :func:`draw` hands it, its data pickled (the few
columns a figure plots, :func:`columns`). When that process already has :data:`QUEUE`
figures in hand (:func:`in_hand`: one drawing, one waiting), :func:`draw` draws the next one
here instead, so a burst of figures (Figs. 13-17, the safety scenarios') is split between
the two cores rather than queued behind one. Outside :func:`background` :func:`draw` simply
draws.

The child writes each file atomically (as every figure is written); this process lists it in
the run's manifest once it is done. A figure's error is raised here at the next :func:`draw`
or when the block ends; leaving the block (also on Ctrl-C or SIGTERM) waits for the figure
being drawn and drops those not started. The child ignores Ctrl-C: the parent decides.
"""

from __future__ import annotations

import multiprocessing
import signal
from collections.abc import Callable, Iterable
from concurrent.futures import Future, ProcessPoolExecutor
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from pneumarm import results

#: The background process while a :func:`background` block is open.
_POOL: ProcessPoolExecutor | None = None

#: Figures handed to it and not yet collected.
_PENDING: list[Future] = []

#: The process's start (its imports), waited for when the block ends; not a figure in hand.
_STARTED: list[Future] = []

#: Figures the background process may have in hand (one drawing, one waiting) before
#: :func:`draw` draws the next one here.
QUEUE = 2


@contextmanager
def background():
    """Draws :func:`draw`'s figures in a spawned process (module doc) until the block ends,
    which waits for them all."""
    global _POOL
    if _POOL is not None:   # already open (a command inside another): share it
        yield
        return
    _POOL = ProcessPoolExecutor(1, mp_context=multiprocessing.get_context("spawn"), initializer=_start)
    _STARTED.append(_POOL.submit(_ready))   # starts the process: it imports while the caller works
    try:
        yield
        _collect(wait=True)
        _STARTED[0].result()
    finally:
        pool, _POOL = _POOL, None
        _PENDING.clear()
        _STARTED.clear()
        pool.shutdown(wait=True, cancel_futures=True)


def draw(function: Callable[..., Path], *args: Any, **kwargs: Any) -> Path | None:
    """``function(*args, **kwargs)`` (a figure of :mod:`pneumarm.plots`, which saves and returns
    its path) here, or in the background process when one is open and not already busy with
    :data:`QUEUE` figures; returns the path when drawn here, None when handed on."""
    if _POOL is None:
        return function(*args, **kwargs)
    _collect(wait=False)
    if in_hand() >= QUEUE:
        return function(*args, **kwargs)
    _PENDING.append(_POOL.submit(_draw, function, args, kwargs))
    return None


def in_hand() -> int:
    """How many figures handed on are not finished yet (being drawn or waiting): only the
    figures count, not the process's start, so with nothing handed on it is 0 however far
    the start has got."""
    return sum(not f.done() for f in _PENDING)


def wait() -> None:
    """Waits for every figure handed on so far (a report that lists the figures comes after)."""
    _collect(wait=True)


def columns(runs: dict[str, dict], names: Iterable[str]) -> dict[str, dict]:
    """``runs`` (controller -> a run's columns) with only the columns ``names`` a figure plots
    (those a run has): what goes to the background process, instead of every logged array."""
    names = list(names)
    return {kind: {n: r[n] for n in names if n in r} for kind, r in runs.items()}


def _collect(wait: bool) -> None:
    """Lists the finished figures in the run's manifest and raises the first figure's error;
    with ``wait``, waits for every figure first."""
    for future in list(_PENDING):
        if not (wait or future.done()):
            continue
        _PENDING.remove(future)
        path = future.result()
        if path is not None:
            results.record(path)


def _start() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    import pneumarm.plots  # noqa: F401 - matplotlib's import, before the first figure arrives


def _ready() -> None:
    return None


def _draw(function: Callable[..., Path], args: tuple, kwargs: dict) -> Path:
    return function(*args, **kwargs)
