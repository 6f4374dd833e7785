"""Numerical IK of general chains: pneumarm ``Chain`` against roboticstoolbox ``ets.ik_LM``.

Run: ``python benchmarks/ik_vs_rtb.py [--markdown] [--smoke]`` (after ``bash scripts/setup``).

First the paper's arm as roboticstoolbox builds it from our exported URDF (``export.urdf`` of
the shipped description, tool point included) against our closed-form ``Arm.inverse_batch``
(every branch, one call, one core): the targets are roboticstoolbox's FK of random joint
angles within the limits; a target counts as solved only if roboticstoolbox's own FK of a
returned within-limits solution is within the tolerance (1e-6 m and rad) for both solvers.

Then the general chains. Both solve
the same reachable targets (FK of random angles within the limits) on roboticstoolbox's DH
Panda: all 7 joints for the full pose, its first 5 for the position. Both use the same
tolerance (position and orientation errors ≤ 1e-6: ours directly, ik_LM's ``tol`` on
``E = ½|e|²`` set to ½·1e-12) and up to 100 restarts, joint limits respected. A solve
counts as a success only if roboticstoolbox's own FK of the returned angles is within the
tolerance and the angles are within the limits, for both solvers. Times are medians over
repeats. Writes ``benchmarks/results/ik_vs_rtb.json``, prints a Markdown table, and with
``--markdown`` rewrites the section of BENCHMARKS.md between its ``ik_vs_rtb`` markers.
"""

from __future__ import annotations


import numpy as np
import roboticstoolbox as rtb
from scipy.spatial.transform import Rotation

from sections import arguments, publish
from timing import per_call

from pneumarm import Chain, description, export, kinematics

TOL = 1e-6
N_TARGETS = 200
REPEATS = 5


def chains(n: int):
    robot = rtb.models.DH.Panda()
    tool = robot.tool.A if n == 7 else np.eye(4)
    links = robot.links[:n]
    ref = rtb.DHRobot([rtb.RevoluteMDH(alpha=l.alpha, a=l.a, d=l.d, offset=l.offset, qlim=l.qlim) for l in links], tool=tool)
    ours = Chain.from_modified_dh([(l.alpha, l.a, l.d, l.offset) for l in links], [tuple(l.qlim) for l in links], tool.tolist())
    return ref, ours.with_ik_options(position_tolerance=TOL, orientation_tolerance=TOL, restarts=100)


def success(ets, q, target, lo, hi, position_only) -> bool:
    if np.any(q < lo - 1e-12) or np.any(q > hi + 1e-12):
        return False
    got = ets.eval(q)
    if np.linalg.norm(got[:3, 3] - target[:3, 3]) > TOL:
        return False
    return position_only or Rotation.from_matrix(got[:3, :3].T @ target[:3, :3]).magnitude() <= TOL


def case(n: int, targets_n: int = N_TARGETS, repeats: int = REPEATS) -> list[dict]:
    ref, ours = chains(n)
    ets = ref.ets()
    lo, hi = ref.qlim
    position_only = n < 6
    mask = [1, 1, 1, 0, 0, 0] if position_only else [1] * 6
    targets = np.array([ets.eval(q) for q in np.random.default_rng(n).uniform(lo, hi, size=(targets_n, n))])
    listed = [t.tolist() for t in targets]
    np.testing.assert_allclose(ours.forward(((lo + hi) / 2).tolist()), ets.eval((lo + hi) / 2), atol=1e-12)

    def rtb_all():
        return [ets.ik_LM(t, tol=TOL**2 / 2, slimit=100, mask=mask, joint_limits=True) for t in targets]

    def single():
        return [ours.inverse(t) for t in listed]

    def batch():
        return ours.inverse_batch(targets)

    theirs, mine, batched = rtb_all(), single(), batch()
    rates = {
        "rtb": np.mean([s.success and success(ets, s.q, t, lo, hi, position_only) for s, t in zip(theirs, targets)]),
        "single": np.mean([r["reachable"] and success(ets, np.array(r["solutions"][0]["angles"]), t, lo, hi, position_only)
                           for r, t in zip(mine, targets)]),
        "batch": np.mean([c == 1 and success(ets, a[0], t, lo, hi, position_only)
                          for c, a, t in zip(batched["count"], batched["angles"], targets)]),
    }
    times = {
        "rtb": per_call(rtb_all, targets_n, repeats),
        "single": per_call(single, targets_n, repeats),
        "batch": per_call(batch, targets_n, repeats),
    }
    task = f"{n} joints, {'position' if position_only else 'pose'}"
    labels = {"single": "pneumarm `Chain.inverse` (one call per target)",
              "batch": f"pneumarm `Chain.inverse_batch`, {targets_n} targets (one core)",
              "rtb": "roboticstoolbox `ets.ik_LM` (C++)"}
    return [{"task": task, "solver": labels[k], "us_per_solve": times[k] * 1e6, "success": float(rates[k]),
             "speedup_vs_ik_lm": times["rtb"] / times[k],
             "mean_iterations": float(np.mean(batched["iterations"][batched["count"] == 1])) if k != "rtb" else float(np.mean([s.iterations for s in theirs])),
             "mean_restarts": float(np.mean(batched["restarts"][batched["count"] == 1])) if k != "rtb" else float(np.mean([s.searches - 1 for s in theirs]))}
            for k in ("single", "batch", "rtb")]


def case_urdf(targets_n: int = N_TARGETS, repeats: int = REPEATS, seed: int = 15) -> list[dict]:
    """The closed-form 6R from the exported URDF (see the module docstring)."""
    import pathlib
    import tempfile

    desc = description.load()
    with tempfile.TemporaryDirectory() as d:
        path = pathlib.Path(d) / "arm.urdf"
        path.write_text(export.urdf(desc))
        robot = rtb.Robot.URDF(str(path))
    ets = robot.ets()
    arm = kinematics.chain(desc.model)
    lo, hi = robot.qlim
    np.testing.assert_allclose(np.array(arm.limits).T, robot.qlim, atol=1e-12)
    q = np.random.default_rng(seed).uniform(lo, hi, size=(targets_n, 6))
    targets = np.array([ets.eval(v) for v in q])
    np.testing.assert_allclose(arm.forward_batch(q), targets, atol=1e-12)  # one arm, two builds

    def rtb_all():
        return [ets.ik_LM(t, tol=TOL**2 / 2, slimit=100, joint_limits=True) for t in targets]

    def batch():
        return arm.inverse_batch(targets)

    theirs, ours = rtb_all(), batch()
    solved = [any(ours["within_limits"][k, b] and success(ets, ours["angles"][k, b], t, lo, hi, False)
                  for b in range(ours["count"][k])) for k, t in enumerate(targets)]
    rates = {"rtb": np.mean([s.success and success(ets, s.q, t, lo, hi, False) for s, t in zip(theirs, targets)]),
             "batch": np.mean(solved)}
    times = {"rtb": per_call(rtb_all, targets_n, repeats), "batch": per_call(batch, targets_n, repeats)}
    labels = {"batch": f"pneumarm `Arm.inverse_batch`, {targets_n} targets (closed form, every branch, one core)",
              "rtb": "roboticstoolbox `ets.ik_LM` (C++) on the URDF robot"}
    return [{"task": "paper 6R from the exported URDF, pose", "solver": labels[k], "us_per_solve": times[k] * 1e6,
             "success": float(rates[k]), "speedup_vs_ik_lm": times["rtb"] / times[k],
             "mean_iterations": float(np.mean([s.iterations for s in theirs])) if k == "rtb" else 0.0,
             "mean_restarts": float(np.mean([s.searches - 1 for s in theirs])) if k == "rtb" else 0.0}
            for k in ("batch", "rtb")]


def table(rows: list[dict]) -> str:
    lines = ["| task | solver | median µs/solve | ik_LM / this | success | mean iterations | mean restarts |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['task']} | {r['solver']} | {r['us_per_solve']:.1f} | {r['speedup_vs_ik_lm']:.1f} | "
                     f"{100 * r['success']:.1f} % | {r['mean_iterations']:.1f} | {r['mean_restarts']:.2f} |")
    return "\n".join(lines)


def main() -> None:
    args = arguments(__doc__, "ik_vs_rtb")
    size = (5, 1) if args.smoke else (N_TARGETS, REPEATS)
    urdf = case_urdf(*size)
    rows = urdf + case(7, *size) + case(5, *size)
    ratio, ours_ok, theirs_ok = urdf[0]["speedup_vs_ik_lm"], urdf[0]["success"], urdf[1]["success"]
    met = ratio >= 150 and ours_ok >= theirs_ok
    verdict = (f"\n\nTarget: `inverse_batch` at least 150× `ets.ik_LM` at a pose tolerance both meet, on the robot "
               f"built from the exported URDF: {'met' if met else 'not met'} ({ratio:.0f}×; success "
               f"{100 * ours_ok:.1f} % against {100 * theirs_ok:.1f} % at {TOL:g} m and rad). The closed form solves "
               "for every branch; ik_LM iterates to one.")
    publish("ik_vs_rtb", {"targets": N_TARGETS, "tolerance": TOL, "repeats": REPEATS, "rows": rows,
                          "urdf_6r": {"speedup_vs_ik_lm": ratio, "success": ours_ok, "ik_lm_success": theirs_ok,
                                      "target_met": met}}, table(rows) + verdict,
            f"`python benchmarks/ik_vs_rtb.py --markdown` ({N_TARGETS} reachable targets per task, tolerance "
            f"{TOL:g} m and rad, up to 100 restarts, median of {REPEATS} repeats)", args.markdown, args.smoke)


if __name__ == "__main__":
    main()
