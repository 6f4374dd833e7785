"""The plants' start (plants.py): a run starts at rest where the plant's pairs at P0 hold the
arm, its reference moving from there (trajectory.from_rest)."""

from __future__ import annotations

import numpy as np
import pytest

from pneumarm import description, plants, trajectory
from pneumarm.experiments import evaluate


def test_from_rest_fades_the_offset_by_a_quintic():
    """Hand-derived: a held reference moved to start 0.2 and -0.1 rad off over 500 periods of
    1 ms. The quintic's peak rate is 15/8 of the offset over the time, reached half-way; the
    rate and acceleration are the position's derivatives; from sample 500 on nothing moved."""
    period, k = 1e-3, 500
    reference = np.zeros((1000, 2, 3))
    reference[:, :, 0] = [0.5, 0.3]
    rest = np.array([0.7, 0.2])
    out = trajectory.from_rest(reference, rest, k, period)
    assert np.array_equal(out[0, :, 0], rest)
    assert np.array_equal(out[k:], reference[k:])
    delta, duration = rest - reference[0, :, 0], k * period
    assert np.allclose(out[k // 2, :, 1], -15 / 8 * delta / duration, rtol=1e-12)
    assert np.allclose(np.abs(out[:k, :, 1]).max(axis=0), 15 / 8 * np.abs(delta) / duration, rtol=1e-12)
    # Central differences are within h² · jerk / 6 (2e-5 rad/s here) and h² · snap / 6.
    assert np.allclose(np.gradient(out[:k, :, 0], period, axis=0)[1:-1], out[1:k - 1, :, 1], atol=5e-5)
    assert np.allclose(np.gradient(out[:k, :, 1], period, axis=0)[1:-1], out[1:k - 1, :, 2], atol=1e-2)
    assert np.array_equal(reference[0, :, 0], [0.5, 0.3]), "the input is left as it was"


@pytest.fixture(scope="module")
def desc():
    return description.load()


def test_a_symmetric_upright_plant_rests_where_its_reference_starts(desc):
    """The reference arm upright (θ = 0: no gravity torque) with symmetric pairs: the balance is
    the reference's own start, exactly, so Table 2's runs are the runs as given."""
    start = np.zeros(len(desc.names))
    assert plants.rest_angles(desc, start) is start


def _first_periods(desc):
    """The pairs' joint speeds over the first 4 ms under PID on a held reference: the valves'
    5 ms transport delay keeps every pair at P0 whatever the controller asks (the motor's
    voltage acts at once, so it is left out)."""
    reference = np.zeros((5, len(desc.names), 3))
    run = plants.simulate(desc, "mujoco", "pid", reference, progress=False)
    pairs = [i for i, n in enumerate(desc.names) if not desc.plant.joint(n).is_motor]
    return np.abs(run["velocity"][:5, pairs]), run


def test_a_perturbed_plant_starts_at_rest(desc, monkeypatch):
    """On the scorecard's random_1 plant (pre-contractions and pulleys off by up to 12 %) the
    forearm's pair at P0 leaves about 3 N m on a joint of 7e-4 kg m²: started at θ = 0 it is at
    20 rad/s within 4 ms (the velocity limit stopped every set-point case there). Started where
    :func:`plants.rest_angles` says, MuJoCo's integration of gravity and the plant's muscles
    (with their hysteresis, which the balance leaves out) keeps every pair's joint below 0.05 rad/s."""
    plant = evaluate.plant_case(desc, "random_1")
    at_rest, run = _first_periods(plant)
    rest = plants.rest_angles(plant, np.zeros(len(desc.names)))
    assert np.degrees(np.abs(rest)).max() > 5.0, "this plant's balance is well off θ = 0"
    assert np.array_equal(run["reference"][0], rest)
    assert at_rest.max() < 0.05, at_rest.max(axis=0)
    monkeypatch.setattr(plants, "rest_angles", lambda d, start, model=None: np.asarray(start))
    from_zero, _ = _first_periods(plant)
    assert from_zero.max() > 10.0, from_zero.max(axis=0)
