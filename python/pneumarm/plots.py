"""Figures in the paper's layout. Degrees, bar and volts appear only here."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

STYLE = {"npsmc": ("tab:red", "NPSMC + LESO"), "pid": ("tab:green", "PID"),
         "psmc": ("tab:purple", "PSMC"), "adrc": ("tab:orange", "Linear ADRC")}


def setpoint_figure(runs: dict[str, dict[str, np.ndarray]], path: Path, title: str) -> Path:
    """Fig. 11: (a) response, (b) error, (c) angular velocity, (d) valve voltages."""
    fig, ax = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    first = next(iter(runs.values()))
    ax[0].plot(first["time"], np.degrees(first["reference"]), color="tab:blue", lw=1.5, label="desired")
    for kind, r in runs.items():
        color, label = STYLE.get(kind, (None, kind))
        t = r["time"]
        ax[0].plot(t, np.degrees(r["angle"]), color=color, lw=1, label=label)
        ax[1].plot(t, np.degrees(r["reference"] - r["angle"]), color=color, lw=1, label=label)
        ax[2].plot(t, np.degrees(r["velocity"]), color=color, lw=1, label=label)
        ax[3].plot(t, r["voltage_left"], color=color, lw=1, label=f"{label}, left valve")
        ax[3].plot(t, r["voltage_right"], color=color, lw=1, ls="--", label=f"{label}, right valve")
    load = first["external_torque"] != 0
    for a in ax:
        a.fill_between(first["time"], 0, 1, where=load, color="0.9", transform=a.get_xaxis_transform(), label=None)
        a.grid(True, lw=0.3)
    ax[0].set_ylabel("angle (deg)")
    ax[1].set_ylabel("error (deg)")
    ax[2].set_ylabel("velocity (deg/s)")
    ax[3].set_ylabel("valve command (V)")
    ax[3].set_xlabel("time (s)  — shaded: external load applied")
    for a, letter in zip(ax, "abcd"):
        a.set_title(f"({letter})", loc="left", fontsize=9)
    ax[0].legend(fontsize=8, loc="upper right")
    ax[3].legend(fontsize=7, ncol=2, loc="upper right")
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
