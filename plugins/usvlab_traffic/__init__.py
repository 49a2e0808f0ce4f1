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


class ConstantVelocityFleet:
    """``n`` ``constant_velocity`` models observed as one batch (:class:`usvlab.contract.components.TrafficFleet`):
    row ``i`` is ``P(0) + v t`` of model ``i``, padded to the most obstacles of any row."""

    def __init__(self, models: Sequence[ConstantVelocity]) -> None:
        self.p0 = np.zeros((len(models), max(len(m._names) for m in models), 2))
        self.v = np.zeros_like(self.p0)
        self.count = np.zeros(len(models), dtype=np.int64)
        for i, m in enumerate(models):
            self.replace(i, m)

    def replace(self, row: int, model: TrafficModel) -> bool:
        """Row ``row`` starts again with ``model``; ``False`` unless it is a ``constant_velocity``."""
        if type(model) is not ConstantVelocity:
            return False
        m = len(model._names)
        if m > self.p0.shape[1]:
            grow = np.zeros((len(self.p0), m - self.p0.shape[1], 2))
            self.p0, self.v = np.concatenate([self.p0, grow], axis=1), np.concatenate([self.v, grow], axis=1)
        self.p0[row], self.v[row] = 0.0, 0.0
        self.p0[row, :m], self.v[row, :m] = model._p0, model._v
        self.count[row] = m
        return True

    def observe(self, t: np.ndarray, rows: np.ndarray, position: np.ndarray, velocity: np.ndarray) -> None:
        """Every row's obstacles at its time, into the first slots of ``position`` and ``velocity``."""
        m = min(self.p0.shape[1], position.shape[1])
        here = rows[:, None, None]
        position[:, :m] = np.where(here, self.p0[:, :m] + self.v[:, :m] * t[:, None, None], position[:, :m])
        velocity[:, :m] = np.where(here, self.v[:, :m], velocity[:, :m])


@usvlab.hookimpl
def usvlab_traffic_fleet(models: Sequence[TrafficModel]) -> ConstantVelocityFleet | None:
    """A batch of ``constant_velocity`` models for the native vector environment (``None`` unless every model is one)."""
    if not models or not all(type(m) is ConstantVelocity for m in models):
        return None
    return ConstantVelocityFleet([m for m in models if isinstance(m, ConstantVelocity)])


@usvlab.hookimpl
def usvlab_register_traffic(register: Callable[[type[TrafficModel]], None]) -> None:
    """Register ``constant_velocity`` and ``reactive``."""
    register(ConstantVelocity)
    register(ReactiveTraffic)
