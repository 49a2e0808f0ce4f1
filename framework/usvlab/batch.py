"""Many runs at once: policies compared on one scenario, parameter sweeps, failures recorded.

A batch is a list of :class:`Job` (a resolved scenario and its output folder); :func:`execute`
runs them in worker processes (``concurrent.futures``) that use the registry of the caller, so
components registered from Python take part.  A run that fails (a numerical blow-up, a
component error) is recorded with its reason in the table and an ``error.txt`` in its folder;
a job whose scenario could not even be built carries that reason; the others go on.
"""

from __future__ import annotations

import functools
import itertools
import math
import os
import traceback
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from .config import Scenario, apply_overrides, folder_label, load_yaml, resolve_scenario
from .errors import UsvlabError
from .registry import Registry
from .storage import atomic_path, atomic_write_text, replaced_folder

#: Columns of the Markdown comparison table, in order (``metrics.csv`` holds every metric).
TABLE_COLUMNS = [
    ("scenario", "scenario"),
    ("avoidance", "policy"),
    ("status", "status"),
    ("min_distance", "min dist [m]"),
    ("safety_violated", "d_min violated"),
    ("collided", "collided"),
    ("avoidance_onset_time", "onset [s]"),
    ("time_in_avoidance", "avoiding [s]"),
    ("course_alterations", "alterations"),
    ("small_alterations", "small"),
    ("course_total_variation", "course TV [rad]"),
    ("max_cross_track_error", "max abs(y_e) [m]"),
    ("final_cross_track_error", "final abs(y_e) [m]"),
    ("time_to_goal", "goal [s]"),
    ("path_length", "path [m]"),
]


@dataclass(frozen=True)
class Job:
    """One run of a batch: what to run (or why it cannot be built) and where its outputs go.

    Attributes
    ----------
    name
        The scenario's name, for tables.
    avoidance
        The avoidance policy's kind, for tables.
    out_dir
        The run's output folder.
    scenario
        The resolved scenario, ``None`` if it could not be built.
    error
        Why it could not be built.
    """

    name: str
    avoidance: str
    out_dir: Path
    scenario: Scenario | None = None
    error: str | None = None


@dataclass
class Outcome:
    """One run of a batch: its metrics, or why it failed."""

    scenario: str
    avoidance: str
    out_dir: Path
    metrics: dict[str, Any] | None = None
    error: str | None = None

    @property
    def ok(self) -> bool:
        """The run finished and its outputs are written."""
        return self.error is None


_WORKER_REGISTRY: Registry | None = None


class Interrupted(UsvlabError):
    """A batch stopped by Ctrl-C or SIGTERM; ``outcomes`` holds every job, the unfinished ones as failed."""

    def __init__(self, outcomes: list[Outcome]) -> None:
        self.outcomes = outcomes
        done = sum(o.ok or o.error != INTERRUPTED for o in outcomes)
        super().__init__(f"interrupted: {done} of {len(outcomes)} run(s) finished and are kept")


INTERRUPTED = "interrupted before it finished"


def _init_worker(registry: Registry) -> None:
    import signal
    import sys

    global _WORKER_REGISTRY
    _WORKER_REGISTRY = registry
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent decides; a worker stops when told to
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(1))  # unwinds, so no temporary file stays behind


def _run_job(job: Job, figures: bool, registry: Registry | None = None) -> tuple[dict[str, Any] | None, str | None]:
    from .api import run

    reg = registry if registry is not None else _WORKER_REGISTRY
    assert reg is not None, "worker started without a registry"
    if job.scenario is None:
        msg = detail = job.error or "scenario could not be built"
    else:
        try:
            result = run(job.scenario, registry=reg)
            result.save(job.out_dir, figures=figures)
            return result.metrics.model_dump(mode="json"), None
        except UsvlabError as exc:
            msg = detail = str(exc)
        except Exception as exc:  # a bug in a component must not take the batch down
            msg = f"{type(exc).__name__}: {exc}"
            detail = f"{msg}\n\n{traceback.format_exc()}"
    with replaced_folder(job.out_dir) as out:
        atomic_write_text(out / "error.txt", detail + "\n")
    return None, msg


def default_workers() -> int:
    """One worker process per core."""
    return max(1, os.cpu_count() or 1)


def execute(
    jobs: Sequence[Job],
    registry: Registry,
    *,
    workers: int = 1,
    figures: bool = True,
    progress: Callable[[int, int], None] | None = None,
) -> list[Outcome]:
    """Run the jobs, in ``workers`` processes if more than one; outcomes in the jobs' order.

    ``progress(done, total)`` is called after each finished run.
    """
    workers = max(1, min(workers, len(jobs)))
    total = len(jobs)
    results: list[tuple[dict[str, Any] | None, str | None]] = [(None, INTERRUPTED)] * total
    try:
        if workers == 1:
            for i, job in enumerate(jobs):
                results[i] = _run_job(job, figures, registry)
                if progress:
                    progress(i + 1, total)
        else:
            _run_in_pool(jobs, registry, workers, figures, progress, results)
    except KeyboardInterrupt:
        raise Interrupted(_outcomes(jobs, results)) from None
    return _outcomes(jobs, results)


def _outcomes(jobs: Sequence[Job], results: Sequence[tuple[dict[str, Any] | None, str | None]]) -> list[Outcome]:
    return [Outcome(j.name, j.avoidance, j.out_dir, m, err) for j, (m, err) in zip(jobs, results)]


def _run_in_pool(
    jobs: Sequence[Job],
    registry: Registry,
    workers: int,
    figures: bool,
    progress: Callable[[int, int], None] | None,
    results: list[tuple[dict[str, Any] | None, str | None]],
) -> None:
    """Run the jobs on a process pool; on Ctrl-C (or SIGTERM, turned into one) stop the workers at once."""
    import multiprocessing

    pool = ProcessPoolExecutor(max_workers=workers, initializer=_init_worker, initargs=(registry,))
    try:
        futures = {pool.submit(_run_job, job, figures): i for i, job in enumerate(jobs)}
        for done, fut in enumerate(as_completed(futures), 1):
            results[futures[fut]] = fut.result()
            if progress:
                progress(done, len(jobs))
    except KeyboardInterrupt:
        pool.shutdown(wait=False, cancel_futures=True)
        children = multiprocessing.active_children()
        for child in children:
            child.terminate()
        for child in children:
            child.join(timeout=10)
        raise
    pool.shutdown()


def variant(
    scenario: Scenario,
    registry: Registry,
    *,
    avoidance: str | None = None,
    overrides: Sequence[str] = (),
    source: str | None = None,
) -> Scenario:
    """``scenario`` with another avoidance policy (its own defaults unless it is the scenario's) and overrides."""
    sc = scenario if avoidance is None else scenario.with_component("avoidance", avoidance, registry=registry)
    if not overrides:
        return sc
    data = apply_overrides(sc.model_dump(mode="json"), overrides, source=source or "--set")
    return resolve_scenario(data, source=source or f"{sc.name} with overrides", registry=registry)


def _job(name: str, avoidance: str, out_dir: Path, build: Callable[[], Scenario]) -> Job:
    try:
        return Job(name, avoidance, out_dir, scenario=build())
    except UsvlabError as exc:
        return Job(name, avoidance, out_dir, error=str(exc))


def run_policies(
    scenario: Scenario,
    policies: Sequence[str],
    out_dir: Path,
    *,
    registry: Registry,
    workers: int = 1,
    figures: bool = True,
    policy_overrides: Mapping[str, Sequence[str]] | None = None,
) -> list[Outcome]:
    """Run ``scenario`` once per avoidance policy, outputs in ``out_dir/<policy>``.

    The scenario's own avoidance parameters are kept for the policy it names; the others
    start from their defaults.  ``policy_overrides`` maps a policy to extra ``dotted=value``
    overrides.
    """
    jobs = [
        _job(
            scenario.name,
            pol,
            Path(out_dir) / pol,
            functools.partial(
                variant,
                scenario,
                registry,
                avoidance=pol,
                overrides=(policy_overrides or {}).get(pol, ()),
                source=f"{scenario.name} [{pol}]",
            ),
        )
        for pol in policies
    ]
    return execute(jobs, registry, workers=workers, figures=figures)


def one_line(message: str, limit: int = 200) -> str:
    """A message folded to one line for a table cell (the full text is in the run's error.txt)."""
    text = " ".join(message.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def metrics_frame(outcomes: Sequence[Outcome]) -> pd.DataFrame:
    """One row per run with every metric (per-obstacle distances as ``min_distance.<name>``)."""
    rows = []
    for o in outcomes:
        row: dict[str, Any] = {"scenario": o.scenario, "avoidance": o.avoidance}
        if o.metrics is None:
            row["status"] = "failed: " + one_line(o.error or "")
        else:
            for k, v in o.metrics.items():
                if k == "min_distance_by_obstacle":
                    row.update({f"min_distance.{n}": d for n, d in v.items()})
                elif k not in ("scenario", "avoidance"):
                    row[k] = v
        rows.append(row)
    return pd.DataFrame(rows)


def markdown_table(frame: pd.DataFrame) -> str:
    """The comparison table of :data:`TABLE_COLUMNS` as Markdown."""
    cols = [c for c, _ in TABLE_COLUMNS if c in frame.columns]
    return markdown_table_of(frame[cols], dict(TABLE_COLUMNS))


def write_tables(frame: pd.DataFrame, out_dir: Path, stem: str = "metrics") -> tuple[Path, Path]:
    """``<stem>.csv`` (every metric) and ``<stem>.md`` (the comparison table), atomically."""
    out_dir = Path(out_dir)
    with atomic_path(out_dir / f"{stem}.csv") as tmp:
        frame.to_csv(tmp, index=False)
    md = atomic_write_text(out_dir / f"{stem}.md", markdown_table(frame))
    return out_dir / f"{stem}.csv", md


def compare(
    scenario: Scenario,
    policies: Sequence[str],
    out_dir: Path,
    *,
    registry: Registry,
    workers: int = 1,
    figures: bool = True,
    policy_overrides: Mapping[str, Sequence[str]] | None = None,
) -> tuple[list[Outcome], pd.DataFrame]:
    """Run the policies, write every run, the comparison tables and the overlaid figures."""
    out_dir = Path(out_dir)
    try:
        outcomes = run_policies(
            scenario, policies, out_dir, registry=registry, workers=workers, figures=figures, policy_overrides=policy_overrides
        )
    except Interrupted as exc:  # keep the table of what finished
        write_tables(metrics_frame(exc.outcomes), out_dir)
        raise
    frame = metrics_frame(outcomes)
    write_tables(frame, out_dir)
    ok = [o for o in outcomes if o.ok]
    if figures and ok:
        from .plotting import save_run_figures

        runs = [(o.avoidance, pd.read_parquet(o.out_dir / "trajectory.parquet")) for o in ok]
        save_run_figures(runs, scenario, out_dir)
    return outcomes, frame


def parse_vary(items: Sequence[str]) -> list[tuple[str, list[Any]]]:
    """``path=v1,v2,...`` items as ``(path, [values])``; values are YAML scalars."""
    import yaml

    out = []
    for item in items:
        if "=" not in item:
            raise UsvlabError(f"--vary needs dotted.path=v1,v2,... (got {item!r})")
        key, raw = item.split("=", 1)
        try:
            values = [load_yaml(v) for v in raw.split(",") if v.strip()]
        except yaml.YAMLError as exc:
            problem = getattr(exc, "problem", None) or str(exc)
            raise UsvlabError(f"--vary {key}: cannot parse the values {raw[:60]!r}: {problem}") from None
        if not values:
            raise UsvlabError(f"--vary {key}: no values")
        out.append((key.strip(), values))
    return out


def sweep(
    scenario: Scenario,
    policies: Sequence[str],
    vary: Sequence[tuple[str, Sequence[Any]]],
    out_dir: Path,
    *,
    registry: Registry,
    workers: int = 1,
    figures: bool = False,
) -> tuple[list[Outcome], pd.DataFrame]:
    """Every combination of the ``vary`` values (a Cartesian product) with every policy.

    Writes each run to ``out_dir/<combination>/<policy>``, and ``sweep.csv`` / ``sweep.md``
    with one row per run: the varied values, then the metrics.  A combination a policy cannot
    take (an unknown parameter, an invalid value) fails that run with the reason; the others
    go on.
    """
    out_dir = Path(out_dir)
    keys = [k for k, _ in vary]
    combos = list(itertools.product(*[v for _, v in vary])) or [()]
    jobs, settings = [], []
    policy_base = {pol: variant(scenario, registry, avoidance=pol) for pol in policies}
    for combo in combos:
        label = folder_label("_".join(f"{k.rsplit('.', 1)[-1]}={v}" for k, v in zip(keys, combo)) or "base")
        overrides = [f"{k}={v}" for k, v in zip(keys, combo)]
        for pol in policies:
            base = policy_base[pol].model_dump(mode="json")
            # a malformed path fails here for every combination alike: the whole sweep stops with it
            data = apply_overrides(base, overrides)
            jobs.append(
                _job(
                    scenario.name,
                    pol,
                    out_dir / label / pol,
                    functools.partial(resolve_scenario, data, source=f"{scenario.name} [{pol}]", registry=registry),
                )
            )
            settings.append(dict(zip(keys, combo)))
    try:
        outcomes = execute(jobs, registry, workers=workers, figures=figures)
    except Interrupted as exc:  # keep the table of what finished
        _sweep_tables(exc.outcomes, keys, settings, out_dir)
        raise
    return outcomes, _sweep_tables(outcomes, keys, settings, out_dir)


def _sweep_tables(
    outcomes: Sequence[Outcome], keys: Sequence[str], settings: Sequence[dict[str, Any]], out_dir: Path
) -> pd.DataFrame:
    """``sweep.csv`` and ``sweep.md`` of the outcomes."""
    frame = metrics_frame(outcomes)
    frame.insert(2, "setting", [o.out_dir.parent.name for o in outcomes])
    for i, k in enumerate(keys):
        frame.insert(3 + i, k, [s[k] for s in settings])
    with atomic_path(out_dir / "sweep.csv") as tmp:
        frame.to_csv(tmp, index=False)
    view = frame.copy()
    md_cols = ["avoidance", *keys, *[c for c, _ in TABLE_COLUMNS if c not in ("scenario", "avoidance")]]
    names = dict(TABLE_COLUMNS) | {k: k.rsplit(".", 1)[-1] for k in keys}
    view = view[[c for c in md_cols if c in view.columns]]
    atomic_write_text(out_dir / "sweep.md", markdown_table_of(view, names))
    return frame


INTEGER_COLUMNS = {"course_alterations", "small_alterations"}


def markdown_table_of(view: pd.DataFrame, names: dict[str, str]) -> str:
    """``view`` as a Markdown table: floats with two decimals, booleans as yes/no, missing as '-'."""

    def fmt(v: Any, integer: bool) -> Any:
        if isinstance(v, float):
            if math.isnan(v):
                return "-"
            return f"{v:.0f}" if integer else f"{v:.2f}"
        if isinstance(v, bool):
            return "yes" if v else "no"
        return "-" if v is None else v

    cells = pd.DataFrame({c: [fmt(v, c in INTEGER_COLUMNS) for v in view[c]] for c in view.columns})
    return str(cells.rename(columns=names).to_markdown(index=False, disable_numparse=True)) + "\n"
