"""Closed-loop prediction of the own ship for many reference candidates (eqs. 11-12, Fig. 7).

For every candidate ``(u_i, psi_j)`` the configured controller drives the configured plant
from the present state, with the candidate as constant reference, until the heading change is
accomplished (heading error below ``tolerance``) or ``max_steps`` steps have passed.  The
result is the time ``t_i`` and the state at that time, per candidate.

:class:`ReferenceRollout` does this through the plant's and controller's batch interfaces with
the run's integrator (any plant, any controller).  A plugin may offer a compiled equivalent for
a specific plant/controller pair through the ``usvlab_closed_loop_rollout`` hook; it must
return the same result (the tests check the built-in one against this reference).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from .components import Array, ClosedLoopRollout, Controller, Integrate, RolloutResult
from .environment import DisturbanceEstimate
from .kinematics import wrap_angle

__all__ = [
    "ClosedLoopRollout",
    "GuidedResult",
    "GuidedRollout",
    "ReferenceRollout",
    "RolloutResult",
    "guided",
    "leg_passed",
    "los_at",
    "on_line",
    "reference_guided",
]


class ReferenceRollout:
    """The vectorised reference :class:`usvlab.ClosedLoopRollout`.

    Parameters
    ----------
    controller
        Bound controller (``controller.plant`` is the plant being predicted).
    integrate
        ``integrate(eta, nu, tau, dt) -> (eta, nu)``: the run's integrator on that plant.
    """

    def __init__(self, controller: Controller, integrate: Integrate) -> None:
        self.controller = controller
        self.integrate = integrate

    def __call__(
        self,
        eta0: Array,
        nu0: Array,
        speeds: Array,
        headings: Array,
        dt: float,
        tolerance: float,
        max_steps: int,
        *,
        disturbance: DisturbanceEstimate | None = None,
        speed_tolerance: float = math.inf,
    ) -> RolloutResult:
        """Roll every candidate forward (see :class:`usvlab.ClosedLoopRollout`).

        Parameters
        ----------
        eta0, nu0
            Present state, shape ``(3,)``.
        speeds, headings
            Candidate references ``(n,)`` (m/s, rad).
        dt
            Prediction step (s).
        tolerance
            Heading error (rad) at which the heading change counts as accomplished.
        max_steps
            Cap on the number of steps per candidate.
        disturbance
            The environment as the prediction holds it (``None`` or calm: still water): its force,
            turned into the body frame at each predicted heading, acts with the control forces, and
            its current carries the ship over ground.
        speed_tolerance
            Surge speed error (m/s) below which, with the heading's, the change counts as accomplished
            (``inf``: the heading's alone).
        """
        if disturbance is not None and disturbance.is_calm:
            disturbance = None
        n = len(speeds)
        eta = np.tile(np.asarray(eta0, dtype=float), (n, 1))
        nu = np.tile(np.asarray(nu0, dtype=float), (n, 1))
        t = np.zeros(n)
        speeds = np.asarray(speeds, dtype=float)

        def unsettled(idx: np.ndarray, eta_i: Array, nu_i: Array) -> np.ndarray:
            off = np.abs(wrap_angle(headings[idx] - eta_i[:, 2])) >= tolerance
            if speed_tolerance < math.inf:
                off |= np.abs(speeds[idx] - nu_i[:, 0]) >= speed_tolerance
            return idx[off]

        active = unsettled(np.arange(n), eta, nu)
        steps = 0
        zeros = np.zeros(n)
        for k in range(1, max_steps + 1):
            if len(active) == 0:
                break
            tau = self.controller.control(eta[active], nu[active], speeds[active], headings[active], zeros[active])
            if disturbance is None:
                e1, n1 = self.integrate(eta[active], nu[active], tau, dt)
            else:
                e1, n1 = self.integrate(eta[active], nu[active], tau, dt, disturbance.body_loads(eta[active, 2]))
                e1 = np.array(e1, dtype=float)
                e1[:, :2] += dt * disturbance.current
            eta[active], nu[active] = e1, n1
            steps += len(active)
            t[active] = k * dt
            active = unsettled(active, e1, n1)
        return RolloutResult(t, eta, nu, steps)


@dataclass(frozen=True)
class GuidedResult:
    """The own ship predicted under LOS guidance along a route, sampled at the times asked for.

    Attributes
    ----------
    eta, nu
        States at the first ``count`` sample times, shape ``(count, 3)`` (the heading not wrapped).
    count
        Samples predicted: all the times asked for, or fewer when the path reaches the goal first.
    """

    eta: Array
    nu: Array
    count: int


@runtime_checkable
class GuidedRollout(Protocol):
    """A :class:`usvlab.ClosedLoopRollout` that also offers the prediction under LOS guidance, compiled.

    :meth:`guided` computes what :func:`reference_guided` computes from the rollout's ``__call__``
    (the built-in one's tests hold the two within 1e-9); :func:`guided` takes it when offered.
    """

    def guided(
        self,
        eta0: Array,
        nu0: Array,
        speed: float,
        route: Array,
        leg: int,
        lookahead: float,
        times: Array,
        dt: float,
        *,
        disturbance: DisturbanceEstimate | None = None,
    ) -> GuidedResult:
        """See :func:`reference_guided`."""
        ...


def los_at(route: Array, leg: int, lookahead: float, x: float, y: float) -> tuple[float, float, float]:
    """Path angle, cross-track error and LOS heading (rad, m, rad) at ``(x, y)`` on ``leg``."""
    a, b = route[leg - 1], route[leg]
    psi_p = math.atan2(float(b[1] - a[1]), float(b[0] - a[0]))
    e = -(x - float(a[0])) * math.sin(psi_p) + (y - float(a[1])) * math.cos(psi_p)
    return psi_p, e, psi_p + math.atan(-e / lookahead)


def leg_passed(route: Array, leg: int, x: float, y: float) -> bool:
    """The end of ``leg`` (the leg from waypoint ``leg - 1`` to ``leg``) is passed along it at ``(x, y)``."""
    a, b = route[leg - 1], route[leg]
    dx, dy = float(b[0] - a[0]), float(b[1] - a[1])
    return (x - float(a[0])) * dx + (y - float(a[1])) * dy >= dx * dx + dy * dy


def on_line(eta: Array, nu: Array, speed: float, psi_p: float, e: float) -> bool:
    """Settled on the line of path angle ``psi_p`` at ``speed``: cross-track error below 0.5 m, heading error below
    0.5 deg, surge error below 0.05 m/s, sway below 0.05 m/s and yaw rate below 0.2 deg/s."""
    return (
        abs(e) < 0.5
        and abs(float(wrap_angle(float(eta[2]) - psi_p))) < math.radians(0.5)
        and abs(float(nu[0]) - speed) < 0.05
        and abs(float(nu[1])) < 0.05
        and abs(float(nu[2])) < math.radians(0.2)
    )


def reference_guided(
    rollout: ClosedLoopRollout,
    eta0: Array,
    nu0: Array,
    speed: float,
    route: Array,
    leg: int,
    lookahead: float,
    times: Array,
    dt: float,
    *,
    disturbance: DisturbanceEstimate | None = None,
) -> GuidedResult:
    """The closed loop under LOS guidance along ``route`` from ``eta0``, ``nu0``, sampled at ``times`` (s).

    Parameters
    ----------
    rollout
        The closed loop of the plant and its controller (eqs. 11-12) that carries the ship between samples.
    speed
        The commanded surge speed (m/s), held.
    route
        Waypoints ``[north, east]`` (m), ``(k, 2)``; ``leg`` is the active leg (from waypoint ``leg - 1`` to ``leg``).
    lookahead
        The LOS look-ahead distance ``Delta`` (m): the heading asked for is ``psi_p + atan(-e / Delta)`` (eq. 17).
    times
        Sample times (s) from now, ``times[0] == 0``, each interval a whole number of steps of ``dt``.
    dt
        Integration step (s).
    disturbance
        The environment as the prediction holds it (``None`` or calm: still water).

    From one sample to the next the LOS heading asked for at the position predicted half-way
    through the interval (linearly from the sample) is held, and the rollout integrates the
    interval.  Once the end of the active leg is passed the next leg is taken; past the end of
    the last leg (the goal) the path ends.  In calm water, once the ship is settled on the
    line (:func:`on_line`) the rest of the leg runs along the line at ``speed``.
    """
    # long: one loop over the sample intervals, the rollout of each and the settled run along the route
    calm = disturbance is None or disturbance.is_calm
    n = len(times)
    eta_out, nu_out = np.empty((n, 3)), np.empty((n, 3))
    e_k, n_k = np.asarray(eta0, dtype=float), np.asarray(nu0, dtype=float)
    speeds, ref = np.array([speed]), np.empty(1)
    last = len(route) - 1
    settled = False
    count = n
    for k in range(n):
        eta_out[k], nu_out[k] = e_k, n_k
        if k == n - 1:
            break
        x, y, psi = float(e_k[0]), float(e_k[1]), float(e_k[2])
        h = float(times[k + 1] - times[k])
        if leg_passed(route, leg, x, y):
            if leg == last:  # the goal: the path ends there
                count = k + 1
                break
            leg, settled = leg + 1, False
        psi_p, e, _ = los_at(route, leg, lookahead, x, y)
        u, v = float(n_k[0]), float(n_k[1])
        c, s = math.cos(psi), math.sin(psi)
        vx, vy = c * u - s * v, s * u + c * v
        psi_ref = los_at(route, leg, lookahead, x + 0.5 * h * vx, y + 0.5 * h * vy)[2]
        if not settled and calm:
            settled = on_line(e_k, n_k, speed, psi_p, e)
        if settled:  # on the line: along the route at the commanded speed
            cp, sp = math.cos(psi_p), math.sin(psi_p)
            e_k = np.array([x + speed * h * cp + e * sp, y + speed * h * sp - e * cp, psi_p])
            n_k = np.array([speed, 0.0, 0.0])
            continue
        ref[0] = psi_ref
        steps = max(1, int(round(h / dt)))
        if calm:
            res = rollout(e_k, n_k, speeds, ref, dt, 0.0, steps)
        else:
            res = rollout(e_k, n_k, speeds, ref, dt, 0.0, steps, disturbance=disturbance)
        e_k, n_k = res.eta[0], res.nu[0]
    return GuidedResult(eta_out[:count], nu_out[:count], count)


def guided(
    rollout: ClosedLoopRollout,
    eta0: Array,
    nu0: Array,
    speed: float,
    route: Array,
    leg: int,
    lookahead: float,
    times: Array,
    dt: float,
    *,
    disturbance: DisturbanceEstimate | None = None,
) -> GuidedResult:
    """:func:`reference_guided` on ``rollout``, computed by the rollout's own :meth:`GuidedRollout.guided` when it
    offers one."""
    if isinstance(rollout, GuidedRollout):
        return rollout.guided(eta0, nu0, speed, route, leg, lookahead, times, dt, disturbance=disturbance)
    return reference_guided(rollout, eta0, nu0, speed, route, leg, lookahead, times, dt, disturbance=disturbance)
