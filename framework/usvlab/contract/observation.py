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
    ``u_max`` ``(n,)``: each row's speed scale instead of ``scales.u_max``."""
    n, k = eta.shape[0], scales.k
    psi = eta[:, 2]
    c, s = np.cos(psi), np.sin(psi)
    L = scales.distance_scale
    U: Array | float = scales.u_max if u_max is None else np.asarray(u_max, dtype=float)
    to_goal = goal - eta[:, :2]
    own = np.empty((n, OWN_FEATURES))
    own[:, 0] = nu[:, 0] / U
    own[:, 1] = nu[:, 1] / U
    own[:, 2] = nu[:, 2] / scales.yaw_rate_scale
    own[:, 3] = e / L
    own[:, 4] = wrap_angle(psi_p - psi) / math.pi
    own[:, 5] = np.hypot(to_goal[:, 0], to_goal[:, 1]) / L
    slots = np.zeros((n, k, OBSTACLE_FEATURES))
    m = position.shape[1]
    if m and k:
        rel = position - eta[:, None, :2]
        own_north, own_east = c * nu[:, 0] - s * nu[:, 1], s * nu[:, 0] + c * nu[:, 1]
        vn, ve = velocity[..., 0] - own_north[:, None], velocity[..., 1] - own_east[:, None]
        d = np.where(present, np.hypot(rel[..., 0], rel[..., 1]), np.inf)
        order = np.argsort(d, axis=1, kind="stable")[:, :k]
        kk = order.shape[1]

        def take(a: Array) -> Array:
            out: Array = np.take_along_axis(a, order, axis=1)
            return out

        here = take(present.astype(float))
        rn, re, dn, de, cc, ss = take(rel[..., 0]), take(rel[..., 1]), take(vn), take(ve), c[:, None], s[:, None]
        slots[:, :kk, 0] = (cc * rn + ss * re) / L * here  # NED -> body (x forward, y starboard)
        slots[:, :kk, 1] = (-ss * rn + cc * re) / L * here
        U2 = 2.0 * (U[:, None] if isinstance(U, np.ndarray) else U)
        slots[:, :kk, 2] = (cc * dn + ss * de) / U2 * here
        slots[:, :kk, 3] = (-ss * dn + cc * de) / U2 * here
        slots[:, :kk, 4] = np.where(here > 0, take(d), 0.0) / L
        slots[:, :kk, 5] = here
    return np.clip(own, -1.0, 1.0).astype(np.float32), np.clip(slots, -1.0, 1.0).astype(np.float32)


def decision_of(scales: ObservationScales, action: Array, heading: float) -> tuple[float, float]:
    """The speed (m/s) and heading (rad) of ``action`` ``(2,)`` (clipped to [-1, 1]) from the guidance's ``heading``."""
    a = np.clip(np.asarray(action, dtype=float).reshape(2), -1.0, 1.0)
    return float((a[1] + 1.0) / 2.0 * scales.u_max), float(wrap_angle(heading + a[0] * scales.course_window))


def decisions_of(scales: ObservationScales, actions: Array, heading: Array) -> tuple[Array, Array]:
    """:func:`decision_of` for ``n`` rows: ``actions`` ``(n, 2)``, the guidance's headings ``(n,)``."""
    a = np.clip(np.asarray(actions, dtype=float), -1.0, 1.0)
    return (a[:, 1] + 1.0) / 2.0 * scales.u_max, wrap_angle(heading + a[:, 0] * scales.course_window)
