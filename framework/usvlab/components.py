"""Abstract interfaces of the five component families.

Every component is a class with

* a static ``name`` (what a scenario's ``kind`` refers to),
* a nested pydantic ``Params`` model (``extra="forbid"``; units in the field
  names or descriptions; defaults from the paper),
* the abstract methods of its family below.

Arrays follow the marine notation of Fossen (2011): ``eta = [x, y, psi]``
(NED position, m, and heading, rad), ``nu = [u, v, r]`` (surge m/s, sway m/s,
yaw rate rad/s), ``tau = [tau_u, tau_v, tau_r]`` (N, N, N m).  Interfaces that
a collision-avoidance policy uses to evaluate many candidates at once take a
leading batch axis: ``eta`` and ``nu`` of shape ``(n, 3)``.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Mapping

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict

from .kinematics import body_to_ned

if TYPE_CHECKING:  # pragma: no cover
    from .config import ObstacleSpec

Array = NDArray[np.float64]

FAMILIES: tuple[str, ...] = ("plant", "traffic", "guidance", "avoidance", "controller")


class ComponentParams(BaseModel):
    """Base of every component's ``Params``: unknown fields are errors, values are frozen."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


class Component(ABC):
    """Common base: a static ``name`` and validated ``params``.

    Parameters
    ----------
    params
        An instance of ``cls.Params``, a mapping validated against it, or
        ``None`` for the defaults.  Keyword arguments are merged into a mapping.
    """

    name: ClassVar[str]
    family: ClassVar[str]
    Params: ClassVar[type[ComponentParams]] = ComponentParams
    #: Params fields holding a component spec ``{kind, params}`` of another family, as
    #: ``{field: family}``; their params are validated against that component while the
    #: scenario is loaded, like the top-level components.
    nested_components: ClassVar[dict[str, str]] = {}

    def __init__(self, params: ComponentParams | Mapping[str, Any] | None = None, **kwargs: Any):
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
    """A 3-DOF vessel model ``M nu_dot + C(nu) nu + D(nu) nu = tau``, ``eta_dot = J(psi) nu``.

    A plant computes derivatives only; integration is the engine's job
    (:mod:`usvlab.integrators`).  Subclasses give the inertia matrix and the
    Coriolis plus damping forces; a plant not of this form may override
    :meth:`nu_dot` directly.
    """

    family: ClassVar[str] = "plant"

    @abstractmethod
    def mass_matrix(self) -> Array:
        """Inertia matrix including added mass, ``M``, shape ``(3, 3)`` (kg, kg m^2)."""

    @abstractmethod
    def hydrodynamic_forces(self, nu: Array) -> Array:
        """``C(nu) nu + D(nu) nu`` for ``nu`` of shape ``(n, 3)``; returns ``(n, 3)`` (N, N, N m)."""

    def actuate(self, tau: Array) -> Array:
        """Map commanded to applied generalised forces (saturation); identity by default."""
        return tau

    def nu_dot(self, eta: Array, nu: Array, tau: Array) -> Array:
        """Body accelerations, eq. (11): ``M^-1 (tau - C(nu) nu - D(nu) nu)``; all ``(n, 3)``."""
        minv = getattr(self, "_minv", None)
        if minv is None:
            minv = self._minv = np.linalg.inv(self.mass_matrix())
        return (self.actuate(tau) - self.hydrodynamic_forces(nu)) @ minv.T

    def eta_dot(self, eta: Array, nu: Array) -> Array:
        """Kinematics of eq. (1): ``J(psi) nu``; ``(n, 3)``."""
        return body_to_ned(eta[:, 2], nu)


# --------------------------------------------------------------------------- traffic
@dataclass(frozen=True)
class Obstacles:
    """Snapshot of the surrounding traffic at one instant.

    Attributes
    ----------
    names
        One name per obstacle vessel.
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
    def empty(cls) -> "Obstacles":
        return cls((), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0))

    def __len__(self) -> int:
        return len(self.names)

    @property
    def speed(self) -> Array:
        return np.hypot(self.velocity[:, 0], self.velocity[:, 1])

    @property
    def course(self) -> Array:
        return np.arctan2(self.velocity[:, 1], self.velocity[:, 0])


@dataclass(frozen=True)
class TrafficContext:
    """What a traffic model may use to build vessels of its own (see :meth:`TrafficModel.bind`).

    Attributes
    ----------
    registry
        The registry the run was built from (to make plants, policies, ...).
    dt
        Sampling period ``T`` (s).
    integrator
        Name of the engine's integrator.
    own_length
        The own ship's hull length (m), for vessels that see it as an obstacle.
    """

    registry: Any
    dt: float
    integrator: str
    own_length: float = 8.0


class TrafficModel(Component):
    """Motion of the obstacle vessels.

    A closed-form model (constant velocity) implements :meth:`reset` and
    :meth:`observe` only.  A model whose vessels react to the own ship also
    implements :meth:`advance`, which the engine calls once per step after
    the own ship has moved; :meth:`observe` then returns the state reached.
    """

    family: ClassVar[str] = "traffic"

    def bind(self, context: TrafficContext) -> None:
        """Called once before :meth:`reset` with the run's registry, ``dt`` and integrator."""
        self.context = context

    @abstractmethod
    def reset(self, obstacles: "list[ObstacleSpec]", rng: np.random.Generator) -> None:
        """Start from the scenario's obstacle specifications at ``t = 0``."""

    @abstractmethod
    def observe(self, t: float) -> Obstacles:
        """The obstacle states at time ``t`` (s); ``t`` never decreases between calls."""

    def advance(self, t: float, dt: float, own_eta: Array, own_nu: Array) -> None:
        """Move the traffic from ``t`` to ``t + dt`` seeing the own ship at ``t`` (``(3,)`` each); no-op by default."""


# --------------------------------------------------------------------------- guidance
@dataclass(frozen=True)
class GuidanceCommand:
    """What a guidance law asks for, one entry per batch row (arrays of shape ``(n,)``).

    Attributes
    ----------
    speed
        Desired surge speed ``u_d`` (m/s).
    course
        Desired heading ``psi_d`` (rad).
    yaw_rate
        Feed-forward ``psi_d_dot`` (rad/s), zero if the law gives none.
    cross_track_error
        Signed cross-track error ``e`` (m), positive to starboard of the path.
    """

    speed: Array
    course: Array
    yaw_rate: Array
    cross_track_error: Array


class GuidanceLaw(Component):
    """Path following: from the route and the own state to ``(u_d, psi_d)``.

    :meth:`update` is called once per step with the real ship state and may
    change the law's internal state (active leg, integrator); :meth:`guide` is
    pure and vectorised, so a policy may query it for predicted states.
    """

    family: ClassVar[str] = "guidance"

    @abstractmethod
    def reset(self, route: Array, speed: float) -> None:
        """Set the route (waypoints ``(k, 2)``, m, ``k >= 2``) and the path-following speed (m/s)."""

    @abstractmethod
    def update(self, t: float, eta: Array, nu: Array, dt: float) -> None:
        """Advance the internal state with the ship's ``eta``, ``nu`` (shape ``(3,)``) at time ``t``."""

    @abstractmethod
    def guide(self, t: float, eta: Array, nu: Array) -> GuidanceCommand:
        """The command for states ``eta``, ``nu`` of shape ``(n, 3)``."""

    @property
    @abstractmethod
    def finished(self) -> bool:
        """True once the last waypoint's acceptance circle has been reached."""

    @property
    @abstractmethod
    def active_leg(self) -> int:
        """Index ``k`` of the waypoint being steered to (``1 <= k < len(route)``)."""


# --------------------------------------------------------------------------- controller
class Controller(Component):
    """Motion control: from the reference ``(u_d, psi_d, r_d)`` to ``tau``.

    A model-based controller reads the plant it is bound to through the
    plant's public interface only (``mass_matrix``, ``hydrodynamic_forces``).
    """

    family: ClassVar[str] = "controller"

    def bind(self, plant: PlantModel) -> None:
        """Called once before a run with the plant being controlled."""
        self.plant = plant

    @abstractmethod
    def control(self, eta: Array, nu: Array, speed: Array, course: Array, yaw_rate: Array) -> Array:
        """Generalised forces ``tau``, shape ``(n, 3)``, for states ``(n, 3)`` and references ``(n,)``."""


# --------------------------------------------------------------------------- avoidance
@dataclass(frozen=True)
class AvoidanceContext:
    """What an avoidance policy may use besides the per-step inputs.

    Attributes
    ----------
    plant, controller
        The own ship's model and controller (bound), for predictions.
    step
        ``step(eta, nu, tau, dt) -> (eta, nu)``: the engine's integrator on this plant.
    dt
        Sampling period ``T`` (s).
    own_length
        Own hull length (m).
    rng
        Random generator seeded from the scenario.
    extras
        Results of the ``usvlab_closed_loop_rollout`` hook and similar accelerators.
    """

    plant: PlantModel
    controller: Controller
    step: Any
    dt: float
    own_length: float
    rng: np.random.Generator
    extras: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True)
class AvoidanceDecision:
    """The reference sent to the controller, the mode the policy is in and, optionally,
    the obstacle the decision is about (recorded in the ``avoidance_target`` column)."""

    speed: float
    course: float
    mode: str
    yaw_rate: float = 0.0
    target: str | None = None


class AvoidancePolicy(Component):
    """Collision avoidance inside set-based guidance.

    Given the own state, the obstacles and the guidance's desired speed and
    course, return the reference for the controller and a mode name out of
    :attr:`modes` (recorded every step).
    """

    family: ClassVar[str] = "avoidance"
    modes: ClassVar[tuple[str, ...]] = ("path_following", "avoiding")

    def reset(self, context: AvoidanceContext) -> None:
        """Called once before a run."""
        self.context = context

    @abstractmethod
    def decide(
        self, t: float, eta: Array, nu: Array, obstacles: Obstacles, command: GuidanceCommand
    ) -> AvoidanceDecision:
        """The decision at time ``t`` for the ship state (``(3,)`` each) and the guidance command (``n = 1``)."""
