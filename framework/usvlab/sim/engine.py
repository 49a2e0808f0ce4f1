"""One run of a scenario from start to end: :func:`simulate`.

The run is a :class:`usvlab.sim.simulation.Simulation` reset once and stepped until it is done
(one loop, the one of :meth:`~usvlab.sim.simulation.Simulation.step`): per step ``k`` at
``t = k T`` the traffic is observed, the own ship decides (guidance -> avoidance -> controller),
the step is recorded, reactive traffic advances, and the own ship's plant is integrated.
Deterministic for a given scenario (all randomness comes from a generator seeded with
``scenario.seed``).

The pieces of a run (:func:`run_settings`, :func:`own_vessel`, :func:`traffic_model`,
:class:`Recorder`) live in :mod:`usvlab.sim.simulation` and are importable from here too.
"""

from __future__ import annotations

import contextlib
import gc
from collections.abc import Iterator
from dataclasses import dataclass

import pandas as pd

from ..contract.components import TrafficModel
from .config import Scenario
from .registry import Registry
from .simulation import (
    OBSTACLE_FIELDS,
    OWN_COLUMNS,
    VESSEL_FAMILIES,
    Recorder,
    Simulation,
    observe,
    own_vessel,
    run_settings,
    traffic_model,
)
from .vessel import ClosedLoopVessel

__all__ = [
    "OBSTACLE_FIELDS",
    "OWN_COLUMNS",
    "VESSEL_FAMILIES",
    "Recorder",
    "SimulationOutput",
    "observe",
    "own_vessel",
    "run_settings",
    "simulate",
    "traffic_model",
]


@dataclass
class SimulationOutput:
    """Raw outcome of :func:`simulate`: the trajectory table, timing and the objects of the run."""

    scenario: Scenario
    trajectory: pd.DataFrame
    wall_time: float
    vessel: ClosedLoopVessel
    traffic: TrafficModel

    @property
    def compiled_step(self) -> bool:
        """The own ship stepped through a plugin's compiled step (hook ``usvlab_fused_step``)."""
        return self.vessel.fused is not None


def simulate(scenario: Scenario, registry: Registry) -> SimulationOutput:
    """Run one scenario and return its trajectory table.

    ``wall_time`` is the wall-clock time (s) of the loop (:attr:`Simulation.wall_time`).

    Raises
    ------
    SimulationError
        If a component fails or the state becomes non-finite or diverges; the message gives
        the time and the component.
    """
    sim = Simulation(scenario, registry)
    sim.reset()
    step = sim.step
    with _collector_skips_the_heap():
        while not sim.done:
            step()
    return SimulationOutput(scenario, sim.trajectory(), sim.wall_time, sim.vessel, sim.traffic)


@contextlib.contextmanager
def _collector_skips_the_heap() -> Iterator[None]:
    """For the time of the loop, the objects that existed before it (the modules, a batch's tables) are left out of
    the garbage collector's scans (``gc.freeze``), so that a full collection triggered by the loop's allocations scans
    only what the run made.  A full collection of a large heap otherwise stalls a short run several-fold (a Table 4
    run of ``none`` at a real-time factor of 400 instead of 2,500 in a process holding a few hundred thousand
    objects).  Nothing escapes collection: what the loop makes is collected as usual, and the objects are handed back
    afterwards (``gc.unfreeze``)."""
    if not gc.isenabled():
        yield
        return
    gc.freeze()
    try:
        yield
    finally:
        gc.unfreeze()
