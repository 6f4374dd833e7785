"""Forward and inverse kinematics: pneumarm against roboticstoolbox-python and pinocchio.

Run: ``python benchmarks/kinematics_vs_peers.py [--markdown] [--smoke]`` (after ``bash
scripts/setup``). The same arm
(the shipped description: Table 1, Eq. 6 offsets, joint limits) in all three: roboticstoolbox
as ``RevoluteMDH`` links with its C++ ``ETS`` built once, pinocchio from our URDF export. Prints
median times over repeats and ratios, and the IK success rates on the same reachable targets.
"""

from __future__ import annotations

import resource

import numpy as np
import pinocchio as pin
import roboticstoolbox as rtb

from sections import arguments, publish
from timing import REPEATS, cpu_per_call, per_call

from pneumarm import description, export, kinematics

N_FK, N_IK, N_BATCH, N_BIG = 20000, 300, 4096, 1_000_000


def main() -> None:
    args = arguments(__doc__, "kinematics_vs_peers")
    smoke = args.smoke
    n_fk, n_ik, n_batch, n_big, repeats = (40, 5, 16, 64, 1) if smoke else (N_FK, N_IK, N_BATCH, N_BIG, REPEATS)
    desc = description.load()
    arm = kinematics.chain(desc.model, tool=False)
    limits = np.array(arm.limits)
    rows = arm.dh_table()
    robot = rtb.DHRobot([rtb.RevoluteMDH(alpha=al, a=a, d=d, offset=off, qlim=[lo, hi]) for al, a, d, off, lo, hi in rows])
    ets = robot.ets()
    model = pin.buildModelFromXML(export.urdf(desc))
    data = model.createData()
    rng = np.random.default_rng(0)
    q = rng.uniform(limits[:, 0], limits[:, 1], size=(n_fk, 6))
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

    batch = q[:n_batch].copy()
    big = rng.uniform(limits[:, 0], limits[:, 1], size=(n_big, 6))
    fk = {
        "pneumarm `Arm.forward` (one call, list in, 4×4 list out)": per_call(ours_fk, n_fk, repeats),
        "pinocchio `forwardKinematics` + `oMi[6].homogeneous`": per_call(pin_fk, n_fk, repeats),
        "roboticstoolbox `ets.fkine` (C++, SE3 out)": per_call(rtb_fk, n_fk, repeats),
        f"pneumarm `Arm.forward_batch`, {n_batch} poses (one core)": per_call(lambda: arm.forward_batch(batch), n_batch, repeats),
        f"roboticstoolbox `ets.fkine`, {n_batch} poses in one call": per_call(lambda: ets.fkine(batch), n_batch, repeats),
        f"pneumarm `Arm.forward_batch`, {n_big:,} poses (all cores)": per_call(lambda: arm.forward_batch(big), n_big, repeats),
    }

    big_cpu = cpu_per_call(lambda: arm.forward_batch(big), n_big, repeats)
    reused = np.empty((n_big, 4, 4))
    big_out_cpu = cpu_per_call(lambda: arm.forward_batch(big, out=reused), n_big, repeats)
    arm.forward_batch(big)   # warm: the allocator's first large mapping
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    arm.forward_batch(big)
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults
    out_pages = n_big * 16 * 8 / 4096

    targets = [arm.forward(v) for v in q[:n_ik].tolist()]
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
    lm_default, lm_tight = "roboticstoolbox `ets.ik_LM`, default tol (C++, one solution)", "roboticstoolbox `ets.ik_LM`, tol = 1e-14"
    ik = {
        "pneumarm `Arm.inverse` (every branch, dict out)": (per_call(ours_ik, n_ik, repeats), ours_ok),
        "pneumarm `Arm.nearest` (one branch, nearest a seed)": (per_call(ours_nearest, n_ik, repeats), ours_ok),
        f"pneumarm `Arm.inverse_batch`, {n_ik} poses (every branch)": (per_call(lambda: arm.inverse_batch(stacked), n_ik, repeats), ours_ok),
        lm_default: (per_call(rtb_ik, n_ik, repeats), rtb_ok["default"]),
        lm_tight: (per_call(lambda: rtb_ik(**tight), n_ik, repeats), rtb_ok["tight"]),
    }

    pin_key = "pinocchio `forwardKinematics` + `oMi[6].homogeneous`"
    base = fk[pin_key]
    lines = ["| forward kinematics | median ns/pose | pinocchio / this |", "|---|---|---|"]
    lines += [f"| {name} | {t * 1e9:.0f} | {base / t:.2f} |" for name, t in fk.items()]
    lm = ik[lm_default][0]
    lines += ["", f"| inverse kinematics ({n_ik} targets within limits) | median µs/solve | ik_LM default / this | "
                  "success (error < 1e-6) |", "|---|---|---|---|"]
    lines += [f"| {name} | {t * 1e6:.2f} | {lm / t:.0f} | {ok / n_ik:.1%} |" for name, (t, ok) in ik.items()]
    batch_ik = ik[f"pneumarm `Arm.inverse_batch`, {n_ik} poses (every branch)"]
    big_fk = fk[f"pneumarm `Arm.forward_batch`, {n_big:,} poses (all cores)"]
    tight_ratio = ik[lm_tight][0] / batch_ik[0]
    lines += ["", f"`Arm.forward_batch` of {n_big:,} poses: {faults} minor page faults for {out_pages:,.0f} "
                  f"4 kB pages of output ({faults / out_pages:.3f} per page; it writes into numpy's own memory, "
                  "which numpy asks the kernel to back with huge pages)."]
    lines += ["", f"Targets: `inverse_batch` at least 150× `ik_LM` at a pose tolerance both meet (tol = 1e-14): "
                  f"{'met' if tight_ratio >= 150 and batch_ik[1] >= ik[lm_tight][1] else 'not met'} ({tight_ratio:.0f}×, "
                  f"success {batch_ik[1] / n_ik:.1%} against {ik[lm_tight][1] / n_ik:.1%}). Batch FK at most 30 ns per pose "
                  f"per core at {n_big:,} poses: {'met' if big_cpu <= 30e-9 else 'not met'} "
                  f"({big_cpu * 1e9:.1f} ns of CPU time per pose, all threads summed, output allocation and page "
                  f"faults included; {big_fk * 1e9:.0f} ns of wall time per pose on the shared machine); into a "
                  f"reused `out=` array: {'met' if big_out_cpu <= 30e-9 else 'not met'} ({big_out_cpu * 1e9:.1f} ns of CPU "
                  "time per pose)."]
    publish("kinematics_vs_peers",
            {"repeats": repeats, "forward_batch_page_faults": faults, "forward_batch_output_pages": out_pages,
             "fk_ns_per_pose": {k: t * 1e9 for k, t in fk.items()},
             "forward_batch_big_cpu_ns_per_pose": big_cpu * 1e9,
             "forward_batch_big_out_cpu_ns_per_pose": big_out_cpu * 1e9,
             "ik_us_per_solve": {k: t * 1e6 for k, (t, _) in ik.items()},
             "ik_success": {k: ok / n_ik for k, (_, ok) in ik.items()}},
            "\n".join(lines), f"`python benchmarks/kinematics_vs_peers.py --markdown` ({N_FK} single poses, "
            f"{N_IK} IK targets, median of {REPEATS} repeats)", args.markdown, smoke)


if __name__ == "__main__":
    main()
