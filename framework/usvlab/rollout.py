"""Closed-loop prediction of the own ship for many reference candidates (eqs. 11-12, Fig. 7).

For every candidate ``(u_i, psi_j)`` the configured controller drives the
configured plant from the present state, with the candidate as constant
reference, until the course change is accomplished (heading error below
``tolerance``) or ``cap`` seconds have passed.  The result is the time
``t_i`` and the state at that time, per candidate.

:func:`reference_rollout` does this through the plant's and controller's
batch interfaces with the engine's integrator (any plant, any controller).
A plugin may offer a compiled equivalent for a specific plant/controller
pair through the ``usvlab_closed_loop_rollout`` hook; it must return the same
result (the tests check the built-in one against this reference).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Protocol

import numpy as np

from .components import Array, Controller
from .kinematics import wrap_angle


@dataclass(frozen=True)
class RolloutResult:
    """Predicted state per candidate at the end of its manoeuvre.

    Attributes
    ----------
    t
        ``t_i`` (s), shape ``(n,)``.
    eta, nu
        States at ``t_i``, shape ``(n, 3)``.
    steps
        Integration steps taken, summed over candidates (candidate-steps).
    """

    t: Array
    eta: Array
    nu: Array
    steps: int


class ClosedLoopRollout(Protocol):
    """What the ``usvlab_closed_loop_rollout`` hook returns."""

    def __call__(
        self, eta0: Array, nu0: Array, speeds: Array, courses: Array, dt: float, tolerance: float, max_steps: int
    ) -> RolloutResult: ...


def reference_rollout(
    controller: Controller,
    step: Callable[[Array, Array, Array], tuple[Array, Array]],
    eta0: Array,
    nu0: Array,
    speeds: Array,
    courses: Array,
    dt: float,
    tolerance: float,
    max_steps: int,
) -> RolloutResult:
    """Vectorised closed-loop rollout through the component batch interfaces.

    Parameters
    ----------
    controller
        Bound controller (``controller.plant`` is the plant being predicted).
    step
        ``step(eta, nu, tau) -> (eta, nu)``: one period of the engine's integrator.
    eta0, nu0
        Present state, shape ``(3,)``.
    speeds, courses
        Candidate references ``(n,)`` (m/s, rad).
    dt
        Prediction step (s).
    tolerance
        Heading error (rad) at which the course change counts as accomplished.
    max_steps
        Cap on the number of steps per candidate.
    """
    n = len(speeds)
    eta = np.tile(np.asarray(eta0, dtype=float), (n, 1))
    nu = np.tile(np.asarray(nu0, dtype=float), (n, 1))
    t = np.zeros(n)
    active = np.nonzero(np.abs(wrap_angle(courses - eta[:, 2])) >= tolerance)[0]
    steps = 0
    zeros = np.zeros(n)
    for k in range(1, max_steps + 1):
        if len(active) == 0:
            break
        tau = controller.control(eta[active], nu[active], speeds[active], courses[active], zeros[active])
        e1, n1 = step(eta[active], nu[active], tau)
        eta[active], nu[active] = e1, n1
        steps += len(active)
        t[active] = k * dt
        active = active[np.abs(wrap_angle(courses[active] - e1[:, 2])) >= tolerance]
    return RolloutResult(t, eta, nu, steps)
