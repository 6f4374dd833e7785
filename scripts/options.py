"""The controller options on the scorecard (docs/options.md): NPSMC and ADRC without options,
with each option of ``[controllers.options]`` alone (the valve preview also with a lead of
ratio 1.5), feed-forward with preview, and all three, each variant over the same battery (``pneumarm evaluate``'s, the whole of it unless ``--quick``/``--cases``).

    python scripts/options.py --out out/options               # the whole battery, every variant
    python scripts/options.py --quick --out out/options-quick # four cases: a first look
    python scripts/options.py --out out/options --publish     # also results/reference/options.json

Writes OUT/<variant>/evaluate.* (the scorecard of each variant) and OUT/options.json: per
variant and controller the stable fractions, the default path's nominal and p95 frame-6
errors, the worst joint there, saturation and chattering medians, and whether issue 10's
targets for NPSMC are met (the paper's 8.68 mm p95, 2 mm and 0.15° nominal, chattering no
higher than NPSMC without options). Ctrl-C or SIGTERM writes the variants finished (exit 130).
"""

from __future__ import annotations

import argparse
import shutil
import signal
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# This folder holds numbers.py, which would shadow the standard library's `numbers` (numpy needs it).
if sys.path and Path(sys.path[0]).resolve() == ROOT / "scripts":
    sys.path.pop(0)

#: Variant name -> the ``--set`` overrides that make it.
VARIANTS = {
    "none": [],
    "feedforward": ["controllers.options.feedforward=true"],
    "b0_schedule": ["controllers.options.b0_schedule=true"],
    "valve_preview": ["controllers.options.valve_preview=true"],
    "valve_lead": ["controllers.options.valve_preview=true", "controllers.options.lead_ratio=1.5"],
    "feedforward_preview": ["controllers.options.feedforward=true", "controllers.options.valve_preview=true"],
    "all": ["controllers.options.feedforward=true", "controllers.options.b0_schedule=true",
            "controllers.options.valve_preview=true"],
}
#: Issue 10's targets for NPSMC (mm, mm, deg): the paper's p95 over the plants, the nominal path.
PAPER_P95_MM, NOMINAL_MM, NOMINAL_JOINT_DEG = 8.68, 2.0, 0.15


def _metric(group: dict, key: str, stat: str) -> float | None:
    m = group["metrics"].get(key)
    return None if m is None else m[stat]


def digest(summary: dict, controllers: list[str]) -> dict:
    """The numbers the options page quotes, from one variant's scorecard summary."""
    s, nominal = summary["summary"], summary["default_nominal"]
    out = {}
    for kind in controllers:
        ev = nominal.get(kind) or {}
        out[kind] = {
            "stable_all": s["all"][kind]["stable_fraction"],
            "stable_default_path": s["default_path"][kind]["stable_fraction"],
            "stable_nominal_plant": s["nominal_plant"][kind]["stable_fraction"],
            "nominal_mm": ev.get("end_effector_max_mm"),
            "nominal_joint_deg": ev.get("joint_max_deg"),
            "default_path_p95_mm": _metric(s["default_path"][kind], "end_effector_max_mm", "p95"),
            "default_path_worst_mm": _metric(s["default_path"][kind], "end_effector_max_mm", "worst"),
            "saturation_median_s": _metric(s["all"][kind], "saturation_s", "median"),
            "chattering_median_v_per_s": _metric(s["all"][kind], "chattering_v_per_s", "median"),
            "unstable": s["all"][kind]["unstable"],
        }
    return out


def targets(variants: dict) -> dict:
    """Per variant: which of issue 10's NPSMC targets it meets (a None metric is not met)."""
    base = variants.get("none", {}).get("npsmc", {}).get("chattering_median_v_per_s")
    out = {}
    for name, v in variants.items():
        n = v.get("npsmc")
        if n is None:
            continue
        le = (lambda a, b: a is not None and b is not None and a <= b)
        out[name] = {"stable_everywhere": n["stable_all"] == 1.0,
                     "p95_within_paper": le(n["default_path_p95_mm"], PAPER_P95_MM),
                     "nominal_within_2mm": le(n["nominal_mm"], NOMINAL_MM),
                     "joints_within_0.15deg": le(n["nominal_joint_deg"], NOMINAL_JOINT_DEG),
                     "chattering_not_higher": le(n["chattering_median_v_per_s"], base)}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("out/options"), help="output folder")
    ap.add_argument("--controller", action="append", choices=("npsmc", "adrc"), help="default: both")
    ap.add_argument("--variant", action="append", choices=tuple(VARIANTS), help="default: all of them")
    ap.add_argument("--quick", action="store_true", help="the scorecard's four-case battery")
    ap.add_argument("--cases", action="append", default=[], metavar="PATH/PLANT", help="as pneumarm evaluate's")
    ap.add_argument("--workers", type=int, default=None, help="processes (default: one per core)")
    ap.add_argument("--config", type=Path, default=None, help="a description file (default: the reference arm)")
    ap.add_argument("--publish", action="store_true", help="copy options.json to results/reference/")
    ap.add_argument("--quiet", action="store_true", help="no progress bars")
    args = ap.parse_args(argv)
    if args.workers is not None and args.workers < 1:
        print(f"--workers = {args.workers}: must be at least 1", file=sys.stderr)
        return 2

    from pneumarm import description
    from pneumarm.experiments import evaluate
    from pneumarm.results import finish_run, start_run, write_json

    try:
        base = description.load(args.config)
        evaluate.select(args.cases, args.quick)
    except (description.DescriptionError, ValueError) as exc:
        print(exc, file=sys.stderr)
        return 2
    controllers = args.controller or ["npsmc", "adrc"]
    chosen = args.variant or list(VARIANTS)
    signal.signal(signal.SIGTERM, signal.default_int_handler)
    start_run(args.out, [sys.executable, *sys.argv])
    variants, timing, interrupted = {}, {}, False
    try:
        for name in chosen:
            desc = description.apply_overrides(base, VARIANTS[name])
            summary = evaluate.run(desc, controllers, args.out / name, cases=args.cases, quick=args.quick,
                                   workers=args.workers, progress=not args.quiet)
            variants[name] = digest(summary, controllers)
            timing[name] = summary["timing"]
            print(f"{name}: " + "; ".join(f"{k} stable {v['stable_all']:.0%}, nominal {v['nominal_mm']} mm"
                                          for k, v in variants[name].items()), flush=True)
    except KeyboardInterrupt:
        interrupted = True
    result = {"experiment": "options", "controllers": controllers, "variants": variants,
              "overrides": {k: VARIANTS[k] for k in variants}, "targets": targets(variants),
              "cases": evaluate.select(args.cases, args.quick), "in_sample": "default/nominal",
              "quick": args.quick, "interrupted": interrupted, "timing": timing,
              "paper_p95_mm": PAPER_P95_MM}
    path = write_json(args.out / "options.json", result)
    finish_run("interrupted" if interrupted else "complete")
    if args.publish and not interrupted:
        shutil.copyfile(path, ROOT / "results" / "reference" / "options.json")
    print(f"results in {args.out}")
    return 130 if interrupted else 0


if __name__ == "__main__":
    sys.exit(main())
