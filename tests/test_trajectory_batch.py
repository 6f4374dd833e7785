"""The joint references' rates, solved for all samples at once, bit for bit against the same rates solved
sample by sample with ``np.linalg.lstsq`` and ``np.linalg.pinv`` (the textbook ``q̇ = J⁺ v``,
``q̈ = J⁺ (a - J̇ q̇)`` plus, on a redundant arm, the null-space turn
``(I - J⁺J) J̇ᵀ (J Jᵀ)⁻¹ v``), written out here one sample at a time."""

from pathlib import Path

import numpy as np
import pytest

from pneumarm import description, kinematics, trajectory

EXAMPLES = Path(__file__).parent.parent / "examples"


def _per_sample(arm, ref: trajectory.JointReference) -> tuple[np.ndarray, np.ndarray]:
    """q̇ and q̈ of every path sample at the reference's own angles, one lstsq at a time."""
    angles = ref.reference[ref.path_start:, :, 0]
    n = angles.shape[1]
    rows = 6 if n >= 6 else 3
    qds, qdds = [], []
    for q, v, a in zip(angles, ref.path.velocity, ref.path.acceleration):
        twist = np.concatenate([v, np.zeros(3)])[:rows]
        accel = np.concatenate([a, np.zeros(3)])[:rows]
        jac = np.array(arm.jacobian(q.tolist()))[:rows]
        qd = np.linalg.lstsq(jac, twist, rcond=None)[0]
        jd = np.array(arm.jacobian_derivative(q.tolist(), qd.tolist()))[:rows]
        qdd = np.linalg.lstsq(jac, accel - jd @ qd, rcond=None)[0]
        if n > rows:
            pinv = np.linalg.pinv(jac)
            qdd = qdd + (np.eye(n) - pinv @ jac) @ jd.T @ np.linalg.solve(jac @ jac.T, twist)
        qds.append(qd)
        qdds.append(qdd)
    return np.array(qds), np.array(qdds)


@pytest.mark.parametrize("stacked", [True, False], ids=["numpy-ufunc", "fallback"])
@pytest.mark.parametrize("config, joints", [(None, 6), ("arm_4dof.toml", 4), ("planar_2dof.toml", 2)])
def test_batched_rates_equal_the_per_sample_least_squares(config, joints, stacked, monkeypatch):
    """The paper's 6R (square J), the 4-joint arm (redundant: three position rows) and the
    planar 2-joint arm (fewer joints than rows: least squares proper); with numpy's stacked
    ufunc and with the per-sample fallback used where a numpy lacks it."""
    if not stacked:
        monkeypatch.setattr(trajectory, "_stacked_lstsq", None)
    desc = description.load(None if config is None else EXAMPLES / config,
                            ["experiments.tracking.laps=1", "experiments.tracking.lap_time=2.0"])
    arm = kinematics.tracked(desc)
    ref = trajectory.from_description(desc, arm)
    path = ref.reference[ref.path_start:]
    assert path.shape[1] == joints
    qd, qdd = _per_sample(arm, ref)
    scale_v, scale_a = np.abs(qd).max(), np.abs(qdd).max()
    assert scale_v > 0.1 and scale_a > 0.1   # the path moves every sample's rates away from zero
    np.testing.assert_array_equal(path[:, :, 1], qd)   # the same LAPACK routine per sample: bit for bit
    np.testing.assert_array_equal(path[:, :, 2], qdd)
