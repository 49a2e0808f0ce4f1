"""Monte-Carlo batches of random encounters (``usvlab montecarlo``).

A :class:`MonteCarloSpec` (YAML, validated by pydantic like a scenario) names a
base scenario (own ship, route, components, engine and evaluation settings)
and distributions for the obstacles.  Sample ``i`` is drawn from
``numpy.random.default_rng([seed, i])``, so a batch is reproducible and a
sample does not depend on how many others are drawn.  Every policy sees the
same samples, which makes the comparison paired.

Each obstacle is put on a collision course with the own ship's *nominal*
motion (along the first leg at the cruise speed): it would pass the own
ship's position at time ``t_enc`` at a distance ``|offset| <= miss_distance``,
crossing from a course relative to the path drawn uniformly from
``course_relative_deg``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from .batch import INTERRUPTED, Interrupted, Job, Outcome, execute, one_line, variant
from .colregs import Encounter, classify
from .config import MAX_SEED, Scenario, apply_overrides, load_scenario, read_config_file, safe_name
from .errors import ConfigError, UsvlabError
from .kinematics import course_velocity, wrap_angle
from .registry import Registry
from .storage import atomic_path, atomic_write_text

Range = tuple[float, float]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


def _ordered(r: Range, what: str) -> Range:
    if r[0] > r[1]:
        raise ValueError(f"{what}: lower bound {r[0]} above upper bound {r[1]}")
    return r


class ObstacleDistribution(_Model):
    """How the obstacles of one sample are drawn (uniform on each range)."""

    count: tuple[int, int] = Field((1, 3), description="number of obstacles, inclusive range")
    speed: Range = Field((1.0, 5.0), description="obstacle speed, m/s")
    time_to_encounter: Range = Field((20.0, 40.0), description="time at which it would meet the nominal own ship, s")
    miss_distance: float = Field(10.0, ge=0, description="largest offset of that meeting from the own ship, m")
    course_relative_deg: Range = Field((-180.0, 180.0), description="obstacle course relative to the path, deg")
    length: float = Field(8.0, gt=0, description="hull length, m")
    min_start_distance: float = Field(60.0, gt=0, description="reject samples starting closer than this to the own ship, m")

    @model_validator(mode="after")
    def _ranges(self) -> ObstacleDistribution:
        if self.count[0] < 1 or self.count[0] > self.count[1]:
            raise ValueError("count must be an increasing range of at least 1")
        for name in ("speed", "time_to_encounter", "course_relative_deg"):
            _ordered(getattr(self, name), name)
        if self.speed[0] <= 0:
            raise ValueError("speed must be positive")
        return self


class MonteCarloSpec(_Model):
    """A Monte-Carlo batch: base scenario, sample count, seed, policies, obstacle distribution."""

    name: str = Field(description="batch name; becomes a folder name (one path component)")
    base: str = Field(description="template name (see 'usvlab templates') or scenario file the samples start from")
    runs: int = Field(100, ge=1, description="number of samples")
    seed: int = Field(0, ge=0, le=MAX_SEED, description="seed of the sample generator")
    policies: list[str] = Field(default_factory=lambda: ["pvo", "vo", "sbg_srf"], min_length=1)
    overrides: list[str] = Field(default_factory=list, description="dotted=value overrides applied to the base")
    obstacles: ObstacleDistribution = Field(default_factory=ObstacleDistribution)

    @field_validator("name")
    @classmethod
    def _safe_name(cls, v: str) -> str:
        return safe_name(v, "name")


def load_spec(path: str | Path, overrides: Sequence[str] = ()) -> MonteCarloSpec:
    """Read and validate a Monte-Carlo spec file."""
    from pydantic import ValidationError

    from .config import validation_problems

    data = apply_overrides(read_config_file(path), overrides)
    try:
        return MonteCarloSpec.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(str(path), validation_problems(exc, MonteCarloSpec)) from None


def base_scenario(spec: MonteCarloSpec, relative_to: Path | None = None, *, registry: Registry | None = None) -> Scenario:
    """The scenario the samples start from: a template name or a file (relative to ``relative_to``)."""
    from .templates import list_templates

    templates = list_templates()
    if spec.base in templates:
        path = templates[spec.base]
    else:
        path = Path(spec.base)
        if not path.is_absolute() and relative_to is not None and not path.exists():
            path = relative_to / path
    return load_scenario(path, spec.overrides, registry=registry)


def sample_obstacles(spec: MonteCarloSpec, base: Scenario, i: int) -> list[dict[str, Any]]:
    """The obstacles of sample ``i`` (as scenario mappings)."""
    d = spec.obstacles
    rng = np.random.default_rng([spec.seed, i])
    own = base.own_ship
    p0 = np.asarray(own.position, dtype=float)
    wp = np.asarray(own.waypoints, dtype=float)
    leg = wp[1] - wp[0]
    path_course = math.atan2(float(leg[1]), float(leg[0]))
    v_own = course_velocity(own.cruise_speed or own.speed, path_course)
    out: list[dict[str, Any]] = []
    n = int(rng.integers(d.count[0], d.count[1] + 1))
    for j in range(n):
        for _ in range(1000):
            t_enc = rng.uniform(*d.time_to_encounter)
            speed = rng.uniform(*d.speed)
            course = wrap_angle(path_course + math.radians(rng.uniform(*d.course_relative_deg)))
            offset = rng.uniform(-d.miss_distance, d.miss_distance) * np.array([-math.sin(course), math.cos(course)])
            meet = p0 + v_own * t_enc + offset
            start = meet - course_velocity(speed, course) * t_enc
            far = np.hypot(*(start - p0)) >= d.min_start_distance
            apart = all(np.hypot(start[0] - o["position"][0], start[1] - o["position"][1]) >= 2 * d.length for o in out)
            if far and apart:
                break
        else:  # pragma: no cover - only with contradictory distributions
            raise ConfigError(spec.name, [("obstacles", "could not place an obstacle: widen the ranges")])
        out.append(
            {
                "name": f"OB{j + 1}",
                "position": [float(start[0]), float(start[1])],
                "heading": float(course),
                "speed": float(speed),
                "length": d.length,
            }
        )
    return out


def make_samples(spec: MonteCarloSpec, base: Scenario, registry: Registry | None = None) -> list[Scenario]:
    """Every sample as a scenario (the base with its obstacles, name and seed replaced)."""
    return [
        base.with_changes(
            {"name": f"{spec.name}_{i:04d}", "obstacles": sample_obstacles(spec, base, i), "seed": i}, registry=registry
        )
        for i in range(spec.runs)
    ]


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


def run_batch(
    spec: MonteCarloSpec,
    out_dir: Path,
    *,
    registry: Registry,
    workers: int = 1,
    figures: bool = False,
    relative_to: Path | None = None,
    progress: Callable[[int, int, int], None] | None = None,
) -> tuple[list[Outcome], pd.DataFrame]:
    """Run every sample with every policy; write ``results.parquet`` (the result store's table, as runs
    finish), ``runs.csv``, ``summary.csv``, ``summary.md`` and a figure."""
    out_dir = Path(out_dir)
    base = base_scenario(spec, relative_to, registry=registry)
    samples = make_samples(spec, base, registry)
    jobs = []
    for s in samples:
        for pol in spec.policies:
            where = out_dir / "runs" / s.name / pol
            try:
                jobs.append(Job(s.name, pol, where, scenario=variant(s, registry, avoidance=pol)))
            except UsvlabError as exc:
                jobs.append(Job(s.name, pol, where, error=str(exc)))
    labels = {s.name: encounter_label(s) for s in samples}
    try:
        from .store import ResultStore

        store = ResultStore(out_dir, overwrite=True)
        outcomes = execute(jobs, registry, workers=workers, figures=figures, progress=progress, store=store)
    except Interrupted as exc:  # the summary of what finished
        _write_batch(spec, [o for o in exc.outcomes if o.error != INTERRUPTED], labels, base, out_dir)
        raise
    return outcomes, _write_batch(spec, outcomes, labels, base, out_dir)


def _write_batch(
    spec: MonteCarloSpec, outcomes: Sequence[Outcome], labels: dict[str, str], base: Scenario, out_dir: Path
) -> pd.DataFrame:
    """``runs.csv``, ``summary.csv``, ``summary.md`` and the figure of the outcomes; returns the summary."""
    rows = []
    for o in outcomes:
        row: dict[str, Any] = {"sample": o.scenario, "avoidance": o.avoidance, "encounter": labels[o.scenario]}
        if o.metrics is None:
            row["status"] = "failed: " + one_line(o.error or "")
        else:
            from .store import cell

            row["status"] = "ok"
            m = dict(o.metrics)
            for key in ("min_distance_by_obstacle", "scenario", "avoidance"):
                m.pop(key, None)
            row.update({k: cell(v) for k, v in m.items()})
        rows.append(row)
    frame = pd.DataFrame(rows, columns=["sample", "avoidance", "encounter", "status"] if not rows else None)
    from .metrics import Metrics

    for col in Metrics.model_fields:  # every metric column exists, even when every run failed
        if col not in frame.columns and col not in ("scenario", "avoidance", "min_distance_by_obstacle"):
            frame[col] = np.nan
    frame["status"] = frame["status"].fillna("ok")
    out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_path(out_dir / "runs.csv") as tmp:
        frame.to_csv(tmp, index=False)
    summary = summarise(frame, spec.policies, base.evaluation.d_min, seed=spec.seed)
    with atomic_path(out_dir / "summary.csv") as tmp:
        summary.to_csv(tmp, index=False)
    atomic_write_text(out_dir / "summary.md", summary_markdown(spec, summary, frame))
    if (frame["status"] == "ok").any():
        plot_distributions(frame, spec.policies, base.evaluation.d_min, out_dir / "min_distance.png")
    return summary


def summarise(frame: pd.DataFrame, policies: Sequence[str], d_min: float, seed: int = 0) -> pd.DataFrame:
    """Per policy: rates with 95 % Wilson intervals, distance statistics, and a paired bootstrap interval
    of the mean difference in minimum distance against the first policy (scipy.stats.bootstrap)."""
    from scipy import stats

    from .report import wilson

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
            k = int(f[col].sum()) if n else 0
            lo, hi = wilson(k, n)
            row[f"{key}_rate"], row[f"{key}_ci_low"], row[f"{key}_ci_high"] = (k / n if n else math.nan), lo, hi
        md = f["min_distance"].to_numpy(dtype=float)
        row["min_distance_mean"] = float(np.mean(md)) if n else math.nan
        row["min_distance_p05"] = float(np.percentile(md, 5)) if n else math.nan
        row["min_distance_median"] = float(np.median(md)) if n else math.nan
        for col in ("path_length", "time_in_avoidance", "course_alterations", "small_alterations", "max_cross_track_error"):
            row[f"{col}_mean"] = float(f[col].mean()) if n else math.nan
        if pol != ref:
            a = ok[ok["avoidance"] == pol].set_index("sample")["min_distance"]
            b = ok[ok["avoidance"] == ref].set_index("sample")["min_distance"]
            diff = (a - b).dropna().to_numpy(dtype=float)
            row["paired_min_distance_diff_mean"] = float(diff.mean()) if len(diff) else math.nan
            if len(diff) >= 2 and np.ptp(diff) > 0:
                res = stats.bootstrap(
                    (diff,),
                    np.mean,
                    confidence_level=0.95,
                    n_resamples=2000,
                    rng=np.random.default_rng(seed),
                    method="percentile",
                )
                row["paired_ci_low"], row["paired_ci_high"] = (
                    float(res.confidence_interval.low),
                    float(res.confidence_interval.high),
                )
        rows.append(row)
    return pd.DataFrame(rows)


def summary_markdown(spec: MonteCarloSpec, summary: pd.DataFrame, frame: pd.DataFrame) -> str:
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

    from .plotting import COLORS, save_figure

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
