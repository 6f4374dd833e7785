"""The safety supervisor through the Python binding and in the arm's loop: hand-derived
ramps, vents and slew limits, arbitrary measurement sequences (hypothesis), runs that stop,
and the ``[safety]`` table's checks."""

import math
import subprocess
import sys
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pneumarm import description, models, plants
from pneumarm._core import JointController, Supervisor

T = 1e-3
P0, CAP = 3e5, 6e5     # the reference arm: 3 bar bias, 6 bar supply (every muscle rated 6 bar)
MODES = {"starting": 0, "running": 1, "holding": 2, "safe_stop": 3}


def settings_of(desc, **change):
    s = desc.safety
    kw = dict(velocity_limit=s.velocity_limit, angle_margin=s.angle_margin, pressure_slew_rate=s.pressure_slew_rate,
              voltage_slew_rate=s.voltage_slew_rate, watchdog_timeout=s.watchdog_factor * T, action=s.action,
              vent_rate=s.vent_rate, safe_pressure=s.safe_pressure, soft_start_time=s.soft_start_time,
              jump_limit=s.jump_limit, frozen_periods=s.frozen_periods, frozen_velocity=s.frozen_velocity,
              hold_periods=s.hold_periods, encoder_range=s.encoder_range)
    kw.update(change)
    return kw


def elbow(desc, **change):
    return Supervisor(models.joint_plant(desc, "elbow", desc.model), (-1.0, 1.0), **settings_of(desc, **change))


def base(desc, **change):
    return Supervisor(models.joint_plant(desc, "base", desc.model), (-3.0, 3.0), **settings_of(desc, **change))


def hold(n, angle=0.0):
    r = np.zeros((n, 3))
    r[:, 0] = angle
    return r


def pid(kp, limit):
    return JointController.pid(kp, 0.0, 0.0, 1e-3, T, -limit, limit)


def test_the_description_types_the_safety_table(desc):
    s = desc.safety
    assert (s.action, s.hold_periods, s.encoder_range) == ("vent", 5, (-math.pi, math.pi))
    assert desc.as_dict()["safety"]["velocity_limit"] == 25.0
    d = description.load(overrides=["safety.action=\"hold\"", "safety.vent_rate=5.0e4"])
    assert (d.safety.action, d.safety.vent_rate) == ("hold", 5.0e4)
    assert [models.supervisor(desc, n).is_pma for n in desc.names] == [False, True, True, True, True, True]


@pytest.mark.parametrize("override, message", [
    ("safety.velocity_limit=-1.0", "[safety] velocity_limit"),
    ("safety.action=\"brake\"", "must be one of hold, vent"),
    ("safety.vent_rate=1.0e9", "[safety] vent_rate"),
    ("safety.safe_pressure=4.0e5", "[safety] safe_pressure"),
    ("safety.soft_start_time=1.0e-4", "[safety] soft_start_time"),
    ("safety.encoder_range=[1.0, 0.0]", "min < max"),
    ("safety.watchdog_factor=1.0", "[safety] watchdog_factor"),
    ("safety.frozen_periods=0", "[safety] frozen_periods"),
    ("safety.nope=1", "unknown key"),
    ("safety.stop_from_valve_model=3", "[safety] stop_from_valve_model"),
    ("safety.contact_reaction=1", "[safety] contact_reaction"),
    ("safety.contact_error_threshold=0.0", "[safety] contact_error_threshold"),
    ("safety.contact_persistence=1.0e-4", "[safety] contact_persistence"),
    ("safety.contact_still_band=4.0", "[safety] contact_still_band"),
    ("safety.contact_lead=-0.1", "[safety] contact_lead"),
    ("safety.contact_rejoin_rate=0.0", "[safety] contact_rejoin_rate"),
    ("safety.contact_release_time=100.0", "[safety] contact_release_time"),
    ("safety.consistency_monitor=1", "[safety] consistency_monitor"),
    ("safety.consistency_threshold=0.0", "[safety] consistency_threshold"),
    ("safety.consistency_persistence=1.0e-4", "[safety] consistency_persistence"),
    ("safety.consistency_time_constant=4000.0", "[safety] consistency_time_constant"),
    ("safety.consistency_bandwidth=2000.0", "[safety] consistency_bandwidth"),
    ("safety.controlled_stop_time=-1.0", "[safety] controlled_stop_time"),
])
def test_bad_safety_settings_are_one_line_exit_2(override, message):
    p = subprocess.run([sys.executable, "-m", "pneumarm.cli", "describe", "--set", override],
                       capture_output=True, text=True)
    assert p.returncode == 2, p.stderr
    assert message in p.stderr and len(p.stderr.strip().splitlines()) == 1


def test_soft_start_by_hand(desc):
    """From vented muscles, P0 / soft_start_time = 3e5 / 2 s is 150 Pa per period: 2000
    periods of ramp (pressures 150 (k + 1) Pa, the controller waiting), then the controller
    from period 2000 on, ΔP = 1e5 · (0.1 - 0) = 1e4 Pa around P0."""
    sup = elbow(desc)
    assert sup.ramp_periods((0.0, 0.0)) == 2000 and sup.ramp_periods((P0, P0)) == 0
    n = 2100
    r = sup.run(pid(1e5, 3e5), hold(n, 0.1), np.zeros(n), np.arange(n) * T)
    k = np.arange(2000)
    assert np.allclose(r["output"][:2000, 0], 150.0 * (k + 1)) and np.array_equal(r["output"][:2000, 0], r["output"][:2000, 1])
    assert (r["mode"][:2000] == 0).all() and (r["mode"][2000:] == 1).all()
    assert np.allclose(r["output"][2000:], [P0 + 1e4, P0 - 1e4])
    assert r["transitions"] == [{"from": "starting", "to": "running", "reason": "ramp_done", "time": 2.0, "period": 2000}]


def test_hardware_preset_soft_starts_over_ten_seconds(desc):
    """``--config hardware`` changes the soft start and the vent rate alone: P0 / 10 s = 30 Pa per period, so
    vented muscles take 3e5 / 30 = 10000 periods to reach P0 (the shipped 2 s: 2000)."""
    hw = description.load("hardware")
    assert hw.safety.soft_start_time == 10.0
    assert hw.safety == replace(desc.safety, soft_start_time=10.0, vent_rate=2.0e4)
    assert hw.plant.canonical == desc.plant.canonical and hw.controllers == desc.controllers
    sup = models.supervisor(hw, "elbow")
    assert sup.ramp_periods((0.0, 0.0)) == 10000 and sup.ramp_periods((P0 - 30.0, P0)) == 1
    # A stop at P0 vents both muscles together at 2e4 Pa/s, 20 Pa per period: 2 bar down to
    # the safe 1 bar in 10000 periods (the shipped 1e5 Pa/s: 2000).
    n = 10100
    r = sup.run(pid(0.0, 3e5), hold(n), np.zeros(n), np.arange(n) * T, initial_pressures=(P0, P0), stop_at=10)
    stopped = r["mode"] == 3
    assert np.allclose(r["output"][stopped][:5, 0], P0 - 20.0 * np.arange(1, 6))
    assert ((r["output"][:, 0] > 1e5 + 1e-6) & stopped).sum() == 9999 and r["output"][-1, 0] == pytest.approx(1e5)


def test_a_stop_from_the_valve_model_holds_where_the_valves_got_by_hand(desc):
    """ΔP = 1e5 · 0.1 = 1e4 Pa from period 0; NaN readings from period 10 are held for 5
    periods, and period 15 stops. With the valves' 30 ms lag the muscles have then reached
    P0 ± 1e4 (1 - e^{-15 T / 30 ms}) (a first-order lag sampled each period), where hold
    blocks them; without the lag model hold blocks the command, P0 ± 1e4."""
    n = 40
    y = np.where(np.arange(n) < 10, 0.0, np.nan)
    t = np.arange(n) * T
    lagged = Supervisor(models.joint_plant(desc, "elbow", desc.model), (-1.0, 1.0), valve_lag=0.03,
                        **settings_of(desc, action="hold"))
    r = lagged.run(pid(1e5, 3e5), hold(n, 0.1), y, t, initial_pressures=(P0, P0))
    assert (r["mode"][15:] == 3).all() and (r["mode"][:15] != 3).all()
    reached = 1e4 * (1 - math.exp(-15 * T / 0.03))
    assert np.allclose(r["output"][15:], [P0 + reached, P0 - reached], rtol=0, atol=1e-6)
    plain = elbow(desc, action="hold").run(pid(1e5, 3e5), hold(n, 0.1), y, t, initial_pressures=(P0, P0))
    assert np.allclose(plain["output"][15:], [P0 + 1e4, P0 - 1e4], rtol=0, atol=1e-6)
    on = description.load(overrides=["safety.stop_from_valve_model=true"])
    assert on.safety.stop_from_valve_model and not desc.safety.stop_from_valve_model
    with pytest.raises(ValueError, match="valve time_constant"):
        Supervisor(models.joint_plant(desc, "base", desc.model), (-3.0, 3.0), valve_lag=0.03, **settings_of(desc))


def test_vent_and_hold_by_hand(desc):
    """A stop at period 10 with ΔP = 1.5e5 (4.5 and 1.5 bar): vent at 1e5 Pa/s (100 Pa per
    period) first brings the left muscle down to the right one (3 bar: 3000 periods), then
    both to the safe 1 bar (0.5 bar: 500 periods); never a pressure rise. Hold keeps 4.5 and
    1.5 bar. A reset soft-starts again from where vent left them."""
    n = 5000
    ctrl = pid(1.5e6, 3e5)
    y, t, ref = np.zeros(n), np.arange(n) * T, hold(n, 0.1)
    r = elbow(desc).run(ctrl, ref, y, t, initial_pressures=(P0, P0), stop_at=10)
    out = r["output"]
    assert np.allclose(out[9], [4.5e5, 1.5e5])
    assert r["transitions"][1] == {"from": "running", "to": "safe_stop", "reason": "commanded", "time": 10 * T, "period": 10}
    assert (np.diff(out[9:], axis=0) <= 1e-9).all() and (np.diff(out[9:], axis=0) >= -100.0 - 1e-9).all()
    assert np.allclose(out[10 + 3000 - 1], [1.5e5, 1.5e5]) and (out[10:3009, 1] == 1.5e5).all()
    assert np.allclose(out[10 + 3500 - 1], [1e5, 1e5]) and np.allclose(out[-1], [1e5, 1e5])
    assert (r["mode"][10:] == 3).all()
    held = elbow(desc, action="hold").run(ctrl, ref, y, t, initial_pressures=(P0, P0), stop_at=10)
    assert np.allclose(held["output"][9:], [4.5e5, 1.5e5])
    again = elbow(desc).run(ctrl, ref, y, t, initial_pressures=(P0, P0), stop_at=10, reset_at=3600)
    assert [e["reason"] for e in again["transitions"]] == ["ramp_done", "commanded", "reset", "ramp_done"]
    # From 1 bar to 3 bar at 150 Pa per period: 1334 periods, then the controller again.
    assert again["transitions"][-1]["period"] == 3600 + 1334


def test_the_motor_brakes_at_the_slew_rate(desc):
    """A motor's stop ramps the voltage to 0 V (the shorted armature brakes): 24 V at
    4e3 V/s is 4 V per period, 20, 16, ..., 0."""
    n = 20
    r = base(desc, voltage_slew_rate=4e3).run(pid(1e3, 24.0), hold(n, 1.0), np.zeros(n), np.arange(n) * T, stop_at=6)
    v = r["output"][:, 0]
    assert np.allclose(v[:6], [4.0, 8.0, 12.0, 16.0, 20.0, 24.0])
    assert np.allclose(v[6:12], [20.0, 16.0, 12.0, 8.0, 4.0, 0.0]) and (v[12:] == 0.0).all()


def test_each_fault_has_its_reason(desc):
    """One sequence per fault, through the binding: a spike (a jump past 0.05 rad) is ridden
    through, a NaN or a reading past π held, and stopped at the sixth in a row; a speed past
    25 rad/s (30 mrad in one period), a period late (1.6 ms > 1.5 ms) and the angle within
    0.02 rad of the 1 rad limit stop at once."""
    sup = elbow(desc)
    n = 40
    y, t = np.zeros(n), np.arange(n) * T

    def reasons(y=y, t=t):
        r = sup.run(pid(0.0, 3e5), hold(n), y, t, initial_pressures=(P0, P0))
        return [(e["to"], e["reason"], e["period"]) for e in r["transitions"][1:]]

    spike = y.copy()
    spike[5] = 0.2
    assert reasons(spike) == [("holding", "jump", 5), ("running", "recovered", 6)]
    nan = y.copy()
    nan[5:] = np.nan
    assert reasons(nan) == [("holding", "non_finite", 5), ("safe_stop", "non_finite", 10)]
    for value, reason, period in ((4.0, "out_of_range", 10), (0.03, "velocity_limit", 5)):
        bad = y.copy()
        bad[5:] = value
        assert reasons(bad)[-1][1:] == (reason, period)
    late = t.copy()
    late[7:] += 0.6e-3
    assert reasons(t=late) == [("safe_stop", "watchdog", 7)]
    # 13 mrad per period (13 rad/s) comes within the 0.02 rad margin of 1 rad at k = 76.
    m = 100
    r = sup.run(pid(0.0, 3e5), hold(m), np.arange(m) * 0.013, np.arange(m) * T, initial_pressures=(P0, P0))
    assert [(e["reason"], e["period"]) for e in r["transitions"][1:]] == [("angle_limit", 76)]


@settings(max_examples=60, deadline=None)
@given(ys=st.lists(st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.floats(-1.2, 1.2),
                             st.just(0.5)), min_size=1, max_size=200),
       kp=st.one_of(st.just(0.0), st.floats(0.0, 1e12)),
       start=st.tuples(st.floats(-1e6, 1e7), st.floats(-1e6, 1e7)),
       motor=st.booleans(), vent=st.booleans(), slew=st.sampled_from([1e6, 1e7, 5e8]))
def test_any_measurements_give_finite_bounded_slew_limited_commands(desc, ys, kp, start, motor, vent, slew):
    """Whatever the readings (NaN, infinities, huge jumps, stuck values) and the controller,
    every output is finite, within the actuator's range (0 to 6 bar per muscle; ±24 V),
    moves at most the slew rate times T per period from the last (the first from where the
    actuator was), and the mode is one of the four, SafeStop for good once reached."""
    n = len(ys)
    action = "vent" if vent else "hold"
    if motor:
        sup, limit, step = base(desc, action=action, voltage_slew_rate=slew / 1e4), 24.0, slew / 1e4 * T
    else:
        sup, limit, step = elbow(desc, action=action, pressure_slew_rate=slew), 3e5, slew * T
    r = sup.run(pid(kp, limit), hold(n, 0.3), np.array(ys, dtype=float), np.arange(n) * T, initial_pressures=start)
    out = r["output"]
    assert np.isfinite(out).all() and np.isfinite(r["command"]).all()
    if motor:
        assert (np.abs(out[:, 0]) <= 24.0).all() and (out[:, 1] == 0.0).all()
        first = np.zeros(2)
    else:
        assert (out >= 0.0).all() and (out <= CAP).all()
        first = np.clip(start, 0.0, CAP)
    moves = np.abs(np.diff(np.vstack([first, out]), axis=0))
    assert (moves <= step * (1 + 1e-12)).all()
    assert set(r["mode"].tolist()) <= {0, 1, 2, 3}
    stopped = np.flatnonzero(r["mode"] == 3)
    assert stopped.size == 0 or (r["mode"][stopped[0]:] == 3).all()


def test_a_run_that_hits_a_limit_is_not_stable(desc):
    """On the decoupled arm holding still, 60 N m on the elbow from period 500 on (far past
    its muscles) drives it past the speed or angle limit: the elbow's supervisor stops, every
    other joint follows one period later, the pairs vent at most 1 bar/s (the valve voltage
    of a 6 bar / 10 V valve: 1e5 Pa/s · T · 10 / 6e5 V per period) and never rise, and the
    run (not aborted on its error here) is reported as stopped by the supervisor, not stable."""
    n, names = 3000, list(desc.names)
    e = names.index("elbow")
    ref = np.zeros((n, len(names), 3))
    dist = np.zeros((n, len(names)))
    dist[500:, e] = 60.0
    r = plants.simulate(desc, "decoupled", "npsmc", ref, disturbance=dist, progress=False, abort_error=math.inf)
    first = r["safety"]["first_fault"]
    assert first["joint"] == "elbow" and first["to"] == "safe_stop" and first["reason"] in ("velocity_limit", "angle_limit")
    k = first["period"]
    assert k > 500 and not r["stable"] and "supervisor" in r["stopped"] and r["safety"]["safe_stop"]
    assert r["completed"] == n, "the run goes on under the safe action"
    mode = r["safety_mode"]
    assert (mode[:k] == MODES["running"]).all() and (mode[k:, e] == MODES["safe_stop"]).all()
    assert (mode[k + 1:] == MODES["safe_stop"]).all()
    others = [t for t in r["safety"]["transitions"] if t["reason"] == "arm_stop"]
    assert sorted(t["joint"] for t in others) == sorted(x for x in names if x != "elbow")
    assert {t["period"] for t in others} == {k + 1}
    pairs = [i for i, j in enumerate(desc.model.joints) if not j.is_motor]
    for side in ("voltage_left", "voltage_right"):
        dv = np.diff(r[side][k:, pairs], axis=0)
        assert (dv <= 1e-12).all() and (dv >= -1e5 * T * 10.0 / 6e5 - 1e-12).all()


def test_a_nominal_run_only_starts(desc):
    """At rest at P0 every supervisor goes to running in period 0 and stays."""
    n = 500
    r = plants.simulate(desc, "decoupled", "pid", np.zeros((n, len(desc.names), 3)), progress=False)
    assert r["stable"] and r["safety"]["first_fault"] is None and not r["safety"]["safe_stop"]
    assert [(t["joint"], t["period"], t["reason"]) for t in r["safety"]["transitions"]] == [(j, 0, "ramp_done") for j in desc.names]
    assert (r["safety_mode"] == MODES["running"]).all()
