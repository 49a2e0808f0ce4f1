"""The Python API: every command of the CLI is a thin shell over a function here.

``registry`` is explicit everywhere: pass the registry your components are registered in
(:func:`usvlab.make_registry` with your plugins); ``None`` means the installed plugins
(:func:`usvlab.sim.registry.default_registry`).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd
import yaml

from ..contract.components import RecordedTraffic
from ..contract.defaults import ABLATION_VARIANTS, DEFAULT_POLICIES, FAMILY_DEFAULTS, RECORDED_TRAFFIC
from ..contract.errors import ConfigError, UsvlabError
from ..contract.extensions import Executor
from ..contract.names import folder_label as safe_label
from ..contract.storage import atomic_write_json, atomic_write_text, file_target, folder_lock
from ..contract.trajectory import compute_metrics
from ..sim.config import (
    Scenario,
    apply_overrides,
    config_hash,
    dump_scenario,
    load_scenario,
    read_config_file,
    resolve_scenario,
    switch_component,
    validation_problems,
)
from ..sim.engine import simulate
from ..sim.registry import Registry, default_registry
from ..sim.result import RunResult, json_safe
from ..sim.templates import bundled_file, list_templates, template_path
from ..study import pipeline as study
from ..study.batch import DEFAULT_RUN_TIMEOUT, Outcome, build_jobs, default_workers, metric_plugins
from ..study.evaluation import evaluate_metrics, run_record
from ..study.montecarlo import load_spec, run_batch
from ..study.pipeline import StudyResult, parse_vary, previous_invocations, run_study
from ..study.store import ResultStore
from ..study.suite import expand, write_suite
from ..study.variants import parse_variants

#: The paper's scenarios in its order (Tables 3-4).
PAPER_ORDER = ("head_on", "overtaking", "crossing", "multi_vessel")
#: Frame readings of the paper's tables and the template folders holding them.
READINGS = {"ned": "paper", "enu": "paper_enu"}


def _registry(registry: Registry | None) -> Registry:
    return default_registry() if registry is None else registry


def load(
    path: str | Path,
    overrides: Sequence[str] = (),
    *,
    kinds: Mapping[str, str | None] | None = None,
    registry: Registry | None = None,
) -> Scenario:
    """Read a scenario file, switch components and apply ``dotted=value`` overrides, validate.

    Parameters
    ----------
    kinds
        ``{family: kind}``: components to use instead of the file's (``None`` values are
        ignored); a component that changes starts from its default parameters.
    """
    registry = _registry(registry)
    data = read_config_file(path)
    for family, kind in (kinds or {}).items():
        if kind is not None:
            data = switch_component(data, family, kind)
    data = apply_overrides(data, overrides)
    return resolve_scenario(data, source=str(path), registry=registry, base_dir=Path(path).parent)


def run(
    scenario: Scenario | str | Path,
    overrides: Sequence[str] = (),
    *,
    registry: Registry | None = None,
) -> RunResult:
    """Run a scenario (a :class:`Scenario` or a file path, with ``dotted=value`` overrides)."""
    registry = _registry(registry)
    if not isinstance(scenario, Scenario):
        scenario = load_scenario(scenario, overrides, registry=registry)
    elif overrides:
        scenario = resolve_scenario(
            apply_overrides(scenario.model_dump(mode="json"), overrides), source="--set", registry=registry
        )
    out = simulate(scenario, registry)
    return RunResult(scenario, out.trajectory, compute_metrics(scenario, out.trajectory, out.wall_time, out.compiled_step))


def compose(
    base: str | Path,
    output: str | Path,
    *,
    name: str | None = None,
    overrides: Sequence[str] = (),
    kinds: Mapping[str, str | None] | None = None,
    registry: Registry | None = None,
    force: bool = False,
) -> Scenario:
    """Mix components into a complete scenario and write it (every default spelled out) to ``output``.

    ``output`` is written atomically; an existing file is replaced only with ``force``.  A
    symbolic link is written through (the file it points to is replaced, the link stays).

    Raises
    ------
    UsvlabError
        If ``output`` exists and ``force`` is false, or is not a regular file (a folder, a
        device, a FIFO, a socket).
    """

    final, exists = file_target(output)
    if exists and not force:
        via = f" (the link {output} points to it)" if final != Path(output) else ""
        raise UsvlabError(f"{final} exists{via}: pass --force to replace it, or choose another --output")
    sc = load(base, [*([f"name={name}"] if name else []), *overrides], kinds=kinds, registry=registry)
    dump_scenario(sc, output)
    return sc


def recorded_traffic(kind: str | None = None, registry: Registry | None = None) -> type[RecordedTraffic]:
    """The traffic model class that reads recordings (:data:`usvlab.contract.defaults.RECORDED_TRAFFIC` by default).

    Raises
    ------
    UsvlabError
        If ``kind`` is a traffic model that replays no recording.
    """
    kind = kind or RECORDED_TRAFFIC
    cls = _registry(registry).get("traffic", kind)
    if not isinstance(cls, RecordedTraffic):
        raise UsvlabError(f"traffic model {kind!r} replays no recording (it has no summarise and cut_scenario)")
    return cls


def ais_summary(path: str | Path, kind: str | None = None, registry: Registry | None = None) -> dict[str, Any]:
    """What the recording ``path`` holds (``usvlab ais FILE``): vessels, time span, area, message counts, rejects."""
    return recorded_traffic(kind, registry).summarise(Path(path))


def ais_scenario(
    path: str | Path,
    output: str | Path,
    *,
    origin: tuple[float, float],
    start: str | None = None,
    duration: float = 600.0,
    route: Sequence[tuple[float, float]] | None = None,
    speed: float = 5.0,
    d_min: float | None = None,
    kind: str | None = None,
    registry: Registry | None = None,
    force: bool = False,
) -> Scenario:
    """A scenario replaying the recording ``path`` written to ``output`` (``usvlab ais FILE --to-scenario``), with the
    safe distance ``d_min`` (m; ``None``: the model's choice).

    The recording is named relative to ``output``'s folder; the scenario is loaded (the recording
    read, the vessels of the window found) before it is written, so a bad window is reported and
    nothing is written.  ``output`` is written atomically, an existing file replaced only with
    ``force``.
    """
    registry = _registry(registry)
    final, exists = file_target(output)
    if exists and not force:
        raise UsvlabError(f"{final} exists: pass --force to replace it, or choose another --out")
    recording = Path(path).resolve()
    folder = Path(os.path.abspath(output)).parent  # where the scenario is loaded from (through a link, the link's)
    try:
        file = os.path.relpath(recording, folder)
    except ValueError:  # another drive: no relative path
        file = str(recording)
    data = recorded_traffic(kind, registry).cut_scenario(
        recording,
        origin=origin,
        start=start,
        duration=duration,
        route=route,
        speed=speed,
        name=safe_label(final.stem),
        file=Path(file).as_posix(),
    )
    if d_min is not None:
        data["d_min"] = float(d_min)
    sc = resolve_scenario(data, source=str(output), registry=registry, base_dir=folder)
    final.parent.mkdir(parents=True, exist_ok=True)
    header = f"# written by usvlab ais {recording.name} --to-scenario: the recording is read again when this file is loaded\n"
    atomic_write_text(final, header + yaml.safe_dump(data, sort_keys=False))
    return sc


def check_policies(policies: Sequence[str], registry: Registry | None = None) -> list[str]:
    """``policies`` after checking each is a registered avoidance policy (unknown names suggest close ones)."""
    registry = _registry(registry)
    if not policies:
        raise UsvlabError("at least one avoidance policy is needed")
    for p in policies:
        registry.info("avoidance", p)
    twice = sorted({p for p in policies if list(policies).count(p) > 1})
    if twice:
        raise UsvlabError(f"the policy {twice[0]!r} is given twice; a labelled variant needs its own label (LABEL=KIND:{{...}})")
    return list(policies)


def compare(
    scenario: Scenario,
    policies: str | Sequence[str | Any],
    out_dir: str | Path,
    *,
    registry: Registry | None = None,
    workers: int | None = None,
    figures: bool = True,
    policy_overrides: Mapping[str, Sequence[str]] | None = None,
    progress: Any = None,
) -> tuple[list[Outcome], pd.DataFrame]:
    """The same scenario with each policy or named variant (:func:`usvlab.study.variants.parse_variants`): each
    run's outputs, ``metrics.md``/``.csv`` and overlaid figures."""

    registry = _registry(registry)
    variants = parse_variants(policies, registry)
    with folder_lock(out_dir):
        return study.compare(
            scenario,
            variants,
            Path(out_dir),
            registry=registry,
            workers=workers or default_workers(),
            figures=figures,
            policy_overrides=policy_overrides,
            progress=progress,
        )


def sweep(
    scenario: Scenario,
    policies: Sequence[str],
    vary: Sequence[str],
    out_dir: str | Path,
    *,
    registry: Registry | None = None,
    workers: int | None = None,
    figures: bool = False,
) -> tuple[list[Outcome], pd.DataFrame]:
    """Every combination of the ``vary`` items (``dotted.path=v1,v2,...``) with every policy."""
    registry = _registry(registry)
    policies, axes = check_policies(policies, registry), parse_vary(vary)
    with folder_lock(out_dir):
        return study.sweep(
            scenario, policies, axes, Path(out_dir), registry=registry, workers=workers or default_workers(), figures=figures
        )


def paper(
    out_dir: str | Path = "runs/paper",
    *,
    policies: str | Sequence[str | Any] = DEFAULT_POLICIES,
    reading: str = "both",
    registry: Registry | None = None,
    workers: int | None = None,
    figures: bool = True,
    progress: Any = None,
) -> tuple[list[Outcome], pd.DataFrame]:
    """Reproduce the paper: its four scenarios (Tables 3-4) with every policy, figures and one summary table.

    Writes ``out_dir/<scenario>/`` per scenario (as :func:`compare`) and ``summary.md`` /
    ``summary.csv``.

    Parameters
    ----------
    reading
        ``ned`` (the tables' ``(x, y)`` as north, east), ``enu`` (as east, north) or ``both``;
        see the documentation's "Reproducing the paper".

    Returns
    -------
    outcomes, summary
        Every run's outcome and the summary table.
    """

    registry = _registry(registry)
    if reading not in (*READINGS, "both"):
        raise UsvlabError(f"reading must be one of ned, enu, both (got {reading!r})")
    folders = list(READINGS.values()) if reading == "both" else [READINGS[reading]]
    names = [f"{folder}/{name}" for folder in folders for name in PAPER_ORDER]
    scenarios = [load_scenario(template_path(n), registry=registry) for n in names]
    out = Path(out_dir)
    with folder_lock(out):
        outcomes, summary = study.paper(
            scenarios, policies, out, registry=registry, workers=workers or default_workers(), figures=figures, progress=progress
        )
    return outcomes, summary


def montecarlo(
    spec_path: str | Path,
    out_dir: str | Path | None = None,
    *,
    overrides: Sequence[str] = (),
    registry: Registry | None = None,
    workers: int | None = None,
    figures: bool = False,
    progress: Any = None,
) -> tuple[list[Outcome], pd.DataFrame, Path]:
    """Random encounters from a Monte-Carlo spec file; returns outcomes, the summary and the output folder."""

    registry = _registry(registry)
    spec = load_spec(spec_path, overrides)
    check_policies(spec.policies, registry)
    out = Path(out_dir) if out_dir is not None else Path("runs") / "montecarlo" / spec.name
    with folder_lock(out):
        outcomes, summary = run_batch(
            spec,
            out,
            registry=registry,
            workers=workers or default_workers(),
            figures=figures,
            relative_to=Path(spec_path).parent,
            progress=progress,
            source=str(spec_path),
        )
    return outcomes, summary, out


def ablation(
    out_dir: str | Path = "runs/ablation",
    *,
    registry: Registry | None = None,
    workers: int | None = None,
    progress: Any = None,
) -> pd.DataFrame:
    """The decision ablation: the paper's four scenarios and the canonical suite, per variant of the policies.

    The variants are the bundled policies file :data:`usvlab.contract.defaults.ABLATION_VARIANTS`: the
    paper read literally (a search at every sample, Step 1 duties, raw cost, zero margin), the
    same with persistent decisions and the hand-back with hysteresis only, and the defaults, for
    ``vo`` and ``pvo``; ``pvo`` with the defaults but handing back only once the avoided vessels
    are past and opening; ``sbg_srf`` with its defaults.  Writes the result store (every run under
    ``out_dir/runs``), ``ablation.csv`` (one row per run) and ``ablation.md`` (one row per scenario
    set and variant); returns the summary.
    """

    registry = _registry(registry)
    templates = list_templates()
    names = {
        "paper (Tables 3-4)": [f"paper/{n}" for n in PAPER_ORDER],
        "canonical suite": sorted(n for n in templates if n.startswith("canonical/")),
    }
    sets = {k: [load_scenario(templates[n], registry=registry) for n in v] for k, v in names.items()}
    variants = parse_variants([str(bundled_file(ABLATION_VARIANTS))], registry)
    out = Path(out_dir)
    with folder_lock(out):
        return study.ablation(sets, variants, out, registry=registry, workers=workers or default_workers(), progress=progress)


#: What :func:`batch` returns (the study pipeline's result).
BatchResult = StudyResult


def batch(
    sources: Sequence[str | Path],
    out_dir: str | Path,
    *,
    policies: str | Sequence[str | Any] = DEFAULT_POLICIES,
    registry: Registry | None = None,
    executor: str = FAMILY_DEFAULTS["executor"],
    executor_params: Mapping[str, Any] | None = None,
    workers: int | None = None,
    resume: bool = False,
    overwrite: bool = False,
    keep_runs: bool = False,
    figures: bool = False,
    metrics: Sequence[str] | Mapping[str, Mapping[str, Any]] | None = None,
    overrides: Sequence[str] = (),
    progress: Any = None,
    run_timeout: float | None = None,
) -> BatchResult:
    """Every scenario of the sources (folders, suite manifests, files) with every policy variant, into a store.

    Writes ``out_dir/results.parquet`` (one row per run, each finished run journaled at once),
    ``out_dir/batch.json`` (every invocation) and, with ``keep_runs``, every run's outputs under
    ``out_dir/runs/<scenario>/<variant>``.  Every run is validated before the first one starts.
    With ``resume`` the runs already in the store with the same configuration are not run
    again, failed ones are; rows whose configuration changed are superseded and rows of
    scenarios no longer in their suite are marked removed (:mod:`usvlab.study.store`).

    Parameters
    ----------
    policies
        Policy kinds or named variants (:func:`usvlab.study.variants.parse_variants`): a
        comma-separated text such as ``"pvo,pvo_d30=pvo:{d_min: 30},vo"``, or a list.
    executor, executor_params
        The executor plugin and its parameters (``workers`` defaults to ``workers``).
    overrides
        ``dotted=value`` overrides applied to every scenario (after switching the policy).
    run_timeout
        Wall-clock seconds one run may take (default :data:`usvlab.study.batch.DEFAULT_RUN_TIMEOUT`;
        ``0``: no limit).
    """
    from pydantic import ValidationError

    registry = _registry(registry)
    if resume and overwrite:
        raise UsvlabError("give --resume (keep the stored runs) or --overwrite (start again), not both")
    variants = parse_variants(policies, registry)
    out = Path(out_dir)
    params = {**({"workers": workers} if workers else {}), **(executor_params or {})}
    cls = registry.get("executor", executor)
    try:
        ex = registry.build(Executor, executor, {k: v for k, v in params.items() if k in cls.Params.model_fields})
    except ValidationError as exc:
        raise ConfigError(f"the {executor} executor's parameters", validation_problems(exc, cls.Params)) from None
    metric_plugins(registry, metrics)  # bad metric names or parameters stop the batch before anything is written
    scenarios = expand(sources, registry)
    if not scenarios:
        raise UsvlabError("the suites hold no scenarios")
    n_before = len(previous_invocations(out)) if resume else 0
    jobs = build_jobs(
        scenarios,
        variants,
        registry,
        overrides=overrides,
        store_dir=out if (keep_runs or figures) else None,
        tags={"invocation": n_before + 1},
    )
    with folder_lock(out):
        return run_study(
            jobs,
            out,
            registry,
            variants=variants,
            suites={s for s, _ in scenarios},
            resume=resume,
            overwrite=overwrite,
            executor=ex,
            figures=figures,
            metrics=metrics,
            progress=progress,
            timeout=DEFAULT_RUN_TIMEOUT if run_timeout is None else (run_timeout or None),
            record={"sources": [str(s) for s in sources], "overrides": list(overrides), "scenarios": len(scenarios)},
        )


def generate(
    kind: str,
    out_dir: str | Path,
    *,
    count: int = 10,
    seed: int = 0,
    params: Mapping[str, Any] | None = None,
    registry: Registry | None = None,
    overwrite: bool = False,
) -> Sequence[Path]:
    """Write ``count`` scenarios of generator ``kind`` drawn from ``seed`` to ``out_dir`` (one YAML each).

    The scenarios are drawn and written one at a time (at most
    :data:`usvlab.study.suite.MAX_SCENARIOS`).  The folder is replaced whole, so it holds exactly this
    suite; the files are the same on any machine for the same arguments.  Each file's first
    line is :data:`usvlab.study.suite.GENERATED_MARK`'s: an existing ``out_dir`` must be empty or a
    suite written so, unless ``overwrite`` (then whatever it holds is deleted).

    Returns
    -------
    Sequence[Path]
        The files written, in the generator's order.

    Raises
    ------
    UsvlabError
        If ``count`` is out of range, ``out_dir`` holds other files (without ``overwrite``), or
        the generator returns a scenario whose name cannot be a file name or is used twice.
    """

    registry = _registry(registry)
    return write_suite(
        kind, Path(out_dir), count=count, seed=seed, params=dict(params or {}), registry=registry, overwrite=overwrite
    )


def recompute_metrics(
    store_dir: str | Path,
    *,
    metrics: Sequence[str] | Mapping[str, Mapping[str, Any]] | None = None,
    registry: Registry | None = None,
    on_skip: Any = None,
) -> pd.DataFrame:
    """Compute metric plugins again on the kept runs of a store, without simulating them again.

    Reads each ``runs/<scenario>/<variant>/`` (``config.yaml``, ``trajectory.parquet``), rewrites
    its ``metrics.json`` and the run's row of ``results.parquet``; returns the table.  A run
    folder that cannot be read (a truncated trajectory, a missing config) is skipped and named
    through ``on_skip(folder, reason)``; the others go on.

    Raises
    ------
    UsvlabError
        If the store has no table or no kept runs (``usvlab batch --keep-runs``).
    """
    import json
    import math

    registry = _registry(registry)
    root = Path(store_dir)
    chosen = metric_plugins(registry, metrics)
    with folder_lock(root):
        store = ResultStore(root, resume=True)
        if not len(store):
            raise UsvlabError(f"{root} holds no results table; run 'usvlab batch ... --out {root} --keep-runs' first")
        folders = sorted(p.parent for p in (root / "runs").glob("*/*/trajectory.parquet"))
        if not folders:
            raise UsvlabError(f"{root} keeps no runs (runs/<scenario>/<policy>/): they are kept with 'usvlab batch --keep-runs'")
        by_hash: dict[str, list[dict[str, Any]]] = {}
        for rec in store.frame().to_dict("records"):
            row = {str(k): v for k, v in rec.items()}
            if row.get("state") in (None, "current"):
                by_hash.setdefault(str(row["config_hash"]), []).append(row)
        updates = []
        for folder in folders:
            try:
                sc = load_scenario(folder / "config.yaml", registry=registry)
                rows = by_hash.get(config_hash(sc), [])
                if not rows:
                    continue  # a run folder of another batch, or of a superseded run
                record = run_record(sc, pd.read_parquet(folder / "trajectory.parquet"), math.nan, registry)
                values = evaluate_metrics(record, chosen)
            except Exception as exc:  # a damaged run folder: name it and go on with the others
                if on_skip is not None:
                    on_skip(folder, f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}")
                continue
            old = json.loads((folder / "metrics.json").read_text()) if (folder / "metrics.json").exists() else {}
            atomic_write_json(folder / "metrics.json", json_safe({**old, **values}))
            for r in rows:
                updates.append({k: r[k] for k in ("scenario", "variant", "avoidance", "seed", "config_hash")} | values)
        store.update(updates)
        store.close()
        return store.frame()
