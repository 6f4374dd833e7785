"""The muscle model against the published fit and measurements (shared/README.md)."""

import numpy as np
import pytest

from pneumarm import Muscle

# Sárosi's DMSP-20 fit, p in bar, kappa in percent: an independent formula for Eq. 1.
A, B, C, D, E, F = -4.00180705, 292.4620246, -0.32930845, -9.33564098, 294.0538256, -280.498151


def sarosi(kappa_percent, p_bar):
    return (A * p_bar + B) * np.exp(C * kappa_percent) + D * p_bar * kappa_percent + E * p_bar + F


def dmsp20(length):
    """A 20 mm muscle of ``length`` (m): the fit above, 25 % stroke, rated 6 bar."""
    return Muscle.from_sarosi(A, B, C, D, E, F, length, 0.25, 6e5)


@pytest.mark.parametrize("length", [0.3, 0.6])
def test_matches_published_fit_in_si_units(length):
    m = dmsp20(length)
    for eps in np.linspace(0.0, 0.25, 26):
        for p in np.linspace(0.0, 6.0e5, 13):
            expected = max(0.0, sarosi(eps * 100, p / 1e5))
            assert m.force(eps, p) == pytest.approx(expected, rel=1e-12, abs=1e-9)


def test_published_points():
    m = dmsp20(0.3)
    assert m.force(0.0, 6e5) == pytest.approx(1752.0, abs=1.0)
    # Zero force at about 26.5 % contraction at 6 bar.
    zero = next(e for e in np.linspace(0.2, 0.3, 10001) if m.force(e, 6e5) == 0.0)
    assert zero == pytest.approx(0.265, abs=0.002)
    # Martens and Boblan's DMSP-20-300 at 0.296 m (fit within 10 %).
    eps = m.contraction(0.296)
    assert m.force(eps, 6.0e5) == pytest.approx(1460.1, rel=0.10)
    assert m.force(eps, 6.75e5) == pytest.approx(1653.5, rel=0.10)


def test_pressure_gain_is_derivative_in_pressure():
    m = dmsp20(0.3)
    for eps in (0.05, 0.125, 0.2):
        slope = (m.force(eps, 4.0e5 + 1.0) - m.force(eps, 4.0e5 - 1.0)) / 2.0
        assert m.pressure_gain(eps) == pytest.approx(slope, rel=1e-6)


def test_si_and_published_forms_agree_and_getters():
    si = Muscle(E / 1e5, -D * 100 / 1e5, A / 1e5, C * 100, F, 0.0, B, 0.3, 0.25, 6e5)
    m = dmsp20(0.3)
    for eps in (0.0, 0.1, 0.2):
        assert si.force(eps, 4e5) == pytest.approx(m.force(eps, 4e5), rel=1e-12)
    assert (m.nominal_length, m.max_contraction, m.max_pressure) == (0.3, 0.25, 6e5)
    assert m.coefficients["k11"] == pytest.approx(E / 1e5, rel=1e-15)
    assert m.coefficients["mu"] == pytest.approx(C * 100, rel=1e-15)


@pytest.mark.parametrize("kwargs, pattern", [
    (dict(nominal_length=0.0), r"nominal_length = 0: valid range is \(0, 10\]"),
    (dict(nominal_length=1e12), r"nominal_length = 1000000000000: valid range is \(0, 10\]"),
    (dict(max_contraction=1.2), "max_contraction"),
    (dict(max_pressure=0.0), r"max_pressure = 0: valid range is \(0, 100000000\]"),
    (dict(max_pressure=1e12), r"max_pressure = 1000000000000: valid range is \(0, 100000000\]"),
    (dict(k11=1e12), r"k11 = 1000000000000: valid range is \[-1, 1\]"),
    (dict(mu=-1e12), r"mu = -1000000000000: valid range is \[-100, 100\]"),
    (dict(k32=1e12), r"k32 = 1000000000000: valid range is \[-1000000, 1000000\]"),
])
def test_bad_parameters_name_parameter_and_range(kwargs, pattern):
    args = dict(k11=1e-3, k21=1e-3, k31=1e-3, mu=-30.0, k12=1.0, k22=0.0, k32=1.0,
                nominal_length=0.3, max_contraction=0.25, max_pressure=6e5)
    with pytest.raises(ValueError, match=pattern):
        Muscle(**(args | kwargs))
