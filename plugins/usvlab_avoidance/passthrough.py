"""The ``none`` policy: always path following."""

from __future__ import annotations

from typing import ClassVar

from usvlab import AvoidanceDecision, AvoidancePolicy, ComponentParams


class NoAvoidance(AvoidancePolicy):
    """Pass the guidance's ``(u_d, psi_d)`` through unchanged; the mode is always ``path_following``."""

    name: ClassVar[str] = "none"
    modes: ClassVar[tuple[str, ...]] = ("path_following",)

    class Params(ComponentParams):
        pass

    def decide(self, t, eta, nu, obstacles, command):
        return AvoidanceDecision(float(command.speed[0]), float(command.course[0]), "path_following", float(command.yaw_rate[0]))
