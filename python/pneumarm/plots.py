"""Figures in the paper's layout. Degrees, bar and volts appear only here."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

#: A 2-D axes' title height (axes units), given so that matplotlib does not place it itself:
#: its placement measures the axes' tick labels once more per title to see whether a top
#: x axis or the y axis's offset text (``1e-12+5.73e-1``, ``1e-6``) is in the way, a good part of
#: a figure's drawing. These figures have no top x axis, and :func:`_save` writes y tick
#: labels in full rather than with an offset text, so matplotlib would put each title at 1.0
#: anyway (the reproduction's figures are the same pixels as before). A 3-D axes' ticks can
#: stand above it: there matplotlib places the title.
TITLE_Y = 1.0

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
        a.set_title(f"({letter})", loc="left", fontsize=9, y=TITLE_Y)
    ax[0].legend(fontsize=8, loc="upper right")
    ax[3].legend(fontsize=7, ncol=2, loc="upper right")
    fig.suptitle(title)
    return _save(fig, path, dpi=120)


def _save(fig, path: Path, dpi: int = 110, margins: dict | None = None) -> Path:
    """Saves ``fig``, laid out by ``tight_layout`` or, given ``margins``, by those subplot
    parameters (``subplots_adjust``): for a figure of fixed panels, ``tight_layout`` measured
    every tick label once more and cost a third of the figure (``pneumarm track`` draws three)."""
    from matplotlib.ticker import ScalarFormatter

    from pneumarm.results import save_figure
    for a in fig.axes:   # no offset text that a title at TITLE_Y could overlap
        if a.name == "rectilinear" and isinstance(a.yaxis.get_major_formatter(), ScalarFormatter):
            a.ticklabel_format(axis="y", style="plain", useOffset=False)
    if margins is None:
        fig.tight_layout()
    else:
        fig.subplots_adjust(**margins)
    return save_figure(fig, path, dpi)


#: Figs. 13-15's layout: what ``tight_layout`` chose for them (left 0.108-0.119, hspace
#: 0.21-0.23 over the joints of the reference arm), with room for wider tick labels.
JOINT_TRACKING_MARGINS = {"left": 0.125, "right": 0.98, "bottom": 0.06, "top": 0.934, "hspace": 0.24}

#: A safety scenario's layout: what ``tight_layout`` chose (left 0.078-0.105 over the
#: scenarios' panels), with room for wider tick labels.
SAFETY_MARGINS = {"left": 0.115, "right": 0.98, "bottom": 0.098, "top": 0.894, "hspace": 0.18}


def joint_tracking_figure(runs: dict[str, dict], joint: int, start: int, path: Path, title: str) -> Path:
    """Figs. 13-15: (a) response, (b) error, (c) estimated disturbance, (d) valve command."""
    fig, ax = plt.subplots(4, 1, figsize=(8, 10), sharex=True)
    first = next(iter(runs.values()))
    t = first["time"][start:]
    ax[0].plot(t, np.degrees(first["reference"][start:, joint]), color="tab:blue", lw=1.5, label="desired")
    for kind, r in runs.items():
        color, label = STYLE.get(kind, (None, kind))
        n = len(r["time"][start:])
        tt = r["time"][start:]
        ax[0].plot(tt, np.degrees(r["angle"][start:, joint]), color=color, lw=1, label=label)
        ax[1].plot(tt, np.degrees(r["reference"][start:, joint] - r["angle"][start:, joint]), color=color, lw=1, label=label)
        dist = r["disturbance"][start:, joint]
        if np.isfinite(dist).any():
            ax[2].plot(tt, dist, color=color, lw=1, label=label)
        ax[3].plot(tt[:n], r["voltage_left"][start:, joint], color=color, lw=1, label=label)
    for a, lab, letter in zip(ax, ["angle (deg)", "error (deg)", "estimated disturbance F̂ (rad/s²)", "left valve (V)"], "abcd"):
        a.set_ylabel(lab)
        a.grid(True, lw=0.3)
        a.set_title(f"({letter})", loc="left", fontsize=9, y=TITLE_Y)
    ax[3].set_xlabel("time (s)")
    ax[0].legend(fontsize=8, loc="upper right")
    fig.suptitle(f"Path tracking, {title}")
    return _save(fig, path, margins=JOINT_TRACKING_MARGINS)


def path_figure(desired: np.ndarray, tools: dict[str, np.ndarray], path: Path) -> Path:
    """Fig. 16: desired and actual end-effector path in 3-D (mm)."""
    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ax.plot(*(desired * 1000).T, color="tab:blue", lw=2, label="desired")
    for kind, p in tools.items():
        color, label = STYLE.get(kind, (None, kind))
        ax.plot(*(p * 1000).T, color=color, lw=0.8, label=label)
    ax.set_xlabel("x (mm)")
    ax.set_ylabel("y (mm)")
    ax.set_zlabel("z (mm)")
    ax.legend(fontsize=8)
    ax.set_title("End-effector path")
    return _save(fig, path)


def end_effector_error_figure(time: np.ndarray, desired: np.ndarray, tools: dict[str, np.ndarray], path: Path) -> Path:
    """Fig. 17: end-effector Euclidean error (Eq. 39) over time, mm."""
    fig, ax = plt.subplots(figsize=(8, 4))
    for kind, p in tools.items():
        color, label = STYLE.get(kind, (None, kind))
        ax.plot(time[: len(p)], np.linalg.norm(p - desired[: len(p)], axis=1) * 1000, color=color, lw=1, label=label)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("end-effector error (mm)")
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=8)
    return _save(fig, path)


def workspace_figure(points: np.ndarray, path: Path) -> Path:
    """Fig. 7: reachable tool points, isometric and top views (mm)."""
    fig = plt.figure(figsize=(11, 5))
    iso = fig.add_subplot(1, 2, 1, projection="3d")
    p = points * 1000
    iso.scatter(p[:, 0], p[:, 1], p[:, 2], s=0.2, c=p[:, 2], cmap="viridis", alpha=0.4)
    iso.set_xlabel("x (mm)")
    iso.set_ylabel("y (mm)")
    iso.set_zlabel("z (mm)")
    iso.set_title("(a) isometric view")
    top = fig.add_subplot(1, 2, 2)
    top.scatter(p[:, 0], p[:, 1], s=0.2, c=p[:, 2], cmap="viridis", alpha=0.4)
    top.set_aspect("equal")
    top.set_xlabel("x (mm)")
    top.set_ylabel("y (mm)")
    top.set_title("(b) top view", y=TITLE_Y)
    return _save(fig, path)


def robustness_figure(rows: list[dict], controllers: list[str], joints: list[str], path: Path) -> Path:
    """Distribution over perturbed plants of the end-effector and tool max errors (mm) and
    of each joint's max error (deg), one box per controller (stable runs only)."""
    panels = [("end_effector.max_error_mm", "end effector max error (mm)"),
              ("tool.max_error_mm", "tool point max error (mm)")] + [
        (f"{n}.max_abs_error_deg", f"{n} max |error| (deg)") for n in joints]
    fig, axes = plt.subplots(1, len(panels), figsize=(2.2 * len(panels), 3.6))
    for ax, (key, label) in zip(axes, panels):
        data = [[r[key] for r in rows if r["controller"] == k and r["stable"]] for k in controllers]
        box = ax.boxplot([d if d else [np.nan] for d in data], patch_artist=True)
        for patch, k in zip(box["boxes"], controllers):
            patch.set_facecolor(STYLE.get(k, ("tab:gray", k))[0])
        ax.set_xticks(range(1, len(controllers) + 1), controllers, rotation=45)
        if any(v > 0 for d in data for v in d):   # a log axis needs data; all-unstable panels stay empty
            ax.set_yscale("log")
        ax.set_title(label, fontsize=8, y=TITLE_Y)
    return _save(fig, path)


def joint_fit_figure(time: np.ndarray, measured: np.ndarray, predicted: np.ndarray, path: Path, title: str) -> Path:
    """A joint identification: (a) the filtered muscle and external torque against what the
    fitted load and friction predict, (b) their difference (gaps: samples not used)."""
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    ax[0].plot(time, measured, color="tab:blue", lw=1, label="muscle + external torque (measured)")
    ax[0].plot(time, predicted, color="tab:red", lw=0.8, ls="--", label="fitted J θ'' + gravity + friction")
    ax[1].plot(time, measured - predicted, color="0.3", lw=0.6)
    ax[0].set_ylabel("torque (N m)")
    ax[1].set_ylabel("residual (N m)")
    ax[1].set_xlabel("time (s)")
    for a, letter in zip(ax, "ab"):
        a.set_title(f"({letter})", loc="left", fontsize=9, y=TITLE_Y)
        a.grid(True, lw=0.3)
    ax[0].legend(fontsize=8, loc="upper right")
    fig.suptitle(title)
    return _save(fig, path)


def safety_figure(runs: dict[str, dict[str, np.ndarray]], joint: str, index: int, scenario: str,
                  info: tuple[str, str], event_time: float, path: Path) -> Path:
    """A safety scenario: (a) the joint's true angle against its reference, (b) what the
    scenario is about: contact force (N), the faulty encoder's reading, or the muscle
    pressures (bar), else the joint's velocity."""
    group, what = info
    fig, ax = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    first = next(iter(runs.values()))
    ax[0].plot(first["time"], np.degrees(first["reference"][:, index]), color="tab:blue", lw=1.5, label="desired")
    for kind, r in runs.items():
        color, label = STYLE.get(kind, (None, kind))
        t = r["time"]
        ax[0].plot(t, np.degrees(r["angle"][:, index]), color=color, lw=1, label=label)
        if "contact_force" in r:
            ax[1].plot(t, r["contact_force"], color=color, lw=1, label=label)
            ax[1].set_ylabel("contact force (N)")
        elif group == "sensor fault":
            ax[1].plot(t, np.degrees(r["measured"][:, index]), color=color, lw=0.8, label=f"{label}, encoder")
            ax[1].set_ylabel("encoder reading (deg)")
        elif group == "actuator fault":
            ax[1].plot(t, r["pressure_left"][:, index] / 1e5, color=color, lw=1, label=f"{label}, left")
            ax[1].plot(t, r["pressure_right"][:, index] / 1e5, color=color, lw=1, ls="--", label=f"{label}, right")
            ax[1].set_ylabel("muscle pressure (bar)")
        else:
            ax[1].plot(t, np.degrees(r["velocity"][:, index]), color=color, lw=1, label=label)
            ax[1].set_ylabel("velocity (deg/s)")
    for a, letter in zip(ax, "ab"):
        if scenario != "step" and scenario != "payload-x3":
            a.axvline(event_time, color="0.5", ls=":", lw=1)
        a.set_title(f"({letter})", loc="left", fontsize=9, y=TITLE_Y)
        a.grid(True, lw=0.3)
    ax[0].set_ylabel(f"{joint} angle (deg)")
    ax[1].set_xlim(left=-0.5)   # before: the approach to the start pose (the tracking experiment's)
    ax[1].set_xlabel("time from the scenario's start (s)  — dotted: the event")
    ax[0].legend(fontsize=8, loc="best")
    ax[1].legend(fontsize=7, loc="best", ncol=2)
    fig.suptitle(f"Safety: {scenario} ({group}): {what}", fontsize=9)
    return _save(fig, path, margins=SAFETY_MARGINS)
