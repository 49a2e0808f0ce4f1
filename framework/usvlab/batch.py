"""Many runs at once: policies compared on one scenario, scenario sets, failures recorded.

Runs are independent processes' work (``concurrent.futures``); a run that
fails (bad component parameters, a numerical blow-up) is recorded with its
reason in the table and an ``error.txt`` in its folder, and the others go on.
"""

from __future__ import annotations

import math
import os
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Sequence

import pandas as pd

from .config import Scenario, apply_overrides, resolve_scenario
from .errors import UsvlabError
from .io import atomic_path, atomic_write_text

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
        return self.error is None


def _run_one(data: dict[str, Any], source: str, out_dir: str, figures: bool) -> tuple[dict[str, Any] | None, str | None]:
    from .api import run

    out = Path(out_dir)
    try:
        scenario = resolve_scenario(data, source=source)
        result = run(scenario)
        result.save(out, figures=figures)
        return result.metrics.model_dump(mode="json"), None
    except UsvlabError as exc:
        msg = detail = str(exc)
    except Exception as exc:  # a bug in a component must not take the batch down
        msg = f"{type(exc).__name__}: {exc}"
        detail = f"{msg}\n\n{traceback.format_exc()}"
    atomic_write_text(out / "error.txt", detail + "\n")
    return None, msg


def policy_switch(current_kind: str, policy: str) -> list[str]:
    """Overrides that select ``policy``: its own defaults unless it is the scenario's policy already."""
    return [f"components.avoidance.kind={policy}"] + ([] if current_kind == policy else ["components.avoidance.params={}"])


def run_policies(
    scenario: Scenario, policies: Sequence[str], out_dir: Path, *, jobs: int = 1, figures: bool = True,
    policy_overrides: dict[str, Sequence[str]] | None = None,
) -> list[Outcome]:
    """Run ``scenario`` once per avoidance policy, outputs in ``out_dir/<policy>``.

    The scenario's own avoidance parameters are kept for the policy it names;
    the others start from their defaults.  ``policy_overrides`` maps a policy
    to extra ``dotted=value`` overrides.
    """
    tasks = []
    base = scenario.model_dump(mode="json")
    for pol in policies:
        ov = policy_switch(scenario.components.avoidance.kind, pol) + list((policy_overrides or {}).get(pol, ()))
        tasks.append((scenario.name, pol, apply_overrides(base, ov), Path(out_dir) / pol))
    return execute(tasks, jobs, figures)


def execute(
    tasks: list[tuple[str, str, dict[str, Any], Path]], jobs: int, figures: bool,
    progress: Callable[[int, int], None] | None = None,
) -> list[Outcome]:
    """Run ``(name, policy, scenario mapping, out_dir)`` tasks, in parallel processes if ``jobs > 1``.

    ``progress(done, total)`` is called after each finished run.
    """
    jobs = max(1, min(jobs, len(tasks)))
    total = len(tasks)
    results: list[tuple[dict[str, Any] | None, str | None]] = [(None, "not run")] * total
    if jobs == 1:
        for i, (name, pol, data, out) in enumerate(tasks):
            results[i] = _run_one(data, f"{name} [{pol}]", str(out), figures)
            if progress:
                progress(i + 1, total)
    else:
        with ProcessPoolExecutor(max_workers=jobs) as pool:
            futures = {pool.submit(_run_one, data, f"{name} [{pol}]", str(out), figures): i
                       for i, (name, pol, data, out) in enumerate(tasks)}
            for done, fut in enumerate(as_completed(futures), 1):
                results[futures[fut]] = fut.result()
                if progress:
                    progress(done, total)
    return [Outcome(name, pol, out, m, err) for (name, pol, _, out), (m, err) in zip(tasks, results)]


def default_jobs() -> int:
    return max(1, min(os.cpu_count() or 1, 4))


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
    out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_path(out_dir / f"{stem}.csv") as tmp:
        frame.to_csv(tmp, index=False)
    md = atomic_write_text(out_dir / f"{stem}.md", markdown_table(frame))
    return out_dir / f"{stem}.csv", md


def compare(
    scenario: Scenario, policies: Sequence[str], out_dir: Path, *, jobs: int = 1, figures: bool = True,
    policy_overrides: dict[str, Sequence[str]] | None = None,
) -> tuple[list[Outcome], pd.DataFrame]:
    """Run the policies, write every run, the comparison tables and the overlaid figures."""
    out_dir = Path(out_dir)
    outcomes = run_policies(scenario, policies, out_dir, jobs=jobs, figures=figures, policy_overrides=policy_overrides)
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
        values = [yaml.safe_load(v) for v in raw.split(",") if v.strip()]
        if not values:
            raise UsvlabError(f"--vary {key}: no values")
        out.append((key.strip(), values))
    return out


def sweep(
    scenario: Scenario, policies: Sequence[str], vary: Sequence[tuple[str, Sequence[Any]]], out_dir: Path, *,
    jobs: int = 1, figures: bool = False,
) -> tuple[list[Outcome], pd.DataFrame]:
    """Every combination of the ``vary`` values (a Cartesian product) with every policy.

    Writes each run to ``out_dir/<combination>/<policy>``, and ``sweep.csv`` /
    ``sweep.md`` with one row per run: the varied values, then the metrics.
    A combination a policy cannot take (an unknown parameter, an invalid value)
    fails that run with the reason; the others go on.
    """
    import itertools

    out_dir = Path(out_dir)
    base = scenario.model_dump(mode="json")
    keys = [k for k, _ in vary]
    combos = list(itertools.product(*[v for _, v in vary])) or [()]
    tasks, settings = [], []
    for combo in combos:
        label = "_".join(f"{k.rsplit('.', 1)[-1]}={v}" for k, v in zip(keys, combo)) or "base"
        for pol in policies:
            # a malformed path fails here for every combination alike: the whole sweep stops with it
            data = apply_overrides(base, policy_switch(scenario.components.avoidance.kind, pol)
                                   + [f"{k}={v}" for k, v in zip(keys, combo)])
            tasks.append((scenario.name, pol, data, out_dir / label / pol))
            settings.append(dict(zip(keys, combo)))
    outcomes = execute(tasks, jobs, figures)
    frame = metrics_frame(outcomes)
    frame.insert(2, "setting", [o.out_dir.parent.name for o in outcomes])
    for i, k in enumerate(keys):
        frame.insert(3 + i, k, [s[k] for s in settings])
    out_dir.mkdir(parents=True, exist_ok=True)
    with atomic_path(out_dir / "sweep.csv") as tmp:
        frame.to_csv(tmp, index=False)
    view = frame.copy()
    md_cols = ["avoidance", *keys, *[c for c, _ in TABLE_COLUMNS if c not in ("scenario", "avoidance")]]
    names = dict(TABLE_COLUMNS) | {k: k.rsplit(".", 1)[-1] for k in keys}
    view = view[[c for c in md_cols if c in view.columns]]
    atomic_write_text(out_dir / "sweep.md", markdown_table_of(view, names))
    return outcomes, frame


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
    return cells.rename(columns=names).to_markdown(index=False, disable_numparse=True) + "\n"
