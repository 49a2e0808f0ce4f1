"""Compiled (numba) versions of the per-candidate screening of the VO search.

Each kernel computes exactly what the numpy functions of :mod:`usvlab.contract.cpa`
and :mod:`usvlab.velocity_obstacle` compute, fused into one pass over
candidates x obstacles; the tests check them against the numpy reference.
Compilation is cached on disk.
"""

from __future__ import annotations

import math

import numba
import numpy as np
from numpy.typing import NDArray

from usvlab import Array
from usvlab.contract.cpa import EPS_SPEED

BoolArray = NDArray[np.bool_]

# ``math.hypot`` costs some 20 ns in compiled code, ``sqrt(x*x + y*y)`` 2 ns; the second is within two ulps of the
# first (relative 4.5e-16) while neither square under- or overflows.  The kernels below take the square root and
# call ``hypot`` only where that could change the answer: a comparison within BAND of its bound, a new smallest
# distance.  Their answers are exactly the hypot-based ones of the numpy reference.
BAND = 1e-15
TINY = 1e-140  # below this a component's square loses precision (subnormal); hypot decides


@numba.njit(cache=True, nogil=True, inline="always")
def _lt(x: float, y: float, r: float) -> bool:
    """``hypot(x, y) < r``."""
    s = math.sqrt(x * x + y * y)
    if s < r * (1.0 - BAND) and s > TINY:
        return True
    if s > r * (1.0 + BAND):
        return False
    return math.hypot(x, y) < r


@numba.njit(cache=True, nogil=True, inline="always")
def _le(x: float, y: float, r: float) -> bool:
    """``hypot(x, y) <= r``."""
    s = math.sqrt(x * x + y * y)
    if s < r * (1.0 - BAND) and s > TINY:
        return True
    if s > r * (1.0 + BAND):
        return False
    return math.hypot(x, y) <= r


@numba.njit(cache=True, nogil=True, inline="always")
def _min_hypot(x: float, y: float, smallest: float) -> float:
    """``min(smallest, hypot(x, y))``, the hypot taken only when it may be the smaller."""
    s = math.sqrt(x * x + y * y)
    if s > smallest * (1.0 + BAND):
        return smallest
    h = math.hypot(x, y)
    return h if h < smallest else smallest


@numba.njit(cache=True, nogil=True)
def screen_candidates(
    p_i: Array,
    v_i: Array,
    t_i: Array,
    p_b: Array,
    v_b: Array,
    d_min: float,
    t_max: float,
    risk_out: BoolArray,
    future_out: Array,
) -> None:
    """Eqs. (14)-(15) from predicted states, reduced over obstacles.

    ``risk_out[i]``: some obstacle, moved linearly to ``t_i[i]``, is within
    ``d_min`` of ``p_i[i]`` or in collision risk by CPA.  ``future_out[i]``:
    the smallest future closest approach over obstacles.
    """
    n, m = p_i.shape[0], p_b.shape[0]
    eps2 = EPS_SPEED * EPS_SPEED
    for i in range(n):
        risk = False
        future = math.inf
        for j in range(m):
            bx = p_b[j, 0] + v_b[j, 0] * t_i[i]
            by = p_b[j, 1] + v_b[j, 1] * t_i[i]
            dx, dy = bx - p_i[i, 0], by - p_i[i, 1]
            wx, wy = v_i[i, 0] - v_b[j, 0], v_i[i, 1] - v_b[j, 1]
            w2 = wx * wx + wy * wy
            t = (dx * wx + dy * wy) / w2 if w2 > eps2 else 0.0
            rx, ry = wx * t - dx, wy * t - dy
            if not risk and (_le(dx, dy, d_min) or (t >= 0.0 and t <= t_max and _le(rx, ry, d_min))):
                risk = True
            future = _min_hypot(rx, ry, future) if t > 0.0 else _min_hypot(dx, dy, future)
        risk_out[i] = risk
        future_out[i] = future


@numba.njit(cache=True, nogil=True)
def _risk_per_obstacle(
    p_i: Array, v_i: Array, t_i: float, p_b: Array, v_b: Array, d_min: float, t_max: float, risk_out: BoolArray
) -> None:
    """Eqs. (14)-(15) for one predicted state, per obstacle (the rule of :func:`screen_candidates`)."""
    eps2 = EPS_SPEED * EPS_SPEED
    for j in range(p_b.shape[0]):
        dx, dy = p_b[j, 0] + v_b[j, 0] * t_i - p_i[0], p_b[j, 1] + v_b[j, 1] * t_i - p_i[1]
        wx, wy = v_i[0] - v_b[j, 0], v_i[1] - v_b[j, 1]
        w2 = wx * wx + wy * wy
        t = (dx * wx + dy * wy) / w2 if w2 > eps2 else 0.0
        risk_out[j] = _le(dx, dy, d_min) or (t >= 0.0 and t <= t_max and _le(wx * t - dx, wy * t - dy, d_min))


def risk_per_obstacle(p_i: Array, v_i: Array, t_i: float, p_b: Array, v_b: Array, d_min: float, t_max: float) -> BoolArray:
    """Wrapper: boolean ``(m,)`` for one predicted position ``(2,)`` and velocity ``(2,)`` at ``t_i`` (s)."""
    out = np.empty(len(p_b), dtype=np.bool_)
    _risk_per_obstacle(
        np.ascontiguousarray(p_i, dtype=float),
        np.ascontiguousarray(v_i, dtype=float),
        float(t_i),
        np.ascontiguousarray(p_b, dtype=float),
        np.ascontiguousarray(v_b, dtype=float),
        float(d_min),
        float(t_max),
        out,
    )
    return out


@numba.njit(cache=True, nogil=True)
def outside_tvo(
    p_a: Array, v: Array, p_b: Array, v_b: Array, radii: Array, horizon: float, restricted: BoolArray, free_out: BoolArray
) -> None:
    """Candidates outside the (truncated) TVO and, for ``restricted`` obstacles, not in ``V2``.

    ``radii`` ``(m,)`` is ``r_A + r_B`` per obstacle.  Same rules as
    :func:`usvlab_avoidance.velocity_obstacle.in_velocity_obstacle` and
    :func:`usvlab_avoidance.velocity_obstacle.partition`.
    """
    n, m = v.shape[0], p_b.shape[0]
    eps2 = EPS_SPEED * EPS_SPEED
    finite = horizon < math.inf
    for j in range(m):
        if _lt(p_b[j, 0] - p_a[0], p_b[j, 1] - p_a[1], radii[j]):
            free_out[:] = False  # inside a position obstacle: every velocity is in the TVO
            return
    for i in range(n):
        ok = True
        for j in range(m):
            dx, dy = p_b[j, 0] - p_a[0], p_b[j, 1] - p_a[1]
            wx, wy = v[i, 0] - v_b[j, 0], v[i, 1] - v_b[j, 1]
            w2 = wx * wx + wy * wy
            along = dx * wx + dy * wy
            t = along / w2 if w2 > eps2 else 0.0
            radius = radii[j]
            hit = t > 0.0 and _lt(wx * t - dx, wy * t - dy, radius)
            if hit and finite and t > horizon:
                hit = _lt(wx * horizon - dx, wy * horizon - dy, radius)
            if hit:
                ok = False
                break
            if restricted[j] and along >= 0.0 and dx * wy - dy * wx <= 0.0:
                ok = False  # V2: closing and passing with the obstacle to starboard
                break
        free_out[i] = ok


def screen(p_i: Array, v_i: Array, t_i: Array, p_b: Array, v_b: Array, d_min: float, t_max: float) -> tuple[BoolArray, Array]:
    """Wrapper: ``(risk (n,), future (n,))``."""
    n = len(p_i)
    risk, future = np.empty(n, dtype=np.bool_), np.empty(n)
    screen_candidates(
        np.ascontiguousarray(p_i, dtype=float),
        np.ascontiguousarray(v_i, dtype=float),
        np.ascontiguousarray(t_i, dtype=float),
        np.ascontiguousarray(p_b, dtype=float),
        np.ascontiguousarray(v_b, dtype=float),
        float(d_min),
        float(t_max),
        risk,
        future,
    )
    return risk, future


def free_velocities(
    p_a: Array, v: Array, p_b: Array, v_b: Array, radius: float | Array, horizon: float, restricted: np.ndarray
) -> BoolArray:
    """Wrapper: boolean ``(n,)``, True outside the TVO and COLREG-compliant; ``radius`` scalar or ``(m,)``."""
    out = np.empty(len(v), dtype=np.bool_)
    outside_tvo(
        np.ascontiguousarray(p_a, dtype=float),
        np.ascontiguousarray(v, dtype=float),
        np.ascontiguousarray(p_b, dtype=float),
        np.ascontiguousarray(v_b, dtype=float),
        np.ascontiguousarray(np.broadcast_to(np.asarray(radius, dtype=float), (len(p_b),))),
        float(horizon),
        np.ascontiguousarray(restricted, dtype=np.bool_),
        out,
    )
    return out


@numba.njit(cache=True, nogil=True)
def _distance_after(p_i: Array, v_i: Array, t_i: Array, p_b: Array, v_b: Array, horizon: float, out: Array) -> None:
    n, m = p_i.shape[0], p_b.shape[0]
    for i in range(n):
        t_end = t_i[i] + horizon
        ox, oy = p_i[i, 0] + v_i[i, 0] * horizon, p_i[i, 1] + v_i[i, 1] * horizon
        nearest = math.inf
        for j in range(m):
            nearest = _min_hypot(ox - (p_b[j, 0] + v_b[j, 0] * t_end), oy - (p_b[j, 1] + v_b[j, 1] * t_end), nearest)
        out[i] = nearest


def distance_after(p_i: Array, v_i: Array, t_i: Array, p_b: Array, v_b: Array, horizon: float) -> Array:
    """Per candidate ``(n,)``, the distance (m) to the nearest obstacle ``horizon`` s after its manoeuvre: the own
    ship from ``p_i`` at ``t_i`` on with ``v_i``, each obstacle from ``p_b`` at 0 with ``v_b`` (``inf`` without any)."""
    out = np.empty(p_i.shape[0])
    _distance_after(
        np.ascontiguousarray(p_i, dtype=np.float64),
        np.ascontiguousarray(v_i, dtype=np.float64),
        np.ascontiguousarray(t_i, dtype=np.float64),
        np.ascontiguousarray(p_b, dtype=np.float64),
        np.ascontiguousarray(v_b, dtype=np.float64),
        float(horizon),
        out,
    )
    return out


@numba.njit(cache=True, nogil=True)
def _path_distances(t: Array, p: Array, p_b: Array, v_b: Array, out: Array) -> None:
    k, m = t.shape[0], p_b.shape[0]
    for j in range(m):
        # the relative position at the first sample; then, interval by interval, its nearest point to the origin
        ax, ay = p[0, 0] - (p_b[j, 0] + v_b[j, 0] * t[0]), p[0, 1] - (p_b[j, 1] + v_b[j, 1] * t[0])
        if k == 1:  # a path that ends where it starts (at the goal)
            out[j] = math.hypot(ax, ay)
            continue
        nearest = math.inf
        for i in range(1, k):
            bx, by = p[i, 0] - (p_b[j, 0] + v_b[j, 0] * t[i]), p[i, 1] - (p_b[j, 1] + v_b[j, 1] * t[i])
            dx, dy = bx - ax, by - ay
            dd = dx * dx + dy * dy
            s = -(ax * dx + ay * dy) / (dd if dd > 0.0 else 1.0)
            s = min(max(s, 0.0), 1.0)
            nearest = _min_hypot(ax + s * dx, ay + s * dy, nearest)
            ax, ay = bx, by
        out[j] = nearest


def path_distances(t: Array, p: Array, p_b: Array, v_b: Array) -> Array:
    """Per obstacle ``(m,)``, its smallest distance (m) from the own ship's path sampled at times ``t`` (s) ``(k,)``
    at positions ``p`` ``(k, 2)``, the obstacle moving from ``p_b`` with ``v_b`` and the relative motion between two
    samples taken as linear."""
    out = np.empty(p_b.shape[0])
    _path_distances(
        np.ascontiguousarray(t, dtype=np.float64),
        np.ascontiguousarray(p, dtype=np.float64),
        np.ascontiguousarray(p_b, dtype=np.float64),
        np.ascontiguousarray(v_b, dtype=np.float64),
        out,
    )
    return out
