"""Kinematics against roboticstoolbox-python and the paper's closed forms (Eqs. 6, 8)."""

import math

import numpy as np
import pytest
import roboticstoolbox as rtb
from hypothesis import given, settings
from hypothesis import strategies as st
from spatialmath import SE3

from pneumarm import Arm, dh_to_modified, dh_to_standard
from pneumarm.cli import main

D2, A2, D4 = 0.06, 0.30, 0.25


@pytest.fixture(scope="module")
def arm():
    return Arm(D2, A2, D4)


@pytest.fixture(scope="module")
def rtb_robot():
    links = [
        rtb.RevoluteMDH(alpha=0.0, a=0.0, d=0.0),
        rtb.RevoluteMDH(alpha=-math.pi / 2, a=0.0, d=D2, offset=math.pi / 2),
        rtb.RevoluteMDH(alpha=math.pi, a=A2, d=0.0, offset=-math.pi / 2),
        rtb.RevoluteMDH(alpha=-math.pi / 2, a=0.0, d=D4),
        rtb.RevoluteMDH(alpha=math.pi / 2, a=0.0, d=0.0),
        rtb.RevoluteMDH(alpha=-math.pi / 2, a=0.0, d=0.0),
    ]
    return rtb.DHRobot(links)


def eq6(q):
    c1, s1, c2, s2, c3, s3 = math.cos(q[0]), math.sin(q[0]), math.cos(q[1]), math.sin(q[1]), math.cos(q[2]), math.sin(q[2])
    return np.array([
        -A2 * c1 * s2 - D2 * s1 + D4 * (c1 * c2 * s3 - c1 * s2 * c3),
        D2 * c1 + D4 * (c2 * s1 * s3 - c3 * s1 * s2) - A2 * s1 * s2,
        -D4 * (c2 * c3 + s2 * s3) - A2 * c2,
    ])


def test_forward_matches_roboticstoolbox_and_eq6(arm, rtb_robot):
    q = np.random.default_rng(1).uniform(-math.pi, math.pi, size=(1000, 6))
    batch = arm.forward_batch(q)
    for k in range(len(q)):
        expected = rtb_robot.fkine(q[k]).A
        np.testing.assert_allclose(np.array(arm.forward(q[k].tolist())), expected, atol=1e-12)
        np.testing.assert_array_equal(batch[k], np.array(arm.forward(q[k].tolist())))
        np.testing.assert_allclose(batch[k][:3, 3], eq6(q[k]), atol=1e-12)
        r2 = batch[k][:3, 3] @ batch[k][:3, 3]
        assert r2 == pytest.approx(A2**2 + 2 * A2 * D4 * math.cos(q[k][2]) + D2**2 + D4**2, abs=1e-12)


def test_jacobian_matches_roboticstoolbox(arm, rtb_robot):
    for q in np.random.default_rng(2).uniform(-math.pi, math.pi, size=(200, 6)):
        np.testing.assert_allclose(np.array(arm.jacobian(q.tolist())), rtb_robot.jacob0(q), atol=1e-12)


def test_manipulability_matches_roboticstoolbox(arm, rtb_robot):
    for q in np.random.default_rng(4).uniform(-math.pi, math.pi, size=(100, 6)):
        assert arm.manipulability(q.tolist()) == pytest.approx(rtb_robot.manipulability(q), rel=1e-9, abs=1e-12)
    assert arm.is_singular([0.1, 0.2, 0.0, 0.3, 0.4, 0.5])      # elbow stretched (sin θ3 = 0)
    assert arm.is_singular([0.1, 0.2, 0.7, 0.3, 0.0, 0.5])      # wrist (sin θ5 = 0)
    assert not arm.is_singular([0.1, 0.2, 0.7, 0.3, 0.4, 0.5])


angles = st.lists(st.floats(min_value=-math.pi, max_value=math.pi), min_size=6, max_size=6)


@settings(max_examples=300, deadline=None)
@given(angles)
def test_every_branch_reproduces_the_pose_and_none_is_missed(q):
    arm = Arm(D2, A2, D4)
    target = np.array(arm.forward(q))
    result = arm.inverse(target.tolist())
    assert result["reachable"]
    # Shoulder (rho = 0), elbow (sin θ3 = 0) and wrist (sin θ5 = 0) singularities: the closed
    # form goes through a square root of a vanishing quantity there, so angles carry about
    # sqrt(machine epsilon) of error, and the generating branch is one of a continuum.
    rho = -A2 * math.sin(q[1]) + D4 * math.sin(q[2] - q[1])
    singular = min(abs(rho), abs(math.sin(q[2])), abs(math.sin(q[4]))) < 1e-6
    # θ4 and θ6 come from the rows of R_3^6 scaled by sin θ5: the arm angles' error (up to
    # about 1e-7 rad next to the shoulder and elbow singularities) reaches them divided by
    # |sin θ5|, so their tolerance grows as the wrist approaches its singularity.
    wrist = max(1e-6, 1e-7 / max(abs(math.sin(q[4])), 1e-12))
    tolerance = np.array([1e-6, 1e-6, 1e-6, wrist, 1e-6, wrist])
    found = False
    for s in result["solutions"]:
        np.testing.assert_allclose(np.array(arm.forward(s["angles"])), target, atol=1e-6 if singular else 1e-9)
        diff = np.angle(np.exp(1j * (np.array(s["angles"]) - np.array(q))))
        found |= bool((np.abs(diff) < tolerance).all())
    assert found or singular, "the configuration that produced the pose is among the branches"


def test_unreachable_is_a_result_not_a_success(arm):
    r = arm.inverse_position([1.0, 0.0, 0.0])
    outer = math.hypot(D2, A2 + D4)
    assert not r["reachable"] and r["solutions"] == []
    assert r["distance"] == pytest.approx(1.0 - outer, abs=1e-12)
    inside = arm.inverse_position([0.0, 0.0, -0.3])  # inside the d2 cylinder
    assert not inside["reachable"] and inside["distance"] == pytest.approx(D2, abs=1e-12)


def test_wrist_singularity_sets_theta4_zero(arm):
    q = [0.3, -0.4, 0.9, 0.7, 0.0, -0.2]
    r = arm.inverse(arm.forward(q))
    singular = [s for s in r["solutions"] if s["wrist_singular"]]
    assert singular and all(s["angles"][3] == 0.0 for s in singular)
    for s in singular:
        np.testing.assert_allclose(np.array(arm.forward(s["angles"])), np.array(arm.forward(q)), atol=1e-9)


def test_bad_input(arm):
    with pytest.raises(ValueError, match="6 joint angles"):
        arm.forward([0.0] * 5)
    with pytest.raises(ValueError, match="angle"):
        arm.forward([0.0] * 5 + [float("nan")])
    with pytest.raises(ValueError, match="a2"):
        Arm(0.06, 0.0, 0.25)


def test_cli_verify_is_round_off(capsys):
    assert main(["kinematics", "verify"]) == 0
    err = float(capsys.readouterr().out.split("max error ")[1].split(" m")[0])
    assert err < 1e-12


def test_standard_dh_of_our_chain_matches_roboticstoolbox(arm):
    base, rows = dh_to_standard([r[:4] for r in arm.dh_table()])
    robot = rtb.DHRobot([rtb.RevoluteDH(d=d, offset=off, a=a, alpha=al) for d, off, a, al in rows],
                        base=SE3(np.array(base), check=False))
    for q in np.random.default_rng(5).uniform(-math.pi, math.pi, size=(1000, 6)):
        np.testing.assert_allclose(robot.fkine(q).A, np.array(arm.forward(q.tolist())), atol=1e-12)


def test_modified_dh_of_puma560_matches_its_standard_chain():
    puma = rtb.models.DH.Puma560()
    rows = [[l.d, l.offset, l.a, l.alpha] for l in puma.links]
    modified, tool = dh_to_modified(rows)
    mdh = rtb.DHRobot([rtb.RevoluteMDH(alpha=al, a=a, d=d, offset=off) for al, a, d, off in modified],
                      tool=SE3(np.array(tool), check=False))
    for q in np.random.default_rng(6).uniform(-math.pi, math.pi, size=(1000, 6)):
        np.testing.assert_allclose(mdh.fkine(q).A, puma.fkine(q).A, atol=1e-12)
    base, back = dh_to_standard(modified)
    np.testing.assert_allclose(np.array(base), np.eye(4), atol=1e-15)
    np.testing.assert_allclose(np.array(back)[:5], np.array(rows)[:5], atol=1e-15)


def test_dh_conversion_of_any_length_against_roboticstoolbox():
    rng = np.random.default_rng(7)
    for n in (1, 3, 7):
        rows = rng.uniform(-1.0, 1.0, size=(n, 4)).tolist()   # standard (d, offset, a, alpha)
        standard = rtb.DHRobot([rtb.RevoluteDH(d=d, offset=o, a=a, alpha=al) for d, o, a, al in rows])
        modified, tool = dh_to_modified(rows)
        assert len(modified) == n
        mdh = rtb.DHRobot([rtb.RevoluteMDH(alpha=al, a=a, d=d, offset=o) for al, a, d, o in modified],
                          tool=SE3(np.array(tool)))
        for q in rng.uniform(-math.pi, math.pi, size=(50, n)):
            np.testing.assert_allclose(mdh.fkine(q).A, standard.fkine(q).A, atol=1e-12)
    with pytest.raises(ValueError, match="expected 1 to 7 standard DH rows, got 8"):
        dh_to_modified([[0.0] * 4] * 8)
    with pytest.raises(ValueError, match="expected 1 to 7 modified DH rows, got 0"):
        dh_to_standard([])
    with pytest.raises(ValueError, match="modified DH row 3"):
        dh_to_standard([[0.0] * 4] * 2 + [[0.0, float("inf"), 0.0, 0.0]] + [[0.0] * 4] * 3)


def _table_rows(out: str) -> list[list[str]]:
    return [line.split() for line in out.splitlines() if line.strip()[:1].isdigit()]


def test_cli_shows_the_standard_table(capsys):
    """The reference chain in standard DH, by the regrouping rule by hand: each link takes the
    next modified row's a and α (the last none): a = (0, 0.3, 0, 0, 0, 0) m,
    α = (-90, 180, -90, 90, -90, 0) deg; d and the offsets stay with their joint."""
    assert main(["kinematics", "show", "--convention", "standard"]) == 0
    out = capsys.readouterr().out
    rows = _table_rows(out)
    assert "standard DH" in out and len(rows) == 6
    got = [(float(r[2]), float(r[3]), float(r[4]), float(r[5])) for r in rows]   # d, offset, a, alpha
    want = [(0.0, 0.0, 0.0, -90.0), (0.06, 90.0, 0.3, 180.0), (0.0, -90.0, 0.0, -90.0),
            (0.25, 0.0, 0.0, 90.0), (0.0, 0.0, 0.0, -90.0), (0.0, 0.0, 0.0, 0.0)]
    np.testing.assert_allclose(got, want, atol=1e-3)
    assert main(["kinematics", "show", "--convention", "standard", "--config", "examples/arm_4dof.toml"]) == 0
    assert len(_table_rows(capsys.readouterr().out)) == 4


def test_dense_numerical_search_finds_no_branch_we_miss():
    """On sampled targets, a multi-start numerical IK (scipy least squares from 100 seeds,
    bounded by the description's joint limits) finds no within-limits solution that is not
    one of our branches."""
    from scipy.optimize import least_squares

    from pneumarm import description, kinematics

    limited = kinematics.chain(description.load().model, tool=False)
    lo, hi = np.array(limited.limits).T
    rng = np.random.default_rng(8)

    def residual(q, target):
        return (np.array(limited.forward(q.tolist()))[:3] - target[:3]).ravel()

    checked = 0
    while checked < 12:
        q = rng.uniform(lo, hi)
        if limited.manipulability(q.tolist()) < 1e-3:
            continue
        target = np.array(limited.forward(q.tolist()))
        ours = [np.array(s["angles"]) for s in limited.inverse(target.tolist())["solutions"] if s["within_limits"]]
        assert ours, "the generating configuration is within limits, so some branch must be"
        for seed in rng.uniform(lo, hi, size=(100, 6)):
            fit = least_squares(residual, seed, args=(target,), bounds=(lo, hi), xtol=1e-15, ftol=1e-15, gtol=1e-15)
            if np.abs(fit.fun).max() > 1e-9:
                continue
            gap = min(np.abs(np.angle(np.exp(1j * (fit.x - s)))).max() for s in ours)
            assert gap < 1e-4, f"numerical solution {np.degrees(fit.x).round(3)} deg is not among our branches"
        checked += 1


def test_inverse_batch_equals_single_calls(arm):
    q = np.random.default_rng(9).uniform(-math.pi, math.pi, size=(50, 6))
    poses = np.array(arm.forward_batch(q))
    poses[7, :3, 3] = [2.0, 0.0, 0.0]  # out of reach
    batch = arm.inverse_batch(poses)
    for k, pose in enumerate(poses):
        single = arm.inverse(pose.tolist())
        assert batch["count"][k] == len(single["solutions"])
        assert batch["distance"][k] == pytest.approx(single["distance"], abs=0.0)
        for b, s in enumerate(single["solutions"]):
            np.testing.assert_array_equal(batch["angles"][k, b], s["angles"])
            assert batch["within_limits"][k, b] == s["within_limits"]
            assert batch["wrist_singular"][k, b] == s["wrist_singular"]
    assert batch["count"][7] == 0 and batch["distance"][7] > 1.0
    with pytest.raises(ValueError, match=r"\(N, 4, 4\)"):
        arm.inverse_batch(np.zeros((3, 3, 3)))


def test_nearest_position_is_the_closest_within_limits_branch():
    from pneumarm import description, kinematics

    limited = kinematics.chain(description.load().model, tool=False)
    rng = np.random.default_rng(11)
    for _ in range(50):
        target = np.array(limited.forward(rng.uniform(-1.0, 1.0, 6).tolist()))[:3, 3].tolist()
        seed = rng.uniform(-1.0, 1.0, 6).tolist()
        ok = [s["angles"] for s in limited.inverse_position(target)["solutions"] if s["within_limits"]]
        got = limited.nearest_position(target, seed)
        if not ok:
            assert got is None
            continue
        dist = lambda q: np.abs(np.angle(np.exp(1j * (np.array(q) - seed)))).sum()  # noqa: E731
        assert dist(got) == pytest.approx(min(dist(q) for q in ok), abs=1e-12) and got in ok
    assert limited.nearest_position([2.0, 0.0, 0.0], [0.0] * 6) is None


def test_pose_from_rpy_matches_scipy_extrinsic_xyz():
    from scipy.spatial.transform import Rotation

    from pneumarm import pose_from_rpy

    for roll, pitch, yaw in np.random.default_rng(12).uniform(-math.pi, math.pi, size=(100, 3)):
        pose = np.array(pose_from_rpy([0.1, -0.2, 0.3], roll, pitch, yaw))
        np.testing.assert_allclose(pose[:3, :3], Rotation.from_euler("xyz", [roll, pitch, yaw]).as_matrix(), atol=1e-14)
        np.testing.assert_array_equal(pose[:3, 3], [0.1, -0.2, 0.3])
    with pytest.raises(ValueError, match="pitch"):
        pose_from_rpy([0.0, 0.0, 0.0], 0.0, float("nan"), 0.0)
