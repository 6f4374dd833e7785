"""The antagonistic joint (Eqs. 2-3) against an independent evaluation of Eq. 1."""

import numpy as np
import pytest
from scipy.optimize import brentq

from pneumarm import AntagonisticJoint, JointController, PairSide, Valve, models
from test_muscle import dmsp20, sarosi


def python_torque(angle, p_left, p_right, r=0.03, length=0.3, e0=0.125):
    el, er = e0 + r * angle / length, e0 - r * angle / length
    fl = max(0.0, sarosi(el * 100, p_left / 1e5))
    fr = max(0.0, sarosi(er * 100, p_right / 1e5))
    return (fl - fr) * r


def test_torque_matches_eq2(desc):
    j = models.pma_joint(desc, "elbow")
    for angle in np.linspace(-1.0, 1.0, 21):
        for dp in (-2e5, 0.0, 1.5e5):
            assert j.muscle_torque(angle, 3e5 + dp, 3e5 - dp) == pytest.approx(
                python_torque(angle, 3e5 + dp, 3e5 - dp), rel=1e-12, abs=1e-12)


def test_static_equilibrium_matches_root_of_eq2(desc):
    """Open loop, constant valve commands: the joint settles where Eq. 2's torques cancel."""
    overrides = ["friction.coulomb=0.0", "friction.viscous=0.5", "encoder.noise_std=0.0",
                 "plant.muscles.mas20_300.hysteresis_half_width=0.0"]
    d = __import__("pneumarm.description", fromlist=["x"]).apply_overrides(desc, overrides)
    plant = models.pma_plant(d, "elbow")
    joint = models.pma_joint(d, "elbow")
    dp = 0.6e5
    # A "controller" that always outputs dp: PID with zero gains saturated into [dp, dp + 1].
    hold = JointController.pid(0.0, 0.0, 0.0, 0.0, 1e-3, dp, dp + 1e-6)
    n = 20000
    run = plant.simulate(hold, np.zeros((n, 3)), np.zeros(n))
    expected = brentq(lambda a: python_torque(a, 3e5 + dp, 3e5 - dp) + joint.gravity(a), -1.0, 1.0)
    assert run["angle"][-1] == pytest.approx(expected, abs=1e-6)
    assert run["pressure_left"][-1] == pytest.approx(3e5 + dp, rel=1e-6)


def test_validation_messages():
    m = dmsp20(0.3)
    side = PairSide(m, 0.03, 0.125)
    with pytest.raises(ValueError, match=r"supply_pressure = 200000.*\(300000, 100000000\]"):
        AntagonisticJoint(side, side, 3e5, 2e5, 0.05)
    with pytest.raises(ValueError, match="pulley_radius"):
        PairSide(m, -0.03, 0.125)
    with pytest.raises(ValueError, match="pre_contraction"):
        PairSide(m, 0.03, 0.3)
    with pytest.raises(ValueError, match=r"time_constant = 0: valid range is \(0, 10\]"):
        Valve(6e5, 10.0, 0.0, 0.005)


def test_voltages_saturate_to_valve_range(desc):
    plant = models.pma_plant(desc, "elbow")
    assert plant.voltages(0.0) == pytest.approx((5.0, 5.0))
    assert plant.voltages(1e9) == (10.0, 0.0)
    assert plant.voltages(float("nan")) == (5.0, 5.0)


def test_hysteresis_loop_width_and_rate_independence(desc):
    """Maxwell-slip: once saturated, the torque going up and coming down differ by
    2 r h (P_L + P_R) / P_supply (h the force half-width), at any sampling of the path."""
    j = models.pma_joint(desc, "elbow")
    muscle = desc.plant.joint("elbow").left.muscle   # half-width at the muscle's rated pressure
    h, r, supply = muscle.hysteresis_half_width, 0.03, muscle.max_pressure
    assert h == 15.0 and desc.model.joint("elbow").left.muscle.hysteresis_half_width == 0.0
    pl, pr = 3.4e5, 2.6e5
    for n in (50, 5000):
        path = np.concatenate([np.linspace(-0.5, 0.5, n), np.linspace(0.5, -0.5, n)])
        tau = np.array(j.torque_along(path.tolist(), pl, pr))
        i = n // 2
        up, down = tau[i], tau[2 * n - 1 - i]     # the same angle, going up and coming down
        static = j.muscle_torque(path[i], pl, pr)
        assert up - static == pytest.approx(-r * h * (pl + pr) / supply, rel=1e-9)
        assert down - static == pytest.approx(r * h * (pl + pr) / supply, rel=1e-9)
