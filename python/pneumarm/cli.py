"""The ``pneumarm`` command line. Degrees and bar appear here; everything below is SI.

Every command takes ``--config FILE`` (a TOML merged over the shipped reference arm) and
``--set section.key=value`` (repeatable). Bad input exits with code 2 and one line.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from pneumarm import description, models


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE", help="robot description (TOML) merged over the reference arm")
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
    _common(rp)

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


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        desc = description.load(args.config, args.overrides)
        if args.command == "describe":
            import json
            print(json.dumps(desc, indent=2))
            return 0
        from pneumarm.experiments import setpoint
        if args.command == "setpoint":
            summary = setpoint.run(desc, args.controller or ["npsmc", "pid"], args.out, progress=not args.quiet)
            _print_setpoint(summary)
            print(f"results in {args.out}")
        elif args.command == "reproduce":
            summary = setpoint.run(desc, list(models.CONTROLLERS), args.out / "setpoint", progress=not args.quiet)
            _print_setpoint(summary)
            print(f"results in {args.out}")
    except ValueError as exc:
        print(f"pneumarm: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
