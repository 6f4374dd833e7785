"""Controllers through the Python API: contracts, Kikuuwe's PSMC = PID claim, robustness."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from pneumarm import JointController

T = 1e-3
LIMIT = 3e5


def all_controllers():
    return [
        JointController.pid(2e5, 1e5, 1e4, 2e-3, T, -LIMIT, LIMIT),
        JointController.psmc(2e5, 1e5, 1e4, 0.25, LIMIT, T, -LIMIT, LIMIT),
        JointController.npsmc(400.0, 30.0, 4.0, 60.0, 100.0, 1.6e-3, T, -LIMIT, LIMIT, input_lag=0.03, input_delay=0.005),
        JointController.adrc(12.0, 100.0, 1.6e-3, T, -LIMIT, LIMIT),
    ]


finite = st.floats(min_value=-1e12, max_value=1e12, allow_nan=False)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(finite, finite, finite, finite), min_size=1, max_size=40))
def test_commands_finite_and_within_valve_range(inputs):
    for c in all_controllers():
        for p, v, a, y in inputs:
            u = c.step(p, y, v, a)
            assert math.isfinite(u) and -LIMIT <= u <= LIMIT, (c.name, u)


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), -float("inf")])
def test_non_finite_input_is_an_error(bad):
    for c in all_controllers():
        with pytest.raises(ValueError, match="measurement"):
            c.step(0.1, bad)
        with pytest.raises(ValueError, match="reference.position"):
            c.step(bad, 0.0)


def test_bad_gains_name_parameter():
    with pytest.raises(ValueError, match="kd"):
        JointController.npsmc(400.0, 0.0, 4.0, 60.0, 100.0, 1e-3, T, -1, 1)
    with pytest.raises(ValueError, match="output_max"):
        JointController.pid(1, 0, 0, 0, T, 1.0, -1.0)
    with pytest.raises(ValueError, match="period"):
        JointController.psmc(1, 0, 1, 0.1, 1, 0.0, -1, 1)


def test_psmc_equals_pid_while_unsaturated():
    pid = JointController.pid(2e5, 1e5, 1e4, 0.0, T, -1e9, 1e9)
    psmc = JointController.psmc(2e5, 1e5, 1e4, 0.25, 1e9, T, -1e9, 1e9)
    rng = np.random.default_rng(0)
    previous = 0.0
    for k in range(2000):
        ref = 0.2 * math.sin(k * T * 3)
        y = ref + (0.01 * rng.normal() if k else 0.0)
        vel = (ref - previous) / T
        previous = ref
        assert psmc.step(ref, y, vel) == pytest.approx(pid.step(ref, y, vel), rel=1e-9, abs=1e-6)


def test_terms_exposed_for_logging():
    c = all_controllers()[2]
    c.step(1.0, 0.0)
    t = c.terms()
    assert set(t) == {"proxy", "disturbance", "velocity_estimate", "sliding", "coupling"}
    assert 0.0 < t["proxy"] < 1.0 and t["coupling"] == 60.0
    assert all_controllers()[0].terms()["proxy"] is None


@pytest.mark.parametrize("override", [
    "controllers.npsmc.input_gain_scale=0.65",   # b0 = 0.65 x true gain
    "controllers.npsmc.input_gain_scale=1.5",
    "plant.payload.mass=0.6",                    # three times the payload, unknown to the controller
    "plant.friction.coulomb=0.6",
])
def test_npsmc_setpoint_over_a_spread_of_plants(desc, override, tmp_path):
    from pneumarm.description import apply_overrides
    from pneumarm.experiments import setpoint

    d = apply_overrides(desc, [override])
    m = setpoint.run(d, ["npsmc"], tmp_path, progress=False)["controllers"]["npsmc"]
    assert m["completed"]
    assert m["overshoot_percent"] < 1.0
    assert m["steady_state_error_deg"] < 0.05
