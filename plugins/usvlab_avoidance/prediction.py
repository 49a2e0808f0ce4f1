"""How a candidate's manoeuvre is predicted: linearly (``vo``, eq. 13) or in closed loop (``pvo``, eqs. 11-12).

Both answer, for candidate speeds and courses ``(n,)`` from the present state ``eta``, ``nu``
(``(3,)`` each), the time ``t_i`` (s) at which the manoeuvre is accomplished and the own ship's
NED position (m) and velocity (m/s) then (:data:`usvlab_avoidance.screening.Prediction`).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from usvlab import Array, ClosedLoopRollout
from usvlab.contract.environment import DisturbanceEstimate
from usvlab.contract.kinematics import body_to_ned, course_velocity, wrap_angle
from usvlab.contract.rollout import guided, leg_passed, los_at, on_line

from .screening import GuidancePath, Prediction


def linear_prediction(
    eta: Array, nu: Array, speeds: Array, courses: Array, disturbance: DisturbanceEstimate | None = None
) -> Prediction:
    """Eq. (13): each candidate velocity taken at once from the present position, ``t_i = 0``; in a known
    current the candidate's velocity through the water plus the current."""
    n = len(speeds)
    velocity = course_velocity(speeds, courses)
    if disturbance is not None:
        velocity = disturbance.ground_velocity(velocity)
    return np.zeros(n), np.repeat(np.asarray(eta[:2], dtype=float)[None, :], n, axis=0), velocity


@dataclass(frozen=True)
class ClosedLoopPrediction:
    """Eqs. (11)-(12), Fig. 7: the controller on the plant rolled forward until the course change is accomplished
    (for a change of speed alone, with a speed tolerance, the speed change).

    Attributes
    ----------
    rollout
        The context's closed-loop rollout (compiled, or the vectorised reference).
    step
        Integration step of the prediction (s).
    tolerance
        The course change is accomplished below this heading error (rad).
    max_steps
        Longest prediction, in steps of ``step``.
    candidate_velocity
        After ``t_i`` take the candidate's velocity instead of the predicted one.
    speed_tolerance
        A candidate whose heading change is accomplished at once (it keeps the present heading) changes its
        speed alone: it is rolled on until its surge speed error is below this (m/s), within ``max_steps``;
        ``inf``: accomplished at once, at the present speed (the paper's criterion).
    """

    rollout: ClosedLoopRollout
    step: float
    tolerance: float
    max_steps: int
    candidate_velocity: bool
    speed_tolerance: float = math.inf

    def speed_alone(self, t_i: Array, nu: Array, speeds: Array) -> np.ndarray:
        """The indices of the candidates that change their speed alone (by at least ``speed_tolerance``): those whose
        heading change the paper's criterion accomplishes at once (``t_i`` 0), from the surge speed ``nu[0]`` (m/s,
        through the water)."""
        return np.nonzero((t_i == 0.0) & (np.abs(speeds - float(nu[0])) >= self.speed_tolerance))[0]

    def rolled_on(self, heading: float, t_i: Array, courses: Array) -> np.ndarray:
        """The indices of the candidates whose prediction (``t_i``, s) this rolled on to a settled speed: those
        accomplished later than at once on the present ``heading`` (rad), the heading's criterion met from the start
        (:meth:`speed_alone`); none without a speed tolerance."""
        if self.speed_tolerance == math.inf:
            return np.zeros(0, dtype=np.intp)
        return np.nonzero((t_i > 0.0) & (np.abs(wrap_angle(courses - heading)) < self.tolerance))[0]

    @classmethod
    def of(
        cls,
        rollout: ClosedLoopRollout,
        step: float,
        tolerance_deg: float,
        cap: float,
        candidate_velocity: bool,
        speed_tolerance: float | None = None,
    ) -> ClosedLoopPrediction:
        """The prediction with a step ``step`` (s), a tolerance in degrees, a cap ``cap`` (s) and a speed tolerance
        (m/s, ``None``: none)."""
        return cls(
            rollout,
            step,
            math.radians(tolerance_deg),
            int(math.ceil(cap / step - 1e-9)),
            candidate_velocity,
            math.inf if speed_tolerance is None else float(speed_tolerance),
        )

    def __call__(
        self,
        eta: Array,
        nu: Array,
        speeds: Array,
        courses: Array,
        disturbance: DisturbanceEstimate | None = None,
        settle_speed: bool = True,
    ) -> Prediction:
        """The predicted state of every candidate when its heading change is accomplished.

        ``nu`` is relative to the water; in a ``disturbance`` the rollout integrates its force and
        current, and the velocity after ``t_i`` is over ground (the current added).  ``settle_speed=False``:
        the paper's criterion for every candidate, whatever ``speed_tolerance``.

        Raises
        ------
        FloatingPointError
            If the prediction diverged (a non-finite predicted state).
        """
        return self._predict(eta, nu, speeds, courses, disturbance, settle_speed, False)[0]

    def paired(
        self, eta: Array, nu: Array, speeds: Array, courses: Array, disturbance: DisturbanceEstimate | None = None
    ) -> tuple[Prediction, Prediction]:
        """The prediction of :meth:`__call__` and, from the same rollouts, the paper's criterion's
        (``settle_speed=False``); the same object twice where no candidate changes its speed alone."""
        settled, at_once = self._predict(eta, nu, speeds, courses, disturbance, True, True)
        return settled, settled if at_once is None else at_once

    def _predict(
        self,
        eta: Array,
        nu: Array,
        speeds: Array,
        courses: Array,
        disturbance: DisturbanceEstimate | None,
        settle_speed: bool,
        paired: bool,
    ) -> tuple[Prediction, Prediction | None]:
        """The prediction and, if ``paired`` and some candidate changes its speed alone, the paper's criterion's."""
        if disturbance is None or disturbance.is_calm:
            res = self.rollout(eta, nu, speeds, courses, self.step, self.tolerance, self.max_steps)
        else:
            res = self.rollout(eta, nu, speeds, courses, self.step, self.tolerance, self.max_steps, disturbance=disturbance)
        t_i, eta_i, nu_i = res.t, res.eta, res.nu
        self._check(eta_i, nu_i)
        if settle_speed and self.speed_tolerance < math.inf:
            # the candidates that keep the present heading change their speed alone: on until the speed settles
            alone = self.speed_alone(t_i, nu, speeds)
            if len(alone):
                sub = self.rollout(
                    eta,
                    nu,
                    speeds[alone],
                    courses[alone],
                    self.step,
                    self.tolerance,
                    self.max_steps,
                    disturbance=None if disturbance is None or disturbance.is_calm else disturbance,
                    speed_tolerance=self.speed_tolerance,
                )
                at_once = self._state(t_i, eta_i, nu_i, speeds, courses, disturbance) if paired else None
                t_i, eta_i, nu_i = np.array(t_i), np.array(eta_i), np.array(nu_i)
                t_i[alone], eta_i[alone], nu_i[alone] = sub.t, sub.eta, sub.nu
                self._check(eta_i, nu_i)
                return self._state(t_i, eta_i, nu_i, speeds, courses, disturbance), at_once
        return self._state(t_i, eta_i, nu_i, speeds, courses, disturbance), None

    @staticmethod
    def _check(eta_i: Array, nu_i: Array) -> None:
        if not math.isfinite(float(np.add.reduce(eta_i, axis=None)) + float(np.add.reduce(nu_i, axis=None))):
            raise FloatingPointError(
                "the closed-loop prediction diverged (non-finite predicted state): "
                "the controller gains or the plant make the loop unstable"
            )

    def _state(
        self, t_i: Array, eta_i: Array, nu_i: Array, speeds: Array, courses: Array, disturbance: DisturbanceEstimate | None
    ) -> Prediction:
        """``t_i``, the position and the velocity after ``t_i`` (over ground in a ``disturbance``)."""
        vel = course_velocity(speeds, courses) if self.candidate_velocity else body_to_ned(eta_i[:, 2], nu_i)[:, :2]
        if disturbance is not None:
            vel = disturbance.ground_velocity(vel)
        return t_i, eta_i[:, :2], vel


@dataclass(frozen=True)
class LOSGuidancePrediction:
    """The path-following command predicted as the law it comes from: LOS towards the route (eq. 17).

    The avoidance policy is not given the guidance law, only the route (its context) and each
    command (speed, heading, path angle and cross-track error of the active leg).  This predicts
    the published law: ``psi_d = psi_p + atan(-e / Delta)`` on the active leg, with the look-ahead
    distance ``Delta`` a parameter of the policy (``guidance_lookahead``, by default the paper's 40
    m; the scenario's own is not visible to the policy), the next leg taken once the present
    one's end is passed, the speed the command's.
    The controller on the plant is rolled forward (the context's closed-loop rollout) with the
    LOS heading of the predicted position held for ``segment`` seconds at a time, until the goal
    (the last waypoint, passed along the last leg: the path ends there, what the ship does at
    its goal is not the law's); once the predicted ship is on the line (cross-track error,
    heading, sway and yaw rate settled) the rest of the path runs along the route at the
    command's speed.  A ship on the line already, or beyond its goal, gets no path (``None``): the
    command's constant course is the law's path.

    The prediction is only made for a command the law explains: its leg is one of the route's (the
    path angle and the cross-track error agree), and its heading is the law's at the present
    position within ``agreement`` (rad).  Otherwise (another guidance law, another look-ahead
    distance) :meth:`__call__` answers ``None`` and the caller keeps its constant-course prediction.

    Attributes
    ----------
    rollout
        The context's closed-loop rollout.
    route
        The waypoints ``[north, east]`` (m), ``(k, 2)``.
    lookahead
        The assumed look-ahead distance ``Delta`` (m).
    step
        Integration step of the rollout (s).
    segment
        How long one LOS heading is held in the prediction (s).
    agreement
        Largest difference (rad) between the command's heading and the law's at the present position.
    """

    rollout: ClosedLoopRollout
    route: Array
    lookahead: float
    step: float
    segment: float
    agreement: float = math.radians(2.0)

    def leg_of(self, eta: Array, path_angle: float, cross_track: float) -> int | None:
        """Index ``j`` (the leg from waypoint ``j - 1`` to ``j``) the command steers along, ``None`` if none agrees."""
        best, best_err = None, 1.0
        for j in range(1, len(self.route)):
            a, b = self.route[j - 1], self.route[j]
            psi_p = math.atan2(float(b[1] - a[1]), float(b[0] - a[0]))
            if abs(wrap_angle(psi_p - path_angle)) > 1e-6:
                continue
            e = -(float(eta[0]) - float(a[0])) * math.sin(psi_p) + (float(eta[1]) - float(a[1])) * math.cos(psi_p)
            if abs(e - cross_track) < best_err:
                best, best_err = j, abs(e - cross_track)
        return best

    def _times(self, horizon: float) -> Array:
        """The sample times (s) of a path over ``horizon`` (:func:`path_times`)."""
        return path_times(self.segment, self.step, round(horizon, 6))

    def __call__(
        self,
        eta: Array,
        nu: Array,
        speed: float,
        heading: float,
        path_angle: float,
        cross_track: float,
        horizon: float,
        disturbance: DisturbanceEstimate | None = None,
    ) -> GuidancePath | None:
        """The path over ``horizon`` (s) from the state ``eta``, ``nu`` (``nu`` through the water) under the command
        ``speed`` (m/s), ``heading`` (rad) of the leg of ``path_angle`` (rad) at ``cross_track`` (m); ``None`` if the
        law does not explain the command."""
        leg = self.leg_of(eta, path_angle, cross_track)
        if leg is None:
            return None
        psi_p, e, psi_los = los_at(self.route, leg, self.lookahead, float(eta[0]), float(eta[1]))
        if abs(wrap_angle(psi_los - heading)) > self.agreement:
            return None
        last = len(self.route) - 1
        if leg == last and leg_passed(self.route, leg, float(eta[0]), float(eta[1])):
            return None  # beyond the goal: what the law does there is the command's constant course
        calm = disturbance is None or disturbance.is_calm
        if calm and on_line(eta, nu, speed, psi_p, e):
            return None  # on the line already: the constant course is the law's path
        t = self._times(horizon)
        res = guided(
            self.rollout, eta, nu, speed, self.route, leg, self.lookahead, t, self.step, disturbance=None if calm else disturbance
        )
        n = res.count
        t, pos, hdg = t[:n], res.eta[:, :2], res.eta[:, 2]
        vel = body_to_ned(hdg, res.nu)[:, :2]
        if not np.isfinite(pos).all():
            raise FloatingPointError("the closed-loop prediction of the guidance diverged (non-finite predicted state)")
        if not calm:
            assert disturbance is not None
            vel = disturbance.ground_velocity(vel)
        return GuidancePath(t, pos, vel, hdg)


@functools.lru_cache(maxsize=256)
def path_times(segment: float, step: float, horizon: float) -> Array:
    """The sample times (s) of a guidance path over ``horizon``: every ``segment`` for the first 20 s, every two
    segments to 40 s, every four beyond (the LOS heading changes fastest in the first turn); each a whole number of
    rollout steps of ``step`` (s).  Read only (shared between calls)."""
    out, t = [0.0], 0.0
    while t < horizon - 1e-9:
        h = segment * (1 if t < 20.0 else 2 if t < 40.0 else 4)
        h = max(1, round(h / step)) * step
        t = t + h
        out.append(t)
    times = np.asarray(out)
    times.setflags(write=False)
    return times
