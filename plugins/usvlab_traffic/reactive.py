"""Reactive traffic: every obstacle vessel runs a guidance, avoidance and control stack of its own.

This is the situation the PVO paper leaves to future work ("other obstacle
vessels also have the same collision avoidance function").  Each obstacle is
a vessel with its own plant, controller, guidance law and avoidance policy
(any registered components, ``pvo`` by default); it follows its route (the
obstacle's ``waypoints``, or a straight line along its initial course) and
treats the own ship and the other obstacles as obstacles.  All vessels
decide on the states at ``t`` and then move together to ``t + dt``.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from pydantic import Field

from usvlab import ComponentParams, Obstacles, TrafficModel
from usvlab.kinematics import body_to_ned, wrap_angle


def _spec(kind: str) -> Any:
    return Field(default_factory=lambda: {"kind": kind, "params": {}}, description=f"{{kind, params}} of the obstacles' component (default {kind})")


class ReactiveTraffic(TrafficModel):
    """Obstacles that avoid collisions themselves (see the module docstring)."""

    name: ClassVar[str] = "reactive"
    nested_components: ClassVar[dict[str, str]] = {
        "plant": "plant", "controller": "controller", "guidance": "guidance", "avoidance": "avoidance",
    }

    class Params(ComponentParams):
        plant: dict[str, Any] = _spec("fossen3dof")
        controller: dict[str, Any] = _spec("pd")
        guidance: dict[str, Any] = _spec("los")
        avoidance: dict[str, Any] = _spec("pvo")
        route_length: float = Field(5000.0, gt=0, description="length of the straight route of an obstacle without waypoints, m")

    def reset(self, obstacles, rng):
        from usvlab.engine import avoidance_context
        from usvlab.integrators import INTEGRATORS

        ctx, p = self.context, self.params
        reg = ctx.registry
        self._names = tuple(o.name for o in obstacles)
        self._length = np.array([o.length for o in obstacles], dtype=float)
        self._integrate = INTEGRATORS[ctx.integrator]
        self.agents = []
        for o in obstacles:
            plant = reg.make("plant", p.plant["kind"], p.plant["params"])
            ctl = reg.make("controller", p.controller["kind"], p.controller["params"])
            ctl.bind(plant)
            guide = reg.make("guidance", p.guidance["kind"], p.guidance["params"])
            start = np.array(o.position, dtype=float)
            route = np.asarray(o.waypoints, dtype=float) if o.waypoints else np.array(
                [start, start + p.route_length * np.array([np.cos(o.course), np.sin(o.course)])])
            guide.reset(route, float(o.speed) if o.speed > 0 else 1.0)
            policy = reg.make("avoidance", p.avoidance["kind"], p.avoidance["params"])
            policy.reset(avoidance_context(reg, plant, ctl, ctx.integrator, ctx.dt, o.length,
                                           np.random.default_rng(rng.integers(2**63))))
            eta = np.array([[start[0], start[1], wrap_angle(o.course)]])
            nu = np.array([[o.speed, 0.0, 0.0]])
            self.agents.append({"plant": plant, "controller": ctl, "guidance": guide, "policy": policy,
                                "eta": eta, "nu": nu, "mode": "path_following"})

    def _velocities(self) -> np.ndarray:
        if not self.agents:
            return np.zeros((0, 2))
        eta = np.vstack([a["eta"] for a in self.agents])
        nu = np.vstack([a["nu"] for a in self.agents])
        return body_to_ned(eta[:, 2], nu)[:, :2]

    def observe(self, t):
        pos = np.array([a["eta"][0, :2] for a in self.agents]).reshape(-1, 2)
        return Obstacles(self._names, pos, self._velocities(), self._length)

    def advance(self, t, dt, own_eta, own_nu):
        snap = self.observe(t)
        own_v = body_to_ned(np.array([own_eta[2]]), own_nu[None, :])[0, :2]
        decisions = []
        for j, a in enumerate(self.agents):
            others = [i for i in range(len(self.agents)) if i != j]
            seen = Obstacles(
                ("own", *(self._names[i] for i in others)),
                np.vstack([own_eta[None, :2], snap.position[others]]),
                np.vstack([own_v[None, :], snap.velocity[others]]),
                np.concatenate([[self.context.own_length], self._length[others]]),
            )
            a["guidance"].update(t, a["eta"][0], a["nu"][0], dt)
            cmd = a["guidance"].guide(t, a["eta"], a["nu"])
            decisions.append(a["policy"].decide(t, a["eta"][0], a["nu"][0], seen, cmd))
        for a, d in zip(self.agents, decisions):
            a["mode"] = d.mode
            tau = a["controller"].control(a["eta"], a["nu"], np.array([d.speed]), np.array([wrap_angle(d.course)]),
                                          np.array([d.yaw_rate]))
            eta, nu = self._integrate(a["plant"], a["eta"], a["nu"], tau, dt)
            eta[0, 2] = wrap_angle(eta[0, 2])
            a["eta"], a["nu"] = eta, nu

    @property
    def modes(self) -> dict[str, str]:
        """The avoidance mode of every obstacle after the last step."""
        return {n: a["mode"] for n, a in zip(self._names, self.agents)}
