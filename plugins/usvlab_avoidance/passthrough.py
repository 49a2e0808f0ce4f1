"""The ``none`` policy: always path following."""

from __future__ import annotations

from typing import ClassVar

from usvlab import Array, AvoidanceDecision, AvoidancePolicy, ComponentParams, GuidanceCommand, Obstacles


class NoAvoidance(AvoidancePolicy):
    """Pass the guidance's ``(u_d, psi_d)`` through unchanged; the mode is always ``path_following``."""

    kind: ClassVar[str] = "none"
    modes: ClassVar[tuple[str, ...]] = ("path_following",)
    passive_modes: ClassVar[frozenset[str]] = frozenset({"path_following"})

    class Params(ComponentParams):
        """No parameters."""

    def decide(self, t: float, eta: Array, nu: Array, obstacles: Obstacles, command: GuidanceCommand) -> AvoidanceDecision:
        """The guidance's command, whatever the traffic."""
        return self.passes_through(command)
