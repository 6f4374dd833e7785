"""Reading a measurement CSV into numpy columns, every bad cell named by file and line."""

from __future__ import annotations

import csv
import io
import math
from pathlib import Path

import numpy as np


def fast_numeric(text: str, header: list[str], wanted: list[str]) -> np.ndarray | None:
    """The ``wanted`` columns of a CSV ``text`` (its first line the ``header``) as a float
    array (rows × wanted) by numpy's C parser, or None when the slow, cell-by-cell reading
    must name a problem: a blank line, a ragged row, a cell that is not a finite number."""
    if "\n\n" in text.replace("\r", "").rstrip("\n") or not wanted:
        return None
    try:
        data = np.loadtxt(io.StringIO(text), delimiter=",", skiprows=1, usecols=[header.index(h) for h in wanted],
                          ndmin=2, dtype=float, comments=None)
    except ValueError:
        return None
    lines = text.rstrip("\n").count("\n")
    if data.shape[0] != lines or not np.isfinite(data).all():
        return None
    commas = text.count(",")
    if commas != (len(header) - 1) * (lines + 1):   # a row with more or fewer cells than the header
        return None
    return data


def read_columns(path: str | Path, numeric: tuple[str, ...], text: tuple[str, ...] = (),
                 required: tuple[tuple[str, ...], ...] = (), form: str = ""
                 ) -> tuple[dict[str, np.ndarray], np.ndarray]:
    """The columns of ``path`` named in ``numeric`` (finite floats) and ``text`` (stripped
    strings) that its header has, and each row's line number. Each entry of ``required`` is
    a group of alternatives, one of which the header must have; ``form`` describes the file
    for that message. Other columns are ignored; blank lines are skipped."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    try:
        whole = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a UTF-8 text file") from None
    first = whole.split("\n", 1)[0]
    header = [h.strip() for h in next(csv.reader([first]))] if first.strip() else []
    if not text and header and all(any(h in header for h in group) for group in required):
        wanted = [h for h in numeric if h in header]
        fast = fast_numeric(whole, header, wanted)
        if fast is not None:   # else the cell-by-cell reading below names the problem
            return {h: fast[:, k].copy() for k, h in enumerate(wanted)}, np.arange(2, fast.shape[0] + 2)
    try:
        with path.open(newline="", encoding="utf-8") as fh:
            reader = csv.reader(fh)
            rows = [(reader.line_num, r) for r in reader]
    except UnicodeDecodeError:
        raise ValueError(f"{path}: not a UTF-8 text file") from None
    rows = [(n, r) for n, r in rows if any(cell.strip() for cell in r)]
    if not rows:
        raise ValueError(f"{path}: empty, expected a header row ({', '.join(numeric + text)})")
    header = [h.strip() for h in rows[0][1]]
    for group in required:
        if not any(h in header for h in group):
            name = " or ".join(repr(h) for h in group)
            raise ValueError(f"{path}: missing column {name} (the header has: {', '.join(header)}); {form}")
    wanted = [h for h in numeric + text if h in header]
    index = {h: header.index(h) for h in wanted}
    values: dict[str, list] = {h: [] for h in wanted}
    lines = []
    for line, row in rows[1:]:
        if len(row) != len(header):
            raise ValueError(f"{path}:{line}: {len(row)} cells, the header has {len(header)}")
        for h in wanted:
            cell = row[index[h]].strip()
            if h in text:
                values[h].append(cell)
                continue
            try:
                v = float(cell)
            except ValueError:
                raise ValueError(f"{path}:{line}: {h} = {cell!r} is not a number") from None
            if not math.isfinite(v):
                raise ValueError(f"{path}:{line}: {h} = {cell}: must be finite")
            values[h].append(v)
        lines.append(line)
    out = {h: np.array(v, dtype=object if h in text else float) for h, v in values.items()}
    return out, np.array(lines, dtype=int)

