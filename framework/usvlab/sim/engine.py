"""The fixed-step simulation loop.

Per step ``k`` at ``t = k T``: the traffic is observed, the own ship decides (guidance ->
avoidance -> controller, :meth:`usvlab.sim.vessel.ClosedLoopVessel.decide`), the step is
recorded, reactive traffic advances, and the own ship's plant is integrated.  Deterministic
for a given scenario (all randomness comes from a generator seeded with ``scenario.seed``).

Components see the run's arrays read-only (:mod:`usvlab.sim.vessel`): the traffic model gets the
own ship's state as read-only views, the policy the obstacles as read-only views of what the
traffic model returned, and the engine records its own, unchanged, arrays.  A component that
writes into one stops the run with a :class:`usvlab.SimulationError` naming it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from ..contract.components import Obstacles, TrafficContext, TrafficModel, VesselState
from ..contract.errors import SimulationError
from ..contract.kinematics import wrap_angle
from ..contract.trajectory import obstacle_column
from .config import Scenario
from .registry import Registry
from .vessel import TRAFFIC_INPUTS, ClosedLoopVessel, RunSettings, build_vessel, call, vessel_factory

OWN_COLUMNS = ("x", "y", "psi", "u", "v", "r")
OBSTACLE_FIELDS = ("x", "y", "course", "speed", "distance")
VESSEL_FAMILIES = ("plant", "guidance", "avoidance", "controller")


class Recorder:
    """Per-step rows appended as plain tuples; :meth:`record` adds one step, :meth:`frame` returns the table.

    Memory grows with the steps actually run (a run stopped early costs no more than it ran).
    """

    SCALARS = ("t", "u_d", "psi_d", "r_d", "guidance_u_d", "guidance_psi_d", "cross_track_error")
    FLOATS = (*SCALARS, *OWN_COLUMNS, "tau_u", "tau_v", "tau_r")

    def __init__(self, obstacle_names: tuple[str, ...]) -> None:
        self.names = obstacle_names
        self.rows: list[tuple[float, ...]] = []
        self.flags: list[tuple[int, bool, bool, bool]] = []  # waypoint, goal reached, avoiding, searched
        self.modes: list[str] = []
        self.targets: list[str] = []
        self.positions: list[list[list[float]]] = []  # per step (m, 2), copied: a model may reuse its arrays
        self.velocities: list[list[list[float]]] = []

    @property
    def n(self) -> int:
        """Steps recorded."""
        return len(self.rows)

    def record(self, t: float, vessel: ClosedLoopVessel, obstacles: Obstacles) -> None:
        """Append the step just decided by ``vessel`` at ``t`` (s), with the traffic it saw."""
        cmd, decision = vessel.command, vessel.decision
        assert cmd is not None and decision is not None  # decide() ran
        self.rows.append(
            (
                t,
                decision.speed,
                wrap_angle(decision.heading),
                decision.yaw_rate,
                float(cmd.speed[0]),
                float(cmd.heading[0]),
                float(cmd.cross_track_error[0]),
                *vessel.eta.tolist(),
                *vessel.nu.tolist(),
                *vessel.tau[0].tolist(),
            )
        )
        self.flags.append((vessel.guidance.active_leg, vessel.guidance.finished, vessel.avoiding, decision.searched))
        self.modes.append(decision.mode)
        self.targets.append(decision.target or "")
        if self.names:
            self.positions.append(obstacles.position.tolist())
            self.velocities.append(obstacles.velocity.tolist())

    def frame(self, mode_categories: tuple[str, ...]) -> pd.DataFrame:
        """The rows recorded as the trajectory table (layout in the documentation)."""
        n = self.n
        data = np.array(self.rows, dtype=float).reshape(n, len(self.FLOATS))
        flags = np.array(self.flags, dtype=np.int64).reshape(n, 4)
        cols: dict[str, Any] = {c: data[:, i] for i, c in enumerate(self.FLOATS)}
        cats = list(dict.fromkeys([*mode_categories, *self.modes]))
        cols["mode"] = pd.Categorical(self.modes, categories=cats)
        cols["avoiding"] = flags[:, 2].astype(bool)
        cols["searched"] = flags[:, 3].astype(bool)
        cols["avoidance_target"] = pd.Categorical(self.targets)
        cols["waypoint"] = flags[:, 0].astype(np.int32)
        cols["goal_reached"] = flags[:, 1].astype(bool)
        if self.names:
            pos, vel = np.array(self.positions, dtype=float), np.array(self.velocities, dtype=float)  # (n, m, 2)
            x, y = data[:, self.FLOATS.index("x")], data[:, self.FLOATS.index("y")]
            for j, name in enumerate(self.names):
                px, py, vx, vy = pos[:, j, 0], pos[:, j, 1], vel[:, j, 0], vel[:, j, 1]
                values = {
                    "x": px,
                    "y": py,
                    "course": np.arctan2(vy, vx),
                    "speed": np.hypot(vx, vy),
                    "distance": np.hypot(px - x, py - y),
                }
                for field in OBSTACLE_FIELDS:
                    cols[obstacle_column(name, field)] = values[field]
        front = ["t", *OWN_COLUMNS, "u_d", "psi_d", "mode", "avoiding", "cross_track_error"]
        return pd.DataFrame(cols)[front + [c for c in cols if c not in front]]


@dataclass
class SimulationOutput:
    """Raw outcome of :func:`simulate`: the trajectory table, timing and the objects of the run."""

    scenario: Scenario
    trajectory: pd.DataFrame
    wall_time: float
    vessel: ClosedLoopVessel
    traffic: TrafficModel


def run_settings(scenario: Scenario) -> RunSettings:
    """The settings every vessel of a run of ``scenario`` shares: ``dt``, integrator, limits, rollout, ``d_min``."""
    e = scenario.engine
    return RunSettings(scenario.dt, e.integrator, e.max_speed, e.max_yaw_rate, e.compiled_rollout, scenario.d_min)


def own_vessel(scenario: Scenario, registry: Registry, rng: np.random.Generator) -> ClosedLoopVessel:
    """The own ship of ``scenario`` as a closed-loop vessel."""
    own = scenario.own_ship
    state = VesselState("own", np.array(own.position, dtype=float), float(own.heading), float(own.speed), float(own.length))
    choices = {f: scenario.component(f).model_dump() for f in VESSEL_FAMILIES}
    return build_vessel(
        registry,
        state,
        route=np.asarray(own.waypoints, dtype=float),
        speed=float(own.cruise_speed or own.speed),
        components=choices,
        settings=run_settings(scenario),
        seed=rng,
    )


def traffic_model(scenario: Scenario, registry: Registry, rng: np.random.Generator) -> TrafficModel:
    """The scenario's traffic model, bound (with a factory of vessels sharing the engine's settings) and reset."""
    spec = scenario.component("traffic")
    traffic = registry.build(TrafficModel, spec.kind, spec.params)
    make_vessel = vessel_factory(registry, run_settings(scenario))
    call("traffic", 0.0, traffic.bind, TrafficContext(scenario.dt, scenario.own_ship.length, make_vessel))
    call("traffic", 0.0, traffic.reset, scenario.obstacle_states(), rng)
    return traffic


def _observe(traffic: TrafficModel, t: float, n_obstacles: int) -> Obstacles:
    obstacles = call("traffic", t, traffic.observe, t, given=TRAFFIC_INPUTS)
    if not isinstance(obstacles, Obstacles):
        raise SimulationError(
            f"observe() returned {type(obstacles).__name__}, expected usvlab.Obstacles", time=t, component="traffic"
        )
    try:
        shapes = obstacles.position.shape, obstacles.velocity.shape
    except AttributeError:
        raise SimulationError(
            "observe() gave an Obstacles whose position and velocity are not numpy arrays", time=t, component="traffic"
        ) from None
    if shapes != ((n_obstacles, 2), (n_obstacles, 2)):
        raise SimulationError(
            f"observe() gave positions {shapes[0]} and velocities {shapes[1]}, expected ({n_obstacles}, 2) each",
            time=t,
            component="traffic",
        )
    if (
        n_obstacles
        and not math.isfinite(
            float(np.add.reduce(obstacles.position, axis=None)) + float(np.add.reduce(obstacles.velocity, axis=None))
        )
        and not (np.isfinite(obstacles.position).all() and np.isfinite(obstacles.velocity).all())
    ):
        raise SimulationError(
            f"obstacle state is not finite (position {obstacles.position.tolist()}, velocity {obstacles.velocity.tolist()})",
            time=t,
            component="traffic",
        )
    return obstacles


def simulate(scenario: Scenario, registry: Registry) -> SimulationOutput:
    """Run one scenario and return its trajectory table.

    Raises
    ------
    SimulationError
        If a component fails or the state becomes non-finite or diverges; the message gives
        the time and the component.
    """
    rng = np.random.default_rng(scenario.seed)
    traffic = traffic_model(scenario, registry, rng)
    vessel = own_vessel(scenario, registry, rng)
    names = tuple(o.name for o in scenario.obstacles)
    rec = Recorder(names)
    stop_at_goal, dt, last = scenario.engine.stop_at_goal, scenario.dt, scenario.n_steps
    wall0 = time.perf_counter()
    for k in range(last + 1):
        t = round(k * dt, 9)
        obstacles = _observe(traffic, t, len(names))
        vessel.decide(t, obstacles)
        rec.record(t, vessel, obstacles)
        if k == last or (stop_at_goal and vessel.guidance.finished):
            break
        call("traffic", t, traffic.advance, t, dt, vessel.eta, vessel.nu, given=TRAFFIC_INPUTS)  # read-only views
        vessel.advance(t)
    wall = time.perf_counter() - wall0
    return SimulationOutput(scenario, rec.frame(vessel.avoidance.modes), wall, vessel, traffic)
