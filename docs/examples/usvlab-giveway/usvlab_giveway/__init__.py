"""A rule-based give-way policy: turn to starboard by a fixed angle while the path is at risk.

Risk is eq. (5) of the PVO paper evaluated on the guidance's command: the own ship sailing the
commanded speed and heading would come within ``d_min`` of an obstacle within ``t_max``.
While it would, the policy adds ``turn_deg`` to the commanded heading (a starboard alteration
large enough to be readily apparent, COLREG rule 8) and may slow down; it hands back to the
path once the command is free of risk.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import ClassVar

from pydantic import Field

import usvlab
from usvlab import Array, AvoidanceDecision, AvoidancePolicy, ComponentParams, GuidanceCommand, Obstacles
from usvlab.contract.cpa import collision_risk, cpa
from usvlab.contract.kinematics import course_velocity


class GiveWay(AvoidancePolicy):
    """Fixed starboard turn while the guidance's command is at risk (eq. 5)."""

    kind: ClassVar[str] = "giveway"
    modes: ClassVar[tuple[str, ...]] = ("path_following", "giving_way")
    passive_modes: ClassVar[frozenset[str]] = frozenset({"path_following"})

    class Params(ComponentParams):
        """Thresholds of eq. (5) and the manoeuvre."""

        d_min: float = Field(20.0, gt=0, description="safe distance, m")
        t_max: float = Field(50.0, gt=0, description="look-ahead time of the risk test, s")
        turn_deg: float = Field(35.0, gt=0, le=90, description="starboard alteration added to the commanded heading, deg")
        speed_factor: float = Field(1.0, gt=0, le=1, description="commanded speed multiplied by this while giving way")

    params: GiveWay.Params

    def at_risk(self, eta: Array, speed: float, heading: float, obstacles: Obstacles) -> bool:
        """Eq. (5) for the own ship at ``eta[:2]`` sailing ``speed`` (m/s) on ``heading`` (rad)."""
        v_own = course_velocity(speed, heading)  # (2,)
        t, d = cpa(eta[None, :2], v_own[None, :], obstacles.position, obstacles.velocity)  # (m,) each
        return bool(collision_risk(t, d, self.params.t_max, self.params.d_min).any())

    def decide(self, t: float, eta: Array, nu: Array, obstacles: Obstacles, command: GuidanceCommand) -> AvoidanceDecision:
        """``eta``, ``nu``: shape ``(3,)``; ``obstacles``: ``m`` vessels; ``command`` fields: shape ``(1,)``."""
        speed, heading = float(command.speed[0]), float(command.heading[0])
        if len(obstacles) == 0 or not self.at_risk(eta, speed, heading, obstacles):
            return self.passes_through(command)
        p = self.params
        return AvoidanceDecision(speed * p.speed_factor, heading + math.radians(p.turn_deg), "giving_way")


@usvlab.hookimpl
def usvlab_register_avoidance(register: Callable[[type[AvoidancePolicy]], None]) -> None:
    """Called once when usvlab builds its registry."""
    register(GiveWay)


__all__ = ["GiveWay"]
