"""The batch kernels against an independent oracle: pinocchio's forward kinematics of the
URDF we export (the tool point a fixed frame), and the memory they write into."""

import numpy as np
import pinocchio as pin

from pneumarm import export, kinematics


def _numpy_owned(a: np.ndarray) -> bool:
    return a.base is None and a.flags.owndata and a.flags.c_contiguous and a.flags.writeable


def test_forward_batch_matches_pinocchio_from_the_exported_urdf(desc):
    """Structured FK with the polynomial sincos, over all cores (9003 poses: whole blocks of 8
    and a remainder, split over threads), within 1e-12 of pinocchio for the tool point; also
    for angles far outside the limits (libm's range reduction for |θ| > 1e5 rad)."""
    arm = kinematics.chain(desc.model)
    model = pin.buildModelFromXML(export.urdf(desc))
    data = model.createData()
    tool = model.getFrameId(model.frames[-1].name)
    lo, hi = np.array(arm.limits).T
    rng = np.random.default_rng(4)
    q = rng.uniform(lo, hi, size=(9003, 6))
    q[:50] = rng.uniform(-30.0, 30.0, size=(50, 6))
    q[50:58] = rng.uniform(-1e7, 1e7, size=(8, 6))
    out = arm.forward_batch(q)
    assert out.shape == (9003, 4, 4) and _numpy_owned(out)
    for k in list(range(0, 9003, 61)) + list(range(58)) + [9002]:
        pin.framesForwardKinematics(model, data, q[k])
        tol = 1e-12 if k >= 50 else 1e-8   # 1e7 rad carries ~1e-9 rad of its own rounding
        np.testing.assert_allclose(out[k], data.oMf[tool].homogeneous, atol=tol, err_msg=f"pose {k}")


def test_inverse_batch_returns_numpy_owned_arrays(desc):
    """Every output of inverse_batch is an array numpy allocated, of the documented dtype,
    serial and over threads; every branch reproduces its target pose."""
    arm = kinematics.chain(desc.model, tool=False)
    lo, hi = np.array(arm.limits).T
    for n in (3, 9000):
        poses = arm.forward_batch(np.random.default_rng(n).uniform(lo, hi, size=(n, 6)))
        out = arm.inverse_batch(poses)
        for key, dtype in (("angles", np.float64), ("count", np.uintp), ("within_limits", np.bool_),
                           ("wrist_singular", np.bool_), ("distance", np.float64)):
            assert _numpy_owned(out[key]) and out[key].dtype == dtype, key
        assert out["angles"].shape == (n, 8, 6) and (out["count"] >= 1).all() and (out["distance"] == 0).all()
        for k in range(0, n, max(1, n // 40)):
            for b in range(out["count"][k]):
                np.testing.assert_allclose(arm.forward(out["angles"][k, b].tolist()), poses[k], atol=1e-9)


def test_forward_batch_into_out_reuses_the_array_and_rejects_a_wrong_one(desc):
    """``out=`` is written and returned (same values as a fresh array, no new allocation);
    a wrong shape, dtype, layout or type is one clear ValueError naming ``out``."""
    import pytest

    arm = kinematics.chain(desc.model)
    q = np.random.default_rng(8).uniform(-1.0, 1.0, size=(9001, 6))
    out = np.full((9001, 4, 4), np.nan)
    assert arm.forward_batch(q, out=out) is out
    np.testing.assert_array_equal(out, arm.forward_batch(q))
    for bad, what in ((np.empty((9001, 4, 3)), "shape"), (np.empty((9001, 4, 4), np.float32), "float32"),
                      (np.empty((4, 4, 9001)).transpose(2, 0, 1), "not C-contiguous"), ([0.0], "list")):
        with pytest.raises(ValueError, match=rf"^out: expected a C-contiguous \(9001, 4, 4\) float64 array, got .*{what}"):
            arm.forward_batch(q, out=bad)


def test_the_paper_arm_and_a_general_chain_refuse_bad_batches_alike():
    """One line naming what is wrong, from the 6R ``Arm`` and a 3-joint ``Chain`` alike: the
    angles' columns, a non-finite angle, the poses' shape, a non-finite pose entry."""
    import pytest

    from pneumarm._core import Arm, Chain

    for body, n in ((Arm(0.1, 0.3, 0.3), 6), (Chain.from_modified_dh([[0, 0, 0.1, 0], [0, 0.3, 0, 0], [0, 0.2, 0, 0]]), 3)):
        with pytest.raises(ValueError, match=rf"^expected an \(N, {n}\) array, got \[2, 5\]$"):
            body.forward_batch(np.zeros((2, 5)))
        angles = np.zeros((2, n))
        angles[1, n - 1] = np.nan
        with pytest.raises(ValueError, match=r"^joint angles must be finite; found NaN$"):
            body.forward_batch(angles)
        with pytest.raises(ValueError, match=r"^expected an \(N, 4, 4\) array of poses, got \[2, 3, 4\]$"):
            body.inverse_batch(np.zeros((2, 3, 4)))
        poses = np.tile(np.eye(4), (2, 1, 1))
        poses[0, 2, 3] = np.inf
        with pytest.raises(ValueError, match=r"^poses must be finite; found inf$"):
            body.inverse_batch(poses)
