"""Obstacle traffic.

* ``constant_velocity``: eq. (13) of the paper.
* ``reactive``: every obstacle runs its own guidance, avoidance and control stack.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import ClassVar

import numpy as np

import usvlab
from usvlab import ComponentParams, Obstacles, TrafficModel, VesselState
from usvlab.contract.kinematics import course_velocity

from .reactive import ReactiveTraffic

__all__ = ["ConstantVelocity", "ReactiveTraffic"]


class ConstantVelocity(TrafficModel):
    """Every obstacle keeps its initial course and speed: ``P(t) = P(0) + v t`` (eq. 13).

    Positions are evaluated in closed form, so there is no integration drift.
    """

    kind: ClassVar[str] = "constant_velocity"

    class Params(ComponentParams):
        """No parameters."""

    def reset(self, vessels: Sequence[VesselState], rng: np.random.Generator) -> None:
        """Take the initial positions and velocities (heading = course over ground at the start)."""
        self._names = tuple(v.name for v in vessels)
        self._p0 = np.array([v.position for v in vessels], dtype=float).reshape(-1, 2)
        self._v = course_velocity([v.speed for v in vessels], [v.heading for v in vessels]).reshape(-1, 2)
        self._length = np.array([v.length for v in vessels], dtype=float)

    def observe(self, t: float) -> Obstacles:
        """Positions at ``t`` in closed form."""
        return Obstacles(self._names, self._p0 + self._v * t, self._v.copy(), self._length)


@usvlab.hookimpl
def usvlab_register_traffic(register: Callable[[type[TrafficModel]], None]) -> None:
    """Register ``constant_velocity`` and ``reactive``."""
    register(ConstantVelocity)
    register(ReactiveTraffic)
