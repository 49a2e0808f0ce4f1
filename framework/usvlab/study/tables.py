"""One table writer for every multi-run command: the comparison columns, the per-run metrics frame,
and Markdown/CSV files written atomically."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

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
