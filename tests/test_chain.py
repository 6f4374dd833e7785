"""General serial chains against roboticstoolbox-python (FK, Jacobian, ik_LM) and pinocchio."""

import math

import numpy as np
import pytest
import roboticstoolbox as rtb
from scipy.spatial.transform import Rotation

from pneumarm import Arm, Chain

D2, A2, D4 = 0.06, 0.30, 0.25
TOL = 1e-6          # IK success: position (m) and orientation (rad) error, checked with rtb


def random_rows(rng, n):
    return [(rng.uniform(-3, 3), rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-3, 3)) for _ in range(n)]


@pytest.mark.parametrize("n", [3, 4, 5, 6, 7])
def test_modified_and_standard_dh_match_roboticstoolbox(n):
    rng = np.random.default_rng(n)
    for _ in range(5):
        m = random_rows(rng, n)
        s = random_rows(rng, n)   # read as (d, offset, a, alpha)
        ours_m = Chain.from_modified_dh(m)
        ours_s = Chain.from_standard_dh(s)
        ref_m = rtb.DHRobot([rtb.RevoluteMDH(alpha=al, a=a, d=d, offset=o) for al, a, d, o in m])
        ref_s = rtb.DHRobot([rtb.RevoluteDH(d=d, offset=o, a=a, alpha=al) for d, o, a, al in s])
        for q in rng.uniform(-math.pi, math.pi, size=(40, n)):
            for ours, ref in [(ours_m, ref_m), (ours_s, ref_s)]:
                np.testing.assert_allclose(ours.forward(q.tolist()), ref.fkine(q).A, atol=1e-12)
                np.testing.assert_allclose(ours.jacobian(q.tolist()), ref.jacob0(q), atol=1e-12)
                j = ref.jacob0(q)
                jv = j[:3]
                # Squared: sqrt amplifies rounding of a near-zero determinant.
                expected = np.linalg.det(j @ j.T if n >= 6 else jv @ jv.T)
                assert ours.manipulability(q.tolist()) ** 2 == pytest.approx(expected, rel=1e-9, abs=1e-12)


def test_the_reference_arm_as_a_chain_equals_arm():
    arm = Arm(D2, A2, D4)
    table = arm.dh_table()
    chain = Chain.from_modified_dh([r[:4] for r in table], [tuple(r[4:]) for r in table])
    assert chain.limits == arm.limits
    q = np.random.default_rng(3).uniform(-math.pi, math.pi, size=(500, 6))
    batch = chain.forward_batch(q)
    for k, qk in enumerate(q.tolist()):
        np.testing.assert_allclose(chain.forward(qk), arm.forward(qk), atol=1e-12)
        np.testing.assert_array_equal(batch[k], np.array(chain.forward(qk)))
        np.testing.assert_allclose(chain.jacobian(qk), arm.jacobian(qk), atol=1e-12)
        np.testing.assert_allclose(chain.frames(qk), arm.frames(qk), atol=1e-12)


def test_jacobian_derivative_matches_central_differences():
    rng = np.random.default_rng(8)
    tool = np.eye(4)
    tool[:3, :3], tool[:3, 3] = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix(), [0.1, 0.0, 0.05]
    chain = Chain.from_modified_dh(random_rows(rng, 7), tool=tool.tolist())
    h = 1e-6
    for _ in range(50):
        q, qd = rng.uniform(-3, 3, 7), rng.uniform(-2, 2, 7)
        numeric = (np.array(chain.jacobian((q + h * qd).tolist())) - np.array(chain.jacobian((q - h * qd).tolist()))) / (2 * h)
        np.testing.assert_allclose(chain.jacobian_derivative(q.tolist(), qd.tolist()), numeric, atol=1e-7)


def test_a_tool_on_arm_moves_forward_and_inverse_to_the_tool_point():
    tool = np.eye(4)
    tool[:3, :3] = Rotation.from_euler("xyz", [0.2, -0.4, 0.9]).as_matrix()
    tool[:3, 3] = [0.01, -0.02, 0.12]
    plain, tooled = Arm(D2, A2, D4), Arm(D2, A2, D4, tool=tool.tolist())
    for q in np.random.default_rng(5).uniform(-math.pi, math.pi, size=(100, 6)).tolist():
        target = np.array(plain.forward(q)) @ tool
        np.testing.assert_allclose(tooled.forward(q), target, atol=1e-12)
        np.testing.assert_allclose(tooled.frames(q), plain.frames(q), atol=0)
        result = tooled.inverse(target.tolist())
        assert result["reachable"]
        for s in result["solutions"]:
            np.testing.assert_allclose(np.array(plain.forward(s["angles"])) @ tool, target, atol=1e-9)
    with pytest.raises(ValueError, match=r"^invalid tool.rotation = 7: valid range is \[0, 1e-9\]$"):
        Arm(D2, A2, D4, tool=np.diag([2.0, 2.0, 2.0, 1.0]).tolist())


def rtb_solved(ets, q, target, lo, hi, position_only):
    """Success as both solvers are judged: rtb's own FK within TOL of the target, in limits."""
    if q is None or np.any(q < lo - 1e-12) or np.any(q > hi + 1e-12):
        return False
    got = ets.eval(q)
    if np.linalg.norm(got[:3, 3] - target[:3, 3]) > TOL:
        return False
    return position_only or Rotation.from_matrix(got[:3, :3].T @ target[:3, :3]).magnitude() <= TOL


def panda(n):
    """The first ``n`` links of roboticstoolbox's DH Panda (all seven with its tool)."""
    robot = rtb.models.DH.Panda()
    tool = robot.tool.A if n == 7 else np.eye(4)
    links = robot.links[:n]
    ref = rtb.DHRobot([rtb.RevoluteMDH(alpha=l.alpha, a=l.a, d=l.d, offset=l.offset, qlim=l.qlim) for l in links], tool=tool)
    ours = Chain.from_modified_dh([(l.alpha, l.a, l.d, l.offset) for l in links], [tuple(l.qlim) for l in links], tool.tolist())
    return ref, ours.with_ik_options(position_tolerance=TOL, orientation_tolerance=TOL)


@pytest.mark.parametrize("n", [7, 5])
def test_ik_succeeds_at_least_as_often_as_ik_lm_and_reproduces_targets(n):
    ref, ours = panda(n)
    ets = ref.ets()
    lo, hi = ref.qlim
    position_only = n < 6
    mask = [1, 1, 1, 0, 0, 0] if position_only else [1] * 6
    rng = np.random.default_rng(11)
    targets = [ref.fkine(q).A for q in rng.uniform(lo, hi, size=(60, n))]
    np.testing.assert_allclose(ours.forward(((lo + hi) / 2).tolist()), ref.fkine((lo + hi) / 2).A, atol=1e-12)
    theirs = mine = 0
    batch = ours.inverse_batch(np.array(targets))
    for k, target in enumerate(targets):
        s = ets.ik_LM(target, tol=TOL**2 / 2, slimit=100, mask=mask, joint_limits=True)
        theirs += s.success and rtb_solved(ets, s.q, target, lo, hi, position_only)
        result = ours.inverse(target.tolist())
        if result["reachable"]:
            q = np.array(result["solutions"][0]["angles"])
            assert rtb_solved(ets, q, target, lo, hi, position_only)
            mine += 1
            np.testing.assert_array_equal(batch["angles"][k, 0], q)
        assert batch["count"][k] == result["reachable"]
    assert mine >= theirs, (mine, theirs)
    assert mine == len(targets)


def test_targets_beyond_the_reach_are_unreachable():
    ref, ours = panda(7)
    quick = ours.with_ik_options(restarts=5)
    far = np.eye(4)
    far[:3, 3] = [2.0, 0.5, 0.3]
    result = quick.inverse(far.tolist())
    assert not result["reachable"] and result["solutions"] == []
    assert result["distance"] >= np.linalg.norm(far[:3, 3]) - 1.2    # the Panda reaches < 1.2 m
    best = np.array(result["best_angles"])
    assert np.all(best >= ref.qlim[0]) and np.all(best <= ref.qlim[1])
    assert quick.nearest(far.tolist(), [0.0] * 7) is None
    _, five = panda(5)
    assert not five.with_ik_options(restarts=5).inverse_position([0.0, 0.0, 3.0])["reachable"]


def test_nearest_follows_a_path_from_its_seed():
    _, ours = panda(7)
    q = np.array([0.2, -0.3, 0.1, -1.8, 0.2, 1.6, 0.4])
    seed = q.tolist()
    for step in range(20):
        q = q + 0.01
        target = np.array(ours.forward(q.tolist()))
        got = ours.nearest(target.tolist(), seed)
        assert got is not None
        assert np.max(np.abs(np.array(got) - np.array(seed))) < 0.05, "stayed on the seed's branch"
        np.testing.assert_allclose(ours.forward(got), target, atol=1e-6)
        seed = got


@pytest.mark.parametrize("build, message", [
    (lambda: Chain.from_modified_dh([(0, 0, 0.1, 0), (0, 0, 0.1, 0), (0, 0, 0.1, 0), (float("nan"), 0, 0, 0)]),
     r"^invalid rows\[3\].alpha = NaN: valid range is \(-inf, inf\)$"),
    (lambda: Chain.from_standard_dh([(0, 0, 0.1, 0)] * 2, [(-1, 1), (1, -1)]), r"^invalid rows\[1\].max = -1: valid range is \[1, inf\)$"),
    (lambda: Chain.from_modified_dh([(0, 0, 0.1, 0)] * 8), r"^invalid joints = 8: valid range is \[1, 7\]$"),
    (lambda: Chain.from_modified_dh([]), r"^invalid joints = 0: valid range is \[1, 7\]$"),
    (lambda: Chain.from_modified_dh([(0, 0, 0.1, 0)] * 2, [(-1, 1)]), r"^invalid limits: expected 2 \(min, max\) pairs"),
    (lambda: Chain([np.eye(4).tolist(), (np.eye(4) * 1.001).tolist()], [0, 0], [(-1, 1)] * 2), r"^invalid fixed\[1\]: bottom row"),
    (lambda: Chain([np.eye(4).tolist(), np.diag([1.0, 1.001, 1.0, 1.0]).tolist()], [0, 0], [(-1, 1)] * 2), r"^invalid fixed\[1\].rotation = "),
    (lambda: Chain([np.eye(4).tolist()], [0.0, 0.0], [(-1, 1)]), r"^invalid offsets \(length\) = 2: valid range is \[1, 1\]$"),
    (lambda: Chain.from_modified_dh([(0, 0, 0.1, 0)]).forward([0.0, 1.0]), r"^q: expected 1 values, got 2$"),
    (lambda: Chain.from_modified_dh([(0, 0, 0.1, 0)]).with_ik_options(damping=0.0), r"^invalid damping = 0: valid range is \(0, inf\)$"),
])
def test_bad_input_names_the_parameter(build, message):
    with pytest.raises(ValueError, match=message):
        build()


def test_the_shipped_arm_through_its_urdf_equals_arm():
    from pneumarm import description, export, kinematics
    from pneumarm.urdf import chain_from_urdf
    desc = description.load()
    arm = kinematics.chain(desc.model)   # the URDF ends at the tool point, on a fixed joint
    chain, names, limits = chain_from_urdf(export.urdf(desc))
    assert names == list(desc.names) and limits == arm.limits
    for q in np.random.default_rng(4).uniform(-math.pi, math.pi, size=(300, 6)).tolist():
        np.testing.assert_allclose(chain.forward(q), arm.forward(q), atol=1e-12)
        np.testing.assert_allclose(chain.frames(q), arm.frames(q), atol=1e-12)


def random_urdf(rng, movable):
    """A serial URDF of ``movable`` revolute joints (random origins, unit axes, some exactly
    ±z or x) with fixed joints between some of them and at the tip."""
    parts, link = ['<robot name="random">', '<link name="l0"/>'], 0
    axes = []
    for i in range(movable):
        kinds = ["revolute"] if rng.uniform() < 0.6 else ["fixed", "revolute"]
        for kind in kinds:
            xyz = " ".join(f"{v:.17g}" for v in rng.uniform(-0.4, 0.4, 3))
            rpy = " ".join(f"{v:.17g}" for v in rng.uniform(-3, 3, 3))
            axis = [np.array([0, 0, 1.0]), np.array([0, 0, -1.0]), np.array([1.0, 0, 0]), rng.normal(size=3)][rng.integers(4)]
            body = f'<origin xyz="{xyz}" rpy="{rpy}"/>'
            if kind == "revolute":
                axes.append(axis / np.linalg.norm(axis))
                body += f'<axis xyz="{" ".join(f"{v:.17g}" for v in axis)}"/><limit lower="-2" upper="2" effort="1" velocity="1"/>'
            parts += [f'<link name="l{link + 1}"/>',
                      f'<joint name="{kind[0]}{link}" type="{kind}"><parent link="l{link}"/><child link="l{link + 1}"/>{body}</joint>']
            link += 1
    parts += ['<link name="tip"/>', f'<joint name="tool" type="fixed"><parent link="l{link}"/><child link="tip"/>'
              f'<origin xyz="0.05 -0.02 0.1" rpy="0.3 0.2 -0.1"/></joint>', "</robot>"]
    return "".join(parts), axes


@pytest.mark.parametrize("movable", [1, 3, 5, 7])
def test_random_urdf_chains_match_pinocchio(movable):
    import pinocchio as pin
    from pneumarm.urdf import chain_from_urdf
    rng = np.random.default_rng(movable)
    for _ in range(5):
        text, axes = random_urdf(rng, movable)
        chain, names, limits = chain_from_urdf(text)
        assert len(names) == movable and limits == [(-2.0, 2.0)] * movable
        model = pin.buildModelFromXML(text)
        data = model.createData()
        tip = model.getFrameId("tip")
        for q in rng.uniform(-2, 2, size=(30, movable)):
            pin.forwardKinematics(model, data, q)
            pin.updateFramePlacements(model, data)
            np.testing.assert_allclose(chain.forward(q.tolist()), data.oMf[tip].homogeneous, atol=1e-12)
            for i, frame in enumerate(np.array(chain.frames(q.tolist()))):
                joint = data.oMi[i + 1]
                np.testing.assert_allclose(frame[:3, 3], joint.translation, atol=1e-12)
                np.testing.assert_allclose(frame[:3, 2], joint.rotation @ axes[i], atol=1e-12)


def test_a_continuous_joint_gets_a_full_turn_and_names_are_kept():
    from pneumarm.urdf import chain_from_urdf
    text = ('<robot name="c"><link name="a"/><link name="b"/>'
            '<joint name="spin" type="continuous"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/></joint></robot>')
    chain, names, limits = chain_from_urdf(text)
    assert names == ["spin"] and limits == [(-math.pi, math.pi)]


BAD = '<robot name="b"><link name="a"/><link name="b"/>{}</robot>'
BRANCHED = '<robot name="b"><link name="a"/><link name="b"/><link name="c"/>{}</robot>'
JOINT = '<joint name="{}" type="{}"><parent link="{}"/><child link="{}"/>{}</joint>'
LIMIT = '<limit lower="-1" upper="1"/>'


@pytest.mark.parametrize("text, kwargs, message", [
    (BAD.format(JOINT.format("slide", "prismatic", "a", "b", LIMIT)), {}, r"^joint 'slide': type 'prismatic' is not supported"),
    (BAD.format(JOINT.format("free", "floating", "a", "b", "")), {}, r"^joint 'free': type 'floating' is not supported"),
    (BRANCHED.format(JOINT.format("j1", "revolute", "a", "b", LIMIT) + JOINT.format("j2", "revolute", "a", "c", LIMIT)), {},
     r"^link 'a': branches into joints \['j1', 'j2'\]; give tip_link"),
    (BAD.format(JOINT.format("j1", "revolute", "a", "b", "")), {}, r"^joint 'j1': a revolute joint needs <limit"),
    (BAD.format(JOINT.format("j1", "revolute", "a", "x", LIMIT)), {}, r"^joint 'j1': child link 'x' is not a <link>"),
    (BAD.format(JOINT.format("j1", "revolute", "a", "b", '<axis xyz="0 0 0"/>' + LIMIT)), {}, r"^joint 'j1' <axis>: xyz must not be zero$"),
    (BAD.format(JOINT.format("j1", "revolute", "a", "b", '<origin xyz="0 1"/>' + LIMIT)), {}, r"^joint 'j1' <origin>: xyz='0 1' must be three"),
    (BAD.format(JOINT.format("j1", "fixed", "a", "b", "")), {}, r"^URDF: no revolute or continuous joint"),
    (BRANCHED.format(JOINT.format("j1", "revolute", "a", "b", LIMIT)), {"base_link": "a", "tip_link": "c"}, r"^tip_link 'c' is not below base_link 'a'$"),
    (BRANCHED.format(JOINT.format("j1", "revolute", "a", "b", LIMIT)), {}, r"^URDF: 2 root links \['a', 'c'\]; give base_link$"),
    ("<robot><link", {}, r"^URDF: not well-formed XML"),
    ("/no/such/file.urdf", {}, r"^URDF: '/no/such/file.urdf' is neither XML nor an existing file$"),
])
def test_malformed_urdf_gives_one_line_errors(text, kwargs, message):
    from pneumarm.urdf import chain_from_urdf
    with pytest.raises(ValueError, match=message) as e:
        chain_from_urdf(text, **kwargs)
    assert "\n" not in str(e.value)
