"""The runtime against the MuJoCo HIL server over loopback UDP: Table 2 beside the in-process
MuJoCo simulation's, the gaps the link saw, and both processes' timing.

Run: ``python benchmarks/hil_mujoco.py [--markdown] [--smoke]``. Starts ``pneumarm hil-server
--plant mujoco`` and ``pneumarm run --coupled --io udp://...`` on the default description and
path (20 s in real time; ``--smoke``: one 1 s lap, prints, writes nothing), reads the log's
Table 2 (``pneumarm log plot``), runs ``plants.simulate(..., "mujoco")`` with the same seed,
writes ``benchmarks/results/hil_mujoco.json`` and prints a Markdown table; ``--markdown``
rewrites BENCHMARKS.md's ``hil_mujoco`` section. The gap is the longest interval between two
fresh measurements on the runtime's clock; ``tests/test_runtime_mujoco.py`` derives its
tolerance from it.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from sections import ROOT, arguments, publish

sys.path.insert(0, str(ROOT / "python"))


def main() -> None:
    args = arguments(__doc__, "hil_mujoco")
    from pneumarm import cli, description, plants, runtime
    from pneumarm.experiments import tracking
    sets = ["experiments.tracking.laps=1", "experiments.tracking.lap_time=1.0"] if args.smoke else []
    flags = [a for s in sets for a in ("--set", s)]
    desc = description.load(None, sets)
    ref = runtime.reference(desc)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    with tempfile.TemporaryDirectory() as tmp:
        server = subprocess.Popen([sys.executable, "-m", "pneumarm.cli", "hil-server", "--plant", "mujoco",
                                   "--bind", f"127.0.0.1:{port}", "--exit-on-stop", "--duration", "120",
                                   "--out", f"{tmp}/hil", *flags], stdout=subprocess.PIPE, text=True)
        try:
            server.stdout.readline()
            cli.main(["run", "--coupled", "--io", f"udp://127.0.0.1:{port}", "--out", f"{tmp}/run", *flags])
            server.wait(timeout=60)
        finally:
            server.kill()
        cli.main(["log", "plot", f"{tmp}/run", *flags])
        timing = json.loads(Path(f"{tmp}/run/timing.json").read_text())
        hil = json.loads(Path(f"{tmp}/hil/hil_stats.json").read_text())
        ours = json.loads(Path(f"{tmp}/run/plot/table2.json").read_text())["controllers"]["npsmc"]
        log = runtime.read_log(Path(f"{tmp}/run/log.mcap"))
    sim = plants.simulate(desc, "mujoco", "npsmc", ref.reference, seed=desc.experiments.tracking.seed, progress=False)
    theirs = tracking.metrics(desc, ref, {**sim, "angle": sim["measured"]})
    fresh = log["log_time_ns"][log["fresh"]]
    t = timing["timing"]
    points = {p: {"hil_max_mm": ours[p]["max_error_mm"], "sim_max_mm": theirs[p]["max_error_mm"],
                  "hil_rms_mm": (ours[p]["mse_mm2"] or 0.0) ** 0.5, "sim_rms_mm": (theirs[p]["mse_mm2"] or 0.0) ** 0.5}
              for p, _ in tracking.POINTS}
    results = {
        "cycles": t["cycles"], "outcome": timing["outcome"], "load_average": os.getloadavg()[0],
        "points": points, "longest_gap_ms": float(np.diff(fresh).max()) / 1e6 if len(fresh) > 1 else None,
        "period_error_us": {k: v / 1e3 for k, v in t["period_error_ns"].items()},
        "round_trip_us": {k: v / 1e3 for k, v in t["round_trip_ns"].items()},
        "runtime_skipped": t["skipped"], "stale_cycles": timing["link"]["stale_cycles"],
        "server_periods": hil["periods"], "server_overruns": hil["overruns"], "non_finite": hil["non_finite"],
    }
    rows = [f"| {p.replace('_', ' ')} | {v['sim_max_mm']:.3f} | {v['hil_max_mm']:.3f} | {v['sim_rms_mm']:.3f} | "
            f"{v['hil_rms_mm']:.3f} |" for p, v in points.items()]
    pe, rtt = results["period_error_us"], results["round_trip_us"]
    table = "\n".join([
        f"NPSMC on {'one 1 s lap (smoke)' if args.smoke else 'the default path'} ({results['cycles']} cycles, outcome {results['outcome']}), the runtime "
        f"over loopback UDP to the MuJoCo HIL server, against the in-process MuJoCo run (same seed; encoder "
        f"readings in both). Load average {results['load_average']:.1f}.", "",
        "| point | max error in-process (mm) | max error HIL (mm) | RMS in-process (mm) | RMS HIL (mm) |",
        "|---|---|---|---|---|", *rows, "",
        f"Longest interval between fresh measurements {results['longest_gap_ms']:.1f} ms; runtime period "
        f"error median {pe['median']:.1f} µs, worst {pe['max']:.1f} µs ({results['runtime_skipped']} deadlines "
        f"skipped); round trip median {rtt['median']:.1f} µs; server overruns {results['server_overruns']} of "
        f"{results['server_periods']} periods; {results['stale_cycles']} cycles without a fresh measurement.",
    ])
    publish("hil_mujoco", results, table, "`python benchmarks/hil_mujoco.py --markdown`", args.markdown, args.smoke)


if __name__ == "__main__":
    main()
