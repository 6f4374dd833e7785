"""A muscle type from a static force measurement: Sárosi's form of Eq. 1, fitted.

The CSV has one row per measurement at rest: ``pressure_pa`` (gauge, Pa), ``force_n`` (N)
and the muscle's state as ``length_m`` (m; needs the nominal length) or ``contraction``
(fraction of the nominal length). An optional ``sweep`` column says which branch of the
hysteresis loop a row lies on: ``up`` while the contraction increased (the muscle shortening:
the lower branch), ``down`` while it decreased (being stretched: the upper branch).

The fit is of F = (a p + b) exp(c κ) + d p κ + e p + f (p bar, κ percent, F N; the presets'
form, equal to Eq. 1) as pneumarm evaluates it: ``max(0, F)``, since a muscle cannot push, plus,
with sweeps, the Maxwell-slip loop's half-width ``± h p / max_pressure`` (``+`` stretched).
A slack point (measured ≈ 0) so only says F ≤ 0 there: fitting the raw F to the points that
read > 0 instead would be pulled towards zero by slack points whose noise reads positive.
"""

from __future__ import annotations

import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy import stats
from scipy.optimize import brentq, least_squares

from pneumarm.identify._csv import read_columns
from pneumarm.results import save_figure, write_json, write_text

COEFFICIENTS = ("a", "b", "c", "d", "e", "f")
#: Bounds of the fit in the bar/percent form: the ranges the Rust muscle accepts (|k| of
#: Eq. 1 ≤ 1 N/Pa for the pressure terms, ≤ 1e6 N for the force terms, |μ| ≤ 100), and c ≤ 0
#: (the force falls with contraction), so a fitted muscle always builds.
LOWER = (-1e5, -1e6, -1.0, -1e3, -1e5, -1e6)
UPPER = (1e5, 1e6, 0.0, 1e3, 1e5, 1e6)
#: Refused above this: the condition number of JᵀJ with J's columns scaled to unit length
#: (units do not count, only how nearly the coefficients' effects coincide).
MAX_CONDITION = 1e8
#: Refused when a coefficient's 95 % half-width exceeds this many times its magnitude: the
#: data do not say even its sign (a coefficient that is truly about zero is refused too).
CI_FACTOR = 10.0
#: Pressures (Pa) and contractions closer than these are one level of excitation.
PRESSURE_RESOLUTION = 1e3
CONTRACTION_RESOLUTION = 1e-3
#: Points read as taut for the starting guess: force above this fraction of the largest.
_TAUT = 0.05
_FORM = ("columns: pressure_pa (Pa), force_n (N), and length_m (m, with the nominal length) or "
         "contraction (fraction); optional sweep (up/down)")


@dataclass(frozen=True)
class MuscleData:
    """Static measurements, SI: ``sweep`` is +1 on the stretched (down) branch, -1 on the
    shortening (up) branch, None without sweeps."""

    source: str
    contraction: np.ndarray
    pressure: np.ndarray
    force: np.ndarray
    sweep: np.ndarray | None


@dataclass(frozen=True)
class MuscleFit:
    """Sárosi's coefficients (bar/percent form) with 95 % half-widths, the ranges and the
    hysteresis half-width (N at ``max_pressure``) of an identified muscle, and how well it fits."""

    source: str
    sarosi: tuple[float, ...]
    sarosi_interval: tuple[float, ...]
    max_pressure: float
    max_contraction: float
    ranges_from: str
    hysteresis_half_width: float
    hysteresis_interval: float | None
    rms_residual: float
    max_residual: float
    condition_number: float
    points: int
    taut_points: int
    residuals: np.ndarray = field(compare=False, repr=False)

    def force(self, contraction, pressure_pa):
        """The static force (N) at ``contraction`` (fraction) and ``pressure_pa``, as
        ``pneumarm.Muscle.force`` evaluates it (never negative)."""
        return np.maximum(0.0, _sarosi(self.sarosi, np.asarray(pressure_pa) / 1e5, 100.0 * np.asarray(contraction)))

    def as_dict(self) -> dict:
        return {"source": self.source, "form": "F = (a p + b) exp(c kappa) + d p kappa + e p + f (p bar, kappa %, F N)",
                "sarosi": dict(zip(COEFFICIENTS, self.sarosi)),
                "sarosi_95_half_width": dict(zip(COEFFICIENTS, self.sarosi_interval)),
                "max_pressure_pa": self.max_pressure, "max_contraction": self.max_contraction,
                "ranges_from": self.ranges_from,
                "hysteresis_half_width_n": self.hysteresis_half_width,
                "hysteresis_half_width_95_half_width_n": self.hysteresis_interval,
                "rms_residual_n": self.rms_residual, "max_residual_n": self.max_residual,
                "condition_number": self.condition_number, "points": self.points, "taut_points": self.taut_points}


def _sarosi(theta, p_bar, kappa_percent):
    a, b, c, d, e, f = theta[:6]
    return (a * p_bar + b) * np.exp(c * kappa_percent) + d * p_bar * kappa_percent + e * p_bar + f


def read_muscle_csv(path: str | Path, nominal_length: float | None = None) -> MuscleData:
    """The measurements of ``path``, checked: every malformed case one ``ValueError`` line
    naming the file (and line), the value and what is valid."""
    cols, lines = read_columns(path, ("pressure_pa", "force_n", "length_m", "contraction"), ("sweep",),
                               (("pressure_pa",), ("force_n",), ("length_m", "contraction")), _FORM)
    if "length_m" in cols and "contraction" in cols:
        raise ValueError(f"{path}: has both length_m and contraction; give one")
    pressure, force = cols["pressure_pa"], cols["force_n"]
    if "length_m" in cols:
        if nominal_length is None:
            raise ValueError(f"{path}: lengths (length_m) need the muscle's nominal length (--nominal-length, m)")
        if not math.isfinite(nominal_length) or nominal_length <= 0:
            raise ValueError(f"{path}: nominal length {nominal_length} m: must be finite and > 0")
        contraction = 1.0 - cols["length_m"] / nominal_length
        given = "length_m", cols["length_m"]
    else:
        contraction = cols["contraction"]
        given = "contraction", contraction
    for i in np.flatnonzero(pressure < 0)[:1]:
        raise ValueError(f"{path}:{lines[i]}: pressure_pa = {pressure[i]:g}: must be >= 0 (gauge pressure, Pa)")
    for i in np.flatnonzero((contraction < 0) | (contraction >= 1))[:1]:
        extra = f" (contraction {contraction[i]:g} of {nominal_length:g} m)" if given[0] == "length_m" else ""
        raise ValueError(f"{path}:{lines[i]}: {given[0]} = {given[1][i]:g}{extra}: the contraction must be in "
                         "[0, 1) (fraction of the nominal length)")
    sweep = None
    if "sweep" in cols:
        words = cols["sweep"]
        for i in np.flatnonzero(~np.isin(words, ("up", "down")))[:1]:
            raise ValueError(f"{path}:{lines[i]}: sweep = {words[i]!r}: must be up (contraction increasing) "
                             "or down (decreasing)")
        sweep = np.where(words == "down", 1.0, -1.0)
        if len(set(words)) < 2:
            raise ValueError(f"{path}: sweep is {words[0]!r} on every row: the hysteresis needs both up and down rows")
    taut = force > 0
    needed = 3 * (len(COEFFICIENTS) + (sweep is not None))
    if taut.sum() < needed:
        raise ValueError(f"{path}: {taut.sum()} points with force_n > 0: fitting {needed // 3} parameters "
                         f"needs at least {needed}")
    for name, values, step, unit in (("pressure", pressure, PRESSURE_RESOLUTION, " Pa"),
                                     ("contraction", contraction, CONTRACTION_RESOLUTION, "")):
        levels = np.unique(np.round(values[taut] / step))
        if levels.size < 2:
            raise ValueError(f"{path}: every point with force_n > 0 is at one {name} ({values[taut][0]:g}{unit}): "
                             f"the fit needs several {name}s (levels {step:g}{unit} apart)")
    return MuscleData(str(path), contraction, pressure, force, sweep)


def fit_muscle(data: MuscleData, max_pressure: float | None = None,
               max_contraction: float | None = None) -> MuscleFit:
    """Bounded least squares of Sárosi's coefficients (and the hysteresis half-width, with
    sweeps) to ``data``; refuses a fit that did not converge or whose coefficients the data
    do not determine (:data:`MAX_CONDITION`, :data:`CI_FACTOR`, a coefficient on its bound).

    ``max_pressure`` (Pa, default the largest measured) is the rated pressure the hysteresis
    is referred to. ``max_contraction`` (default) is where the fitted force at ``max_pressure``
    falls to zero, but no further than the largest contraction measured taut: the stroke is
    not extrapolated."""
    src = data.source
    if max_contraction is not None and not 0 < max_contraction < 1:
        raise ValueError(f"{src}: max_contraction = {max_contraction:g}: must be in (0, 1) (fraction)")
    p_max = float(max_pressure) if max_pressure is not None else float(data.pressure.max())
    if not math.isfinite(p_max) or p_max <= 0:
        raise ValueError(f"{src}: max_pressure = {p_max:g} Pa: must be finite and > 0")
    p, k, y = data.pressure / 1e5, 100.0 * data.contraction, data.force
    hysteresis = data.sweep is not None
    loop = data.sweep * data.pressure / p_max if hysteresis else np.zeros_like(y)

    def residuals(theta):
        h = theta[6] if hysteresis else 0.0
        return np.maximum(0.0, _sarosi(theta, p, k)) + h * loop - y

    x0 = _start(p, k, y, loop if hysteresis else None)
    lower, upper = list(LOWER), list(UPPER)
    if hysteresis:
        lower.append(-1e6)
        upper.append(1e6)
    x0 = np.clip(x0, np.nextafter(lower, upper), np.nextafter(upper, lower))
    res = least_squares(residuals, x0, bounds=(lower, upper), x_scale="jac", method="trf")
    names = COEFFICIENTS + (("h",) if hysteresis else ())
    if not res.success:
        raise ValueError(f"{src}: the fit did not converge ({res.message})")
    at_bound = [n for n, active in zip(names, res.active_mask) if active]
    if at_bound:
        raise ValueError(f"{src}: the fit ends on the bound of {', '.join(at_bound)} "
                         f"({', '.join(f'{n} = {v:g}' for n, v in zip(names, res.x) if n in at_bound)}): "
                         "the data do not determine it")
    active = _sarosi(res.x, p, k) > 0
    jac = res.jac[active]
    n, m = jac.shape
    if n <= m:
        raise ValueError(f"{src}: only {n} points are taut at the fit, fewer than its {m} parameters + 1")
    scaled = jac / np.linalg.norm(jac, axis=0)
    condition = float(np.linalg.cond(scaled.T @ scaled))
    if not condition < MAX_CONDITION:
        raise ValueError(f"{src}: the coefficients are not identifiable from these data (condition number "
                         f"{condition:.3g} > {MAX_CONDITION:g}); measure more pressures and contractions")
    s2 = float(np.sum(res.fun[active] ** 2)) / (n - m)
    covariance = s2 * np.linalg.inv(jac.T @ jac)
    interval = stats.t.ppf(0.975, n - m) * np.sqrt(np.diag(covariance))
    # Coefficients only: a hysteresis loop may well be about zero.
    wide = [f"{nm} = {v:.4g} ± {w:.3g}" for nm, v, w in zip(COEFFICIENTS, res.x, interval) if w > CI_FACTOR * abs(v)]
    if wide:
        raise ValueError(f"{src}: the coefficients are not identifiable from these data: {', '.join(wide)} "
                         f"(95 % interval wider than {CI_FACTOR:g} x the value; condition number {condition:.3g})")
    h = float(res.x[6]) if hysteresis else 0.0
    if hysteresis and h < -interval[6]:
        raise ValueError(f"{src}: the up rows lie above the down rows (half-width {h:.3g} N): up means "
                         "contraction increasing (the muscle shortening, the lower branch)")
    theta = tuple(float(v) for v in res.x[:6])
    r = res.fun
    stroke = max_contraction if max_contraction is not None else _stroke(theta, p_max, data)
    fitted_stroke = "where the fitted force at max_pressure reaches zero (within the data)"
    ranges_from = (f"max_pressure {'given' if max_pressure is not None else 'the largest measured'}, "
                   f"max_contraction {'given' if max_contraction is not None else fitted_stroke}")
    return MuscleFit(src, theta, tuple(float(w) for w in interval[:6]), p_max, float(stroke), ranges_from, max(h, 0.0),
                     float(interval[6]) if hysteresis else None, float(np.sqrt(np.mean(r ** 2))),
                     float(np.max(np.abs(r))), condition, int(y.size), int(n), -r)


def _start(p, k, y, loop):
    """A starting point: for each c of a grid, the other coefficients (linear in them) by
    linear least squares on the clearly taut points; the best c."""
    taut = y > _TAUT * y.max()
    best = None
    for c in np.linspace(-1.0, -0.01, 100):
        x = np.exp(c * k[taut])
        cols = [p[taut] * x, x, p[taut] * k[taut], p[taut], np.ones(taut.sum())]
        if loop is not None:
            cols.append(loop[taut])
        design = np.column_stack(cols)
        coef, *_ = np.linalg.lstsq(design, y[taut], rcond=None)
        cost = float(np.sum((design @ coef - y[taut]) ** 2))
        if best is None or cost < best[0]:
            best = cost, np.array([coef[0], coef[1], c, *coef[2:]])
    return best[1]


def _stroke(theta, p_max, data: MuscleData) -> float:
    """Where the fitted force at ``p_max`` reaches zero, within the contractions measured taut."""
    reach = float(data.contraction[data.force > 0].max())
    g = lambda eps: _sarosi(theta, p_max / 1e5, 100.0 * eps)   # noqa: E731
    if g(0.0) <= 0:
        raise ValueError(f"{data.source}: the fitted force at {p_max:g} Pa is zero already at zero contraction")
    return reach if g(reach) > 0 else brentq(g, 0.0, reach)


def muscle_toml(fit: MuscleFit, name: str, nominal_length: float | None, source: str) -> str:
    """A ``[muscles.<name>]`` table for a description, each coefficient with its 95 %
    interval. Without ``nominal_length`` (data in contraction) that line is left for the user."""
    if not re.fullmatch(r"[A-Za-z0-9_-]+", name):
        raise ValueError(f"muscle name {name!r}: letters, digits, _ and - only (a TOML key)")
    if nominal_length is not None and not (math.isfinite(nominal_length) and nominal_length > 0):
        raise ValueError(f"nominal length {nominal_length} m: must be finite and > 0")
    length = (_line(f"nominal_length = {nominal_length!r}", "m") if nominal_length is not None else
              "# nominal_length = ...  # m: required; the data gave contractions, not lengths")
    h_ci = "" if fit.hysteresis_interval is None else f", 95 % interval ± {fit.hysteresis_interval:.3g} N"
    h_note = (f"N at max_pressure (Maxwell-slip){h_ci}" if fit.hysteresis_interval is not None
              else "N: no up/down sweeps in the data, none identified")
    lines = [
        f"# Identified by pneumarm.identify.muscle from {fit.source}: {fit.points} points ({fit.taut_points} taut at",
        f"# the fit), rms residual {fit.rms_residual:.3g} N, max {fit.max_residual:.3g} N, condition number "
        f"{fit.condition_number:.3g}.",
        f"[muscles.{name}]",
        length,
        f"# {fit.ranges_from}",
        _line(f"max_contraction = {fit.max_contraction!r}", "fraction of nominal length"),
        _line(f"max_pressure = {fit.max_pressure!r}", "Pa"),
        _line(f"hysteresis_half_width = {fit.hysteresis_half_width!r}", h_note),
        _line("hysteresis_stroke = 0.004", "m: not identified from static branches (the default)"),
        f"source = {json.dumps(source)}",
        _line(f"[muscles.{name}.sarosi]", "F = (a p + b) exp(c kappa) + d p kappa + e p + f (p bar, kappa %, F N)"),
    ]
    for n, v, w in zip(COEFFICIENTS, fit.sarosi, fit.sarosi_interval):
        lines.append(_line(f"{n} = {v!r}", f"95 % interval ± {w:.3g}"))
    return "\n".join(lines) + "\n"


def _line(text: str, comment: str) -> str:
    return f"{text.ljust(30)}  # {comment}"


def run(csv_path: str | Path, out_dir: str | Path, name: str = "identified", nominal_length: float | None = None,
        max_pressure: float | None = None, max_contraction: float | None = None) -> dict:
    """Reads ``csv_path``, fits, and writes ``muscle_fit.json``, ``muscle.toml`` and
    ``muscle_residuals.png`` into ``out_dir``; returns the summary."""
    data = read_muscle_csv(csv_path, nominal_length)
    fit = fit_muscle(data, max_pressure, max_contraction)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    text = muscle_toml(fit, name, nominal_length, f"identified from {Path(csv_path).name}: rms {fit.rms_residual:.3g} N")
    write_text(out / "muscle.toml", text)
    _figure(data, fit, out / "muscle_residuals.png")
    summary = {"muscle": name, "nominal_length_m": nominal_length, **fit.as_dict(),
               "files": ["muscle_fit.json", "muscle.toml", "muscle_residuals.png"]}
    write_json(out / "muscle_fit.json", summary)
    return summary


def _figure(data: MuscleData, fit: MuscleFit, path: Path) -> None:
    """Measured and fitted force against contraction per pressure, and the residuals."""
    from pneumarm.plots import plt
    levels = np.unique(np.round(data.pressure / PRESSURE_RESOLUTION)) * PRESSURE_RESOLUTION
    if levels.size > 8:
        levels = np.quantile(data.pressure, np.linspace(0, 1, 6))
    colours = plt.cm.viridis(np.linspace(0, 0.9, levels.size))
    fig, ax = plt.subplots(2, 1, figsize=(8, 8), sharex=True)
    eps = np.linspace(0.0, data.contraction.max(), 200)
    nearest = np.argmin(np.abs(data.pressure[:, None] - levels[None, :]), axis=1)
    for i, (level, colour) in enumerate(zip(levels, colours)):
        mine = nearest == i
        label = f"{level / 1e5:.2f} bar"
        ax[0].plot(100 * data.contraction[mine], data.force[mine], ".", color=colour, ms=4)
        ax[0].plot(100 * eps, fit.force(eps, level), "-", color=colour, lw=1, label=label)
        ax[1].plot(100 * data.contraction[mine], fit.residuals[mine], ".", color=colour, ms=4, label=label)
    ax[0].set_ylabel("force (N): measured (dots), fitted static law (lines)")
    ax[1].set_ylabel("residual, measured - fitted (N)")
    ax[1].set_xlabel("contraction (%)")
    ax[0].legend(fontsize=8)
    for a in ax:
        a.grid(True, lw=0.3)
    ax[0].set_title(f"{Path(data.source).name}: rms {fit.rms_residual:.3g} N, max {fit.max_residual:.3g} N",
                    fontsize=10)
    fig.tight_layout()
    save_figure(fig, path, dpi=120)
