"""A proportional pressure regulator's lag and transport delay, fitted to a log.

The CSV has one row per sample: ``time_s`` (s, increasing, evenly sampled), ``command_pa``
(the commanded pressure, Pa, held until the next row) and ``pressure_pa`` (the pressure
measured at ``time_s``, Pa). The model is pneumarm's valve, p' = (p_cmd(t - d) - p) / τ, which
for a held command is exactly p[k+1] = p[k] + (c[k - D] - p[k]) (1 - exp(-T / τ)) with
d = D T: the delay is found to the sample by a scan over D, τ (with the pressure at the start)
by bounded least squares of the simulated response for each D. The first D_max samples
only feed the delay line, so nothing is assumed about the commands before the log began.
"""

from __future__ import annotations

import csv
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import stats
from scipy.optimize import least_squares
from scipy.signal import lfilter, lfiltic

from pneumarm.description import ValveType
from pneumarm.identify._csv import read_columns
from pneumarm.results import save_figure, write_json, write_text

#: Fewest samples of a log.
MIN_SAMPLES = 50
#: A command that never moves by this much (Pa) has no step to identify from.
MIN_STEP = 1e3
#: Sampling steps may differ from the median by this fraction (the delay is whole samples).
JITTER = 0.05
#: Refused when τ's 95 % half-width exceeds this fraction of τ.
MAX_RELATIVE_INTERVAL = 0.5
#: Longest delay scanned by default (s).
MAX_DELAY = 0.1
#: The time constant's bounds (s): the Rust valve's (0, 10], and no shorter than this
#: fraction of the sampling period, below which a log cannot tell it from zero.
TAU_MAX = 10.0
TAU_MIN_PERIODS = 1e-3
_FORM = "columns: time_s (s), command_pa (commanded pressure, Pa), pressure_pa (measured, Pa)"


@dataclass(frozen=True)
class ValveLog:
    """A regulator's log, SI."""

    source: str
    time: np.ndarray
    command: np.ndarray
    pressure: np.ndarray


@dataclass(frozen=True)
class ValveFit:
    """The identified lag τ (s, with its 95 % half-width) and delay (s, whole samples of
    ``period``), how well the model fits (Pa) and how sharply the delay is determined
    (``delay_cost_ratio``: the least factor by which the squared residuals grow one sample
    either way)."""

    source: str
    time_constant: float
    time_constant_interval: float
    transport_delay: float
    delay_samples: int
    period: float
    rms_residual: float
    max_residual: float
    delay_cost_ratio: float
    samples: int
    delay_profile: tuple[float, ...] = field(compare=False, repr=False)   # rms (Pa) for D = 0, 1, ...
    fitted: np.ndarray = field(compare=False, repr=False)                 # from sample ``first``
    first: int = 0

    def as_dict(self) -> dict:
        return {"source": self.source, "model": "p' = (p_cmd(t - d) - p) / tau",
                "time_constant_s": self.time_constant, "time_constant_95_half_width_s": self.time_constant_interval,
                "transport_delay_s": self.transport_delay, "delay_samples": self.delay_samples,
                "period_s": self.period, "rms_residual_pa": self.rms_residual, "max_residual_pa": self.max_residual,
                "delay_cost_ratio": self.delay_cost_ratio, "samples": self.samples,
                "scored_from_sample": self.first, "rms_residual_by_delay_samples_pa": list(self.delay_profile)}


def read_valve_csv(path: str | Path) -> ValveLog:
    """The log of ``path``, checked: missing columns, bad cells, time not increasing or not
    evenly sampled, too few samples, a command without a step: one ``ValueError`` line each."""
    cols, lines = read_columns(path, ("time_s", "command_pa", "pressure_pa"), (),
                               (("time_s",), ("command_pa",), ("pressure_pa",)), _FORM)
    t, command, pressure = cols["time_s"], cols["command_pa"], cols["pressure_pa"]
    if t.size < MIN_SAMPLES:
        raise ValueError(f"{path}: {t.size} samples: the fit needs at least {MIN_SAMPLES}")
    steps = np.diff(t)
    for i in np.flatnonzero(steps <= 0)[:1]:
        raise ValueError(f"{path}:{lines[i + 1]}: time_s = {t[i + 1]:g} after {t[i]:g}: time must increase")
    period = float(np.median(steps))
    for i in np.flatnonzero(np.abs(steps - period) > JITTER * period)[:1]:
        raise ValueError(f"{path}:{lines[i + 1]}: time_s steps by {steps[i]:g} s from the row before; the log must be "
                         f"evenly sampled (period {period:g} s ± {100 * JITTER:g} %): the delay is whole samples")
    if np.ptp(command) < MIN_STEP:
        raise ValueError(f"{path}: command_pa moves by {np.ptp(command):g} Pa only: the log needs steps in the "
                         f"command (at least {MIN_STEP:g} Pa)")
    return ValveLog(str(path), t, command, pressure)


def _response(tau: float, p_start: float, delayed: np.ndarray, period: float) -> np.ndarray:
    """Pressures from sample ``first`` on: p_start, then each step towards the delayed command."""
    alpha = -math.expm1(-period / tau)
    b, a = [alpha], [1.0, alpha - 1.0]
    rest = lfilter(b, a, delayed, zi=lfiltic(b, a, [p_start]))[0]
    return np.concatenate([[p_start], rest])


def fit_valve(log: ValveLog, max_delay: float = MAX_DELAY) -> ValveFit:
    """τ and d of ``log`` (delays up to ``max_delay`` s scanned); refuses a delay on the
    scan's limit, a τ on its bounds, or one the log does not determine (:data:`MAX_RELATIVE_INTERVAL`)."""
    src = log.source
    t, c, p = log.time, log.command, log.pressure
    period = float(np.median(np.diff(t)))
    n = t.size
    d_max = min(int(round(max_delay / period)), n // 4)
    first = d_max
    measured = p[first:]
    tau_min, tau_max = TAU_MIN_PERIODS * period, TAU_MAX
    grid = np.geomspace(2 * tau_min, tau_max / 2, 49)
    fits = []
    for delay in range(d_max + 1):
        # delayed[j] drives p[first + j + 1]: the command of sample first + j - delay.
        delayed = c[first - delay:n - 1 - delay]
        # Start from the best of a log-spaced grid of τ: the cost has flat regions far off.
        tau0 = min(grid, key=lambda tau, u=delayed: float(np.sum((_response(tau, measured[0], u, period)
                                                                   - measured) ** 2)))
        res = least_squares(lambda x, u=delayed: _response(x[0], x[1], u, period) - measured,
                            [tau0, measured[0]], bounds=([tau_min, -np.inf], [tau_max, np.inf]), x_scale="jac")
        fits.append(res)
    costs = np.array([2 * r.cost for r in fits])
    best = int(np.argmin(costs))
    res = fits[best]
    if not res.success:
        raise ValueError(f"{src}: the fit did not converge ({res.message})")
    tau = float(res.x[0])
    if res.active_mask[0]:
        raise ValueError(f"{src}: the time constant ends on its bound ({tau:g} s, valid [{tau_min:g}, {tau_max:g}]): "
                         "does the pressure follow the command?")
    if d_max > 0 and best == d_max:
        raise ValueError(f"{src}: the best delay is the scan's limit ({d_max} samples, {d_max * period:g} s): "
                         "scan longer delays (max_delay) or log longer")
    dof = measured.size - 2
    s2 = 2 * res.cost / dof
    covariance = s2 * np.linalg.inv(res.jac.T @ res.jac)
    interval = float(stats.t.ppf(0.975, dof) * math.sqrt(covariance[0, 0]))
    if not interval < MAX_RELATIVE_INTERVAL * tau:
        raise ValueError(f"{src}: the time constant is not determined by the log: {tau:.4g} s ± {interval:.3g} s "
                         f"(95 %), wider than {100 * MAX_RELATIVE_INTERVAL:g} %: log more steps")
    neighbours = [costs[i] for i in (best - 1, best + 1) if 0 <= i <= d_max]
    ratio = float(min(neighbours) / costs[best]) if neighbours and costs[best] > 0 else math.inf
    residual = res.fun
    fitted = residual + measured
    # The time stamps carry no more than 12 digits: 7 × 0.0010000000000000009 s is 0.007 s.
    period = float(f"{period:.12g}")
    return ValveFit(src, tau, interval, float(f"{best * period:.12g}"), best, period,
                    float(np.sqrt(np.mean(residual ** 2))),
                    float(np.max(np.abs(residual))), ratio, int(n),
                    tuple(float(np.sqrt(cost / measured.size)) for cost in costs), fitted, first)


def valve_toml(fit: ValveFit, name: str, source: str) -> str:
    """A ``[valves.<name>]`` table for a description, with the uncertainties as comments."""
    if not re.fullmatch(r"[A-Za-z0-9_-]+", name) or name == "default":
        raise ValueError(f"valve name {name!r}: letters, digits, _ and - only (a TOML key), not 'default'")
    sharp = (f"squared residuals x {fit.delay_cost_ratio:.3g} one sample either way"
             if math.isfinite(fit.delay_cost_ratio) else "the log is fitted exactly")
    return "\n".join([
        f"# {source} (pneumarm.identify.valve): {fit.samples} samples of {fit.period:g} s, rms residual "
        f"{fit.rms_residual:.3g} Pa, max {fit.max_residual:.3g} Pa.",
        "# full_scale_pressure and max_voltage: as [valve] unless set.",
        f"[valves.{name}]",
        f"time_constant = {fit.time_constant!r}".ljust(30) + f"  # s, 95 % interval ± {fit.time_constant_interval:.3g} s",
        f"transport_delay = {fit.transport_delay!r}".ljust(30) + f"  # s: {fit.delay_samples} samples "
        f"(resolution ± {fit.period / 2:g} s; {sharp})",
    ]) + "\n"


def read_valve(path: str | Path, joint: str | None = None, side: str = "left") -> ValveLog:
    """The valve log ``path``: a CSV file (:func:`read_valve_csv`), or the runtime's MCAP log
    (a ``.mcap`` file or run folder) with the pair ``joint`` and its ``side`` named
    (:func:`pneumarm.identify.logs.valve_columns`), checked alike."""
    from pneumarm.identify import logs
    if not logs.is_mcap(path):
        if joint is not None:
            raise ValueError(f"--joint {joint}: only for a runtime log (.mcap); {path} is read as CSV")
        return read_valve_csv(path)
    if joint is None:
        raise ValueError(f"{path}: a runtime log holds every valve: name the pair with --joint (and --side)")
    where, cols = logs.valve_columns(path, joint, side)
    if cols["time_s"].size < MIN_SAMPLES:
        raise ValueError(f"{where}: {cols['time_s'].size} samples: the fit needs at least {MIN_SAMPLES}")
    if np.ptp(cols["command_pa"]) < MIN_STEP:
        raise ValueError(f"{where}: command_pa moves by {np.ptp(cols['command_pa']):g} Pa only: the log needs steps "
                         f"in the command (at least {MIN_STEP:g} Pa)")
    return ValveLog(where, cols["time_s"], cols["command_pa"], cols["pressure_pa"])


def run(csv_path: str | Path, out_dir: str | Path, name: str = "identified", max_delay: float = MAX_DELAY,
        joint: str | None = None, side: str = "left") -> dict:
    """Reads ``csv_path`` (:func:`read_valve`), fits, and writes ``valve_fit.json``,
    ``valve.toml`` and ``valve_fit.png`` into ``out_dir``; returns the summary."""
    log = read_valve(csv_path, joint, side)
    fit = fit_valve(log, max_delay)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    write_text(out / "valve.toml", valve_toml(fit, name, f"identified from {Path(csv_path).name}"))
    _figure(log, fit, out / "valve_fit.png")
    summary = {"valve": name, **fit.as_dict(), "files": ["valve_fit.json", "valve.toml", "valve_fit.png"]}
    write_json(out / "valve_fit.json", summary)
    return summary


def log_from_simulation(run: dict, valve: ValveType, side: str = "left") -> dict[str, np.ndarray]:
    """A log of one valve of a ``PmaJointPlant.simulate`` run: the command from the side's
    voltage through the valve's full-scale pressure per max voltage. A run's pressure column
    at period k is the pressure at the end of that period; a logger sampling command and
    pressure together records it with the next command, so the pressures move one row on
    (and the first row, whose pressure before the run is not in it, is dropped)."""
    if side not in ("left", "right"):
        raise ValueError(f"side = {side!r}: must be left or right")
    voltage = np.asarray(run[f"voltage_{side}"])
    return {"time_s": np.asarray(run["time"])[1:],
            "command_pa": voltage[1:] / valve.max_voltage * valve.full_scale_pressure,
            "pressure_pa": np.asarray(run[f"pressure_{side}"])[:-1]}


def write_valve_csv(path: str | Path, log: dict[str, np.ndarray]) -> Path:
    """Writes a log (``time_s``, ``command_pa``, ``pressure_pa``) as the CSV :func:`read_valve_csv` reads."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    names = ("time_s", "command_pa", "pressure_pa")
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(names)
        w.writerows(zip(*(map(repr, map(float, log[n])) for n in names)))
    return path


def _figure(log: ValveLog, fit: ValveFit, path: Path) -> None:
    """Command, measured and fitted pressure; the residual; the rms residual against the delay."""
    from pneumarm.plots import plt
    fig, ax = plt.subplots(3, 1, figsize=(8, 9))
    t = log.time
    ax[0].step(t, log.command / 1e5, where="post", color="0.5", lw=1, label="command")
    ax[0].plot(t, log.pressure / 1e5, ".", color="tab:blue", ms=2, label="measured")
    ax[0].plot(t[fit.first:], fit.fitted / 1e5, color="tab:red", lw=1,
               label=f"fitted: τ = {1e3 * fit.time_constant:.3g} ms, d = {1e3 * fit.transport_delay:.3g} ms")
    ax[0].set_ylabel("pressure (bar)")
    ax[0].legend(fontsize=8)
    ax[1].plot(t[fit.first:], (log.pressure[fit.first:] - fit.fitted) / 1e3, color="tab:blue", lw=0.5)
    ax[1].set_ylabel("measured - fitted (kPa)")
    ax[1].set_xlabel("time (s)")
    delays = 1e3 * fit.period * np.arange(len(fit.delay_profile))
    ax[2].plot(delays, np.array(fit.delay_profile) / 1e3, "o-", ms=3)
    ax[2].axvline(1e3 * fit.transport_delay, color="tab:red", lw=1)
    ax[2].set_xlabel("transport delay (ms)")
    ax[2].set_ylabel("rms residual, best τ (kPa)")
    for a in ax:
        a.grid(True, lw=0.3)
    ax[0].set_title(f"{Path(log.source).name}: rms {fit.rms_residual:.3g} Pa", fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
