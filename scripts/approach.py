"""Why NPSMC fails most of its unstable scorecard cases: the approach from rest, which Table 2
and the scorecard leave out, and the motor base's gain.

    python scripts/approach.py     # writes results/reference/approach.json (about a minute)

1. Every controller with the shipped gains on the nominal MuJoCo arm along the default
   reference: each joint's largest error during the approach (rest to the path's start) and
   along the path (Table 2's part).
2. NPSMC on the scorecard's default-path plants where it is unstable (and on the nominal and
   lag × 2 plants, for the price), with the base's K_p as shipped and a hundredth of it, all
   else unchanged: which runs finish, and their end-effector max error.

docs/tuning.md quotes it ("Why NPSMC is unstable where it is").
"""

from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
# This folder holds numbers.py, which would shadow the standard library's `numbers` (numpy needs it).
if sys.path and Path(sys.path[0]).resolve() == ROOT / "scripts":
    sys.path.pop(0)

import numpy as np  # noqa: E402

from pneumarm import description, models, plants, runtime, tuning  # noqa: E402
from pneumarm.experiments import evaluate, tracking  # noqa: E402
from pneumarm.results import write_json  # noqa: E402

#: The plants of part 2: NPSMC's unstable default-path cases, the nominal and the slow valves.
PLANTS = ("nominal", "lag_0.5", "delay_2", "payload_3", "random_0", "lag_2")
#: The base's K_p in part 2, as a factor of the shipped one (keys without dots: they are
#: the docs' dotted paths into the file).
BASE_KP_FACTORS = {"shipped": 1.0, "hundredth": 0.01}


def _plant(desc: description.Description, name: str) -> description.Description:
    if name in evaluate.PLANT_FACTORS:
        return tuning.scaled_plant(desc, evaluate.PLANT_FACTORS[name])
    return tuning.perturbed(desc, tuning.random_factors(desc, evaluate.RANDOM_SEEDS[name], evaluate.RANDOM_SPREAD))


def _errors(desc: description.Description, ref, run: dict) -> dict:
    error = np.degrees(np.abs(run["angle"] - run["reference"]))
    return {"approach_max_deg": dict(zip(desc.names, error[:ref.path_start].max(axis=0).tolist())),
            "path_max_deg": dict(zip(desc.names, error[ref.path_start:].max(axis=0).tolist()))}


def main() -> int:
    desc = description.load(None, None)
    ref = runtime.reference(desc)
    out: dict = {"experiment": "approach", "plant": "mujoco", "path": desc.experiments.tracking.path,
                 "approach_s": ref.path_start * desc.control.period, "controllers": {}, "base_kp": {}}
    for kind in models.CONTROLLERS:
        run = plants.simulate(desc, "mujoco", kind, ref.reference, progress=False)
        out["controllers"][kind] = {"stable": run["stable"], **_errors(desc, ref, run)}
        e = out["controllers"][kind]
        e["approach_worst_deg"] = max(e["approach_max_deg"].values())
        e["path_worst_deg"] = max(e["path_max_deg"].values())
        print(f"{kind}: approach worst {e['approach_worst_deg']:.2f} deg, path worst {e['path_worst_deg']:.3f} deg",
              flush=True)
    shipped = desc.controllers.gains["npsmc"]["base"].kp
    for label, factor in BASE_KP_FACTORS.items():
        d0 = description.apply_overrides(desc, [f"controllers.npsmc.gains.base.kp={shipped * factor!r}"])
        rows = {}
        for name in PLANTS:
            d = _plant(d0, name)
            run = plants.simulate(d, "mujoco", "npsmc", ref.reference, progress=False)
            rows[name.replace(".", "_")] = {"stable": run["stable"], "stopped": run["stopped"],
                          "end_effector_max_mm": tracking.metrics(d, ref, run)["end_effector"]["max_error_mm"]
                          if run["stable"] else None}
            if name == "nominal" and run["stable"]:
                rows[name.replace(".", "_")]["approach_worst_deg"] = max(_errors(d, ref, run)["approach_max_deg"].values())
        out["base_kp"][label] = {"kp": shipped * factor, "plants": rows,
                                         "stable": sum(r["stable"] for r in rows.values())}
        print(f"base kp {label}: " + ", ".join(f"{k} {'%.2f mm' % v['end_effector_max_mm'] if v['stable'] else 'unstable'}"
                                                  for k, v in rows.items()), flush=True)
    write_json(ROOT / "results" / "reference" / "approach.json", out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
