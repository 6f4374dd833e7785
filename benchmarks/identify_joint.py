"""Identifying one joint from a 60 s log at 1 kHz: reading the CSV and fitting, on one core.

Run: ``python benchmarks/identify_joint.py``. Simulates the reference elbow's excitation
once, writes it as CSV, then times :func:`read_joint_csv` and :func:`fit_joint` with
``timing.per_call`` and prints a Markdown row. Target: under 2 s together.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from timing import per_call

from pneumarm import description, models
from pneumarm.identify import joint as ij


def main() -> None:
    desc = description.load()
    columns = ij.simulate_log(desc, "elbow", ij.excitation(desc, "elbow", duration=60.0))
    pair = models.pma_joint(desc, "elbow", desc.model)
    with tempfile.TemporaryDirectory() as tmp:
        path = ij.write_csv(columns, Path(tmp) / "elbow.csv")
        log = ij.read_joint_csv(path)
        read = per_call(lambda: ij.read_joint_csv(path), 1)
        fit = per_call(lambda: ij.fit_joint(log, pair), 1)
    print("| step | 60 s log at 1 kHz (60 000 samples), s |\n|---|---|")
    print(f"| read_joint_csv | {read:.3f} |\n| fit_joint | {fit:.3f} |\n| together (target < 2 s) | {read + fit:.3f} |")


if __name__ == "__main__":
    main()
