"""The fixed-step simulation loop.

Per step ``k`` at ``t = k T``: the traffic is observed, the own ship decides (guidance ->
avoidance -> controller, :meth:`usvlab.vessel.ClosedLoopVessel.decide`), the step is
recorded, reactive traffic advances, and the own ship's plant is integrated.  Deterministic
for a given scenario (all randomness comes from a generator seeded with ``scenario.seed``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd

from .components import Obstacles, TrafficContext, TrafficModel, VesselState
from .config import Scenario
from .errors import SimulationError
from .kinematics import wrap_angle
from .registry import Registry
from .vessel import ClosedLoopVessel, Limits, build_vessel, call, vessel_factory

OWN_COLUMNS = ("x", "y", "psi", "u", "v", "r")
OBSTACLE_FIELDS = ("x", "y", "course", "speed", "distance")
VESSEL_FAMILIES = ("plant", "guidance", "avoidance", "controller")


def obstacle_column(name: str, field: str) -> str:
    """Column of obstacle ``name``'s ``field`` in the trajectory table: ``obs.<name>.<field>``."""
    return f"obs.{name}.{field}"


class Recorder:
    """Preallocated per-step arrays; :meth:`record` writes one step, :meth:`frame` returns the table."""

    SCALARS = ("t", "u_d", "psi_d", "r_d", "guidance_u_d", "guidance_psi_d", "cross_track_error")

    def __init__(self, n_rows: int, obstacle_names: tuple[str, ...]) -> None:
        self.names = obstacle_names
        self.scalars = np.full((n_rows, len(self.SCALARS)), np.nan)
        self.state = np.full((n_rows, 6), np.nan)  # x, y, psi, u, v, r
        self.tau = np.full((n_rows, 3), np.nan)
        self.obstacles = np.full((n_rows, len(obstacle_names), len(OBSTACLE_FIELDS)), np.nan)
        self.waypoint = np.zeros(n_rows, dtype=np.int32)
        self.goal_reached = np.zeros(n_rows, dtype=bool)
        self.avoiding = np.zeros(n_rows, dtype=bool)
        self.searched = np.zeros(n_rows, dtype=bool)
        self.modes = np.empty(n_rows, dtype=object)
        self.targets = np.full(n_rows, "", dtype=object)
        self.n = 0

    def record(self, t: float, vessel: ClosedLoopVessel, obstacles: Obstacles) -> None:
        """Append the step just decided by ``vessel`` at ``t`` (s), with the traffic it saw."""
        k = self.n
        cmd, decision = vessel.command, vessel.decision
        assert cmd is not None and decision is not None  # decide() ran
        eta, nu = vessel.eta, vessel.nu
        self.scalars[k] = (
            t,
            decision.speed,
            wrap_angle(decision.heading),
            decision.yaw_rate,
            cmd.speed[0],
            cmd.heading[0],
            cmd.cross_track_error[0],
        )
        self.state[k, :3], self.state[k, 3:] = eta, nu
        self.tau[k] = vessel.tau[0]
        self.waypoint[k] = vessel.guidance.active_leg
        self.goal_reached[k] = vessel.guidance.finished
        self.avoiding[k] = vessel.avoiding
        self.searched[k] = decision.searched
        self.modes[k] = decision.mode
        if decision.target is not None:
            self.targets[k] = decision.target
        if len(obstacles):
            o = self.obstacles[k]
            o[:, 0:2] = obstacles.position
            o[:, 2] = obstacles.course
            o[:, 3] = obstacles.speed
            o[:, 4] = np.hypot(obstacles.position[:, 0] - eta[0], obstacles.position[:, 1] - eta[1])
        self.n = k + 1

    def frame(self, mode_categories: tuple[str, ...]) -> pd.DataFrame:
        """The rows written so far as the trajectory table (layout in the documentation)."""
        n = self.n
        cols: dict[str, Any] = {c: self.scalars[:n, i] for i, c in enumerate(self.SCALARS)}
        cols.update({c: self.state[:n, i] for i, c in enumerate(OWN_COLUMNS)})
        cols.update({c: self.tau[:n, i] for i, c in enumerate(("tau_u", "tau_v", "tau_r"))})
        cats = list(dict.fromkeys([*mode_categories, *self.modes[:n]]))
        cols["mode"] = pd.Categorical(self.modes[:n], categories=cats)
        cols["avoiding"] = self.avoiding[:n]
        cols["searched"] = self.searched[:n]
        cols["avoidance_target"] = pd.Categorical(self.targets[:n])
        cols["waypoint"] = self.waypoint[:n]
        cols["goal_reached"] = self.goal_reached[:n]
        for j, name in enumerate(self.names):
            for f, field in enumerate(OBSTACLE_FIELDS):
                cols[obstacle_column(name, field)] = self.obstacles[:n, j, f]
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


def own_vessel(scenario: Scenario, registry: Registry, rng: np.random.Generator) -> ClosedLoopVessel:
    """The own ship of ``scenario`` as a closed-loop vessel."""
    own = scenario.own_ship
    e = scenario.engine
    state = VesselState("own", np.array(own.position, dtype=float), float(own.heading), float(own.speed), float(own.length))
    choices = {f: scenario.component(f).model_dump() for f in VESSEL_FAMILIES}
    return build_vessel(
        registry,
        state,
        route=np.asarray(own.waypoints, dtype=float),
        speed=float(own.cruise_speed or own.speed),
        components=choices,
        integrator=e.integrator,
        dt=scenario.dt,
        limits=Limits(e.max_speed, e.max_yaw_rate),
        seed=rng,
        compiled_rollout=e.compiled_rollout,
    )


def traffic_model(scenario: Scenario, registry: Registry, rng: np.random.Generator) -> TrafficModel:
    """The scenario's traffic model, bound (with a factory of vessels sharing the engine's settings) and reset."""
    e = scenario.engine
    spec = scenario.component("traffic")
    traffic = registry.build(TrafficModel, spec.kind, spec.params)
    make_vessel = vessel_factory(
        registry, e.integrator, scenario.dt, Limits(e.max_speed, e.max_yaw_rate), compiled_rollout=e.compiled_rollout
    )
    call("traffic", 0.0, traffic.bind, TrafficContext(scenario.dt, scenario.own_ship.length, make_vessel))
    call("traffic", 0.0, traffic.reset, scenario.obstacle_states(), rng)
    return traffic


def _observe(traffic: TrafficModel, t: float, n_obstacles: int) -> Obstacles:
    obstacles = call("traffic", t, traffic.observe, t)
    if not isinstance(obstacles, Obstacles):
        raise SimulationError(
            f"observe() returned {type(obstacles).__name__}, expected usvlab.Obstacles", time=t, component="traffic"
        )
    if obstacles.position.shape != (n_obstacles, 2) or obstacles.velocity.shape != (n_obstacles, 2):
        raise SimulationError(
            f"observe() gave positions {obstacles.position.shape} and velocities {obstacles.velocity.shape}, "
            f"expected ({n_obstacles}, 2) each",
            time=t,
            component="traffic",
        )
    if not (np.isfinite(obstacles.position).all() and np.isfinite(obstacles.velocity).all()):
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
    rec = Recorder(scenario.n_steps + 1, names)
    stop_at_goal, dt, last = scenario.engine.stop_at_goal, scenario.dt, scenario.n_steps
    wall0 = time.perf_counter()
    for k in range(last + 1):
        t = round(k * dt, 9)
        obstacles = _observe(traffic, t, len(names))
        vessel.decide(t, obstacles)
        rec.record(t, vessel, obstacles)
        if k == last or (stop_at_goal and vessel.guidance.finished):
            break
        call("traffic", t, traffic.advance, t, dt, vessel.eta, vessel.nu)
        vessel.advance(t)
    wall = time.perf_counter() - wall0
    return SimulationOutput(scenario, rec.frame(vessel.avoidance.modes), wall, vessel, traffic)
