"""The set-point prefilter against the time-optimal profiles derived by hand: from rest a step
of Δ under speed v and acceleration a is a trapezoid lasting Δ/v + v/a (Δ ≥ v²/a) or a
triangle lasting 2 sqrt(Δ/a) with peak speed sqrt(Δ a); never beyond v or a; on the
scorecard's steps it is what reaches the controllers when on, the raw step when off."""

import math

import numpy as np
import pytest

from pneumarm import description, setpoint_filter
from pneumarm.description import DescriptionError
from pneumarm.experiments import evaluate

T = 1e-3


def _move(delta: float, rate: float, acc: float, start: int = 500, n: int = 6000):
    sp = np.zeros((n, 1))
    sp[start:, 0] = delta
    r = setpoint_filter.shape(sp, T, rate, acc)[:, 0]
    off = np.nonzero(np.abs(r[:, 0] - delta) > 1e-12)[0]
    return r, (off[off >= start].max() + 1 - start) * T


@pytest.mark.parametrize("delta,rate,acc", [(math.radians(60), 1.0, 5.0), (1.0, 0.5, 20.0), (-2.0, 2.0, 4.0)])
def test_a_long_step_is_the_hand_derived_trapezoid(delta, rate, acc):
    assert abs(delta) >= rate**2 / acc
    r, duration = _move(delta, rate, acc)
    assert duration == pytest.approx(abs(delta) / rate + rate / acc, abs=3 * T)
    assert np.abs(r[:, 1]).max() == pytest.approx(rate, rel=1e-9), "cruises at the rate"
    assert np.abs(r[:, 2]).max() <= acc * (1 + 1e-9)
    assert (np.sign(delta) * (r[:, 0] - delta)).max() <= acc * T**2, "no overshoot beyond one period's reach"
    # The channels are one signal: the angle's rate is the speed, the speed's the acceleration.
    np.testing.assert_allclose(np.diff(r[:, 0]) / T, r[1:, 1], atol=acc * T)
    np.testing.assert_allclose(np.diff(r[:, 1]) / T, r[1:, 2], atol=1e-9)


def test_a_short_step_is_the_hand_derived_triangle():
    delta, rate, acc = 0.05, 1.0, 5.0
    assert delta < rate**2 / acc
    r, duration = _move(delta, rate, acc)
    assert duration == pytest.approx(2 * math.sqrt(delta / acc), abs=3 * T)
    assert np.abs(r[:, 1]).max() == pytest.approx(math.sqrt(delta * acc), rel=0.02)


def test_a_new_set_point_while_moving_stays_within_the_limits():
    sp = np.zeros((6000, 2))
    sp[100:, :] = 1.0
    sp[600:, 0] = -0.5          # reversed while cruising
    sp[300:, 1] = 1.0 + 1e-4    # nudged while accelerating
    r = setpoint_filter.shape(sp, T, 1.0, 5.0)
    assert np.abs(r[:, :, 1]).max() <= 1.0 + 1e-12 and np.abs(r[:, :, 2]).max() <= 5.0 + 1e-9
    assert r[-1, 0, 0] == -0.5 and r[-1, 1, 0] == 1.0 + 1e-4 and not r[-1, :, 1].any()
    with pytest.raises(ValueError, match="positive"):
        setpoint_filter.shape(sp, T, 0.0, 5.0)


def test_the_scorecard_steps_go_through_the_filter_when_on(desc):
    f = desc.controllers.setpoint_filter
    assert f.enabled and (f.rate, f.acceleration) == (1.0, 5.0)
    case = evaluate.reference(desc, "step_60")
    t = np.arange(len(case.reference)) * desc.control.period
    up = math.radians(60.0) / f.rate + f.rate / f.acceleration
    np.testing.assert_allclose(np.degrees(case.reference[(t >= 0.5 + up + 0.01) & (t < 5.5), :, 0]), 60.0)
    assert np.abs(case.reference[:, :, 1]).max() == pytest.approx(f.rate)
    assert np.abs(case.reference[:, :, 2]).max() <= f.acceleration + 1e-9
    raw = evaluate.reference(description.apply_overrides(desc, ["controllers.setpoint_filter.enabled=false"]),
                             "step_60")
    assert not raw.reference[:, :, 1:].any()
    np.testing.assert_allclose(np.degrees(raw.reference[(t >= 0.5) & (t < 5.5), :, 0]), 60.0)


@pytest.mark.parametrize("key,value", [("rate", "0.0"), ("acceleration", "-1.0"), ("enabled", "3")])
def test_bad_filter_settings_name_the_key(desc, key, value):
    with pytest.raises(DescriptionError, match=rf"\[controllers.setpoint_filter\] {key} = "):
        description.apply_overrides(desc, [f"controllers.setpoint_filter.{key}={value}"])
