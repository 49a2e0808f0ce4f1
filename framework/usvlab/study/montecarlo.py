"""Monte-Carlo batches of random encounters (``usvlab montecarlo``).

A :class:`MonteCarloSpec` (YAML, validated by pydantic like a scenario) names a base scenario
(own ship, route, components, engine and evaluation settings), the policies, and how the
obstacles are drawn.  The samples are a suite of the scenario generator named in
:data:`usvlab.contract.defaults.MONTE_CARLO_GENERATOR` (the built-in ``random_encounters``: obstacles on
collision courses with the own ship's nominal motion; its ``obstacles`` parameters are the spec's
``obstacles``), drawn from the spec's seed: sample ``i`` from ``numpy.random.default_rng([seed,
i])``, so a batch is reproducible and a sample does not depend on how many others are drawn.
Every policy sees the same samples, which makes the comparison paired.  The runs go through the
one study pipeline (:func:`usvlab.study.pipeline.run_study`); this module writes the batch's summary.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, field_validator

from ..contract.colregs import Encounter, classify
from ..contract.defaults import DEFAULT_POLICIES, MONTE_CARLO_GENERATOR
from ..contract.errors import ConfigError
from ..contract.kinematics import course_velocity
from ..contract.names import safe_name
from ..contract.storage import atomic_path, atomic_write_text
from ..contract.trajectory import Metrics
from ..sim.config import MAX_SEED, Scenario, apply_overrides, read_config_file, validation_problems
from ..sim.registry import Registry
from ..sim.templates import list_templates
from .batch import INTERRUPTED, Interrupted, Outcome, build_jobs
from .pipeline import run_study
from .stats import paired_difference, rate
from .store import cell
from .suite import generated
from .tables import one_line
from .variants import parse_variants


class MonteCarloSpec(BaseModel):
    """A Monte-Carlo batch: base scenario, sample count, seed, policies, obstacle distribution."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)

    name: str = Field(description="batch name; becomes a folder name (one path component)")
    base: str = Field(description="template name (see 'usvlab templates') or scenario file the samples start from")
    runs: int = Field(100, ge=1, description="number of samples")
    seed: int = Field(0, ge=0, le=MAX_SEED, description="seed of the sample generator")
    policies: list[str] = Field(default_factory=lambda: list(DEFAULT_POLICIES), min_length=1)
    overrides: list[str] = Field(default_factory=list, description="dotted=value overrides applied to the base")
    obstacles: dict[str, Any] = Field(
        default_factory=dict, description="how the obstacles are drawn: the generator's 'obstacles' parameters"
    )

    @field_validator("name")
    @classmethod
    def _safe_name(cls, v: str) -> str:
        return safe_name(v, "name")


def load_spec(path: str | Path, overrides: Sequence[str] = ()) -> MonteCarloSpec:
    """Read and validate a Monte-Carlo spec file."""
    from pydantic import ValidationError

    data = apply_overrides(read_config_file(path), overrides)
    try:
        return MonteCarloSpec.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(str(path), validation_problems(exc, MonteCarloSpec)) from None


def base_path(spec: MonteCarloSpec, relative_to: Path | None = None) -> str:
    """The template or file the samples start from (a file relative to ``relative_to``), as the generator takes it."""

    if spec.base in list_templates():
        return spec.base
    path = Path(spec.base)
    if not path.is_absolute() and relative_to is not None and not path.exists():
        path = relative_to / path
    return str(path)


def samples(spec: MonteCarloSpec, registry: Registry, relative_to: Path | None = None, source: str = "") -> list[Scenario]:
    """The spec's samples, drawn by the Monte-Carlo generator.

    Raises
    ------
    ConfigError
        Naming the spec file and the field, if the obstacle distribution or the base is invalid.
    """

    params = {"name": spec.name, "base": base_path(spec, relative_to), "overrides": spec.overrides, "obstacles": spec.obstacles}
    try:
        return list(generated(MONTE_CARLO_GENERATOR, spec.runs, spec.seed, params, registry))
    except ConfigError as exc:
        raise ConfigError(source or spec.name, exc.problems) from None


def run_batch(
    spec: MonteCarloSpec,
    out_dir: Path,
    *,
    registry: Registry,
    workers: int = 1,
    figures: bool = False,
    relative_to: Path | None = None,
    progress: Callable[[int, int, int], None] | None = None,
    source: str = "",
) -> tuple[list[Outcome], pd.DataFrame]:
    """Run every sample with every policy through the study pipeline (each run kept under
    ``runs/<sample>/<policy>``, the result store in ``out_dir``); write ``runs.csv``,
    ``summary.csv``, ``summary.md`` and a figure."""

    out_dir = Path(out_dir)
    drawn = samples(spec, registry, relative_to, source)
    variants = parse_variants(spec.policies, registry)
    jobs = build_jobs([(spec.name, s) for s in drawn], variants, registry, store_dir=out_dir)
    labels = {s.name: encounter_label(s) for s in drawn}
    d_min = drawn[0].evaluation.d_min
    try:
        res = run_study(
            jobs,
            out_dir,
            registry,
            variants=variants,
            workers=workers,
            figures=figures,
            progress=progress,
            record={"command": "montecarlo", "spec": spec.model_dump(mode="json")},
        )
    except Interrupted as exc:  # the summary of what finished
        _write_batch(spec, [o for o in exc.outcomes if o.error != INTERRUPTED], labels, d_min, out_dir)
        raise
    return res.outcomes, _write_batch(spec, res.outcomes, labels, d_min, out_dir)


def encounter_label(sample: Scenario) -> str:
    """The initial encounter of the own ship with each obstacle, e.g. ``head_on+crossing_give_way``."""
    own = sample.own_ship
    va = course_velocity(own.speed, own.heading)
    obs = sample.obstacles
    pos = np.array([o.position for o in obs])
    crs = np.array([o.heading for o in obs])
    vel = course_velocity([o.speed for o in obs], crs)
    codes = classify(np.array(own.position), own.heading, va, pos, crs, vel)
    return "+".join(sorted(Encounter(int(c)).label for c in codes))


def _write_batch(
    spec: MonteCarloSpec, outcomes: Sequence[Outcome], labels: dict[str, str], d_min: float, out_dir: Path
) -> pd.DataFrame:
    """``runs.csv``, ``summary.csv``, ``summary.md`` and the figure of the outcomes; returns the summary."""
    rows = []
    for o in outcomes:
        row: dict[str, Any] = {"sample": o.scenario, "avoidance": o.avoidance, "encounter": labels[o.scenario]}
        if o.metrics is None:
            row["status"] = "failed: " + one_line(o.error or "")
        else:
            row["status"] = "ok"
            m = dict(o.metrics)
            for key in ("min_distance_by_obstacle", "scenario", "avoidance"):
                m.pop(key, None)
            row.update({k: cell(v) for k, v in m.items()})
        rows.append(row)
    frame = pd.DataFrame(rows, columns=["sample", "avoidance", "encounter", "status"] if not rows else None)

    for col in Metrics.model_fields:  # every metric column exists, even when every run failed
        if col not in frame.columns and col not in ("scenario", "avoidance", "min_distance_by_obstacle"):
            frame[col] = np.nan
    frame["status"] = frame["status"].fillna("ok")
    out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_path(out_dir / "runs.csv") as tmp:
        frame.to_csv(tmp, index=False)
    summary = summarise(frame, spec.policies, d_min, seed=spec.seed)
    with atomic_path(out_dir / "summary.csv") as tmp:
        summary.to_csv(tmp, index=False)
    atomic_write_text(out_dir / "summary.md", summary_markdown(spec, summary, frame))
    if (frame["status"] == "ok").any():
        plot_distributions(frame, spec.policies, d_min, out_dir / "min_distance.png")
    return summary


def summarise(frame: pd.DataFrame, policies: Sequence[str], d_min: float, seed: int = 0) -> pd.DataFrame:
    """Per policy: rates with 95 % Wilson intervals, distance statistics, and a paired bootstrap interval
    of the mean difference in minimum distance against the first policy (:mod:`usvlab.study.stats`)."""

    ok = frame[frame["status"] == "ok"]
    ref = policies[0]
    rows = []
    for pol in policies:
        f = ok[ok["avoidance"] == pol]
        n = len(f)
        row: dict[str, Any] = {
            "policy": pol,
            "runs": int((frame["avoidance"] == pol).sum()),
            "failed": int(((frame["avoidance"] == pol) & (frame["status"] != "ok")).sum()),
        }
        for key, col in (("collision", "collided"), ("violation", "safety_violated"), ("goal", "reached_goal")):
            r = rate(f[col]) if n else rate([])
            row[f"{key}_rate"] = r.value
            row[f"{key}_ci_low"], row[f"{key}_ci_high"] = r.interval
        md = f["min_distance"].to_numpy(dtype=float)
        row["min_distance_mean"] = float(np.mean(md)) if n else math.nan
        row["min_distance_p05"] = float(np.percentile(md, 5)) if n else math.nan
        row["min_distance_median"] = float(np.median(md)) if n else math.nan
        for col in ("path_length", "time_in_avoidance", "course_alterations", "small_alterations", "max_cross_track_error"):
            row[f"{col}_mean"] = float(f[col].mean()) if n else math.nan
        if pol != ref:
            a = ok[ok["avoidance"] == pol].set_index("sample")["min_distance"]
            b = ok[ok["avoidance"] == ref].set_index("sample")["min_distance"]
            d = paired_difference((a - b).to_numpy(dtype=float), seed=seed)
            row["paired_min_distance_diff_mean"] = d.mean
            if d.ci is not None:
                row["paired_ci_low"], row["paired_ci_high"] = d.ci
        rows.append(row)
    return pd.DataFrame(rows)


def summary_markdown(spec: MonteCarloSpec, summary: pd.DataFrame, frame: pd.DataFrame) -> str:
    # long: the summary's rows in the order they are read
    def rate(r: pd.Series, key: str) -> str:
        return f"{100 * r[f'{key}_rate']:.1f} % [{100 * r[f'{key}_ci_low']:.1f}, {100 * r[f'{key}_ci_high']:.1f}]"

    lines = [
        f"# Monte-Carlo batch `{spec.name}`",
        "",
        f"{spec.runs} samples from `{spec.base}`, seed {spec.seed}; rates with 95 % Wilson intervals.",
        "",
        "| policy | runs | failed | collision | d_min violated | goal reached | min dist mean [m] | p05 [m] | "
        f"min dist - {spec.policies[0]} [m] (95 % CI) | path [m] | avoiding [s] | alterations (small) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for _, r in summary.iterrows():
        if "paired_min_distance_diff_mean" in r and not pd.isna(r.get("paired_min_distance_diff_mean")):
            lo, hi = r.get("paired_ci_low", math.nan), r.get("paired_ci_high", math.nan)
            paired = f"{r['paired_min_distance_diff_mean']:+.2f} [{lo:+.2f}, {hi:+.2f}]"
        else:
            paired = "(reference)" if r["policy"] == spec.policies[0] else "-"
        lines.append(
            f"| {r['policy']} | {r['runs']} | {r['failed']} | {rate(r, 'collision')} | {rate(r, 'violation')} | "
            f"{rate(r, 'goal')} | {r['min_distance_mean']:.2f} | {r['min_distance_p05']:.2f} | {paired} | "
            f"{r['path_length_mean']:.0f} | {r['time_in_avoidance_mean']:.1f} | "
            f"{r['course_alterations_mean']:.1f} ({r['small_alterations_mean']:.1f}) |"
        )
    ok = frame[frame["status"] == "ok"].copy()
    if len(ok):
        ok["obstacles"] = ok["encounter"].str.count(r"\+") + 1
        lines += [
            "",
            "By number of obstacles (collision / d_min violated / mean min distance):",
            "",
            "| policy | " + " | ".join(f"{n} obstacle(s)" for n in sorted(ok["obstacles"].unique())) + " |",
            "|---|" + "---|" * ok["obstacles"].nunique(),
        ]
        for pol in summary["policy"]:
            cells = []
            for n in sorted(ok["obstacles"].unique()):
                f = ok[(ok["avoidance"] == pol) & (ok["obstacles"] == n)]
                cells.append(
                    f"{100 * f['collided'].mean():.1f} % / {100 * f['safety_violated'].mean():.1f} % / "
                    f"{f['min_distance'].mean():.2f} m (n={len(f)})"
                    if len(f)
                    else "-"
                )
            lines.append(f"| {pol} | " + " | ".join(cells) + " |")
    enc = frame.drop_duplicates("sample")["encounter"].str.split("+")
    by_type = enc.explode().value_counts()
    by_count = enc.map(len).value_counts().sort_index()
    lines += [
        "",
        "Obstacles by initial encounter: "
        + ", ".join(f"{k} {v}" for k, v in by_type.items())
        + ". Samples by number of obstacles: "
        + ", ".join(f"{k}: {v}" for k, v in by_count.items())
        + ".",
    ]
    failed = frame[frame["status"] != "ok"]
    if len(failed):
        lines += ["", "Failed runs:", ""] + [f"- {r.sample} [{r.avoidance}]: {r.status}" for r in failed.itertuples()]
    return "\n".join(lines) + "\n"


def plot_distributions(frame: pd.DataFrame, policies: Sequence[str], d_min: float, path: Path) -> Path:
    """Empirical CDF of the minimum distance per policy, with the d_min line."""
    from matplotlib.figure import Figure

    from ..sim.plotting import COLORS, save_figure

    fig = Figure(figsize=(7, 4.5))
    ax = fig.add_subplot()
    ok = frame[frame["status"] == "ok"]
    for i, pol in enumerate(policies):
        md = np.sort(ok.loc[ok["avoidance"] == pol, "min_distance"].to_numpy(dtype=float))
        if len(md):
            ax.step(md, np.arange(1, len(md) + 1) / len(md), where="post", color=COLORS[i % len(COLORS)], label=pol)
    ax.axvline(d_min, color="k", ls="--", lw=1, label=f"d_min = {d_min:g} m")
    ax.set_xlabel("minimum distance to any obstacle [m]")
    ax.set_ylabel("fraction of samples")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    return save_figure(fig, path)
