"""Safety beyond one joint and one clock (docs/safety.md, "Timing faults" and "Beyond one
joint"): the watchdog reaching the safe action on the MuJoCo arm after a stalled or jittering
control loop, the whole arm stopping when one joint faults while it tracks its path, and the
60° step and a lost muscle on the shoulder, which carries the arm's gravity load. Thresholds
are asserted as docs/safety.md records them; the truths are worked out by hand from the
settings (T = 1 ms, a 1.5 ms watchdog, 5 bad readings ridden through)."""

import numpy as np
import pytest

from pneumarm import description
from pneumarm.experiments import safety

CONTROLLERS = ("npsmc", "pid", "psmc", "adrc")
_RUNS: dict = {}


def run(scenario, kind="npsmc", *overrides):
    """One scenario run and its metrics on the reference arm with ``overrides`` (``--set``)."""
    key = (scenario, kind, overrides)
    if key not in _RUNS:
        desc = description.load(None, list(overrides))
        r = safety.simulate(desc, scenario, kind)
        _RUNS[key] = (desc, r, safety.metrics(desc, scenario, r))
    return _RUNS[key]


def failed(m):
    return sorted(c for c, ok in m["checks"].items() if not ok)


def stops(r):
    """Every transition into safe_stop: (joint, reason, loop time: scenario time + origin)."""
    return [(x["joint"], x["reason"], x["time"]) for x in r["safety"]["transitions"] if x["to"] == "safe_stop"]


@pytest.mark.parametrize("kind", CONTROLLERS)
def test_a_stalled_loop_is_stopped_by_the_watchdog_when_it_comes_back(kind):
    """The loop stalls for stall_time = 10 ms from event_time: those 10 periods send nothing
    new (every joint's command stays as the last period before left it; the muscles' pressures
    still follow their valves), and
    the first period after reads a clock 11 ms after the last step, past the 1.5 ms watchdog:
    every joint goes to safe_stop for the watchdog in that period, 10 ms after the event."""
    desc, r, m = run("control-stall", kind)
    s, T = desc.experiments.safety, desc.control.period
    k = int(np.argmax(r["time"] >= s.event_time - 1e-9))
    n = int(round(s.stall_time / T))
    assert (r["command"][k:k + n] == r["command"][k - 1]).all()
    assert (r["command"][k - 20:k - 1] != r["command"][k - 19:k]).any()   # it was moving before
    assert m["passed"] and m["watchdog"] and m["detection_time"] == pytest.approx(s.stall_time, abs=1e-9)
    got = stops(r)
    assert sorted(j for j, _, _ in got) == sorted(desc.names)
    t0 = safety.origin(desc) + s.event_time + s.stall_time
    assert all(reason == "watchdog" and t == pytest.approx(t0, abs=1e-9) for _, reason, t in got)


def test_jitter_within_the_watchdog_is_ridden_through_beyond_it_stops_the_arm():
    """Two clock readings lie at most T + 2a apart. a = 0.2 ms: at most 1.4 ms, inside the
    1.5 ms watchdog, so nothing stops and the arm tracks as without jitter (the check fails
    only because no watchdog fired). The shipped a = 0.4 ms (up to 1.8 ms): the watchdog
    stops every joint."""
    _, _, calm = run("control-jitter", "npsmc", "experiments.safety.jitter_amplitude=0.0002")
    assert not calm["safe_stop"] and calm["detected"] is None
    assert failed(calm) == ["watchdog"] and calm["max_deviation"] <= 0.01
    desc, r, m = run("control-jitter", "npsmc")
    assert m["passed"] and m["watchdog"] and m["joints_stopped"] == len(desc.names)
    assert 0.0 < m["detection_time"] < desc.experiments.safety.duration - desc.experiments.safety.event_time


@pytest.mark.parametrize("kind", CONTROLLERS)
def test_one_joint_lost_while_tracking_stops_the_whole_arm_within_limits(kind):
    """The arm tracks the tracking experiment's path; the elbow's encoder is lost at
    event_time. Its supervisor holds for hold_periods = 5 readings and stops at the 6th,
    5 ms after the first NaN; every other joint stops the period after (arm_stop), 6 ms; no
    joint comes within limit_margin of its limits; the tool moves slower than 0.25 m/s."""
    desc, r, m = run("tracking-fault", kind)
    s, T = desc.experiments.safety, desc.control.period
    assert m["passed"], failed(m)
    t0 = safety.origin(desc) + s.event_time
    got = {j: (reason, t - t0) for j, reason, t in stops(r)}
    assert set(got) == set(desc.names)
    assert got[s.joint] == ("non_finite", pytest.approx(5 * T, abs=1e-9))
    for j in desc.names:
        if j != s.joint:
            assert got[j] == ("arm_stop", pytest.approx(6 * T, abs=1e-9)), j
    assert m["limit_margin"] >= s.limit_margin and m["peak_tool_speed"] <= s.max_tool_speed
    # The reference is the tracking path: every joint moves before the fault.
    before = (r["time"] >= 0) & (r["time"] < s.event_time)
    assert (np.ptp(r["reference"][before], axis=0) > 0).sum() >= 3


SHOULDER = "experiments.safety.joint=shoulder"


def test_shoulder_step_proxy_controllers_do_not_ring_pid_and_adrc_do():
    """The 60° step on the shoulder, which lifts the whole arm: PSMC recovers within 1° in
    under 2 s with less than 2° overshoot, NPSMC overshoots by a little more than 2° and does
    not settle within 1° in the run (the arm's gravity load changes by the step, its b0 is the
    start pose's), PID and ADRC overshoot by tens of degrees. Every one moves the tool far
    past 0.25 m/s: the shoulder's lever is the whole arm. No joint reaches its limits."""
    desc, _, psmc = run("step", "psmc", SHOULDER)
    s = desc.experiments.safety
    assert failed(psmc) == ["tool_speed"] and psmc["overshoot"] <= s.max_overshoot
    _, _, npsmc = run("step", "npsmc", SHOULDER)
    assert failed(npsmc) == ["overshoot", "recovery", "tool_speed"]
    assert s.max_overshoot < npsmc["overshoot"] < 2 * s.max_overshoot
    for kind in ("pid", "adrc"):
        _, _, m = run("step", kind, SHOULDER)
        assert m["overshoot"] > 10 * s.max_overshoot, kind
    for kind in CONTROLLERS:
        m = run("step", kind, SHOULDER)[2]
        assert m["checks"]["within_limits"] and m["peak_tool_speed"] > s.max_tool_speed, kind


def test_shoulder_lost_muscle_sags_under_the_arms_weight_unseen_by_the_supervisor():
    """The shoulder's left muscle loses its force at event_time: what is left of the pair
    cannot hold the arm's weight, the shoulder leaves its reference by more than 5° for every
    controller, and no supervisor check sees it (no pressure sensor; the speed and angle stay
    inside their limits), so the check fails: the pressure plausibility check and the hold
    action are what this needs (docs/safety.md)."""
    for kind in CONTROLLERS:
        desc, _, m = run("muscle-lost", kind, SHOULDER)
        assert failed(m) == ["contained", "tool_speed"], kind
        assert m["max_deviation"] > desc.experiments.safety.max_deviation and not m["safe_stop"]
        assert m["checks"]["within_limits"]


def test_bad_timing_settings_are_one_line_exit_2(tmp_path):
    import subprocess
    import sys
    for override, name in (("experiments.safety.stall_time=0", "stall_time"),
                           ("experiments.safety.stall_time=5", "stall_time"),
                           ("experiments.safety.jitter_amplitude=-1e-3", "jitter_amplitude")):
        p = subprocess.run([sys.executable, "-m", "pneumarm.cli", "safety", "control-stall", "--quiet", "--set", override,
                            "--out", str(tmp_path)], capture_output=True, text=True)
        assert p.returncode == 2 and name in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr


def test_an_arm_stopped_before_the_stall_fails_the_watchdog_check_without_error():
    """A 3 rad/s speed limit stops the arm in its violent start from hanging (the approach moves
    the base faster than that), long before the stall: nothing is detected after the event, so
    the watchdog check fails (and the metrics are still computed)."""
    desc, r, m = run("control-stall", "npsmc", "safety.velocity_limit=3.0")
    assert m["detected"] is None and m["detection_time"] is None
    assert not m["checks"]["watchdog"]
    assert stops(r)[0][1] == "velocity_limit" and stops(r)[0][2] < safety.origin(desc)


def test_the_observer_anti_windup_option_reaches_the_leso_controllers_and_not_the_runtime():
    """Off (the shipped value) the controllers' arguments are the paper's, without the key;
    on, NPSMC and ADRC get it and build; the runtime, whose controllers have no such option,
    refuses it with one line naming the key."""
    from pneumarm import models, runtime
    off = description.load()
    assert "observer_anti_windup" not in models.controller_args(off, "npsmc", "elbow", True)
    on = description.load(None, ["controllers.observer_anti_windup=true"])
    for kind in ("npsmc", "adrc"):
        assert models.controller_args(on, kind, "elbow", True)["observer_anti_windup"] is True
        models.controller(on, kind, "elbow", coupled=True)
    assert "observer_anti_windup" not in models.controller_args(on, "pid", "elbow", True)
    with pytest.raises(description.DescriptionError, match=r"\[controllers\] observer_anti_windup = true"):
        runtime.joint_spec(on, "npsmc", False)
