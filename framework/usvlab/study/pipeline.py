"""One study pipeline for every multi-run command.

A study is a list of :class:`usvlab.study.batch.Job` (scenarios x policy variants, every one validated
before any runs, :func:`usvlab.study.batch.build_jobs`) run by the batch engine into a result store at
its output folder.  :func:`run_study` is that one path: it opens the store (new, or resumed and
settled, :mod:`usvlab.study.store`), records the invocation in ``batch.json``, runs the jobs on an
executor and compacts the store.  The commands differ only in which jobs they build and which
tables they write from the outcomes (:mod:`usvlab.study.tables`, with the statistics of
:mod:`usvlab.study.stats`):

=============  =====================================================  ==============================
command        jobs                                                   tables
=============  =====================================================  ==============================
``batch``      suites x variants, runs under ``runs/<scenario>/``     ``usvlab report``
``compare``    one scenario x variants, runs under ``<variant>/``     ``metrics.md``, figures
``paper``      the paper's scenarios x policies, ``<scenario>/``      per scenario, ``summary.md``
``sweep``      one scenario x combinations x policies                 ``sweep.md``
``montecarlo`` the ``random_encounters`` generator x policies         ``summary.md`` (rates, CIs)
``ablation``   paper + canonical scenarios x the ablation variants    ``ablation.md``
=============  =====================================================  ==============================

Every study folder is a result store: ``results.parquet``, ``journal.jsonl`` and ``batch.json``
next to the command's own tables.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import itertools
import platform
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pandas as pd

from ..contract.defaults import FAMILY_DEFAULTS
from ..contract.errors import UsvlabError
from ..contract.extensions import Executor
from ..contract.names import MAX_NAME_LENGTH, folder_label
from ..contract.storage import atomic_path, atomic_write_json, atomic_write_text, child_path
from ..contract.version import __version__
from ..sim.config import Scenario, apply_overrides, load_yaml, resolve_scenario
from ..sim.registry import Registry
from .batch import INTERRUPTED, Interrupted, Job, MetricChoice, Outcome, build_jobs, execute, lazy_job, metric_plugins, variant
from .store import ResultStore, StoreError
from .tables import TABLE_COLUMNS, markdown_table_of, metrics_frame, write_tables
from .variants import Variant, parse_variants


@dataclass
class StudyResult:
    """What :func:`run_study` did: every run's outcome, the store's rows, and the counts."""

    outcomes: list[Outcome]
    results: pd.DataFrame
    out_dir: Path
    skipped: int
    store_seconds: float
    reconciled: str = ""

    @property
    def failed(self) -> list[Outcome]:
        """The runs that failed in this invocation or earlier ones kept in the store."""
        return [o for o in self.outcomes if not o.ok]


def previous_invocations(out_dir: Path) -> list[dict[str, Any]]:
    """The invocations recorded in a store's ``batch.json`` (one for a store of an earlier version)."""
    import json

    meta = Path(out_dir) / "batch.json"
    if not meta.is_file():
        return []
    try:
        data = json.loads(meta.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return []
    if not isinstance(data, dict):
        return []
    runs = data.get("invocations")
    if isinstance(runs, list):
        return [r for r in runs if isinstance(r, dict)]
    return [data]


def run_study(
    jobs: Sequence[Job],
    out_dir: Path,
    registry: Registry,
    *,
    variants: Sequence[Variant] = (),
    suites: Iterable[str] = (),
    resume: bool = False,
    overwrite: bool = True,
    executor: Executor | None = None,
    workers: int = 1,
    figures: bool = False,
    metrics: MetricChoice = None,
    progress: Callable[[int, int, int], None] | None = None,
    timeout: float | None = None,
    record: Mapping[str, Any] | None = None,
) -> StudyResult:
    """Run ``jobs`` into the result store at ``out_dir`` (the caller holds the folder's lock).

    Parameters
    ----------
    variants
        The variants the jobs were built from: a label already in a resumed store for another
        configuration is refused.
    suites
        The suites of this invocation (a resumed store marks their vanished scenarios removed).
    resume, overwrite
        Keep and settle the stored rows, or start the store again (:class:`ResultStore`).
    executor, workers
        Where the runs go (default: the local pool of ``workers``).
    record
        Extra fields of this invocation's entry in ``batch.json`` (sources, overrides, ...).

    Raises
    ------
    StoreError
        A label that changed meaning, or a store that cannot be read.
    """

    out = Path(out_dir)
    if executor is None:
        executor = registry.build(Executor, FAMILY_DEFAULTS["executor"], {"workers": max(1, workers)})
    chosen = metric_plugins(registry, metrics)
    previous = previous_invocations(out) if resume else []
    store = ResultStore(out, resume=resume, overwrite=overwrite and not resume)
    stored = store.variant_records()
    for v in variants:
        if v.label in stored and stored[v.label][0] != v.hash:
            raise StoreError(
                f"the label {v.label!r} is in the store {out} as {stored[v.label][1]}, and now stands for "
                f"{v.describe()}: give the new variant another label, or start the store again with --overwrite"
            )
    reconciled = store.reconcile([j.ident_row() for j in jobs], set(suites)) if resume else None
    done = store.done() if resume else set()
    skipped = sum(j.key in done for j in jobs)
    invocation = {
        "invocation": len(previous) + 1,
        "started": datetime.now(UTC).isoformat(timespec="seconds"),
        **dict(record or {}),
        "variants": {v.label: {"kind": v.kind, "params": dict(v.params), "hash": v.hash} for v in variants},
        "policies": [v.label for v in variants] or list(dict.fromkeys(j.avoidance for j in jobs)),
        "metrics": {m.kind: m.params.model_dump(mode="json") for m in chosen},
        "executor": executor.describe(),
        "run_timeout": timeout,
        "runs": len(jobs),
        "skipped": skipped,
        "reconciled": reconciled.summary() if reconciled else "",
        "usvlab": __version__,
        "python": platform.python_version(),
    }
    # the latest invocation's fields stay at the top level, where readers of earlier stores look
    atomic_write_json(out / "batch.json", {**invocation, "invocations": [*previous, invocation]})
    outcomes = execute(
        jobs,
        registry,
        executor=executor,
        figures=figures,
        metrics=chosen,
        store=store,
        skip=done,
        progress=progress,
        timeout=timeout,
    )
    summary = reconciled.summary() if reconciled else ""
    return StudyResult(outcomes, store.frame(), out, skipped, store.flush_seconds, summary)


def compare_jobs(
    scenario: Scenario,
    variants: Sequence[Variant],
    out_dir: Path,
    registry: Registry,
    *,
    policy_overrides: Mapping[str, Sequence[str]] | None = None,
) -> list[Job]:
    """One job per variant on ``scenario``, outputs in ``out_dir/<label>`` (validated before any runs).

    The scenario's own avoidance parameters are kept for the policy it names; the others start
    from their defaults.  ``policy_overrides`` maps a label to extra ``dotted=value`` overrides.
    """
    jobs: list[Job] = []
    for v in variants:
        jobs += build_jobs([("", scenario)], [v], registry, overrides=(policy_overrides or {}).get(v.label, ()))
    return [dataclasses.replace(j, out_dir=child_path(out_dir, j.avoidance), root=Path(out_dir)) for j in jobs]


def compare(
    scenario: Scenario,
    policies: str | Sequence[str | Variant],
    out_dir: Path,
    *,
    registry: Registry,
    workers: int = 1,
    figures: bool = True,
    policy_overrides: Mapping[str, Sequence[str]] | None = None,
    progress: Callable[[int, int, int], None] | None = None,
) -> tuple[list[Outcome], pd.DataFrame]:
    """Run the policies or variants on one scenario: every run, the comparison tables (``metrics.csv``/``.md``),
    the result store and the overlaid figures."""
    out_dir = Path(out_dir)
    variants = parse_variants(policies, registry)
    jobs = compare_jobs(scenario, variants, out_dir, registry, policy_overrides=policy_overrides)
    try:
        res = run_study(
            jobs,
            out_dir,
            registry,
            variants=variants,
            workers=workers,
            figures=figures,
            progress=progress,
            record={"command": "compare", "scenario": scenario.name},
        )
    except Interrupted as exc:  # keep the table of what finished
        write_tables(metrics_frame(exc.outcomes), out_dir)
        raise
    return res.outcomes, compare_tables(scenario, res.outcomes, out_dir, figures=figures)


def compare_tables(scenario: Scenario, outcomes: Sequence[Outcome], out_dir: Path, *, figures: bool) -> pd.DataFrame:
    """``metrics.csv``/``.md`` of one scenario's runs and, with ``figures``, their overlaid figures."""
    frame = metrics_frame(outcomes)
    write_tables(frame, out_dir)
    ok = [o for o in outcomes if o.ok]
    if figures and ok:
        from ..sim.plotting import save_run_figures

        runs = [(o.avoidance, pd.read_parquet(Path(str(o.out_dir)) / "trajectory.parquet")) for o in ok]
        save_run_figures(runs, scenario, out_dir)
    return frame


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
    used: set[str] = set()
    for combo in combos:
        label = unique_label(
            folder_label("_".join(f"{k.rsplit('.', 1)[-1]}={v}" for k, v in zip(keys, combo)) or "base"), combo, used
        )
        overrides = [f"{k}={v}" for k, v in zip(keys, combo)]
        for pol in policies:
            base = policy_base[pol].model_dump(mode="json")
            # a malformed path fails here for every combination alike: the whole sweep stops with it
            data = apply_overrides(base, overrides)
            jobs.append(
                dataclasses.replace(
                    lazy_job(
                        scenario.name,
                        pol,
                        out_dir / label / pol,
                        functools.partial(resolve_scenario, data, source=f"{scenario.name} [{pol}]", registry=registry),
                    ),
                    tags={"variant": f"{pol}[{label}]", "avoidance": pol},
                )
            )
            settings.append(dict(zip(keys, combo)))
    try:
        res = run_study(jobs, out_dir, registry, workers=workers, figures=figures, record={"command": "sweep", "vary": keys})
    except Interrupted as exc:  # keep the table of what finished
        _sweep_tables(exc.outcomes, keys, settings, out_dir)
        raise
    return res.outcomes, _sweep_tables(res.outcomes, keys, settings, out_dir)


def unique_label(label: str, key: Any, used: set[str]) -> str:
    """``label``, or ``label`` shortened with a hash of ``key`` if another combination has it already.

    Free text becomes the same folder name in several ways (``x/y``, ``x_y``, ``x?y``; names cut at
    the length limit); each run still gets its own folder.  Compared case-insensitively, as some
    file systems do.
    """
    out = label
    if out.lower() in used:
        digest = hashlib.sha256(repr(key).encode()).hexdigest()[:8]
        out = f"{label[: MAX_NAME_LENGTH - 9]}-{digest}"
    used.add(out.lower())
    return out


def _sweep_tables(
    outcomes: Sequence[Outcome], keys: Sequence[str], settings: Sequence[dict[str, Any]], out_dir: Path
) -> pd.DataFrame:
    """``sweep.csv`` and ``sweep.md`` of the outcomes."""
    frame = metrics_frame(outcomes)
    frame.insert(2, "setting", [Path(str(o.out_dir)).parent.name for o in outcomes])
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


def paper(
    scenarios: Sequence[Scenario],
    policies: str | Sequence[str | Variant],
    out_dir: Path,
    *,
    registry: Registry,
    workers: int = 1,
    figures: bool = True,
    progress: Callable[[int, int, int], None] | None = None,
) -> tuple[list[Outcome], pd.DataFrame]:
    """The paper's scenarios with every policy, as one study: each scenario's folder as :func:`compare`
    writes it (``out_dir/<scenario>/``), one result store and ``summary.csv``/``.md`` in ``out_dir``."""
    out_dir = Path(out_dir)
    variants = parse_variants(policies, registry)
    jobs = [j for sc in scenarios for j in compare_jobs(sc, variants, out_dir / sc.name, registry)]
    outcomes: list[Outcome] = []
    try:
        res = run_study(
            jobs,
            out_dir,
            registry,
            variants=variants,
            workers=workers,
            figures=figures,
            progress=progress,
            record={"command": "paper", "scenarios": [sc.name for sc in scenarios]},
        )
        outcomes = res.outcomes
    except Interrupted as exc:  # the tables of what finished
        outcomes = [o for o in exc.outcomes if o.ok or o.error != INTERRUPTED]
        raise
    finally:
        frames = []
        for sc in scenarios:
            mine = [o for o in outcomes if o.scenario == sc.name]
            if mine:
                frames.append(compare_tables(sc, mine, out_dir / sc.name, figures=figures))
        summary = pd.concat(frames, ignore_index=True) if frames else metrics_frame([])
        write_tables(summary, out_dir, "summary")
    return outcomes, summary


def ablation(
    sets: Mapping[str, Sequence[Scenario]],
    variants: Sequence[Variant],
    out_dir: Path,
    *,
    registry: Registry,
    workers: int = 1,
    progress: Callable[[int, int, int], None] | None = None,
) -> pd.DataFrame:
    """Every scenario of every set with every variant, as one study; ``ablation.csv`` (one row per run)
    and ``ablation.md`` (one row per set and variant, :func:`summarise_ablation`); returns the summary.

    A scenario's name is prefixed with its set's position (``s1__head_on``) so that two sets may hold
    scenarios of one name.
    """
    out_dir = Path(out_dir)
    scenarios = [
        (set_name, sc.with_changes({"name": f"s{i}__{sc.name}"}, registry=registry))
        for i, (set_name, members) in enumerate(sets.items(), 1)
        for sc in members
    ]
    jobs = build_jobs(scenarios, variants, registry, store_dir=out_dir)
    res = run_study(
        jobs, out_dir, registry, variants=variants, workers=workers, progress=progress, record={"command": "ablation"}
    )
    titles = {v.label: v.title for v in variants}
    runs = metrics_frame(res.outcomes)
    runs.insert(0, "variant", [titles[o.avoidance] for o in res.outcomes])
    runs.insert(0, "set", [j.tags["suite"] for j in jobs])
    with atomic_path(out_dir / "ablation.csv") as tmp:
        runs.to_csv(tmp, index=False)
    summary = summarise_ablation(runs)
    atomic_write_text(out_dir / "ablation.md", str(summary.to_markdown(index=False, floatfmt=".2f")) + "\n")
    return summary


def summarise_ablation(runs: pd.DataFrame) -> pd.DataFrame:
    """One row per scenario set and variant: safety, alterations, searches, time avoiding, goals."""
    rows = []
    for (set_name, label), g in runs.groupby(["set", "variant"], sort=False):
        ok = g[g["status"] == "ok"]
        rows.append(
            {
                "scenarios": set_name,
                "variant": label,
                "runs": len(g),
                "failed": int((g["status"] != "ok").sum()),
                "min dist [m]": float(ok["min_distance"].min()),
                "below d_min": int(ok["safety_violated"].sum()),
                "collisions": int(ok["collided"].sum()),
                "alterations (mean, max)": f"{ok['course_alterations'].mean():.1f}, {int(ok['course_alterations'].max())}",
                "small (mean)": round(float(ok["small_alterations"].mean()), 1),
                "searches (mean)": round(float(ok["searches"].mean()), 1),
                "avoiding [s] (mean)": round(float(ok["time_in_avoidance"].mean()), 1),
                "goal reached": f"{int(ok['reached_goal'].sum())}/{len(g)}",
            }
        )
    return pd.DataFrame(rows)
