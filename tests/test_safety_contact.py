"""The supervisor's contact reaction (``[safety] contact_*``, ``safety/contact.rs``,
docs/safety.md "The contact reaction"): its settings, a held joint by hand through the
binding, arbitrary readings (hypothesis), and the contact scenarios it mends, with their
thresholds asserted."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pneumarm import description, models
from pneumarm._core import JointController, Supervisor
from pneumarm.experiments import safety
from test_safety import settings_of

T = 1e-3
P0 = 3e5
#: (error_threshold, persistence, still_band, lead, rejoin_rate, release_time): the shipped values.
SHIPPED = (0.1, 0.1, 0.02, 0.02, 0.5, 0.2)


def elbow(desc, contact=SHIPPED, **change):
    return Supervisor(models.joint_plant(desc, "elbow", desc.model), (-1.0, 1.0), contact=contact,
                      **settings_of(desc, **change))


def proportional(kp, limit=3e5):
    return JointController.pid(kp, 0.0, 0.0, 1e-3, T, -limit, limit)


def test_the_reaction_is_off_by_default_and_typed(desc):
    s = desc.safety
    assert not s.contact_reaction and models.contact_reaction(desc) is None
    assert (s.contact_error_threshold, s.contact_persistence, s.contact_still_band, s.contact_lead,
            s.contact_rejoin_rate, s.contact_release_time) == SHIPPED
    on = description.load(overrides=["safety.contact_reaction=true", "safety.contact_lead=0.05"])
    assert models.contact_reaction(on) == (0.1, 0.1, 0.02, 0.05, 0.5, 0.2)


def test_the_binding_refuses_a_bad_reaction_by_name(desc):
    with pytest.raises(ValueError, match="contact_lead"):
        elbow(desc, contact=(0.1, 0.1, 0.02, 0.0, 0.5, 0.2))


def test_a_held_joint_trips_after_exactly_the_persistence_and_yields_without_a_jump(desc):
    """A proportional controller (1e6 Pa/rad, ±3 bar) holds a reading of 0 against a
    reference of 0.3 rad: ΔP = 3e5 (saturated) from period 0, the first running period. The
    100th period of the error beyond 0.1 rad (period 99) trips: the controller restarts and
    sees a hold at the reading (seen reference 0), the command stays 3e5 by the offset, which
    falls by 3e5 / 200 periods = 1500 Pa a period, while the seen reference moves on by
    0.5 rad/s · T = 5e-4 rad a period up to the lead, 0.02 rad ahead of the held joint (40
    periods): ΔP = 3e5 - 1500 k + 1e6 · min(5e-4 k, 0.02). Without the reaction ΔP stays at
    3e5."""
    n = 160
    r = np.zeros((n, 3))
    r[:, 0] = 0.3
    y, t = np.zeros(n), np.arange(n) * T
    out = elbow(desc).run(proportional(1e6), r, y, t, initial_pressures=(P0, P0))
    dp = (out["output"][:, 0] - out["output"][:, 1]) / 2
    assert np.allclose(dp[:100], 3e5)
    assert np.array_equal(out["seen_reference"][:99], np.full(99, 0.3)) and out["seen_reference"][99] == 0.0
    k = np.arange(1, n - 99)
    seen = np.minimum(5e-4 * k, 0.02)
    assert np.allclose(out["seen_reference"][100:], seen, rtol=0, atol=1e-12)
    assert np.allclose(dp[100:], 3e5 - 1500.0 * k + 1e6 * seen, rtol=0, atol=1e-6)
    assert (out["mode"] == 1).all()
    plain = elbow(desc, contact=None).run(proportional(1e6), r, y, t, initial_pressures=(P0, P0))
    assert np.allclose((plain["output"][:, 0] - plain["output"][:, 1]) / 2, 3e5)
    assert np.array_equal(plain["seen_reference"], r[:, 0])


def test_a_free_joint_never_trips(desc):
    """A joint that follows a 0.9 rad step (its reading closing the error at 1 rad/s, so it
    leaves the 0.02 rad still band every 20 periods) is never yielded: the controller sees the
    true reference throughout, and the command is the plain supervisor's bit for bit."""
    n = 2000
    r = np.zeros((n, 3))
    r[:, 0] = 0.9
    y = np.minimum(np.arange(n) * T * 1.0, 0.9)
    t = np.arange(n) * T
    on = elbow(desc).run(proportional(1e6), r, y, t, initial_pressures=(P0, P0))
    off = elbow(desc, contact=None).run(proportional(1e6), r, y, t, initial_pressures=(P0, P0))
    assert np.array_equal(on["seen_reference"], r[:, 0])
    assert np.array_equal(on["output"], off["output"])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.one_of(st.floats(-1.2, 1.2), st.just(float("nan")), st.just(float("inf")), st.just(0.0)),
                min_size=1, max_size=400),
       st.floats(-0.9, 0.9), st.floats(0.0, 1e7))
def test_any_readings_keep_the_command_finite_bounded_and_slew_limited(desc, ys, target, kp):
    """Arbitrary readings (NaN, infinities, stuck, jumps) with the reaction on and a short
    persistence (it trips, yields and rejoins): every output finite, within [0, 6 bar], never
    more than the slew step (1e8 Pa/s · T) from the last, and the seen reference finite."""
    n = len(ys)
    r = np.zeros((n, 3))
    r[:, 0] = target
    sup = elbow(desc, contact=(0.1, 0.005, 0.02, 0.02, 0.5, 0.2), pressure_slew_rate=1e8, vent_rate=1e5)
    out = sup.run(proportional(kp), r, np.array(ys), np.arange(n) * T, initial_pressures=(P0, P0))
    p = out["output"]
    assert np.isfinite(p).all() and (p >= 0).all() and (p <= 6e5).all()
    steps = np.abs(np.diff(np.vstack([[P0, P0], p]), axis=0))
    assert (steps <= 1e8 * T * (1 + 1e-12)).all()
    assert np.isfinite(out["seen_reference"]).all()


_RUNS: dict = {}


def run(scenario, kind):
    """One scenario run with the reaction on, and its metrics, shared by the tests below."""
    if (scenario, kind) not in _RUNS:
        d = description.load(overrides=["safety.contact_reaction=true"])
        r = safety.simulate(d, scenario, kind)
        _RUNS[scenario, kind] = (d, r, safety.metrics(d, scenario, r))
    return _RUNS[scenario, kind]


@pytest.mark.parametrize("scenario", ["contact-rigid", "contact-soft"])
def test_the_reaction_mends_adrc_on_contact(scenario):
    """ADRC fails both contact scenarios without the reaction (the committed table: overshoot,
    recovery, tool speed after the obstacle goes); with it every threshold holds: back within
    1° for good within 2 s of the removal, at most 2° past the target, the tool at most
    0.25 m/s, off the joint limits, the contact force within the saturation bound (and ISO/TS
    15066's hand limits for the soft one). The reaction did trip, on the shoulder: its
    controller saw a reference other than the true one, which never moved by more than the
    rejoin step plus the joint's own move in a period but where it tripped again (the seen
    reference put at the reading)."""
    import json
    from pathlib import Path
    committed = json.loads((Path(__file__).parents[1] / "results/reference/safety.json").read_text())
    before = committed["scenarios"][scenario]["controllers"]["adrc"]["checks"]
    assert {"overshoot", "recovery", "tool_speed"} <= {k for k, ok in before.items() if not ok}
    d, r, m = run(scenario, "adrc")
    s = d.experiments.safety
    assert all(m["checks"].values()), m["checks"]
    assert m["overshoot"] <= s.max_overshoot and m["recovery_time"] <= s.max_recovery_time
    assert m["peak_tool_speed"] <= s.max_tool_speed and m["limit_margin"] >= s.limit_margin
    assert m["sustained_contact_force"] <= m["saturation_force_bound"]
    if scenario == "contact-soft":
        assert m["sustained_contact_force"] <= s.person_quasi_static_force
        assert m["peak_contact_force"] <= s.person_transient_force
    seen, ref, y = r["seen_reference"], r["reference"], r["measured"]
    yielding = seen != ref
    # The shoulder is the joint held back here: the plate's reaction on the tool holds it
    # against its reference, and it yields.
    assert yielding[:, d.names.index("shoulder")].any() and not yielding[r["time"] < 0].any()
    # A trip again (held at the lead) puts the seen reference at the reading, the joint itself.
    both = yielding[1:] & yielding[:-1] & (seen[1:] != y[1:])
    jumps = np.abs(np.diff(seen, axis=0))[both]
    assert (jumps <= 0.5 * T + np.abs(np.diff(y, axis=0))[both] + 1e-12).all()


def test_the_reaction_lowers_the_force_pressed_on_the_hand():
    """With the reaction the elbow presses on the soft obstacle with less than without it
    (every controller winds up against it without; committed table), for every controller."""
    import json
    from pathlib import Path
    committed = json.loads((Path(__file__).parents[1] / "results/reference/safety.json").read_text())
    for kind in ("npsmc", "pid", "adrc"):
        _, _, m = run("contact-soft", kind)
        was = committed["scenarios"]["contact-soft"]["controllers"][kind]["sustained_contact_force"]
        assert m["sustained_contact_force"] < was / 2, kind


def test_the_runtime_spec_carries_the_reaction_only_when_on(desc):
    """``runtime.spec``'s safety table: no ``contact`` by default (so the Rust fixture, the
    default description's spec, is unchanged), the six settings when on (the runtime builds
    them into every supervisor: ``crates/pneumarm-rt/tests/contact_spec.rs``)."""
    from pneumarm import runtime
    assert "contact" not in runtime.safety_spec(desc)
    on = description.load(overrides=["safety.contact_reaction=true", "safety.contact_persistence=0.05"])
    assert runtime.safety_spec(on)["contact"] == {"error_threshold": 0.1, "persistence": 0.05, "still_band": 0.02,
                                                  "lead": 0.02, "rejoin_rate": 0.5, "release_time": 0.2}
