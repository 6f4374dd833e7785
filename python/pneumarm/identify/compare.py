"""Issue 13's comparison: on a plant with hidden parameters, the shipped controllers built
from the identified model against the same controllers built from the datasheet model, on
the scorecard (``pneumarm evaluate``).

Run: ``python -m pneumarm.identify.compare [--cases PATTERN ...] [--smoke] [--out FILE]``.
It excites the elbow and the base on the hidden plant (60 s each, the reference encoder),
identifies the default valve from the elbow's run, the elbow (with its muscles' hysteresis)
and the base motor, writes ``model.toml`` with ``pneumarm identify all``, then runs the
scorecard twice on the *same* plant: once with the reference arm's datasheet model and once
with ``model.toml`` layered on it. The hidden plant is written in absolute values (no
``force_scale``, which is relative to the model) and pins every key the identified model
changes, so the two descriptions' plants are equal; the script checks that before it runs.

Writes ``results/identify/compare.json`` (``--out`` elsewhere): per controller and group the
median and worst of the scorecard's metrics for both models, the identified parameters
against the hidden truth, and ``identified_no_worse`` per controller (the worst end-effector
and joint errors over the cases, and the number of stable runs, each no worse).
docs/identification.md shows its numbers through scripts/numbers.py. The default battery is
the scorecard's ``--quick`` one (4 cases); ``--smoke`` runs one case with NPSMC.
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from pathlib import Path

from pneumarm import description, models
from pneumarm.experiments import evaluate
from pneumarm.identify import loop
from pneumarm.results import write_json

ROOT = Path(__file__).resolve().parents[3]
#: The hidden plant: slower valves, a stickier elbow and base, a heavier payload, a narrower
#: loop in the 0.3 m muscles; the viscous frictions pinned at the datasheet's 0.05 N m s/rad.
HIDDEN = {"valve.time_constant": 0.042, "valve.transport_delay": 0.007, "payload.mass": 0.35,
          "joints.elbow.coulomb_friction": 0.45, "joints.elbow.viscous_friction": 0.05,
          "joints.base.coulomb_friction": 0.2, "joints.base.viscous_friction": 0.05,
          "muscles.mas20_300.hysteresis_half_width": 12.0}
#: Metrics compared (the scorecard's summary names).
METRICS = ("end_effector_max_mm", "joint_max_deg", "tool_max_mm")


def _sets() -> list[str]:
    return [f"plant.{k}={v!r}" for k, v in HIDDEN.items()]


def identify(work: Path) -> Path:
    """Excites, logs and identifies on the hidden plant; returns the written model.toml."""
    hidden = description.load(None, _sets())
    logs = work / "logs"
    loop.excite_joint(hidden, "elbow", logs, 60.0, seed=0)
    loop.excite_joint(hidden, "base", logs, 60.0, seed=0)
    loop.identify_all([], [], [f"default={logs / 'valve_elbow_left.csv'}"],
                      [f"elbow={logs / 'joint_elbow.csv'}", f"base={logs / 'joint_base.csv'}"], work / "identified")
    return work / "identified" / "model.toml"


def _truth_table(model_toml: Path) -> dict:
    """Each identified model value beside the hidden plant's and the datasheet's (keys
    without dots, for scripts/numbers.py's paths)."""
    hidden = description.load(None, _sets())
    fitted = description.load(model_toml, _sets())
    rows = {}
    for key, get in {
        "valve_time_constant": lambda a: a.joint("elbow").left.valve.time_constant,
        "valve_transport_delay": lambda a: a.joint("elbow").left.valve.transport_delay,
        "payload_mass": lambda a: a.payload.mass,
        "elbow_coulomb_friction": lambda a: a.joint("elbow").coulomb_friction,
        "base_coulomb_friction": lambda a: a.joint("base").coulomb_friction,
        "hysteresis_half_width": lambda a: a.joint("elbow").left.muscle.hysteresis_half_width,
    }.items():
        truth, ident, sheet = get(hidden.plant), get(fitted.model), get(hidden.model)
        rows[key] = {"hidden": truth, "identified": ident, "datasheet": sheet,
                     "identified_error_percent": 100 * (ident / truth - 1) if truth else None}
    b = {}
    for joint in ("elbow", "base"):
        true_gain = (models.motor_plant(hidden, joint).input_gain if hidden.plant.joint(joint).is_motor
                     else models.pma_joint(hidden, joint).input_gain(0.0))
        b[joint] = {"hidden": true_gain, "identified": models.nominal_input_gain(fitted, joint),
                    "datasheet": models.nominal_input_gain(hidden, joint)}
        for k in ("identified", "datasheet"):
            b[joint][f"{k}_error_percent"] = 100 * (b[joint][k] / true_gain - 1)
    rows["input_gain"] = b
    return rows


def _worst(stat: dict | None) -> float:
    """A summary cell's worst value; no stable run counts as infinitely bad."""
    return math.inf if stat is None else stat["worst"]


def main() -> int:
    """The command line: identifies, runs the scorecard for both models, writes the JSON;
    exit 1 if the two descriptions' plants are not one."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", nargs="*", help="scorecard cases (PATH/PLANT patterns); default: the --quick battery")
    ap.add_argument("--controller", action="append", choices=models.CONTROLLERS, help="default: all four")
    ap.add_argument("--smoke", action="store_true", help="one case, NPSMC only")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "identify" / "compare.json")
    args = ap.parse_args()
    controllers = ["npsmc"] if args.smoke else (args.controller or list(models.CONTROLLERS))
    cases = ["default/nominal"] if args.smoke else args.cases
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        model_toml = identify(work)
        datasheet = description.load(None, _sets())
        identified = description.load(model_toml, _sets())
        if datasheet.plant.canonical != identified.plant.canonical:
            differ = sorted(k for k, v in description.leaves(datasheet.plant.canonical).items()
                            if description.leaves(identified.plant.canonical).get(k) != v)
            print(f"identify_compare: the two plants differ in {', '.join(differ)}: pin them in HIDDEN",
                  file=sys.stderr)
            return 1
        runs = {}
        for name, desc in (("datasheet", datasheet), ("identified", identified)):
            runs[name] = evaluate.run(desc, controllers, work / name, cases=cases, quick=cases is None,
                                      workers=1, progress=True)
        truth = _truth_table(model_toml)
    summary = {"experiment": "issue 13: controllers from the identified vs the datasheet model, on one hidden plant",
               "hidden_plant": HIDDEN, "cases": runs["datasheet"]["cases"], "controllers": controllers,
               "identified_vs_truth": truth, "groups": {}, "identified_no_worse": {},
               "in_sample": "the default/nominal case is the scorecard's in-sample case (the gains were tuned on "
                            "the reference plant); the hidden plant is not the reference plant"}
    for group in runs["datasheet"]["summary"]:
        summary["groups"][group] = {}
        for kind in controllers:
            cell = {}
            for name in ("datasheet", "identified"):
                s = runs[name]["summary"][group][kind]
                cell[name] = {"stable": s["stable"], "cases": s["cases"],
                              **{m: s["metrics"].get(m) for m in METRICS}}
            summary["groups"][group][kind] = cell
    for kind in controllers:
        a, b = (summary["groups"]["all"][kind][n] for n in ("datasheet", "identified"))
        checks = {m: _worst(b[m]) <= _worst(a[m]) for m in ("end_effector_max_mm", "joint_max_deg")}
        checks["stable"] = b["stable"] >= a["stable"]
        summary["identified_no_worse"][kind] = {**checks, "all": all(checks.values())}
    summary["identified_no_worse"]["every_controller"] = all(v["all"] for v in summary["identified_no_worse"].values())
    write_json(args.out, summary)
    for kind in controllers:
        a, b = (summary["groups"]["all"][kind][n] for n in ("datasheet", "identified"))
        print(f"{kind}: stable {a['stable']}/{a['cases']} vs {b['stable']}/{b['cases']}, worst end-effector error "
              f"{_worst(a['end_effector_max_mm']):.2f} mm (datasheet) vs {_worst(b['end_effector_max_mm']):.2f} mm "
              f"(identified); no worse: {summary['identified_no_worse'][kind]['all']}")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
