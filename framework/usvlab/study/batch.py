"""The batch engine: many runs, one way, for every multi-run command.

A batch is a list of :class:`Job` (a resolved scenario, the policy's name for tables, where the
run's outputs go if they are kept).  :func:`execute` hands them to an executor plugin (a local
process pool by default, Dask for clusters; :mod:`usvlab.contract.extensions`), computes the metric
plugins on each finished run in the worker, and turns every run into one row: identification,
status and error, config hash, seed, versions, wall time, then every metric.  Rows go to an
optional :class:`usvlab.study.store.ResultStore` as they arrive.  A run that fails (a numerical
blow-up, a component error, a metric error) becomes a row with its reason, and an
``error.txt`` in its folder if it has one; the others go on.  Ctrl-C or SIGTERM stop the
executor at once, keep every finished row and raise :class:`Interrupted`.

``compare``, ``sweep``, ``paper``, ``montecarlo``, ``ablation`` and ``batch`` all run through
:func:`execute`.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import inspect
import json
import os
import time
import traceback
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..contract.defaults import FAMILY_DEFAULTS
from ..contract.errors import ConfigError, UsvlabError
from ..contract.extensions import Executor, Metric, TaskFailed
from ..contract.families import ALL_FAMILIES, FAMILIES
from ..contract.storage import atomic_write_text, child_path, replaced_folder
from ..contract.version import __version__
from ..sim.config import Scenario, apply_overrides, config_hash, resolve_scenario, switch_component, validation_problems
from ..sim.engine import simulate
from ..sim.registry import Registry
from ..sim.result import save_run
from .evaluation import evaluate_metrics, run_record
from .store import META_COLUMNS, run_key
from .tables import one_line
from .variants import Variant

if TYPE_CHECKING:  # pragma: no cover
    from .store import ResultStore


@dataclass(frozen=True)
class Job:
    """One run of a batch: what to run (or why it cannot be built) and where its outputs go.

    Attributes
    ----------
    name
        The scenario's name, for tables.
    avoidance
        The variant's label (the avoidance policy's kind for a plain kind), for tables.
    out_dir
        The run's output folder; ``None``: the run's outputs are not kept (its row is).
    scenario
        The resolved scenario, ``None`` if it could not be built.
    error
        Why it could not be built.
    tags
        Extra columns of the run's row (the suite it came from, the invocation, the variant's
        kind, hash and parameters, the scenario's ``base_hash``).
    root
        The output folder the user chose, of which ``out_dir`` is a part: no folder between
        the two may be a symbolic link.
    """

    name: str
    avoidance: str
    out_dir: Path | None
    scenario: Scenario | None = None
    error: str | None = None
    tags: Mapping[str, Any] = field(default_factory=dict)
    root: Path | None = None

    @functools.cached_property
    def config_hash(self) -> str:
        """The run's config hash (of the scenario; of the name, policy and error if it could not be built)."""
        if self.scenario is not None:
            return config_hash(self.scenario)
        text = json.dumps([self.name, self.avoidance, self.error])
        return "unbuilt-" + hashlib.sha256(text.encode()).hexdigest()[:8]

    @property
    def seed(self) -> int | None:
        """The scenario's seed (``None`` if it could not be built)."""
        return None if self.scenario is None else self.scenario.seed

    @functools.cached_property
    def key(self) -> str:
        """The run's key in a result store: identity (scenario, variant, seed) and configuration."""

        return run_key(self.ident_row())

    def ident_row(self) -> dict[str, Any]:
        """The identifying columns of the run's row."""
        return {
            "scenario": self.name,
            "variant": self.tags.get("variant", self.avoidance),
            "avoidance": self.tags.get("avoidance", self.avoidance),
            "seed": self.seed,
            "config_hash": self.config_hash,
            "base_hash": self.tags.get("base_hash"),
        }


@dataclass
class Outcome:
    """One run of a batch: its metric values, or why it failed, and its whole row."""

    scenario: str
    avoidance: str
    out_dir: Path | None
    metrics: dict[str, Any] | None = None
    error: str | None = None
    row: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """The run finished and its outputs are written."""
        return self.error is None


class Interrupted(UsvlabError):
    """A batch stopped by Ctrl-C or SIGTERM; ``outcomes`` holds every job, the unfinished ones as failed."""

    def __init__(self, outcomes: list[Outcome]) -> None:
        self.outcomes = outcomes
        done = sum(o.ok or o.error != INTERRUPTED for o in outcomes)
        super().__init__(f"interrupted: {done} of {len(outcomes)} run(s) finished and are kept")


INTERRUPTED = "interrupted before it finished"


def default_workers() -> int:
    """One worker process per core."""
    return max(1, os.cpu_count() or 1)


MetricChoice = Sequence[str] | Sequence[Metric] | Mapping[str, Mapping[str, Any]] | None


def metric_plugins(registry: Registry, choice: MetricChoice = None) -> list[Metric]:
    """The metric plugins to compute: every registered one (``None``), the kinds named, ``{kind: params}``,
    or the metric objects themselves."""
    if choice is not None and not isinstance(choice, Mapping) and all(isinstance(m, Metric) for m in choice):
        return [m for m in choice if isinstance(m, Metric)]
    if choice is None:
        items: list[tuple[str, Mapping[str, Any]]] = [(k, {}) for k in registry.names("metric")]
        first = ALL_FAMILIES["metric"].default  # the family's default metric leads the table
        items.sort(key=lambda kp: kp[0] != first)
    elif isinstance(choice, Mapping):
        items = [(k, dict(v)) for k, v in choice.items()]
    else:
        items = [(str(k), {}) for k in choice]
    from pydantic import ValidationError

    out = []
    for k, p in items:
        cls = registry.get("metric", k)
        try:
            out.append(registry.build(Metric, k, cls.Params.model_validate(dict(p))))
        except ValidationError as exc:
            raise ConfigError(f"parameters of metric {k!r}", validation_problems(exc, cls.Params)) from None
    return out


@dataclass(frozen=True)
class Task:
    """What a worker receives: one job and how to run it (picklable; the registry travels as its recipe)."""

    job: Job
    registry: Registry
    metrics: tuple[Metric, ...]
    figures: bool


def _versions(kinds: tuple[tuple[str, str], ...], registry: Registry) -> str:
    """JSON ``{package: version}`` of usvlab and the packages of the components ``kinds`` (a few lookups a run)."""
    out = {"usvlab": __version__}
    for family, kind in kinds:
        try:
            info = registry.info(family, kind)
        except UsvlabError:
            continue
        out[info.package] = info.version
    return json.dumps(out, sort_keys=True)


def run_task(task: Task) -> dict[str, Any]:
    """Run one job and compute its metrics; the run's row (never raises: a failure is a row)."""

    job, reg = task.job, task.registry
    row: dict[str, Any] = {**job.tags, **job.ident_row(), "state": "current", "status": "ok", "error": None}
    t0 = time.perf_counter()
    if job.scenario is None:
        msg = detail = job.error or "scenario could not be built"
    else:
        sc = job.scenario
        kinds = tuple((f, sc.component(f).kind) for f in FAMILIES) + tuple(("metric", m.kind) for m in task.metrics)
        row["versions"] = _versions(kinds, reg)
        try:
            sim = simulate(sc, reg)  # the metric plugins (core among them) are the run's metrics: computed once
            values = evaluate_metrics(run_record(sc, sim.trajectory, sim.wall_time, reg), task.metrics)
            if job.out_dir is not None:
                head: dict[str, Any] = {"scenario": sc.name, "avoidance": sc.component("avoidance").kind, "status": "ok"}
                head["compiled_step"] = sim.compiled_step
                save_run(job.out_dir, sc, sim.trajectory, head | values, figures=task.figures, root=job.root)
            row["wall_time"] = time.perf_counter() - t0
            row.update(values)
            return row
        except UsvlabError as exc:
            msg = detail = str(exc)
        except Exception as exc:  # a bug in a component must not take the batch down
            msg = f"{type(exc).__name__}: {exc}"
            detail = f"{msg}\n\n{traceback.format_exc()}"
    if job.out_dir is not None:
        try:
            with replaced_folder(job.out_dir, root=job.root) as out:
                atomic_write_text(out / "error.txt", detail + "\n")
        except (OSError, UsvlabError) as exc:  # the row still says why the run failed
            msg += f" (its error.txt could not be written: {getattr(exc, 'strerror', None) or exc})"
    row.update(status="failed", error=one_line(msg, 2000), wall_time=time.perf_counter() - t0)
    return row


def failed_row(job: Job, reason: str) -> dict[str, Any]:
    """The row of a job that did not finish for a reason outside it (its worker died, it timed out)."""
    return {**job.tags, **job.ident_row(), "state": "current", "status": "failed", "error": one_line(reason, 2000)}


def _outcome(job: Job, row: dict[str, Any]) -> Outcome:
    if row.get("status") == "ok":
        skip = {*META_COLUMNS, *job.tags} - {"wall_time"}
        return Outcome(job.name, job.avoidance, job.out_dir, {k: v for k, v in row.items() if k not in skip}, None, row)
    return Outcome(job.name, job.avoidance, job.out_dir, None, row.get("error") or "failed", row)


#: Default wall-clock limit of one run, seconds: far above any normal run (the paper's
#: scenarios take about a second), low enough that a run that never ends does not hold a batch.
DEFAULT_RUN_TIMEOUT = 1800.0


def execute(
    jobs: Sequence[Job],
    registry: Registry,
    *,
    workers: int = 1,
    executor: Executor | None = None,
    figures: bool = True,
    metrics: MetricChoice = None,
    store: ResultStore | None = None,
    skip: Sequence[str] | set[str] = (),
    progress: Callable[[int, int, int], None] | None = None,
    timeout: float | None = None,
) -> list[Outcome]:
    """Run the jobs (on ``executor``, default a local pool of ``workers``); outcomes in the jobs' order.

    Parameters
    ----------
    metrics
        The metric plugins computed on every run (:func:`metric_plugins`).
    store
        Each finished run's row is added to it (durably) as it arrives; the store is compacted
        at the end, also when the batch is interrupted or fails.
    skip
        Run keys (:attr:`Job.key`) of runs not to run again (a resumed batch); their outcomes
        come from ``store``.
    progress
        ``progress(done, total, failed)`` after each finished run.
    timeout
        Wall-clock seconds one run may take (``None``: no limit; ``usvlab batch`` gives
        :data:`DEFAULT_RUN_TIMEOUT`); a run over it fails with the reason and its worker is
        replaced.

    Raises
    ------
    Interrupted
        On Ctrl-C (or SIGTERM, turned into one by the CLI), after every finished row is kept.
    """
    if executor is None:
        executor = registry.build(Executor, FAMILY_DEFAULTS["executor"], {"workers": max(1, workers)})
    chosen = tuple(metric_plugins(registry, metrics))
    skipped = set(skip)
    rows: list[dict[str, Any] | None] = [None] * len(jobs)
    todo: list[int] = []
    for i, job in enumerate(jobs):
        stored = store.row(job.key) if store is not None and job.key in skipped else None
        if stored is not None:
            rows[i] = stored
        else:
            todo.append(i)
    total, done, failed = len(jobs), len(jobs) - len(todo), 0
    tasks = [Task(jobs[i], registry, chosen, figures) for i in todo]
    if progress:
        progress(done, total, failed)  # where a resumed batch starts
    if "timeout" in inspect.signature(executor.map_unordered).parameters:
        results = executor.map_unordered(run_task, tasks, timeout=timeout)
    else:  # an executor written before the timeout was part of the contract: runs without a limit
        results = executor.map_unordered(run_task, tasks)
    try:
        for j, result in results:
            i = todo[j]
            row = failed_row(jobs[i], result.reason) if isinstance(result, TaskFailed) else result
            rows[i] = row
            done += 1
            failed += row.get("status") != "ok"
            if store is not None:
                store.add(row)
            if progress:
                progress(done, total, failed)
    except KeyboardInterrupt:
        results.close()  # the executor cancels what has not started and stops its workers
        if store is not None:
            store.close()
        raise Interrupted(
            [
                _outcome(job, row) if row is not None else Outcome(job.name, job.avoidance, job.out_dir, None, INTERRUPTED)
                for job, row in zip(jobs, rows)
            ]
        ) from None
    except BaseException:
        results.close()
        if store is not None:  # every finished row is in the journal already; compact it if the disk lets us
            with contextlib.suppress(UsvlabError, OSError):
                store.close()
        raise
    results.close()
    if store is not None:
        store.close()  # compacts the journal into the table
    return [_outcome(job, row) for job, row in zip(jobs, rows) if row is not None]


def variant(
    scenario: Scenario,
    registry: Registry,
    *,
    avoidance: str | Variant | None = None,
    overrides: Sequence[str] = (),
    source: str | None = None,
) -> Scenario:
    """``scenario`` with another avoidance policy or variant, and ``dotted=value`` overrides, validated once.

    A kind alone keeps the scenario's own parameters if the scenario names that kind and takes
    the kind's defaults otherwise; a :class:`~usvlab.study.variants.Variant`'s parameters go over those.
    """
    if avoidance is None and not overrides:
        return scenario
    data = scenario.model_dump(mode="json")
    if avoidance is not None:
        v = avoidance if isinstance(avoidance, Variant) else Variant(avoidance, avoidance)
        params = None
        if v.params:
            own = scenario.component("avoidance")
            params = {**(own.params if own.kind == v.kind else {}), **v.params}
        data = switch_component(data, "avoidance", v.kind, params)
    if overrides:
        data = apply_overrides(data, overrides, source=source or "--set")
    return resolve_scenario(data, source=source or f"{scenario.name} with overrides", registry=registry)


def base_hash(scenario: Scenario, overrides: Sequence[str] = ()) -> str:
    """A key of a scenario as a suite gives it, with a batch's overrides, before any variant (16 hex digits)."""
    text = json.dumps({"scenario": scenario.model_dump(mode="json"), "overrides": list(overrides)}, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def build_jobs(
    scenarios: Sequence[tuple[str, Scenario]],
    variants: Sequence[Variant],
    registry: Registry,
    *,
    overrides: Sequence[str] = (),
    store_dir: Path | None = None,
    tags: Mapping[str, Any] | None = None,
) -> list[Job]:
    """One job per scenario and variant, every one validated before any runs.

    ``scenarios`` are ``(suite, scenario)`` pairs; a run's folder is
    ``store_dir/runs/<scenario>/<variant>`` (``None``: runs are not kept), its names checked
    (:func:`usvlab.contract.storage.child_path`: no link on the way, nothing outside ``store_dir``).

    Raises
    ------
    ConfigError
        If any job cannot be built: each distinct problem once, naming the variant and the
        scenarios it concerns.  Nothing has run or been written.
    """
    jobs: list[Job] = []
    problems: dict[tuple[str, str], list[str]] = {}
    for suite, sc in scenarios:
        bh = base_hash(sc, overrides)
        for v in variants:
            try:
                built = variant(sc, registry, avoidance=v, overrides=overrides, source=f"{sc.name} [{v.label}]")
            except ConfigError as exc:
                for fld, msg in exc.problems:
                    problems.setdefault((f"variant {v.label!r} ({v.describe()}): {fld or '<root>'}", msg), []).append(sc.name)
                continue
            except UsvlabError as exc:
                problems.setdefault((f"variant {v.label!r} ({v.describe()})", str(exc)), []).append(sc.name)
                continue
            where = None if store_dir is None else child_path(store_dir, "runs", sc.name, v.label)
            meta = {
                **(tags or {}),
                "suite": suite,
                "avoidance": v.kind,
                "variant_hash": v.hash,
                "variant_params": v.params_json(),
                "base_hash": bh,
            }
            jobs.append(Job(sc.name, v.label, where, scenario=built, tags=meta, root=store_dir))
    if problems:
        n = len(scenarios)
        lines: list[tuple[str, str]] = []
        for (what, msg), names in problems.items():
            on = f"all {n} scenario(s)" if len(names) == n else f"{len(names)} scenario(s): {', '.join(names[:4])}"
            lines.append((what, f"{msg} [{on}{' ...' if len(names) > 4 else ''}]"))
        raise ConfigError("the batch (nothing was run)", lines)
    return jobs


def lazy_job(name: str, avoidance: str, out_dir: Path, build: Callable[[], Scenario]) -> Job:
    """A job built now, or one that fails with the reason it cannot be built (a sweep's combination)."""
    try:
        return Job(name, avoidance, out_dir, scenario=build())
    except UsvlabError as exc:
        return Job(name, avoidance, out_dir, error=str(exc))
