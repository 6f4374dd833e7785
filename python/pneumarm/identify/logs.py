"""A joint's or a valve's log for the fits, from a CSV file or straight from the runtime's
MCAP log (``pneumarm run`` writes ``log.mcap``: one ``/pneumarm/cycle`` message per cycle,
crates/pneumarm-rt/src/log.rs), read with the ``mcap`` package through
:func:`pneumarm.runtime.read_log`.

From an MCAP log a sample is a cycle: its time is the cycle's nominal time ``k T`` (the
runtime wakes on absolute deadlines; the wake-up jitter is the runtime's, not the
joint's), the angle the encoder reading, the pressures the sensors' readings that cycle,
a motor's voltage the one applied (``voltage_left``, after the supervisor's saturation and
slew limit) and a valve's command the pressure the supervisor sent. These are the columns
``pneumarm log export RUN --joint NAME`` writes, so both routes give the same fit.

A motor's armature current (``current_a``, where the runtime's arm has a ``[current_sensor]``)
is the sensor's reading of the mean current over the period just ended, so cycle k logs
period k-1's: row k of ``current_a`` is cycle k+1's reading, beside period k's voltage as in
the simulated CSV logs, and the log's last cycle (whose period no reading follows) is left out.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from pneumarm.description import Description
from pneumarm.identify import joint as ij
from pneumarm.identify import motor as im


def is_mcap(path: str | Path) -> bool:
    """Whether ``path`` names a runtime log: a ``.mcap`` file, or a run folder holding ``log.mcap``."""
    path = Path(path)
    return path.suffix == ".mcap" or (path.is_dir() and (path / "log.mcap").is_file())


def mcap_columns(path: str | Path, joint_name: str) -> tuple[str, dict[str, np.ndarray]]:
    """``joint_name``'s columns in the runtime log ``path`` (a ``.mcap`` file or a run folder),
    named as the CSV logs' (``time_s``, ``angle_rad``, ``pressure_left_pa``, ``pressure_right_pa``,
    ``voltage_v``, ``command_left_pa``, ``command_right_pa``; ``current_a`` where the log has the
    joint's current, aligned as the module doc says), and where they came from (for
    messages). Refuses a file that holds no cycle, a joint the log does not have and a log
    with stale cycles (a lossy link repeats old readings)."""
    from pneumarm import runtime
    path = Path(path)
    if path.is_dir():
        path = path / "log.mcap"
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    log = runtime.read_log(path)
    if log["cycles"] == 0:
        raise ValueError(f"{path}: no /pneumarm/cycle message: not a log written by pneumarm run")
    names = log["metadata"].get("names", "").split(",")
    if joint_name not in names:
        raise ValueError(f"{path}: joint {joint_name!r} is not in the log (it has: {', '.join(names)})")
    i = names.index(joint_name)
    stale = np.flatnonzero(~log["fresh"])
    if stale.size:
        raise ValueError(f"{path}: {stale.size} cycle(s) without a fresh measurement (the first is cycle "
                         f"{int(log['k'][stale[0]])}): identify from a run whose link lost nothing")
    try:
        period = float(log["metadata"]["period"])
    except (KeyError, ValueError):
        raise ValueError(f"{path}: its metadata has no control period: not a log written by pneumarm run") from None
    where = f"{path} (joint {joint_name})"
    cols = {"time_s": log["k"] * period, "angle_rad": log["measured"][:, i],
            "pressure_left_pa": log["pressure_left"][:, i], "pressure_right_pa": log["pressure_right"][:, i],
            "voltage_v": log["voltage_left"][:, i], "command_left_pa": log["pressure_command_left"][:, i],
            "command_right_pa": log["pressure_command_right"][:, i]}
    current = log["current"][:, i]
    if np.isnan(current).all():
        return where, cols
    return where, {**{k: v[:-1] for k, v in cols.items()}, im.CURRENT: current[1:]}


def _finite(where: str, cols: dict[str, np.ndarray], names: tuple[str, ...]) -> None:
    for name in names:
        bad = np.flatnonzero(~np.isfinite(cols[name]))
        if bad.size:
            raise ValueError(f"{where}: {name} is not a finite number at sample {bad[0] + 1} "
                             f"({bad.size} sample(s)): a joint without that sensor cannot be identified")


def read_joint(path: str | Path, desc: Description, joint_name: str) -> ij.JointLog | im.MotorLog:
    """The log of ``joint_name`` (a pair or a motor, as the description's model says) from
    the CSV file or runtime MCAP log ``path``, checked (the angle must span five counts of
    the model's encoder; a motor's CSV must have the current when the model's motors have a
    ``[current_sensor]``)."""
    motor = desc.model.joint(joint_name).is_motor
    min_range = 5 * 2 * math.pi / desc.model.encoder.counts_per_revolution
    if not is_mcap(path):
        return (im.read_motor_csv(path, min_range, current=desc.model.current_sensor is not None) if motor
                else ij.read_joint_csv(path, min_range))
    where, cols = mcap_columns(path, joint_name)
    if motor:
        if desc.model.current_sensor is not None and im.CURRENT not in cols:
            raise ValueError(f"{where}: no armature current in the log while the description's motors have a "
                             f"[current_sensor]: run it with the sensor (or drop [current_sensor] to fit from the "
                             f"voltage alone)")
        _finite(where, cols, ("angle_rad", "voltage_v", *((im.CURRENT,) if im.CURRENT in cols else ())))
        return im.motor_log(where, cols, min_range)
    _finite(where, cols, ("angle_rad", "pressure_left_pa", "pressure_right_pa"))
    im.check_log(where, cols["time_s"], cols["angle_rad"], min_range)
    for side in ("pressure_left_pa", "pressure_right_pa"):
        if np.abs(cols[side]).max() < 1e3:
            raise ValueError(f"{where}: {side} never exceeds {np.abs(cols[side]).max():.4g} Pa: no pressure "
                             f"was measured")
    n = len(cols["time_s"])
    return ij.JointLog(where, cols["time_s"], cols["angle_rad"], cols["pressure_left_pa"],
                       cols["pressure_right_pa"], np.zeros(n))


def valve_columns(path: str | Path, joint_name: str, side: str) -> tuple[str, dict[str, np.ndarray]]:
    """The ``side`` (``left``/``right``) valve of pair ``joint_name`` in the runtime log
    ``path``: ``time_s``, ``command_pa`` (the pressure the supervisor sent) and
    ``pressure_pa`` (measured), as the valve CSV's columns."""
    if side not in ("left", "right"):
        raise ValueError(f"--side {side!r}: must be left or right")
    where, cols = mcap_columns(path, joint_name)
    out = {"time_s": cols["time_s"], "command_pa": cols[f"command_{side}_pa"], "pressure_pa": cols[f"pressure_{side}_pa"]}
    _finite(f"{where}, {side} valve", out, ("command_pa", "pressure_pa"))
    return f"{where}, {side} valve", out
