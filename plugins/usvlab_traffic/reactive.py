"""Reactive traffic: every obstacle vessel runs a guidance, avoidance and control stack of its own.

This is the situation the PVO paper leaves to future work ("other obstacle vessels also have
the same collision avoidance function").  Each obstacle is a closed-loop vessel built by the
run's vessel factory (:attr:`usvlab.TrafficContext.make_vessel`: the same object, integrator and
checks as the own ship) from any registered components, ``pvo`` by default; it follows its
route (the obstacle's ``waypoints``, or a straight line along its initial heading) and treats
the own ship and the other obstacles as obstacles.  All vessels decide on the states at ``t``
and then move together to ``t + dt``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, ClassVar

import numpy as np
from pydantic import Field

from usvlab import Array, ComponentParams, Obstacles, TrafficModel, Vessel, VesselState
from usvlab.contract.kinematics import ned_velocity


def _choice(kind: str) -> Any:
    return Field(
        default_factory=lambda: {"kind": kind, "params": {}},
        description=f"{{kind, params}} of the obstacles' component (default {kind})",
    )


class ReactiveTraffic(TrafficModel):
    """Obstacles that avoid collisions themselves (see the module docstring)."""

    kind: ClassVar[str] = "reactive"
    uses_waypoints: ClassVar[bool] = True
    nested_components: ClassVar[dict[str, str]] = {
        "plant": "plant",
        "controller": "controller",
        "guidance": "guidance",
        "avoidance": "avoidance",
    }

    class Params(ComponentParams):
        """The obstacles' components and their default route length."""

        plant: dict[str, Any] = _choice("fossen3dof")
        controller: dict[str, Any] = _choice("pd")
        guidance: dict[str, Any] = _choice("los")
        avoidance: dict[str, Any] = _choice("pvo")
        route_length: float = Field(5000.0, gt=0, description="length of the straight route of an obstacle without waypoints, m")

    params: ReactiveTraffic.Params

    def reset(self, vessels: Sequence[VesselState], rng: np.random.Generator) -> None:
        """Build one closed-loop vessel per obstacle, each with a generator drawn from ``rng``."""
        p = self.params
        components = {"plant": p.plant, "controller": p.controller, "guidance": p.guidance, "avoidance": p.avoidance}
        self._names = tuple(v.name for v in vessels)
        self._length = np.array([v.length for v in vessels], dtype=float)
        self.vessels: list[Vessel] = []
        for v in vessels:
            start = np.asarray(v.position, dtype=float)
            route = (
                v.waypoints
                if v.waypoints is not None
                else np.array([start, start + p.route_length * np.array([np.cos(v.heading), np.sin(v.heading)])])
            )
            seed = int(rng.integers(2**63))
            self.vessels.append(self.context.make_vessel(v, route, v.speed if v.speed > 0 else 1.0, components, seed))

    def observe(self, t: float) -> Obstacles:
        """The vessels' present positions and velocities over ground."""
        pos = np.array([v.eta[:2] for v in self.vessels]).reshape(-1, 2)
        vel = np.array([v.velocity for v in self.vessels]).reshape(-1, 2)
        return Obstacles(self._names, pos, vel, self._length)

    def advance(self, t: float, dt: float, own_eta: Array, own_nu: Array) -> None:
        """Every vessel decides on the states at ``t`` (own ship included), then all move to ``t + dt``."""
        snap = self.observe(t)
        own_v = ned_velocity(own_eta, own_nu)
        for j, vessel in enumerate(self.vessels):
            others = [i for i in range(len(self.vessels)) if i != j]
            seen = Obstacles(
                ("own", *(self._names[i] for i in others)),
                np.vstack([own_eta[None, :2], snap.position[others]]),
                np.vstack([own_v[None, :], snap.velocity[others]]),
                np.concatenate([[self.context.own_length], self._length[others]]),
            )
            vessel.decide(t, seen)
        for vessel in self.vessels:
            vessel.advance(t)

    @property
    def modes(self) -> dict[str, str]:
        """The avoidance mode of every obstacle after the last step."""
        return {n: v.mode for n, v in zip(self._names, self.vessels)}
