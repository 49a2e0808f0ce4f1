"""Obstacle traffic.

* ``constant_velocity``: eq. (13) of the paper.
* ``reactive``: every obstacle runs its own guidance, avoidance and control stack.
"""

from __future__ import annotations

from typing import ClassVar

import numpy as np

import usvlab
from usvlab import ComponentParams, Obstacles, TrafficModel
from usvlab.kinematics import course_velocity


class ConstantVelocity(TrafficModel):
    """Every obstacle keeps its initial course and speed: ``P(t) = P(0) + v t`` (eq. 13).

    Positions are evaluated in closed form, so there is no integration drift.
    """

    name: ClassVar[str] = "constant_velocity"

    class Params(ComponentParams):
        pass

    def reset(self, obstacles, rng):
        self._names = tuple(o.name for o in obstacles)
        self._p0 = np.array([o.position for o in obstacles], dtype=float).reshape(-1, 2)
        self._v = course_velocity([o.speed for o in obstacles], [o.course for o in obstacles]).reshape(-1, 2)
        self._length = np.array([o.length for o in obstacles], dtype=float)

    def observe(self, t):
        return Obstacles(self._names, self._p0 + self._v * t, self._v.copy(), self._length)


@usvlab.hookimpl
def usvlab_register_traffic(register):
    from .reactive import ReactiveTraffic

    register(ConstantVelocity)
    register(ReactiveTraffic)
