"""The ``pneumarm`` command line. Degrees and bar appear here; everything below is SI.

Every command takes ``--config FILE`` (a TOML merged over the shipped reference arm) and
``--set section.key=value`` (repeatable). Bad input exits with code 2 and one line.
"""

from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

import numpy as np

from pneumarm import description, models


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE", help="robot description (TOML) merged over the reference arm, "
                   "or a shipped preset: accurate (gains tuned on the nominal plants only)")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], dest="overrides",
                   help="override one parameter, e.g. --set control.substeps=8 (repeatable)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pneumarm", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    sp = sub.add_parser("setpoint", help="set-point compliance test (Eq. 38, Fig. 11)",
                        description="Runs the set-point test on one joint for each controller; "
                                    "writes Parquet, JSON metrics and the Fig. 11 PNG.")
    sp.add_argument("--controller", action="append", choices=models.CONTROLLERS,
                    help="controller to run (repeatable; default: npsmc and pid)")
    sp.add_argument("--out", default="out/setpoint", type=Path, help="output folder (default: out/setpoint)")
    _common(sp)

    rp = sub.add_parser("reproduce", help="reproduce the paper's experiments into a folder",
                        description="Runs every implemented experiment of the paper with all "
                                    "controllers and writes their results into --out.")
    rp.add_argument("--out", default="out", type=Path, help="output folder (default: out)")
    rp.add_argument("--plant", default="mujoco", choices=["mujoco", "decoupled"],
                    help="arm plant for path tracking (default: mujoco)")
    _common(rp)

    tp = sub.add_parser("track", help="end-effector path tracking (Figs. 13-17, Table 2)",
                        description="Tracks the description's path with each controller on the arm.")
    tp.add_argument("--controller", action="append", choices=models.CONTROLLERS,
                    help="controller (repeatable; default: all)")
    tp.add_argument("--plant", default="mujoco", choices=["mujoco", "decoupled"], help="arm plant (default: mujoco)")
    tp.add_argument("--out", default="out/tracking", type=Path, help="output folder")
    _common(tp)

    up = sub.add_parser("tune", help="tune each joint's gains over a spread of plants (optuna)",
                        description="Searches every joint's gains of each controller, scored by the worst "
                                    "max |error| along the tracking path over nominal, slow-valve, heavy and "
                                    "light decoupled plants and the nominal MuJoCo arm; writes gains.toml "
                                    "(use it with --config) and tuning.json.")
    up.add_argument("--controller", action="append", choices=models.CONTROLLERS,
                    help="controller to tune (repeatable; default: all)")
    up.add_argument("--trials", type=int, default=200, help="trials per joint (default: 200)")
    up.add_argument("--seed", type=int, default=0, help="sampler seed (default: 0)")
    up.add_argument("--robust", action="store_true",
                    help="also judge on MuJoCo with slow valves and two ±20%% random plants, weighted "
                         "0.25 (slower; how the shipped gains were tuned)")
    up.add_argument("--out", default="out/tune", type=Path, help="output folder")
    _common(up)

    rb = sub.add_parser("robustness", help="Table 2 over plants with every physical parameter perturbed",
                        description="Runs N plants, each physical parameter scaled by a factor uniform in "
                                    "[1 - spread, 1 + spread], under the nominal controllers, in parallel "
                                    "processes; writes the distribution of the Table 2 metrics.")
    rb.add_argument("--samples", type=int, default=20, help="number of perturbed plants (default: 20)")
    rb.add_argument("--spread", type=float, default=0.2, help="relative spread of every factor (default: 0.2)")
    rb.add_argument("--seed", type=int, default=100, help="seed of the first plant's factors (default: 100)")
    rb.add_argument("--controller", action="append", choices=models.CONTROLLERS,
                    help="controller (repeatable; default: all)")
    rb.add_argument("--plant", default="mujoco", choices=["mujoco", "decoupled"], help="arm plant (default: mujoco)")
    rb.add_argument("--workers", type=int, default=None, help="processes (default: one per core)")
    rb.add_argument("--out", default="out/robustness", type=Path, help="output folder")
    _common(rb)

    wp = sub.add_parser("workspace", help="the reachable workspace (Fig. 7)",
                        description="Samples joint angles within the limits; writes points, volume and figure.")
    wp.add_argument("--out", default="out/workspace", type=Path, help="output folder")
    _common(wp)

    ep = sub.add_parser("export", help="write the arm as URDF or MuJoCo MJCF",
                        description="Prints the arm of the description as URDF or MJCF.")
    ep.add_argument("format", choices=["urdf", "mjcf"])
    _common(ep)

    kp = sub.add_parser("kinematics", help="the arm's DH table and the Fig. 5 verification",
                        description="show: print the modified-DH table; verify: path -> IK -> FK error.")
    kp.add_argument("action", choices=["show", "verify"])
    kp.add_argument("--convention", choices=["modified", "standard"], default="modified",
                    help="show: print the chain in modified (Craig, the paper's) or standard DH")
    _common(kp)

    fp = sub.add_parser("fk", help="forward kinematics for six joint angles in degrees",
                        description="Prints the tool pose (4x4, m) for six joint angles given in degrees.")
    fp.add_argument("angles", nargs=6, type=float, metavar="DEG")
    _common(fp)

    ip = sub.add_parser("ik", help="all inverse-kinematics branches for a position (and orientation)",
                        description="X Y Z in metres, optional ROLL PITCH YAW in degrees "
                                    "(R = Rz(yaw) Ry(pitch) Rx(roll)); without them, position-only IK.")
    ip.add_argument("values", nargs="+", type=float, metavar="X Y Z [ROLL PITCH YAW]")
    _common(ip)

    dp = sub.add_parser("describe", help="print the effective robot description",
                        description="Prints the description after --config and --set, as JSON.")
    _common(dp)
    return parser


def _print_setpoint(summary: dict) -> None:
    print(f"set-point test on the {summary['joint']} joint")
    print(f"{'controller':<10} {'overshoot %':>11} {'settle s':>9} {'ss err deg':>11} {'peak deg/s':>11} {'rms deg':>8}")
    for kind, m in summary["controllers"].items():
        print(f"{kind:<10} {m['overshoot_percent']:>11.3f} {m['settling_time_s']:>9.3f} "
              f"{m['steady_state_error_deg']:>11.4f} {m['peak_velocity_deg_s']:>11.1f} {m['rms_error_deg']:>8.3f}")


def _kinematics(args: argparse.Namespace, desc: dict) -> int:
    from pneumarm import kinematics

    a = kinematics.arm(desc)
    if args.command == "kinematics" and args.action == "show" and args.convention == "standard":
        from pneumarm import dh_to_standard
        table = a.dh_table()
        base, rows = dh_to_standard([r[:4] for r in table])
        print("standard DH: T_i = RotZ(theta_i + offset_i) TransZ(d_i) TransX(a_i) RotX(alpha_i), "
              "after the fixed base screw RotX(alpha_0) TransX(a_0):")
        print(np.array2string(np.array(base), precision=6, suppress_small=True))
        print(f"{'i':>2} {'d_i m':>7} {'offset deg':>11} {'a_i m':>7} {'alpha_i deg':>12} {'limits deg':>16}")
        for i, ((d, off, aa, alpha), t) in enumerate(zip(rows, table), 1):
            print(f"{i:>2} {d:>7.3f} {math.degrees(off):>11.1f} {aa:>7.3f} {math.degrees(alpha):>12.1f} "
                  f"{math.degrees(t[4]):>7.1f}..{math.degrees(t[5]):.1f}")
        return 0
    if args.command == "kinematics" and args.action == "show":
        print("modified DH (Craig): T_i = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i + offset_i) TransZ(d_i)")
        print(f"{'i':>2} {'alpha_i-1 deg':>14} {'a_i-1 m':>8} {'d_i m':>7} {'offset deg':>11} {'limits deg':>16}")
        for i, (alpha, aa, d, off, lo, hi) in enumerate(a.dh_table(), 1):
            print(f"{i:>2} {math.degrees(alpha):>14.1f} {aa:>8.3f} {d:>7.3f} {math.degrees(off):>11.1f} "
                  f"{math.degrees(lo):>7.1f}..{math.degrees(hi):.1f}")
        return 0
    if args.command == "kinematics":
        r = kinematics.verify(desc)
        print(f"path -> IK -> FK over {r['points']} points: max error {r['max_error_m']:.3e} m, "
              f"mean {r['mean_error_m']:.3e} m")
        return 0
    if args.command == "fk":
        pose = np.array(a.forward([math.radians(v) for v in args.angles]))
        print(np.array2string(pose, precision=6, suppress_small=True))
        return 0
    if len(args.values) not in (3, 6):
        raise ValueError(f"ik takes X Y Z or X Y Z ROLL PITCH YAW, got {len(args.values)} values")
    xyz = args.values[:3]
    if len(args.values) == 3:
        result = a.inverse_position(xyz)
    else:
        from pneumarm import pose_from_rpy
        result = a.inverse(pose_from_rpy(xyz, *[math.radians(v) for v in args.values[3:]]))
    if not result["reachable"]:
        print(f"unreachable: the target lies {result['distance'] * 1000:.1f} mm outside the workspace")
        return 0
    for s in result["solutions"]:
        flags = ("" if s["within_limits"] else "  [outside joint limits]") + ("  [wrist singular]" if s["wrist_singular"] else "")
        print("  ".join(f"{math.degrees(v):8.3f}" for v in s["angles"]) + flags)
    return 0


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        desc = description.load(args.config, args.overrides)
        if args.command == "describe":
            import json
            print(json.dumps(desc, indent=2))
            return 0
        if args.command in ("kinematics", "fk", "ik"):
            return _kinematics(args, desc)
        from pneumarm.experiments import setpoint
        if args.command == "setpoint":
            summary = setpoint.run(desc, args.controller or ["npsmc", "pid"], args.out, progress=not args.quiet)
            _print_setpoint(summary)
            print(f"results in {args.out}")
        elif args.command == "reproduce":
            from pneumarm import report
            from pneumarm.experiments import robustness, tracking, workspace
            ws = workspace.run(desc, args.out / "workspace")
            summary = setpoint.run(desc, list(models.CONTROLLERS), args.out / "setpoint", progress=not args.quiet)
            _print_setpoint(summary)
            tr = tracking.run(desc, list(models.CONTROLLERS), args.out / "tracking", plant=args.plant,
                              progress=not args.quiet)
            print(tracking.table_markdown(tr["controllers"]))
            rs = desc["experiments"]["robustness"]
            rb = robustness.run(desc, list(models.CONTROLLERS), rs["samples"], rs["spread"],
                                args.out / "robustness", plant=args.plant, seed=rs["seed"],
                                progress=not args.quiet)
            print(robustness.table_markdown(rb))
            print(f"report: {report.write(args.out, desc, ws, summary, tr, rb)}")
        elif args.command == "track":
            from pneumarm.experiments import tracking
            kinds = args.controller or list(models.CONTROLLERS)
            tr = tracking.run(desc, kinds, args.out, plant=args.plant, progress=not args.quiet)
            print(tracking.table_markdown(tr["controllers"]))
            print(f"results in {args.out}")
        elif args.command == "tune":
            from pneumarm import tuning
            tuned = {}
            for kind in args.controller or list(models.CONTROLLERS):
                r = tuning.tune(desc, kind, args.trials, args.out / kind, seed=args.seed,
                                progress=not args.quiet, robust=args.robust)
                tuned[kind] = {n: j["gains"] for n, j in r["joints"].items()}
                print(f"{kind}: " + ", ".join(f"{n} {j['score_deg']:.3f}" for n, j in r["joints"].items())
                      + " (worst max |error| over the spread, deg)")
            (args.out / "gains.toml").write_text(tuning.gains_toml(tuned))
            print(f"gains in {args.out / 'gains.toml'} (use with --config)")
        elif args.command == "robustness":
            from pneumarm.experiments import robustness
            summary = robustness.run(desc, args.controller or list(models.CONTROLLERS), args.samples,
                                     args.spread, args.out, plant=args.plant, seed=args.seed,
                                     workers=args.workers, progress=not args.quiet)
            print(robustness.table_markdown(summary))
            print(f"results in {args.out}")
        elif args.command == "workspace":
            from pneumarm.experiments import workspace
            ws = workspace.run(desc, args.out)
            print(f"reachable volume {ws['volume_m3']:.4f} m^3 from {ws['samples']} samples; results in {args.out}")
        elif args.command == "export":
            from pneumarm import export
            print(export.urdf(desc) if args.format == "urdf" else export.mjcf(desc))
    except ValueError as exc:
        print(f"pneumarm: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # the reader (e.g. `| head`) stopped early: not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


if __name__ == "__main__":
    sys.exit(main())
