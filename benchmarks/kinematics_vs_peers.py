"""Forward and inverse kinematics: pneumarm against roboticstoolbox-python and pinocchio.

Run: ``python benchmarks/kinematics_vs_peers.py`` (after ``bash scripts/setup``). The same arm
(the shipped description: Table 1, Eq. 6 offsets, joint limits) in all three: roboticstoolbox
as ``RevoluteMDH`` links with its C++ ``ETS`` built once, pinocchio from our URDF export. Prints
median times over repeats and ratios, and the IK success rates on the same reachable targets.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import roboticstoolbox as rtb

from timing import per_call

from pneumarm import description, export, kinematics

N_FK, N_IK, N_BATCH = 20000, 300, 4096




def main() -> None:
    desc = description.load()
    arm = kinematics.chain(desc.model, tool=False)
    limits = np.array(arm.limits)
    rows = arm.dh_table()
    robot = rtb.DHRobot([rtb.RevoluteMDH(alpha=al, a=a, d=d, offset=off, qlim=[lo, hi]) for al, a, d, off, lo, hi in rows])
    ets = robot.ets()
    model = pin.buildModelFromXML(export.urdf(desc))
    data = model.createData()
    rng = np.random.default_rng(0)
    q = rng.uniform(limits[:, 0], limits[:, 1], size=(N_FK, 6))
    ql = q.tolist()
    last = model.njoints - 1

    for k in range(20):  # the three agree on the pose before anything is timed
        pin.forwardKinematics(model, data, q[k])
        np.testing.assert_allclose(data.oMi[last].homogeneous, np.array(arm.forward(ql[k])), atol=1e-12)
        np.testing.assert_allclose(ets.fkine(q[k]).A, np.array(arm.forward(ql[k])), atol=1e-12)

    def ours_fk():
        for v in ql:
            arm.forward(v)

    def pin_fk():
        for v in q:
            pin.forwardKinematics(model, data, v)
            data.oMi[last].homogeneous

    def rtb_fk():
        for v in q:
            ets.fkine(v)

    batch = q[:N_BATCH].copy()
    big = rng.uniform(limits[:, 0], limits[:, 1], size=(1_000_000, 6))
    fk = {
        "pneumarm Arm.forward (one call, list in, 4x4 list out)": per_call(ours_fk, N_FK),
        "pinocchio forwardKinematics + oMi[6].homogeneous": per_call(pin_fk, N_FK),
        "roboticstoolbox ets.fkine (C++, SE3 out)": per_call(rtb_fk, N_FK),
        f"pneumarm Arm.forward_batch, {N_BATCH} poses (one core)": per_call(lambda: arm.forward_batch(batch), N_BATCH),
        f"roboticstoolbox ets.fkine, {N_BATCH} poses in one call": per_call(lambda: ets.fkine(batch), N_BATCH),
        "pneumarm Arm.forward_batch, 1,000,000 poses (all cores)": per_call(lambda: arm.forward_batch(big), len(big)),
    }

    targets = [arm.forward(v) for v in q[:N_IK].tolist()]
    reached = lambda sol, t: np.abs(np.array(arm.forward(list(sol))) - np.array(t)).max() < 1e-6

    def ours_ik():
        for t in targets:
            arm.inverse(t)

    seed = [0.0] * 6

    def ours_nearest():
        for t in targets:
            arm.nearest(t, seed)

    stacked = np.array(targets)
    tight = dict(tol=1e-14)

    def rtb_ik(**kw):
        for t in targets:
            ets.ik_LM(np.array(t), **kw)

    # Success = a returned within-limits solution reproduces the pose to 1e-6 (m and rotation
    # entries). ik_LM's default tol (1e-6 on half the squared error) stops with pose errors
    # up to ~1e-3, so it is timed both at its default and with tol=1e-14, which meets 1e-6.
    ours_ok = sum(any(s["within_limits"] and reached(s["angles"], t) for s in arm.inverse(t)["solutions"]) for t in targets)
    rtb_ok = {name: sum(bool(s.success) and reached(s.q, t) for t in targets for s in [ets.ik_LM(np.array(t), **kw)])
              for name, kw in (("default", {}), ("tight", tight))}
    ik = {
        "pneumarm Arm.inverse (every branch, dict out)": (per_call(ours_ik, N_IK), ours_ok),
        "pneumarm Arm.nearest (one branch, nearest a seed)": (per_call(ours_nearest, N_IK), ours_ok),
        f"pneumarm Arm.inverse_batch, {N_IK} poses (every branch)": (per_call(lambda: arm.inverse_batch(stacked), N_IK), ours_ok),
        "roboticstoolbox ets.ik_LM, default tol (C++, one solution)": (per_call(rtb_ik, N_IK), rtb_ok["default"]),
        "roboticstoolbox ets.ik_LM, tol=1e-14": (per_call(lambda: rtb_ik(**tight), N_IK), rtb_ok["tight"]),
    }

    base = fk["pinocchio forwardKinematics + oMi[6].homogeneous"]
    print("| forward kinematics | median ns/pose | pinocchio / this |\n|---|---|---|")
    for name, t in fk.items():
        print(f"| {name} | {t * 1e9:.0f} | {base / t:.2f} |")
    lm = ik["roboticstoolbox ets.ik_LM, default tol (C++, one solution)"][0]
    print(f"\n| inverse kinematics ({N_IK} targets within limits) | median µs/solve | ik_LM default / this | success (error < 1e-6) |\n|---|---|---|---|")
    for name, (t, ok) in ik.items():
        print(f"| {name} | {t * 1e6:.2f} | {lm / t:.0f} | {ok / N_IK:.1%} |")


if __name__ == "__main__":
    main()
