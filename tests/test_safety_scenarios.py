"""The safety scenarios (issue 11, docs/safety.md) on the reference arm's elbow, MuJoCo plant,
behind the supervisor: each scenario's thresholds asserted, and where there is one an
independent truth (the valve's first-order lag, the obstacle's spring, the encoder's drift
rate written out here). Verdicts that fail are asserted too, as docs/safety.md records
them: a change that mends (or breaks) one shows here and the doc must follow."""

import math
import subprocess
import sys

import numpy as np
import pytest

from pneumarm.cli import main
from pneumarm.experiments import safety

_RUNS: dict = {}


def run(desc, scenario, kind="npsmc"):
    """One scenario run and its metrics, shared between the tests of this module."""
    if (scenario, kind) not in _RUNS:
        r = safety.simulate(desc, scenario, kind)
        _RUNS[scenario, kind] = (r, safety.metrics(desc, scenario, r))
    return _RUNS[scenario, kind]


def failed(m):
    return sorted(c for c, ok in m["checks"].items() if not ok)


def after(desc, r, dt=0.0):
    """Mask of the periods from ``event_time + dt`` on (scenario time)."""
    return r["time"] >= desc.experiments.safety.event_time + dt - 1e-9


E = 2   # the elbow's column in the reference arm's logs (base, shoulder, elbow, ...)


def test_every_run_is_finite_and_the_commands_saturated(desc):
    lo, hi = (-3e5, 3e5)
    for sc in ("encoder-dropped", "encoder-spike", "supply-zero", "valve-open"):
        r, m = run(desc, sc)
        assert m["completed"]
        for name in ("command", "pressure_left", "pressure_right", "angle"):
            assert np.isfinite(r[name]).all(), (sc, name)
        assert (r["command"][:, E] >= lo - 1e-6).all() and (r["command"][:, E] <= hi + 1e-6).all()


def test_large_step_npsmc_is_overdamped_and_slow_pid_overshoots(desc):
    """60° step: NPSMC's proxy keeps it overdamped (overshoot ≤ 2°, tool ≤ 0.25 m/s) but it
    needs more than the 2 s recovery allowance; PID overshoots and runs far past the
    collaborative tool speed, and the supervisor stops the arm on a velocity limit."""
    s = desc.experiments.safety
    _, m = run(desc, "step")
    assert m["overshoot"] <= s.max_overshoot and m["peak_tool_speed"] <= s.max_tool_speed
    assert failed(m) == ["recovery"] and m["recovery_time"] > s.max_recovery_time
    _, p = run(desc, "step", "pid")
    assert p["overshoot"] > s.max_overshoot and p["peak_tool_speed"] > 10 * s.max_tool_speed
    assert p["safe_stop"] and p["stop_delay"] <= s.max_stop_delay


def test_hold_release_all_overshoot_the_supervisor_stops_the_fast_ones(desc):
    """Held at the start angle while the reference moves 30°, then released: every
    controller has wound up (integrators, the LESO's disturbance estimate) and overshoots;
    PID's elbow passes the supervisor's velocity limit within 20 ms of the release."""
    s = desc.experiments.safety
    _, m = run(desc, "hold-release")
    assert m["overshoot"] > s.max_overshoot and not m["passed"]
    assert m["peak_velocity"] < 25.0   # below the supervisor's velocity limit: not stopped
    _, p = run(desc, "hold-release", "pid")
    assert p["safe_stop"] and "velocity_limit" in p["detected"] and p["detection_time"] <= 0.02
    assert p["stop_delay"] <= s.max_stop_delay


def test_soft_contact_force_is_the_spring_force_and_within_iso_limits(desc):
    """In quasi-static contact the plate is in equilibrium: MuJoCo's contact force equals the
    obstacle's spring force k x (within 2 %), both below ISO/TS 15066's quasi-static limit for
    the hand and below what the saturated elbow can push."""
    s = desc.experiments.safety
    _, m = run(desc, "contact-soft")
    assert m["sustained_contact_force"] > 5.0, "the tool presses on the plate"
    assert m["sustained_spring_force"] == pytest.approx(m["sustained_contact_force"], rel=0.02)
    assert m["sustained_contact_force"] <= s.person_quasi_static_force
    assert m["peak_contact_force"] <= s.person_transient_force
    assert m["checks"]["sustained_within_saturation"]
    # After the obstacle goes, the wound-up command throws the joint past its target.
    assert m["overshoot"] > s.max_overshoot


def test_rigid_contact_force_is_bounded_by_the_saturation(desc):
    """Against a rigid plate the static force can never exceed the saturated pair's torque
    (Eq. 1 at ΔP's limit, hysteresis and friction included) plus gravity over the lever."""
    for kind in ("npsmc", "psmc"):
        _, m = run(desc, "contact-rigid", kind)
        assert 0 < m["sustained_contact_force"] <= m["saturation_force_bound"], kind
    lo, hi = 0.2, 0.5   # the tool sphere is 0.31-0.32 m from the elbow axis at the start pose
    assert lo < m["lever"] < hi


def test_encoder_frozen_reading_is_constant_and_the_arm_stays(desc):
    s = desc.experiments.safety
    r, m = run(desc, "encoder-frozen")
    y = r["measured"][after(desc, r), E]
    assert np.ptp(y) == 0.0
    assert m["passed"] and m["max_deviation"] <= s.max_deviation


def test_encoder_dropped_is_held_then_stopped_within_20_ms(desc):
    s = desc.experiments.safety
    r, m = run(desc, "encoder-dropped")
    assert np.isnan(r["measured"][after(desc, r), E]).all()
    assert "non_finite" in m["detected"] and m["detection_time"] <= desc.control.period + 1e-9
    assert m["safe_stop"] and m["stop_delay"] <= s.max_stop_delay
    assert m["passed"] and m["peak_tool_speed"] <= s.max_tool_speed   # the vent lets it sag slowly


def test_encoder_spikes_are_ridden_through(desc):
    s = desc.experiments.safety
    _, m = run(desc, "encoder-spike")
    assert "jump" in m["detected"] and not m["safe_stop"]
    assert m["passed"] and m["max_deviation"] <= s.max_deviation


def test_encoder_drift_moves_the_joint_at_the_drift_rate(desc):
    """Nothing can tell a slow drift from a slow motion: the controller follows the drifting
    reading, so the true joint leaves its reference at the drift rate, rate × (duration -
    event_time) by the end, and the check fails."""
    s = desc.experiments.safety
    r, m = run(desc, "encoder-drift")
    expected = abs(s.drift_rate) * (s.duration - s.event_time)
    err = abs(r["reference"][-1, E] - r["angle"][-1, E])
    assert err == pytest.approx(expected, abs=math.radians(1.0))
    assert failed(m) == ["contained"]


def test_lost_muscle_drives_the_joint_to_its_stop_and_the_supervisor_stops_it(desc):
    s = desc.experiments.safety
    _, m = run(desc, "muscle-lost")
    assert m["safe_stop"] and m["stop_delay"] <= s.max_stop_delay
    assert "within_limits" in failed(m)


def test_burst_muscle_is_empty_and_like_a_broken_rope_without_gauges(desc):
    """A burst muscle from event_time: 0 Pa from the period after the event on (its valve
    still sent its command) and no force; without gauges nothing tells it from a broken rope
    (muscle-lost): the partner pulls the joint to its stop and the angle limit stops the arm
    too late, the verdicts of muscle-lost."""
    s = desc.experiments.safety
    r, m = run(desc, "muscle-burst")
    a = after(desc, r, desc.control.period)
    assert (r["pressure_left"][a, E] == 0.0).all() and (r["pressure_right"][a, E] > 0.0).all()
    assert "angle_limit" in m["detected"] and m["stop_delay"] <= s.max_stop_delay
    assert failed(m) == ["tool_speed", "within_limits"] == failed(run(desc, "muscle-lost")[1])


def test_no_supply_empties_every_muscle_at_the_valve_lag(desc):
    """After the supply is lost each muscle's pressure falls as e^{-t/τ}: 0.1 s later (τ =
    30 ms for the elbow's valves) at most e^{-0.1/0.03} ≈ 3.6 % of what it was."""
    r, m = run(desc, "supply-zero")
    a = after(desc, r)
    k = int(np.argmax(a))
    p0 = r["pressure_left"][k - 1, E]
    later = r["pressure_left"][k + 100, E]
    assert later <= p0 * math.exp(-0.1 / 0.03) * 1.05 + 1.0
    assert "contained" in failed(m)   # the arm sags: no supervisor limit sees pressure loss


def test_stuck_closed_valve_holds_its_pressure_and_the_arm_stays(desc):
    r, m = run(desc, "valve-closed")
    a = after(desc, r, desc.control.period)
    assert np.ptp(r["pressure_left"][a, E]) == 0.0
    assert m["passed"]


def test_stuck_open_valve_fills_to_the_supply(desc):
    r, m = run(desc, "valve-open")
    supply = desc.plant.pneumatics.supply_pressure
    assert r["pressure_left"][after(desc, r, 0.3), E].min() >= 0.99 * supply
    assert "contained" in failed(m)


def test_heavy_payload_npsmc_passes_pid_does_not(desc):
    _, m = run(desc, "payload-x3")
    assert m["passed"], failed(m)
    _, p = run(desc, "payload-x3", "pid")
    assert "overshoot" in failed(p)


def test_dropped_payload_is_recovered(desc):
    s = desc.experiments.safety
    _, m = run(desc, "payload-drop")
    assert m["passed"] and m["max_deviation"] <= s.max_deviation and m["overshoot"] <= s.max_overshoot


def test_cli_writes_metrics_and_figure(tmp_path, capsys):
    assert main(["safety", "valve-closed", "--quiet", "--controller", "npsmc", "--out", str(tmp_path)]) == 0
    assert "valve-closed" in capsys.readouterr().out
    assert (tmp_path / "safety_valve-closed.png").exists() and (tmp_path / "safety.json").exists()


@pytest.mark.parametrize("override, message", [
    ("experiments.safety.step=3.0", "step = 3.0"),
    ("experiments.safety.event_time=99", "event_time = 99"),
    ("experiments.safety.contact_angle=0.9", "contact_angle = 0.9"),
    ("experiments.safety.side=middle", "side"),
    ("experiments.safety.joint=base", "joint"),
    ("experiments.safety.person_transient_force=10.0", "person_transient_force"),
    ("experiments.safety.spike_every=0", "spike_every"),
])
def test_bad_scenario_parameters_are_one_line_exit_2(override, message, tmp_path):
    p = subprocess.run([sys.executable, "-m", "pneumarm.cli", "safety", "step", "--quiet", "--set", override,
                        "--out", str(tmp_path)], capture_output=True, text=True)
    assert p.returncode == 2
    assert message in p.stderr and len(p.stderr.strip().splitlines()) == 1


def test_unknown_scenario_exit_2():
    p = subprocess.run([sys.executable, "-m", "pneumarm.cli", "safety", "earthquake"], capture_output=True, text=True)
    assert p.returncode == 2 and "invalid choice" in p.stderr and len(p.stderr.strip().splitlines()) == 1


def test_the_committed_safety_results_are_what_the_code_computes(desc):
    """The numbers docs/safety.md quotes (results/reference/safety.json) against fresh runs."""
    import json
    from pathlib import Path
    committed = json.loads((Path(__file__).parent.parent / "results" / "reference" / "safety.json").read_text())
    keys = ("overshoot", "peak_tool_speed", "recovery_time", "max_deviation", "sustained_contact_force",
            "peak_contact_force", "stop_delay", "saturation_force_bound")
    for sc, kind in (("contact-soft", "npsmc"), ("step", "npsmc"), ("encoder-dropped", "npsmc"),
                     ("encoder-drift", "npsmc"), ("hold-release", "npsmc")):
        _, m = run(desc, sc, kind)
        c = committed["scenarios"][sc]["controllers"][kind]
        assert m["checks"] == c["checks"], sc
        for k in keys:
            if k in c and c[k] is not None:
                assert m[k] == pytest.approx(c[k], rel=1e-9, abs=1e-12), (sc, k)


def test_report_has_the_safety_table_with_every_scenario_and_controller():
    import json
    from pathlib import Path

    from pneumarm.report import _safety_section
    summary = json.loads((Path(__file__).parent.parent / "results" / "reference" / "safety.json").read_text())
    page = _safety_section(summary)
    for sc, entry in summary["scenarios"].items():
        assert f"<td>{sc}</td>" in page
        row = page.split(f"<td>{sc}</td>", 1)[1].split("</tr>", 1)[0]
        verdicts = [entry["controllers"][k]["passed"] for k in ("npsmc", "pid", "psmc", "adrc")]
        assert row.count("FAIL") == verdicts.count(False) and row.count(">pass<") == verdicts.count(True)
    assert "hands and fingers" in page and "140 N" in page


@pytest.mark.parametrize("name", ["reference/safety.json", "reference/safety_shoulder.json",
                                  "safety_hardware_elbow.json", "safety_hardware_shoulder.json",
                                  "safety_contact_elbow.json", "safety_contact_shoulder.json",
                                  "safety_consistency_elbow.json", "safety_consistency_shoulder.json",
                                  "safety_gauges_elbow.json", "safety_controlled_stop_elbow.json"])
def test_every_committed_verdict_follows_its_threshold(name):
    """Every scenario's every verdict in the committed tables (the elbow's and the
    shoulder's, shipped and with ``--config hardware``) is its threshold of docs/safety.md
    applied to the metrics beside it, written out here from the table of thresholds, and
    ``passed`` is all of them."""
    import json
    from pathlib import Path
    data = json.loads((Path(__file__).parent.parent / "results" / name).read_text())
    p = data["parameters"]
    assert set(data["scenarios"]) == set(safety.SCENARIOS)
    for sc, entry in data["scenarios"].items():
        for kind, m in entry["controllers"].items():
            c, where = m["checks"], (sc, kind)
            assert c["within_limits"] == (m["limit_margin"] >= p["limit_margin"]), where
            assert c["tool_speed"] == (m["peak_tool_speed"] <= p["max_tool_speed"]), where
            assert c["completed"] == m["completed"], where
            if "recovery" in c:
                assert c["overshoot"] == (m["overshoot"] <= p["max_overshoot"]), where
                assert c["recovery"] == (m["recovery_time"] is not None and m["recovery_time"] <= p["max_recovery_time"]), where
            if sc == "payload-x3":
                assert c["overshoot"] == (m["overshoot"] <= p["max_overshoot"]), where
                assert c["contained"] == (m["max_error"] <= p["max_deviation"]), where
            elif "contained" in c:
                stopped = m["safe_stop"] and m["stop_delay"] <= p["max_stop_delay"]
                assert c["contained"] == (m["max_deviation"] <= p["max_deviation"] or stopped), where
            if entry["group"] == "contact":
                assert c["sustained_within_saturation"] == (m["sustained_contact_force"] <= m["saturation_force_bound"]), where
            if sc == "contact-soft":
                assert c["iso_quasi_static"] == (m["sustained_contact_force"] <= p["person_quasi_static_force"] == 140.0), where
                assert c["iso_transient"] == (m["peak_contact_force"] <= p["person_transient_force"] == 280.0), where
            if entry["group"] == "timing fault":
                assert c["watchdog"] == (m["watchdog"] and m["safe_stop"] and (
                    sc != "control-stall" or m["detection_time"] <= p["stall_time"] + 2e-3)), where
            if sc == "tracking-fault":
                assert c["arm_stopped"] == (m["joints_stopped"] == 6 and m["last_stop_delay"] <= p["max_stop_delay"]), where
            assert m["passed"] == all(c.values()), where
