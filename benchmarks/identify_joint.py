"""Identifying one joint from a 60 s log at 1 kHz: reading the CSV and fitting, on one core.

Run: ``python benchmarks/identify_joint.py [--markdown] [--smoke]``. Simulates the reference
elbow's and base motor's excitations once, writes them as CSV, then times
:func:`read_joint_csv` and :func:`fit_joint` (with the muscles' hysteresis, as ``pneumarm
identify joint`` fits a pair) and :func:`read_motor_csv` and :func:`fit_motor` with
``timing.per_call`` (median of repeats), writes ``benchmarks/results/identify_joint.json``
and prints a Markdown table; ``--markdown`` rewrites BENCHMARKS.md's ``identify_joint``
section. Target: under 2 s together per joint, on one core (``taskset -c 0``).
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from sections import arguments, publish
from timing import REPEATS, per_call

from pneumarm import description, models
from pneumarm.identify import joint as ij
from pneumarm.identify import motor as im


def main() -> None:
    args = arguments(__doc__, "identify_joint")
    duration, repeats = (10.0, 1) if args.smoke else (60.0, REPEATS)
    desc = description.load()
    pair = models.pma_joint(desc, "elbow", desc.model)
    stroke = desc.model.joint("elbow").left.muscle.hysteresis_stroke
    sheet = im.MotorDatasheet.of(desc, "base")
    with tempfile.TemporaryDirectory() as tmp:
        elbow = ij.write_csv(ij.simulate_log(desc, "elbow", ij.excitation(desc, "elbow", duration=duration)),
                             Path(tmp) / "elbow.csv")
        base = ij.write_csv(ij.simulate_log(desc, "base", ij.excitation(desc, "base", duration=duration)),
                            Path(tmp) / "base.csv")
        log, motor_log = ij.read_joint_csv(elbow), im.read_motor_csv(base)
        read = per_call(lambda: ij.read_joint_csv(elbow), 1, repeats)
        fit = per_call(lambda: ij.fit_joint(log, pair, hysteresis_stroke=stroke), 1, repeats)
        read_motor = per_call(lambda: im.read_motor_csv(base), 1, repeats)
        fit_motor = per_call(lambda: im.fit_motor(log=motor_log, datasheet=sheet, without=("gravity",)), 1, repeats)
    table = (f"| step | {duration:.0f} s log at 1 kHz ({1000 * duration:,.0f} samples), s |\n|---|---|\n"
             f"| read_joint_csv (elbow, a pair) | {read:.3f} |\n"
             f"| fit_joint, hysteresis width included | {fit:.3f} |\n"
             f"| pair together (target < 2 s) | {read + fit:.3f} |\n"
             f"| read_motor_csv (base, a motor) | {read_motor:.3f} |\n| fit_motor | {fit_motor:.3f} |\n"
             f"| motor together (target < 2 s) | {read_motor + fit_motor:.3f} |")
    publish("identify_joint", {"read_s": read, "fit_s": fit, "read_motor_s": read_motor, "fit_motor_s": fit_motor},
            table, "`taskset -c 0 python benchmarks/identify_joint.py --markdown` (median of repeats, one core)",
            args.markdown, args.smoke)


if __name__ == "__main__":
    main()
