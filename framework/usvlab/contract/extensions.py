"""The contract of the evaluation plugins: metrics, scenario generators and batch executors.

These three families are not parts of a vessel: a scenario does not name them.  They are
registered like components (a class with a static ``kind`` and validated ``Params``, one
``usvlab_register_*`` hook per family, see :mod:`usvlab.contract.hookspecs`) and chosen on the command
line (``usvlab batch --metrics``, ``usvlab generate KIND``, ``usvlab batch --executor``).

* A :class:`Metric` turns one stored run (its resolved scenario and trajectory table) into
  named values, one column each in the batch's results table.  Metrics read only what a run
  stores, so ``usvlab metrics DIR`` recomputes them on kept runs without simulating again.
* A :class:`ScenarioGenerator` writes a suite: ``count`` scenarios from a ``seed``, the same
  files on any machine.
* An :class:`Executor` runs a picklable function over many tasks and yields results as they
  finish; the batch engine (:mod:`usvlab.study.batch`) does everything else (store, resume, progress).
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Callable, Generator, Iterator, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, TypeVar

import pandas as pd

from .components import Component
from .errors import UsvlabError

if TYPE_CHECKING:  # pragma: no cover
    from ..sim.config import Scenario
    from ..sim.registry import Registry

T = TypeVar("T")
R = TypeVar("R")

#: A value a metric may return: one cell of the results table.  Mappings and lists are stored
#: as JSON text in the table (and as themselves in ``metrics.json``).
MetricValue = float | int | bool | str | None | dict[str, Any] | list[Any]


@dataclass
class RunRecord:
    """What a metric sees of one run.

    Attributes
    ----------
    scenario
        The resolved scenario that was simulated.
    trajectory
        The trajectory table, one row per sampling period (columns of :mod:`usvlab.sim.engine`).
    wall_time
        Seconds the simulation took (``nan`` when recomputed from a stored run).
    registry
        The registry the run was made with (for metrics that simulate a reference run).
    baseline_of
        How the evaluation simulates a scenario's baseline (the same scenario without
        obstacles and without avoidance); set by whoever builds the record
        (:func:`usvlab.study.evaluation.run_record`).
    """

    scenario: Scenario
    trajectory: pd.DataFrame
    wall_time: float
    registry: Registry
    baseline_of: Callable[[Scenario], pd.DataFrame] | None = None
    _cache: dict[str, Any] = field(default_factory=dict, repr=False)

    def baseline(self) -> pd.DataFrame:
        """The trajectory of the same scenario without obstacles and without avoidance.

        Simulated on first use (the evaluation caches it per process by the baseline's
        configuration, so the runs of a suite that share an own ship and route share one).

        Raises
        ------
        UsvlabError
            If the record was built without a way to simulate the baseline.
        """
        if "baseline" not in self._cache:
            if self.baseline_of is None:
                raise UsvlabError("this run record has no baseline simulator (build it with run_record())")
            self._cache["baseline"] = self.baseline_of(self.scenario)
        frame: pd.DataFrame = self._cache["baseline"]
        return frame


class Metric(Component):
    """A metric plugin: named values computed from one stored run.

    Subclasses set ``kind`` and ``columns`` (the names :meth:`compute` returns, with one line
    each for the documentation and reports) and implement :meth:`compute`.  Thresholds are
    ``Params`` fields, so a batch's choice is recorded with its results.
    """

    family: ClassVar[str] = "metric"
    #: ``{column: description with unit}`` of the values :meth:`compute` returns.
    columns: ClassVar[dict[str, str]] = {}
    #: ``{column: type}`` for the columns that are not numbers: ``"bool"``, ``"int"``, ``"text"``
    #: or ``"json"`` (a mapping or a list); every other column is a ``"float"`` (an int is
    #: taken as a float).  ``None`` is always allowed.  A value of another type fails the run,
    #: naming the metric, so one column never holds two types in the results table.
    column_types: ClassVar[dict[str, str]] = {}

    @abstractmethod
    def compute(self, run: RunRecord) -> dict[str, MetricValue]:
        """The metric's values for ``run``, keyed by the names in :attr:`columns`.

        A value that does not apply to the run (a time lost when the goal was never reached)
        is ``None``; each value has its column's type (:attr:`column_types`).
        """


@dataclass(frozen=True)
class GeneratorContext:
    """What a scenario generator may use besides its parameters.

    Attributes
    ----------
    load
        ``load(source, overrides)``: the resolved scenario of a bundled template name
        (``paper/head_on``, see ``usvlab templates``) or a scenario file, with ``dotted=value``
        overrides applied.
    """

    load: Callable[[str, Sequence[str]], Scenario]


class ScenarioGenerator(Component):
    """A generator plugin: a reproducible list of scenarios (a suite).

    ``generate(count, seed)`` must return the same scenarios for the same arguments and
    parameters on any machine (draw from ``numpy.random.default_rng([seed, index])``), with
    names that are unique within the suite (each name becomes a file and a folder name).

    usvlab reads a suite through :meth:`iter_scenarios`, one scenario at a time; by default it
    yields from ``generate``.  A generator of large suites overrides ``iter_scenarios`` to draw
    and yield the scenarios one by one (and returns ``list(self.iter_scenarios(...))`` from
    ``generate``), so that ``usvlab generate --count 1000000`` writes each file as it is drawn.
    """

    family: ClassVar[str] = "generator"
    context: GeneratorContext

    def bind(self, context: GeneratorContext) -> None:
        """Called once, before the first :meth:`generate` or :meth:`iter_scenarios`."""
        self.context = context

    @abstractmethod
    def generate(self, count: int, seed: int, registry: Registry) -> list[Scenario]:
        """``count`` scenarios drawn from ``seed``."""

    def iter_scenarios(self, count: int, seed: int, registry: Registry) -> Iterator[Scenario]:
        """The scenarios of :meth:`generate`, one at a time (the same ones, in the same order).

        Parameters
        ----------
        count
            Number of scenarios.
        seed
            Seed of the suite.
        registry
            The registry to resolve the scenarios' components with.

        Yields
        ------
        Scenario
            Scenario ``0``, ``1``, ..., ``count - 1``.
        """
        yield from self.generate(count, seed, registry)


@dataclass(frozen=True)
class TaskFailed:
    """What an executor yields instead of a task's result when the task could not finish.

    ``fn`` itself never raises, so this stands for what happens around it: the worker process
    died (a segmentation fault, ``os._exit``, the out-of-memory killer), or the task ran longer
    than the run timeout and its worker was replaced.

    Attributes
    ----------
    reason
        One line for the run's row, e.g. ``"worker died: signal 11 (SIGSEGV)"`` or ``"exceeded
        the run timeout of 600 s; its worker was replaced"``.
    """

    reason: str


class Executor(Component):
    """An executor plugin: where a batch's runs are computed.

    :meth:`map_unordered` calls ``fn(task)`` for every task, somewhere (a process pool, a
    cluster), and yields ``(index, result)`` as each finishes.  ``fn`` and the tasks are
    picklable; ``fn`` never raises (the engine turns a failing run into a result).

    An executor survives its workers: a task whose worker dies, or that runs longer than
    ``timeout`` seconds, is yielded as ``(index, TaskFailed(reason))``, its worker is replaced,
    and the other tasks go on.  When the caller stops iterating (Ctrl-C, an error) the
    generator is closed: the executor must then cancel what has not started and stop its
    workers before returning.
    """

    family: ClassVar[str] = "executor"

    @abstractmethod
    def map_unordered(
        self, fn: Callable[[T], R], tasks: Sequence[T], *, timeout: float | None = None
    ) -> Generator[tuple[int, R | TaskFailed], None, None]:
        """Yield ``(index into tasks, fn(task) or TaskFailed)`` in the order the runs finish.

        Parameters
        ----------
        timeout
            Wall-clock seconds one task may take (``None``: no limit).  A task over it is
            failed with :class:`TaskFailed` and its worker replaced.
        """

    def describe(self) -> str:
        """One line for logs and the results table (e.g. ``local, 2 workers``)."""
        return self.kind
