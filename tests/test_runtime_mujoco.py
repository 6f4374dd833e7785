"""The real-time runtime against the MuJoCo HIL server (`pneumarm hil-server --plant mujoco`)
as two processes on loopback UDP, in lockstep, on the default path, against the in-process
MuJoCo simulation (`plants.simulate(..., "mujoco")`, the native loop: same plant, same
controllers designed for the coupled arm, same MuJoCo chain). Real time: about 25 s."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys

import numpy as np
import pytest

from pneumarm import cli, description, plants, runtime
from pneumarm.experiments import tracking

#: Noise-free encoders: a reading is then a function of the arm's state alone, so two runs
#: that drive the arm alike read alike, whatever order they would draw noise in (the server
#: reads its encoders while it waits for the first command; the in-process loop does not).
NOISELESS = ["--set", "encoder.noise_std=0"]


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_in_lockstep_the_mujoco_hil_run_is_the_in_process_simulation(tmp_path):
    """In lockstep (`hil-server --lockstep`, `run --lockstep`) the server steps MuJoCo one
    period per command and the runtime waits for the reading answering it, so the run over
    the link is the in-process one whatever either process's scheduling: every one of the
    20,000 cycles' encoder readings, references, commands and valve voltages equal the native loop's
    bit for bit, and hence Table 2 (end effector and tool, max and RMS error). A wrong
    count or voltage map, a joint order, a period stepped twice or a reply sent before its
    period changes every reading after it. Also: the server saw the runtime's stop and no
    watchdog trip, MuJoCo's state stayed finite. (Real time over a free-running link, where
    stalls move the arm under a held command: `benchmarks/hil_mujoco.py`.)"""
    desc = description.apply_overrides(description.load(None, None), ["encoder.noise_std=0"])
    ref = runtime.reference(desc)
    port = _free_port()
    server = subprocess.Popen([sys.executable, "-m", "pneumarm.cli", "hil-server", "--plant", "mujoco", "--lockstep",
                               "--bind", f"127.0.0.1:{port}", "--exit-on-stop", "--duration", "300",
                               "--out", str(tmp_path / "hil"), *NOISELESS], stdout=subprocess.PIPE, text=True)
    try:
        assert server.stdout.readline().startswith("listening on 127.0.0.1:")
        assert cli.main(["run", "--coupled", "--lockstep", "--io", f"udp://127.0.0.1:{port}",
                         "--out", str(tmp_path / "run"), *NOISELESS]) == 0
        assert server.wait(timeout=60) == 0
    finally:
        server.kill()
    timing = json.loads((tmp_path / "run" / "timing.json").read_text())
    assert timing["outcome"] == "completed", timing["outcome"]
    stats = json.loads((tmp_path / "hil" / "hil_stats.json").read_text())
    assert (stats["stops"], stats["watchdog_trips"], stats["non_finite"]) == (1, 0, 0), stats
    log = runtime.read_log(tmp_path / "run" / "log.mcap")
    assert log["fresh"].all()

    sim = plants.simulate(desc, "mujoco", "npsmc", ref.reference, seed=desc.experiments.tracking.seed,
                          progress=False)
    assert sim["stable"], sim["stopped"]
    assert log["measured"].shape == sim["measured"].shape == (len(ref.reference), len(desc.names))
    for column in ("reference", "measured", "command", "voltage_left", "voltage_right"):
        np.testing.assert_array_equal(log[column], sim[column], err_msg=column)
    run = runtime.as_run(log, "npsmc")
    ours = tracking.metrics(desc, ref, {**run, "stable": True, "stopped": None})
    theirs = tracking.metrics(desc, ref, {**sim, "angle": sim["measured"]})
    for p, _ in tracking.POINTS:
        assert ours[p]["max_error_mm"] == theirs[p]["max_error_mm"] and ours[p]["mse_mm2"] == theirs[p]["mse_mm2"], p


def test_lockstep_refuses_a_lossy_link_in_one_line_exit_2(tmp_path):
    p = subprocess.run([sys.executable, "-m", "pneumarm.cli", "hil-server", "--plant", "mujoco", "--lockstep",
                        "--drop", "0.1", "--bind", f"127.0.0.1:{_free_port()}", "--out", str(tmp_path / "o")],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "--lockstep serves a lossless link" in lines[0], p.stderr


@pytest.mark.parametrize("args, where", [
    (["--serial", "pty"], "--serial pty: --plant mujoco serves UDP only"),
    (["--bind", "nowhere"], "--bind nowhere: expected IP:PORT"),
])
def test_bad_mujoco_server_input_is_one_line_exit_2(tmp_path, args, where):
    p = subprocess.run([sys.executable, "-m", "pneumarm.cli", "hil-server", "--plant", "mujoco", *args,
                        "--out", str(tmp_path / "o")], capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and where in lines[0], p.stderr


def test_a_busy_port_is_one_line_exit_2(tmp_path):
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as busy:
        busy.bind(("127.0.0.1", 0))
        port = busy.getsockname()[1]
        p = subprocess.run([sys.executable, "-m", "pneumarm.cli", "hil-server", "--plant", "mujoco",
                            "--bind", f"127.0.0.1:{port}", "--out", str(tmp_path / "o")],
                           capture_output=True, text=True, timeout=120)
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and f"--bind 127.0.0.1:{port}" in lines[0], p.stderr


def test_sigterm_ends_the_mujoco_server_cleanly(tmp_path):
    """The server's own SIGTERM handler (installed for the run, Python's put back after)
    ends the loop: exit code 0 and the statistics written, no traceback."""
    server = subprocess.Popen([sys.executable, "-m", "pneumarm.cli", "hil-server", "--plant", "mujoco",
                               "--bind", f"127.0.0.1:{_free_port()}", "--out", str(tmp_path / "hil")],
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert server.stdout.readline().startswith("listening on 127.0.0.1:")
        server.send_signal(signal.SIGTERM)
        out, err = server.communicate(timeout=30)
    finally:
        server.kill()
    assert server.returncode == 0, err
    assert "Traceback" not in err and out.startswith("stopped after")
    stats = json.loads((tmp_path / "hil" / "hil_stats.json").read_text())
    assert stats["periods"] > 0 and stats["stops"] == 0 and stats["link"]["received"] == 0
