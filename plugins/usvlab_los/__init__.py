"""Line-of-sight path following, eqs. (17)-(18) of the paper.

Registered as the guidance law ``los``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field

import usvlab
from usvlab import Array, ComponentParams, GuidanceCommand, GuidanceLaw


class LOS(GuidanceLaw):
    """Lookahead-based LOS: ``psi_d = psi_p + atan(-e / Delta)`` (eq. 17).

    The active waypoint ``P_k`` switches to ``P_{k+1}`` once the ship is inside
    its acceptance circle of radius ``R`` (eq. 18), or, with
    ``switch_on_passing``, once it has passed the waypoint along the leg.  After the last waypoint,
    ``after_last="hold_course"`` keeps following the last leg's line,
    ``"stop"`` commands zero speed.
    """

    kind: ClassVar[str] = "los"

    class Params(ComponentParams):
        lookahead: float = Field(40.0, gt=0, description="look-ahead distance Delta, m (Table 2)")
        acceptance_radius: float = Field(10.0, gt=0, description="acceptance circle radius R, m (Table 2, eq. 18)")
        after_last: Literal["hold_course", "stop"] = Field(
            "hold_course", description="behaviour once the last waypoint is reached"
        )
        switch_on_passing: bool = Field(
            False,
            description="also switch when the ship passes the line through the waypoint normal to the leg "
            "(for routes sailed with detours; off by default: eq. 18 alone)",
        )

    params: LOS.Params

    def reset(self, route: Array, speed: float) -> None:
        """Start on the first leg."""
        self.route = np.asarray(route, dtype=float)
        self.speed = float(speed)
        self._k = 1
        self._finished = False

    @property
    def finished(self) -> bool:
        """The last waypoint has been reached."""
        return self._finished

    @property
    def active_leg(self) -> int:
        """Index of the waypoint steered to."""
        return self._k

    def update(self, t: float, eta: Array, nu: Array, dt: float) -> None:
        """Switch waypoints by eq. (18) (or by passing, if configured)."""
        if self._finished:
            return
        wp = self.route[self._k]
        dx, dy = float(wp[0]) - float(eta[0]), float(wp[1]) - float(eta[1])
        reached = dx * dx + dy * dy <= self.params.acceptance_radius**2
        if not reached and self.params.switch_on_passing:
            a = self.route[self._k - 1]
            leg = wp - a
            reached = float((eta[:2] - a) @ leg) >= float(leg @ leg)
        if reached:
            if self._k < len(self.route) - 1:
                self._k += 1
            else:
                self._finished = True

    def cross_track(self, eta: Array) -> tuple[float, Array]:
        """Path angle and signed cross-track error of the active leg for ``eta`` ``(n, 3)``."""
        return self._leg_error(eta[:, 0], eta[:, 1])

    def _leg_error(self, x: Any, y: Any) -> tuple[float, Any]:
        """Path angle of the active leg and the cross-track error of ``(x, y)``: plain floats or arrays."""
        a, b = self.route[self._k - 1], self.route[self._k]
        psi_p = math.atan2(b[1] - a[1], b[0] - a[0])
        return psi_p, -(x - a[0]) * math.sin(psi_p) + (y - a[1]) * math.cos(psi_p)

    def guide(self, t: float, eta: Array, nu: Array) -> GuidanceCommand:
        """Eq. (17) for every row of ``eta`` ``(n, 3)``."""
        stop = self._finished and self.params.after_last == "stop"
        if eta.shape[0] == 1:  # the engine's own step: plain floats (the same arithmetic as the batch path)
            psi_p, e1 = self._leg_error(float(eta[0, 0]), float(eta[0, 1]))
            heading = usvlab.wrap_angle(psi_p + math.atan(-e1 / self.params.lookahead))
            speed = np.array([0.0 if stop else self.speed])
            return GuidanceCommand(speed, np.array([heading]), np.zeros(1), np.array([e1]), np.array([psi_p]))
        psi_p, e = self.cross_track(eta)
        n = len(eta)
        course = psi_p + np.arctan(-e / self.params.lookahead)
        speed = np.full(n, 0.0 if stop else self.speed)
        return GuidanceCommand(speed, usvlab.wrap_angle(course) * np.ones(n), np.zeros(n), e, np.full(n, psi_p))


@usvlab.hookimpl
def usvlab_register_guidance(register: Callable[[type[GuidanceLaw]], None]) -> None:
    """Register ``los``."""
    register(LOS)


@usvlab.hookimpl
def usvlab_guidance_fleet(laws: Sequence[GuidanceLaw]) -> Any:
    """A batch of ``los`` laws for the native vector environment (``None`` unless every law is one)."""
    from .fleet import LOSFleet, takes

    if not laws or not all(takes(law) for law in laws):
        return None
    return LOSFleet([law for law in laws if isinstance(law, LOS)])
