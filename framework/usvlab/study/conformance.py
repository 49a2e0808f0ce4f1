"""Conformance checks every component must pass (``usvlab check``).

:func:`check_component` instantiates a registered component with its default parameters and
runs its family's check (named in :mod:`usvlab.contract.families`): shapes of the batch interfaces,
batch and single-row evaluation agreeing, finite outputs, declared modes; then that every
parameter is documented, and that a short closed-loop run with the component swapped into a
reference scenario is deterministic.  It returns the problems found (none means the component
conforms).  :func:`plugin_problems` lists the plugins that could not be loaded at all.
"""

from __future__ import annotations

import dataclasses
import inspect
import itertools
import math
import tempfile
from collections.abc import Callable, Mapping
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from ..contract.components import (
    AvoidancePolicy,
    Component,
    Controller,
    GuidanceCommand,
    GuidanceLaw,
    Obstacles,
    PlantModel,
    RecordedTraffic,
    TrafficContext,
    TrafficModel,
)
from ..contract.defaults import DEFAULT_POLICIES
from ..contract.environment import Disturbance, DisturbanceEstimate
from ..contract.extensions import Metric, ScenarioGenerator
from ..contract.families import ALL_FAMILIES, FAMILIES
from ..contract.integrators import INTEGRATORS
from ..contract.learning import Reward, RewardEpisode, RewardStep
from ..contract.rollout import ReferenceRollout
from ..contract.sensing import Measurements, Sensor, Tracker
from ..sim.config import config_hash, resolve_scenario
from ..sim.engine import simulate
from ..sim.registry import Registry
from ..sim.vessel import RunSettings, bound_policy, vessel_factory
from .evaluation import run_record
from .suite import generator_context

REFERENCE_SCENARIO: dict[str, Any] = {
    "name": "conformance",
    "duration": 20.0,
    "own_ship": {"position": [0.0, 0.0], "heading": 0.1, "speed": 3.0, "waypoints": [[0.0, 0.0], [150.0, 20.0], [300.0, 0.0]]},
    "obstacles": [
        {"name": "A", "position": [120.0, 10.0], "heading": 3.1, "speed": 2.0},
        {"name": "B", "position": [60.0, 60.0], "heading": -1.8, "speed": 1.5},
    ],
}

Problems = list[str]


def _test_disturbance(plant: PlantModel) -> DisturbanceEstimate:
    """The disturbance compiled rollouts are checked in besides calm water: a current, and a force in NED and a
    moment of a size the plant's inertia bears (accelerations of a few cm/s^2)."""
    M = np.asarray(plant.mass_matrix(), dtype=float)
    return DisturbanceEstimate(np.array([0.4, -0.3]), 0.04 * M[0, 0] * np.array([0.5, -1.0]), 0.002 * M[2, 2])


def _states(rng: np.random.Generator, n: int) -> tuple[np.ndarray, np.ndarray]:
    eta = np.column_stack([rng.uniform(-100, 100, n), rng.uniform(-100, 100, n), rng.uniform(-np.pi, np.pi, n)])
    nu = np.column_stack([rng.uniform(0, 6, n), rng.uniform(-0.5, 0.5, n), rng.uniform(-0.2, 0.2, n)])
    return eta, nu


def _batch_agrees(fn: Callable[[slice], np.ndarray], n: int) -> bool:
    full = fn(slice(0, n))
    return all(np.allclose(fn(slice(i, i + 1))[0], full[i], rtol=1e-10, atol=1e-10) for i in range(n))


def check_plant(obj: Component, rng: np.random.Generator, registry: Registry) -> Problems:
    """A plant: ``M`` symmetric positive definite, ``nu_dot``/``eta_dot`` of shape ``(n, 3)``, batch = rows."""
    assert isinstance(obj, PlantModel)
    problems: Problems = []
    M = np.asarray(obj.mass_matrix())
    if M.shape != (3, 3):
        problems.append(f"mass_matrix() has shape {M.shape}, expected (3, 3)")
    elif not np.allclose(M, M.T) or np.any(np.linalg.eigvalsh(0.5 * (M + M.T)) <= 0):
        problems.append("mass_matrix() is not symmetric positive definite")
    eta, nu = _states(rng, 8)
    tau = rng.normal(0, 2000, (8, 3))
    out = obj.nu_dot(eta, nu, tau)
    if np.shape(out) != (8, 3) or not np.all(np.isfinite(out)):
        problems.append(f"nu_dot returned shape {np.shape(out)} or non-finite values, expected finite (8, 3)")
    elif not _batch_agrees(lambda s: obj.nu_dot(eta[s], nu[s], tau[s]), 8):
        problems.append("nu_dot: batch and single-row evaluation disagree")
    if np.shape(obj.eta_dot(eta, nu)) != (8, 3):
        problems.append("eta_dot does not return (n, 3)")
    return problems


def check_traffic(obj: Component, rng: np.random.Generator, registry: Registry) -> Problems:
    """A traffic model: ``observe`` gives the vessels it was reset with, finite after ``advance``."""
    assert isinstance(obj, TrafficModel)

    problems: Problems = []
    states = resolve_scenario(REFERENCE_SCENARIO, registry=registry).obstacle_states()
    obj.bind(TrafficContext(0.1, 8.0, vessel_factory(registry, RunSettings())))
    obj.reset(states, rng)
    o = obj.observe(0.0)
    if not isinstance(o, Obstacles):
        return [f"observe() returned {type(o).__name__}, expected usvlab.Obstacles"]
    if o.names != ("A", "B") or o.position.shape != (2, 2) or o.velocity.shape != (2, 2) or o.length.shape != (2,):
        problems.append("observe(0) shapes or names do not match the two obstacles given")
    elif not np.allclose(o.position, [s.position for s in states]):
        problems.append("observe(0) positions differ from the initial positions")
    obj.advance(0.0, 0.1, np.array([0.0, 0.0, 0.1]), np.array([3.0, 0.0, 0.0]))
    later = obj.observe(0.1)
    if not (np.all(np.isfinite(later.position)) and np.all(np.isfinite(later.velocity))):
        problems.append("observe(0.1) after advance() is not finite")
    return problems


def check_recorded_traffic(registry: Registry, kind: str, cls: type[RecordedTraffic]) -> Problems:
    """A traffic model replaying a recording (it needs a file, so it is checked on its own example recording): the
    recording summarised, a scenario cut from it loaded, the vessels observed at every step some of the scenario's
    obstacles in their order with finite states, and two runs alike."""
    # long: one example recording through the model's three tools and two closed-loop runs
    problems: Problems = []
    with tempfile.TemporaryDirectory(prefix="usvlab-check-") as tmp:
        folder = Path(tmp)
        try:
            path, origin = cls.example_recording(folder)
            info = cls.summarise(path)
            if not isinstance(info, dict) or not info.get("vessels"):
                problems.append("summarise() of the example recording names no vessel")
            data = cls.cut_scenario(
                path, origin=origin, start=None, duration=30.0, route=None, speed=5.0, name="check", file=path.name
            )
            sc = resolve_scenario(data, source=f"conformance scenario of traffic {kind!r}", registry=registry, base_dir=folder)
        except Exception as exc:
            return problems + [f"the example recording could not be replayed: {type(exc).__name__}: {exc}"]
        names = tuple(o.name for o in sc.obstacles)
        with tempfile.TemporaryDirectory(prefix="usvlab-check-") as elsewhere:  # the loaded scenario is self-contained
            try:
                again = resolve_scenario(sc.model_dump(mode="json"), registry=registry, base_dir=Path(elsewhere))
                if config_hash(again) != config_hash(sc):
                    problems.append("the loaded scenario loads again as another scenario (not self-contained)")
            except Exception as exc:
                problems.append(f"the loaded scenario does not load again without the recording: {type(exc).__name__}: {exc}")
        try:
            model = registry.build(TrafficModel, kind, sc.components.traffic.params)
            model.bind(TrafficContext(sc.dt, sc.own_ship.length, vessel_factory(registry, RunSettings())))
            model.reset(sc.obstacle_states(), np.random.default_rng(0))
            for k in range(0, 300, 10):
                o = model.observe(k * sc.dt)
                order = iter(names)
                if not all(any(n == m for m in order) for n in o.names):
                    problems.append(f"observe({k * sc.dt:g}) gave {list(o.names)}, not some of {list(names)} in order")
                    break
                finite = np.isfinite(o.position).all() and np.isfinite(o.velocity).all() and np.isfinite(o.length).all()
                if o.position.shape != (len(o.names), 2) or o.velocity.shape != (len(o.names), 2) or not finite:
                    problems.append(f"observe({k * sc.dt:g}) shapes or values are not finite ({len(o.names)}, 2)")
                    break
            a = simulate(sc, registry).trajectory
            b = simulate(sc, registry).trajectory
        except Exception as exc:
            return problems + [f"replaying the example recording failed: {type(exc).__name__}: {exc}"]
    if not a.drop(columns="mode").equals(b.drop(columns="mode")):
        problems.append("two replays of the same scenario differ (not deterministic)")
    return problems


def _rows_of_loads(obj: Disturbance, t: float, eta: np.ndarray, nu: np.ndarray, rows: slice) -> np.ndarray:
    return np.asarray(obj.loads(t, eta[rows], nu[rows], 8.0))


def check_disturbance(obj: Component, rng: np.random.Generator, registry: Registry) -> Problems:
    """A disturbance: a current of shape ``(2,)`` or loads of shape ``(n, 3)`` (or both), finite before and after
    ``advance``, batch = rows, and the same realisation from the same seed."""
    assert isinstance(obj, Disturbance)
    problems: Problems = []
    eta, nu = _states(rng, 5)

    def sample() -> list[np.ndarray]:
        out = []
        for t in (0.0, 0.1):
            current, loads = obj.current(t), obj.loads(t, eta, nu, 8.0)
            if current is not None:
                out.append(np.asarray(current, dtype=float))
                if np.shape(current) != (2,) or not np.all(np.isfinite(current)):
                    problems.append(f"current() returned shape {np.shape(current)} or non-finite values, expected finite (2,)")
            if loads is not None:
                out.append(np.asarray(loads, dtype=float))
                if np.shape(loads) != (5, 3) or not np.all(np.isfinite(loads)):
                    problems.append(f"loads() returned shape {np.shape(loads)} or non-finite values, expected finite (5, 3)")
                elif not _batch_agrees(partial(_rows_of_loads, obj, t, eta, nu), 5):
                    problems.append("loads: batch and single-row evaluation disagree")
            obj.advance(t, 0.1)
        return out

    obj.reset(np.random.default_rng(7), 0.1)
    first = sample()
    obj.reset(np.random.default_rng(7), 0.1)
    again = sample()
    if not problems and not all(np.array_equal(a, b) for a, b in zip(first, again)):
        problems.append("the same seed gave another realisation (all randomness must come from reset's rng)")
    return sorted(set(problems))


def check_guidance(obj: Component, rng: np.random.Generator, registry: Registry) -> Problems:
    """A guidance law: ``guide`` fields of shape ``(n,)``, finite, batch = rows; typed properties."""
    assert isinstance(obj, GuidanceLaw)
    obj.reset(np.asarray(REFERENCE_SCENARIO["own_ship"]["waypoints"], dtype=float), 3.0)
    eta, nu = _states(rng, 6)
    obj.update(0.0, eta[0], nu[0], 0.1)
    cmd = obj.guide(0.0, eta, nu)
    if not isinstance(cmd, GuidanceCommand):
        return [f"guide() returned {type(cmd).__name__}, expected usvlab.GuidanceCommand"]
    for field in ("speed", "heading", "yaw_rate", "cross_track_error"):
        v = np.asarray(getattr(cmd, field))
        if v.shape != (6,) or not np.all(np.isfinite(v)):
            return [f"guide().{field} has shape {v.shape} or non-finite values, expected finite (6,)"]
    problems: Problems = []

    def rows(s: slice) -> np.ndarray:
        c = obj.guide(0.0, eta[s], nu[s])
        return np.column_stack([c.heading, c.speed])

    if not _batch_agrees(rows, 6):
        problems.append("guide: batch and single-row evaluation disagree")
    if not isinstance(obj.finished, (bool, np.bool_)) or not isinstance(obj.active_leg, (int, np.integer)):
        problems.append("finished must be a bool and active_leg an int")
    return problems


def check_controller(obj: Component, rng: np.random.Generator, registry: Registry) -> Problems:
    """A controller: ``control`` of shape ``(n, 3)``, finite, pure and vectorised."""
    assert isinstance(obj, Controller)
    obj.bind(registry.build(PlantModel, FAMILIES["plant"].default))
    eta, nu = _states(rng, 6)
    u, psi, r = rng.uniform(0, 6, 6), rng.uniform(-3, 3, 6), np.zeros(6)
    tau = obj.control(eta, nu, u, psi, r)
    if np.shape(tau) != (6, 3) or not np.all(np.isfinite(tau)):
        return [f"control() returned shape {np.shape(tau)} or non-finite values, expected finite (6, 3)"]
    if not _batch_agrees(lambda s: obj.control(eta[s], nu[s], u[s], psi[s], r[s]), 6):
        return ["control: batch and single-row evaluation disagree (must be pure and vectorised)"]
    return []


def check_avoidance(obj: Component, rng: np.random.Generator, registry: Registry) -> Problems:
    """A policy: declared passive modes, the command passed through without obstacles, determinism."""
    assert isinstance(obj, AvoidancePolicy)

    cls = type(obj)
    problems: Problems = []
    passive = set(cls.passive_modes)
    if not passive:
        problems.append("passive_modes is empty: declare which modes mean 'following the path'")
    elif not passive <= set(cls.modes):
        problems.append(
            f"passive_modes {sorted(passive)} are not all in modes {cls.modes}: declare which of its "
            "modes mean 'following the path' (class attribute passive_modes)"
        )
    pol = bound_policy(registry, cls.kind)
    eta, nu = np.array([0.0, 0.0, 0.0]), np.array([4.0, 0.0, 0.0])
    cmd = GuidanceCommand(np.array([4.0]), np.array([0.2]), np.zeros(1), np.zeros(1))
    d = pol.decide(0.0, eta, nu, Obstacles.empty(), cmd)
    if d.mode not in cls.modes:
        problems.append(f"mode {d.mode!r} not in {cls.modes}")
    elif d.mode not in passive:
        problems.append(f"with no obstacle the mode must be passive, got {d.mode!r}")
    if (d.speed, d.heading) != (4.0, 0.2):
        problems.append("with no obstacle the guidance's (u_d, psi_d) must pass through")
    obs = Obstacles(("A",), np.array([[150.0, 0.0]]), np.array([[-3.0, 0.0]]), np.array([8.0]))
    a = pol.decide(0.0, eta, nu, obs, cmd)
    b = bound_policy(registry, cls.kind).decide(0.0, eta, nu, obs, cmd)
    if not (np.isfinite(a.speed) and np.isfinite(a.heading)) or a.mode not in cls.modes:
        problems.append("decision with a head-on obstacle is not finite or has an unknown mode")
    if (a.speed, a.heading, a.mode) != (b.speed, b.heading, b.mode):
        problems.append("two fresh instances decide differently on the same input")
    return problems


def check_component(registry: Registry, family: str, kind: str) -> Problems:
    """Problems of component ``kind`` of ``family``; an empty list means it conforms."""
    info = registry.info(family, kind)
    problems: Problems = []
    for fname, f in info.cls.Params.model_fields.items():
        if not f.description:
            problems.append(f"parameter {fname!r} has no description (units and meaning)")
    if family == "traffic" and isinstance(info.cls, RecordedTraffic):
        return problems + check_recorded_traffic(registry, kind, info.cls)
    try:
        obj = info.cls()
    except Exception as exc:
        return problems + [f"cannot be built with its default parameters: {type(exc).__name__}: {exc}"]
    name = ALL_FAMILIES[family].check
    if not name:
        return problems
    check: Callable[[Component, np.random.Generator, Registry], Problems] = globals()[name]
    try:
        problems += check(obj, np.random.default_rng(0), registry)
    except Exception as exc:
        problems.append(f"interface call failed: {type(exc).__name__}: {exc}")
    if family in ("plant", "controller"):
        problems += check_compiled_rollouts(registry, family, kind)
    if family in FAMILIES:
        problems += _check_closed_loop(registry, family, kind)
    return problems


def check_compiled_rollouts(registry: Registry, family: str, kind: str) -> Problems:
    """A compiled closed-loop rollout a plugin offers for this plant (or controller), with the default
    controller (or plant), must agree with :class:`usvlab.contract.rollout.ReferenceRollout`, which goes through
    the components' own methods: a compiled kernel that would ignore a subclass's override of
    ``nu_dot``, ``eta_dot`` or ``control`` is caught here, for every integrator.
    """

    plant = registry.build(PlantModel, kind if family == "plant" else FAMILIES["plant"].default)
    controller = registry.build(Controller, kind if family == "controller" else FAMILIES["controller"].default)
    controller.bind(plant)
    rng = np.random.default_rng(1)
    eta0, nu0 = np.array([0.0, 0.0, 0.2]), np.array([3.0, 0.1, 0.0])
    speeds, headings = rng.uniform(0.0, 6.0, 12), rng.uniform(-1.5, 1.5, 12)
    problems: Problems = []
    for name, integrator in INTEGRATORS.items():
        fast = registry.closed_loop_rollout(plant, controller, name)
        if fast is None:
            continue

        def integrate(eta: Any, nu: Any, tau: Any, dt: float, tau_env: Any = None, integrator: Any = integrator) -> Any:
            return integrator(plant, eta, nu, tau, dt) if tau_env is None else integrator(plant, eta, nu, tau, dt, tau_env)

        reference = ReferenceRollout(controller, integrate)
        err = 0.0
        # calm water, and a current with an environmental force if the plant takes loads (nu_dot's tau_env)
        takes_loads = "tau_env" in inspect.signature(plant.nu_dot).parameters
        disturbances = (None, _test_disturbance(plant)) if takes_loads else (None,)
        # the heading's settling alone, and with the speed's
        for dist, speed_tolerance in itertools.product(disturbances, (math.inf, 0.1)):
            a = fast(eta0, nu0, speeds, headings, 0.1, np.radians(1.0), 200, disturbance=dist, speed_tolerance=speed_tolerance)
            b = reference(
                eta0, nu0, speeds, headings, 0.1, np.radians(1.0), 200, disturbance=dist, speed_tolerance=speed_tolerance
            )
            pairs = ((a.t, b.t), (a.eta, b.eta), (a.nu, b.nu))
            # np.max, not max(): a NaN (a rollout that diverged) must fail the check below, not vanish
            err = float(np.max([err, *(float(np.max(np.abs(np.asarray(x) - np.asarray(y)))) for x, y in pairs)]))
        if not err <= 1e-6:
            problems.append(
                f"the compiled rollout offered for plant {type(plant).__name__} with controller {type(controller).__name__} "
                f"and integrator {name!r} ({type(fast).__name__}) disagrees with the reference rollout by {err:.3g}: "
                "it ignores what these components compute (an overridden method?); offer it only for the exact classes"
            )
    return problems


def check_metric(obj: Component, rng: np.random.Generator, registry: Registry) -> Problems:
    """A metric: returns a mapping of declared columns with table-cell values, the same on the same run."""

    assert isinstance(obj, Metric)
    problems: Problems = []
    if not obj.columns:
        problems.append("declares no columns (Metric.columns)")
    data = {**REFERENCE_SCENARIO, "components": {"avoidance": {"kind": DEFAULT_POLICIES[0]}}}
    sc = resolve_scenario(data, source="conformance", registry=registry)
    res = simulate(sc, registry)
    values = obj.compute(run_record(sc, res.trajectory, res.wall_time, registry))
    again = obj.compute(run_record(sc, res.trajectory, res.wall_time, registry))
    if not isinstance(values, dict):
        return problems + [f"compute() returned {type(values).__name__}, not a dict"]
    extra = sorted(set(values) - set(obj.columns))
    if extra:
        problems.append(f"returns undeclared columns: {', '.join(extra)}")
    for k, v in values.items():
        if not isinstance(v, float | int | bool | str | dict | list | type(None)):
            problems.append(f"column {k!r} has a value of type {type(v).__name__} (not a table cell)")
    if values != again:
        problems.append("two computations on the same run differ")
    return problems


#: The fields of a :class:`RewardStep` with one entry per row (all but ``dt``).
_ROW_FIELDS = tuple(f.name for f in dataclasses.fields(RewardStep) if f.name != "dt")
#: The rows, obstacle slots and steps of the synthetic episodes a reward is checked on.
REWARD_ROWS, REWARD_SLOTS, REWARD_STEPS = 6, 4, 12


def _reward_episodes(rng: np.random.Generator, n: int, d_min: np.ndarray, dt: float) -> list[RewardEpisode]:
    route = np.asarray(REFERENCE_SCENARIO["own_ship"]["waypoints"], dtype=float)
    return [RewardEpisode(route, float(d), dt, float(rng.uniform(4.0, 8.0)), 0.5) for d in d_min]


def _reward_case(
    rng: np.random.Generator, n: int, m: int, k: int, dt: float = 0.5
) -> tuple[list[RewardEpisode], list[RewardStep]]:
    """The episodes of ``n`` rows and ``k`` consecutive steps of them: the own ship turning and changing speed a
    little, ``m`` obstacle slots (some absent, one row with none) on courses that pass the own ship within a few
    ``d_min`` in the next seconds (some during the steps), so that encounters arise, hold and open."""
    eta, nu = _states(rng, n)
    course = rng.uniform(-np.pi, np.pi, (n, m))
    vel = rng.uniform(0.5, 5.0, (n, m))[..., None] * np.stack([np.cos(course), np.sin(course)], axis=-1)
    dv = nu[:, None, :1] * np.stack([np.cos(eta[:, 2]), np.sin(eta[:, 2])], axis=-1)[:, None, :] - vel
    across = np.stack([-dv[..., 1], dv[..., 0]], axis=-1) / np.maximum(np.hypot(dv[..., 0], dv[..., 1]), 1e-9)[..., None]
    t_cpa, d_cpa = rng.uniform(-2.0, 40.0, (n, m)), rng.uniform(-120.0, 120.0, (n, m))
    pos = eta[:, None, :2] + d_cpa[..., None] * across + dv * t_cpa[..., None]
    present = rng.random((n, m)) < 0.7
    d_min = rng.uniform(30.0, 80.0, n)
    present[0] = False  # a row without obstacles
    if m:
        present[-1, 0] = True  # and one with at least one
    steps = []
    for _ in range(k):
        before, nu_before = eta.copy(), nu.copy()
        nu = nu_before + np.column_stack([rng.uniform(-0.3, 0.3, n), np.zeros(n), rng.uniform(-0.2, 0.2, n)])
        velocity = np.column_stack([nu[:, 0] * np.cos(before[:, 2]), nu[:, 0] * np.sin(before[:, 2])])
        eta = np.column_stack([before[:, :2] + velocity * dt, before[:, 2] + nu[:, 2] * dt])
        pos = pos + vel * dt
        steps.append(
            RewardStep(
                dt=dt,
                eta=eta,
                nu=nu,
                eta_before=before,
                nu_before=nu_before,
                velocity=velocity,
                progress=rng.uniform(-0.01, 0.02, n),
                cross_track=rng.normal(0.0, 200.0, n),
                obstacle_position=np.where(present[..., None], pos, 0.0),
                obstacle_velocity=np.where(present[..., None], vel, 0.0),
                present=present.copy(),
                contact=np.full((n, m), 10.0),
                d_min=d_min,
                collided=rng.random(n) < 0.2,
                grounded=rng.random(n) < 0.2,
                goal=rng.random(n) < 0.2,
            )
        )
    return _reward_episodes(rng, n, d_min, dt), steps


def _copy_step(step: RewardStep) -> RewardStep:
    """The step with its own arrays (a reward that writes into its input cannot spoil the next evaluation)."""
    arrays: dict[str, Any] = {f: np.array(getattr(step, f)) for f in _ROW_FIELDS}
    return RewardStep(step.dt, **arrays)


def _reward_terms(obj: Reward, case: tuple[list[RewardEpisode], list[RewardStep]]) -> list[Mapping[str, Any]]:
    """The terms of every step of ``case``, from a fresh instance of ``obj``'s class with its parameters."""
    episodes, steps = case
    fresh = type(obj)(obj.params)
    fresh.reset(len(episodes))
    fresh.start(list(range(len(episodes))), episodes)
    return [fresh.terms(_copy_step(s)) for s in steps]


def _terms_problem(terms: object, names: set[str], n: int, where: str) -> str | None:
    """What is wrong with one step's terms (``None``: they are the declared ones, finite floats of shape ``(n,)``)."""
    if not isinstance(terms, Mapping):
        return f"terms() {where} returned {type(terms).__name__}, expected a dict of the terms_of names"
    if set(terms) != names:
        missing, extra = sorted(names - set(terms)), sorted(set(terms) - names)
        return f"terms() {where} returned other names than terms_of (missing {missing}, undeclared {extra})"
    for name, value in terms.items():
        v = np.asarray(value)
        if v.shape != (n,) or not np.issubdtype(v.dtype, np.floating) or not np.all(np.isfinite(v)):
            return (
                f"terms()[{name!r}] {where} has shape {v.shape}, dtype {v.dtype} or non-finite values, "
                f"expected finite floats ({n},)"
            )
    return None


def _with_row(other: np.ndarray, mine: np.ndarray, row: int) -> np.ndarray:
    out = np.array(other)
    out[row] = mine[row]
    return out


def _dependent_row(obj: Reward, case: tuple[list[RewardEpisode], list[RewardStep]], names: set[str]) -> int | None:
    """The first row whose terms change when the other rows' episodes and inputs are redrawn (``None``: none)."""
    episodes, steps = case
    terms = _reward_terms(obj, case)
    for row in range(len(episodes)):
        m = int(steps[0].present.shape[1])
        other_episodes, other = _reward_case(np.random.default_rng(100 + row), len(episodes), m, len(steps))
        mixed = []
        for s, o in zip(steps, other, strict=True):
            arrays: dict[str, Any] = {f: _with_row(getattr(o, f), getattr(s, f), row) for f in _ROW_FIELDS}
            mixed.append(RewardStep(s.dt, **arrays))
        other_episodes[row] = episodes[row]
        again = _reward_terms(obj, (other_episodes, mixed))
        for a, b in zip(terms, again, strict=True):
            if not all(np.allclose(np.asarray(a[k])[row], np.asarray(b[k])[row], rtol=1e-10, atol=1e-12) for k in names):
                return row
    return None


def check_reward(obj: Component, rng: np.random.Generator, registry: Registry) -> Problems:
    """A reward: declared ``terms_of``, exactly those terms as finite ``(n,)`` floats on every step of a few
    synthetic episodes (and of episodes without obstacles), and rows independent of each other."""
    assert isinstance(obj, Reward)
    declared = type(obj).terms_of
    if (
        not isinstance(declared, dict)
        or not declared
        or not all(isinstance(k, str) and isinstance(v, str) for k, v in declared.items())
    ):
        return ["terms_of must be a non-empty dict {term name: description} (class attribute)"]
    names, n = set(declared), REWARD_ROWS
    case = _reward_case(rng, n, REWARD_SLOTS, REWARD_STEPS)
    for i, t in enumerate(_reward_terms(obj, case)):
        problem = _terms_problem(t, names, n, f"on step {i}")
        if problem:
            return [problem]
    problems: Problems = []
    try:
        empty = [_terms_problem(t, names, n, "without obstacles (m = 0)") for t in _reward_terms(obj, _reward_case(rng, n, 0, 2))]
        problems += [p for p in empty if p][:1]
    except Exception as exc:
        problems.append(f"terms() failed on a step without obstacles (m = 0): {type(exc).__name__}: {exc}")
    # a row's terms are its own: the other rows redrawn (episodes, states, obstacles, flags) change nothing in it
    row = _dependent_row(obj, case, names)
    if row is not None:
        problems.append(f"the terms of row {row} change when the other rows' inputs change (rows must be independent)")
    return problems


def check_generator(obj: Component, rng: np.random.Generator, registry: Registry) -> Problems:
    """A generator: the same seed gives the same scenarios, names are unique, another seed differs."""

    assert isinstance(obj, ScenarioGenerator)
    problems: Problems = []
    obj.bind(generator_context(registry))
    a = obj.generate(4, 1, registry)
    b = obj.generate(4, 1, registry)
    c = obj.generate(4, 2, registry)
    if len(a) != 4:
        problems.append(f"generate(4, ...) returned {len(a)} scenarios")
    if [s.model_dump() for s in a] != [s.model_dump() for s in b]:
        problems.append("the same seed gave different scenarios")
    if len({s.name for s in a}) != len(a):
        problems.append("scenario names are not unique")
    if [s.model_dump() for s in a] == [s.model_dump() for s in c]:
        problems.append("another seed gave the same scenarios")
    return problems


def _check_closed_loop(registry: Registry, family: str, kind: str) -> Problems:

    data = {**REFERENCE_SCENARIO, "components": {family: {"kind": kind}, **sensing_partner(registry, family, kind)}}
    try:
        sc = resolve_scenario(data, source=f"conformance scenario with {family} {kind!r}", registry=registry)
        a = simulate(sc, registry).trajectory
        b = simulate(sc, registry).trajectory
    except Exception as exc:
        return [f"closed-loop run failed: {type(exc).__name__}: {exc}"]
    if not a.drop(columns="mode").equals(b.drop(columns="mode")) or not (a["mode"] == b["mode"]).all():
        return ["two closed-loop runs of the same scenario differ (not deterministic)"]
    return []


def _sensing_truth(t: float) -> Obstacles:
    """The true traffic sensors and trackers are checked on at ``t`` (s): two vessels, one turning, one 2 km away."""
    turn = 0.05 * t
    return Obstacles(
        ("A", "B"),
        np.array([[120.0 + 3.0 * t, 10.0], [2000.0, 50.0 - 2.0 * t]]),
        np.array([[3.0 * np.cos(turn), 3.0 * np.sin(turn)], [0.0, -2.0]]),
        np.array([8.0, 12.0]),
    )


def _measure_run(sensor: Sensor, seed: int, steps: int = 60, dt: float = 0.5) -> list[Measurements]:
    sensor.reset(("A", "B"), np.random.default_rng(seed), dt)
    eta, nu = np.array([0.0, 0.0, 0.1]), np.array([3.0, 0.0, 0.0])
    return [sensor.measure(k * dt, eta, nu, _sensing_truth(k * dt)) for k in range(steps)]


def _measurements_problem(m: object, t: float, gives_states: bool) -> str | None:
    """What is wrong with one sample's measurements (``None``: consistent)."""
    if not isinstance(m, Measurements):
        return f"measure() returned {type(m).__name__}, expected usvlab.contract.sensing.Measurements"
    k = len(m.labels)
    shapes = [np.shape(a) for a in (m.time, m.position, m.position_cov, m.velocity, m.velocity_cov, m.length)]
    if shapes != [(k,), (k, 2), (k, 2, 2), (k, 2), (k, 2, 2), (k,)]:
        return f"measure() at t = {t:g} s: {k} labels and arrays of shapes {shapes}"
    if k and not (np.isfinite(m.position).all() and np.isfinite(m.time).all() and (m.time <= t + 1e-9).all()):
        return f"measure() at t = {t:g} s: non-finite positions or times, or a time of validity after the sample"
    if not set(m.labels) <= {"", "A", "B"}:
        return f"measure() labels {sorted(set(m.labels))} are neither '' (unlabelled) nor the vessels' names"
    if gives_states and k and (not all(m.labels) or not np.isfinite(m.velocity).all()):
        return "gives_states is set, but a measurement is unlabelled or has no velocity"
    return None


def check_sensor(obj: Component, rng: np.random.Generator, registry: Registry) -> Problems:
    """A sensor: consistent :class:`Measurements` (shapes, finite, valid no later than the sample, labels the vessels'
    names or ``''``; labelled states if it says it gives them) over a run, the same again from the same seed."""
    assert isinstance(obj, Sensor)
    first = _measure_run(obj, 7)
    for k, m in enumerate(first):
        problem = _measurements_problem(m, k * 0.5, type(obj).gives_states)
        if problem:
            return [problem]
    again = _measure_run(type(obj)(obj.params), 7)
    same = all(
        a.labels == b.labels and all(np.array_equal(x, y, equal_nan=True) for x, y in zip(_arrays(a), _arrays(b)))
        for a, b in zip(first, again)
    )
    return [] if same else ["the same seed gave other measurements (all randomness must come from reset's rng)"]


def _arrays(m: Measurements) -> tuple[np.ndarray, ...]:
    return (m.time, m.position, m.position_cov, m.velocity, m.velocity_cov, m.length)


def _tracker_input(t: float, labelled: bool) -> Measurements:
    """Measurements of the two vessels of :func:`_sensing_truth` at ``t``: labelled states, or unlabelled positions."""
    truth = _sensing_truth(t)
    cov = np.broadcast_to(4.0 * np.eye(2), (2, 2, 2))
    if labelled:
        return Measurements.of(
            t, truth.names, [t, t], truth.position, cov, truth.velocity, 0.01 * cov, truth.length, scanned=True
        )
    return Measurements.of(t, ("", ""), [t, t], truth.position, cov, scanned=True)


def check_tracker(obj: Component, rng: np.random.Generator, registry: Registry) -> Problems:
    """A tracker: over a run of measurements of two vessels (labelled states; also unlabelled positions unless it
    needs states) it returns :class:`usvlab.Obstacles` of unique ids with finite ``(m, 2)``, ``(m, 2)``, ``(m,)``
    arrays, holds the two vessels within 20 m at the end, and does the same again when reset."""
    assert isinstance(obj, Tracker)
    cases = (True,) if type(obj).needs_states else (True, False)
    eta, nu = np.array([0.0, 0.0, 0.1]), np.array([3.0, 0.0, 0.0])
    for labelled in cases:
        runs = []
        for _ in range(2):
            obj.reset(np.random.default_rng(3), 0.5)
            out = [obj.update(k * 0.5, _tracker_input(k * 0.5, labelled), eta, nu) for k in range(40)]
            runs.append(out)
        what = "labelled states" if labelled else "unlabelled positions"
        for k, o in enumerate(runs[0]):
            if not isinstance(o, Obstacles):
                return [f"update() returned {type(o).__name__} on {what}, expected Tracks (usvlab.Obstacles)"]
            m = len(o.names)
            shapes = [np.shape(o.position), np.shape(o.velocity), np.shape(o.length)]
            if shapes != [(m, 2), (m, 2), (m,)] or len(set(o.names)) != m or not np.isfinite(o.position).all():
                return [f"update() at t = {k * 0.5:g} s on {what}: {m} ids, shapes {shapes}, or repeated ids or non-finite"]
        last, truth = runs[0][-1], _sensing_truth(39 * 0.5)
        if len(last) != 2 or not all(np.min(np.hypot(*(last.position - p).T)) < 20.0 for p in truth.position):
            return [f"after 20 s of measurements of two vessels on {what} the tracks are not the two vessels: {last.names}"]
        if [o.position.tolist() for o in runs[0]] != [o.position.tolist() for o in runs[1]]:
            return [f"two runs on the same {what} after reset() differ (not deterministic)"]
    return []


def sensing_partner(registry: Registry, family: str, kind: str) -> dict[str, dict[str, str]]:
    """The other sensing component a closed-loop check of ``kind`` needs: a tracker that takes a sensor's unlabelled
    detections (the first registered), or nothing (the family's default fits)."""
    if family != "sensor" or getattr(registry.get(family, kind), "gives_states", True):
        return {}
    able = [k for k in registry.names("tracker") if not getattr(registry.get("tracker", k), "needs_states", False)]
    return {"tracker": {"kind": able[0]}} if able else {}


def check_all(registry: Registry) -> dict[tuple[str, str], Problems]:
    """:func:`check_component` for every registered component."""
    return {(f, n): check_component(registry, f, n) for f in registry.components for n in registry.names(f)}


def plugin_problems(registry: Registry) -> Problems:
    """One line per plugin that could not be loaded (package and reason)."""
    return [f"plugin {p.entry_point!r} from package {p.package!r} failed to load: {p.error}" for p in registry.failed]
