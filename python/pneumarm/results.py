"""Writing results: columnar time series as Parquet, metrics as JSON."""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq


def write_table(path: Path, columns: dict[str, Any]) -> Path:
    """Writes equal-length columns (arrays or lists) to a Parquet file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.table({k: np.asarray(v) for k, v in columns.items()}), path)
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
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_clean(data), indent=2, sort_keys=True) + "\n")
    return path
