"""The real-time runtime (pneumarm-rt) end to end: against the Python simulation of the same
arm (the PyO3 loop, a peer implementation), as two processes over loopback UDP, killed with
SIGKILL (the MCAP log stays readable by the ``mcap`` package), stopped with SIGTERM (safe
stop), and fed bad input (one line, exit code 2). Runs are short paths in real time."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from pneumarm import cli, description, plants, runtime
from pneumarm.experiments import tracking

ROOT = Path(__file__).parent.parent
#: A 2.7 s run: 0.5 s approach, 0.2 s settle, one 2 s lap of the default circle.
SHORT = ["experiments.tracking.laps=1", "experiments.tracking.lap_time=2.0",
         "experiments.tracking.approach_time=0.5", "experiments.tracking.settle_time=0.2"]
SETS = [a for s in SHORT for a in ("--set", s)]


@pytest.fixture(scope="module")
def short():
    desc = description.load(None, SHORT)
    return desc, runtime.reference(desc)


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _max_errors_deg(run: dict, start: int) -> np.ndarray:
    return np.degrees(np.abs(run["measured"][start:] - run["reference"][start:])).max(axis=0)


def test_rust_fixture_is_what_the_spec_writer_writes():
    """The Rust tests' arm (crates/pneumarm-rt/tests/data) is the default description's now."""
    desc = description.load(None, None)
    ref = runtime.reference(desc).reference
    fixture = json.loads((ROOT / "crates/pneumarm-rt/tests/data/arm6_npsmc.json").read_text())
    assert json.loads(json.dumps(runtime.spec(desc, "npsmc", ref[:1]))) == fixture


def test_in_process_runtime_tracks_as_the_python_simulation(short, tmp_path, capsys):
    """`pneumarm run --io sim` against `plants.simulate` on the decoupled plant (same plant,
    controllers and seed; the runtime reads whole encoder counts, the simulation the noisy
    angle, so the runs are close, not equal): every joint's worst error within 0.3° + 25 %,
    and Table 2 from the log (`pneumarm log plot`) within 25 % of the simulation's."""
    desc, ref = short
    assert cli.main(["run", "--io", "sim", "--out", str(tmp_path), *SETS]) == 0
    log = runtime.read_log(tmp_path / "log.mcap")
    assert log["cycles"] == len(ref.reference)
    sim = plants.simulate(desc, "decoupled", "npsmc", ref.reference, seed=desc.experiments.tracking.seed,
                          progress=False)
    ours, theirs = _max_errors_deg(log, ref.path_start), _max_errors_deg(sim, ref.path_start)
    assert np.all(np.abs(ours - theirs) <= 0.3 + 0.25 * theirs), (ours, theirs)
    assert cli.main(["log", "plot", str(tmp_path), *SETS]) == 0
    table = json.loads((tmp_path / "plot" / "table2.json").read_text())["controllers"]["npsmc"]
    expected = tracking.metrics(desc, ref, {**sim, "angle": sim["measured"]})
    assert table["safety"] is None and table["stable"]
    for point in ("end_effector", "tool"):
        assert table[point]["max_error_mm"] == pytest.approx(expected[point]["max_error_mm"], rel=0.25)
    assert (tmp_path / "plot" / "track_shoulder.png").is_file()
    timing = json.loads((tmp_path / "timing.json").read_text())
    assert timing["outcome"] == "completed" and timing["timing"]["cycles"] == len(ref.reference)
    # The log feeds identification: the elbow's CSV reads back as `pneumarm identify joint` reads it.
    assert cli.main(["log", "export", str(tmp_path), "--joint", "elbow", *SETS]) == 0
    from pneumarm.identify.joint import read_joint_csv
    got = read_joint_csv(tmp_path / "export" / "joint_elbow.csv")
    assert np.array_equal(got.angle, log["measured"][:, 2])
    manifest = json.loads((tmp_path / "manifest.json").read_text())
    assert {"spec.json", "log.mcap", "timing.json"} <= set(manifest["files"])


def test_two_processes_over_loopback_udp(short, tmp_path):
    """`pneumarm hil-server` and `pneumarm run --io udp://...` as two processes: the run
    completes, the server saw the runtime's stop, and every joint's worst error is within
    2.5° of the in-process simulation's (the link's period of delay and this shared
    machine's late wake-ups; tests/hil.rs states the measured spread)."""
    desc, ref = short
    port = _free_port()
    server = subprocess.Popen([sys.executable, "-m", "pneumarm.cli", "hil-server", "--bind", f"127.0.0.1:{port}",
                               "--exit-on-stop", "--duration", "30", "--out", str(tmp_path / "hil"), *SETS],
                              stdout=subprocess.PIPE, text=True)
    try:
        assert "listening on" in server.stdout.readline()
        assert cli.main(["run", "--io", f"udp://127.0.0.1:{port}", "--out", str(tmp_path / "run"), *SETS]) == 0
        assert server.wait(timeout=30) == 0
    finally:
        server.kill()
    log = runtime.read_log(tmp_path / "run" / "log.mcap")
    sim = plants.simulate(desc, "decoupled", "npsmc", ref.reference, seed=desc.experiments.tracking.seed,
                          progress=False)
    ours, theirs = _max_errors_deg(log, ref.path_start), _max_errors_deg(sim, ref.path_start)
    assert np.all(ours <= theirs + 2.5), (ours, theirs)
    stats = json.loads((tmp_path / "hil" / "hil_stats.json").read_text())
    assert stats["stops"] == 1 and stats["link"]["accepted"] > 0.8 * len(ref.reference)
    timing = json.loads((tmp_path / "run" / "timing.json").read_text())
    assert timing["link"]["round_trips"] > 0 and timing["timing"]["round_trip_ns"]["median"] > 0


def test_two_processes_over_a_pseudo_terminal(short, tmp_path):
    """`pneumarm hil-server --serial pty` (a board emulator on a pseudo-terminal pair's
    master side) and `pneumarm run --io serial://PTY` as two processes, in lockstep: COBS
    frames over a real tty. The server saw the runtime's stop and nothing arrived corrupt; a
    completed run tracks within 5° of the in-process simulation's worst error per joint (the
    measured spread: tests/serial.rs). In lockstep because the pty's kernel worker delays
    bytes by up to tens of ms on a loaded machine, which free-running moved the arm under a
    held command or made the supervisor refuse a jump (tests/serial.rs says why); should a
    stall still pass the watchdog, the run must end in a safe stop with every joint stopped."""
    desc, ref = short
    hold = ["--set", "runtime.hold_cycles=100"]
    server = subprocess.Popen([sys.executable, "-m", "pneumarm.cli", "hil-server", "--serial", "pty", "--lockstep",
                               "--exit-on-stop", "--duration", "60", "--out", str(tmp_path / "hil"), *SETS, *hold],
                              stdout=subprocess.PIPE, text=True)
    try:
        line = server.stdout.readline()
        assert line.startswith("listening on serial:///dev/"), line
        tty = line.split("serial://", 1)[1].strip()
        assert cli.main(["run", "--lockstep", "--io", f"serial://{tty}", "--out", str(tmp_path / "run"),
                         *SETS, *hold]) == 0
        assert server.wait(timeout=30) == 0
    finally:
        server.kill()
    timing = json.loads((tmp_path / "run" / "timing.json").read_text())
    log = runtime.read_log(tmp_path / "run" / "log.mcap")
    if timing["outcome"] == "completed":
        sim = plants.simulate(desc, "decoupled", "npsmc", ref.reference, seed=desc.experiments.tracking.seed,
                              progress=False)
        ours, theirs = _max_errors_deg(log, ref.path_start), _max_errors_deg(sim, ref.path_start)
        assert np.all(ours <= theirs + 5.0), (ours, theirs)
    else:   # a safe stop (see the docstring): said in the log, every joint stopped
        assert set(timing["outcome"]) == {"safe_stop"}, timing["outcome"]
        assert all(m == "safe_stop" for m in log["supervisor"][-1]), log["supervisor"][-1]
    stats = json.loads((tmp_path / "hil" / "hil_stats.json").read_text())
    assert stats["stops"] == 1 and stats["link"]["corrupt"] == 0
    assert timing["link"]["corrupt"] == 0 and timing["link"]["round_trips"] > 500
    assert timing["io"].startswith("serial:///dev/")


def _spec(tmp_path: Path, desc, ref) -> Path:
    return runtime.write_spec(tmp_path / "spec.json", runtime.spec(desc, "npsmc", ref.reference,
                                                                   path_start=ref.path_start))


def test_sigkill_leaves_a_readable_log_missing_at_most_100_ms(tmp_path):
    """kill -9 of the runtime mid-run: the log reads with the ``mcap`` package's stream
    reader up to the cut, its last cycle no more than 100 ms (+ 50 ms for this shared
    machine's scheduling of the logger thread) before the kill, and `pneumarm log plot`
    draws it."""
    desc = description.load(None, None)
    ref = runtime.reference(desc)
    spec = _spec(tmp_path, desc, ref)
    proc = subprocess.Popen([str(runtime.binary()), "run", "--spec", str(spec), "--out", str(tmp_path)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(2.0)
    killed = time.monotonic_ns()
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    log = runtime.read_log(tmp_path / "log.mcap")
    assert log["cycles"] > 500
    assert np.all(np.diff(log["time"]) > 0)
    lost = (killed - log["log_time_ns"][-1]) * 1e-9
    assert 0 <= lost <= 0.15, f"{lost * 1e3:.0f} ms lost"
    assert log["events"][0]["text"].startswith("running")
    assert cli.main(["log", "plot", str(tmp_path)]) == 0
    assert (tmp_path / "plot" / "track_elbow.png").is_file()


def test_sigterm_brings_a_safe_stop_and_the_log_says_so(tmp_path):
    """SIGTERM mid-run: every joint's supervisor stops the joint (vent: each muscle pressure
    falls at most vent_rate T per period, never rises; the motor brakes to 0 V), the runtime
    exits 0 once nothing changes, and the log and timing.json say why. (vent_rate raised to
    10 bar/s to keep the test short.)"""
    desc = description.load(None, ["safety.vent_rate=1.0e6"])
    ref = runtime.reference(desc)
    spec = _spec(tmp_path, desc, ref)
    proc = subprocess.Popen([str(runtime.binary()), "run", "--spec", str(spec), "--out", str(tmp_path)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    time.sleep(1.5)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=20) == 0
    timing = json.loads((tmp_path / "timing.json").read_text())
    assert timing["outcome"] == {"safe_stop": "stop requested (SIGINT/SIGTERM)"}
    log = runtime.read_log(tmp_path / "log.mcap")
    texts = [e["text"] for e in log["events"]]
    assert "safe stop: stop requested (SIGINT/SIGTERM)" in texts and texts[-1].startswith("safe stop reached")
    stop = timing["safe_stop_cycle"]
    assert np.all(log["supervisor"][-1] == "safe_stop") and np.all(log["supervisor"][stop - 1] == "running")
    step = desc.safety.vent_rate * desc.control.period * (1 + 1e-9)
    for side in ("left", "right"):
        p = log[f"pressure_command_{side}"][stop - 1:, 1:]
        fall = -np.diff(p, axis=0)
        assert np.all(fall >= 0) and np.all(fall <= step)
    motor = log["pressure_command_left"][stop - 1:, 0]
    assert motor[-1] == 0.0
    assert np.all(np.abs(np.diff(motor)) <= desc.safety.voltage_slew_rate * desc.control.period * (1 + 1e-9))


@pytest.mark.parametrize("args, where", [
    (["run", "--io", "ftp://x"], "--io ftp://x: unknown I/O"),
    (["run", "--io", "serial:///dev/nonexistent-tty"], "--io serial:///dev/nonexistent-tty: cannot open the device"),
    (["run", "--io", "serial:///dev/null"], "--io serial:///dev/null: not a serial device"),
    (["run", "--io", "serial:///dev/null?baud=115200"], "baud 115200: a 6-joint arm's"),
    (["run", "--io", "udp://localhost"], "--io udp://localhost: expected udp://HOST:PORT"),
    (["run", "--lockstep"], "--lockstep: for an I/O server in lockstep"),
    (["hil-server", "--drop", "2"], "argument --drop: 2.0 is outside [0, 1]"),
    (["run", "--set", "runtime.hold_cycles=-1"], "[runtime] hold_cycles = -1"),
    (["run", "--set", "runtime.watchdog=0"], "[runtime] watchdog = 0"),
    (["run", "--set", "controllers.options.feedforward=true"], "[controllers.options] feedforward = true"),
    (["run", "--set", "pressure_sensor.present=true", "--set", "controllers.pressure_loop.enabled=true"],
     "[controllers.pressure_loop] enabled = true"),
])
def test_bad_cli_input_is_one_line_exit_2(tmp_path, args, where):
    p = subprocess.run([sys.executable, "-m", "pneumarm.cli", *args, "--out", str(tmp_path / "o"), *SETS],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and where in lines[0], p.stderr


@pytest.mark.parametrize("args, where", [
    (["run"], "--spec FILE is required"),
    (["run", "--spec", "/nonexistent.json"], "--spec /nonexistent.json"),
    (["run", "--spec", "SPEC", "--io", "udp://h:0"], "port in [1, 65535]"),
    (["hil-server", "--spec", "SPEC", "--corrupt", "-1"], "--corrupt -1: expected a number in [0, 1]"),
    (["hil-server", "--spec", "SPEC", "--bind", "nowhere"], "--bind nowhere"),
    (["hil-server", "--spec", "SPEC", "--bind", "127.0.0.1:0", "--lockstep", "--cut-after", "1"],
     "--lockstep serves a lossless link"),
    (["run", "--spec", "SPEC", "--bogus", "1"], "unknown option --bogus"),
    (["run", "--spec", "SPEC", "--io", "serial:///dev/ttyX?baud=12345"], "baud 12345: expected one of 9600"),
    (["run", "--spec", "SPEC", "--io", "serial:///dev/ttyX?parity=even"], "unknown option \"parity=even\""),
    (["hil-server", "--spec", "SPEC", "--serial", "ttyX"], "--serial ttyX: expected a device path"),
    (["hil-server", "--spec", "SPEC", "--serial", "/dev/nonexistent-tty"], "cannot open the device"),
    (["fly"], "unknown command \"fly\""),
    (["run", "--spec", "BADSPEC"], "plant[1]: invalid pulley_radius = -1"),
])
def test_bad_binary_input_is_one_line_exit_2(short, tmp_path, args, where):
    desc, ref = short
    good = runtime.spec(desc, "npsmc", ref.reference[:5])
    spec = runtime.write_spec(tmp_path / "spec.json", good)
    bad = json.loads(json.dumps(good))
    bad["plant"][1]["left"]["pulley_radius"] = -1.0
    badspec = runtime.write_spec(tmp_path / "bad.json", bad)
    args = [str(spec) if a == "SPEC" else str(badspec) if a == "BADSPEC" else a for a in args]
    p = subprocess.run([str(runtime.binary()), *args], capture_output=True, text=True, timeout=30)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and where in lines[0], p.stderr
