"""Numbers that cannot go stale: the docs agree with the committed results, and the committed
results agree with what the code computes now (the runs are seeded, so to rounding)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from pneumarm.experiments import setpoint, tracking

ROOT = Path(__file__).parent.parent
REFERENCE = ROOT / "results" / "reference"


def test_every_marked_number_in_the_docs_is_the_committed_results():
    p = subprocess.run([sys.executable, str(ROOT / "scripts" / "numbers.py"), "--check"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr


def test_the_committed_table2_is_what_the_code_computes(desc, tmp_path):
    kinds = ["npsmc", "pid", "psmc", "adrc"]
    committed = json.loads((REFERENCE / "table2.json").read_text())["controllers"]
    now = tracking.run(desc, kinds, tmp_path, plant="mujoco", progress=False, render=False)["controllers"]
    for kind in kinds:
        for point in ("end_effector", "tool"):
            assert now[kind][point]["max_error_mm"] == pytest.approx(committed[kind][point]["max_error_mm"], rel=1e-9)
        for joint in desc.names:
            assert now[kind][joint]["max_abs_error_deg"] == pytest.approx(committed[kind][joint]["max_abs_error_deg"],
                                                                          rel=1e-9)


def test_the_committed_setpoint_metrics_are_what_the_code_computes(desc, tmp_path):
    committed = json.loads((REFERENCE / "setpoint_metrics.json").read_text())["controllers"]
    now = setpoint.run(desc, ["npsmc", "pid"], tmp_path, progress=False)["controllers"]
    for kind in ("npsmc", "pid"):
        for key in ("overshoot_percent", "steady_state_error_deg", "peak_velocity_deg_s"):
            assert now[kind][key] == pytest.approx(committed[kind][key], rel=1e-9)
