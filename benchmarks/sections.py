"""BENCHMARKS.md sections written by the scripts that measure them, never by hand."""

from __future__ import annotations

import pathlib

ROOT = pathlib.Path(__file__).resolve().parent.parent


def rewrite(name: str, text: str) -> None:
    """Replaces the text between ``<!-- name:begin -->`` and ``<!-- name:end -->`` of BENCHMARKS.md."""
    path = ROOT / "BENCHMARKS.md"
    doc = path.read_text()
    begin, end = f"<!-- {name}:begin -->", f"<!-- {name}:end -->"
    start, stop = doc.index(begin) + len(begin), doc.index(end)
    path.write_text(doc[:start] + "\n\n" + text.strip() + "\n\n" + doc[stop:])
