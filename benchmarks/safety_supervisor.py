"""The safety supervisor's cost per joint step (criterion).

Run: ``python benchmarks/safety_supervisor.py [--markdown]``. Runs the criterion benchmarks
of ``crates/pneumarm-core/benches/safety.rs`` in one ``cargo bench`` call (1000 periods
each: the supervisor around a controller that costs nothing, a LESO-NPSMC alone, the
NPSMC behind its supervisor), reads their median estimates from ``target/criterion``,
writes ``benchmarks/results/safety_supervisor.json`` and prints a Markdown table;
``--markdown`` rewrites BENCHMARKS.md's ``safety_supervisor`` section. Target: the
supervisor adds at most 20 ns per joint step (the supervised NPSMC step less the NPSMC
step alone, the issue's measure).
"""

from __future__ import annotations

import json
import os

from sections import ROOT, arguments, criterion, publish

STEPS = 1000
TARGET_NS = 20.0
BENCHES = ("supervisor_1000_steps", "npsmc_1000_steps", "supervised_npsmc_1000_steps",
           "supervised_npsmc_monitor_1000_steps")


def median_ns(name: str) -> float:
    est = json.loads((ROOT / "target" / "criterion" / "safety" / name / "new" / "estimates.json").read_text())
    return est["median"]["point_estimate"]


def main() -> None:
    args = arguments(__doc__, "safety_supervisor")
    criterion(["safety"], args.smoke, warm_up=3.0, measurement=5.0)   # criterion's own defaults
    load = os.getloadavg()[0]
    per_step = {name: median_ns(name) / STEPS for name in BENCHES}
    alone = per_step["supervisor_1000_steps"]
    added = per_step["supervised_npsmc_1000_steps"] - per_step["npsmc_1000_steps"]
    monitor = per_step["supervised_npsmc_monitor_1000_steps"] - per_step["supervised_npsmc_1000_steps"]
    rows = [{"bench": name, "ns_per_step": ns} for name, ns in per_step.items()]
    results = {"rows": rows, "load_average_1min": load, "supervisor_alone_ns": alone, "added_to_npsmc_ns": added, "target_ns": TARGET_NS,
               "met": bool(added <= TARGET_NS), "monitor_added_ns": monitor,
               "monitor_ratio": per_step["supervised_npsmc_monitor_1000_steps"] / per_step["supervised_npsmc_1000_steps"]}
    lines = ["| criterion bench (1000 periods) | ns per joint step |", "|---|---|"]
    lines += [f"| `safety/{r['bench']}` | {r['ns_per_step']:.1f} |" for r in rows]
    lines += ["", f"What the supervisor adds to an NPSMC step: {added:.1f} ns per joint step (target ≤ {TARGET_NS:.0f} ns: "
              f"{'met' if results['met'] else 'not met'}); around a controller that costs nothing, with the loop's own "
              f"overhead: {alone:.1f} ns, "
              f"{alone / per_step['npsmc_1000_steps']:.2f} of an NPSMC step. The model-consistency monitor (off by "
              f"default; its own LESO with the valves' lag and delay) adds {monitor:.1f} ns to the supervised step "
              f"(× {results['monitor_ratio']:.2f}), measured side by side in the same run. Load average while measuring: "
              f"{load:.1f} on this machine's cores (shared: absolute times swell with it, ratios less)."]
    publish("safety_supervisor", results, "\n".join(lines),
            "`python benchmarks/safety_supervisor.py --markdown` (criterion medians, one `cargo bench` run)", args.markdown,
            args.smoke)


if __name__ == "__main__":
    main()
