"""A simulation stepped one sampling period at a time: :class:`Simulation`.

Per step ``k`` at ``t = k T``: the traffic is observed, the own ship's sensor measures it and its
tracker updates the tracks the policy sees (:class:`Sensing`; skipped with the defaults, which
are the exact truth), the own ship decides (guidance -> avoidance -> controller,
:meth:`usvlab.sim.vessel.ClosedLoopVessel.decide`), the step is recorded (the truth, and the
tracks beside it), reactive traffic advances, and the own ship's plant is integrated.  Deterministic
for a given scenario and seed (all randomness comes from a generator seeded with
``scenario.seed``, or the seed given to :meth:`Simulation.reset`).

:func:`usvlab.sim.engine.simulate` is this loop run to its end: ``reset()``, then ``step()``
until ``done``.  A caller stepping it (a learning method, a test) may hand the own ship a
decision of its own for any sample instead of the policy's.

Components see the run's arrays read-only (:mod:`usvlab.sim.vessel`): the traffic model gets the
own ship's state as read-only views, the policy the obstacles as read-only views of what the
traffic model returned, and the simulation records its own, unchanged, arrays.  A component that
writes into one stops the run with a :class:`usvlab.SimulationError` naming it.

This module also holds the pieces of a run: the shared settings (:func:`run_settings`), the own
ship (:func:`own_vessel`), the traffic model (:func:`traffic_model`) and the recorder of the
trajectory table (:class:`Recorder`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from ..contract.components import Array, AvoidanceDecision, Obstacles, TrafficContext, TrafficModel, VesselState
from ..contract.environment import Chart, Disturbance
from ..contract.errors import SimulationError, UsvlabError
from ..contract.families import FAMILIES, SENSING_FAMILIES
from ..contract.kinematics import wrap_angle
from ..contract.land import point_distance
from ..contract.sensing import TRACK_FIELDS, Measurements, Sensor, Tracker, Tracks, track_column
from ..contract.trajectory import compute_metrics, obstacle_column
from .config import Scenario
from .environment import Environment
from .registry import Registry, default_registry
from .result import RunResult
from .vessel import (
    TRAFFIC_INPUTS,
    ClosedLoopVessel,
    RunSettings,
    build_vessel,
    call,
    describe,
    readonly,
    readonly_obstacles,
    vessel_factory,
)

__all__ = ["Simulation"]  # the pieces of a run below are the engine's (importable from usvlab.sim.engine too)

OWN_COLUMNS = ("x", "y", "psi", "u", "v", "r")
OBSTACLE_FIELDS = ("x", "y", "course", "speed", "distance")
VESSEL_FAMILIES = ("plant", "guidance", "avoidance", "controller")


class Recorder:
    """Per-step rows appended as plain tuples; :meth:`record` adds one step, :meth:`frame` returns the table.

    Memory grows with the steps actually run (a run stopped early costs no more than it ran).
    """

    SCALARS = ("t", "u_d", "psi_d", "r_d", "guidance_u_d", "guidance_psi_d", "cross_track_error")
    FLOATS = (*SCALARS, *OWN_COLUMNS, "tau_u", "tau_v", "tau_r")

    def __init__(self, obstacle_names: tuple[str, ...], environment: Environment | None = None, land: bool = False) -> None:
        self.names = obstacle_names
        self._slot = {name: j for j, name in enumerate(obstacle_names)}
        env = environment if environment is not None and not environment.calm else None
        #: per disturbance with loads, its label: columns ``tau_<label>_u``, ``_v``, ``_r``
        self.load_labels: tuple[str, ...] = () if env is None else tuple(env.labels[i] for i in env.with_loads)
        self.environment = env
        self.env_rows: list[list[float]] = []  # current north, east, then 3 loads per disturbance (0 for none)
        self.land = land
        self.land_distance: list[float] = []
        self.rows: list[tuple[float, ...]] = []
        self.flags: list[tuple[int, bool, bool, bool]] = []  # waypoint, goal reached, avoiding, searched
        self.modes: list[str] = []
        self.targets: list[str] = []
        self.positions: list[list[list[float]]] = []  # per step (m, 2), copied: a model may reuse its arrays
        self.velocities: list[list[list[float]]] = []
        #: per step, the tracks the policy saw ``{id: (x, y, course, speed, position_std)}``; ``None``: the truth itself
        self.tracks: list[dict[str, tuple[float, ...]]] | None = None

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
            if len(obstacles.names) == len(self.names):
                self.positions.append(obstacles.position.tolist())
                self.velocities.append(obstacles.velocity.tolist())
            else:  # some vessels absent (recorded traffic): NaN in their slots
                pos, vel = [[math.nan, math.nan] for _ in self.names], [[math.nan, math.nan] for _ in self.names]
                slot = self._slot
                for name, p, v in zip(obstacles.names, obstacles.position.tolist(), obstacles.velocity.tolist()):
                    pos[slot[name]], vel[slot[name]] = p, v
                self.positions.append(pos)
                self.velocities.append(vel)
        if self.environment is not None:
            row = vessel.current.tolist()
            parts = vessel.load_parts
            for i in self.environment.with_loads:
                part = parts[i] if i < len(parts) else None
                row += [0.0, 0.0, 0.0] if part is None else np.asarray(part, dtype=float)[0].tolist()
            self.env_rows.append(row)

    def record_tracks(self, tracks: Obstacles) -> None:
        """Append the tracks the policy saw at the step just recorded (the sensing layer is on)."""
        if self.tracks is None:
            self.tracks = []
        p, v = tracks.position.tolist(), tracks.velocity.tolist()
        cov = getattr(tracks, "position_cov", None)
        std = [0.0] * len(p) if cov is None else np.sqrt(0.5 * np.trace(cov, axis1=1, axis2=2)).tolist()
        self.tracks.append(
            {
                name: (x, y, math.atan2(ve, vn), math.hypot(vn, ve), sd)
                for name, (x, y), (vn, ve), sd in zip(tracks.names, p, v, std)
            }
        )

    def _track_columns(self, cols: dict[str, Any], n: int) -> None:
        """``tracks`` (how many the policy saw) and ``track.<id>.<field>`` per track ever held (NaN while it is not)."""
        if self.tracks is None:
            return
        steps = self.tracks[:n]
        cols["tracks"] = np.array([len(s) for s in steps], dtype=np.int32)
        ids = list(dict.fromkeys(name for s in steps for name in s))
        for name in ids:
            values = np.array([s.get(name, (math.nan,) * len(TRACK_FIELDS)) for s in steps], dtype=float).reshape(n, -1)
            for j, field in enumerate(TRACK_FIELDS):
                cols[track_column(name, field)] = values[:, j]

    def _world_columns(self, cols: dict[str, Any], data: Array) -> None:
        """``sog``, ``cog`` (over ground), and with a disturbance the current and each load; with land, the distance to it."""
        f = self.FLOATS
        psi, u, v = data[:, f.index("psi")], data[:, f.index("u")], data[:, f.index("v")]
        c, s = np.cos(psi), np.sin(psi)
        vn, ve = c * u - s * v, s * u + c * v
        if self.environment is not None:
            env = np.array(self.env_rows, dtype=float).reshape(len(data), 2 + 3 * len(self.load_labels))
            cols["current_north"], cols["current_east"] = env[:, 0], env[:, 1]
            vn, ve = vn + env[:, 0], ve + env[:, 1]
            for i, label in enumerate(self.load_labels):
                for j, axis in enumerate("uvr"):
                    cols[f"tau_{label}_{axis}"] = env[:, 2 + 3 * i + j]
        cols["sog"], cols["cog"] = np.hypot(vn, ve), np.arctan2(ve, vn)
        if self.land:
            cols["land_distance"] = np.array(self.land_distance, dtype=float)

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
        self._world_columns(cols, data)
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
        self._track_columns(cols, n)
        front = ["t", *OWN_COLUMNS, "u_d", "psi_d", "mode", "avoiding", "cross_track_error"]
        return pd.DataFrame(cols)[front + [c for c in cols if c not in front]]


def run_settings(scenario: Scenario) -> RunSettings:
    """The settings every vessel of a run of ``scenario`` shares: ``dt``, integrator, limits, rollout, ``d_min``."""
    e = scenario.engine
    return RunSettings(
        scenario.dt, e.integrator, e.max_speed, e.max_yaw_rate, e.compiled_rollout, scenario.d_min, e.compiled_step
    )


def environment_of(scenario: Scenario, registry: Registry, seed: int) -> Environment:
    """The disturbances of ``scenario`` built and reset for a run seeded with ``seed``."""
    specs = scenario.components.disturbances
    env = Environment([registry.build(Disturbance, d.kind, d.params) for d in specs])
    call("disturbance", 0.0, env.reset, seed, scenario.dt)
    return env


def chart_of(scenario: Scenario) -> Chart:
    """The static obstacles of ``scenario`` as a chart (empty in open water)."""
    polygons = scenario.land_polygons()
    return Chart.of(tuple(n for n, _ in polygons), tuple(np.asarray(r, dtype=float) for _, r in polygons))


def own_vessel(
    scenario: Scenario,
    registry: Registry,
    rng: np.random.Generator,
    environment: Environment | None = None,
    chart: Chart | None = None,
) -> ClosedLoopVessel:
    """The own ship of ``scenario`` as a closed-loop vessel (in ``environment``, with ``chart``)."""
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
        environment=environment,
        chart=chart,
        observer=scenario.estimation.model_dump(),
        observer_seed=scenario.seed,
    )


def traffic_model(
    scenario: Scenario,
    registry: Registry,
    rng: np.random.Generator,
    environment: Environment | None = None,
    chart: Chart | None = None,
) -> TrafficModel:
    """The scenario's traffic model, bound (with a factory of vessels sharing the engine's settings, the
    environment and the chart) and reset."""
    spec = scenario.component("traffic")
    traffic = registry.build(TrafficModel, spec.kind, spec.params)
    make_vessel = vessel_factory(registry, run_settings(scenario), environment, chart)
    call("traffic", 0.0, traffic.bind, TrafficContext(scenario.dt, scenario.own_ship.length, make_vessel))
    call("traffic", 0.0, traffic.reset, scenario.obstacle_states(), rng)
    return traffic


SENSING_INPUTS = "the own ship's state eta, nu, the true traffic or the measurements"


class Sensing:
    """The own ship's sensor and tracker for one run: the truth measured, the measurements tracked, both checked.

    Parameters
    ----------
    sensor, tracker
        The scenario's components (reset here).
    names
        The traffic's vessel names, in the truth's order.
    seed
        The run's seed: the sensor's and the tracker's generators are drawn from it on streams of their own.
    dt
        The sampling period (s).
    """

    def __init__(self, sensor: Sensor, tracker: Tracker, names: tuple[str, ...], seed: int, dt: float) -> None:
        self.sensor, self.tracker = sensor, tracker
        call("sensor", 0.0, sensor.reset, names, np.random.default_rng([seed, 0x5E45]), dt)
        call("tracker", 0.0, tracker.reset, np.random.default_rng([seed, 0x7AC4]), dt)
        #: the measurements of the last sample
        self.measurements: Measurements = Measurements.empty(0.0)

    def see(self, t: float, eta: Array, nu: Array, truth: Obstacles) -> Obstacles:
        """The tracks the policy sees at ``t`` (s): the sensor measures ``truth``, the tracker updates; read-only views."""
        m = call("sensor", t, self.sensor.measure, t, eta, nu, readonly_obstacles(truth), given=SENSING_INPUTS)
        if not isinstance(m, Measurements):
            raise SimulationError(f"measure() returned {type(m).__name__}, expected Measurements", time=t, component="sensor")
        k = len(m.labels)
        shapes = [np.shape(a) for a in (m.time, m.position, m.position_cov, m.velocity, m.velocity_cov, m.length)]
        if shapes != [(k,), (k, 2), (k, 2, 2), (k, 2), (k, 2, 2), (k,)]:
            raise SimulationError(
                f"measure() gave {k} labels and arrays of shapes {shapes}, expected (k,), (k, 2), (k, 2, 2), (k, 2), "
                "(k, 2, 2), (k,)",
                time=t,
                component="sensor",
            )
        if k and not (np.isfinite(m.position).all() and np.isfinite(m.time).all() and (m.time <= t + 1e-9).all()):
            raise SimulationError(
                "measure() gave non-finite positions or times, or a time of validity after the sample", time=t, component="sensor"
            )
        self.measurements = seen = Measurements(
            float(t),
            tuple(m.labels),
            readonly(m.time),
            readonly(m.position),
            readonly(m.position_cov),
            readonly(m.velocity),
            readonly(m.velocity_cov),
            readonly(m.length),
            bool(m.scanned),
        )
        tracks = call("tracker", t, self.tracker.update, t, seen, eta, nu, given=SENSING_INPUTS)
        return self._checked(t, tracks)

    @staticmethod
    def _checked(t: float, tracks: Any) -> Obstacles:
        if not isinstance(tracks, Obstacles):
            raise SimulationError(f"update() returned {type(tracks).__name__}, expected Tracks", time=t, component="tracker")
        m = len(tracks.names)
        try:
            shapes = [np.shape(tracks.position), np.shape(tracks.velocity), np.shape(tracks.length)]
            finite = bool(np.isfinite(tracks.position).all() and np.isfinite(tracks.velocity).all())
        except TypeError:
            shapes, finite = [], False
        if shapes != [(m, 2), (m, 2), (m,)] or not finite or len(set(tracks.names)) != m:
            raise SimulationError(
                f"update() gave {m} track ids and positions, velocities, lengths of shapes {shapes}: expected unique ids, "
                f"finite ({m}, 2), ({m}, 2), ({m},)",
                time=t,
                component="tracker",
            )
        if isinstance(tracks, Tracks):
            tracks = dataclasses.replace(
                tracks, position_cov=readonly(tracks.position_cov), velocity_cov=readonly(tracks.velocity_cov)
            )
        return readonly_obstacles(tracks)


def sensing_of(scenario: Scenario, registry: Registry, seed: int) -> Sensing | None:
    """The scenario's sensor and tracker for a run seeded with ``seed``; ``None`` for the exact truth (the families'
    defaults without parameters): the policy then sees the traffic model's obstacles themselves."""
    specs = {f: scenario.component(f) for f in SENSING_FAMILIES}
    if all(s.kind == FAMILIES[f].default and not s.params for f, s in specs.items()):
        return None
    sensor = registry.build(Sensor, specs["sensor"].kind, specs["sensor"].params)
    tracker = registry.build(Tracker, specs["tracker"].kind, specs["tracker"].params)
    return Sensing(sensor, tracker, tuple(o.name for o in scenario.obstacles), seed, scenario.dt)


def _in_order(present: Sequence[str], names: Sequence[str]) -> bool:
    """``present`` is a subsequence of ``names`` (the same names, some left out, in their order)."""
    it = iter(names)
    return all(any(name == other for other in it) for name in present)


def observe(traffic: TrafficModel, t: float, n_obstacles: int, names: Sequence[str] | None = None) -> Obstacles:
    """The traffic at ``t`` (s), checked: an :class:`usvlab.Obstacles` of ``n_obstacles`` finite states; for a model whose
    vessels may be absent (:attr:`usvlab.TrafficModel.may_be_absent`) those present, in the order of ``names`` (the
    scenario's obstacles).

    Raises
    ------
    SimulationError
        Naming the traffic model, if it returns anything else.
    """
    obstacles = call("traffic", t, traffic.observe, t, given=TRAFFIC_INPUTS)
    if not isinstance(obstacles, Obstacles):
        raise SimulationError(
            f"observe() returned {type(obstacles).__name__}, expected usvlab.Obstacles", time=t, component="traffic"
        )
    if type(traffic).may_be_absent:
        if names is not None and not (tuple(obstacles.names) == tuple(names) or _in_order(obstacles.names, names)):
            raise SimulationError(
                f"observe() gave the vessels {list(obstacles.names)}, not some of the scenario's obstacles {list(names)} "
                "in their order",
                time=t,
                component="traffic",
            )
        n_obstacles = len(obstacles.names)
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


class _Episode:
    """What one episode is made of, built afresh by every :meth:`Simulation.reset` (nothing is reused)."""

    __slots__ = (
        "chart",
        "edges",
        "environment",
        "error",
        "grounded",
        "obstacles",
        "reacts",
        "rec",
        "scenario",
        "sensing",
        "tracks",
        "traffic",
        "vessel",
    )

    def __init__(self, scenario: Scenario, registry: Registry, seed: int) -> None:
        rng = np.random.default_rng(seed)
        self.scenario = scenario
        self.environment = environment_of(scenario, registry, seed)
        self.chart = chart_of(scenario)
        self.edges = self.chart.edges if len(self.chart) else None
        self.traffic = traffic_model(scenario, registry, rng, self.environment, self.chart)
        self.reacts = type(self.traffic).advance is not TrafficModel.advance
        self.vessel = own_vessel(scenario, registry, rng, self.environment, self.chart)
        self.rec = Recorder(tuple(o.name for o in scenario.obstacles), self.environment, self.edges is not None)
        self.obstacles = observe(self.traffic, 0.0, len(self.rec.names), self.rec.names)
        self.sensing = sensing_of(scenario, registry, seed)
        self.tracks: Obstacles | None = None  # what the policy saw at the last step (with a sensing layer)
        self.error: SimulationError | None = None
        self.grounded: float | None = None  # the time the own ship's hull touched land


class Simulation:
    """One scenario simulated a sampling period at a time, by :meth:`step`.

    ``reset()`` starts an episode, every ``step()`` runs one sampling period ``T`` (the
    scenario's ``dt``), :attr:`done` says when the episode has ended, :meth:`result` is the
    :class:`usvlab.RunResult` of the steps so far.  Stepped to its end without decisions of
    its own, an episode is exactly :func:`usvlab.run`'s run of the scenario::

        sim = usvlab.Simulation(scenario)
        sim.reset()
        while not sim.done:
            sim.step()               # or sim.step(usvlab.AvoidanceDecision(...))
        sim.result().metrics

    Parameters
    ----------
    scenario
        The scenario (validated, :func:`usvlab.load_scenario`).
    registry
        Where the components come from; ``None``: the default registry of the installed plugins.
    """

    def __init__(self, scenario: Scenario, registry: Registry | None = None) -> None:
        if not isinstance(scenario, Scenario):
            raise UsvlabError(f"Simulation needs a usvlab.Scenario (usvlab.load_scenario), not {type(scenario).__name__}")
        self.scenario = scenario
        self.registry = default_registry() if registry is None else registry
        self._dt, self._last, self._stop_at_goal = scenario.dt, scenario.n_steps, scenario.engine.stop_at_goal
        self._n_obstacles = len(scenario.obstacles)
        self._episode: _Episode | None = None
        self._k = 0  # index of the sample the state is at
        self._t = 0.0  # its time, round(k dt, 9) s
        self._done = False
        self._wall0 = 0.0  # perf_counter() at the start of the episode (s)
        self._wall = 0.0  # wall seconds of the episode, once it is over

    # -- episodes ----------------------------------------------------------------------------
    def reset(self, seed: int | None = None) -> None:
        """Start an episode at ``t = 0``: the traffic model and the own ship built afresh, the first traffic observed.

        Parameters
        ----------
        seed
            Seed of the episode's random generator (``0`` to ``2**63 - 1``); ``None``: the
            scenario's ``seed``.  The same seed gives the same episode, bit for bit; the seed is
            recorded in the scenario of :meth:`result`.

        Raises
        ------
        UsvlabError
            If ``seed`` is not an integer from 0 to ``2**63 - 1`` (a :class:`usvlab.ConfigError`
            if it is out of that range).
        SimulationError
            If a component fails while it is bound or reset, or the first observation fails.
        """
        scenario = self.scenario
        if seed is not None:
            if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
                raise UsvlabError(f"the seed must be an integer from 0 to 2**63 - 1, not {seed!r}")
            if int(seed) != scenario.seed:
                scenario = scenario.with_changes({"seed": int(seed)}, registry=self.registry)
        self._episode = None  # a failed reset leaves no episode behind
        self._k, self._t, self._done = 0, 0.0, False
        self._episode = _Episode(scenario, self.registry, scenario.seed)
        self._wall0 = time.perf_counter()

    def step(self, decision: AvoidanceDecision | None = None) -> None:
        """Run one sampling period from :attr:`time` ``t``: observe, decide, record, then advance to ``t + T``.

        The traffic observed at ``t`` (:attr:`obstacles`) is handed to the own ship, whose
        guidance law updates and guides, whose avoidance policy decides (or not, see
        ``decision``) and whose controller turns the decision into forces; the step is
        recorded; then, unless the episode ends here (the goal reached with
        ``engine.stop_at_goal``, or the last sample ``t = duration``), the traffic and the own
        ship advance to ``t + T`` and the traffic is observed there.

        Parameters
        ----------
        decision
            The decision for this sample instead of the policy's (the policy is not asked):
            reference speed (m/s), heading (rad), yaw rate (rad/s), and a mode that must be one
            of the policy's :attr:`modes` (it is recorded, and counts as avoiding unless it is
            one of the policy's passive modes).  ``None``: the policy decides.

        Raises
        ------
        UsvlabError
            If there is no episode (call :meth:`reset`), the episode is over, or ``decision``
            is not a finite :class:`usvlab.AvoidanceDecision` in one of the policy's modes
            (nothing has run then: the episode goes on as if the call had not been made).
        SimulationError
            If a component fails, or the state becomes non-finite or diverges; the message gives
            the time and the component, and the episode is over.
        """
        ep = self._episode
        if ep is None or self._done:
            raise UsvlabError(self._why_no_step())
        t, vessel, obstacles = self._t, ep.vessel, ep.obstacles
        try:
            seen = obstacles
            if ep.sensing is not None:  # the policy sees the tracks; the record keeps the truth, and the tracks beside it
                seen = ep.tracks = ep.sensing.see(t, vessel.eta, vessel.nu, obstacles)
            if decision is None:
                vessel.decide(t, seen)
            else:
                vessel.decide(t, seen, self._checked(decision))
            ep.rec.record(t, vessel, obstacles)
            if ep.sensing is not None:
                ep.rec.record_tracks(seen)
            grounded = False
            if ep.edges is not None:
                eta = vessel.eta
                d = point_distance(float(eta[0]), float(eta[1]), ep.edges)
                ep.rec.land_distance.append(d)
                grounded = d < 0.5 * vessel.length
                if grounded:
                    ep.grounded = t
            k = self._k
            if grounded or k == self._last or (self._stop_at_goal and vessel.guidance.finished):
                self._wall, self._done = time.perf_counter() - self._wall0, True
            else:
                if ep.reacts:  # a closed-form model (no advance of its own) has nothing to do here
                    call("traffic", t, ep.traffic.advance, t, self._dt, vessel.eta, vessel.nu, given=TRAFFIC_INPUTS)
                vessel.advance(t)
                if not ep.environment.calm:
                    call("disturbance", t, ep.environment.advance, t, self._dt)
                self._k = k = k + 1
                self._t = t = round(k * self._dt, 9)
                ep.obstacles = observe(ep.traffic, t, self._n_obstacles, ep.rec.names)
        except SimulationError as exc:
            ep.error, self._wall, self._done = exc, time.perf_counter() - self._wall0, True
            raise

    def _checked(self, decision: AvoidanceDecision) -> AvoidanceDecision:
        """``decision`` if it is a finite decision in one of the policy's modes; a :class:`UsvlabError` otherwise."""
        if not isinstance(decision, AvoidanceDecision):
            raise UsvlabError(f"step() takes a usvlab.AvoidanceDecision (or None), not {type(decision).__name__}")
        policy = self.vessel.avoidance
        if decision.mode not in policy.modes:
            raise UsvlabError(
                f"the decision's mode {decision.mode!r} is not one of the modes of the {describe(policy, 'policy')}: "
                f"{', '.join(map(repr, policy.modes))}"
            )
        try:
            values = [float(decision.speed), float(decision.heading), float(decision.yaw_rate)]
        except (TypeError, ValueError) as exc:
            raise UsvlabError(f"the decision's speed, heading and yaw rate must be numbers: {exc}") from None
        if not all(map(math.isfinite, values)):
            raise UsvlabError(f"the decision's speed, heading and yaw rate must be finite, not {values}")
        return decision

    def _why_no_step(self) -> str:
        ep = self._episode
        if ep is None:
            return "no episode has started: call reset() first"
        if ep.error is not None:
            return f"the episode stopped with an error ({ep.error}); call reset() to start another"
        return f"the episode ended at t = {self._t:g} s after {ep.rec.n} steps; call reset() to start another"

    # -- what there is to see ----------------------------------------------------------------
    def _live(self) -> _Episode:
        if self._episode is None:
            raise UsvlabError("no episode has started: call reset() first")
        return self._episode

    @property
    def time(self) -> float:
        """Simulated time ``t`` (s) of the present state: the sample the next :meth:`step` runs."""
        return self._t

    @property
    def done(self) -> bool:
        """The episode has ended: the last sample, the goal reached with ``engine.stop_at_goal``, or an error."""
        return self._done

    @property
    def compiled_step(self) -> bool:
        """The own ship steps through a plugin's compiled step (hook ``usvlab_fused_step``, ``engine.compiled_step``)."""
        return self._live().vessel.fused is not None

    @property
    def chart(self) -> Chart:
        """The static obstacles (land) of this episode; empty in open water."""
        return self._live().chart

    @property
    def grounded(self) -> bool:
        """The own ship's hull touched land in this episode (which ended there)."""
        return self._episode is not None and self._episode.grounded is not None

    @property
    def step_count(self) -> int:
        """Steps run in this episode (rows of :meth:`result`'s trajectory)."""
        return 0 if self._episode is None else self._episode.rec.n

    @property
    def own_state(self) -> tuple[Array, Array]:
        """The own ship's pose ``eta = [x, y, psi]`` (m, m, rad) and body velocities ``nu = [u, v, r]``
        (m/s, m/s, rad/s) at :attr:`time`: read-only arrays of shape ``(3,)``."""
        vessel = self._live().vessel
        return vessel.eta, vessel.nu

    @property
    def obstacles(self) -> Obstacles:
        """The true traffic at :attr:`time`: read-only positions ``(m, 2)`` (m) and NED velocities ``(m, 2)``
        (m/s), lengths ``(m,)`` (m), one row per obstacle.  With the default sensing (``ground_truth``,
        ``none``) this is what the policy sees; otherwise it sees :attr:`tracks`."""
        return readonly_obstacles(self._live().obstacles)

    @property
    def tracks(self) -> Obstacles:
        """What the policy saw at the last :meth:`step`: the tracker's :class:`usvlab.contract.sensing.Tracks`
        (track ids, estimates, covariances); with the default sensing, the truth at :attr:`time`."""
        ep = self._live()
        return readonly_obstacles(ep.obstacles) if ep.sensing is None or ep.tracks is None else ep.tracks

    @property
    def modes(self) -> tuple[str, ...]:
        """The avoidance policy's modes: what a decision handed to :meth:`step` may be in."""
        return tuple(self.vessel.avoidance.modes)

    @property
    def vessel(self) -> ClosedLoopVessel:
        """The own ship of this episode (its components, its last command and decision)."""
        return self._live().vessel

    @property
    def traffic(self) -> TrafficModel:
        """The traffic model of this episode."""
        return self._live().traffic

    @property
    def wall_time(self) -> float:
        """Wall-clock seconds (s) from the start of the episode (the end of :meth:`reset`) to its end, or to now
        while it runs: for :func:`usvlab.sim.engine.simulate`, the loop's time; stepped by a caller, the
        caller's time between the steps counts too (no clock is read at every step)."""
        return self._wall if self._done else time.perf_counter() - self._wall0

    def trajectory(self) -> pd.DataFrame:
        """The trajectory table of the steps so far (a fresh frame: one row per step)."""
        ep = self._live()
        return ep.rec.frame(ep.vessel.avoidance.modes)

    def result(self) -> RunResult:
        """The episode so far as a :class:`usvlab.RunResult`: its scenario (with the episode's seed), the
        trajectory table of the steps run and the metrics of :func:`usvlab.contract.trajectory.compute_metrics`.

        Raises
        ------
        UsvlabError
            Before the first step (there is no trajectory yet).
        """
        ep = self._live()
        if ep.rec.n == 0:
            raise UsvlabError("no step has run yet: call step() first")
        df = self.trajectory()
        return RunResult(ep.scenario, df, compute_metrics(ep.scenario, df, self.wall_time, self.compiled_step))
