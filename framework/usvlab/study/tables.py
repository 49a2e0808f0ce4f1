"""One table writer for every multi-run command: the comparison columns, the per-run metrics frame,
and Markdown/CSV files written atomically."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd

from ..contract.storage import atomic_path, atomic_write_text
from .store import cell

if TYPE_CHECKING:  # pragma: no cover
    from .batch import Outcome


def one_line(message: str, limit: int = 200) -> str:
    """A message folded to one line for a table cell (the full text is in the run's error.txt)."""
    text = " ".join(message.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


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


def metrics_frame(outcomes: Sequence[Outcome]) -> pd.DataFrame:
    """One row per run with every metric (per-obstacle distances as ``min_distance.<name>``, other
    mappings as JSON text)."""

    rows = []
    for o in outcomes:
        row: dict[str, Any] = {"scenario": o.scenario, "avoidance": o.avoidance}
        if o.metrics is None:
            row["status"] = "failed: " + one_line(o.error or "")
        else:
            row["status"] = "ok"
            for k, v in o.metrics.items():
                if k == "min_distance_by_obstacle" and isinstance(v, Mapping):
                    row.update({f"min_distance.{n}": d for n, d in v.items()})
                elif k not in ("scenario", "avoidance", "status"):
                    row[k] = cell(v)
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


def mean_interval(values: Any) -> str:
    """``mean ± half-width`` of the 95 % normal interval of the finite values (``-`` without any)."""
    v = np.asarray([x for x in values if x is not None and not (isinstance(x, float) and math.isnan(x))], dtype=float)
    if not len(v):
        return "-"
    half = 1.96 * v.std(ddof=1) / math.sqrt(len(v)) if len(v) > 1 else 0.0
    return f"{v.mean():.2f} ± {half:.2f}"


def condition_table(study: Path, suite: str, conditions: Mapping[str, str]) -> str:
    """A study's table for one suite: a row per condition and policy variant, from the result stores
    ``study/<suite>-<condition>`` (those that exist), with collisions, ``d_min`` violations, goals and groundings as
    rates with 95 % Wilson intervals, alterations and the COLREG score as means with 95 % normal intervals."""
    from .stats import rate
    from .store import current_results, load_results

    head = "| condition | policy | runs | collisions | d_min violated | goal reached | grounded | alterations | COLREG score |"
    lines = [head, "|" + "---|" * 9]
    for key, label in conditions.items():
        folder = study / f"{suite}-{key}"
        if not (folder / "results.parquet").exists():
            continue
        df = current_results(load_results(folder))
        for variant, g in df.groupby("variant", sort=False):
            land = "grounded" in g and "min_distance_to_land" in g and g["min_distance_to_land"].notna().any()
            grounded = rate(g["grounded"]).text() if land else "-"
            lines.append(
                f"| {label} | {variant} | {len(g)} | {rate(g['collided']).text()} | {rate(g['safety_violated']).text()} "
                f"| {rate(g['reached_goal']).text()} | {grounded} | {mean_interval(g['course_alterations'].to_numpy())} "
                f"| {mean_interval(g['colreg_score'].to_numpy())} |"
            )
    return "\n".join(lines)


def study_tables(study: Path, conditions: Mapping[str, str]) -> str:
    """:func:`condition_table` of every suite with a store ``study/<suite>-<condition>``, under a heading each."""
    stores = [p for p in study.iterdir() if (p / "results.parquet").is_file() and "-" in p.name]
    suites = sorted({p.name.rsplit("-", 1)[0] for p in stores})
    return "\n".join(f"### {suite}\n\n{condition_table(study, suite, conditions)}\n" for suite in suites)
