"""The extension points of usvlab: every pluggy hook a plugin may implement.

A plugin is any module or object with functions decorated by :data:`usvlab.hookimpl`.  Built-in
components and third-party packages are loaded the same way, from the entry-point group
``usvlab``.  Hooks are always called with keyword arguments; an implementation may accept
fewer arguments than the specification.  A plugin implementing a hook whose name matches no
specification here is reported and skipped when a registry is built.

Each ``usvlab_register_*`` hook receives ``register``, a callable taking one component class;
call it once per component the plugin provides::

    @usvlab.hookimpl
    def usvlab_register_guidance(register):
        register(IntegralLOS)

Which family each registration hook belongs to is declared once, in :mod:`usvlab.contract.families`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING, Any

import pluggy

if TYPE_CHECKING:  # pragma: no cover
    from ..sim.registry import Registry
    from .components import (
        AvoidancePolicy,
        ClosedLoopRollout,
        Controller,
        FusedStep,
        GuidanceFleet,
        GuidanceLaw,
        PlantModel,
        TrafficFleet,
        TrafficModel,
    )
    from .environment import Disturbance
    from .extensions import Executor, Metric, ScenarioGenerator
    from .learning import Reward
    from .sensing import Sensor, Tracker

PROJECT = "usvlab"
hookspec = pluggy.HookspecMarker(PROJECT)
hookimpl = pluggy.HookimplMarker(PROJECT)


@hookspec
def usvlab_register_plants(register: Callable[[type[PlantModel]], None]) -> None:
    """Register plant models (vessel dynamics), subclasses of :class:`usvlab.PlantModel`.

    Called once when a registry is built.
    """


@hookspec
def usvlab_register_traffic(register: Callable[[type[TrafficModel]], None]) -> None:
    """Register traffic models (obstacle motion), subclasses of :class:`usvlab.TrafficModel`.

    Called once when a registry is built.
    """


@hookspec
def usvlab_register_guidance(register: Callable[[type[GuidanceLaw]], None]) -> None:
    """Register guidance laws (path following), subclasses of :class:`usvlab.GuidanceLaw`.

    Called once when a registry is built.
    """


@hookspec
def usvlab_register_avoidance(register: Callable[[type[AvoidancePolicy]], None]) -> None:
    """Register collision-avoidance policies, subclasses of :class:`usvlab.AvoidancePolicy`.

    Called once when a registry is built.
    """


@hookspec
def usvlab_register_controllers(register: Callable[[type[Controller]], None]) -> None:
    """Register motion controllers, subclasses of :class:`usvlab.Controller`.

    Called once when a registry is built.
    """


@hookspec
def usvlab_register_sensors(register: Callable[[type[Sensor]], None]) -> None:
    """Register sensors (what the own ship measures of the other vessels), subclasses of
    :class:`usvlab.contract.sensing.Sensor`.

    Called once when a registry is built.
    """


@hookspec
def usvlab_register_trackers(register: Callable[[type[Tracker]], None]) -> None:
    """Register trackers (from measurements to the tracks a policy sees), subclasses of
    :class:`usvlab.contract.sensing.Tracker`.

    Called once when a registry is built.
    """


@hookspec
def usvlab_register_disturbances(register: Callable[[type[Disturbance]], None]) -> None:
    """Register environmental disturbances (currents, wind, waves), subclasses of
    :class:`usvlab.contract.environment.Disturbance`.

    Called once when a registry is built.
    """


@hookspec
def usvlab_register_metrics(register: Callable[[type[Metric]], None]) -> None:
    """Register metrics computed from a stored run, subclasses of :class:`usvlab.Metric`.

    Called once when a registry is built.
    """


@hookspec
def usvlab_register_generators(register: Callable[[type[ScenarioGenerator]], None]) -> None:
    """Register scenario generators (``usvlab generate``), subclasses of :class:`usvlab.ScenarioGenerator`.

    Called once when a registry is built.
    """


@hookspec
def usvlab_register_executors(register: Callable[[type[Executor]], None]) -> None:
    """Register batch executors (``usvlab batch --executor``), subclasses of :class:`usvlab.Executor`.

    Called once when a registry is built.
    """


@hookspec
def usvlab_register_rewards(register: Callable[[type[Reward]], None]) -> None:
    """Register the rewards of the learning environments, subclasses of :class:`usvlab.contract.learning.Reward`.

    Called once when a registry is built.
    """


@hookspec(firstresult=True)
def usvlab_closed_loop_rollout(plant: PlantModel, controller: Controller, integrator: str) -> ClosedLoopRollout | None:
    """Offer a compiled closed-loop rollout for this plant/controller/integrator combination.

    Called when a run starts, before the avoidance policy is reset, with the bound controller
    and the name of the engine's integrator.  Return ``None`` if the combination is not
    supported; otherwise a :class:`usvlab.ClosedLoopRollout` that gives the same result as
    :class:`usvlab.contract.rollout.ReferenceRollout`.  Stops at the first non-``None`` result.  Without
    an answer (or with ``engine.compiled_rollout: false``) the policy's context carries the
    vectorised reference rollout through the plant and controller batch interfaces.
    """


@hookspec(firstresult=True)
def usvlab_fused_step(plant: PlantModel, guidance: GuidanceLaw, controller: Controller, integrator: str) -> FusedStep | None:
    """Offer a compiled step of this own-ship stack (:class:`usvlab.contract.components.FusedStep`).

    Called when a vessel is built, with its plant, its guidance law (not yet reset), its bound
    controller and the name of the engine's integrator.  Return ``None`` unless the plugin
    computes exactly this combination.  Stops at the first non-``None`` result; without one (or
    with ``engine.compiled_step: false``) the vessel steps through the components' own methods.
    The run's metrics say which (``compiled_step``).
    """


@hookspec(firstresult=True)
def usvlab_guidance_fleet(laws: Sequence[GuidanceLaw]) -> GuidanceFleet | None:
    """Offer a :class:`usvlab.contract.components.GuidanceFleet` stepping ``laws`` (each reset with its route) as one batch.

    Called by the native vector environment (:mod:`usvlab.app.gym_vector`) when its rows start.
    Return ``None`` unless every law is one the plugin can batch.  Stops at the first non-``None``
    result; without one, every law is stepped on its own.
    """


@hookspec(firstresult=True)
def usvlab_traffic_fleet(models: Sequence[TrafficModel]) -> TrafficFleet | None:
    """Offer a :class:`usvlab.contract.components.TrafficFleet` observing ``models`` (each reset) as one batch.

    Called by the native vector environment when its rows start.  Return ``None`` unless every
    model is one the plugin can batch.  Stops at the first non-``None`` result; without one,
    every model is observed on its own.
    """


@hookspec
def usvlab_benchmarks(
    registry: Registry, quick: bool, policy: Callable[[str, dict[str, Any]], AvoidancePolicy]
) -> dict[str, Any] | None:
    """Figures of the plugin's own hot paths, for ``usvlab bench`` (never asserted by tests).

    Called once per ``usvlab bench`` with the registry of the run, whether a short measurement is
    asked for, and ``policy(kind, params)``, which gives an avoidance policy reset for a run of the
    default own ship (its context holds the plant, controller and rollout); return ``{name:
    figure}`` (numbers, or mappings of numbers), or ``None``.  The figures of every plugin are
    merged into the command's JSON, so name them after what they measure (``pvo_decision_ms``).
    """
