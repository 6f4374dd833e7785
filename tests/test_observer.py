"""The discrete LESO against pyadrc and the Lyapunov check against scipy."""

import numpy as np
import pyadrc
import pytest
from scipy.linalg import solve_continuous_lyapunov

from pneumarm import Leso, leso_lyapunov


@pytest.mark.parametrize("wo, b0, period", [(50.0, 2.0, 1e-3), (120.0, 0.002, 1e-3), (20.0, 5.0, 5e-3)])
def test_matches_pyadrc(wo, b0, period):
    wc = 10.0
    ref = pyadrc.StateSpace(order=2, delta=period, b0=b0, w_cl=wc, k_eso=wo / wc)
    ours = Leso(wo, b0, period)
    rng = np.random.default_rng(3)
    y = np.cumsum(rng.normal(size=2000)) * 1e-3
    u = rng.normal(size=2000)
    expected = []
    for k in range(len(y)):
        ref._update_eso(y[k], u[k])
        expected.append(ref.xhat.ravel().copy())
    got = ours.run(y, u)
    np.testing.assert_allclose(got, np.array(expected), rtol=1e-9, atol=1e-9)


def test_discrete_poles_at_exp_minus_wo_t():
    wo, t = 80.0, 1e-3
    leso = Leso(wo, 1.0, t)
    l = np.array(leso.gains).reshape(3, 1)
    phi = np.array([[1, t, t * t / 2], [0, 1, t], [0, 0, 1]])
    h = np.array([[1.0, 0.0, 0.0]])
    error_map = phi - l @ h @ phi
    np.testing.assert_allclose(np.poly(error_map), np.poly([np.exp(-wo * t)] * 3), atol=1e-12)


def test_step_and_batch_agree():
    a, b = Leso(40.0, 1.5, 1e-3), Leso(40.0, 1.5, 1e-3)
    y, u = np.sin(np.arange(100) * 0.01), np.cos(np.arange(100) * 0.02)
    rows = [a.update(yk, uk) for yk, uk in zip(y, u)]
    np.testing.assert_array_equal(np.array(rows), b.run(y, u))


def test_rejects_bad_input():
    with pytest.raises(ValueError, match="observer_bandwidth"):
        Leso(-1.0, 1.0, 1e-3)
    with pytest.raises(ValueError, match="measurement"):
        Leso(10.0, 1.0, 1e-3).update(float("nan"), 0.0)
    with pytest.raises(ValueError, match="samples"):
        Leso(10.0, 1.0, 1e-3).run(np.zeros(3), np.zeros(4))


@pytest.mark.parametrize("wo", [5.0, 60.0, 300.0])
def test_eq17_against_scipy(wo):
    beta = [3 * wo, 3 * wo**2, wo**3]
    q = np.diag([1.0, 2.0, 3.0])
    got = leso_lyapunov(beta, q.tolist(), 0.5)
    a = np.array([[-beta[0], 1, 0], [-beta[1], 0, 1], [-beta[2], 0, 0]])
    p = solve_continuous_lyapunov(a.T, -q)
    np.testing.assert_allclose(got["p"], p, rtol=1e-8, atol=1e-12 * np.abs(p).max())
    assert got["positive_definite"]
    assert got["lambda_max_p"] == pytest.approx(np.linalg.eigvalsh(p).max(), rel=1e-8)
    assert got["decay_rate"] == pytest.approx((1.0 - 0.5) / np.linalg.eigvalsh(p).max(), rel=1e-8)


def test_eq17_unstable_gains_not_certified():
    assert not leso_lyapunov([-1.0, 2.0, 1.0], np.eye(3).tolist())["positive_definite"]
