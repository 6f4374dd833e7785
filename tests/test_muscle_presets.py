"""The shipped muscle presets against the published numbers they came from (shared/README.md):
Sárosi's fits typed here again, and Martens & Boblan's measurements on other specimens."""

import math

import numpy as np
import pytest

from pneumarm import description, models

# Published sets of F = (a p + b) exp(c κ) + d p κ + e p + f (p bar, κ %, F N), re-typed.
PUBLISHED = {
    "festo_dmsp20": (-4.00180705, 292.4620246, -0.32930845, -9.33564098, 294.0538256, -280.498151),
    "festo_mas20": (-4.00180705, 292.4620246, -0.32930845, -9.33564098, 294.0538256, -280.498151),
    "festo_dmsp20_l400": (-4.35573, 281.22370, -0.32866, -9.27035, 302.20107, -263.69185),
    "festo_dmsp10": (-9.2194029, 203.7012413, -0.34221042, -3.2255991, 109.2038216, -208.372034),
}


def published(name, kappa, p_bar):
    a, b, c, d, e, f = PUBLISHED[name]
    return max(0.0, (a * p_bar + b) * math.exp(c * kappa) + d * p_bar * kappa + e * p_bar + f)


def preset(name, length):
    """The Rust muscle of preset ``name`` through the description, as a user would name it."""
    d = description.apply_overrides(description.load(), [
        f'muscles.mas20_300.preset="{name}"', f"muscles.mas20_300.nominal_length={length}"])
    return models.muscle(d.model.joint("elbow").left.muscle), d.model.joint("elbow").left.muscle


@pytest.mark.parametrize("name", sorted(PUBLISHED))
def test_presets_are_the_published_fits(name):
    m, typed = preset(name, 0.3)
    assert typed.source and typed.max_contraction == 0.25
    for kappa in np.linspace(0.0, 25.0, 11):
        for p in (1.0, 3.0, 6.0):
            assert m.force(kappa / 100, p * 1e5) == pytest.approx(published(name, kappa, p), rel=1e-12, abs=1e-9)


def test_dmsp20_against_martens_and_boblan():
    """DMSP-20-300 at 0.296 m: 1460.1 N at 600 kPa, 1653.5 N at 675 kPa; zero force at 0.222 m."""
    m, _ = preset("festo_dmsp20", 0.3)
    eps = m.contraction(0.296)
    assert m.force(eps, 6.0e5) == pytest.approx(1460.1, rel=0.10)
    assert m.force(m.contraction(0.222), 6.0e5) < 0.03 * 1752.0


def test_dmsp10_differs_from_martens_and_boblan_as_its_source_says():
    """DMSP-10-250 at 650 kPa (another specimen): 542.5, 282.8, 158.7, 46.0, 0 N at 0.250 ...
    0.198 m. The fit is 103 N high at zero contraction and at most 101 N off along the stroke."""
    m, typed = preset("festo_dmsp10", 0.25)
    measured = [(0.250, 542.5), (0.234, 282.8), (0.219, 158.7), (0.204, 46.0), (0.198, 0.0)]
    gaps = [m.force(m.contraction(length), 6.5e5) - f for length, f in measured]
    assert gaps[0] == pytest.approx(102.7, abs=1.0) and max(abs(g) for g in gaps) < 105.0
    assert "103 N" in typed.source


def test_dmsp40_is_the_dmsp20_fit_scaled_by_the_rated_forces():
    big, typed = preset("festo_dmsp40", 0.3)
    small, _ = preset("festo_dmsp20", 0.3)
    assert "fitted by us" in typed.source
    for eps in (0.0, 0.1, 0.2):
        assert big.force(eps, 5e5) == pytest.approx(6000.0 / 1500.0 * small.force(eps, 5e5), rel=1e-9)
