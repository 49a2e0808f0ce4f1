"""The fixed-step simulation loop.

Per step ``k`` at ``t = k T``: traffic -> guidance -> avoidance -> controller
-> record -> plant integration.  Deterministic for a given scenario (all
randomness comes from a generator seeded with ``scenario.seed``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import pandas as pd

from .components import AvoidanceContext, AvoidancePolicy, Controller, GuidanceLaw, PlantModel, TrafficModel
from .config import Scenario
from .errors import SimulationError
from .integrators import INTEGRATORS
from .kinematics import wrap_angle
from .registry import Registry, default_registry

OWN_COLUMNS = ("x", "y", "psi", "u", "v", "r")
OBSTACLE_FIELDS = ("x", "y", "course", "speed", "distance")


def obstacle_column(name: str, field: str) -> str:
    """Column of obstacle ``name``'s ``field`` in the trajectory table: ``obs.<name>.<field>``."""
    return f"obs.{name}.{field}"


@dataclass
class Stack:
    """The five components of one run, built from a scenario."""

    plant: PlantModel
    traffic: TrafficModel
    guidance: GuidanceLaw
    avoidance: AvoidancePolicy
    controller: Controller

    @classmethod
    def from_scenario(cls, scenario: Scenario, registry: Registry) -> "Stack":
        c = scenario.components
        return cls(
            plant=registry.make("plant", c.plant.kind, c.plant.params),
            traffic=registry.make("traffic", c.traffic.kind, c.traffic.params),
            guidance=registry.make("guidance", c.guidance.kind, c.guidance.params),
            avoidance=registry.make("avoidance", c.avoidance.kind, c.avoidance.params),
            controller=registry.make("controller", c.controller.kind, c.controller.params),
        )


class Recorder:
    """Preallocated per-step columns; :meth:`frame` returns the rows written."""

    def __init__(self, n_rows: int, obstacle_names: tuple[str, ...]):
        float_cols = [
            "t", *OWN_COLUMNS, "u_d", "psi_d", "r_d", "guidance_u_d", "guidance_psi_d",
            "cross_track_error", "tau_u", "tau_v", "tau_r",
        ]
        float_cols += [obstacle_column(n, f) for n in obstacle_names for f in OBSTACLE_FIELDS]
        self.data: dict[str, np.ndarray] = {c: np.full(n_rows, np.nan) for c in float_cols}
        self.data["waypoint"] = np.zeros(n_rows, dtype=np.int32)
        self.data["goal_reached"] = np.zeros(n_rows, dtype=bool)
        self.modes = np.empty(n_rows, dtype=object)
        self.n = 0

    def frame(self, mode_categories: tuple[str, ...]) -> pd.DataFrame:
        cols = {k: v[: self.n] for k, v in self.data.items()}
        cats = list(dict.fromkeys([*mode_categories, *self.modes[: self.n]]))
        cols["mode"] = pd.Categorical(self.modes[: self.n], categories=cats)
        df = pd.DataFrame(cols)
        front = ["t", *OWN_COLUMNS, "u_d", "psi_d", "mode", "cross_track_error"]
        return df[front + [c for c in df.columns if c not in front]]


@dataclass
class SimulationOutput:
    """Raw outcome of :func:`simulate`: the trajectory table and timing."""

    scenario: Scenario
    trajectory: pd.DataFrame
    wall_time: float
    stack: Stack


def _check(values: Any, what: str, t: float, component: str) -> None:
    if not np.isfinite(values).all():
        raise SimulationError(f"{what} is not finite ({np.asarray(values).tolist()})", time=t, component=component)


def _call(component: str, t: float, fn: Callable[..., Any], *args: Any) -> Any:
    try:
        return fn(*args)
    except SimulationError:
        raise
    except Exception as exc:
        raise SimulationError(f"{type(exc).__name__}: {exc}", time=t, component=component) from exc


def simulate(scenario: Scenario, registry: Registry | None = None) -> SimulationOutput:
    """Run one scenario and return its trajectory table.

    Raises
    ------
    SimulationError
        If a component fails or the state becomes non-finite or diverges;
        the message gives the time and the component.
    """
    registry = registry or default_registry()
    stack = Stack.from_scenario(scenario, registry)
    dt = scenario.dt
    n_steps = scenario.n_steps
    own = scenario.own_ship
    rng = np.random.default_rng(scenario.seed)
    integrate = INTEGRATORS[scenario.engine.integrator]
    limits = np.array([scenario.engine.max_speed, scenario.engine.max_speed, scenario.engine.max_yaw_rate])

    stack.controller.bind(stack.plant)
    stack.traffic.reset(list(scenario.obstacles), rng)
    stack.guidance.reset(np.asarray(own.waypoints, dtype=float), float(own.cruise_speed))

    def step(eta: np.ndarray, nu: np.ndarray, tau: np.ndarray, h: float = dt):
        return integrate(stack.plant, eta, nu, tau, h)

    extras = {}
    fast = registry.closed_loop_rollout(stack.plant, stack.controller, scenario.engine.integrator)
    if fast is not None:
        extras["closed_loop_rollout"] = fast
    stack.avoidance.reset(
        AvoidanceContext(stack.plant, stack.controller, step, dt, own.length, rng, extras)
    )

    eta = np.array([[own.position[0], own.position[1], wrap_angle(own.course)]])
    nu = np.array([[own.speed, 0.0, 0.0]])
    names = tuple(o.name for o in scenario.obstacles)
    rec = Recorder(n_steps + 1, names)
    d = rec.data
    modes = stack.avoidance.modes
    wall0 = time.perf_counter()
    for k in range(n_steps + 1):
        t = round(k * dt, 9)
        obstacles = _call("traffic", t, stack.traffic.observe, t)
        _check(obstacles.position, "obstacle position", t, "traffic")
        _check(obstacles.velocity, "obstacle velocity", t, "traffic")
        _call("guidance", t, stack.guidance.update, t, eta[0], nu[0], dt)
        cmd = _call("guidance", t, stack.guidance.guide, t, eta, nu)
        if not (math.isfinite(cmd.speed[0]) and math.isfinite(cmd.course[0]) and math.isfinite(cmd.yaw_rate[0])):
            _check([cmd.speed[0], cmd.course[0], cmd.yaw_rate[0]], "guidance command", t, "guidance")
        decision = _call("avoidance", t, stack.avoidance.decide, t, eta[0], nu[0], obstacles, cmd)
        if not (math.isfinite(decision.speed) and math.isfinite(decision.course) and math.isfinite(decision.yaw_rate)):
            _check([decision.speed, decision.course, decision.yaw_rate], "avoidance reference", t, "avoidance")
        if decision.mode not in modes:
            raise SimulationError(f"mode {decision.mode!r} is not one of {modes}", time=t, component="avoidance")
        u_d = np.array([decision.speed])
        psi_d = np.array([wrap_angle(decision.course)])
        r_d = np.array([decision.yaw_rate])
        tau = _call("controller", t, stack.controller.control, eta, nu, u_d, psi_d, r_d)
        _check(tau, "control force tau", t, "controller")

        d["t"][k] = t
        for i, c in enumerate(OWN_COLUMNS):
            d[c][k] = eta[0, i] if i < 3 else nu[0, i - 3]
        d["u_d"][k], d["psi_d"][k], d["r_d"][k] = u_d[0], psi_d[0], r_d[0]
        d["guidance_u_d"][k], d["guidance_psi_d"][k] = cmd.speed[0], cmd.course[0]
        d["cross_track_error"][k] = cmd.cross_track_error[0]
        d["tau_u"][k], d["tau_v"][k], d["tau_r"][k] = tau[0]
        d["waypoint"][k] = stack.guidance.active_leg
        d["goal_reached"][k] = stack.guidance.finished
        rec.modes[k] = decision.mode
        if len(names):
            dist = np.hypot(obstacles.position[:, 0] - eta[0, 0], obstacles.position[:, 1] - eta[0, 1])
            for j, n in enumerate(names):
                d[obstacle_column(n, "x")][k] = obstacles.position[j, 0]
                d[obstacle_column(n, "y")][k] = obstacles.position[j, 1]
                d[obstacle_column(n, "course")][k] = obstacles.course[j]
                d[obstacle_column(n, "speed")][k] = obstacles.speed[j]
                d[obstacle_column(n, "distance")][k] = dist[j]
        rec.n = k + 1
        if k == n_steps or (scenario.engine.stop_at_goal and stack.guidance.finished):
            break

        eta, nu = _call("plant", t, step, eta, nu, tau)
        if not (np.all(np.isfinite(eta)) and np.all(np.isfinite(nu))):
            raise SimulationError(
                f"state became non-finite (eta={eta[0].tolist()}, nu={nu[0].tolist()})", time=t + dt, component="plant"
            )
        if np.any(np.abs(nu[0]) > limits):
            raise SimulationError(
                f"state diverged: nu = {nu[0].tolist()} exceeds the limits |u|,|v| <= {limits[0]} m/s, "
                f"|r| <= {limits[2]} rad/s (engine.max_speed, engine.max_yaw_rate)",
                time=t + dt,
                component="plant",
            )
        eta[0, 2] = wrap_angle(eta[0, 2])
    wall = time.perf_counter() - wall0
    return SimulationOutput(scenario, rec.frame(modes), wall, stack)
