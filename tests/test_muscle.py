"""The muscle model against the published fit and measurements (shared/README.md)."""

import numpy as np
import pytest

from pneumarm import Muscle

# Sárosi's DMSP-20 fit, p in bar, kappa in percent: an independent formula for Eq. 1.
A, B, C, D, E, F = -4.00180705, 292.4620246, -0.32930845, -9.33564098, 294.0538256, -280.498151


def sarosi(kappa_percent, p_bar):
    return (A * p_bar + B) * np.exp(C * kappa_percent) + D * p_bar * kappa_percent + E * p_bar + F


@pytest.mark.parametrize("length", [0.3, 0.6])
def test_matches_published_fit_in_si_units(length):
    m = Muscle.festo_mas20(length)
    for eps in np.linspace(0.0, 0.25, 26):
        for p in np.linspace(0.0, 6.0e5, 13):
            expected = max(0.0, sarosi(eps * 100, p / 1e5))
            assert m.force(eps, p) == pytest.approx(expected, rel=1e-12, abs=1e-9)


def test_published_points():
    m = Muscle.festo_mas20(0.3)
    assert m.force(0.0, 6e5) == pytest.approx(1752.0, abs=1.0)
    # Zero force at about 26.5 % contraction at 6 bar.
    zero = next(e for e in np.linspace(0.2, 0.3, 10001) if m.force(e, 6e5) == 0.0)
    assert zero == pytest.approx(0.265, abs=0.002)
    # Martens and Boblan's DMSP-20-300 at 0.296 m (fit within 10 %).
    eps = m.contraction(0.296)
    assert m.force(eps, 6.0e5) == pytest.approx(1460.1, rel=0.10)
    assert m.force(eps, 6.75e5) == pytest.approx(1653.5, rel=0.10)


def test_pressure_gain_is_derivative_in_pressure():
    m = Muscle.festo_mas20(0.3)
    for eps in (0.05, 0.125, 0.2):
        slope = (m.force(eps, 4.0e5 + 1.0) - m.force(eps, 4.0e5 - 1.0)) / 2.0
        assert m.pressure_gain(eps) == pytest.approx(slope, rel=1e-6)


@pytest.mark.parametrize("kwargs, name", [
    (dict(nominal_length=0.0, max_contraction=0.25), "nominal_length"),
    (dict(nominal_length=0.3, max_contraction=1.2), "max_contraction"),
])
def test_bad_geometry_names_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        Muscle(1, 1, 1, -1, 1, 0, 1, **kwargs)
