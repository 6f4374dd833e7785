"""The Rust core's criterion benchmarks: controller steps, the joint's and the arm's closed
loops, and the closed-form kinematics, in one ``cargo bench`` run.

Run: ``python benchmarks/core.py [--markdown] [--smoke]``. Runs the ``joint``, ``arm``,
``kinematics`` and ``options`` benches of ``pneumarm-core`` (1 s warm-up, 3 s measurement each), reads
criterion's median estimates from ``target/criterion`` (the joint, kinematics and options benches in
thread CPU time, ``benches/cpu_time.rs``: the machine is shared, and wall time would count
the waits for a core), writes ``benchmarks/results/core.json``
and prints a Markdown table; ``--markdown`` rewrites BENCHMARKS.md's ``core`` section.
"""

from __future__ import annotations

from sections import ROOT, arguments, criterion, criterion_median_ns, publish

#: (criterion id, what, work items per iteration, item, target ns per item or None).
BENCHES = [
    ("npsmc_leso_step", "one LESO + NPSMC step (input model off)", 1, "step", 16.0),
    ("pid_step", "one PID step", 1, "step", None),
    ("closed_loop_1000_periods_substeps_1", "joint closed loop: encoder + NPSMC + 2 valves + joint, 1 sub-step",
     1000, "period", None),
    ("closed_loop_1000_periods_substeps_4", "joint closed loop, 4 sub-steps (the shipped default)", 1000, "period", None),
    ("arm_decoupled/1000_periods_substeps_1", "decoupled 6-joint arm with NPSMC, 1 sub-step", 1000, "arm period", None),
    ("arm_decoupled/1000_periods_substeps_4", "decoupled 6-joint arm with NPSMC, 4 sub-steps", 1000, "arm period", None),
    ("forward", "`Arm::forward`, one pose (Table 1's exact turns, polynomial sincos)", 1, "pose", 60.0),
    ("forward_general_twists", "the same with a twist 1e-13 off Table 1 (general plane rotations, no exact turns)", 1,
     "pose", None),
    ("forward_generic_product", "the same pose as a product of 4×4 link transforms (`dh::modified_forward`, libm)", 1,
     "pose", None),
    ("batch/forward_batch_4096_baseline", "`Arm::forward_batch`, 4096 poses, one core, baseline SSE2", 4096, "pose", None),
    ("batch/forward_batch_4096_avx512", "`Arm::forward_batch`, 4096 poses, one core, AVX-512F (as the binding runs it)",
     4096, "pose", None),
    ("batch/forward_4096_one_core", "`Arm::forward` over 4096 poses, one core", 4096, "pose", None),
    ("batch/inverse_4096_all_branches", "`Arm::inverse` over 4096 poses, every branch", 4096, "pose", None),
    ("npsmc_options/none", "NPSMC step with input model and spring compensation, no options (options bench)", 1, "step", None),
    ("npsmc_options/feedforward", "the same with the model feed-forward (docs/options.md)", 1, "step", None),
    ("npsmc_options/b0_schedule", "the same with b0 scheduling", 1, "step", None),
    ("npsmc_options/valve_preview", "the same with the valve lead (preview is the loop's)", 1, "step", None),
    ("npsmc_options/all", "the same with all three options", 1, "step", None),
]


def main() -> None:
    args = arguments(__doc__, "core")
    criterion(["joint", "arm", "kinematics", "options"], args.smoke)
    rows = []
    for bench, what, items, item, target in BENCHES:
        if bench.endswith("avx512") and not (ROOT / "target" / "criterion" / bench).exists():
            continue   # a CPU without AVX-512F: the bench does not run
        ns = criterion_median_ns(bench)
        rows.append({"bench": bench, "what": what, "median_ns": ns, "items": items, "item": item,
                     "ns_per_item": ns / items, "target_ns": target})
    lines = ["| criterion bench | what | median | per item | target | met |", "|---|---|---|---|---|---|"]
    for r in rows:
        median = f"{r['median_ns'] / 1e3:.1f} µs" if r["median_ns"] >= 1e4 else f"{r['median_ns']:.1f} ns"
        target = "" if r["target_ns"] is None else f"≤ {r['target_ns']:.0f} ns"
        met = "" if r["target_ns"] is None else ("yes" if r["ns_per_item"] <= r["target_ns"] else "no")
        lines.append(f"| `{r['bench']}` | {r['what']} | {median} | {r['ns_per_item']:.1f} ns/{r['item']} "
                     f"({1e3 / r['ns_per_item']:.2f} M/s) | {target} | {met} |")
    ns = {r["bench"]: r["ns_per_item"] for r in rows}
    overhead = {k: ns[f"npsmc_options/{k}"] - ns["npsmc_options/none"] for k in ("feedforward", "b0_schedule", "valve_preview", "all")}
    lines += ["", "Control options (docs/options.md) over the same step without them (target: at most +30 ns each): "
              + ", ".join(f"{k} {v:+.1f} ns ({'met' if v <= 30.0 else 'not met'})" for k, v in overhead.items()
                          if k != "all")
              + f"; all three together {overhead['all']:+.1f} ns."]
    publish("core", {"rows": rows, "options_overhead_ns": overhead}, "\n".join(lines),
            "`python benchmarks/core.py --markdown` (criterion medians, one `cargo bench` run)", args.markdown, args.smoke)


if __name__ == "__main__":
    main()
