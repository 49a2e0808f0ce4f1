"""What a learning method sees and does: the observation and the action of ``usvlab/Encounter-v0``, in one place.

The Gymnasium environment (:mod:`usvlab.app.gym`) builds its observations and reads its actions
with these functions, and so does the avoidance kind ``callable`` that runs a trained policy inside
usvlab (:mod:`usvlab_avoidance.learned`): a policy trained on the environment sees the same numbers
in a batch.

**Observation**, every entry divided by its scale and clipped to [-1, 1] (float32):

* own, 6 entries: surge ``u`` and sway ``v`` over ``u_max``, yaw rate ``r`` over
  ``yaw_rate_scale``, cross-track error ``e`` over ``distance_scale``, heading error
  ``wrap(psi_p - psi)`` over pi (``psi_p`` the active leg's bearing), distance to the goal over
  ``distance_scale``;
* per obstacle slot (the ``k`` nearest by distance), 6 entries: relative position and relative
  velocity in the body frame (x forward, y to starboard) over ``distance_scale`` and ``2 u_max``,
  the distance over ``distance_scale``, and a presence flag (an absent slot is all zero).

**Action** ``[a0, a1]`` in [-1, 1]: the course offset ``a0 * course_window`` added to the guidance's
heading, and the speed ``(a1 + 1) / 2 * u_max``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
from numpy.typing import NDArray

from .components import Array, Obstacles
from .kinematics import wrap_angle

__all__ = [
    "OBSTACLE_FEATURES",
    "OWN_FEATURES",
    "SPEED_FACTOR",
    "ObservationScales",
    "decision_of",
    "decisions_of",
    "observe",
    "observe_rows",
]

OWN_FEATURES = 6
OBSTACLE_FEATURES = 6
#: ``u_max`` when none is given: this times the cruise speed.
SPEED_FACTOR = 1.5


@dataclass(frozen=True)
class ObservationScales:
    """The scales of the observation and the action.

    Attributes
    ----------
    k
        Obstacle slots (the ``k`` nearest).
    u_max
        Speed scale and largest commanded speed (m/s).
    course_window
        Largest course offset of the action (rad).
    distance_scale, yaw_rate_scale
        Scales of distances (m) and of the yaw rate (rad/s).
    """

    k: int
    u_max: float
    course_window: float = math.radians(90.0)
    distance_scale: float = 1000.0
    yaw_rate_scale: float = 0.5


def observe(
    scales: ObservationScales, eta: Array, nu: Array, psi_p: float, e: float, goal: Array, obstacles: Obstacles
) -> tuple[Array, Array]:
    """The observation at pose ``eta`` and velocities ``nu`` (``(3,)``), the active leg's bearing ``psi_p`` (rad),
    the cross-track error ``e`` (m), the goal ``[north, east]`` (m) and the traffic: ``own`` ``(6,)`` and the
    obstacle slots ``(k, 6)``, float32 in [-1, 1] (module docstring)."""
    m = len(obstacles)
    own, slots = observe_rows(
        scales,
        np.asarray(eta, dtype=float)[None, :],
        np.asarray(nu, dtype=float)[None, :],
        np.array([psi_p], dtype=float),
        np.array([e], dtype=float),
        np.asarray(goal, dtype=float)[None, :],
        np.asarray(obstacles.position, dtype=float).reshape(1, m, 2),
        np.asarray(obstacles.velocity, dtype=float).reshape(1, m, 2),
        np.ones((1, m), dtype=bool),
    )
    return own[0], slots[0]


def observe_rows(
    scales: ObservationScales,
    eta: Array,
    nu: Array,
    psi_p: Array,
    e: Array,
    goal: Array,
    position: Array,
    velocity: Array,
    present: NDArray[np.bool_],
    u_max: Array | None = None,
) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """:func:`observe` for ``n`` rows at once: poses and velocities ``(n, 3)``, ``psi_p`` and ``e`` ``(n,)``, goals
    ``(n, 2)``, the obstacles' positions and velocities ``(n, m, 2)`` with ``present`` ``(n, m)`` marking the
    occupied slots; returns ``own`` ``(n, 6)`` and the slots ``(n, k, 6)`` (the ``k`` nearest present obstacles).
    ``u_max`` ``(n,)``: each row's speed scale instead of ``scales.u_max``.  One compiled loop over the rows."""
    n = eta.shape[0]
    U = np.full(n, scales.u_max) if u_max is None else np.ascontiguousarray(u_max, dtype=np.float64)
    own = np.empty((n, OWN_FEATURES), dtype=np.float32)
    slots = np.zeros((n, scales.k, OBSTACLE_FEATURES), dtype=np.float32)
    _observe_kernel(
        np.ascontiguousarray(eta, dtype=np.float64),
        np.ascontiguousarray(nu, dtype=np.float64),
        np.ascontiguousarray(psi_p, dtype=np.float64),
        np.ascontiguousarray(e, dtype=np.float64),
        np.ascontiguousarray(goal, dtype=np.float64),
        np.ascontiguousarray(position, dtype=np.float64),
        np.ascontiguousarray(velocity, dtype=np.float64),
        np.ascontiguousarray(present, dtype=np.bool_),
        U,
        float(scales.distance_scale),
        float(scales.yaw_rate_scale),
        own,
        slots,
    )
    return own, slots


@numba.njit(cache=True, nogil=True)
def _clip1(x: float) -> float:  # pragma: no cover - compiled
    return -1.0 if x < -1.0 else (1.0 if x > 1.0 else x)


@numba.njit(cache=True, nogil=True)
def _observe_kernel(
    eta: Array,
    nu: Array,
    psi_p: Array,
    e: Array,
    goal: Array,
    position: Array,
    velocity: Array,
    present: NDArray[np.bool_],
    U: Array,
    L: float,
    yaw_scale: float,
    own: NDArray[np.float32],
    slots: NDArray[np.float32],
) -> None:  # pragma: no cover - compiled
    """The observation of every row into ``own`` and ``slots`` (the nearest first, ties in slot order)."""
    n, m = eta.shape[0], position.shape[1]
    k = slots.shape[1]
    d = np.empty(m)
    for i in range(n):
        psi = eta[i, 2]
        c, s = math.cos(psi), math.sin(psi)
        u = U[i]
        own[i, 0] = _clip1(nu[i, 0] / u)
        own[i, 1] = _clip1(nu[i, 1] / u)
        own[i, 2] = _clip1(nu[i, 2] / yaw_scale)
        own[i, 3] = _clip1(e[i] / L)
        err = psi_p[i] - psi
        if not (-math.pi < err <= math.pi):
            err = math.pi - np.mod(math.pi - err, 2.0 * math.pi)
        own[i, 4] = _clip1(err / math.pi)
        own[i, 5] = _clip1(math.hypot(goal[i, 0] - eta[i, 0], goal[i, 1] - eta[i, 1]) / L)
        if k == 0 or m == 0:
            continue
        vn_own, ve_own = c * nu[i, 0] - s * nu[i, 1], s * nu[i, 0] + c * nu[i, 1]
        for j in range(m):
            d[j] = math.hypot(position[i, j, 0] - eta[i, 0], position[i, j, 1] - eta[i, 1]) if present[i, j] else np.inf
        order = np.argsort(d, kind="mergesort")
        for q in range(min(k, m)):
            j = order[q]
            if not present[i, j]:
                break
            rn, re = position[i, j, 0] - eta[i, 0], position[i, j, 1] - eta[i, 1]
            dn, de = velocity[i, j, 0] - vn_own, velocity[i, j, 1] - ve_own
            slots[i, q, 0] = _clip1((c * rn + s * re) / L)  # NED -> body (x forward, y starboard)
            slots[i, q, 1] = _clip1((-s * rn + c * re) / L)
            slots[i, q, 2] = _clip1((c * dn + s * de) / (2.0 * u))
            slots[i, q, 3] = _clip1((-s * dn + c * de) / (2.0 * u))
            slots[i, q, 4] = _clip1(d[j] / L)
            slots[i, q, 5] = 1.0


def decision_of(scales: ObservationScales, action: Array, heading: float) -> tuple[float, float]:
    """The speed (m/s) and heading (rad) of ``action`` ``(2,)`` (clipped to [-1, 1]) from the guidance's ``heading``."""
    a = np.clip(np.asarray(action, dtype=float).reshape(2), -1.0, 1.0)
    return float((a[1] + 1.0) / 2.0 * scales.u_max), float(wrap_angle(heading + a[0] * scales.course_window))


def decisions_of(scales: ObservationScales, actions: Array, heading: Array) -> tuple[Array, Array]:
    """:func:`decision_of` for ``n`` rows: ``actions`` ``(n, 2)``, the guidance's headings ``(n,)``."""
    a = np.clip(np.asarray(actions, dtype=float), -1.0, 1.0)
    return (a[:, 1] + 1.0) / 2.0 * scales.u_max, wrap_angle(heading + a[:, 0] * scales.course_window)
