"""Writing results: columnar time series as Parquet, metrics as JSON, text and figures; every
file atomically, and every output folder with the manifest of the run that wrote it.

Each file is written under a temporary name in its folder and renamed into place, so an
interrupted run never leaves a truncated file. :func:`start_run` opens a folder for one
run: it removes the files the folder's previous run listed in its ``manifest.json`` (and
nothing else), then records every file this run writes; :func:`finish_run` closes the
manifest as ``complete`` or ``interrupted``. A folder therefore never mixes two runs'
results, and its manifest says whether what is there is whole.

>>> import tempfile
>>> out = Path(tempfile.mkdtemp())
>>> _ = start_run(out, ["pneumarm", "demo"])
>>> _ = write_text(out / "a.txt", "one")
>>> finish_run("complete")["files"]
['a.txt']
"""

from __future__ import annotations

import datetime
import json
import math
import os
import tempfile
import uuid
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

MANIFEST = "manifest.json"

#: The run writing into a folder: its folder and manifest, or None outside a run.
_RUN: dict[str, Any] | None = None


@contextmanager
def atomic(path: Path):
    """A temporary path beside ``path`` (same suffix, so writers that infer the format from
    it still do) that replaces ``path`` only once it is complete."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=path.suffix, dir=path.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    _record(path)


def record(path: Path) -> None:
    """Lists ``path``, written by another process (the runtime binary), in the run's manifest."""
    _record(Path(path))


def _record(path: Path) -> None:
    if _RUN is None:
        return
    try:
        name = str(path.resolve().relative_to(_RUN["folder"]))
    except ValueError:
        return
    if name not in _RUN["manifest"]["files"]:
        _RUN["manifest"]["files"].append(name)
        _write_manifest()


def _write_manifest() -> None:
    text = json.dumps(_RUN["manifest"], indent=2) + "\n"
    target = _RUN["folder"] / MANIFEST
    fd, tmp = tempfile.mkstemp(prefix=".manifest.", dir=_RUN["folder"])
    with os.fdopen(fd, "w") as fh:
        fh.write(text)
    os.replace(tmp, target)


def start_run(folder: Path, command: list[str]) -> dict:
    """Opens ``folder`` for a new run: removes what its previous run's manifest lists and
    starts this run's manifest (``running``)."""
    global _RUN
    folder = Path(folder).resolve()
    folder.mkdir(parents=True, exist_ok=True)
    old = folder / MANIFEST
    if old.is_file():
        try:
            previous = json.loads(old.read_text()).get("files", [])
        except (ValueError, OSError):
            previous = []
        for name in previous:
            stale = (folder / name).resolve()
            if stale.is_relative_to(folder) and stale.is_file():
                stale.unlink()
    _RUN = {"folder": folder, "manifest": {
        "run": uuid.uuid4().hex, "command": command, "status": "running",
        "started": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "version": _version(), "files": []}}
    _write_manifest()
    return _RUN["manifest"]


def finish_run(status: str) -> dict:
    """Closes the current run's manifest with ``status`` (``complete`` or ``interrupted``)."""
    global _RUN
    if _RUN is None:
        return {}
    _RUN["manifest"]["status"] = status
    _RUN["manifest"]["finished"] = datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")
    _write_manifest()
    manifest, _RUN = _RUN["manifest"], None
    return manifest


def run_id() -> str | None:
    """The current run's id, for reports."""
    return None if _RUN is None else _RUN["manifest"]["run"]


def _version() -> str:
    from pneumarm import __version__
    return __version__


def write_table(path: Path, columns: dict[str, Any]) -> Path:
    """Writes equal-length columns (arrays or lists) to a Parquet file. Only the columns
    that are not numbers are dictionary-encoded: trying it on every float column of a
    tracking log cost three quarters of the write, and the file came out larger."""
    arrays = {k: np.asarray(v) for k, v in columns.items()}
    with atomic(path) as tmp:
        pq.write_table(pa.table(arrays), tmp, use_dictionary=[k for k, a in arrays.items() if a.dtype.kind not in "biufc"])
    return path


def read_table(path: Path) -> dict[str, np.ndarray]:
    """Reads a Parquet file written by :func:`write_table` back into numpy columns."""
    table = pq.read_table(path)
    return {name: table[name].to_numpy() for name in table.column_names}


def _clean(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    if isinstance(value, (np.floating, float)):
        f = float(value)
        return f if math.isfinite(f) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, Path):
        return str(value)
    return value


def write_json(path: Path, data: dict[str, Any]) -> Path:
    """Writes ``data`` as indented JSON; non-finite floats become ``null``, paths strings."""
    return write_text(path, json.dumps(_clean(data), indent=2, sort_keys=True) + "\n")


def write_text(path: Path, text: str) -> Path:
    """Writes ``text`` (UTF-8)."""
    with atomic(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path


def save_figure(fig, path: Path, dpi: int = 110) -> Path:
    """Saves a matplotlib figure (its format from the suffix) and closes it."""
    import matplotlib.pyplot as plt
    with atomic(path) as tmp:
        fig.savefig(tmp, dpi=dpi)
    plt.close(fig)
    return path
