"""End-effector paths, smooth time scaling, and the joint references the controllers follow.

A path is sampled at the control period into positions of the tracked point (the tool, or
the last joint frame's origin) with analytic first and second time derivatives; on an arm of
six or more joints the orientation is held at that of the path's start pose, on a smaller
one only the position is followed. Joint references come from the IK (closed form for the
paper's 6R, numerical otherwise; the solution nearest to the previous sample), and their
rates from the Jacobian, ``q̇ = J⁺ v`` and ``q̈ = J⁺ (a - J̇ q̇)`` with the analytic ``J̇`` of
the core (``J⁺`` the inverse, or the least-squares solve of the task rows on a smaller arm),
so the feed-forward terms of Eq. 29 carry no finite-difference noise. A redundant arm (more
joints than the task's rows) follows the minimum-norm path, whose acceleration adds the
null-space turn of ``J⁺``, ``(I - J⁺J) J̇ᵀ (J Jᵀ)⁻¹ v``.

Paths (the paper does not give Fig. 12's path numerically, so the default is ours):

- ``circle``: through the start point, in the horizontal plane tilted by ``tilt`` about y, ``laps`` times;
- ``lemniscate``: a figure of eight through the start point, same plane;
- ``waypoints``: straight segments between CSV points, each rest-to-rest with quintic timing
  (peak speed ``speed``), so corners need no blend and the segments stay exactly straight.

An experiment starts where a real arm rests, hanging at θ = 0 with both muscles of every pair
at P0 (an equilibrium), and reaches the path's start pose by a joint-space quintic move of
``approach_time``; the path metrics cover the path only.

>>> s, sd, sdd = quintic(np.array([0.0, 0.5, 1.0]))
>>> s.tolist(), sd.tolist()
([0.0, 0.5, 1.0], [0.0, 1.875, 0.0])
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

try:  # numpy's private generalised ufunc behind np.linalg.lstsq (see _least_squares)
    from numpy.linalg._umath_linalg import lstsq as _stacked_lstsq
except ImportError:  # a numpy that moved it: the same solve, one call per sample
    _stacked_lstsq = None

from pneumarm.description import Description

PATHS = ("circle", "lemniscate", "waypoints")


def quintic(tau: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Rest-to-rest time scaling ``s(τ) = 10τ³ - 15τ⁴ + 6τ⁵`` on τ in [0, 1], with ds/dτ, d²s/dτ²."""
    t = np.clip(tau, 0.0, 1.0)
    return (10 * t**3 - 15 * t**4 + 6 * t**5, 30 * t**2 - 60 * t**3 + 30 * t**4,
            60 * t - 180 * t**2 + 120 * t**3)


@dataclass(frozen=True)
class CartesianSamples:
    """Tool positions (N, 3) m, velocities m/s and accelerations m/s² at ``time`` (N,) s."""

    time: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray


def _plane(tilt: float, yaw: float = 0.0) -> np.ndarray:
    """``R_z(yaw) R_y(tilt)``: the horizontal plane tilted about y, then turned about z."""
    c, s = math.cos(tilt), math.sin(tilt)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]]) @ np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def closed_path(kind: str, start: np.ndarray, size: float, tilt: float, laps: int,
                lap_time: float, settle_time: float, period: float, yaw: float = 0.0) -> CartesianSamples:
    """A circle or lemniscate through ``start`` traversed ``laps`` times, rest to rest, in the
    plane ``R_z(yaw) R_y(tilt)`` of the horizontal."""
    if size <= 0 or laps < 1 or lap_time <= 0 or settle_time < 0:
        raise ValueError(f"path needs radius > 0, laps >= 1, lap_time > 0 and settle_time >= 0; "
                         f"got {size}, {laps}, {lap_time}, {settle_time}")
    duration = laps * lap_time
    t = np.arange(int(round((settle_time + duration) / period))) * period
    s, sd, sdd = quintic((t - settle_time) / duration)
    phi = 2 * math.pi * laps * s
    dphi = 2 * math.pi * laps * sd / duration
    ddphi = 2 * math.pi * laps * sdd / duration**2
    if kind == "circle":
        f = np.stack([size * (np.cos(phi) - 1), size * np.sin(phi), 0 * phi], 1)
        f1 = np.stack([-size * np.sin(phi), size * np.cos(phi), 0 * phi], 1)
        f2 = np.stack([-size * np.cos(phi), -size * np.sin(phi), 0 * phi], 1)
    elif kind == "lemniscate":
        f = np.stack([size * np.sin(phi), size * np.sin(phi) * np.cos(phi), 0 * phi], 1)
        f1 = np.stack([size * np.cos(phi), size * np.cos(2 * phi), 0 * phi], 1)
        f2 = np.stack([-size * np.sin(phi), -2 * size * np.sin(2 * phi), 0 * phi], 1)
    else:
        raise ValueError(f"unknown closed path {kind!r}: expected circle or lemniscate")
    rot = _plane(tilt, yaw)
    return CartesianSamples(t, start + f @ rot.T, (f1 * dphi[:, None]) @ rot.T,
                            (f2 * dphi[:, None] ** 2 + f1 * ddphi[:, None]) @ rot.T)


#: The most waypoints a CSV may hold, and the longest a path may last (s).
MAX_WAYPOINTS, MAX_DURATION = 10_000, 3600.0


def _number(cell: str) -> float | None:
    try:
        return float(cell)
    except ValueError:
        return None


def read_waypoints(path: str | Path) -> np.ndarray:
    """Waypoints (M, 3) in m from a CSV of ``x,y,z`` rows, at most :data:`MAX_WAYPOINTS`,
    each within 100 m of the base; a first row with no number in it is a header."""
    p = Path(path)
    rows = []
    try:
        with p.open(newline="", encoding="utf-8-sig") as fh:
            for n, row in enumerate(csv.reader(fh), start=1):
                if not row or all(not c.strip() for c in row):
                    continue
                values = [_number(c) for c in row]
                if n == 1 and not rows and all(v is None for v in values):
                    continue
                if len(values) != 3 or any(v is None or not math.isfinite(v) or abs(v) > 100.0 for v in values):
                    raise ValueError(f"{p}:{n}: expected three finite numbers x,y,z (m, within 100 m), got {row}")
                rows.append(values)
                if len(rows) > MAX_WAYPOINTS:
                    raise ValueError(f"{p}: more than {MAX_WAYPOINTS} waypoints")
    except UnicodeDecodeError:
        raise ValueError(f"{p}: not a UTF-8 text file") from None
    except OSError as exc:
        raise ValueError(f"waypoint file {str(p)!r} cannot be read: {exc.strerror}") from None
    if len(rows) < 2:
        raise ValueError(f"{p}: need at least two waypoints, found {len(rows)}")
    return np.array(rows)


def segments(points: np.ndarray, speed: float, settle_time: float, period: float) -> CartesianSamples:
    """Straight segments through ``points`` (M, 3), each rest-to-rest with quintic timing
    whose peak speed is ``speed`` (m/s), after ``settle_time`` s at the first point."""
    if speed <= 0:
        raise ValueError(f"invalid speed = {speed}: must be > 0 m/s")
    lengths = np.linalg.norm(np.diff(points, axis=0), axis=1)
    durations = np.maximum(1.875 * lengths / speed, period)
    starts = settle_time + np.concatenate([[0.0], np.cumsum(durations)])
    if starts[-1] > MAX_DURATION:
        raise ValueError(f"the waypoint path would last {starts[-1]:.4g} s at speed {speed:g} m/s; "
                         f"a path lasts at most {MAX_DURATION:g} s")
    t = np.arange(int(round(starts[-1] / period)) + 1) * period
    pos, vel, acc = (np.repeat(points[:1], len(t), 0), np.zeros((len(t), 3)), np.zeros((len(t), 3)))
    # Each segment fills only its own window of samples (linear in the path's length); from
    # the last segment's end the path rests at the last point.
    edges = np.searchsorted(t, starts - 1e-9 * period)
    for i, (t0, dur) in enumerate(zip(starts[:-1], durations)):
        window = slice(edges[i], edges[i + 1])
        s, sd, sdd = quintic((t[window] - t0) / dur)
        d = points[i + 1] - points[i]
        pos[window] = points[i] + s[:, None] * d
        vel[window] = sd[:, None] * d / dur
        acc[window] = sdd[:, None] * d / dur**2
    pos[edges[-1]:] = points[-1]
    return CartesianSamples(t, pos, vel, acc)


@dataclass(frozen=True)
class JointReference:
    """Joint references (N, n, 3) of (θ, θ̇, θ̈), the path they follow and the fixed orientation.

    The first ``path_start`` samples are the joint-space approach from the rest pose; the
    path's samples follow (``path`` holds only those)."""

    path: CartesianSamples
    reference: np.ndarray
    orientation: np.ndarray
    path_start: int = 0


def joint_move(start: np.ndarray, end: np.ndarray, duration: float, period: float) -> np.ndarray:
    """Rest-to-rest quintic move in joint space: (N, n, 3) of (θ, θ̇, θ̈)."""
    t = np.arange(int(round(duration / period))) * period
    s, sd, sdd = quintic(t / duration)
    delta = (np.asarray(end) - np.asarray(start))[None, :]
    return np.stack([start + s[:, None] * delta, sd[:, None] * delta / duration,
                     sdd[:, None] * delta / duration**2], axis=2)


def from_rest(reference: np.ndarray, rest: np.ndarray, samples: int, period: float) -> np.ndarray:
    """``reference`` (N, n, 3) starting at ``rest`` (rad per joint) instead of its own first
    angles: the offset ``rest - reference[0]`` fades out by a quintic over the first ``samples``
    periods, its rate and acceleration added, so the reference and its first two derivatives
    stay continuous and the rest is ``reference`` unchanged."""
    out = np.array(reference, dtype=float, copy=True)
    k = min(samples, len(out))
    if k == 0:
        return out
    duration = k * period
    s, sd, sdd = quintic(np.arange(k) * period / duration)
    delta = (np.asarray(rest, dtype=float) - out[0, :, 0])[None, :]
    out[:k, :, 0] += (1.0 - s)[:, None] * delta
    out[:k, :, 1] -= sd[:, None] * delta / duration
    out[:k, :, 2] -= sdd[:, None] * delta / duration**2
    return out


def joint_reference(arm, path: CartesianSamples, start_angles: np.ndarray,
                    singular_tolerance: float = 1e-4) -> JointReference:
    """IK of every sample (the solution nearest the previous one) and analytic joint rates.

    Refuses, naming the time and point, a path that leaves the workspace or the joint limits
    or comes within ``singular_tolerance`` (manipulability) of a singularity.
    """
    pose = np.array(arm.forward(list(start_angles)))
    orientation = pose[:3, :3]
    n_samples, n = len(path.time), len(start_angles)
    rows = slice(0, 6) if n >= 6 else slice(0, 3)   # the task: pose, or position only
    angles = np.zeros((n_samples, n))
    jacs = np.zeros((n_samples, rows.stop, n))
    q = list(start_angles)
    target = pose.copy()
    redundant = n > rows.stop   # more joints than the task has rows: follow the minimum-norm path
    limits = arm.limits
    zeros = np.zeros((n_samples, 3))
    twists = np.concatenate([path.velocity, zeros], axis=1)[:, rows]
    accels = np.concatenate([path.acceleration, zeros], axis=1)[:, rows]
    # The IK runs sample by sample (each seeded by the previous solution); the rates are
    # then solved for all samples in one call (per-sample lstsq calls were a quarter of
    # `pneumarm track`).
    for k in range(n_samples):
        target[:3, 3] = path.position[k]
        best = _min_norm_step(arm, target, q, rows) if redundant else arm.nearest(target.tolist(), q)
        if best is None:
            result = arm.inverse(target.tolist())
            if "residual" in result and not result["reachable"]:   # numerical IK: its best miss
                why = (f"no IK solution within the joint limits; the closest misses by "
                       f"{result['residual'] * 1000:.3f} mm at {np.round(np.degrees(result['best_angles']), 2).tolist()} deg")
            elif not result["reachable"]:
                why = f"{result['distance'] * 1000:.3f} mm outside the workspace"
            else:
                why = "reachable only outside the joint limits"
            raise ValueError(f"path leaves the workspace at t = {path.time[k]:.3f} s, point "
                             f"{np.round(path.position[k], 4).tolist()} m: {why}")
        q = best
        at = [i for i, (v, (lo, hi)) in enumerate(zip(q, limits)) if min(v - lo, hi - v) < 1e-6]
        if at:   # a solution on a hard stop: the joint rates below would not be the path's
            raise ValueError(f"path reaches joint {at[0] + 1}'s limit at t = {path.time[k]:.3f} s, point "
                             f"{np.round(path.position[k], 4).tolist()} m")
        manipulability = arm.manipulability(q)
        if manipulability < singular_tolerance:
            raise ValueError(f"path crosses a singularity at t = {path.time[k]:.3f} s, point "
                             f"{np.round(path.position[k], 4).tolist()} m (manipulability "
                             f"{manipulability:.2e} < {singular_tolerance:g})")
        angles[k] = q
        jacs[k] = arm.jacobian(q)[:rows.stop]
    qd = _least_squares(jacs, twists)
    jds = np.array([arm.jacobian_derivative(a, v)[:rows.stop] for a, v in zip(angles.tolist(), qd.tolist())]
                   ).reshape(jacs.shape)
    qdd = _least_squares(jacs, accels - (jds @ qd[:, :, None])[:, :, 0])
    if redundant:   # d/dt (J⁺) v also turns the null space: (I - J⁺J) J̇ᵀ (J Jᵀ)⁻¹ v
        pinv = np.linalg.pinv(jacs)
        turn = np.linalg.solve(jacs @ jacs.transpose(0, 2, 1), twists[:, :, None])
        qdd += ((np.eye(n) - pinv @ jacs) @ jds.transpose(0, 2, 1) @ turn)[:, :, 0]
    ref = np.stack([angles, qd, qdd], axis=2)
    return JointReference(path, ref, orientation)


def _least_squares(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``x[k]``, the minimum-norm least-squares solution of ``a[k] x = b[k]`` for every ``k``:
    ``np.linalg.lstsq``'s own generalised ufunc (numpy's ``_umath_linalg.lstsq``, LAPACK
    ``gelsd``), which loops over a stack where the public function takes one matrix. The same
    routine per sample, so the rates are bit for bit those of one ``lstsq`` per sample (and
    the committed reference results stay what they are), without the per-call overhead. The
    ufunc is private: where a numpy no longer has it (``scripts/test --latest`` would show),
    the per-sample calls it replaces."""
    rcond = np.finfo(float).eps * max(a.shape[1:])
    if _stacked_lstsq is None:
        return np.array([np.linalg.lstsq(ak, bk, rcond=rcond)[0] for ak, bk in zip(a, b)]).reshape(len(a), a.shape[2])
    return _stacked_lstsq(a, b[:, :, None], rcond, signature="ddd->ddid")[0][:, :, 0]


def _min_norm_step(arm, target: np.ndarray, seed: list[float], rows: slice) -> list[float] | None:
    """The solution reached from ``seed`` by Newton steps of minimum norm (``J⁺ e``), or None
    if it does not converge or leaves the joint limits. Unlike a solve that may drift along
    the redundant directions, it moves as the minimum-norm rates ``J⁺ v`` do, so the angles'
    time derivatives are the rates computed from them."""
    q = np.array(seed, dtype=float)
    lo, hi = np.array(arm.limits).T
    for _ in range(8):
        pose = np.array(arm.forward(q.tolist()))
        rotation = 0.5 * sum(np.cross(pose[:3, i], target[:3, i]) for i in range(3))
        error = np.concatenate([target[:3, 3] - pose[:3, 3], rotation])[rows]
        if np.abs(error).max() < 1e-12:
            break
        q = q + np.linalg.lstsq(np.array(arm.jacobian(q.tolist()))[rows], error, rcond=None)[0]
    else:
        return None
    return q.tolist() if ((q >= lo) & (q <= hi)).all() else None


def from_description(desc: Description, arm) -> JointReference:
    """The path of ``experiments.tracking`` for the chain ``arm`` (whose tip is the tracked
    point) and its joint references, after the approach from rest."""
    e = desc.experiments.tracking
    period = desc.control.period
    start = np.array(e.start_angles, dtype=float)
    tip = np.array(arm.forward(start.tolist()))[:3, 3]
    if e.path in ("circle", "lemniscate"):
        path = closed_path(e.path, tip, e.radius, e.tilt, e.laps, e.lap_time, e.settle_time, period, e.yaw)
    else:
        points = read_waypoints(e.waypoints)
        path = segments(np.vstack([tip, points]), e.speed, e.settle_time, period)
    tracked = joint_reference(arm, path, start)
    approach = joint_move(np.zeros(len(start)), start, e.approach_time, period)
    return JointReference(path, np.concatenate([approach, tracked.reference]), tracked.orientation,
                          len(approach))
