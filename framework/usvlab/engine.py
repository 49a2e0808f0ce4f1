"""The fixed-step simulation loop.

Per step ``k`` at ``t = k T``: traffic -> guidance -> avoidance -> controller
-> record -> traffic advance (reactive traffic only) -> plant integration.
Deterministic for a given scenario (all randomness comes from a generator
seeded with ``scenario.seed``).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
import pandas as pd

from .components import (
    AvoidanceContext, AvoidancePolicy, Controller, GuidanceLaw, PlantModel, TrafficContext, TrafficModel,
)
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
    """Preallocated per-step arrays; :meth:`frame` returns the rows written as a table."""

    SCALARS = ("t", "u_d", "psi_d", "r_d", "guidance_u_d", "guidance_psi_d", "cross_track_error")

    def __init__(self, n_rows: int, obstacle_names: tuple[str, ...]):
        self.names = obstacle_names
        self.scalars = np.full((n_rows, len(self.SCALARS)), np.nan)
        self.state = np.full((n_rows, 6), np.nan)  # x, y, psi, u, v, r
        self.tau = np.full((n_rows, 3), np.nan)
        self.obstacles = np.full((n_rows, len(obstacle_names), len(OBSTACLE_FIELDS)), np.nan)
        self.waypoint = np.zeros(n_rows, dtype=np.int32)
        self.goal_reached = np.zeros(n_rows, dtype=bool)
        self.modes = np.empty(n_rows, dtype=object)
        self.targets = np.full(n_rows, "", dtype=object)
        self.n = 0

    def frame(self, mode_categories: tuple[str, ...]) -> pd.DataFrame:
        n = self.n
        cols: dict[str, Any] = {c: self.scalars[:n, i] for i, c in enumerate(self.SCALARS)}
        cols.update({c: self.state[:n, i] for i, c in enumerate(OWN_COLUMNS)})
        cols.update({c: self.tau[:n, i] for i, c in enumerate(("tau_u", "tau_v", "tau_r"))})
        cats = list(dict.fromkeys([*mode_categories, *self.modes[:n]]))
        cols["mode"] = pd.Categorical(self.modes[:n], categories=cats)
        cols["avoidance_target"] = pd.Categorical(self.targets[:n])
        cols["waypoint"] = self.waypoint[:n]
        cols["goal_reached"] = self.goal_reached[:n]
        for j, name in enumerate(self.names):
            for f, field in enumerate(OBSTACLE_FIELDS):
                cols[obstacle_column(name, field)] = self.obstacles[:n, j, f]
        front = ["t", *OWN_COLUMNS, "u_d", "psi_d", "mode", "cross_track_error"]
        return pd.DataFrame(cols)[front + [c for c in cols if c not in front]]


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


def _check_scalars(values: tuple[float, ...], what: str, t: float, component: str) -> None:
    """:func:`_check` for a few floats, without building an array on the (usual) finite path."""
    if not all(math.isfinite(v) for v in values):
        raise SimulationError(f"{what} is not finite ({[float(v) for v in values]})", time=t, component=component)


def _call(component: str, t: float, fn: Callable[..., Any], *args: Any) -> Any:
    try:
        return fn(*args)
    except SimulationError:
        raise
    except Exception as exc:
        raise SimulationError(f"{type(exc).__name__}: {exc}", time=t, component=component) from exc


def avoidance_context(
    registry: Registry, plant: PlantModel, controller: Controller, integrator: str = "semi_implicit_euler",
    dt: float = 0.1, own_length: float = 8.0, rng: np.random.Generator | None = None,
) -> AvoidanceContext:
    """The context a policy is reset with: the bound plant and controller, the integrator as
    ``step(eta, nu, tau, h=dt)``, and the compiled rollout a plugin offers for the pair (if any)."""
    integrate = INTEGRATORS[integrator]

    def step(eta: np.ndarray, nu: np.ndarray, tau: np.ndarray, h: float = dt):
        return integrate(plant, eta, nu, tau, h)

    fast = registry.closed_loop_rollout(plant, controller, integrator)
    extras = {"closed_loop_rollout": fast} if fast is not None else {}
    return AvoidanceContext(plant, controller, step, dt, own_length, rng or np.random.default_rng(0), extras)


def bound_policy(registry: Registry, name: str, params: Any = None, *, plant: str = "fossen3dof",
                 controller: str = "pd", integrator: str = "semi_implicit_euler", dt: float = 0.1) -> AvoidancePolicy:
    """An avoidance policy reset on a default-parameter plant and controller: for tools, benchmarks and tests."""
    p = registry.make("plant", plant)
    c = registry.make("controller", controller)
    c.bind(p)
    policy = registry.make("avoidance", name, params)
    policy.reset(avoidance_context(registry, p, c, integrator, dt))
    return policy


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
    limits = np.array([scenario.engine.max_speed, scenario.engine.max_speed, scenario.engine.max_yaw_rate])

    stack.controller.bind(stack.plant)
    stack.traffic.bind(TrafficContext(registry, dt, scenario.engine.integrator, own.length))
    stack.traffic.reset(list(scenario.obstacles), rng)
    stack.guidance.reset(np.asarray(own.waypoints, dtype=float), float(own.cruise_speed))
    context = avoidance_context(registry, stack.plant, stack.controller, scenario.engine.integrator, dt, own.length, rng)
    step = context.step
    stack.avoidance.reset(context)

    eta = np.array([[own.position[0], own.position[1], wrap_angle(own.course)]])
    nu = np.array([[own.speed, 0.0, 0.0]])
    names = tuple(o.name for o in scenario.obstacles)
    rec = Recorder(n_steps + 1, names)
    n_obs = len(names)
    modes = stack.avoidance.modes
    wall0 = time.perf_counter()
    for k in range(n_steps + 1):
        t = round(k * dt, 9)
        obstacles = _call("traffic", t, stack.traffic.observe, t)
        _check(obstacles.position, "obstacle position", t, "traffic")
        _check(obstacles.velocity, "obstacle velocity", t, "traffic")
        _call("guidance", t, stack.guidance.update, t, eta[0], nu[0], dt)
        cmd = _call("guidance", t, stack.guidance.guide, t, eta, nu)
        _check_scalars((cmd.speed[0], cmd.course[0], cmd.yaw_rate[0]), "guidance command", t, "guidance")
        decision = _call("avoidance", t, stack.avoidance.decide, t, eta[0], nu[0], obstacles, cmd)
        _check_scalars((decision.speed, decision.course, decision.yaw_rate), "avoidance reference", t, "avoidance")
        if decision.mode not in modes:
            raise SimulationError(f"mode {decision.mode!r} is not one of {modes}", time=t, component="avoidance")
        u_d = np.array([decision.speed])
        psi_d = np.array([wrap_angle(decision.course)])
        r_d = np.array([decision.yaw_rate])
        tau = _call("controller", t, stack.controller.control, eta, nu, u_d, psi_d, r_d)
        _check(tau, "control force tau", t, "controller")

        rec.scalars[k] = (t, u_d[0], psi_d[0], r_d[0], cmd.speed[0], cmd.course[0], cmd.cross_track_error[0])
        rec.state[k, :3], rec.state[k, 3:] = eta[0], nu[0]
        rec.tau[k] = tau[0]
        rec.waypoint[k] = stack.guidance.active_leg
        rec.goal_reached[k] = stack.guidance.finished
        rec.modes[k] = decision.mode
        if decision.target is not None:
            rec.targets[k] = decision.target
        if n_obs:
            o = rec.obstacles[k]
            o[:, 0:2] = obstacles.position
            o[:, 2] = obstacles.course
            o[:, 3] = obstacles.speed
            o[:, 4] = np.hypot(obstacles.position[:, 0] - eta[0, 0], obstacles.position[:, 1] - eta[0, 1])
        rec.n = k + 1
        if k == n_steps or (scenario.engine.stop_at_goal and stack.guidance.finished):
            break

        _call("traffic", t, stack.traffic.advance, t, dt, eta[0], nu[0])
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
