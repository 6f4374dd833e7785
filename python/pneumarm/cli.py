"""The ``pneumarm`` command line. Degrees and bar appear here; everything below is SI.

Every command takes ``--config FILE`` (repeatable: a description of an arm of its own when it
has ``[kinematics]`` and ``[joints]``, else an adjustment of the shipped reference arm; or a
preset name) and
``--set table.key=value`` (repeatable; ``--set plant.table.key=value`` changes only the
simulated truth, not what the controllers believe). Bad input exits with code 2 and one line.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import re
import signal
import threading
import sys
from pathlib import Path

import numpy as np

from pneumarm import description, figures, models, results, sweep
from pneumarm.results import write_text


class RuntimeFailure(Exception):
    """The runtime binary failed at run time (not bad input): exit code 1."""


def _common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--config", metavar="FILE", action="append", default=[],
                   help="robot description (TOML; repeatable, applied in order): with [kinematics] and [joints] an arm of its "
                        "own, else an overlay on the reference arm; or a shipped preset: battery (gains tuned on the "
                        "scorecard's plant axes, chosen on held-out cases: the start for a real arm), robust, "
                        "accurate (gains tuned on the nominal plants only), hardware")
    p.add_argument("--set", metavar="KEY=VALUE", action="append", default=[], dest="overrides",
                   help="override one parameter of the model (and so of the plant), e.g. --set "
                        "valve.transport_delay=0.008; plant.KEY=VALUE changes only the simulated truth "
                        "(repeatable)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def _count(lo: int, hi: int):
    """An argparse type: an integer in [lo, hi]."""
    def parse(text: str) -> int:
        try:
            v = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f"{v} is outside [{lo}, {hi}]")
        return v
    return parse


def _number(text: str) -> float:
    """An argparse type: a finite number."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"{text!r} is not finite")
    return v


def _scheduler(text: str) -> str:
    """An argparse type: a Dask scheduler address ``tcp://HOST:PORT``."""
    m = re.fullmatch(r"(tcp|tls)://([^:/\s]+):(\d+)", text)
    if not m or not 0 < int(m.group(3)) < 65536:
        raise argparse.ArgumentTypeError(f"{text!r} is not a scheduler address tcp://HOST:PORT")
    return text


def _rate(text: str) -> float:
    """An argparse type: a fraction in [0, 1]."""
    v = _number(text)
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"{v} is outside [0, 1]")
    return v


def _seconds(text: str) -> float:
    """An argparse type: a duration >= 0 s."""
    v = _number(text)
    if v < 0.0:
        raise argparse.ArgumentTypeError(f"{v} is negative")
    return v


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (exit code 2); ``--help`` shows the usage; and
    a negative number in exponent form (``-1e-3``) is a number, not an option."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self._negative_number_matcher = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message}\n")


def _sweep_arguments(p: argparse.ArgumentParser, items: str) -> None:
    """The options every sweep (``evaluate``, ``robustness``) shares: which controllers, and
    where its ``items`` run (local processes or a Dask scheduler's workers)."""
    p.add_argument("--controller", action="append", choices=models.CONTROLLERS,
                   help="controller (repeatable; default: all)")
    p.add_argument("--workers", type=_count(1, 1024), default=None, help="processes (default: one per core)")
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", type=_scheduler, default=None,
                   help=f"run the {items} on this Dask distributed scheduler's workers instead of local processes")


def _parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pneumarm", description=__doc__.splitlines()[0])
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
    rp.add_argument("--plant", default="mujoco", choices=["mujoco", "decoupled"],
                    help="arm plant for path tracking (default: mujoco)")
    rp.add_argument("--evaluate", action="store_true",
                    help="also run the scorecard (pneumarm evaluate) into OUT/evaluate and add it to the report")
    _common(rp)

    tp = sub.add_parser("track", help="end-effector path tracking (Figs. 13-17, Table 2)",
                        description="Tracks the description's path with each controller on the arm.")
    tp.add_argument("--controller", action="append", choices=models.CONTROLLERS,
                    help="controller (repeatable; default: all)")
    tp.add_argument("--plant", default="mujoco", choices=["mujoco", "decoupled"], help="arm plant (default: mujoco)")
    tp.add_argument("--out", default="out/tracking", type=Path, help="output folder")
    tp.add_argument("--render", action="store_true",
                    help="also render the first controller's run with MuJoCo (arm_strip.png, arm.gif; "
                         "about a second more; reproduce always renders)")
    _common(tp)

    up = sub.add_parser("tune", help="tune each joint's gains on training cases, choose on held-out ones (optuna)",
                        description="Searches every joint's gains of each controller on a training set (the "
                                    "tracking path on nominal, slow-valve, heavy and light decoupled plants and the "
                                    "nominal MuJoCo arm), scored by max |error| plus saturation and chattering "
                                    "penalties; chooses among the best combinations on a disjoint validation set "
                                    "(other paths, plants and seeds). Writes gains.toml (use it with --config), "
                                    "tuning.json (training and validation scores, provenance) and the optuna "
                                    "study (a journal file in --out, or --storage). The plant only is perturbed: "
                                    "the controllers are always designed from the model.")
    up.add_argument("--controller", action="append", choices=models.CONTROLLERS,
                    help="controller to tune (repeatable; default: all)")
    up.add_argument("--trials", type=_count(1, 10**6), default=200, help="trials per joint (default: 200)")
    up.add_argument("--seed", type=_count(0, 2**32 - 1), default=0, help="sampler seed (default: 0)")
    up.add_argument("--robust", action="store_true",
                    help="also train on MuJoCo with slow valves and two ±20%% random plants, weighted "
                         "0.25 (slower; how the shipped gains were tuned)")
    up.add_argument("--storage", metavar="URL",
                    help="optuna storage shared with `pneumarm tune-worker` on other machines: an RDB URL "
                         "(sqlite:///FILE, postgresql://USER@HOST/DB) or a journal file (default: OUT/KIND/study.log)")
    up.add_argument("--workers", type=_count(1, 256), default=1,
                    help="local worker processes on the study (default: 1)")
    up.add_argument("--out", default="out/tune", type=Path, help="output folder")
    _common(up)

    tw = sub.add_parser("tune-worker", help="add trials to a running tuning study (any machine)",
                        description="Joins the study of `pneumarm tune --storage URL` (pass the same --config and "
                                    "--set) and runs trials until its budget is met; a killed worker loses only "
                                    "the trial it was running.")
    tw.add_argument("--controller", required=True, choices=models.CONTROLLERS, help="controller of the study")
    tw.add_argument("--storage", metavar="URL", required=True, help="the study's optuna storage (see tune --storage)")
    tw.add_argument("--seed", type=_count(0, 2**32 - 1), default=1, help="this worker's sampler seed (default: 1)")
    _common(tw)

    rb = sub.add_parser("robustness", help="Table 2 over plants with every physical parameter perturbed",
                        description="Runs N plants, each physical parameter of the plant scaled by a factor "
                                    "uniform in [1 - spread, 1 + spread], under the controllers designed from "
                                    "the model (which is not perturbed), in parallel processes; writes the "
                                    "distribution of the Table 2 metrics.")
    rb.add_argument("--samples", type=_count(1, 10**6), default=20, help="number of perturbed plants (default: 20)")
    rb.add_argument("--spread", type=_number, default=0.2, help="relative spread of every factor (default: 0.2)")
    rb.add_argument("--seed", type=_count(0, 2**32 - 1), default=100, help="seed of the first plant's factors (default: 100)")
    _sweep_arguments(rb, "samples")
    rb.add_argument("--plant", default="mujoco", choices=["mujoco", "decoupled"], help="arm plant (default: mujoco)")
    rb.add_argument("--out", default="out/robustness", type=Path, help="output folder")
    _common(rb)

    ev = sub.add_parser("evaluate", help="the scorecard: controllers over a battery of paths x plants",
                        description="Runs each controller over the fixed battery of paths (the description's "
                                    "path at 1x, 2x, 4x speed, a lemniscate, rest-to-rest waypoints, joint "
                                    "set-points of 15 and 60 deg) x plants (nominal; valve lag and delay x0.5 "
                                    "and x2; payload x0 and x3; muscle force x0.8 and x1.2; friction x2; four "
                                    "random +-20%% plants) on the MuJoCo arm, the plant changed, the "
                                    "controllers designed from the model; writes evaluate.json, .parquet, "
                                    ".md, .png and report.html. The default path on the nominal plant is "
                                    "in-sample (the shipped gains were tuned on it).")
    _sweep_arguments(ev, "cases")
    ev.add_argument("--cases", action="append", default=[], metavar="PATH/PLANT",
                    help="only these cases (repeatable; * matches any; a bare name is a path or a plant), "
                         "e.g. --cases 'default/*' --cases nominal")
    ev.add_argument("--quick", action="store_true", help="a four-case battery (for tests and a first look)")
    ev.add_argument("--out", default="out/evaluate", type=Path, help="output folder")
    _common(ev)
    from pneumarm.experiments.safety import SCENARIOS
    sf = sub.add_parser("safety", help="fault and contact scenarios on the MuJoCo arm, pass/fail per controller",
                        description="Runs a safety scenario (or all) on one joint of the arm on the MuJoCo "
                                    "plant for each controller, behind the safety supervisor; writes safety.json "
                                    "(metrics, each threshold's verdict), safety.parquet and a PNG per scenario. "
                                    "Settings and thresholds: [experiments.safety] (docs/safety.md). Scenarios: "
                                    + ", ".join(SCENARIOS) + ".")
    sf.add_argument("scenario", choices=[*SCENARIOS, "all"], metavar="SCENARIO",
                    help="one of " + ", ".join(SCENARIOS) + ", or all")
    sf.add_argument("--controller", action="append", choices=models.CONTROLLERS,
                    help="controller (repeatable; default: all)")
    sf.add_argument("--out", default="out/safety", type=Path, help="output folder (default: out/safety)")
    _common(sf)

    wp = sub.add_parser("workspace", help="the reachable workspace (Fig. 7)",
                        description="Samples joint angles within the limits; writes points, volume and figure.")
    wp.add_argument("--out", default="out/workspace", type=Path, help="output folder")
    _common(wp)

    ep = sub.add_parser("export", help="write the arm as URDF or MuJoCo MJCF",
                        description="Prints the arm of the description (its model, or with --arm plant "
                                    "the simulated truth) as URDF or MJCF.")
    ep.add_argument("format", choices=["urdf", "mjcf"])
    ep.add_argument("--arm", choices=["model", "plant"], default="model", help="which arm (default: model)")
    _common(ep)

    kp = sub.add_parser("kinematics", help="the arm's DH table and the Fig. 5 verification",
                        description="show: print the kinematic chain; verify: path -> IK -> FK error.")
    kp.add_argument("action", choices=["show", "verify"])
    kp.add_argument("--convention", choices=["modified", "standard"], default="modified",
                    help="show: print the chain in modified (Craig, the paper's) or standard DH")
    _common(kp)

    fp = sub.add_parser("fk", help="forward kinematics for the joint angles in degrees",
                        description="Prints the tool pose (4x4, m) for one angle per joint, in degrees.")
    fp.add_argument("angles", nargs="+", type=_number, metavar="DEG")
    _common(fp)

    ip = sub.add_parser("ik", help="inverse kinematics for a position (and orientation)",
                        description="X Y Z in metres, optional ROLL PITCH YAW in degrees "
                                    "(R = Rz(yaw) Ry(pitch) Rx(roll)) of the tool; without them, position-only "
                                    "IK (of the wrist centre on the paper's 6R, whose wrist angles are then "
                                    "free, else of the tool point). The paper's 6R gives every closed-form "
                                    "branch, other arms the numerical solution. A target out of reach exits 2.")
    ip.add_argument("values", nargs="+", type=_number, metavar="X Y Z [ROLL PITCH YAW]")
    _common(ip)

    idp = sub.add_parser("identify", help="fit muscles, valves and joints to a lab's measurements",
                         description="Fits a part of the arm to measurements (CSV) and writes the description "
                                     "table it belongs in, with uncertainties, a JSON report and a figure.")
    ids = idp.add_subparsers(dest="part", required=True)
    im = ids.add_parser("muscle", help="Eq. 1 (Sárosi's form) from force measurements",
                        description="CSV columns: pressure_pa, force_n, and length_m (with --nominal-length) or "
                                    "contraction (a fraction); optional sweep = up/down for hysteresis.")
    im.add_argument("csv", type=Path, help="measurements")
    im.add_argument("--name", default="identified", help="muscle type name in the written table")
    im.add_argument("--nominal-length", type=_number, default=None, help="nominal length L0, m")
    im.add_argument("--max-pressure", type=_number, default=None, help="rated pressure, Pa (default: the largest measured)")
    im.add_argument("--out", default=Path("out/identify/muscle"), type=Path, help="output folder")
    _common(im)
    iv = ids.add_parser("valve", help="first-order lag and transport delay from a pressure log",
                        description="CSV columns: time_s, command_pa (commanded pressure), pressure_pa (measured).")
    iv.add_argument("csv", type=Path, help="log: CSV, or the runtime's log.mcap (or its run folder) with --joint/--side")
    iv.add_argument("--joint", help="in a runtime log: the pair whose valve to fit")
    iv.add_argument("--side", default="left", choices=["left", "right"], help="in a runtime log: which valve (default: left)")
    iv.add_argument("--name", default="identified", help="valve type name in the written table")
    iv.add_argument("--max-delay", type=_number, default=0.1, help="longest delay scanned, s (default: 0.1)")
    iv.add_argument("--out", default=Path("out/identify/valve"), type=Path, help="output folder")
    _common(iv)
    ij = ids.add_parser("joint", help="inertia, friction, gravity and b0 of a pair from a logged run",
                        description="CSV columns: time_s, angle_rad (encoder), pressure_left_pa, "
                                    "pressure_right_pa (a motor: voltage_v), optional external_torque_nm; or "
                                    "the runtime's log.mcap. The description's model gives the muscles (a "
                                    "motor: its gain).")
    ij.add_argument("csv", type=Path, help="log: CSV, or the runtime's log.mcap (or its run folder)")
    ij.add_argument("--joint", required=True, help="the joint's name in the description")
    ij.add_argument("--out", default=Path("out/identify/joint"), type=Path, help="output folder")
    _common(ij)
    ie = ids.add_parser("excite", help="logs to identify from, produced safely on the simulated arm",
                        description="--joint NAME: the joint's designed excitation (a multi-sine well inside "
                                    "its limits) on the plant, logged as a lab would (joint and valve CSVs); "
                                    "--muscle TYPE: a static sweep of the plant's muscle on a virtual bench.")
    which = ie.add_mutually_exclusive_group(required=True)
    which.add_argument("--joint", help="a pair's name")
    which.add_argument("--muscle", help="a muscle type's name")
    ie.add_argument("--duration", type=_number, default=60.0, help="joint excitation length, s (default: 60)")
    ie.add_argument("--seed", type=_count(0, 2**32 - 1), default=0, help="noise seed (default: 0)")
    ie.add_argument("--io", help="--joint through the real-time runtime instead: sim (in-process) or udp://HOST:PORT; "
                                 "writes log.mcap")
    ie.add_argument("--out", default=Path("out/identify/logs"), type=Path, help="output folder")
    _common(ie)
    ia = ids.add_parser("all", help="fit every log given and write the model layer (model.toml)",
                        description="Fits muscles first, then valves and joints with the fitted muscles, and "
                                    "writes model.toml: use it after the arm's description "
                                    "(--config ARM --config model.toml).")
    ia.add_argument("--muscle", action="append", default=[], metavar="TYPE=CSV", help="a muscle type's sweep")
    ia.add_argument("--valve", action="append", default=[], metavar="TYPE=CSV",
                    help="a valve type's log (default is the [valve] table itself)")
    ia.add_argument("--joint", action="append", default=[], metavar="NAME=CSV", help="a pair's log")
    ia.add_argument("--out", default=Path("out/identify"), type=Path, help="output folder")
    _common(ia)
    ic = ids.add_parser("compare", help="controllers built and tuned on the identified model against the "
                                         "datasheet's, scored on hidden plants",
                        description="Issue 13's fair comparison (docs/identification.md): per hidden plant, excite and "
                                    "identify it, tune both labs (datasheet model, identified model) with the same "
                                    "budget, score both on the plant; writes compare.json and compare.png. The arm is "
                                    "the reference arm (no --config or --set).")
    ic.add_argument("--seeds", type=_count(0, 2**32 - 1), nargs="+", default=[0, 1, 2],
                    help="hidden plants: 0 is the hand-written one, others drawn from their ranges (default: 0 1 2)")
    ic.add_argument("--trials", type=_count(1, 10000), default=3, help="tuning trials per joint, both labs (default: 3)")
    ic.add_argument("--cases", nargs="+", default=["default/*"], metavar="PATTERN",
                    help="scorecard cases, PATH/PLANT with * wildcards (default: default/*)")
    ic.add_argument("--controller", action="append", choices=models.CONTROLLERS,
                    help="controller (repeatable; default: npsmc and pid)")
    ic.add_argument("--ablate", action="store_true",
                    help="also score each lab's model with one identified group (valve, payload, friction, "
                         "hysteresis) swapped, and with the other lab's tuned gains")
    ic.add_argument("--gains", default="own", metavar="own|shipped|third|GAINS.toml",
                    help="own: each lab tunes on its own model (default); shipped: both labs the description's "
                         "gains; third: both labs the gains tuned once on a third model; a gains.toml (pneumarm "
                         "tune's): both labs those, so only the model differs")
    ic.add_argument("--b0-margin", type=_number, default=1.0, metavar="M",
                    help="with shared gains: lab B's LESO b0 (NPSMC, ADRC) M x the identified one, a margin like "
                         "the datasheet's (default: 1, none)")
    ic.add_argument("--jobs", type=_count(1, 64), default=2, help="processes (default: 2)")
    ic.add_argument("--smoke", action="store_true", help="one plant, NPSMC, 2 trials, default/nominal")
    ic.add_argument("--work", type=Path, help="keep the logs, models, tunings and scorecards here; a rerun resumes "
                                              "from them (default: a temporary folder)")
    ic.add_argument("--out", default=Path("out/identify/compare"), type=Path, help="output folder")
    ic.add_argument("--quiet", action="store_true", help="no progress bars")
    ic.set_defaults(config=[], overrides=[])

    rn = sub.add_parser("run", help="the controllers in real time on an arm: simulated in-process or over UDP",
                        description="Runs one controller per joint at the control period on absolute deadlines "
                                    "(the Rust binary pneumarm-rt) along the description's tracking path; writes "
                                    "log.mcap (every cycle), timing.json and spec.json (docs/runtime.md). Ctrl-C or "
                                    "SIGTERM brings the arm to a safe stop before exit.")
    rn.add_argument("--io", default="sim", help="sim (the simulated arm in-process), udp://HOST:PORT (an I/O "
                                               "server such as pneumarm hil-server) or serial:///dev/ttyX[?baud=N] "
                                               "(a microcontroller I/O board; default 2000000 baud)")
    rn.add_argument("--controller", default="npsmc", choices=models.CONTROLLERS, help="controller (default: npsmc)")
    rn.add_argument("--path", choices=description.PATHS, help="tracking path (default: experiments.tracking.path)")
    rn.add_argument("--coupled", action="store_true",
                    help="design the controllers' b0 for the coupled arm (apparent inertia, as the MuJoCo "
                         "simulation does): for hil-server --plant mujoco or a real arm")
    rn.add_argument("--lockstep", action="store_true",
                    help="in lockstep with an I/O server in lockstep (hil-server --lockstep): each reading "
                         "waits for the one answering the last command, so the run is the in-process "
                         "simulation's whatever the scheduling (udp:// or serial:// only)")
    rn.add_argument("--priority", type=_count(0, 99), default=0,
                    help="SCHED_FIFO priority to ask for (0: none; a warning where refused)")
    rn.add_argument("--out", default=Path("out/run"), type=Path, help="output folder")
    _common(rn)

    hs = sub.add_parser("hil-server", help="the simulated arm as a separate process behind the UDP protocol",
                        description="Serves the description's plant over UDP in real time, as an I/O board would: "
                                    "valve and motor voltages in, encoder counts and pressures out, a watchdog that "
                                    "ramps to the safe state when commands stop, and a lossy mode for tests.")
    hs.add_argument("--plant", default="decoupled", choices=["decoupled", "mujoco"],
                    help="arm plant: decoupled (Eq. 2 per joint) or mujoco (the coupled chain; UDP only) (default: decoupled)")
    hs.add_argument("--bind", default="127.0.0.1:47800", help="IP:PORT to listen on (default: 127.0.0.1:47800)")
    hs.add_argument("--serial", metavar="DEVICE", help="serve on a serial line instead of UDP: a device path, or pty "
                                                       "for a new pseudo-terminal pair (its path is printed)")
    hs.add_argument("--baud", type=_count(1, 4_000_000), default=2_000_000, help="the serial line's baud rate")
    hs.add_argument("--path", choices=description.PATHS, help="the path the runtime will track (sets the start pose)")
    for name, what in (("drop", "dropped"), ("delay", "delayed"), ("duplicate", "sent twice"), ("corrupt", "corrupted")):
        hs.add_argument(f"--{name}", type=_rate, default=0.0, help=f"fraction of datagrams {what} (0-1)")
    hs.add_argument("--delay-periods", type=_count(1, 1000), default=3, help="how long a delayed datagram waits, periods")
    hs.add_argument("--cut-after", type=_seconds, default=0.0, help="cut the link this long after the first command, s")
    hs.add_argument("--duration", type=_seconds, default=0.0, help="stop after this long, s (0: until stopped)")
    hs.add_argument("--exit-on-stop", action="store_true", help="exit once the runtime has stopped the arm")
    hs.add_argument("--lockstep", action="store_true",
                    help="while the arm runs, one period per command (for run --lockstep): a deterministic "
                         "run over a real link; no lossy mode with it")
    hs.add_argument("--out", default=Path("out/hil-server"), type=Path, help="output folder (spec.json, hil_stats.json)")
    _common(hs)

    lp = sub.add_parser("log", help="read a runtime log (log.mcap)",
                        description="Reads a run folder's log.mcap (also one cut short by a crash).")
    lps = lp.add_subparsers(dest="part", required=True)
    le = lps.add_parser("export", help="the log's cycles as Parquet or CSV")
    le.add_argument("run", type=Path, help="run folder (with log.mcap)")
    le.add_argument("--format", default="parquet", choices=["parquet", "csv"])
    le.add_argument("--joint", help="export this joint as the CSV `pneumarm identify joint` reads")
    le.add_argument("--out", type=Path, help="output folder (default: RUN/export)")
    _common(le)
    lv = lps.add_parser("live", help="a live view of a running arm on a Foxglove WebSocket server",
                        description="Follows RUN/log.mcap while the runtime writes it and serves every message "
                                    "to the Foxglove app (Open connection: ws://HOST:PORT); Ctrl-C stops.")
    lv.add_argument("run", type=Path, help="run folder (its log.mcap may not exist yet) or an .mcap file")
    lv.add_argument("--host", default="127.0.0.1", help="address to listen on (0.0.0.0: every interface)")
    lv.add_argument("--port", type=_count(0, 65535), default=8765, help="port to listen on (0: any free one)")
    lv.add_argument("--exit-at-end", action="store_true", help="stop once the run's log is complete")
    _common(lv)
    lt = lps.add_parser("plot", help="the tracking figures and Table 2 metrics of a logged run")
    lt.add_argument("run", type=Path, help="run folder (with log.mcap)")
    lt.add_argument("--out", type=Path, help="output folder (default: RUN/plot)")
    _common(lt)

    dp = sub.add_parser("describe", help="print the effective robot description: model, plant and their differences",
                        description="Prints the checked description after --config and --set as JSON: the "
                                    "model (what the controllers believe), the plant (the simulated truth), "
                                    "where they differ, control, controllers and experiments.")
    _common(dp)
    return parser


def _print_setpoint(summary: dict) -> None:
    print(f"set-point test on the {summary['joint']} joint, step to {summary['step_deg']:g} deg")
    print(f"{'controller':<10} {'overshoot %':>11} {'settle s':>9} {'ss err deg':>11} {'peak deg/s':>11} {'rms deg':>8}  flags")
    for kind, m in summary["controllers"].items():
        settle = "never" if m["settling_time_s"] is None else f"{m['settling_time_s']:.3f}"
        print(f"{kind:<10} {m['overshoot_percent']:>11.3f} {settle:>9} "
              f"{m['steady_state_error_deg']:>11.4f} {m['peak_velocity_deg_s']:>11.1f} {m['rms_error_deg']:>8.3f}  "
              f"{m['stopped'] or 'completed'}")


def _kinematics(args: argparse.Namespace, desc: description.Description) -> int:
    from pneumarm import kinematics

    k = desc.model.kinematics
    if args.command == "kinematics" and args.action == "show":
        limits = models.joint_limits(desc.model)
        if k.convention == "urdf":
            print(f"imported from URDF {k.urdf}: {len(desc.names)} revolute joints")
            for name, (lo, hi) in zip(desc.names, limits):
                print(f"  {name:<10} limits {math.degrees(lo):7.1f}..{math.degrees(hi):.1f} deg")
            return 0
        rows = [list(r) for r in k.dh]
        if args.convention == "standard" and k.convention == "modified":
            from pneumarm import dh_to_standard
            base, rows = dh_to_standard(rows)
            print("standard DH: T_i = RotZ(theta_i + offset_i) TransZ(d_i) TransX(a_i) RotX(alpha_i), "
                  "after the fixed base screw RotX(alpha_0) TransX(a_0):")
            print(np.array2string(np.array(base), precision=6, suppress_small=True))
        elif args.convention == "modified" and k.convention == "standard":
            from pneumarm import dh_to_modified
            rows, tool = dh_to_modified(rows)
            print("(converted from the description's standard DH; the fixed tool screw follows the last joint)")
        if args.convention == "standard":
            print(f"{'i':>2} {'joint':<10} {'d_i m':>7} {'offset deg':>11} {'a_i m':>7} {'alpha_i deg':>12} {'limits deg':>16}")
            for i, (name, (d, off, aa, alpha), (lo, hi)) in enumerate(zip(desc.names, rows, limits), 1):
                print(f"{i:>2} {name:<10} {d:>7.3f} {math.degrees(off):>11.1f} {aa:>7.3f} {math.degrees(alpha):>12.1f} "
                      f"{math.degrees(lo):>7.1f}..{math.degrees(hi):.1f}")
            return 0
        print("modified DH (Craig): T_i = RotX(alpha_{i-1}) TransX(a_{i-1}) RotZ(theta_i + offset_i) TransZ(d_i)")
        print(f"{'i':>2} {'joint':<10} {'alpha_i-1 deg':>14} {'a_i-1 m':>8} {'d_i m':>7} {'offset deg':>11} {'limits deg':>16}")
        for i, (name, (alpha, aa, d, off), (lo, hi)) in enumerate(zip(desc.names, rows, limits), 1):
            print(f"{i:>2} {name:<10} {math.degrees(alpha):>14.1f} {aa:>8.3f} {d:>7.3f} {math.degrees(off):>11.1f} "
                  f"{math.degrees(lo):>7.1f}..{math.degrees(hi):.1f}")
        return 0
    if args.command == "kinematics":
        r = kinematics.verify(desc)
        print(f"path -> IK -> FK over {r['points']} points: max error {r['max_error_m']:.3e} m, "
              f"mean {r['mean_error_m']:.3e} m")
        return 0
    tool = kinematics.chain(desc.model)
    n = len(desc.names)
    if args.command == "fk":
        if len(args.angles) != n:
            raise ValueError(f"fk takes one angle per joint ({n}: {', '.join(desc.names)}), got {len(args.angles)}")
        q = [math.radians(v) for v in args.angles]
        pose = np.array(tool.forward(q))
        print(np.array2string(pose, precision=6, suppress_small=True))
        outside = [n for n, v, (lo, hi) in zip(desc.names, q, tool.limits) if not lo <= v <= hi]
        if outside:
            print(f"[outside joint limits: {', '.join(outside)}]")
        return 0
    if len(args.values) not in (3, 6):
        raise ValueError(f"ik takes X Y Z or X Y Z ROLL PITCH YAW, got {len(args.values)} values")
    if any(abs(v) > 1e3 for v in args.values[:3]):
        raise ValueError(f"ik target {args.values[:3]} m is beyond 1 km (and beyond any arm's reach)")
    xyz = args.values[:3]
    if len(args.values) == 6 and n < 6:
        raise ValueError(f"ik: this arm has {n} joints, fewer than an orientation needs; give X Y Z only "
                         "(position-only IK of the tool point)")
    if len(args.values) == 3:
        a = kinematics.chain(desc.model, tool=False) if kinematics.table1_lengths(desc.model) else tool
        result = a.inverse_position(xyz)
    else:
        from pneumarm import pose_from_rpy
        result = tool.inverse(pose_from_rpy(xyz, *[math.radians(v) for v in args.values[3:]]))
    if not result["reachable"] and "residual" in result:   # numerical IK: its best miss, not a distance
        raise ValueError(f"ik target {xyz} m: no solution within the joint limits; the closest of "
                         f"{result['restarts'] + 1} starts misses by {result['residual']:.3g} (m and rad)")
    if not result["reachable"]:
        raise ValueError(f"ik target {xyz} m is out of reach: {result['distance'] * 1000:.1f} mm from the workspace")
    for s in result["solutions"]:
        flags = ("" if s["within_limits"] else "  [outside joint limits]") + ("  [wrist singular]" if s["wrist_singular"] else "")
        print("  ".join(f"{math.degrees(v):8.3f}" for v in s["angles"]) + flags)
    return 0


def _identify(args: argparse.Namespace, desc: description.Description) -> None:
    """``pneumarm identify PART``: fits, writes the table with its uncertainties, says where."""
    if args.part == "muscle":
        from pneumarm.identify import muscle
        r = muscle.run(args.csv, args.out, args.name, args.nominal_length, args.max_pressure)
        print(f"muscle {args.name}: rms residual {r['rms_residual_n']:.3g} N over {r['points']} points")
    elif args.part == "valve":
        from pneumarm.identify import valve
        r = valve.run(args.csv, args.out, args.name, args.max_delay, joint=args.joint, side=args.side)
        print(f"valve {args.name}: time constant {r['time_constant_s'] * 1e3:.2f} ms, "
              f"transport delay {r['transport_delay_s'] * 1e3:.1f} ms")
    elif args.part == "joint":
        from pneumarm.identify import joint
        desc.model.joint(args.joint)
        r = joint.run(args.csv, desc, args.joint, args.out)
        print(f"joint {args.joint}: " + ", ".join(f"{k} {v['value']:.4g} {v['unit']}" for k, v in r["identified"].items()))
        if "hysteresis" in r:
            h = r["hysteresis"]
            print(f"hysteresis half-width {h['value_n']:.4g} N" if h["identified"] else f"hysteresis: {h['reason']}")
    elif args.part == "excite":
        from pneumarm.identify import loop
        if args.joint is not None:
            desc.model.joint(args.joint)
            if not 1.0 <= args.duration <= 3600.0:
                raise ValueError(f"--duration {args.duration:g}: must be in [1, 3600] s")
            if args.io is not None:
                print(f"log: {loop.excite_runtime(desc, args.joint, args.out, args.io, args.duration, args.seed)}")
                return
            paths = loop.excite_joint(desc, args.joint, args.out, args.duration, args.seed)
            print("logs: " + ", ".join(str(p) for p in paths.values()))
        else:
            if args.io is not None:
                raise ValueError(f"--io {args.io}: only for --joint (a muscle's sweep is a bench's, not the runtime's)")
            print(f"log: {loop.excite_muscle(desc, args.muscle, args.out, args.seed)}")
        return
    elif args.part == "compare":
        _identify_compare(args)
        return
    else:
        from pneumarm.identify import loop
        loop.identify_all(args.config, args.muscle, args.valve, args.joint, args.out)
        print(f"model layer: {args.out / 'model.toml'} (use after the arm: --config ARM --config model.toml)")
        return
    print(f"table and report in {args.out}")


def _identify_compare(args: argparse.Namespace) -> None:
    """``identify compare``: the two labs on the hidden plants; prints each controller's verdict."""
    from pneumarm.experiments import evaluate
    from pneumarm.identify import compare
    seeds, controllers, cases, trials = args.seeds, args.controller or ["npsmc", "pid"], args.cases, args.trials
    if args.smoke:
        seeds, controllers, cases, trials = seeds[:1], ["npsmc"], ["default/nominal"], 2
    evaluate.select(cases)
    if len(set(seeds)) != len(seeds):
        raise ValueError(f"--seeds {' '.join(map(str, seeds))}: a hidden plant is named twice")
    if args.work is not None and args.work.exists() and not args.work.is_dir():
        raise ValueError(f"--work {str(args.work)!r} is a file, not a folder")
    gains = (args.gains if args.gains in ("own", "shipped", "third")
             else _shared_gains_file(Path(args.gains), controllers))
    out = args.out / "compare.json"
    try:
        if not 0.1 <= args.b0_margin <= 10.0:
            raise ValueError(f"--b0-margin {args.b0_margin:g}: must be in [0.1, 10]")
        summary = compare.compare(seeds, controllers, cases, trials, out, jobs=args.jobs, work=args.work,
                                  progress=not args.quiet, ablate=args.ablate, gains=gains, b0_margin=args.b0_margin)
    except RuntimeError as exc:
        raise RuntimeFailure(str(exc)) from None
    for kind in controllers:
        a, b = (summary["pooled"][kind][lab] for lab in compare.LABS)
        am, bm = a["inf_aware_end_effector_mm"], b["inf_aware_end_effector_mm"]
        print(f"{kind}: stable {a['stable']}/{a['cases']} (datasheet) vs {b['stable']}/{b['cases']} (identified); "
              f"end-effector median / p95 (stopped = inf) {am['median']:.2f} / {am['p95']:.2f} vs "
              f"{bm['median']:.2f} / {bm['p95']:.2f} mm; no worse: {summary['identified_no_worse'][kind]['all']}")
    for name, row in summary.get("ablation", {}).get("pooled", {}).items():
        print(f"  ablation {name}: " + ", ".join(f"{k} stable {row[k]['stable']}/{row[k]['cases']}" for k in controllers))
    print(f"results in {args.out}: compare.json, compare.png" + (", compare_ablation.png" if args.ablate else ""))


def _shared_gains_file(path: Path, controllers: list[str]) -> Path:
    """``identify compare --gains FILE``: a TOML file whose only table is ``[controllers]``
    with gains for every compared controller (a layer that moved the model would make the
    two labs' models differ by more than the identification)."""
    import tomllib
    if not path.is_file():
        raise ValueError(f"--gains {str(path)!r}: not own, shipped, third or a file")
    try:
        data = tomllib.loads(path.read_text())
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ValueError(f"--gains {str(path)!r}: not TOML ({exc})") from None
    if set(data) != {"controllers"}:
        raise ValueError(f"--gains {str(path)!r}: tables {', '.join(sorted(data)) or 'none'}; only [controllers] "
                         "(gains) may be shared")
    missing = [k for k in controllers if "gains" not in data["controllers"].get(k, {})]
    if missing:
        raise ValueError(f"--gains {str(path)!r}: no [controllers.{missing[0]}.gains] for the compared controller "
                         f"{missing[0]}")
    description.load(path)
    return path.resolve()


def _out(path: Path) -> Path:
    """``--out``: a folder that is, or can be made, writable."""
    if not str(path) or str(path) == ".":
        raise ValueError("--out must name a folder (not empty, not the current folder)")
    try:
        str(path).encode("utf-8")
        if path.exists() and not path.is_dir():
            raise ValueError(f"--out {str(path)!r} is a file, not a folder")
        path.mkdir(parents=True, exist_ok=True)
    except UnicodeEncodeError:
        raise ValueError(f"--out {str(path)!r}: the name is not valid UTF-8") from None
    except OSError as exc:
        raise ValueError(f"--out {str(path)!r} cannot be created: {exc.strerror}") from None
    if not os.access(path, os.W_OK | os.X_OK):
        raise ValueError(f"--out {str(path)!r} is not writable")
    return path


def _tune(args: argparse.Namespace, desc: description.Description) -> None:
    """``tune``: per controller, the studies, ``--workers`` processes on them, the choice."""
    from pneumarm import tuning
    tuned = {}
    for kind in args.controller or list(models.CONTROLLERS):
        out = args.out / kind
        url = args.storage or str(out / "study.log")
        out.mkdir(parents=True, exist_ok=True)
        workers = [[sys.executable, "-m", "pneumarm.cli", "tune-worker", "--controller", kind, "--storage", url,
                    "--seed", str((args.seed + 1000 * k) % 2**32), "--quiet",
                    *[a for c in args.config for a in ("--config", str(c))],
                    *[a for o in args.overrides for a in ("--set", o)]] for k in range(1, args.workers)]
        r = tuning.tune(desc, kind, args.trials, out, seed=args.seed, progress=not args.quiet, robust=args.robust,
                        storage_url=url, workers=workers,
                        provenance={"command": ["pneumarm", *args.argv], "run": results.run_id()})
        tuned[kind] = {n: j["gains"] for n, j in r["joints"].items()}
        print(f"{kind}: chose {r['chosen']}; per joint training / validation (deg): "
              + ", ".join(f"{n} {j['training_deg']:.3f} / {j['validation_deg']:.3f}" for n, j in r["joints"].items()))
    write_text(args.out / "gains.toml", tuning.gains_toml(tuned))
    print(f"gains in {args.out / 'gains.toml'} (use with --config)")


def _terminate(signum, frame):
    """SIGTERM ends a run as Ctrl-C does: workers stopped, finished results kept."""
    raise KeyboardInterrupt("terminated")


def main(argv: list[str] | None = None) -> int:
    """Runs the ``pneumarm`` command line on ``argv`` (default: ``sys.argv``); returns the exit code."""
    sweep.single_process_bars()
    args = _parser().parse_args(argv)
    args.argv = sys.argv[1:] if argv is None else list(argv)
    if threading.current_thread() is threading.main_thread():
        signal.signal(signal.SIGTERM, _terminate)
    try:
        if getattr(args, "path", None):
            args.overrides.append(f"experiments.tracking.path={args.path}")
        if args.command == "log" and args.part != "live" and args.out is None:
            args.out = args.run / args.part
        desc = description.load(args.config, args.overrides)
        if args.command == "describe":
            import json
            print(json.dumps(desc.as_dict(), indent=2))
            return 0
        if getattr(args, "out", None) is not None:
            args.out = _out(args.out)
            results.start_run(args.out, ["pneumarm", *args.argv])
        # reproduce draws its figures beside the simulations; track's few figures gain less than
        # the second interpreter costs (BENCHMARKS.md, commands), so it draws them in place.
        with figures.background() if args.command == "reproduce" else contextlib.nullcontext():
            _run(args, desc)
        results.finish_run("complete")
    except KeyboardInterrupt as exc:
        results.finish_run("interrupted")
        why = f": {exc}" if str(exc) else ""
        print(f"pneumarm: interrupted{why}", file=sys.stderr)
        return 130
    except ValueError as exc:
        results.finish_run("failed")
        print("pneumarm: error: " + " ".join(str(exc).split()), file=sys.stderr)
        return 2
    except RuntimeFailure as exc:
        results.finish_run("failed")
        print(f"pneumarm: {exc}", file=sys.stderr)
        return 1
    except BrokenPipeError:  # the reader (e.g. `| head`) stopped early: not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    return 0


def _run(args: argparse.Namespace, desc: description.Description) -> None:
    """The command of ``args`` on the checked description."""
    if args.command in ("kinematics", "fk", "ik"):
        return _kinematics(args, desc)
    from pneumarm.experiments import setpoint
    if args.command == "setpoint":
        summary = setpoint.run(desc, args.controller or ["npsmc", "pid"], args.out, progress=not args.quiet)
        _print_setpoint(summary)
        print(f"results in {args.out}")
    elif args.command == "reproduce":
        from pneumarm import kinematics, report, trajectory
        from pneumarm.experiments import robustness, tracking, workspace
        ws = workspace.run(desc, args.out / "workspace")
        summary = setpoint.run(desc, list(models.CONTROLLERS), args.out / "setpoint", progress=not args.quiet)
        _print_setpoint(summary)
        large = setpoint.run(description.apply_overrides(
            desc, [f"experiments.setpoint.high={setpoint.large_high(desc)!r}"]),
            list(models.CONTROLLERS), args.out / "setpoint_large", progress=not args.quiet)
        _print_setpoint(large)
        path = trajectory.from_description(desc, kinematics.tracked(desc))   # tracking's, robustness's, safety's
        tr = tracking.run(desc, list(models.CONTROLLERS), args.out / "tracking", plant=args.plant,
                          progress=not args.quiet, render=True, ref=path)
        print(tracking.table_markdown(tr["controllers"], tr["paper_table2"] is not None))
        rs = desc.experiments.robustness
        rb = robustness.run(desc, list(models.CONTROLLERS), rs.samples, rs.spread,
                            args.out / "robustness", plant=args.plant, seed=rs.seed,
                            progress=not args.quiet, ref=path)
        print(robustness.table_markdown(rb))
        from pneumarm.experiments import safety
        sf = safety.run(desc, list(safety.SCENARIOS), list(models.CONTROLLERS), args.out / "safety",
                        progress=not args.quiet, tracking=path.reference) if desc.experiments.safety.joint is not None else None
        if sf is not None:
            print(safety.table_markdown(sf))
        card = None
        if args.evaluate:
            from pneumarm.experiments import evaluate
            card = evaluate.run(desc, list(models.CONTROLLERS), args.out / "evaluate", progress=not args.quiet)
            print(evaluate.markdown(card))
        figures.wait()   # the report lists the figures
        print(f"report: {report.write(args.out, desc, ws, summary, tr, rb, scorecard=card, setpoint_large=large, safety=sf)}")
    elif args.command == "track":
        from pneumarm.experiments import tracking
        kinds = args.controller or list(models.CONTROLLERS)
        tr = tracking.run(desc, kinds, args.out, plant=args.plant, progress=not args.quiet, render=args.render)
        print(tracking.table_markdown(tr["controllers"], tr["paper_table2"] is not None))
        print(f"results in {args.out}")
    elif args.command == "tune":
        _tune(args, desc)
    elif args.command == "tune-worker":
        from pneumarm import tuning
        storage = tuning.open_storage(args.storage, None)
        done = tuning.work(desc, args.controller, storage, args.seed, progress=not args.quiet)
        print(f"{args.controller}: {done} trials finished by this worker")
    elif args.command == "robustness":
        from pneumarm.experiments import robustness
        summary = robustness.run(desc, args.controller or list(models.CONTROLLERS), args.samples,
                                 args.spread, args.out, plant=args.plant, seed=args.seed,
                                 workers=args.workers, progress=not args.quiet, scheduler=args.scheduler)
        print(robustness.table_markdown(summary))
        print(f"results in {args.out}")
    elif args.command == "evaluate":
        from pneumarm import report
        from pneumarm.experiments import evaluate
        summary = evaluate.run(desc, args.controller or list(models.CONTROLLERS), args.out, cases=args.cases,
                               quick=args.quick, workers=args.workers, progress=not args.quiet,
                               scheduler=args.scheduler)
        print(evaluate.markdown(summary))
        print(f"results in {args.out}; report: {report.write_scorecard(args.out, desc, summary)}")
    elif args.command == "safety":
        from pneumarm.experiments import safety
        scenarios = list(safety.SCENARIOS) if args.scenario == "all" else [args.scenario]
        summary = safety.run(desc, scenarios, args.controller or list(models.CONTROLLERS), args.out,
                             progress=not args.quiet)
        print(safety.table_markdown(summary))
        print(f"results in {args.out}")
    elif args.command == "workspace":
        from pneumarm.experiments import workspace
        ws = workspace.run(desc, args.out)
        print(f"reachable volume {ws['volume_m3']:.4f} m^3 from {ws['samples']} samples; results in {args.out}")
    elif args.command == "identify":
        _identify(args, desc)
    elif args.command in ("run", "hil-server", "log"):
        _runtime(args, desc)
    elif args.command == "export":
        from pneumarm import export
        arm = desc.model if args.arm == "model" else desc.plant
        print(export.urdf(desc, arm) if args.format == "urdf" else export.mjcf(desc, arm))


def _runtime(args: argparse.Namespace, desc: description.Description) -> None:
    """``run``, ``hil-server`` and ``log``: the Rust runtime and its logs (docs/runtime.md)."""
    from pneumarm import runtime
    if args.command == "log" and args.part == "live":
        from pneumarm import live
        live.run(args.run if args.run.suffix == ".mcap" else args.run / "log.mcap", args.host, args.port,
                 args.exit_at_end)
        return
    if args.command == "log":
        runtime.log_command(args.part, args.run, args.out, desc, getattr(args, "format", "parquet"),
                            getattr(args, "joint", None))
        return
    ref = runtime.reference(desc)
    controller = getattr(args, "controller", "npsmc")
    spec = runtime.write_spec(args.out / "spec.json",
                              runtime.spec(desc, controller, ref.reference, path_start=ref.path_start,
                                           coupled=getattr(args, "coupled", False)))
    if args.command == "run":
        io = args.io
        if not (io == "sim" or io.startswith(("udp://", "serial://"))):
            raise ValueError(f"--io {io}: unknown I/O; expected sim, udp://HOST:PORT or serial:///dev/ttyX[?baud=N]")
        code = runtime.call(["run", "--spec", str(spec), "--io", io, "--out", str(args.out),
                             "--priority", str(args.priority)] + (["--lockstep"] if args.lockstep else []))
        for name in ("log.mcap", "timing.json"):
            if (args.out / name).is_file():
                results.record(args.out / name)
    elif args.plant == "mujoco":
        if args.serial:
            raise ValueError(f"--serial {args.serial}: --plant mujoco serves UDP only (--bind)")
        runtime.serve_mujoco(desc, spec, args.bind, args.out / "hil_stats.json", duration=args.duration,
                             exit_on_stop=args.exit_on_stop, seed=desc.experiments.tracking.seed, drop=args.drop,
                             delay=args.delay, duplicate=args.duplicate, corrupt=args.corrupt,
                             delay_periods=args.delay_periods, cut_after=args.cut_after, lockstep=args.lockstep)
        code = 0
    else:
        stats = args.out / "hil_stats.json"
        link = ["--serial", args.serial, "--baud", str(args.baud)] if args.serial else ["--bind", args.bind]
        cmd = ["hil-server", "--spec", str(spec), *link, "--stats", str(stats),
               "--drop", str(args.drop), "--delay", str(args.delay), "--duplicate", str(args.duplicate),
               "--corrupt", str(args.corrupt), "--delay-periods", str(args.delay_periods),
               "--cut-after", str(args.cut_after), "--duration", str(args.duration),
               "--seed", str(desc.experiments.tracking.seed)]
        code = runtime.call(cmd + (["--exit-on-stop"] if args.exit_on_stop else [])
                            + (["--lockstep"] if args.lockstep else []))
        if stats.is_file():
            results.record(stats)
    if code != 0:
        raise RuntimeFailure(f"pneumarm-rt exited with code {code}")


if __name__ == "__main__":
    sys.exit(main())
