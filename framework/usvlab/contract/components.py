"""The contract a plugin codes against: base classes and data types of the component families.

Every component is a class with

* a static ``kind`` (what a scenario's ``components.<family>.kind`` names),
* a nested pydantic ``Params`` model (derived from :class:`ComponentParams`: unknown fields
  are errors; units in the field descriptions; defaults from the paper),
* the abstract methods of its family below.

Arrays follow the marine notation of Fossen (2011): ``eta = [x, y, psi]`` (NED position north,
east in m, heading in rad clockwise from north), ``nu = [u, v, r]`` (surge and sway in m/s, yaw
rate in rad/s, positive to starboard), ``tau = [tau_u, tau_v, tau_r]`` (N, N, N m).  Interfaces
that an avoidance policy uses to evaluate many candidates at once take a leading batch axis:
``eta`` and ``nu`` of shape ``(n, 3)``.

Two angles are kept apart throughout: the **heading** ``psi`` (where the bow points) and the
**course over ground** ``chi = psi + atan2(v, u)`` (the direction of the velocity).  Guidance laws,
controllers and avoidance decisions speak of headings; obstacle observations carry courses over
ground (the direction of their velocity).

This module imports nothing else of usvlab but :mod:`usvlab.contract.kinematics`, so a plugin that
imports it for the base classes stays light and the type-checking graph stays acyclic.
"""

from __future__ import annotations

import functools
import math
from abc import ABC, abstractmethod
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict

from .kinematics import body_to_ned

if TYPE_CHECKING:  # pragma: no cover - the world's types import this module
    from pathlib import Path

    from .environment import Chart, DisturbanceEstimate, DisturbanceKnowledge

Array = NDArray[np.float64]


class ComponentParams(BaseModel):
    """Base of every component's ``Params``: unknown fields are errors, values are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True, allow_inf_nan=False)


class Component(ABC):
    """Common base: a static ``kind``, the ``family`` it belongs to and validated ``params``.

    Parameters
    ----------
    params
        An instance of ``cls.Params``, a mapping validated against it, or ``None`` for the
        defaults.  Keyword arguments are merged into the mapping.

    Attributes
    ----------
    kind
        The name a scenario selects the component by (class attribute).
    family
        ``"plant"``, ``"traffic"``, ``"guidance"``, ``"avoidance"`` or ``"controller"``
        (set by each family's base class).
    nested_components
        ``{params field: family}`` for params fields that hold a component choice
        ``{kind, params}`` of another family; the scenario loader validates their params
        against that component like the top-level components.
    """

    kind: ClassVar[str]
    family: ClassVar[str]
    Params = ComponentParams
    params: ComponentParams
    nested_components: ClassVar[dict[str, str]] = {}

    def __init__(self, params: ComponentParams | Mapping[str, Any] | None = None, **kwargs: Any) -> None:
        if isinstance(params, ComponentParams) and not kwargs:
            if not isinstance(params, self.Params):
                raise TypeError(f"{type(self).__name__} expects {self.Params.__name__}, got {type(params).__name__}")
            self.params = params
        else:
            data = dict(params.model_dump() if isinstance(params, BaseModel) else (params or {}))
            data.update(kwargs)
            self.params = self.Params.model_validate(data)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.params!r})"


# --------------------------------------------------------------------------- plant
class PlantModel(Component):
    """A 3-DOF vessel model ``M nu_dot + C(nu) nu + D(nu) nu = tau``, ``eta_dot = J(psi) nu`` (eq. 1).

    A plant computes derivatives only; integration is the engine's job
    (:mod:`usvlab.contract.integrators`).  Subclasses give the inertia matrix and the Coriolis plus
    damping forces; a plant not of this form may override :meth:`nu_dot` directly.  Every
    method works on a batch of ``n`` states.
    """

    family: ClassVar[str] = "plant"
    _minv: Array | None = None

    @abstractmethod
    def mass_matrix(self) -> Array:
        """Inertia matrix including added mass.

        Returns
        -------
        ndarray, shape ``(3, 3)``
            ``M`` in kg (surge, sway) and kg m^2 (yaw).
        """

    @abstractmethod
    def hydrodynamic_forces(self, nu: Array) -> Array:
        """Coriolis-centripetal plus damping forces ``C(nu) nu + D(nu) nu``.

        Parameters
        ----------
        nu
            Body velocities ``[u, v, r]``, shape ``(n, 3)`` (m/s, m/s, rad/s).

        Returns
        -------
        ndarray, shape ``(n, 3)``
            Forces and moment (N, N, N m).
        """

    def actuate(self, tau: Array) -> Array:
        """Map commanded to applied generalised forces (actuator saturation); identity by default.

        Parameters
        ----------
        tau
            Commanded ``[tau_u, tau_v, tau_r]``, shape ``(n, 3)`` (N, N, N m).

        Returns
        -------
        ndarray, shape ``(n, 3)``
        """
        return tau

    def nu_dot(self, eta: Array, nu: Array, tau: Array, tau_env: Array | None = None) -> Array:
        """Body accelerations of eq. (11): ``M^-1 (tau + tau_env - C(nu) nu - D(nu) nu)``.

        Parameters
        ----------
        eta, nu, tau
            Pose ``(n, 3)`` (m, m, rad), body velocities relative to the water ``(n, 3)`` and
            control forces ``(n, 3)`` (actuated: saturated by :meth:`actuate`).
        tau_env
            Environmental loads ``(n, 3)`` (N, N, N m), added after the actuation; ``None``:
            calm water (a plant overriding this method must accept it to sail in a disturbance).

        Returns
        -------
        ndarray, shape ``(n, 3)``
            ``[u_dot, v_dot, r_dot]`` (m/s^2, m/s^2, rad/s^2).
        """
        if self._minv is None:
            self._minv = np.asarray(np.linalg.inv(self.mass_matrix()), dtype=np.float64)
        forces = self.actuate(tau) if tau_env is None else self.actuate(tau) + tau_env
        result: Array = (forces - self.hydrodynamic_forces(nu)) @ self._minv.T
        return result

    def eta_dot(self, eta: Array, nu: Array) -> Array:
        """Kinematics of eq. (1), ``J(psi) nu``.

        Parameters
        ----------
        eta, nu
            Pose and body velocities, shape ``(n, 3)``.

        Returns
        -------
        ndarray, shape ``(n, 3)``
            ``[x_dot, y_dot, psi_dot]`` in NED (m/s, m/s, rad/s).
        """
        return body_to_ned(eta[:, 2], nu)


# --------------------------------------------------------------------------- traffic
@dataclass(frozen=True)
class VesselState:
    """Initial state of a vessel, as a traffic model receives it (independent of any file format).

    Attributes
    ----------
    name
        Unique name of the vessel.
    position
        ``[north, east]`` (m), shape ``(2,)``.
    heading
        Heading ``psi`` (rad, clockwise from north); the vessel starts without sway, so its
        course over ground equals its heading.
    speed
        Surge speed ``u`` (m/s).
    length
        Hull length (m).
    waypoints
        Route ``[north, east]`` (m), shape ``(k, 2)``, for traffic models that follow one;
        ``None`` if the scenario gives none.
    """

    name: str
    position: Array
    heading: float
    speed: float
    length: float
    waypoints: Array | None = None


@dataclass(frozen=True)
class Obstacles:
    """Snapshot of the surrounding traffic at one instant.

    Attributes
    ----------
    names
        One name per obstacle vessel, ``m`` in all.
    position
        NED positions ``[north, east]`` (m), shape ``(m, 2)``.
    velocity
        NED velocities ``[v_north, v_east]`` (m/s), shape ``(m, 2)``.
    length
        Hull lengths (m), shape ``(m,)``.
    """

    names: tuple[str, ...]
    position: Array
    velocity: Array
    length: Array

    @classmethod
    def empty(cls) -> Obstacles:
        """No obstacle at all."""
        return cls((), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))

    def __len__(self) -> int:
        return len(self.names)

    @property
    def speed(self) -> Array:
        """Speed over ground (m/s), shape ``(m,)``."""
        return np.hypot(self.velocity[:, 0], self.velocity[:, 1])

    @property
    def course(self) -> Array:
        """Course over ground (rad, clockwise from north), shape ``(m,)``."""
        return np.arctan2(self.velocity[:, 1], self.velocity[:, 0])


class Vessel(Protocol):
    """A vessel under closed-loop control, as :attr:`TrafficContext.make_vessel` builds one.

    It runs guidance, avoidance, controller and plant with the engine's integrator and its
    finiteness and divergence checks (the same object the engine uses for the own ship).
    """

    name: str

    @property
    def eta(self) -> Array:
        """Present pose ``[x, y, psi]``, shape ``(3,)``."""
        ...

    @property
    def nu(self) -> Array:
        """Present body velocities ``[u, v, r]``, shape ``(3,)``."""
        ...

    @property
    def velocity(self) -> Array:
        """Present NED velocity ``[v_north, v_east]`` (m/s), shape ``(2,)``."""
        ...

    @property
    def mode(self) -> str:
        """Mode of the vessel's avoidance policy after its last decision."""
        ...

    def decide(self, t: float, obstacles: Obstacles) -> None:
        """Guidance, avoidance and control at time ``t`` (s), seeing ``obstacles``."""
        ...

    def advance(self, t: float) -> None:
        """Integrate the plant from ``t`` to ``t + dt`` with the forces of the last decision."""
        ...


#: A component choice as a scenario gives it: ``{"kind": ..., "params": {...}}``.
ComponentChoice = Mapping[str, Any]


class VesselFactory(Protocol):
    """Builds a closed-loop :class:`Vessel` (see :attr:`TrafficContext.make_vessel`)."""

    def __call__(
        self, state: VesselState, route: Array, speed: float, components: Mapping[str, ComponentChoice], seed: int
    ) -> Vessel:
        """A vessel starting from ``state`` following ``route`` (``(k, 2)``, m) at ``speed`` (m/s).

        ``components`` maps the families ``plant``, ``guidance``, ``avoidance`` and
        ``controller`` to their choice; ``seed`` seeds the generator handed to its policy.
        """
        ...


@dataclass(frozen=True)
class TrafficContext:
    """What a traffic model may use to build vessels of its own (see :meth:`TrafficModel.bind`).

    Attributes
    ----------
    dt
        Sampling period ``T`` (s).
    own_length
        The own ship's hull length (m), for vessels that see it as an obstacle.
    make_vessel
        Factory of closed-loop vessels (guidance, avoidance, controller, plant, the run's
        integrator and its checks) from component choices.
    """

    dt: float
    own_length: float
    make_vessel: VesselFactory


class TrafficModel(Component):
    """Motion of the obstacle vessels.

    A closed-form model (constant velocity) implements :meth:`reset` and :meth:`observe` only.
    A model whose vessels react to the own ship also implements :meth:`advance`, which the
    engine calls once per step after the own ship has decided; :meth:`observe` then returns
    the state reached.
    """

    family: ClassVar[str] = "traffic"
    #: Whether the model follows the obstacles' ``waypoints``; a scenario giving waypoints to a
    #: model that ignores them is refused at validation, naming the kinds that follow them.
    uses_waypoints: ClassVar[bool] = False
    #: Whether a vessel may be absent at some instants (recorded traffic: before its first report,
    #: after its last, in a long gap).  :meth:`observe` then returns the vessels present only, a
    #: subsequence of the scenario's obstacles in their order; the trajectory holds NaN for the
    #: others and the metrics skip them.  Without it every obstacle is observed at every instant.
    may_be_absent: ClassVar[bool] = False
    context: TrafficContext

    @classmethod
    def prepare_scenario(cls, data: dict[str, Any], base_dir: Path, source: str) -> dict[str, Any]:
        """The scenario ``data`` (a raw mapping, before validation) completed from files beside it, at load time.

        A model whose vessels come from a file (a recording) reads it here, relative to ``base_dir``,
        and writes what it found into the scenario: the obstacles and its own parameters.  The
        scenario is then self-contained (its stored config reproduces the run without the file) and
        its hash covers what was read.  Problems raise :class:`usvlab.ConfigError` naming ``source``
        and the field.  By default the data is returned unchanged.
        """
        return data

    def bind(self, context: TrafficContext) -> None:
        """Called once before :meth:`reset` with the run's sampling period and vessel factory."""
        self.context = context

    @abstractmethod
    def reset(self, vessels: Sequence[VesselState], rng: np.random.Generator) -> None:
        """Start from the obstacles' initial states at ``t = 0``.

        Parameters
        ----------
        vessels
            One initial state per obstacle, in the scenario's order.
        rng
            Generator seeded from the scenario.
        """

    @abstractmethod
    def observe(self, t: float) -> Obstacles:
        """The obstacle states at time ``t`` (s); ``t`` never decreases between calls."""

    def advance(self, t: float, dt: float, own_eta: Array, own_nu: Array) -> None:
        """Move the traffic from ``t`` to ``t + dt`` (s) seeing the own ship at ``t``; no-op by default.

        Parameters
        ----------
        own_eta, own_nu
            The own ship's pose and body velocities at ``t``, shape ``(3,)`` each.
        """


@runtime_checkable
class RecordedTraffic(Protocol):
    """A traffic model replaying a recording offers these tools (``usvlab ais``, ``usvlab check``), as class methods."""

    @classmethod
    def example_recording(cls, folder: Path) -> tuple[Path, tuple[float, float]]:
        """Write a small recording into ``folder``; its path and an origin ``(lat, lon)`` near its vessels (the
        conformance checks replay it, as a model with a required file cannot be built from defaults)."""
        ...

    @classmethod
    def summarise(cls, path: Path) -> dict[str, Any]:
        """A JSON-friendly account of the recording ``path``: vessels, time span, area, message counts, rejects."""
        ...

    @classmethod
    def cut_scenario(
        cls,
        path: Path,
        *,
        origin: tuple[float, float],
        start: str | None,
        duration: float,
        route: Sequence[tuple[float, float]] | None,
        speed: float,
        name: str,
        file: str,
    ) -> dict[str, Any]:
        """A scenario (a mapping for :func:`usvlab.resolve_scenario`) replaying ``path`` from ``start`` (ISO 8601;
        ``None``: its first report) for ``duration`` (s), projected about ``origin`` ``(lat, lon)``, the own ship
        on ``route`` (``(lat, lon)`` waypoints; ``None``: from the origin northwards) at ``speed`` (m/s); ``file``
        is how the scenario names the recording (relative to where it is written)."""
        ...


class TrafficFleet(Protocol):
    """``n`` traffic models of one kind observed as one batch (the rows of a vector environment).

    A plugin offers one for its models through the hook ``usvlab_traffic_fleet``; row ``i`` must
    give what model ``i``'s own :meth:`TrafficModel.observe` gives.  Only models without
    :meth:`TrafficModel.advance` (closed-form motion) are batched this way.
    """

    def observe(self, t: Array, rows: NDArray[np.bool_], position: Array, velocity: Array) -> None:
        """The traffic of ``rows`` (``(n,)`` bool) at their times ``t`` ``(n,)`` (s), written into the first
        obstacle slots of ``position`` and ``velocity`` ``(n, m, 2)`` (m at least each row's obstacles)."""
        ...

    def replace(self, row: int, model: TrafficModel) -> bool:
        """Row ``row`` starts again with ``model`` (freshly reset); ``False`` if the fleet cannot take it."""
        ...


# --------------------------------------------------------------------------- guidance
@dataclass(frozen=True)
class GuidanceCommand:
    """What a guidance law asks for, one entry per batch row (arrays of shape ``(n,)``).

    Attributes
    ----------
    speed
        Desired surge speed ``u_d`` (m/s).
    heading
        Desired heading ``psi_d`` (rad).
    yaw_rate
        Feed-forward ``psi_d_dot`` (rad/s), zero if the law gives none.
    cross_track_error
        Signed cross-track error ``e`` (m), positive to starboard of the path.
    path_angle
        Bearing ``psi_p`` (rad) of the active leg the command steers along (``None`` if the law
        has no notion of a leg): a policy that means "turn 45 deg off the path" says
        ``path_angle + radians(45)``.
    """

    speed: Array
    heading: Array
    yaw_rate: Array
    cross_track_error: Array
    path_angle: Array | None = None


class GuidanceLaw(Component):
    """Path following: from the route and the own state to ``(u_d, psi_d)``.

    :meth:`update` is called once per step with the real ship state and may change the law's
    internal state (active leg, integrator); :meth:`guide` is pure and vectorised, so a policy
    may query it for predicted states.
    """

    family: ClassVar[str] = "guidance"

    @abstractmethod
    def reset(self, route: Array, speed: float) -> None:
        """Set the route and the path-following speed.

        Parameters
        ----------
        route
            Waypoints ``[north, east]`` (m), shape ``(k, 2)``, ``k >= 2``.
        speed
            Path-following surge speed (m/s).
        """

    @abstractmethod
    def update(self, t: float, eta: Array, nu: Array, dt: float) -> None:
        """Advance the internal state with the ship's ``eta``, ``nu`` (shape ``(3,)``) at time ``t`` (s)."""

    @abstractmethod
    def guide(self, t: float, eta: Array, nu: Array) -> GuidanceCommand:
        """The command for states ``eta``, ``nu`` of shape ``(n, 3)`` (fields of shape ``(n,)``)."""

    @property
    @abstractmethod
    def finished(self) -> bool:
        """True once the last waypoint's acceptance circle has been reached."""

    @property
    @abstractmethod
    def active_leg(self) -> int:
        """Index ``k`` of the waypoint being steered to (``1 <= k < len(route)``)."""


class GuidanceFleet(Protocol):
    """``n`` guidance laws of one kind stepped as one batch (the rows of a vector environment).

    A plugin offers one for its laws through the hook ``usvlab_guidance_fleet``; it must give, row
    by row, what each law's own :meth:`GuidanceLaw.update` and :meth:`GuidanceLaw.guide` give (the
    tests of the built-in one compare them).  It keeps each law's own state in step with its
    row (a law the fleet switches to a new leg says so itself), so a caller may go back to stepping
    the laws one by one at any time.
    """

    def update(self, t: Array, eta: Array, nu: Array, dt: float, rows: NDArray[np.bool_]) -> None:
        """:meth:`GuidanceLaw.update` of the laws of ``rows`` (``(n,)`` bool) at their times ``t`` ``(n,)`` (s)."""
        ...

    def guide(self, t: Array, eta: Array, nu: Array) -> GuidanceCommand:
        """:meth:`GuidanceLaw.guide` of every law at its own row of ``eta``, ``nu`` ``(n, 3)`` (fields ``(n,)``)."""
        ...

    @property
    def finished(self) -> NDArray[np.bool_]:
        """:attr:`GuidanceLaw.finished` of every law, ``(n,)``."""
        ...

    def replace(self, row: int, law: GuidanceLaw) -> bool:
        """Row ``row`` starts again with ``law`` (freshly reset); ``False`` if the fleet cannot take it."""
        ...


# --------------------------------------------------------------------------- controller
class Controller(Component):
    """Motion control: from the reference ``(u_d, psi_d, r_d)`` to ``tau``.

    A model-based controller reads the plant it is bound to through the plant's public
    interface only (``mass_matrix``, ``hydrodynamic_forces``).  :meth:`control` is pure and
    vectorised: avoidance policies call it for predictions.
    """

    family: ClassVar[str] = "controller"
    plant: PlantModel

    def bind(self, plant: PlantModel) -> None:
        """Called once before a run with the plant being controlled."""
        self.plant = plant

    @abstractmethod
    def control(self, eta: Array, nu: Array, speed: Array, heading: Array, yaw_rate: Array) -> Array:
        """Generalised forces for a batch of states and references.

        Parameters
        ----------
        eta, nu
            States, shape ``(n, 3)``.
        speed, heading, yaw_rate
            References ``u_d`` (m/s), ``psi_d`` (rad), ``r_d`` (rad/s), shape ``(n,)``.

        Returns
        -------
        ndarray, shape ``(n, 3)``
            ``tau`` (N, N, N m).
        """


# --------------------------------------------------------------------------- avoidance
class Integrate(Protocol):
    """One step of the run's integrator on the own ship's plant (zero-order hold on ``tau``)."""

    def __call__(self, eta: Array, nu: Array, tau: Array, dt: float, tau_env: Array | None = None) -> tuple[Array, Array]:
        """``(eta, nu)`` at ``t + dt`` from arrays of shape ``(n, 3)``; ``tau_env`` environmental loads
        ``(n, 3)`` held over the step (``None``: calm).  A current is not applied here (the caller adds
        ``dt`` times it to the positions)."""
        ...


class FusedStep(Protocol):
    """The own ship's guidance law, controller and plant in compiled steps (hook ``usvlab_fused_step``).

    A plugin offers one for a combination of components it computes as their own Python methods
    do (the same arithmetic; the engine's tests hold the two within 1e-9 over whole runs).  The
    engine's step then runs :meth:`guide` where it would call the law's ``update`` and ``guide``,
    and :meth:`advance` where it would call the controller's ``control`` and integrate the plant.
    """

    def guide(self, t: float, eta: Array, nu: Array, dt: float) -> GuidanceCommand:
        """The law's ``update`` and then its ``guide`` at ``t`` (s) for the state ``eta``, ``nu`` ``(3,)``: the command
        (fields of shape ``(1,)``).  The law object's own state (its active leg, finished) changes as its update would."""
        ...

    def advance(
        self, eta: Array, nu: Array, speed: float, heading: float, yaw_rate: float, dt: float, tau_env: Array | None
    ) -> tuple[Array, Array, Array]:
        """The controller's forces at ``eta``, ``nu`` ``(1, 3)`` for the reference (m/s, rad, rad/s), and the plant
        integrated over ``dt`` (s) with them and the loads ``tau_env`` ``(1, 3)`` held (``None``: calm): ``(tau, eta,
        nu)``, each ``(1, 3)`` (the new heading not wrapped, as the integrator's)."""
        ...


@dataclass(frozen=True)
class RolloutResult:
    """Predicted state per candidate at the end of its manoeuvre.

    Attributes
    ----------
    t
        Time ``t_i`` (s) at which the course change is accomplished (or the cap), shape ``(n,)``.
    eta, nu
        States at ``t_i``, shape ``(n, 3)``.
    steps
        Integration steps taken, summed over candidates (candidate-steps).
    """

    t: Array
    eta: Array
    nu: Array
    steps: int


class ClosedLoopRollout(Protocol):
    """Closed-loop prediction of the own ship for many constant references (eqs. 11-12, Fig. 7).

    For every candidate ``(speeds[i], headings[i])`` the controller drives the plant from
    ``(eta0, nu0)`` until the heading error is below ``tolerance`` (rad) or ``max_steps``
    steps of ``dt`` (s) have passed.  With a finite ``speed_tolerance`` (keyword, m/s) the change
    is accomplished only once the surge speed error ``|speeds[i] - u|`` is below it as well (the
    speed settles more slowly than the heading: a candidate that changes the speed alone is
    otherwise accomplished at once, at the present speed).  ``eta0``, ``nu0`` have shape ``(3,)``,
    the candidates ``(n,)``.  ``disturbance`` (keyword, optional) is the environment as the prediction holds it
    (:class:`usvlab.contract.environment.DisturbanceEstimate`): its NED force, turned into the
    body frame at every predicted heading, is added to the control forces, and its current to
    the kinematics; ``None`` or a calm estimate predict calm water.
    """

    def __call__(
        self,
        eta0: Array,
        nu0: Array,
        speeds: Array,
        headings: Array,
        dt: float,
        tolerance: float,
        max_steps: int,
        *,
        disturbance: DisturbanceEstimate | None = None,
        speed_tolerance: float = math.inf,
    ) -> RolloutResult:
        """Predicted states per candidate (see the class docstring)."""
        ...


@dataclass(frozen=True)
class AvoidanceContext:
    """What an avoidance policy may use besides the per-step inputs.

    Attributes
    ----------
    plant, controller
        The own ship's model and its (bound) controller, for predictions.
    integrate
        The run's integrator on this plant: ``integrate(eta, nu, tau, dt) -> (eta, nu)``.
    rollout
        The closed-loop rollout to use: a compiled one offered by a plugin for this plant,
        controller and integrator (hook ``usvlab_closed_loop_rollout``) or the vectorised
        reference :class:`usvlab.contract.rollout.ReferenceRollout`.
    dt
        Sampling period ``T`` (s).
    own_length
        Own hull length (m).
    rng
        Random generator seeded from the scenario.
    d_min
        The scenario's safe distance (m, ``Scenario.d_min``, eqs. (5)-(6) of the paper): a policy
        takes it unless its own parameters give one.
    route
        The own ship's route as its guidance law follows it: waypoints ``[north, east]`` (m),
        shape ``(k, 2)``, read-only (``None`` for a policy reset outside a run).  The active leg's
        bearing comes with every command (:attr:`GuidanceCommand.path_angle`).
    disturbance
        What the policy may know of the environmental disturbance
        (:class:`usvlab.contract.environment.DisturbanceKnowledge`); ``None`` outside a run (calm).
    chart
        The scenario's static obstacles (:class:`usvlab.contract.environment.Chart`); ``None``
        in open water.  Only a policy whose :attr:`AvoidancePolicy.handles_static_obstacles` is
        set is ever given a chart with polygons (a scenario combining them otherwise is refused).
    """

    plant: PlantModel
    controller: Controller
    integrate: Integrate
    rollout: ClosedLoopRollout
    dt: float
    own_length: float
    rng: np.random.Generator
    d_min: float = 20.0
    route: Array | None = None
    disturbance: DisturbanceKnowledge | None = None
    chart: Chart | None = None


@dataclass(frozen=True)
class AvoidanceDecision:
    """The reference sent to the controller and the mode the policy is in.

    Attributes
    ----------
    speed
        Reference surge speed ``u`` (m/s).
    heading
        Reference heading ``psi`` (rad).
    mode
        One of the policy's :attr:`AvoidancePolicy.modes` (recorded every step).
    yaw_rate
        Feed-forward yaw rate (rad/s).
    target
        Optionally, the obstacle the decision is about (recorded as ``avoidance_target``).
    searched
        The decision comes from a full search (recorded as ``searched``; counted by the metric
        ``searches``), not from keeping an earlier decision or passing the command through.
    """

    speed: float
    heading: float
    mode: str
    yaw_rate: float = 0.0
    target: str | None = None
    searched: bool = False


@functools.cache
def _first_passive(cls: type[AvoidancePolicy]) -> str:
    return next(m for m in cls.modes if m in cls.passive_modes)


class AvoidancePolicy(Component):
    """Collision avoidance inside set-based guidance (Fig. 10 of the paper).

    Given the own state, the obstacles and the guidance's desired speed and heading, return
    the reference for the controller and a mode name out of :attr:`modes`.  The modes in
    :attr:`passive_modes` mean "following the path" (the guidance's command passed through);
    every other mode counts as avoiding in the metrics and figures.

    :attr:`handles_static_obstacles` says whether the policy keeps clear of the scenario's static
    obstacles (:attr:`AvoidanceContext.chart`); a scenario with static obstacles and a policy that
    does not is refused at validation.
    """

    family: ClassVar[str] = "avoidance"
    handles_static_obstacles: ClassVar[bool] = False
    modes: ClassVar[tuple[str, ...]] = ("path_following", "avoiding")
    passive_modes: ClassVar[frozenset[str]] = frozenset({"path_following"})
    context: AvoidanceContext

    def bind(self, context: AvoidanceContext) -> None:
        """Called once, before the first episode (run), with what the policy may use: kept as :attr:`context`."""
        self.context = context

    def reset(self) -> None:
        """Called at the start of every episode (run), after :meth:`bind`: start from a clean state.

        Build here whatever a run changes (kept decisions, counters, per-obstacle records), from
        :attr:`context` and the parameters.  The default does nothing.
        """

    @abstractmethod
    def decide(self, t: float, eta: Array, nu: Array, obstacles: Obstacles, command: GuidanceCommand) -> AvoidanceDecision:
        """The decision at time ``t`` (s).

        Parameters
        ----------
        eta, nu
            The own ship's pose and body velocities, shape ``(3,)`` each.
        obstacles
            The traffic at ``t``.
        command
            The guidance's command for the own ship (fields of shape ``(1,)``).
        """

    def passes_through(self, command: GuidanceCommand, mode: str | None = None) -> AvoidanceDecision:
        """The guidance's command unchanged, in a passive mode (the first of :attr:`passive_modes`
        in :attr:`modes` order unless ``mode`` is given)."""
        if mode is None:
            mode = _first_passive(type(self))
        return AvoidanceDecision(float(command.speed[0]), float(command.heading[0]), mode, float(command.yaw_rate[0]))
