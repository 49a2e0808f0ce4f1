"""The component families, declared once.

A :class:`Family` record says which base class a component of the family derives from, which
hook registers it, which component a scenario uses when it names none, and which conformance
check (:mod:`usvlab.study.conformance`) its members must pass.  The registry, the scenario schema,
the engine's builder, the conformance checker and the command line iterate :data:`FAMILIES`;
adding a family is one record here and its registration hook in :mod:`usvlab.contract.hookspecs`.

:data:`WORLD` declares the families of a scenario's surroundings, of which a scenario lists any
number (``components.disturbances``: a list, empty by default).

:data:`TOOLS` declares, the same way, the families that are not parts of a scenario's vessel
(metrics, scenario generators, batch executors, see :mod:`usvlab.contract.extensions`; the rewards of
the learning environments, :mod:`usvlab.contract.learning`); the registry
loads :data:`ALL_FAMILIES`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from . import hookspecs
from .components import AvoidancePolicy, Component, Controller, GuidanceLaw, PlantModel, TrafficModel
from .defaults import FAMILY_DEFAULTS
from .environment import Disturbance
from .extensions import Executor, Metric, ScenarioGenerator
from .learning import Reward
from .sensing import Sensor, Tracker


@dataclass(frozen=True)
class Family:
    """One family of components.

    Attributes
    ----------
    name
        The family's name, as in ``components.<name>`` of a scenario.
    base
        The base class every member derives from.
    hook
        The ``usvlab_register_*`` hook specification that registers members.
    default
        The member a scenario uses when it names none.
    description
        One line for listings and the documentation.
    check
        Name of the family's check function in :mod:`usvlab.study.conformance` (empty: none).
    """

    name: str
    base: type[Component]
    hook: Callable[..., None]
    default: str
    description: str
    check: str

    @property
    def hook_name(self) -> str:
        """Name of the registration hook, e.g. ``usvlab_register_plants``."""
        return self.hook.__name__


FAMILIES: dict[str, Family] = {
    f.name: f
    for f in (
        Family(
            "plant",
            PlantModel,
            hookspecs.usvlab_register_plants,
            FAMILY_DEFAULTS["plant"],
            "vessel dynamics: derivatives of eta and nu",
            "check_plant",
        ),
        Family(
            "traffic",
            TrafficModel,
            hookspecs.usvlab_register_traffic,
            FAMILY_DEFAULTS["traffic"],
            "motion of the obstacle vessels",
            "check_traffic",
        ),
        Family(
            "guidance",
            GuidanceLaw,
            hookspecs.usvlab_register_guidance,
            FAMILY_DEFAULTS["guidance"],
            "path following: desired speed and heading",
            "check_guidance",
        ),
        Family(
            "avoidance",
            AvoidancePolicy,
            hookspecs.usvlab_register_avoidance,
            FAMILY_DEFAULTS["avoidance"],
            "collision avoidance between guidance and controller",
            "check_avoidance",
        ),
        Family(
            "controller",
            Controller,
            hookspecs.usvlab_register_controllers,
            FAMILY_DEFAULTS["controller"],
            "motion control: forces from the reference",
            "check_controller",
        ),
        Family(
            "sensor",
            Sensor,
            hookspecs.usvlab_register_sensors,
            FAMILY_DEFAULTS["sensor"],
            "what the own ship measures of the other vessels: AIS, radar",
            "check_sensor",
        ),
        Family(
            "tracker",
            Tracker,
            hookspecs.usvlab_register_trackers,
            FAMILY_DEFAULTS["tracker"],
            "from measurements to the tracks the avoidance policy sees",
            "check_tracker",
        ),
    )
}

#: The families between the true traffic and the own ship's policy (:mod:`usvlab.contract.sensing`): their
#: defaults are the exact truth, left out of a scenario's key.
SENSING_FAMILIES: tuple[str, ...] = ("sensor", "tracker")

#: The families of the world around the vessels: a scenario lists any number of each, under
#: ``components.<field>`` (``field`` below), and they superpose.  ``default`` is empty: none.
WORLD: dict[str, Family] = {
    f.name: f
    for f in (
        Family(
            "disturbance",
            Disturbance,
            hookspecs.usvlab_register_disturbances,
            "",
            "environmental disturbances: currents, wind, waves",
            "check_disturbance",
        ),
    )
}
#: The scenario field (under ``components``) that lists the members of each :data:`WORLD` family.
WORLD_FIELDS: dict[str, str] = {"disturbance": "disturbances"}

#: The evaluation and learning families: chosen on the command line or by an environment, not in a scenario.
TOOLS: dict[str, Family] = {
    f.name: f
    for f in (
        Family(
            "metric",
            Metric,
            hookspecs.usvlab_register_metrics,
            FAMILY_DEFAULTS["metric"],
            "values computed from a stored run",
            "check_metric",
        ),
        Family(
            "generator",
            ScenarioGenerator,
            hookspecs.usvlab_register_generators,
            FAMILY_DEFAULTS["generator"],
            "scenario suites drawn from a seed",
            "check_generator",
        ),
        Family(
            "executor",
            Executor,
            hookspecs.usvlab_register_executors,
            FAMILY_DEFAULTS["executor"],
            "where a batch's runs are computed",
            "",
        ),
        Family(
            "reward",
            Reward,
            hookspecs.usvlab_register_rewards,
            FAMILY_DEFAULTS["reward"],
            "the reward of the learning environments",
            "check_reward",
        ),
    )
}

#: Every family the registry loads.
ALL_FAMILIES: dict[str, Family] = {**FAMILIES, **WORLD, **TOOLS}
