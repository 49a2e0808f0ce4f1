"""The two tests a candidate velocity goes through: the total velocity obstacle and the risk of its prediction.

* :class:`TotalVelocityObstacle`: Step 1 of section 3.3, membership of ``V_c`` in the present
  geometry: outside the TVO of eq. (9) (cones of radius ``r_A + r_B``, eq. 6, truncated at the
  horizon) and, for the obstacles whose side is restricted, not in ``V2`` (Fig. 5).
* :class:`RiskScreen`: ``f_CPA`` of eqs. (14)-(15) from the predicted state after a candidate's
  manoeuvre (whatever predicted it: eq. 13 for ``vo``, eqs. 11-12 for ``pvo``).

Both run the compiled kernels of :mod:`usvlab_avoidance.kernels` or, with ``compiled`` off,
the numpy reference functions they are tested against.  :class:`CandidateModel` is how the
search reaches them (and the prediction) through the policy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from usvlab import Array, Obstacles
from usvlab.contract.cpa import collision_risk, cpa
from usvlab.contract.kinematics import course_velocity

from . import kernels
from .velocity_obstacle import V2_PASS_B_TO_STARBOARD, in_total_velocity_obstacle, partition

#: A prediction of candidates' manoeuvres: time ``t_i`` (s) ``(n,)``, NED position (m) ``(n, 2)``
#: and velocity (m/s) ``(n, 2)`` when the manoeuvre is accomplished.
Prediction = tuple[Array, Array, Array]


@dataclass(frozen=True)
class GuidancePath:
    """A predicted path of the own ship under its guidance law, sampled at times ``t`` (s) ``(k,)`` from now:
    NED positions (m) ``(k, 2)``, velocities over ground (m/s) ``(k, 2)`` and headings (rad) ``(k,)``."""

    t: Array
    position: Array
    velocity: Array
    heading: Array

    def at(self, age: float) -> tuple[Array, float]:
        """The predicted position (m) ``(2,)`` and heading (rad) ``age`` s after the start (linear between samples)."""
        k = int(np.searchsorted(self.t, age))
        if k <= 0:
            return self.position[0], float(self.heading[0])
        if k >= len(self.t):
            return self.position[-1], float(self.heading[-1])
        t0, t1 = float(self.t[k - 1]), float(self.t[k])
        w = (age - t0) / (t1 - t0)
        h0 = float(self.heading[k - 1])
        dh = math.remainder(float(self.heading[k]) - h0, 2.0 * math.pi)
        return self.position[k - 1] + w * (self.position[k] - self.position[k - 1]), h0 + w * dh

    def since(self, age: float, position: Array, velocity: Array, heading: float) -> GuidancePath:
        """The same path seen ``age`` s later from the state it predicted for then: times from that moment."""
        k = int(np.searchsorted(self.t, age, side="right"))
        return GuidancePath(
            np.concatenate([[0.0], self.t[k:] - age]),
            np.concatenate([position[None, :], self.position[k:]]),
            np.concatenate([velocity[None, :], self.velocity[k:]]),
            np.concatenate([[heading], self.heading[k:]]),
        )


class CandidateModel(Protocol):
    """What the search and the decision keeping ask of the policy: its prediction of a candidate and its tests.

    They are the policy's own methods, looked up at every call, so that a policy's subclass (or a
    test) may replace one: ``predict`` is the subclass's (eq. 13 or eqs. 11-12), ``screen`` the
    risk screen of that prediction, ``free_velocities`` the TVO test.
    """

    def screen(self, eta: Array, nu: Array, obstacles: Obstacles, speeds: Array, courses: Array) -> tuple[np.ndarray, Array]:
        """``f_CPA`` (eqs. 14-15) and the predicted smallest future closest approach, per candidate."""
        ...

    def predict(self, eta: Array, nu: Array, speeds: Array, courses: Array) -> tuple[Array, Array, Array]:
        """The state after each candidate's manoeuvre: ``t_i`` (s), position (m), velocity (m/s)."""
        ...

    def free_velocities(self, p_a: Array, v: Array, obstacles: Obstacles, restricted: np.ndarray) -> np.ndarray:
        """``V_c`` membership of own velocities ``v`` ``(n, 2)``."""
        ...

    def kept_free(self, p_a: Array, v: Array, obstacles: Obstacles, restricted: np.ndarray) -> np.ndarray:
        """``V_c`` membership of a decision in force (the cones with the validity's hysteresis)."""
        ...


@dataclass(frozen=True)
class TotalVelocityObstacle:
    """``V_c`` membership of own velocities: outside the TVO (eq. 9), not ``V2`` of a restricted obstacle.

    Attributes
    ----------
    radius
        ``r_A + r_B`` (m), the radius of every obstacle's position obstacle (eq. 6).
    horizon
        The cones are truncated at this time (s).
    hold_inside_domain
        Inside an obstacle's disc, its VO is the set of velocities that close in further
        (instead of every velocity).
    compiled
        Use the compiled kernel.
    """

    radius: float
    horizon: float
    hold_inside_domain: bool
    compiled: bool

    def free(self, p_a: Array, v: Array, obstacles: Obstacles, restricted: np.ndarray) -> np.ndarray:
        """Boolean ``(n,)`` for own velocities ``v`` ``(n, 2)`` at position ``p_a``; ``restricted`` ``(m,)``
        marks the obstacles whose ``V2`` (passing with the obstacle to starboard) is excluded."""
        radius: float | Array = self.radius
        if self.hold_inside_domain and len(obstacles):
            # already inside an obstacle's disc r_A + r_B: its VO is the set of velocities that close in further
            dist = np.hypot(obstacles.position[:, 0] - p_a[0], obstacles.position[:, 1] - p_a[1])
            radius = np.minimum(self.radius, 0.999 * dist)
        if self.compiled:
            return kernels.free_velocities(p_a, v, obstacles.position, obstacles.velocity, radius, self.horizon, restricted)
        free = ~in_total_velocity_obstacle(p_a, v, obstacles.position, obstacles.velocity, radius, self.horizon)
        if restricted.any():
            side = partition(p_a[None, None, :], v[:, None, :], obstacles.position[None], obstacles.velocity[None])
            free &= ~((side == V2_PASS_B_TO_STARBOARD) & restricted[None, :]).any(axis=1)
        return free


@dataclass(frozen=True)
class RiskScreen:
    """``f_CPA`` of eqs. (14)-(15): from a predicted state, some obstacle, moved linearly to ``t_i``, is within
    ``d_min`` or in collision risk by CPA (``0 <= t_CPA <= t_max``, ``d_CPA <= d_min``, eq. 5).

    Attributes
    ----------
    d_min, t_max
        Safe distance (m) and latest time to act (s).
    compiled
        Use the compiled kernels.
    """

    d_min: float
    t_max: float
    compiled: bool

    def screen(self, prediction: Prediction, obstacles: Obstacles) -> tuple[np.ndarray, Array]:
        """``f_CPA`` and the predicted smallest future closest approach (m), per predicted candidate ``(n,)``."""
        t_i, p_i, v_i = prediction
        if self.compiled:
            return kernels.screen(p_i, v_i, t_i, obstacles.position, obstacles.velocity, self.d_min, self.t_max)
        p_obs = obstacles.position[None, :, :] + obstacles.velocity[None, :, :] * t_i[:, None, None]
        dist = np.hypot(p_i[:, None, 0] - p_obs[..., 0], p_i[:, None, 1] - p_obs[..., 1])
        t_cpa, d_cpa = cpa(p_i[:, None, :], v_i[:, None, :], p_obs, obstacles.velocity[None, :, :])
        risk = (dist <= self.d_min) | collision_risk(t_cpa, d_cpa, self.t_max, self.d_min)
        future = np.where(t_cpa > 0.0, d_cpa, dist)
        return np.asarray(risk.any(axis=1)), np.asarray(future.min(axis=1))

    def risk_each(
        self, prediction: Prediction, obstacles: Obstacles, speed: float, heading: float, steady: bool = False
    ) -> np.ndarray:
        """Eqs. (14)-(15) for one candidate, per obstacle ``(m,)``.

        Parameters
        ----------
        prediction
            The prediction of the one-row candidate ``speed`` (m/s), ``heading`` (rad).
        steady
            Take the candidate's own velocity after the manoeuvre instead of the predicted one.
        """
        t_i, p_i, v_i = prediction
        if steady:
            v_i = course_velocity(np.array([speed]), np.array([heading]))
        if self.compiled:
            return kernels.risk_per_obstacle(
                p_i[0], v_i[0], float(t_i[0]), obstacles.position, obstacles.velocity, self.d_min, self.t_max
            )
        p_obs = obstacles.position + obstacles.velocity * t_i[0]
        dist = np.hypot(p_i[0, 0] - p_obs[:, 0], p_i[0, 1] - p_obs[:, 1])
        t_cpa, d_cpa = cpa(p_i[0][None, :], v_i[0][None, :], p_obs, obstacles.velocity)
        return np.asarray((dist <= self.d_min) | collision_risk(t_cpa, d_cpa, self.t_max, self.d_min))

    def along(self, path: GuidancePath, obstacles: Obstacles, horizon: float) -> tuple[np.ndarray, Array]:
        """Eqs. (14)-(15) along a predicted path: per obstacle ``(m,)``, some obstacle, moved linearly, comes within
        ``d_min`` of the path within ``horizon`` (s); and the smallest distance (m) there (the motion between two
        samples of the path taken as linear)."""
        return along_path(path, obstacles, horizon, self.d_min, self.compiled)


def along_path(
    path: GuidancePath, obstacles: Obstacles, horizon: float, d_min: float, compiled: bool = True
) -> tuple[np.ndarray, Array]:
    """Per obstacle: its smallest distance (m) from the path within ``horizon`` (s) is at most ``d_min`` (m), and
    that distance (the compiled kernel, or with ``compiled`` off the numpy reference it is tested against)."""
    k = max(2, int(np.searchsorted(path.t, horizon - 1e-9)) + 1)
    t, p = path.t[:k], path.position[:k]
    if compiled:
        dist = kernels.path_distances(t, p, obstacles.position, obstacles.velocity)
        return dist <= d_min, dist
    rel = p[:, None, :] - (obstacles.position[None, :, :] + obstacles.velocity[None, :, :] * t[:, None, None])
    if len(t) == 1:  # a path that ends where it starts (at the goal)
        now = np.hypot(rel[0, :, 0], rel[0, :, 1])
        return np.asarray(now <= d_min), np.asarray(now)
    a, d = rel[:-1], rel[1:] - rel[:-1]
    dd = np.einsum("kmi,kmi->km", d, d)
    s = np.clip(-np.einsum("kmi,kmi->km", a, d) / np.where(dd > 0.0, dd, 1.0), 0.0, 1.0)
    closest = a + s[..., None] * d
    dist = np.hypot(closest[..., 0], closest[..., 1]).min(axis=0)
    return np.asarray(dist <= d_min), np.asarray(dist)


def transient_distances(start: Array, v_start: Array, t_i: Array, end: Array, v_end: Array, obstacles: Obstacles) -> Array:
    """A lower bound (m) ``(k, m)`` on the distance from each obstacle, moved linearly, of manoeuvres that change the
    speed alone: each runs along the straight line from ``start`` (m) ``(2,)`` now to ``end`` (m) ``(k, 2)`` at
    ``t_i`` (s) ``(k,)``, ``t_i > 0``, its velocity changing monotonically from ``v_start`` (m/s) ``(2,)`` to
    ``v_end`` ``(k, 2)``.

    It is the closest approach of the uniform motion along that line over ``[0, t_i]``, less the most the true
    position along the line can differ from the uniform one: a quarter of the speed change times ``t_i`` (reached
    by a step half-way; the PD surge loop's first-order settling differs by about half of that)."""
    rel0 = start[None, None, :] - obstacles.position[None, :, :]  # (1, m, 2) now
    w = (end - start[None, :]) / t_i[:, None]  # the manoeuvre's mean velocity, (k, 2)
    w = w[:, None, :] - obstacles.velocity[None, :, :]  # relative, (k, m, 2)
    ww = np.einsum("kmi,kmi->km", w, w)
    along = -np.einsum("kmi,kmi->km", np.broadcast_to(rel0, w.shape), w) / np.where(ww > 0.0, ww, 1.0)
    s = np.clip(along, 0.0, t_i[:, None])
    closest = rel0 + s[..., None] * w
    change = np.hypot(v_end[:, 0] - v_start[0], v_end[:, 1] - v_start[1])
    slack = 0.25 * change * t_i
    return np.asarray(np.maximum(np.hypot(closest[..., 0], closest[..., 1]) - slack[:, None], 0.0))
