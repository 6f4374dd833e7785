"""How many scenarios each controller passes in each committed safety table
(``results/reference/safety*.json``, ``results/safety_*.json``), written to
``results/safety_pass_counts.json`` so that docs/safety.md quotes the counts through markers.

    python scripts/safety_counts.py            # after regenerating any of the tables
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# scripts/ first on the path would let scripts/numbers.py shadow the standard `numbers`.
if sys.path and Path(sys.path[0]).resolve() == ROOT / "scripts":
    sys.path.pop(0)
from pneumarm.results import write_json  # noqa: E402

RESULTS = ROOT / "results"
OUT = RESULTS / "safety_pass_counts.json"


def counts() -> dict[str, dict[str, int]]:
    """{table name without .json: {controller: scenarios passed}} of every safety table."""
    tables = sorted(RESULTS.glob("reference/safety*.json")) + sorted(RESULTS.glob("safety_*.json"))
    out: dict[str, dict[str, int]] = {}
    for path in tables:
        if path == OUT:
            continue
        data = json.loads(path.read_text())
        name = str(path.relative_to(RESULTS).with_suffix("")).replace("/", "_")
        by_kind: dict[str, int] = {}
        for entry in data["scenarios"].values():
            for kind, m in entry["controllers"].items():
                by_kind[kind] = by_kind.get(kind, 0) + bool(m["passed"])
        out[name] = by_kind
    return out


if __name__ == "__main__":
    write_json(OUT, {"what": "scenarios passed per controller in each committed safety table (scripts/safety_counts.py)",
                     "tables": counts()})
    print(OUT)
