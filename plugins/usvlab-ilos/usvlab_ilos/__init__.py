"""Integral LOS guidance as a third-party usvlab plugin.

Børhaug, E., Pavlov, A., Pettersen, K. Y. (2008). Integral LOS control for
path following of underactuated marine surface vessels in the presence of
constant ocean currents. 47th IEEE Conference on Decision and Control.

    psi_d = psi_p - atan((e + sigma * e_i) / Delta)
    d/dt e_i = Delta * e / (Delta^2 + (e + sigma * e_i)^2)

The integral state removes the steady cross-track offset a constant
disturbance (current, or unmodelled sway drift) leaves under plain LOS.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import ClassVar

import numpy as np
from pydantic import Field

import usvlab
from usvlab import Array, GuidanceCommand, GuidanceLaw
from usvlab_los import LOS


class IntegralLOS(LOS):
    """Integral LOS on the same waypoint logic (acceptance circles) as ``los``."""

    kind: ClassVar[str] = "ilos"

    class Params(LOS.Params):
        """Those of ``los`` plus the integral gain."""

        integral_gain: float = Field(0.5, ge=0, description="sigma, dimensionless; 0 recovers plain LOS")

    params: IntegralLOS.Params

    def reset(self, route: Array, speed: float) -> None:
        """Start on the first leg with a zero integral."""
        super().reset(route, speed)
        self._ei = 0.0

    def update(self, t: float, eta: Array, nu: Array, dt: float) -> None:
        """Switch waypoints as ``los`` does and integrate the cross-track error."""
        leg = self.active_leg
        super().update(t, eta, nu, dt)
        if self.active_leg != leg:
            self._ei = 0.0  # a new leg starts without the old leg's integral
        _, e = self.cross_track(eta[None, :])
        d = self.params.lookahead
        self._ei += dt * d * e[0] / (d * d + (e[0] + self.params.integral_gain * self._ei) ** 2)

    def guide(self, t: float, eta: Array, nu: Array) -> GuidanceCommand:
        """ILOS heading for every row of ``eta`` ``(n, 3)``."""
        cmd = super().guide(t, eta, nu)
        psi_p, e = self.cross_track(eta)
        course = psi_p - np.arctan((e + self.params.integral_gain * self._ei) / self.params.lookahead)
        return GuidanceCommand(cmd.speed, usvlab.wrap_angle(course) * np.ones(len(eta)), cmd.yaw_rate, e, cmd.path_angle)


@usvlab.hookimpl
def usvlab_register_guidance(register: Callable[[type[GuidanceLaw]], None]) -> None:
    """Register ``ilos``."""
    register(IntegralLOS)
