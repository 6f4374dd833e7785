"""Antagonistic pairs with unequal sides, against Eq. 1 evaluated here in numpy."""

import numpy as np
import pytest

from pneumarm import AntagonisticJoint, JointController, Muscle, PairSide, PmaJointPlant, Valve

# Sárosi's DMSP-20 fit and a made-up smaller muscle (p in bar, kappa in percent).
DMSP20 = (-4.00180705, 292.4620246, -0.32930845, -9.33564098, 294.0538256, -280.498151)
SMALL = (-2.0, 150.0, -0.25, -5.0, 150.0, -140.0)


def force(fit, contraction, pressure):
    """F = (a p + b) exp(c κ) + d p κ + e p + f, at least 0 (a muscle cannot push)."""
    a, b, c, d, e, f = fit
    p, k = pressure / 1e5, contraction * 100.0
    return np.maximum(0.0, (a * p + b) * np.exp(c * k) + d * p * k + e * p + f)


def gain(fit, contraction):
    """dF/dP of the same form, N/Pa."""
    a, _, c, d, e, _ = fit
    k = contraction * 100.0
    return (a * np.exp(c * k) + d * k + e) / 1e5


# Left: DMSP-20, L0 0.3 m, r 0.03 m, ε0 0.12, 25 % stroke, rated 6 bar.
# Right: the small muscle, L0 0.2 m, r 0.02 m, ε0 0.05, 20 % stroke, rated 8 bar.
LEFT = dict(fit=DMSP20, length=0.3, radius=0.03, e0=0.12, stroke=0.25, rating=6e5)
RIGHT = dict(fit=SMALL, length=0.2, radius=0.02, e0=0.05, stroke=0.20, rating=8e5)
P0, SUPPLY, J = 3.5e5, 7e5, 0.04


def side(s, half_width=0.0):
    m = Muscle.from_sarosi(*s["fit"], s["length"], s["stroke"], s["rating"])
    return PairSide(m, s["radius"], s["e0"], hysteresis_half_width=half_width)


def joint(hl=0.0, hr=0.0):
    return AntagonisticJoint(side(LEFT, hl), side(RIGHT, hr), P0, SUPPLY, J)


def contractions(angle):
    return (LEFT["e0"] + LEFT["radius"] * angle / LEFT["length"],
            RIGHT["e0"] - RIGHT["radius"] * angle / RIGHT["length"])


def test_unequal_pair_torque_and_gain_follow_eq1_per_side():
    j = joint()
    for angle in np.linspace(-1.15, 0.45, 17):
        el, er = contractions(angle)
        assert j.contractions(angle) == pytest.approx((el, er), abs=1e-15)
        for pl, pr in [(P0, P0), (5e5, 2e5), (1e5, 6.5e5)]:
            tau = force(DMSP20, el, pl) * LEFT["radius"] - force(SMALL, er, pr) * RIGHT["radius"]
            assert j.muscle_torque(angle, pl, pr) == pytest.approx(tau, rel=1e-12, abs=1e-9)
        b = (gain(DMSP20, el) * LEFT["radius"] + gain(SMALL, er) * RIGHT["radius"]) / J
        assert j.input_gain(angle) == pytest.approx(b, rel=1e-12)


def test_asymmetric_limits_and_pressure_range():
    j = joint()
    # Left within [0, 0.25] for θ in [-1.2, 1.3]; right within [0, 0.20] for θ in [-1.5, 0.5].
    lo = max(-LEFT["e0"] * LEFT["length"] / LEFT["radius"],
             -(RIGHT["stroke"] - RIGHT["e0"]) * RIGHT["length"] / RIGHT["radius"])
    hi = min((LEFT["stroke"] - LEFT["e0"]) * LEFT["length"] / LEFT["radius"],
             RIGHT["e0"] * RIGHT["length"] / RIGHT["radius"])
    assert (lo, hi) == pytest.approx((-1.2, 0.5), abs=1e-12)
    assert j.angle_limits == pytest.approx((lo, hi), abs=1e-12)
    # Each muscle sees at most min(supply, its rating): 6 and 7 bar, so ΔP rises to 2.5 bar
    # (the left muscle's cap) and falls to -min(P0, 7 bar - P0) (the right one's).
    assert j.pressure_caps == (6e5, 7e5)
    assert j.pressure_difference_range == pytest.approx((-min(P0, 7e5 - P0), min(P0, 6e5 - P0)))
    with pytest.raises(ValueError, match=r"bias_pressure = 600000: valid range is \(0, 600000\)"):
        AntagonisticJoint(side(LEFT), side(RIGHT), 6e5, SUPPLY, J)


def test_each_side_has_its_own_hysteresis_loop():
    """Once both loops saturate on the way up, the left element pulls -h_L P_L / 6 bar and
    the right +h_R P_R / 8 bar (each at its muscle's rating), each on its own radius."""
    hl, hr, pl, pr = 12.0, 5.0, 4e5, 3e5
    j = joint(hl, hr)
    path = np.linspace(-0.5, 0.3, 81)
    tau = j.torque_along(path.tolist(), pl, pr)[-1]
    expected = -hl * pl / 6e5 * LEFT["radius"] - hr * pr / 8e5 * RIGHT["radius"]
    assert tau - j.muscle_torque(0.3, pl, pr) == pytest.approx(expected, rel=1e-9)


def test_two_valves_move_their_pressures_at_their_own_rates():
    tl, tr, T, dp = 0.02, 0.08, 1e-3, 1e5
    plant = PmaJointPlant(joint(), Valve(7e5, 10.0, tl, 0.0), Valve(7e5, 10.0, tr, 0.0),
                          10000, 0.0, T, 5)
    # A "controller" that always outputs dp: PID with zero gains saturated into [dp, dp + 1e-6].
    hold = JointController.pid(0.0, 0.0, 0.0, 0.0, T, dp, dp + 1e-6)
    n = 300
    run = plant.simulate(hold, np.zeros((n, 3)), np.zeros(n))
    t = (np.arange(n) + 1) * T          # pressures are logged at the end of each period
    np.testing.assert_allclose(run["pressure_left"], P0 + dp * (1 - np.exp(-t / tl)), rtol=1e-9)
    np.testing.assert_allclose(run["pressure_right"], P0 - dp * (1 - np.exp(-t / tr)), rtol=1e-9)
    assert plant.voltages(0.0) == pytest.approx((10 * P0 / 7e5, 10 * P0 / 7e5))


def test_valve_validation_names_parameter():
    with pytest.raises(ValueError, match=r"transport_delay = 1000000000000: valid range is \[0, 10\]"):
        Valve(6e5, 10.0, 0.03, 1e12)
    with pytest.raises(ValueError, match="full_scale_pressure"):
        Valve(1e12, 10.0, 0.03, 0.0)
