"""One vessel under closed-loop control: guidance, avoidance, controller, plant and integrator.

The engine steps a :class:`ClosedLoopVessel` for the own ship, and a traffic model whose
obstacles navigate themselves (``reactive``) steps one per obstacle, so every vessel gets the
same checks: each component's output has the type and shape its contract promises and is
finite, the avoidance mode is one the policy declares, and the state stays finite and within
the divergence limits.  A violation stops the run with a :class:`usvlab.SimulationError`
naming the time and the component.

Components cannot change what they are handed: the vessel's state (``eta``, ``nu``), the
obstacles, the guidance command a policy sees and the forces the plant integrates are
read-only arrays (views, no copies), so a component that writes into one stops the run with a
:class:`usvlab.SimulationError` naming it (:func:`call`) instead of silently changing the
result.  What a component may keep and change as its own (the route a guidance law is reset
with, the references handed to the controller) is a fresh copy.
"""

from __future__ import annotations

import dataclasses
import inspect
import math
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any, TypeVar

import numpy as np

from ..contract.components import (
    Array,
    AvoidanceContext,
    AvoidanceDecision,
    AvoidancePolicy,
    ClosedLoopRollout,
    Component,
    ComponentChoice,
    Controller,
    FusedStep,
    GuidanceCommand,
    GuidanceLaw,
    Obstacles,
    PlantModel,
    VesselFactory,
    VesselState,
)
from ..contract.defaults import FAMILY_DEFAULTS
from ..contract.environment import Chart
from ..contract.errors import SimulationError
from ..contract.integrators import INTEGRATORS
from ..contract.kinematics import ned_velocity, wrap_angle
from ..contract.rollout import ReferenceRollout
from .environment import Environment, Knowledge, Observer
from .registry import Registry

T = TypeVar("T")


@dataclass(frozen=True)
class RunSettings:
    """The settings every vessel of one run shares, in one record (:func:`usvlab.sim.engine.run_settings`).

    Attributes
    ----------
    dt
        Sampling period ``T`` (s): the scenario's ``dt``, the one source of it.
    integrator
        Name of the integrator (:data:`usvlab.contract.integrators.INTEGRATORS`).
    max_speed, max_yaw_rate
        Divergence limits: ``|u|, |v| <= max_speed`` (m/s), ``|r| <= max_yaw_rate`` (rad/s).
    compiled_rollout
        Hand policies a plugin's compiled closed-loop rollout when one is offered.
    compiled_step
        Step a vessel through a plugin's compiled step of its guidance, controller and plant when one
        is offered (hook ``usvlab_fused_step``).
    d_min
        The scenario's safe distance (m), :attr:`usvlab.AvoidanceContext.d_min`.
    """

    dt: float = 0.1
    integrator: str = "semi_implicit_euler"
    max_speed: float = 100.0
    max_yaw_rate: float = 10.0
    compiled_rollout: bool = True
    d_min: float = 20.0
    compiled_step: bool = True


#: What a component of each family is called in messages.
FAMILY_NOUNS: Mapping[str, str] = MappingProxyType(
    {
        "plant": "plant",
        "traffic": "traffic model",
        "guidance": "guidance law",
        "avoidance": "avoidance policy",
        "controller": "controller",
    }
)

#: What :func:`call` says each component was handed read-only.
OWN_STATE = "the own ship's state eta, nu"
POLICY_INPUTS = "the own ship's state eta, nu, the obstacles or the guidance command"
PLANT_INPUTS = "the vessel's state eta, nu or the force tau"
TRAFFIC_INPUTS = "the own ship's state eta, nu or the state of a vessel it built"


def describe(component: object, fallback: str = "") -> str:
    """``avoidance policy 'pvo'``: a component's family and kind, as messages name it."""
    if isinstance(component, Component):
        return f"{FAMILY_NOUNS.get(component.family, component.family)} {component.kind!r}"
    return fallback


def wrote_read_only(exc: BaseException) -> bool:
    """``exc`` is numpy's (or numba's) refusal to write into a read-only array."""
    text = str(exc)
    return (isinstance(exc, ValueError) and "read-only" in text) or "readonly array" in text


def call(component: str, t: float, fn: Callable[..., T], *args: Any, given: str = "", owner: str = "") -> T:
    """Call a component method; any exception becomes a :class:`SimulationError` naming ``component`` and ``t``.

    Parameters
    ----------
    component
        The family (with a prefix for a traffic vessel's components), the error's ``component``.
    t
        Simulated time (s).
    fn, args
        The method and its arguments.
    given
        What the arguments hold read-only (e.g. :data:`OWN_STATE`): a write into one of them is
        reported as such, naming ``owner``.
    owner
        The component in that message; default: the family and kind of ``fn``'s object.
    """
    try:
        return fn(*args)
    except SimulationError:
        raise
    except Exception as exc:
        if given and wrote_read_only(exc):
            who = owner or describe(getattr(fn, "__self__", None), component)
            raise SimulationError(
                f"{who} wrote into an array it was given read-only ({given}): {type(exc).__name__}: {exc}; "
                "a component must not change its inputs (copy one with np.array(a) to work on it)",
                time=t,
                component=component,
            ) from exc
        raise SimulationError(f"{type(exc).__name__}: {exc}", time=t, component=component) from exc


def readonly(a: Array) -> Array:
    """A read-only view of ``a`` (no copy); anything not an ndarray is converted to a float array first."""
    if not isinstance(a, np.ndarray):
        a = np.asarray(a, dtype=float)
    view = a.view()
    view.setflags(write=False)
    return view


# The snapshots handed to a policy are rebuilt every step.  Exactly these frozen dataclasses
# (no __post_init__, no __slots__) are filled in directly, which halves what their __init__
# costs; a subclass (which may carry more fields) is rebuilt with dataclasses.replace.
_new = object.__new__
_FILL_IN = frozenset(c for c in (Obstacles, GuidanceCommand) if not hasattr(c, "__post_init__") and "__slots__" not in c.__dict__)


def readonly_obstacles(obstacles: Obstacles) -> Obstacles:
    """The same snapshot with read-only views of its arrays (no copies) and its names as a tuple.

    Raises
    ------
    TypeError, ValueError
        If an array cannot be read as an array of numbers.
    """
    try:
        p, v, length = obstacles.position.view(), obstacles.velocity.view(), obstacles.length.view()
    except AttributeError:  # not ndarrays: converted
        p, v, length = readonly(obstacles.position), readonly(obstacles.velocity), readonly(obstacles.length)
    p.setflags(write=False)
    v.setflags(write=False)
    length.setflags(write=False)
    names = obstacles.names if type(obstacles.names) is tuple else tuple(obstacles.names)
    if type(obstacles) not in _FILL_IN:
        return dataclasses.replace(obstacles, names=names, position=p, velocity=v, length=length)
    out: Obstacles = _new(Obstacles)
    d = out.__dict__
    d["names"], d["position"], d["velocity"], d["length"] = names, p, v, length
    return out


def readonly_command(cmd: GuidanceCommand) -> GuidanceCommand:
    """The same command with read-only views of its arrays (no copies).

    Raises
    ------
    TypeError, ValueError
        If an array cannot be read as an array of numbers.
    """
    try:
        u, psi, r, e = cmd.speed.view(), cmd.heading.view(), cmd.yaw_rate.view(), cmd.cross_track_error.view()
    except AttributeError:  # not ndarrays: converted
        u, psi, r, e = readonly(cmd.speed), readonly(cmd.heading), readonly(cmd.yaw_rate), readonly(cmd.cross_track_error)
    u.setflags(write=False)
    psi.setflags(write=False)
    r.setflags(write=False)
    e.setflags(write=False)
    a = cmd.path_angle
    if a is not None:
        a = readonly(np.asarray(a, dtype=float))
    if type(cmd) not in _FILL_IN:
        return dataclasses.replace(cmd, speed=u, heading=psi, yaw_rate=r, cross_track_error=e, path_angle=a)
    out: GuidanceCommand = _new(GuidanceCommand)
    d = out.__dict__
    d["speed"], d["heading"], d["yaw_rate"], d["cross_track_error"], d["path_angle"] = u, psi, r, e, a
    return out


def _finite(values: tuple[float, ...], what: str, t: float, component: str) -> None:
    if not all(math.isfinite(v) for v in values):
        raise SimulationError(f"{what} is not finite ({[float(v) for v in values]})", time=t, component=component)


def avoidance_context(
    registry: Registry,
    plant: PlantModel,
    controller: Controller,
    settings: RunSettings = RunSettings(),
    own_length: float = 8.0,
    rng: np.random.Generator | None = None,
    route: Array | None = None,
    disturbance: Knowledge | None = None,
    chart: Chart | None = None,
) -> AvoidanceContext:
    """The context a policy is reset with.

    Parameters
    ----------
    registry
        Asked for a compiled rollout of this plant, controller and integrator (hook
        ``usvlab_closed_loop_rollout``) when ``settings.compiled_rollout`` is set.
    plant, controller
        The vessel's plant and its bound controller.
    settings
        The run's settings (integrator, ``dt``, ``d_min``, compiled rollout).
    own_length
        Hull length (m).
    rng
        Generator handed to the policy (default: seeded with 0).
    route
        The vessel's route ``(k, 2)`` (m), handed to the policy read-only.
    disturbance
        What the policy may know of the disturbance (``None``: calm water, nothing to know).
    chart
        The static obstacles the policy keeps clear of (``None``: open water).
    """
    integrate_fn = INTEGRATORS[settings.integrator]

    def integrate(eta: Array, nu: Array, tau: Array, dt: float, tau_env: Array | None = None) -> tuple[Array, Array]:
        if tau_env is None:
            return integrate_fn(plant, eta, nu, tau, dt)
        return integrate_fn(plant, eta, nu, tau, dt, tau_env)

    fast = registry.closed_loop_rollout(plant, controller, settings.integrator) if settings.compiled_rollout else None
    rollout: ClosedLoopRollout = fast if fast is not None else ReferenceRollout(controller, integrate)
    rng = rng or np.random.default_rng(0)
    view = None if route is None else readonly(np.array(route, dtype=float))
    return AvoidanceContext(
        plant, controller, integrate, rollout, settings.dt, own_length, rng, settings.d_min, view, disturbance, chart
    )


class ClosedLoopVessel:
    """A vessel stepped by the engine: decide at ``t``, then integrate to ``t + dt``.

    Parameters
    ----------
    name
        The vessel's name (``own`` for the own ship).
    plant, guidance, avoidance, controller
        Its components, the controller bound to the plant; the guidance is reset with the
        route and the policy with ``context`` here.
    context
        The avoidance context (integrator, rollout, ``dt``, generator).
    route, speed
        Route ``(k, 2)`` (m) and path-following speed (m/s) for the guidance law.
    state
        Initial pose and surge speed.
    settings
        The run's settings (its divergence limits are checked here).
    component_prefix
        Prefix of the component names in error messages (``"traffic OV1 "`` for an obstacle).
    environment
        The run's disturbances (``None`` or calm: still water, the velocities over ground).  In a
        disturbance ``nu`` is relative to the water: the loads act on the plant with the control
        forces, and the current moves the vessel over ground (:meth:`advance`).
    fused
        A plugin's compiled step of this guidance law, controller and plant (``None``: the
        components' own methods): it stands in for the law's update and guide, and for the
        controller and the integrator, with the same checks of what it returns.
    """

    def __init__(
        self,
        name: str,
        *,
        plant: PlantModel,
        guidance: GuidanceLaw,
        avoidance: AvoidancePolicy,
        controller: Controller,
        context: AvoidanceContext,
        route: Array,
        speed: float,
        state: VesselState,
        settings: RunSettings,
        component_prefix: str = "",
        environment: Environment | None = None,
        fused: FusedStep | None = None,
    ) -> None:
        self.name = name
        self.fused = fused
        self._pending: tuple[Array, Array] | None = None  # the fused step's state at t + dt, committed by advance()
        self.plant, self.guidance, self.avoidance, self.controller = plant, guidance, avoidance, controller
        self.integrate = context.integrate
        self.dt = context.dt
        self._limits = (float(settings.max_speed), float(settings.max_speed), float(settings.max_yaw_rate))
        self._limit_text = (
            f"|u|,|v| <= {settings.max_speed} m/s, |r| <= {settings.max_yaw_rate} rad/s (engine.max_speed, engine.max_yaw_rate)"
        )
        p = component_prefix
        self._names = {f: f"{p}{f}" for f in ("plant", "guidance", "avoidance", "controller")}
        self._plant_name = describe(plant)
        self._modes = frozenset(avoidance.modes)
        self._passive = avoidance.passive_modes
        # the route is the guidance law's own copy (it may keep and change it)
        call(self._names["guidance"], 0.0, guidance.reset, np.array(route, dtype=float), float(speed))
        start_episode(avoidance, context, self._names["avoidance"])
        self._eta = np.array([[state.position[0], state.position[1], wrap_angle(float(state.heading))]])
        self._nu = np.array([[float(state.speed), 0.0, 0.0]])
        self._eta.setflags(write=False)  # the state is handed to every component: read-only
        self._nu.setflags(write=False)
        self.command: GuidanceCommand | None = None
        self.decision: AvoidanceDecision | None = None
        self.tau: Array = readonly(np.zeros((1, 3)))
        env = environment if environment is not None and not environment.calm else None
        self.environment = env
        self.length = float(state.length)
        knowledge = context.disturbance
        self.knowledge = knowledge if isinstance(knowledge, Knowledge) and env is not None else None
        # the water's NED velocity at the last decision (m/s); the environment is reset before vessels are built
        self.current: Array = np.zeros(2) if env is None else env.current(0.0)
        self.loads: Array | None = None  # the environmental loads at the last decision, (1, 3)
        self.load_parts: list[Array | None] = []  # ... per disturbance

    # -- state -------------------------------------------------------------------------------
    @property
    def eta(self) -> Array:
        """Present pose ``[x, y, psi]``, shape ``(3,)``, read-only."""
        return self._eta[0]

    @property
    def nu(self) -> Array:
        """Present body velocities ``[u, v, r]``, shape ``(3,)``, read-only."""
        return self._nu[0]

    @property
    def velocity(self) -> Array:
        """Present NED velocity over ground ``[v_north, v_east]`` (m/s), shape ``(2,)``: through the water plus the current."""
        v = ned_velocity(self._eta[0], self._nu[0])
        if self.environment is None:
            return v
        result: Array = v + self.current
        return result

    @property
    def mode(self) -> str:
        """The avoidance mode of the last decision (``""`` before the first one)."""
        return self.decision.mode if self.decision is not None else ""

    @property
    def avoiding(self) -> bool:
        """The last decision was in a mode that is not one of the policy's passive modes."""
        return self.decision is not None and self.decision.mode not in self._passive

    # -- one step ----------------------------------------------------------------------------
    def decide(self, t: float, obstacles: Obstacles, override: AvoidanceDecision | None = None) -> None:
        """Guidance, avoidance and control at ``t`` (s): sets :attr:`command`, :attr:`decision`, :attr:`tau`.

        The components get the state read-only; the policy gets read-only views of the
        obstacles and of the guidance command (the engine records the originals).

        Parameters
        ----------
        t
            Simulated time (s).
        obstacles
            The traffic at ``t`` as the own ship knows it (the policy sees read-only views of it): the truth,
            or the tracks of the own ship's sensor and tracker (:class:`usvlab.contract.sensing.Tracks`,
            which carry covariances).
        override
            A decision to use instead of the policy's (the policy is not asked at this sample;
            the guidance law still updates and guides, the controller turns it into forces).
            Its mode must be one of the policy's modes, and its references finite.
        """
        # long: one sample's components in the order they run, each output checked: one body, no extra calls per step
        n = self._names
        eta, nu = self._eta, self._nu
        env = self.environment
        if env is not None:  # the disturbance at t: the plant feels it until t + dt, the policy may know it
            self.current = env.current(t)
            loads, parts = call("disturbance", t, env.loads, t, eta, nu, self.length, given=OWN_STATE)
            if loads is not None and not np.isfinite(loads).all():
                raise SimulationError(f"environmental loads are not finite ({loads.tolist()})", time=t, component="disturbance")
            self.loads, self.load_parts = loads, parts
            knowledge = self.knowledge
            if knowledge is not None:
                ground = ned_velocity(eta[0], nu[0]) + self.current if knowledge.tracking else self.current
                knowledge.see(t, eta, nu, ground, self.tau[0], self.current, loads)
        fused = self.fused
        if fused is None:
            call(n["guidance"], t, self.guidance.update, t, eta[0], nu[0], self.dt, given=OWN_STATE)
            cmd = call(n["guidance"], t, self.guidance.guide, t, eta, nu, given=OWN_STATE)
        else:
            cmd = call(n["guidance"], t, fused.guide, t, eta[0], nu[0], self.dt, given=OWN_STATE)
        if not isinstance(cmd, GuidanceCommand):
            raise SimulationError(
                f"guide() returned {type(cmd).__name__}, expected usvlab.GuidanceCommand", time=t, component=n["guidance"]
            )
        try:
            values = (float(cmd.speed[0]), float(cmd.heading[0]), float(cmd.yaw_rate[0]))
        except (TypeError, IndexError, ValueError) as exc:
            raise SimulationError(
                f"guide() fields must be arrays of shape (1,): {exc}", time=t, component=n["guidance"]
            ) from None
        _finite(values, "guidance command", t, n["guidance"])
        try:
            shown = readonly_command(cmd)
        except (TypeError, ValueError) as exc:
            raise SimulationError(f"guide() fields must be arrays of numbers: {exc}", time=t, component=n["guidance"]) from None
        if override is None:
            try:
                seen = readonly_obstacles(obstacles)
            except (TypeError, ValueError) as exc:
                raise SimulationError(f"the obstacles are not arrays of numbers: {exc}", time=t, component="traffic") from None
            decision = call(n["avoidance"], t, self.avoidance.decide, t, eta[0], nu[0], seen, shown, given=POLICY_INPUTS)
            if not isinstance(decision, AvoidanceDecision):
                raise SimulationError(
                    f"decide() returned {type(decision).__name__}, expected usvlab.AvoidanceDecision",
                    time=t,
                    component=n["avoidance"],
                )
        else:
            decision = override
        _finite((decision.speed, decision.heading, decision.yaw_rate), "avoidance reference", t, n["avoidance"])
        if decision.mode not in self._modes:
            raise SimulationError(
                f"mode {decision.mode!r} is not one of {self.avoidance.modes}", time=t, component=n["avoidance"]
            )
        if fused is None:
            tau = call(
                n["controller"],
                t,
                self.controller.control,
                eta,
                nu,
                np.array([decision.speed]),  # fresh references: the controller's own
                np.array([wrap_angle(decision.heading)]),
                np.array([decision.yaw_rate]),
                given=OWN_STATE,
            )
        else:  # the forces and the state at t + dt in one compiled call; advance() commits the state
            speed, heading, yaw_rate = float(decision.speed), float(decision.heading), float(decision.yaw_rate)
            loads = self.loads if env is not None else None
            tau, eta1, nu1 = call(
                n["controller"], t, fused.advance, eta, nu, speed, heading, yaw_rate, self.dt, loads, given=OWN_STATE
            )
            self._pending = (eta1, nu1)
        if not isinstance(tau, np.ndarray) or tau.shape != (1, 3):
            raise SimulationError(
                f"control() returned {type(tau).__name__} of shape {getattr(tau, 'shape', None)}, "
                "expected an array of shape (1, 3)",
                time=t,
                component=n["controller"],
            )
        if not all(map(math.isfinite, tau[0].tolist())):
            raise SimulationError(f"control force tau is not finite ({tau[0].tolist()})", time=t, component=n["controller"])
        tau = tau.view()  # the plant gets tau read-only (the controller may reuse its array)
        tau.setflags(write=False)
        self.command, self.decision, self.tau = cmd, decision, tau

    def advance(self, t: float) -> None:
        """Integrate from ``t`` to ``t + dt`` with the last decision's forces; checks the new state."""
        name = self._names["plant"]
        pending, self._pending = self._pending, None
        if pending is not None:  # the fused step integrated the plant in decide()
            eta, nu = pending
            if self.environment is not None:
                eta[0, :2] += self.dt * self.current  # the current carries the vessel over ground
        elif self.environment is None:
            eta, nu = call(
                name, t, self.integrate, self._eta, self._nu, self.tau, self.dt, given=PLANT_INPUTS, owner=self._plant_name
            )
        else:
            eta, nu = call(
                name,
                t,
                self.integrate,
                self._eta,
                self._nu,
                self.tau,
                self.dt,
                self.loads,
                given=PLANT_INPUTS,
                owner=self._plant_name,
            )
            if not (isinstance(eta, np.ndarray) and eta.flags.writeable and eta.dtype == np.float64):
                eta = np.array(eta, dtype=float)  # the integrator's own fresh array is moved in place
            eta[0, :2] += self.dt * self.current  # the current carries the vessel over ground
        t1 = t + self.dt
        ev, nv = eta[0].tolist(), nu[0].tolist()
        if not all(map(math.isfinite, ev + nv)):
            raise SimulationError(f"state became non-finite (eta={ev}, nu={nv})", time=t1, component=name)
        speed_limit, yaw_limit = self._limits[0], self._limits[2]
        if abs(nv[0]) > speed_limit or abs(nv[1]) > speed_limit or abs(nv[2]) > yaw_limit:
            raise SimulationError(f"state diverged: nu = {nv} exceeds the limits {self._limit_text}", time=t1, component=name)
        try:
            eta[0, 2] = wrap_angle(ev[2])
        except ValueError:  # not a fresh array
            eta = eta.copy()
            eta[0, 2] = wrap_angle(ev[2])
        eta.setflags(write=False)  # fresh arrays of the integrator, from now on handed out read-only
        nu.setflags(write=False)
        self._eta, self._nu = eta, nu


def build_vessel(
    registry: Registry,
    state: VesselState,
    *,
    route: Array,
    speed: float,
    components: Mapping[str, ComponentChoice],
    settings: RunSettings,
    seed: int | np.random.Generator,
    component_prefix: str = "",
    environment: Environment | None = None,
    chart: Chart | None = None,
    observer: Mapping[str, float] | None = None,
    observer_seed: int = 0,
) -> ClosedLoopVessel:
    """Build a :class:`ClosedLoopVessel` from component choices ``{family: {kind, params}}``.

    ``components`` must hold ``plant``, ``guidance``, ``avoidance`` and ``controller``.
    ``environment`` is the run's disturbances, ``chart`` its static obstacles (handed only to a
    policy that keeps clear of them), ``observer`` the settings of the vessel's observer of the
    disturbance (:class:`usvlab.sim.environment.Observer`; ``None``: none), its noise drawn from
    ``observer_seed``.
    """

    def choice(family: str) -> tuple[str, Mapping[str, Any]]:
        c = components[family]
        return str(c["kind"]), c.get("params") or {}

    plant = registry.build(PlantModel, *choice("plant"))
    controller = registry.build(Controller, *choice("controller"))
    guidance = registry.build(GuidanceLaw, *choice("guidance"))
    avoidance = registry.build(AvoidancePolicy, *choice("avoidance"))
    controller.bind(plant)
    rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
    knowledge = None
    if environment is not None:
        watcher = None
        if observer is not None:
            watcher = Observer(plant, settings.dt, np.random.default_rng([observer_seed, 0x0B5E]), **observer)
        knowledge = Knowledge(environment, plant, state.length, watcher)
    seen_chart = chart if chart is not None and len(chart) and type(avoidance).handles_static_obstacles else None
    context = avoidance_context(registry, plant, controller, settings, state.length, rng, route, knowledge, seen_chart)
    fused = registry.fused_step(plant, guidance, controller, settings.integrator) if settings.compiled_step else None
    return ClosedLoopVessel(
        state.name,
        plant=plant,
        guidance=guidance,
        avoidance=avoidance,
        controller=controller,
        context=context,
        route=route,
        speed=speed,
        state=state,
        settings=settings,
        component_prefix=component_prefix,
        environment=environment,
        fused=fused,
    )


def vessel_factory(
    registry: Registry, settings: RunSettings, environment: Environment | None = None, chart: Chart | None = None
) -> VesselFactory:
    """The :class:`usvlab.VesselFactory` a traffic model's context carries: vessels built with the run's
    settings, their errors named ``traffic <name> <family>``."""

    def make_vessel(
        state: VesselState, route: Array, speed: float, components: Mapping[str, ComponentChoice], seed: int
    ) -> ClosedLoopVessel:
        return build_vessel(
            registry,
            state,
            route=route,
            speed=speed,
            components=components,
            settings=settings,
            seed=seed,
            component_prefix=f"traffic {state.name} ",
            environment=environment,
            chart=chart,
        )

    return make_vessel


def bound_policy(
    registry: Registry,
    kind: str,
    params: Mapping[str, Any] | None = None,
    *,
    plant: str = FAMILY_DEFAULTS["plant"],
    controller: str = FAMILY_DEFAULTS["controller"],
    settings: RunSettings = RunSettings(),
) -> AvoidancePolicy:
    """An avoidance policy reset on a default-parameter plant and controller: for tools, benchmarks and tests."""
    p = registry.build(PlantModel, plant)
    c = registry.build(Controller, controller)
    c.bind(p)
    policy = registry.build(AvoidancePolicy, kind, params)
    start_episode(policy, avoidance_context(registry, p, c, settings), "avoidance")
    return policy


def start_episode(policy: AvoidancePolicy, context: AvoidanceContext, name: str = "avoidance") -> None:
    """Bind ``policy`` to ``context`` and reset it for a new episode (errors named ``name``).

    A policy written before the two verbs were separated overrides ``reset(context)``: it is
    called that way, with a :class:`DeprecationWarning` (bind once, reset per episode).
    """
    call(name, 0.0, policy.bind, context)
    if inspect.signature(policy.reset).parameters:
        warnings.warn(
            f"{type(policy).__name__}.reset(context) is deprecated: override bind(context) for what the policy keeps "
            "of its context and reset() for what each episode starts from",
            DeprecationWarning,
            stacklevel=2,
        )
        call(name, 0.0, policy.reset, context)
    else:
        call(name, 0.0, policy.reset)
