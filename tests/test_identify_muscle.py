"""Muscle identification against known truth: synthetic measurements generated from Sárosi's
published DMSP-20 fit (re-typed here), with noise, and Martens & Boblan's measured points."""

import csv
import json
import math

import numpy as np
import pytest

from pneumarm import description, models
from pneumarm.identify import muscle as im

# Sárosi 2012, FESTO DMSP-20: F = (a p + b) exp(c κ) + d p κ + e p + f (p bar, κ %, F N).
DMSP20 = (-4.00180705, 292.4620246, -0.32930845, -9.33564098, 294.0538256, -280.498151)


def truth(contraction, pressure_pa, coefficients=DMSP20):
    a, b, c, d, e, f = coefficients
    p, k = np.asarray(pressure_pa) / 1e5, 100 * np.asarray(contraction)
    return np.maximum(0.0, (a * p + b) * np.exp(c * k) + d * p * k + e * p + f)


def grid():
    """1-6 bar by 1 bar, 0-25 % by 1 %."""
    p, k = np.meshgrid(np.arange(1.0, 7.0) * 1e5, np.linspace(0.0, 0.25, 26))
    return k.ravel(), p.ravel()


def measured(noise, seed):
    k, p = grid()
    rng = np.random.default_rng(seed)
    return im.MuscleData("synthetic.csv", k, p, truth(k, p) + rng.normal(0.0, noise, k.size), None)


def write_csv(path, header, rows):
    with open(path, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(header)
        w.writerows(rows)
    return path


def test_fitted_force_curves_within_2_percent_of_the_truth():
    fit = im.fit_muscle(measured(noise=3.0, seed=1))
    k = np.linspace(0.0, 0.25, 101)
    for p in np.arange(1.0, 7.0) * 1e5:
        peak = truth(0.0, p)
        assert np.max(np.abs(fit.force(k, p) - truth(k, p))) < 0.02 * peak
    assert fit.rms_residual == pytest.approx(3.0, rel=0.2)
    assert fit.max_pressure == 6e5 and fit.max_contraction == 0.25   # positive to the end of the data at 6 bar


def test_truth_lies_within_the_95_percent_intervals_at_low_noise():
    inside = []
    for seed in range(20):
        fit = im.fit_muscle(measured(noise=0.5, seed=seed))
        inside += [abs(v - t) <= w for v, t, w in zip(fit.sarosi, DMSP20, fit.sarosi_interval)]
    assert np.mean(inside) >= 0.85


def test_no_worse_than_the_published_fit_on_martens_and_boblan():
    """DMSP-20-300 (0.3 m) at 0.296 m: 1460.1 N at 600 kPa, 1653.5 N at 675 kPa (measured)."""
    fit = im.fit_muscle(measured(noise=3.0, seed=2))
    for pressure, force in ((6.0e5, 1460.1), (6.75e5, 1653.5)):
        eps = 1.0 - 0.296 / 0.3
        ours, published = abs(fit.force(eps, pressure) - force), abs(truth(eps, pressure) - force)
        assert ours <= published + 0.005 * force


def test_hysteresis_half_width_from_up_and_down_branches():
    k, p = grid()
    h = 20.0
    rng = np.random.default_rng(3)
    sweep = np.repeat([-1.0, 1.0], k.size)
    kk, pp = np.tile(k, 2), np.tile(p, 2)
    force = truth(kk, pp) + sweep * h * pp / 6e5 + rng.normal(0.0, 3.0, kk.size)
    fit = im.fit_muscle(im.MuscleData("loop.csv", kk, pp, force, sweep))
    assert fit.hysteresis_half_width == pytest.approx(h, rel=0.05)
    assert fit.hysteresis_interval < 0.1 * h
    reversed_ = im.MuscleData("reversed.csv", kk, pp, force, -sweep)
    with pytest.raises(ValueError, match="reversed.csv: the up rows lie above the down rows"):
        im.fit_muscle(reversed_)


def test_unidentifiable_data_are_refused():
    """0-1.5 % contraction only: the exponential is a straight line there."""
    p, k = np.meshgrid(np.arange(1.0, 7.0) * 1e5, np.linspace(0.0, 0.015, 6))
    k, p = k.ravel(), p.ravel()
    data = im.MuscleData("narrow.csv", k, p, truth(k, p) + np.random.default_rng(4).normal(0, 3.0, k.size), None)
    with pytest.raises(ValueError, match=r"narrow.csv: .*(not identifiable|bound)"):
        im.fit_muscle(data)


def good_rows():
    k, p = grid()
    return [[pi, ki, fi] for pi, ki, fi in zip(p, k, truth(k, p))]


HEADER = ["pressure_pa", "contraction", "force_n"]


@pytest.mark.parametrize("header, edit, message", [
    (["pressure_pa", "force_n"], lambda r: [x[::2] for x in r], r"missing column 'length_m' or 'contraction'"),
    (["pressure", "contraction", "force_n"], None, r"missing column 'pressure_pa'"),
    (HEADER, lambda r: r[:5] + [[r[5][0], "abc", r[5][2]]] + r[6:], r":7: contraction = 'abc' is not a number"),
    (HEADER, lambda r: r[:5] + [[r[5][0], r[5][1], "nan"]] + r[6:], r":7: force_n = nan: must be finite"),
    (HEADER, lambda r: r[:5] + [[r[5][0], r[5][1], "inf"]] + r[6:], r":7: force_n = inf: must be finite"),
    (HEADER, lambda r: r[:2] + [[-1e5, 0.1, 100.0]] + r[3:], r":4: pressure_pa = -100000: must be >= 0"),
    (HEADER, lambda r: r[:2] + [[3e5, 1.0, 100.0]] + r[3:], r":4: contraction = 1: the contraction must be in \[0, 1\)"),
    (HEADER, lambda r: r[:10], r"10 points with force_n > 0: fitting 6 parameters needs at least 18"),
    (HEADER, lambda r: [[3e5, x[1], x[2] + 1] for x in r], r"every point with force_n > 0 is at one pressure \(300000 Pa\)"),
    (HEADER, lambda r: [[x[0], 0.1, x[2] + 1] for x in r], r"every point with force_n > 0 is at one contraction \(0.1\)"),
    (HEADER + ["sweep"], lambda r: [x + ["sideways"] for x in r], r":2: sweep = 'sideways': must be up"),
    (HEADER + ["sweep"], lambda r: [x + ["up"] for x in r], r"sweep is 'up' on every row"),
    (HEADER, lambda r: r[:3] + [r[3][:2]] + r[4:], r":5: 2 cells, the header has 3"),
])
def test_bad_csv_is_one_line_naming_the_file(tmp_path, header, edit, message):
    rows = good_rows()
    path = write_csv(tmp_path / "bad.csv", header, edit(rows) if edit else rows)
    with pytest.raises(ValueError, match=message) as err:
        im.read_muscle_csv(path)
    text = str(err.value)
    assert text.startswith(str(path)) and "\n" not in text


def test_lengths_need_the_nominal_length(tmp_path):
    k, p = grid()
    path = write_csv(tmp_path / "lengths.csv", ["pressure_pa", "length_m", "force_n"],
                     [[pi, 0.3 * (1 - ki), fi] for pi, ki, fi in zip(p, k, truth(k, p))])
    with pytest.raises(ValueError, match=r"lengths.csv: lengths \(length_m\) need the muscle's nominal length"):
        im.read_muscle_csv(path)
    with pytest.raises(ValueError, match=r"lengths.csv:2: length_m = 0.3 \(contraction -0.2 of 0.25 m\)"):
        im.read_muscle_csv(path, nominal_length=0.25)
    data = im.read_muscle_csv(path, nominal_length=0.3)
    np.testing.assert_allclose(data.contraction, k, atol=1e-12)


def test_written_toml_is_a_muscle_type_of_a_description(tmp_path):
    k, p = grid()
    rng = np.random.default_rng(5)
    sweep = np.repeat(["up", "down"], k.size)
    kk, pp = np.tile(k, 2), np.tile(p, 2)
    force = truth(kk, pp) + np.where(sweep == "down", 1, -1) * 12.0 * pp / 6e5 + rng.normal(0, 3.0, kk.size)
    path = write_csv(tmp_path / "bench.csv", ["pressure_pa", "length_m", "force_n", "sweep"],
                     [[a, 0.3 * (1 - b), c, s] for a, b, c, s in zip(pp, kk, force, sweep)])
    summary = im.run(path, tmp_path / "out", name="bench_dmsp20", nominal_length=0.3)
    for name in ("muscle_fit.json", "muscle.toml", "muscle_residuals.png"):
        assert (tmp_path / "out" / name).stat().st_size > 0
    assert json.loads((tmp_path / "out" / "muscle_fit.json").read_text())["rms_residual_n"] == summary["rms_residual_n"]
    d = description.load([tmp_path / "out" / "muscle.toml"], ['joints.elbow.muscle="bench_dmsp20"'])
    typed = d.model.joint("elbow").left.muscle
    assert typed.name == "bench_dmsp20" and typed.source.startswith("identified from bench.csv: rms ")
    assert typed.hysteresis_half_width == pytest.approx(12.0, rel=0.1)
    fit = im.fit_muscle(im.read_muscle_csv(path, 0.3))
    rust = models.muscle(typed)
    for eps in np.linspace(0.0, typed.max_contraction, 11):
        for pressure in (1e5, 3.5e5, 6e5):
            assert rust.force(eps, pressure) == pytest.approx(float(fit.force(eps, pressure)), rel=1e-12, abs=1e-9)
    assert math.isclose(typed.nominal_length, 0.3) and typed.max_pressure == 6e5
