"""The inner pressure loop on the scorecard (issue 10): NPSMC on the default path over the
valve plants, with the paper's open-loop valves and with pressure gauges and the loop, into
``results/pressure_loop.json`` (docs/pressure.md reads its numbers from there through
``scripts/numbers.py``).

    python scripts/pressure_loop.py                  # run both scorecards (a few minutes)
    python scripts/pressure_loop.py --from OPEN LOOP # summarise two `pneumarm evaluate --out` folders
    python scripts/pressure_loop.py --safety         # the actuator-fault scenarios with gauges

``--safety`` runs the actuator-fault scenarios of ``pneumarm safety`` (NPSMC) on the reference
arm with gauges (the supervisor's pressure check on) into ``results/pressure_safety.json``:
what was detected, when, and how long the stop took; each also with
``safety.stop_from_valve_model=true`` (``valve_model``: the stop starts from the pressures the
valves have reached, docs/safety.md).

Each run is ``pneumarm evaluate --controller npsmc --cases default/<plant>`` for every plant
below, the second with ``--set pressure_sensor.present=true --set
controllers.pressure_loop.enabled=true`` (and the loop's time constant, ``--time-constant``).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

# This folder holds scripts/numbers.py, which would shadow the standard library's `numbers`.
sys.path = [p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent]
import numpy as np  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402
from tqdm import tqdm  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
PLANTS = ("nominal", "lag_0.5", "lag_2", "delay_0.5", "delay_2")
METRICS = ("end_effector.max_error_mm", "tool.max_error_mm", "joints.max_abs_error_deg", "saturation_s",
           "chattering_v_per_s")


def loop_settings(time_constant: float) -> list[str]:
    return ["pressure_sensor.present=true", "controllers.pressure_loop.enabled=true",
            f"controllers.pressure_loop.time_constant={time_constant}"]


def evaluate(out: Path, settings: list[str]) -> None:
    cmd = [sys.executable, "-m", "pneumarm", "evaluate", "--controller", "npsmc", "--quiet", "--out", str(out)]
    for p in PLANTS:
        cmd += ["--cases", f"default/{p}"]
    for s in settings:
        cmd += ["--set", s]
    subprocess.run(cmd, check=True)


def rows(folder: Path) -> dict:
    out = {}
    for r in pq.read_table(folder / "evaluate.parquet").to_pylist():
        plant = r["plant"].replace(".", "_")   # a key of scripts/numbers.py's dotted paths
        out[plant] = {"stable": bool(r["stable"]), "stopped": r["stopped"]}
        for m in METRICS:
            v = r[m]
            out[plant][m.replace(".", "_")] = None if v is None or v != v else float(v)
    return out


FAULTS = ("supply-half", "supply-zero", "valve-open", "valve-closed", "muscle-lost", "muscle-burst")


def fault_scenarios(out: Path) -> None:
    from pneumarm import description
    from pneumarm.experiments import safety
    desc = description.load(overrides=["pressure_sensor.present=true"])
    data = {"experiment": "actuator-fault scenarios (pneumarm safety, NPSMC, MuJoCo) with pressure gauges: "
                          "the supervisor's pressure check", "settings": ["pressure_sensor.present=true"],
            "pressure_tolerance": desc.safety.pressure_tolerance, "pressure_persistence": desc.safety.pressure_persistence,
            "scenarios": {}}
    modelled = description.apply_overrides(desc, ["safety.stop_from_valve_model=true"])
    data["settings_valve_model"] = data["settings"] + ["safety.stop_from_valve_model=true"]

    def entry(d, name):
        r = safety.simulate(d, name, "npsmc")
        m = safety.metrics(d, name, r)
        first = r["safety"]["first_fault"]
        after = r["time"] >= d.experiments.safety.event_time
        return {
            "detected_reason": None if first is None else first["reason"],
            "detected_by_pressure": bool(first is not None and first["reason"] == "pressure"),
            "detection_time_s": m["detection_time"], "safe_stop": m["safe_stop"], "stop_delay_s": m["stop_delay"],
            "peak_tool_speed": m["peak_tool_speed"], "limit_margin": m["limit_margin"],
            "max_deviation": m.get("max_deviation"),
            "peak_joint_speed_arm": float(np.abs(r["velocity"][after]).max()),
            "passed": m["passed"], "failed_checks": sorted(c for c, ok in m["checks"].items() if not ok)}

    for name in tqdm(FAULTS, desc="faults", unit="scenario"):
        key = name.replace("-", "_")
        data["scenarios"][key] = entry(desc, name)
        data["scenarios"][key]["valve_model"] = entry(modelled, name)
    out.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"wrote {out}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--from", dest="folders", nargs=2, type=Path, metavar=("OPEN", "LOOP"))
    ap.add_argument("--time-constant", type=float, default=0.03, help="the loop's closed-loop time constant, s")
    ap.add_argument("--out", type=Path, default=ROOT / "results" / "pressure_loop.json")
    ap.add_argument("--safety", action="store_true", help="the fault scenarios with gauges instead")
    args = ap.parse_args(argv)
    if args.safety:
        fault_scenarios(ROOT / "results" / "pressure_safety.json")
        return 0
    if args.folders:
        open_dir, loop_dir = args.folders
    else:
        tmp = Path(tempfile.mkdtemp(prefix="pressure_loop_"))
        open_dir, loop_dir = tmp / "open", tmp / "loop"
        evaluate(open_dir, [])
        evaluate(loop_dir, loop_settings(args.time_constant))
    data = {"experiment": "NPSMC on the default path over the valve plants: open-loop valves vs the inner "
                          "pressure loop on gauges (scorecard cases, MuJoCo plant; default/nominal in-sample)",
            "controller": "npsmc", "plants": [p.replace(".", "_") for p in PLANTS], "loop_settings": loop_settings(args.time_constant),
            "open": rows(open_dir), "loop": rows(loop_dir)}
    data["stable"] = {k: sum(v["stable"] for v in data[k].values()) for k in ("open", "loop")}
    args.out.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
