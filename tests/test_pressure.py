"""Pressure gauges, the inner pressure loop and the supervisor's pressure-plausibility check
(issues 10 and 11) through the description, the bindings and the experiments. The analytic
cases (first-order closed loop, anti-windup, the check's timing) are the core's own tests
(`control/pressure_loop.rs`, `safety/pressure_check.rs`, `sim/arm.rs`); here the truths are
hand-derived steady states and the valve's lag."""

import math
import subprocess
import sys

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pneumarm import description, models, plants
from pneumarm._core import PressureCheck, PressureLoop, PressureSensor, Valve
from pneumarm.experiments import safety

GAUGES = ["pressure_sensor.present=true"]
LOOP = GAUGES + ["controllers.pressure_loop.enabled=true"]
E = 2   # the elbow's column in the reference arm's logs


def test_gauges_are_absent_by_default_and_typed_when_present(desc):
    assert desc.model.pressure_sensor is None and desc.plant.pressure_sensor is None
    assert not desc.controllers.pressure_loop.enabled
    assert not models.pma_plant(desc, "elbow").has_pressure_sensors
    d = description.load(overrides=GAUGES + ["plant.pressure_sensor.noise_std=2000.0"])
    g = d.model.pressure_sensor
    assert (g.range, g.noise_std, g.resolution, g.time_constant) == (1.0e6, 500.0, 244.0, 0.001)
    assert d.plant.pressure_sensor.noise_std == 2000.0   # the plant's own gauges are noisier
    assert models.pma_plant(d, "elbow").has_pressure_sensors


@pytest.mark.parametrize("override, key", [
    ("pressure_sensor.noise_std=-1.0", "pressure_sensor.noise_std"),
    ("pressure_sensor.resolution=2e6", "pressure_sensor.resolution"),
    ("pressure_sensor.range=0.0", "pressure_sensor.range"),
    ("pressure_sensor.time_constant=20.0", "pressure_sensor.time_constant"),
    ("pressure_sensor.present=1", "pressure_sensor.present"),
    ("controllers.pressure_loop.time_constant=0.0", "controllers.pressure_loop.time_constant"),
    ("safety.pressure_tolerance=0.0", "safety.pressure_tolerance"),
])
def test_bad_settings_name_their_key(override, key):
    table, name = key.rsplit(".", 1)
    with pytest.raises(description.DescriptionError, match=rf"\[{table}\] {name} = "):
        description.load(overrides=GAUGES + [override])


def test_pressure_loop_without_sensors_is_one_line_exit_2():
    for extra in ([], ["--set", "plant.pressure_sensor.present=false", "--set", "pressure_sensor.present=true"]):
        p = subprocess.run([sys.executable, "-m", "pneumarm.cli", "describe", "--set", "controllers.pressure_loop.enabled=true",
                            *extra], capture_output=True, text=True)
        assert p.returncode == 2, p.stderr
        lines = p.stderr.strip().splitlines()
        assert len(lines) == 1 and "[controllers.pressure_loop] enabled = true" in lines[0], lines
        assert "needs pressure sensors" in lines[0], lines
        assert "Traceback" not in p.stderr


def _setpoint(desc, seconds=3.0, angle=0.2):
    n = int(seconds / desc.control.period)
    ref = np.zeros((n, 3))
    ref[:, 0] = angle * np.minimum(np.arange(n) / 500.0, 1.0)
    return plants.simulate_joint(desc, "elbow", "npsmc", ref, np.zeros(n), seed=3)


def test_noiseless_gauges_read_the_muscle_pressure_one_period_late(desc):
    """Without noise, steps or lag, the gauge at period k reads the muscle pressure at the
    end of period k - 1 (the valve's pressure logged with that period)."""
    d = description.apply_overrides(desc, GAUGES + ["pressure_sensor.noise_std=0.0", "pressure_sensor.resolution=0.0",
                                                    "pressure_sensor.time_constant=0.0"])
    r = _setpoint(d, 1.0)
    assert np.array_equal(r["gauge_left"][1:], r["pressure_left"][:-1])
    assert np.array_equal(r["gauge_right"][1:], r["pressure_right"][:-1])
    assert np.isnan(_setpoint(desc, 0.1)["gauge_left"]).all(), "no gauges: NaN"


def test_gauge_noise_has_its_standard_deviation(desc):
    """Gauge minus the lag-free muscle pressure of the period before, at rest at P0 (the
    loop off, so nothing follows the noise): standard deviation σ = 2 kPa within 5 %
    (resolution and lag off)."""
    d = description.apply_overrides(desc, GAUGES + ["pressure_sensor.noise_std=2000.0", "pressure_sensor.resolution=0.0",
                                                    "pressure_sensor.time_constant=0.0"])
    r = _setpoint(d, 2.0, angle=0.0)
    e = r["gauge_left"][1:] - r["pressure_left"][:-1]
    assert abs(np.std(e) - 2000.0) < 100.0


def test_loop_gains_are_the_pole_cancelling_design():
    """K_c = (1 - e^{-T/τ_c}) / ((1 - e^{-T/τ_v}) P_fs / V_max), written out: 30 ms valve,
    15 ms loop, 1 ms period, 6 bar at 10 V."""
    loop = PressureLoop(Valve(6e5, 10.0, 0.03, 0.005), 0.015, 1e-3)
    g, b = 1 - math.exp(-1 / 15), 1 - math.exp(-1 / 30)
    assert loop.kp == pytest.approx(g / (b * 6e4), rel=1e-12)
    assert loop.integral_step == pytest.approx(g / 6e4, rel=1e-12)
    with pytest.raises(ValueError, match="time_constant"):
        PressureLoop(Valve(6e5, 10.0, 0.03, 0.005), 1e-4, 1e-3)
    with pytest.raises(ValueError, match="noise_std"):
        PressureSensor(1e6, -1.0, 0.0, 0.0)


def test_check_refuses_a_bad_band(desc):
    d = description.apply_overrides(desc, GAUGES)
    with pytest.raises(ValueError, match="pressure_persistence"):
        PressureCheck(models.pma_plant(d, "elbow", d.model), 3e4, 1e-4)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.sampled_from([math.nan, math.inf, -math.inf, 0.0, 3e5, 1e300, -1e300, 6e5, 2.9e5]),
                          st.floats(0.0, 6e5)), min_size=1, max_size=60))
def test_the_loop_never_passes_a_bad_gauge_to_a_valve(samples):
    """Any gauge sequence (NaN, infinities, huge jumps, stuck values) against any set-points
    in the valve's range: every voltage is finite and within [0, 10] V, and a bad reading
    gives the valve's own voltage for the set-point (P / 6 bar × 10 V) and leaves nothing
    behind: the next good period's voltage is the one it would have been without it."""
    loop = PressureLoop(Valve(6e5, 10.0, 0.03, 0.005), 0.015, 1e-3)
    readings = [y for y, _ in samples]
    setpoints = [r for _, r in samples]
    v = loop.run(setpoints, readings, 3e5)
    assert all(math.isfinite(x) and 0.0 <= x <= 10.0 for x in v)
    good = [k for k, y in enumerate(readings) if math.isfinite(y)]
    for k, y in enumerate(readings):
        if not math.isfinite(y):
            assert v[k] == pytest.approx(setpoints[k] / 6e5 * 10.0, abs=1e-12)
    clean = loop.run([setpoints[k] for k in good], [readings[k] for k in good], 3e5)
    assert [v[k] for k in good] == clean


_RUNS: dict = {}


def scenario(desc, name):
    if name not in _RUNS:
        d = description.apply_overrides(desc, GAUGES)
        r = safety.simulate(d, name, "npsmc")
        _RUNS[name] = (d, r, safety.metrics(d, name, r))
    return _RUNS[name]


@pytest.mark.parametrize("name", ["supply-zero", "supply-half", "valve-open", "muscle-burst"])
def test_with_gauges_actuator_faults_are_detected_and_stopped_within_20_ms(desc, name):
    """With the reference arm's gauges the supervisor's pressure check finds the fallen
    supply and the valve stuck open (reason ``pressure``) within 0.1 s of the fault, and the
    joint reaches safe_stop in the period it is found (max_stop_delay 20 ms)."""
    d, r, m = scenario(desc, name)
    first = r["safety"]["first_fault"]
    assert first is not None and first["reason"] == "pressure", first
    assert 0.0 <= m["detection_time"] <= 0.1
    assert m["safe_stop"] and m["stop_delay"] <= d.experiments.safety.max_stop_delay


def test_with_gauges_a_burst_muscle_is_found_and_a_stop_from_the_valve_model_is_gentler(desc):
    """The burst (left) muscle's gauge reads 0 at once: the check stops the elbow
    pressure_persistence (10 ms) after the burst, and the arm with it. A stop from the last
    commands completes the swings of ΔP the controllers had only begun (the fault shakes the
    arm, and the valves lag 30 ms behind): the arm's joints then move faster than 30 rad/s. With
    ``stop_from_valve_model`` the stop starts where the valves had got and the arm moves less
    than half as fast; the elbow still strikes its stop in both (nothing opposes its healthy
    muscle), so within_limits fails."""
    d, r, m = scenario(desc, "muscle-burst")
    assert "pressure" in m["detected"]
    assert m["detection_time"] == pytest.approx(d.safety.pressure_persistence, abs=d.control.period + 1e-9)
    dm = description.apply_overrides(d, ["safety.stop_from_valve_model=true"])
    rm = safety.simulate(dm, "muscle-burst", "npsmc")
    mm = safety.metrics(dm, "muscle-burst", rm)
    assert mm["detection_time"] == m["detection_time"] and mm["safe_stop"]

    def speed(run):
        return np.abs(run["velocity"][run["time"] >= d.experiments.safety.event_time]).max()

    assert speed(r) > 30.0 and speed(rm) < 0.5 * speed(r)
    assert not m["checks"]["within_limits"] and not mm["checks"]["within_limits"]
    assert m["limit_margin"] < mm["limit_margin"] < 0.0


def test_with_gauges_nothing_trips_on_a_healthy_run(desc):
    """The same arm, no fault (the payload scenario's nominal twin: the step): no pressure stop."""
    _, r, _ = scenario(desc, "step")
    reasons = {t["reason"] for t in r["safety"]["transitions"]}
    assert "pressure" not in reasons, reasons
