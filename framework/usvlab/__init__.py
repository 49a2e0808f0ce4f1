"""usvlab: a plugin-architecture research framework for USV collision avoidance.

The public API::

    import usvlab
    scenario = usvlab.load_scenario("scenarios/paper/head_on.yaml", ["components.avoidance.kind=none"])
    result = usvlab.run(scenario)
    result.trajectory   # pandas DataFrame, one row per step
    result.metrics      # usvlab.Metrics
    result.save("out/head_on")
"""

from __future__ import annotations

from .components import (
    AvoidanceContext,
    AvoidanceDecision,
    AvoidancePolicy,
    Component,
    ComponentParams,
    Controller,
    GuidanceCommand,
    GuidanceLaw,
    Obstacles,
    PlantModel,
    TrafficContext,
    TrafficModel,
)
from .errors import ConfigError, SimulationError, UnknownComponentError, UsvlabError
from .hookspecs import hookimpl
from .kinematics import wrap_angle

__version__ = "0.1.0"

__all__ = [
    "AvoidanceContext", "AvoidanceDecision", "AvoidancePolicy", "Component", "ComponentParams",
    "ConfigError", "Controller", "GuidanceCommand", "GuidanceLaw", "Metrics", "Obstacles",
    "PlantModel", "RunResult", "Scenario", "SimulationError", "TrafficContext", "TrafficModel", "UnknownComponentError",
    "UsvlabError", "hookimpl", "load_scenario", "make_registry", "resolve_scenario", "run", "wrap_angle",
]


def __getattr__(name: str):
    # The engine, config and API import the registry; load them lazily so that
    # plugins importing ``usvlab`` for the base classes stay cheap and acyclic.
    if name in ("load_scenario", "resolve_scenario", "Scenario"):
        from . import config

        return getattr(config, name)
    if name in ("run", "RunResult"):
        from . import api

        return getattr(api, name)
    if name == "Metrics":
        from .metrics import Metrics

        return Metrics
    if name == "make_registry":
        from .registry import make_registry

        return make_registry
    raise AttributeError(f"module 'usvlab' has no attribute {name!r}")
