"""Regenerates every controller's shipped gains, one procedure and one budget for all four.

    nice -n 10 python scripts/ship_gains.py --out out/ship            # tune, choose, write the gains
    python scripts/ship_gains.py --smoke --out out/ship-smoke --no-write  # a few trials: does it run

Per controller (NPSMC, PID, PSMC, linear ADRC): ``pneumarm.tuning.tune`` on the battery spread
(``battery=True``: every plant axis of the scorecard at both ends of its range, random plants
and a filtered 60° step; docs/tuning.md), ``--trials`` trials per joint searched within
``--around`` of the gains shipped before, the coupled stage over ``--combine`` candidates per
joint, the choice on the held-out validation cases. Then, for the LESO-based controllers, the
chosen gains are scored on the same validation cases with each option variant of
``[controllers.options]`` (:data:`OPTION_VARIANTS`), and the lowest validation total is
recorded as the variant that wins (the scorecard is not used for any choice).

Writes the chosen gains into ``python/pneumarm/data/reference_arm.toml`` (its
``[controllers.<kind>.gains]`` tables, replaced in place) and their provenance into
``python/pneumarm/data/shipped_gains.json``: the command, seed, budget, the training and
validation cases, every candidate's scores, the option variants' validation totals; and
OUT/<kind>/ (the optuna study, ``tuning.json``, ``gains.toml``). and a summary for the docs into ``results/reference/ship_gains.json``
(``--summary-only`` rewrites it from the provenance, with issue 10's targets from the
scorecard in ``results/reference/evaluate.json`` against ``evaluate_former_gains.json``, the
scorecard of the gains shipped before). ``--no-write`` leaves
``python/pneumarm/data/`` alone. Ctrl-C or SIGTERM stops the tuning (the finished trials stay
in OUT/<kind>/study.log; running the same command again resumes them).
"""

from __future__ import annotations

import argparse
import datetime
import re
import signal
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# This folder holds numbers.py, which would shadow the standard library's `numbers` (numpy needs it).
if sys.path and Path(sys.path[0]).resolve() == ROOT / "scripts":
    sys.path.pop(0)

CONTROLLERS = ("npsmc", "pid", "psmc", "adrc")
#: Option variants scored on validation for the LESO-based controllers (``--set`` overrides).
OPTION_VARIANTS = {
    "none": [],
    "valve_preview": ["controllers.options.valve_preview=true"],
    "feedforward_preview": ["controllers.options.feedforward=true", "controllers.options.valve_preview=true"],
    # Not an option of [controllers.options] but the LESO's spring term (docs/tuning.md, "Spring
    # compensation on an uneven plant"): 0.8 helped on the scorecard, so it is chosen here instead.
    "spring_compensation_0_8": ["controllers.spring_compensation_scale=0.8"],
}
LESO = ("npsmc", "adrc")
ARM = ROOT / "python" / "pneumarm" / "data" / "reference_arm.toml"
PROVENANCE = ROOT / "python" / "pneumarm" / "data" / "shipped_gains.json"
#: The summary the docs quote (numbers markers read results/ only).
SUMMARY = ROOT / "results" / "reference" / "ship_gains.json"
#: Presets whose summary goes into :data:`SUMMARY` with the reference arm's (docs/tuning.md
#: quotes both in one table); any other preset NAME writes ``ship_gains_NAME.json`` beside it.
SHARED_SUMMARY = {None, "battery"}


def summary_file(preset: str | None) -> Path:
    """Where the summary of the reference arm or of ``preset`` goes."""
    return SUMMARY if preset in SHARED_SUMMARY else SUMMARY.with_name(f"ship_gains_{preset}.json")


#: Issue 10's targets for NPSMC (mm, mm, deg): the paper's p95 over the plants, the nominal path.
PAPER_P95_MM, NOMINAL_MM, NOMINAL_JOINT_DEG = 8.68, 2.0, 0.15
#: The scorecard of the shipped gains (``pneumarm reproduce --evaluate``, kept by numbers.py) and
#: that of the gains shipped before this procedure (the comparison the docs quote).
SCORECARD = ROOT / "results" / "reference" / "evaluate.json"
FORMER_SCORECARD = ROOT / "results" / "reference" / "evaluate_former_gains.json"
def preset_scorecard(preset: str | None) -> Path:
    """A preset's scorecard (``pneumarm evaluate --config NAME``, its evaluate.json kept under
    this name); the reference arm's summary quotes the preset ``battery``'s."""
    return ROOT / "results" / "reference" / f"evaluate_{preset or 'battery'}.json"


def scorecard_digest(card: dict) -> dict:
    """Per controller, the scorecard numbers issue 10's targets are about, and (NPSMC) whether
    each target is met; the chattering target compares with ``former`` (the paper's NPSMC
    without options, the gains shipped before)."""
    s, nominal = card["summary"], card["default_nominal"]
    out = {}
    for kind in card["controllers"]:
        ev = nominal.get(kind) or {}
        metrics = s["default_path"][kind]["metrics"]
        out[kind] = {"stable_all": s["all"][kind]["stable_fraction"],
                     "stable_all_cases": s["all"][kind]["stable"], "cases": s["all"][kind]["cases"],
                     "stable_default_path": s["default_path"][kind]["stable_fraction"],
                     "default_path_p95_mm": (metrics.get("end_effector_max_mm") or {}).get("p95"),
                     "nominal_mm": ev.get("end_effector_max_mm"), "nominal_joint_deg": ev.get("joint_max_deg"),
                     "chattering_median_v_per_s": (s["all"][kind]["metrics"].get("chattering_v_per_s") or {}).get("median"),
                     "saturation_median_s": (s["all"][kind]["metrics"].get("saturation_s") or {}).get("median"),
                     "saturation_worst_s": (s["all"][kind]["metrics"].get("saturation_s") or {}).get("worst"),
                     "unstable": s["all"][kind]["unstable"],
                     "step_cases_unstable": sum(u.startswith("step_") for u in s["all"][kind]["unstable"]),
                     "path_cases_unstable": sum(not u.startswith("step_") for u in s["all"][kind]["unstable"])}
    return out


def targets(now: dict, former: dict) -> dict:
    """Issue 10's targets for NPSMC, met or not, from :func:`scorecard_digest` of the shipped
    gains (``now``) and of the former ones."""
    n, f = now["npsmc"], former["npsmc"]
    return {"stable_everywhere": n["stable_all"] == 1.0,
            "p95_within_paper": n["default_path_p95_mm"] is not None and n["default_path_p95_mm"] <= PAPER_P95_MM,
            "nominal_within_2mm": n["nominal_mm"] is not None and n["nominal_mm"] <= NOMINAL_MM,
            "joints_within_0_15deg": n["nominal_joint_deg"] is not None and n["nominal_joint_deg"] <= NOMINAL_JOINT_DEG,
            "chattering_not_higher": n["chattering_median_v_per_s"] <= f["chattering_median_v_per_s"]}


PRESET_HEADER = """# Preset `{name}`: the gains of `python scripts/ship_gains.py --preset {name}` (docs/tuning.md),
# their provenance in gains_{name}.json. Use with `--config {name}`.
"""


def summary(provenance: dict, preset: str | None = None) -> dict:
    """Per controller: budget, trials, seed, the choice and its training (in-sample) and
    validation (held-out) totals, the description's former gains' totals, the option variants'
    validation totals and the winner."""
    out = {}
    for kind, r in provenance.items():
        totals = {c["label"]: c for c in r["candidates"]}
        chosen, former = totals[r["chosen"]], totals.get("the description's gains")
        out[kind] = {"budget": r["budget"], "seed": r["provenance"]["seed"], "around": r["provenance"]["around"],
                     "finished_trials": min(r["finished_trials"].values()), "chosen": r["chosen"],
                     "training_total_deg": chosen["training_total_deg"],
                     "validation_total_deg": chosen["validation_total_deg"],
                     "former_training_total_deg": former["training_total_deg"] if former else None,
                     "former_validation_total_deg": former["validation_total_deg"] if former else None,
                     "training_cases": len(r["training"]), "validation_cases": len(r["validation"]),
                     "command": " ".join(r["provenance"]["command"]), "date": r.get("date"),
                     "gains": {n: j["gains"] for n, j in r["joints"].items()}}
        if "options_validation_deg" in r:
            out[kind]["options_validation_deg"] = r["options_validation_deg"]
            out[kind]["options_winner"] = r["options_winner"]
    if SCORECARD.exists() and FORMER_SCORECARD.exists():
        import json

        now, former = (scorecard_digest(json.loads(p.read_text())) for p in (SCORECARD, FORMER_SCORECARD))
        out["scorecard"], out["former_scorecard"], out["targets"] = now, former, targets(now, former)
    if preset_scorecard(preset).exists():
        import json

        out["preset_scorecard"] = scorecard_digest(json.loads(preset_scorecard(preset).read_text()))
        if "former_scorecard" in out:
            out["preset_targets"] = targets(out["preset_scorecard"], out["former_scorecard"])
    return out


def replace_gains(text: str, kind: str, gains: dict[str, dict[str, float]]) -> str:
    """``text`` (a description file) with the entries of its ``[controllers.<kind>.gains]`` table
    replaced by ``gains`` (joint -> gains), the header line and its comment kept."""
    from pneumarm import tuning

    header = re.compile(rf"^\[controllers\.{kind}\.gains\][^\n]*\n", re.M)
    m = header.search(text)
    if m is None:
        raise ValueError(f"{ARM.name}: no [controllers.{kind}.gains] table")
    end = re.compile(r"^\[", re.M).search(text, m.end())
    stop = end.start() if end else len(text)
    body = tuning.gains_toml({kind: gains}).split("\n", 1)[1].rstrip("\n") + "\n"
    return text[:m.end()] + body + text[stop:]


def options_validation(desc, kind: str, gains: dict[str, dict]) -> dict[str, float]:
    """Validation total (deg, :func:`pneumarm.tuning.select`'s measure) of ``gains`` with each
    option variant on."""
    from pneumarm import tuning
    from pneumarm.description import apply_overrides

    totals = {}
    for name, overrides in OPTION_VARIANTS.items():
        d = apply_overrides(desc, overrides) if overrides else desc
        cases, _ = tuning.validation_set(d, battery=True)
        totals[name] = float(tuning.worst(cases, tuning.scores(cases, kind, gains)).sum())
    return totals


def ship_one(kind: str, args: argparse.Namespace, command: list[str], progress: bool) -> dict:
    """Tunes ``kind`` as the module doc says; its result (``tuning.json``) with the option
    variants' validation totals for a LESO-based controller."""
    from pneumarm import description, sweep, tuning

    sweep.single_process_bars()
    desc = description.load()
    out = args.out / kind
    out.mkdir(parents=True, exist_ok=True)
    url = str(out / "study.log")
    workers = [[sys.executable, "-m", "pneumarm.cli", "tune-worker", "--controller", kind, "--storage", url,
                "--seed", str(args.seed + 1000 * k), "--quiet"] for k in range(1, args.workers)]
    r = tuning.tune(desc, kind, args.trials, out, seed=args.seed, robust=False, storage_url=url, workers=workers,
                    battery=True, around=args.around, combine=args.combine, progress=progress,
                    provenance={"command": command, "git_commit": _git_commit()})
    if kind in LESO:
        r["options_validation_deg"] = options_validation(desc, kind, {n: j["gains"] for n, j in r["joints"].items()})
        r["options_winner"] = min(r["options_validation_deg"], key=r["options_validation_deg"].get)
    return r


def watch_progress(pending: dict, args: argparse.Namespace, poll: float = 10.0) -> None:
    """One progress bar per controller tuned in another process (those run without their own):
    the finished trials of its first joint's study, read from its journal every ``poll`` s,
    until every job has ended."""
    import optuna
    from tqdm import tqdm

    from pneumarm import description, tuning

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    first = description.load().names[0]
    bars = {kind: tqdm(total=args.trials, desc=f"tuning {kind}", unit="trial", position=i)
            for i, kind in enumerate(pending)}
    while True:
        for kind, bar in bars.items():
            log = args.out / kind / "study.log"
            if log.exists():
                try:
                    storage = tuning.open_storage(str(log), None)
                    study = optuna.load_study(study_name=tuning.study_name(kind, first), storage=storage)
                    bar.n = min(args.trials, len(tuning._finished(study)))
                except KeyError:
                    pass
            bar.set_postfix(state="done" if pending[kind].ready() else "running")
            bar.refresh()
        if all(job.ready() for job in pending.values()):
            break
        next(iter(p for p in pending.values() if not p.ready())).wait(poll)
    for bar in bars.values():
        bar.close()


def _git_commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True,
                              check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _terminate(signum, frame):
    raise KeyboardInterrupt("terminated")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--out", type=Path, default=Path("out/ship"), help="output folder (studies, tuning.json)")
    p.add_argument("--trials", type=int, default=150, help="trials per joint and controller (the budget)")
    p.add_argument("--seed", type=int, default=0, help="TPE seed")
    p.add_argument("--around", type=float, default=10.0, help="search within this factor of the shipped gains")
    p.add_argument("--combine", type=int, default=2, help="candidates per joint in the coupled stage")
    p.add_argument("--workers", type=int, default=1, help="processes per study (this one and tune-workers)")
    p.add_argument("--jobs", type=int, default=1, help="controllers tuned at once, each in its own process")
    p.add_argument("--controller", action="append", choices=CONTROLLERS, help="only these (repeatable; default all)")
    p.add_argument("--smoke", action="store_true", help="two trials, one candidate: checks that it runs")
    p.add_argument("--no-write", action="store_true", help="leave python/pneumarm/data/ unchanged")
    p.add_argument("--preset", metavar="NAME", help="write the gains into the preset python/pneumarm/data/"
                   "gains_NAME.toml (`--config NAME`) and its provenance beside it, not into the reference arm")
    p.add_argument("--summary-only", action="store_true",
                   help=f"only rewrite {SUMMARY.relative_to(ROOT)} from {PROVENANCE.relative_to(ROOT)}")
    args = p.parse_args(argv)
    signal.signal(signal.SIGTERM, _terminate)
    for name, value, lo in (("--trials", args.trials, 1), ("--combine", args.combine, 1), ("--workers", args.workers, 1),
                           ("--jobs", args.jobs, 1)):
        if value < lo:
            print(f"ship_gains: {name} = {value}: must be >= {lo}", file=sys.stderr)
            return 2
    if not args.around > 1.0:
        print(f"ship_gains: --around = {args.around}: must be > 1", file=sys.stderr)
        return 2
    if args.smoke:
        args.trials, args.combine = 2, 1
    if args.preset is not None and not re.fullmatch(r"[a-z][a-z0-9_]*", args.preset):
        print(f"ship_gains: --preset = {args.preset!r}: must be lower-case letters, digits and _", file=sys.stderr)
        return 2
    if args.summary_only:
        import json

        from pneumarm import results
        source = PROVENANCE if args.preset is None else PROVENANCE.with_name(f"gains_{args.preset}.json")
        results.write_json(summary_file(args.preset), summary(json.loads(source.read_text()), args.preset))
        return 0

    import json

    import multiprocessing

    from pneumarm import results, sweep

    sweep.single_process_bars()
    kinds = args.controller or list(CONTROLLERS)
    command = ["python", "scripts/ship_gains.py", *(sys.argv[1:] if argv is None else argv)]
    try:
        args.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        print(f"ship_gains: --out {str(args.out)!r} cannot be created: {exc.strerror}", file=sys.stderr)
        return 2
    shipped = {}
    pool = None
    try:
        if args.jobs == 1:
            done = ((kind, ship_one(kind, args, command, True)) for kind in kinds)
        else:
            pool = multiprocessing.get_context("spawn").Pool(min(args.jobs, len(kinds)))
            pending = {kind: pool.apply_async(ship_one, (kind, args, command, False)) for kind in kinds}
            watch_progress(pending, args)
            done = ((kind, job.get()) for kind, job in pending.items())
        for kind, r in done:
            shipped[kind] = r
            best = next(c for c in r["candidates"] if c["label"] == r["chosen"])
            print(f"{kind}: chose {r['chosen']}: training {best['training_total_deg']:.3f} deg (in-sample), "
                  f"validation {best['validation_total_deg']:.3f} deg"
                  + (f"; options on validation: {r['options_validation_deg']}" if kind in LESO else ""))
        if pool is not None:
            pool.close()
            pool.join()  # every worker ends by itself, its exit handlers run
            pool = None
    except KeyboardInterrupt:
        print("ship_gains: interrupted; the finished trials are kept in the studies, nothing written to "
              "python/pneumarm/data/", file=sys.stderr)
        return 130
    except ValueError as exc:
        print(f"ship_gains: {exc}", file=sys.stderr)
        return 2
    finally:
        if pool is not None:
            pool.terminate()
            pool.join()
    if args.no_write:
        return 0
    target = ARM if args.preset is None else ROOT / "python" / "pneumarm" / "data" / f"gains_{args.preset}.toml"
    text = target.read_text() if target.exists() else PRESET_HEADER.format(name=args.preset) + "".join(
        f"[controllers.{k}.gains]\n" for k in CONTROLLERS)
    for kind, r in shipped.items():
        text = replace_gains(text, kind, {n: j["gains"] for n, j in r["joints"].items()})
    results.write_text(target, text)
    provenance = PROVENANCE if args.preset is None else PROVENANCE.with_name(f"gains_{args.preset}.json")
    old = json.loads(provenance.read_text()) if provenance.exists() else {}
    old.update({kind: {**r, "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")}
                for kind, r in shipped.items()})
    results.write_json(provenance, old)
    results.write_json(summary_file(args.preset), summary(old, args.preset))
    print(f"gains written into {target.relative_to(ROOT)}, provenance into {provenance.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
