"""The scorecard (`pneumarm evaluate`): the battery, the plant cases, the metrics on hand-built
runs, a quick run end to end against Table 2, bad input, and an interrupted run."""

import fnmatch
import json
import math
import os
import re
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest

from pneumarm import cli, description, kinematics, models
from pneumarm.description import PHYSICAL, leaves
from pneumarm.experiments import evaluate
from pneumarm.results import read_table

ROOT = Path(__file__).parent.parent


def test_the_battery_and_its_selection():
    cases = evaluate.battery()
    assert len(cases) == 7 * 14 and len(set(cases)) == len(cases)
    assert evaluate.select(["default/*"]) == [f"default/{p}" for p in evaluate.PLANTS]
    assert evaluate.select(["nominal"]) == [f"{p}/nominal" for p in evaluate.PATHS]
    assert evaluate.select(["step_*/lag_2", "waypoints"])[:1] == ["waypoints/nominal"]
    assert len(evaluate.select(["step_*/lag_2", "waypoints"])) == 14 + 2
    assert evaluate.select(None) == cases and evaluate.select([], quick=True) == list(evaluate.QUICK)
    with pytest.raises(ValueError, match="'circle/nominal'.*default_2x"):
        evaluate.select(["circle/nominal"])


def test_unknown_case_is_one_line_and_exit_2(tmp_path, capsys):
    assert cli.main(["evaluate", "--cases", "default/wet", "--out", str(tmp_path / "e")]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "default/wet" in err and "Traceback" not in err


def test_plant_cases_change_the_plant_only(desc):
    """Against the shipped numbers: valves 30 ms / 5 ms, payload 0.2 kg, friction 0.3 N m."""
    model = leaves(desc.model.canonical)
    for case, key, value in (("lag_2", "valves.default.time_constant", 0.06),
                             ("delay_0.5", "valves.default.transport_delay", 0.0025),
                             ("payload_3", "payload.mass", 0.6), ("payload_0", "payload.mass", 0.0),
                             ("friction_2", "joints.elbow.coulomb_friction", 0.6)):
        d = evaluate.plant_case(desc, case)
        assert leaves(d.plant.canonical)[key] == pytest.approx(value)
        assert leaves(d.model.canonical) == model
    force = leaves(evaluate.plant_case(desc, "force_0.8").plant.canonical)
    assert all(force[k] == pytest.approx(0.8 * model[k]) for k in model if k.endswith(".force_scale"))
    a, b = (leaves(evaluate.plant_case(desc, f"random_{k}").plant.canonical) for k in (0, 1))
    physical = [k for k in a if any(fnmatch.fnmatchcase(k, p) for p in PHYSICAL)
                and isinstance(model[k], float) and model[k] != 0]
    assert physical and all(0.8 <= a[k] / model[k] <= 1.2 for k in physical)
    assert any(a[k] != b[k] for k in physical)


def _raw(desc):
    """``desc`` with the raw set-point steps (the set-point filter off; tests/test_setpoint_filter.py)."""
    return description.apply_overrides(desc, ["controllers.setpoint_filter.enabled=false"])


def test_step_reference(desc):
    case = evaluate.reference(_raw(desc), "step_60")
    t = np.arange(len(case.reference)) * desc.control.period
    assert len(t) == 10500 and not case.reference[:, :, 1:].any()
    # 60 deg for every joint: the smallest upper limit of the reference arm is 71.6 deg.
    np.testing.assert_allclose(np.degrees(case.reference[(t >= 0.5) & (t < 5.5), :, 0]), 60.0)
    assert not case.reference[(t < 0.5) | (t >= 5.5), :, 0].any()
    assert case.scored.sum() == 4000 and case.scored[3500:5500].all() and case.scored[8500:].all()
    assert math.degrees(evaluate.step_targets(desc, 90.0).min()) == pytest.approx(71.62 - 10.0, abs=0.01)


def _hand_run(desc, case, k=None):
    """A run that tracks the reference exactly, valves at 5 V, commands at 0."""
    ref = case.reference[:, :, 0]
    n, m = ref.shape
    return {"angle": ref.copy(), "reference": ref.copy(), "command": np.zeros((n, m)),
            "voltage_left": np.full((n, m), 5.0), "voltage_right": np.full((n, m), 5.0),
            "completed": n if k is None else k, "stopped": None, "stable": True}


def test_metrics_on_hand_built_runs(desc):
    desc = _raw(desc)
    case = evaluate.reference(desc, "step_15")
    period = desc.control.period
    run = _hand_run(desc, case)
    m = evaluate.run_metrics(desc, case, run)
    assert m["stable"] and m["joints.max_abs_error_deg"] == 0.0 and m["end_effector.max_error_mm"] == 0.0
    assert m["chattering_v_per_s"] == 0.0 and m["saturation_s"] == 0.0 and m["overshoot_percent"] == 0.0
    assert m["settling_time_s"] == 0.0
    # The base 0.5 deg off on the scored part: the frame-6 origin moves on a circle about z.
    i = desc.names.index("base")
    run["angle"][case.scored, i] += math.radians(0.5)
    frame6 = kinematics.chain(desc.model, tool=False)
    radius = max(math.hypot(*np.array(frame6.forward(list(case.reference[k, :, 0])))[:2, 3]) for k in (4000, 9000))
    m = evaluate.run_metrics(desc, case, run)
    assert m["base.max_abs_error_deg"] == pytest.approx(0.5) and m["joints.max_abs_error_deg"] == pytest.approx(0.5)
    assert m["end_effector.max_error_mm"] == pytest.approx(2 * radius * math.sin(math.radians(0.25)) * 1000, rel=1e-6)
    # The elbow's left valve toggles 0 <-> 10 V every period on the scored part: 10 V per period.
    j = desc.names.index("elbow")
    run["voltage_left"][case.scored, j] = 10.0 * (np.arange(case.scored.sum()) % 2)
    # Its command sits on the upper limit for 700 scored periods, the shoulder's for 300.
    hi = models.command_limits(desc, "elbow")[1]
    scored = np.nonzero(case.scored)[0]
    run["command"][scored[:700], j] = hi
    run["command"][scored[:300], desc.names.index("shoulder")] = models.command_limits(desc, "shoulder")[0]
    m = evaluate.run_metrics(desc, case, run)
    assert m["chattering_valve"] == "elbow.left"
    # 1999 jumps of 10 V in each of the two 2 s windows (the gap between them is no jump).
    assert m["chattering_v_per_s"] == pytest.approx(10.0 * 2 * 1999 / 4.0, rel=1e-12)
    assert m["saturation_s"] == pytest.approx(0.7) and m["saturation_joint"] == "elbow"
    # The base's offset lasts to the end of the hold: it never settles.
    assert m["settling_time_s"] is None
    run["angle"][:, i] = run["reference"][:, i]
    # Overshoot of 3 deg on the elbow (20 % of the step), back within the band at 2.0 s.
    t = np.arange(len(run["angle"])) * period
    bump = (t >= 1.0) & (t < 2.0)
    run["angle"][bump, j] += math.radians(3.0)
    m = evaluate.run_metrics(desc, case, run)
    assert m["overshoot_percent"] == pytest.approx(20.0) and m["settling_time_s"] == pytest.approx(1.5)
    # On the hard stop: flagged, not stable, even though it ran to the end.
    lo, hi_angle = models.joint_limits(desc.plant)[j]
    run["angle"][6000, j] = hi_angle
    m = evaluate.run_metrics(desc, case, run)
    assert not m["stable"] and "'elbow' on its hard stop at t = 6.000 s" in m["stopped"]


def test_quick_scorecard_end_to_end(tmp_path):
    """The in-sample case is Table 2's run (same plant, path and seed): its error is the
    committed Table 2; the summary is numpy's over the Parquet rows. Run as a user runs it, so
    that what its exit prints is seen: nothing (the pool's resource tracker once reported
    tqdm's lock as a leaked semaphore, sweep.single_process_bars)."""
    out = tmp_path / "e"
    p = subprocess.run([sys.executable, "-m", "pneumarm.cli", "evaluate", "--quick", "--controller", "npsmc",
                        "--workers", "2", "--quiet", "--out", str(out)], capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr
    assert p.stderr == "", p.stderr
    rows = read_table(out / "evaluate.parquet")
    assert list(rows["case"]) == list(evaluate.QUICK)
    summary = json.loads((out / "evaluate.json").read_text())
    table2 = json.loads((ROOT / "results" / "reference" / "table2.json").read_text())["controllers"]["npsmc"]
    nominal = summary["default_nominal"]["npsmc"]
    assert nominal["end_effector_max_mm"] == pytest.approx(table2["end_effector"]["max_error_mm"], rel=1e-9)
    assert nominal["tool_max_mm"] == pytest.approx(table2["tool"]["max_error_mm"], rel=1e-9)
    s = summary["summary"]["all"]["npsmc"]
    stable = rows["stable"].astype(bool)
    assert s["cases"] == 4 and s["stable"] == stable.sum() and s["stable_fraction"] == pytest.approx(stable.mean())
    v = rows["end_effector.max_error_mm"][stable]
    e = s["metrics"]["end_effector_max_mm"]
    assert (e["median"], e["p95"], e["worst"]) == pytest.approx((np.median(v), np.percentile(v, 95), v.max()))
    d = summary["summary"]["default_path"]["npsmc"]
    assert d["cases"] == 2
    assert (out / "evaluate.png").read_bytes()[:4] == b"\x89PNG"
    assert "stable runs" in (out / "evaluate.md").read_text()
    assert "Scorecard" in (out / "report.html").read_text()
    assert json.loads((out / "manifest.json").read_text())["status"] == "complete"


def test_sigterm_keeps_the_finished_cases(tmp_path):
    """SIGTERM once a case has finished: exit 130, the finished cases written, manifest says so."""
    out = tmp_path / "e"
    env = {**os.environ, "COLUMNS": "120"}
    p = subprocess.Popen([sys.executable, "-m", "pneumarm.cli", "evaluate", "--cases", "step_15/*",
                          "--controller", "pid", "--workers", "1", "--out", str(out)],
                         stderr=subprocess.PIPE, stdout=subprocess.DEVNULL, env=env)
    seen = threading.Event()

    def watch():
        buf = b""
        while chunk := p.stderr.read1(256):
            buf += chunk
            if re.search(rb"\b[1-9]\d*/14\b", buf):
                seen.set()
    threading.Thread(target=watch, daemon=True).start()
    assert seen.wait(600), "no case finished"
    p.send_signal(signal.SIGTERM)
    assert p.wait(120) == 130
    summary = json.loads((out / "evaluate.json").read_text())
    rows = read_table(out / "evaluate.parquet")
    assert summary["interrupted"] and 1 <= len(rows["case"]) < 14 == len(summary["cases"])
    assert summary["cases_finished"] == len(rows["case"])
    assert json.loads((out / "manifest.json").read_text())["status"] == "interrupted"
