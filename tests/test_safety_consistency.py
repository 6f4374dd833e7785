"""The model-consistency monitor and the controlled stop (``[safety] consistency_*`` and
``controlled_stop_time``; ``safety/consistency.rs``, ``docs/safety.md``): the settings reach the
core and the runtime's spec, the scenarios the monitor fixes pass, whatever the controller (the
supervisor's own observer), and the paths it must never trip on (Table 2, the set-point steps,
the 60° step, three times the payload, the approach of every scenario) are exactly what they
are without it."""

import json
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pneumarm import description, models, runtime
from pneumarm.description import apply_overrides
from pneumarm._core import Supervisor
from pneumarm.experiments import safety, setpoint, tracking
from test_safety import settings_of

REFERENCE = Path(__file__).parent.parent / "results" / "reference"
ON = ["safety.consistency_monitor=true"]


def test_shipped_off_and_built_from_the_description():
    desc = description.load()
    assert not desc.safety.consistency_monitor and desc.safety.controlled_stop_time == 0.0
    assert models.consistency_monitor(desc, "elbow") is None
    spec = runtime.safety_spec(desc)
    assert "consistency" not in spec and spec["controlled_stop_time"] == 0.0
    on = description.load(overrides=ON + ["safety.consistency_threshold=0.4", "safety.controlled_stop_time=0.25"])
    b, threshold, persistence, time_constant, bandwidth, lag, delay, stiffness, damping = models.consistency_monitor(on, "elbow")
    assert (threshold, persistence, time_constant, bandwidth) == (0.4, 0.06, 3.0, 50.0)
    assert b == models.nominal_input_gain(on, "elbow", coupled=True) > 0.0
    # The elbow's model valves (30 ms, 5 ms: defaults.toml) and the pair's own spring; no damping.
    e = on.model.joint("elbow")
    assert (lag, delay) == (e.left.valve.time_constant, e.left.valve.transport_delay) == (0.03, 0.005)
    assert stiffness > 0.0 and damping == 0.0
    # The base motor: no valves, no spring; its back-EMF over the apparent inertia is b N k_t.
    m = on.model.joint("base")
    _, _, _, _, _, lag, delay, stiffness, damping = models.consistency_monitor(on, "base")
    b = models.nominal_input_gain(on, "base", coupled=True)
    assert (lag, delay, stiffness) == (0.0, 0.0, 0.0) and damping >= b * m.gear_ratio * m.torque_constant > 0.0
    spec = runtime.safety_spec(on)
    assert spec["controlled_stop_time"] == 0.25
    c = spec["consistency"]
    assert c["threshold"] == 0.4 and c["bandwidth"] == 50.0
    assert all(len(c[k]) == len(on.names) for k in ("input_gains", "input_lags", "input_delays", "stiffnesses", "dampings"))
    models.supervisors(on)   # the core accepts them for every joint, pair and motor


def _run(overrides: list[str], scenario: str, controller: str) -> dict:
    desc = description.load(overrides=overrides)
    return safety.metrics(desc, scenario, safety.simulate(desc, scenario, controller))


def _npsmc(overrides: list[str], scenario: str) -> dict:
    return _run(overrides, scenario, "npsmc")


@pytest.mark.parametrize("controller", ["npsmc", "pid", "adrc"])
def test_half_the_supply_is_found_and_the_arm_stopped_within_the_thresholds(controller):
    """Without gauges nothing found the half supply and the shoulder sagged past 5°
    (`contained` failed, results/reference/safety.json); the monitor finds it at the
    shoulder (F̂ of the supervisor's observer leaves its baseline by more than 0.5 b U for
    60 ms), under PID as under NPSMC and ADRC, and the arm stops in that period: every
    threshold of the scenario holds."""
    m = _run(ON, "supply-half", controller)
    assert m["detected"] == "shoulder: running -> safe_stop (consistency)"
    assert 0.06 < m["detection_time"] < 0.5 and m["stop_delay"] == 0.0
    assert m["passed"], m["checks"]


@pytest.mark.parametrize("controller", ["npsmc", "psmc", "adrc"])
def test_a_burst_muscle_is_found_before_the_angle_limit(controller):
    """Without the monitor the angle limit stopped the arm 0.239 s after the burst (the
    committed table); the monitor finds it first, within the observer's 53 ms and the 60 ms
    persistence plus the valves' lag: before 0.239 s, reason consistency, the stop in the
    period after. (The elbow still reaches its stop: nothing on a pair opposes the healthy
    muscle but venting it, `docs/safety.md`.)"""
    committed = json.loads((REFERENCE / "safety.json").read_text())["scenarios"]["muscle-burst"]["controllers"][controller]
    m = _run(ON, "muscle-burst", controller)
    assert m["detected"] == "elbow: running -> safe_stop (consistency)"
    assert 0.113 < m["detection_time"] < committed["detection_time"] and m["stop_delay"] == 0.0


def test_adrc_no_longer_stops_on_the_approach():
    """With the controller's own F̂ the monitor stopped ADRC during every approach (0 passes,
    results/safety_consistency_elbow.json of session 9); with the supervisor's observer ADRC's
    stuck-closed valve and dropped payload pass as without the monitor, nothing detected before
    the event."""
    for scenario in ("valve-closed", "payload-drop"):
        m = _run(ON, scenario, "adrc")
        assert m["passed"] and m["detected"] is None, (scenario, m["checks"], m["detected"])
        assert max(m["consistency_peak"].values()) < 1.0


def test_a_lost_supply_is_found_before_the_arm_leaves_its_reference():
    m = _npsmc(ON, "supply-zero")
    assert m["detected"].endswith("(consistency)") and m["detection_time"] < 0.5
    assert m["checks"]["contained"]


@pytest.mark.parametrize("scenario", ["step", "payload-x3"])
def test_the_60_degree_step_and_three_times_the_payload_never_trip(scenario):
    """Nothing detected, and every metric is the committed table's (the monitor only reads)."""
    m = _npsmc(ON, scenario)
    committed = json.loads((REFERENCE / "safety.json").read_text())["scenarios"][scenario]["controllers"]["npsmc"]
    assert m["detected"] is None and not m["safe_stop"]
    for key in ("peak_tool_speed", "limit_margin", "overshoot", "max_error", "recovery_time"):
        if key in committed:
            assert m[key] == pytest.approx(committed[key], rel=1e-9), key


def test_table2_and_the_setpoint_steps_are_unchanged_with_the_monitor_on(tmp_path):
    """NPSMC's Table 2 and both set-point steps (15° and the large one) with the monitor on
    are the committed numbers: it never trips on the nominal path."""
    desc = description.load(overrides=ON)
    committed = json.loads((REFERENCE / "table2.json").read_text())["controllers"]["npsmc"]
    now = tracking.run(desc, ["npsmc"], tmp_path, plant="mujoco", progress=False, render=False)["controllers"]["npsmc"]
    for point in ("end_effector", "tool"):
        assert now[point]["max_error_mm"] == pytest.approx(committed[point]["max_error_mm"], rel=1e-9)
    for name, large in (("setpoint_metrics.json", False), ("setpoint_large_metrics.json", True)):
        d = desc if not large else apply_overrides(desc, [f"experiments.setpoint.high={setpoint.large_high(desc)!r}"])
        got = setpoint.run(d, ["npsmc"], tmp_path, progress=False)["controllers"]["npsmc"]
        want = json.loads((REFERENCE / name).read_text())["controllers"]["npsmc"]
        for key in ("overshoot_percent", "peak_velocity_deg_s", "settling_time_s"):
            assert got[key] == pytest.approx(want[key], rel=1e-9), (name, key)
        assert got["completed"]


def test_with_gauges_the_controlled_stop_keeps_a_stuck_open_valve_off_its_stop():
    """With gauges the pressure check finds the stuck-open valve within 20 ms; venting at once
    lets the stuck muscle pull the elbow into its stop (`within_limits` fails); a controlled
    stop of 0.5 s (the elbow's loop holding the stop's angle, then the vent) keeps it more than
    `limit_margin` inside its limits."""
    gauges = ["pressure_sensor.present=true"]
    vent = _npsmc(gauges, "valve-open")
    held = _npsmc(gauges + ["safety.controlled_stop_time=0.5"], "valve-open")
    for m in (vent, held):
        assert m["detected"] == "elbow: running -> safe_stop (pressure)" and m["detection_time"] < 0.02
    assert not vent["checks"]["within_limits"]
    assert held["checks"]["within_limits"] and held["limit_margin"] > 0.1


def test_the_committed_pass_counts_are_the_tables():
    """results/safety_pass_counts.json (quoted by docs/safety.md) counts each table's passes."""
    root = Path(__file__).parent.parent / "results"
    tables = json.loads((root / "safety_pass_counts.json").read_text())["tables"]
    for name, by_kind in tables.items():
        path = root / (name.replace("reference_", "reference/", 1) + ".json")
        scenarios = json.loads(path.read_text())["scenarios"].values()
        for kind, count in by_kind.items():
            assert count == [e["controllers"][kind]["passed"] for e in scenarios].count(True), (name, kind)


@settings(deadline=None, max_examples=40)
@given(st.lists(st.one_of(st.floats(-1.2, 1.2), st.just(float("nan")), st.just(float("inf")), st.just(0.0)),
                min_size=1, max_size=400),
       st.floats(-0.9, 0.9), st.floats(1e-3, 1.0), st.floats(0.0, 0.2))
def test_any_readings_with_the_monitor_and_a_controlled_stop_keep_the_command_bounded(desc, ys, target, threshold, stop):
    """Arbitrary readings (NaN, infinities, stuck, jumps) with NPSMC, the supervisor's own
    observer on them (the elbow's valves and spring), a monitor tight enough to trip after 3 ms
    and any controlled stop: every
    output finite, within [0, 6 bar], never more than the slew step (1e8 Pa/s · T) from the
    last."""
    T = desc.control.period
    n = len(ys)
    r = np.zeros((n, 3))
    r[:, 0] = target
    sup = Supervisor(models.joint_plant(desc, "elbow", desc.model), (-1.0, 1.0),
                     consistency=(0.005, threshold, 3 * T, 1.0, 50.0, 0.03, 0.005, 1000.0, 0.0), controlled_stop=stop,
                     **settings_of(desc, pressure_slew_rate=1e8, vent_rate=1e5))
    out = sup.run(models.controller(desc, "npsmc", "elbow", coupled=True), r, np.array(ys), np.arange(n) * T,
                  initial_pressures=(3e5, 3e5))
    p = out["output"]
    assert np.isfinite(p).all() and (p >= 0).all() and (p <= 6e5).all()
    steps = np.abs(np.diff(np.vstack([[3e5, 3e5], p]), axis=0))
    assert (steps <= 1e8 * T * (1 + 1e-12)).all()
