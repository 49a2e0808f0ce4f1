"""usvlab: a plugin-architecture research framework for USV collision avoidance.

The public API::

    import usvlab
    scenario = usvlab.load_scenario("scenarios/paper/head_on.yaml")
    result = usvlab.run(scenario.with_component("avoidance", "vo"))
    result.trajectory   # pandas DataFrame, one row per step
    result.metrics      # usvlab.Metrics
    result.save("out/head_on")

The contract a plugin codes against (base classes, data types, protocols) is importable from
here; see :mod:`usvlab.contract.components` and :mod:`usvlab.contract.hookspecs`.
"""

from __future__ import annotations

from typing import Any

from .contract.components import (
    Array,
    AvoidanceContext,
    AvoidanceDecision,
    AvoidancePolicy,
    ClosedLoopRollout,
    Component,
    ComponentChoice,
    ComponentParams,
    Controller,
    GuidanceCommand,
    GuidanceLaw,
    Integrate,
    Obstacles,
    PlantModel,
    RolloutResult,
    TrafficContext,
    TrafficModel,
    Vessel,
    VesselFactory,
    VesselState,
)
from .contract.errors import ConfigError, SimulationError, UnknownComponentError, UsvlabError
from .contract.hookspecs import hookimpl
from .contract.kinematics import wrap_angle
from .contract.version import __version__

__all__ = [
    "Array",
    "AvoidanceContext",
    "AvoidanceDecision",
    "AvoidancePolicy",
    "ClosedLoopRollout",
    "Component",
    "ComponentChoice",
    "ComponentParams",
    "ConfigError",
    "Controller",
    "GuidanceCommand",
    "GuidanceLaw",
    "Integrate",
    "Metrics",
    "Obstacles",
    "PlantModel",
    "RolloutResult",
    "RunResult",
    "Scenario",
    "Simulation",
    "SimulationError",
    "TrafficContext",
    "TrafficModel",
    "UnknownComponentError",
    "UsvlabError",
    "Vessel",
    "VesselFactory",
    "VesselState",
    "__version__",
    "hookimpl",
    "load_scenario",
    "make_registry",
    "resolve_scenario",
    "run",
    "wrap_angle",
]


def __getattr__(name: str) -> Any:
    # The engine, config and API import the registry; load them lazily so that plugins
    # importing ``usvlab`` for the base classes stay cheap and acyclic.
    if name in ("load_scenario", "resolve_scenario", "Scenario"):
        from .sim import config

        return getattr(config, name)
    if name in ("run", "RunResult"):
        from .app import api

        return getattr(api, name)
    if name == "Simulation":
        from .sim.simulation import Simulation

        return Simulation
    if name == "Metrics":
        from .contract.trajectory import Metrics

        return Metrics
    if name == "make_registry":
        from .sim.registry import make_registry

        return make_registry
    raise AttributeError(f"module 'usvlab' has no attribute {name!r}")
