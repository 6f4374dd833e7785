"""A rate- and acceleration-limited set-point prefilter: the joint reference a joint can follow.

A joint-space set-point step asks for an infinite speed. The paper feeds it raw to the
controller (Fig. 11, Eq. 38); on the whole arm a 60° step makes the light forearm outrun the
supervisor's velocity limit (a safe stop) and the elbow's NPSMC coupling saturate. A lab puts a
trajectory generator between the operator's set-point and the controller, and so does this
one (``[controllers.setpoint_filter]``, docs/design.md deviation 16): each joint's reference
follows the set-point as fast as a speed of ``rate`` (rad/s) and an acceleration of
``acceleration`` (rad/s²) allow, from whatever state it is in, and stops on it without
overshoot. From rest, a step of ``Δ`` takes ``Δ / rate + rate / acceleration`` (a trapezoid
of speed) when ``Δ ≥ rate² / acceleration``, else ``2 sqrt(Δ / acceleration)`` (a triangle).

The filter is the discrete time-optimal second-order tracker: the speed it aims for is the
largest from which a constant ``acceleration`` still stops on the set-point within whole
periods, ``a T (sqrt(1/4 + 2 |e| / (a T²)) - 1/2)``, capped at ``rate``, and its acceleration
is limited to ``acceleration``; the velocity and acceleration channels are the filter's own,
so the reference the controller receives is consistent (θ̇_d is the rate of θ_d).

Applied to the scorecard's set-point cases (``pneumarm evaluate``'s ``step_15``/``step_60``);
the paths are planned trajectories already (an approach from rest, then the path) and the
paper's own Fig. 11 test keeps its raw step.
"""

from __future__ import annotations

import numpy as np


def shape(setpoints: np.ndarray, period: float, rate: float, acceleration: float) -> np.ndarray:
    """The reference (N, n, 3: angle, speed, acceleration) following the raw set-points (N, n)
    (rad) sampled every ``period`` (s), from rest at the first sample, within ``rate`` (rad/s)
    and ``acceleration`` (rad/s²)."""
    setpoints = np.asarray(setpoints, dtype=float)
    if setpoints.ndim != 2 or period <= 0 or rate <= 0 or acceleration <= 0:
        raise ValueError("setpoint_filter.shape: setpoints (N, n) and positive period, rate and acceleration")
    n_samples = len(setpoints)
    out = np.zeros((n_samples, setpoints.shape[1], 3))
    p = setpoints[0].copy()
    v = np.zeros_like(p)
    step = acceleration * period          # speed change in one period
    reach = acceleration * period ** 2    # distance covered by that change in one period
    for k in range(n_samples):
        e = setpoints[k] - p
        wanted = np.sign(e) * np.minimum(rate, step * (np.sqrt(0.25 + 2.0 * np.abs(e) / reach) - 0.5))
        a = np.clip((wanted - v) / period, -acceleration, acceleration)
        # On the set-point with a speed one period can cancel: stop exactly on it.
        land = (np.abs(e - v * period) <= 0.5 * reach) & (np.abs(v) <= step)
        a = np.where(land, -v / period, a)
        v_next = v + a * period
        p = np.where(land, setpoints[k], p + v_next * period)
        v = np.where(land, 0.0, v_next)
        out[k, :, 0], out[k, :, 1], out[k, :, 2] = p, v, a
    return out
