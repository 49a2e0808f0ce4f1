"""The result store of a batch: one tidy table of runs in Parquet, appended as runs finish.

A store is a folder::

    DIR/results.parquet     one row per run (see "Batches" in the documentation)
    DIR/runs/<scenario>/<policy>/   each run's outputs, with --keep-runs
    DIR/batch.json          what the batch was: suites, policies, executor, versions

``results.parquet`` is rewritten whole, atomically (a temporary file renamed over it), at most
every ``flush_interval`` seconds and when the batch ends or is interrupted: a reader always
finds a complete table of the runs finished so far, ``pandas.read_parquet(DIR /
"results.parquet")`` in one call (:func:`load_results`).  Values that are mappings or lists
(per-obstacle figures) are stored as JSON text.

The store does not lock its folder: the caller holds :func:`usvlab.storage.folder_lock` for as
long as it writes (``usvlab batch`` does), so two batches never write into one store.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from .errors import UsvlabError
from .storage import atomic_path

RESULTS_FILE = "results.parquet"
#: Columns every row has, first and in this order; the metrics' columns follow.
META_COLUMNS = (
    "scenario",
    "avoidance",
    "status",
    "error",
    "config_hash",
    "seed",
    "suite",
    "wall_time",
    "versions",
)


def cell(value: Any) -> Any:
    """A value as a table cell: mappings and lists as JSON text, non-finite floats as missing."""
    if isinstance(value, Mapping | list | tuple):
        return json.dumps(value, sort_keys=True, default=str)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def results_path(root: str | Path) -> Path:
    """Where the table of the store at ``root`` is."""
    return Path(root) / RESULTS_FILE


def load_results(root: str | Path) -> pd.DataFrame:
    """The results table of the store at ``root`` (also while its batch runs).

    Raises
    ------
    UsvlabError
        If there is no table there.
    """
    path = results_path(root)
    if not path.is_file():
        raise UsvlabError(f"{root} holds no results table ({RESULTS_FILE}); run 'usvlab batch ... --out {root}' first")
    return pd.read_parquet(path)


class ResultStore:
    """The rows of a batch, written to ``results.parquet`` as they come.

    Parameters
    ----------
    root
        The store's folder (created).
    resume
        Keep the rows already in the store; :meth:`done` tells which runs need not run again.
    overwrite
        Start empty even if the folder holds a table.  Without ``resume`` or ``overwrite`` a
        folder that holds a table is refused, so no result is lost by mistake.
    flush_interval
        Seconds between two writes of the table while rows arrive; the interval grows to 50
        times the duration of the last write, so that writing never takes more than about 2 %
        of a long batch however large its table.

    Only the rows added since the last write are turned into a table at each write; the
    rows already written are kept as one table and concatenated with them.
    """

    def __init__(self, root: str | Path, *, resume: bool = False, overwrite: bool = False, flush_interval: float = 2.0):
        self.root = Path(root)
        self.path = results_path(self.root)
        self.flush_interval = flush_interval
        self._rows: dict[str, dict[str, Any]] = {}
        self._pending: dict[str, dict[str, Any]] = {}
        self._written = _empty_table()
        self._last_flush = time.monotonic()
        self._last_cost = 0.0
        self.flush_seconds = 0.0  # time spent writing the table, for the benchmark
        if self.path.exists():
            if resume:
                import pyarrow.parquet as pq

                self._written = pq.read_table(self.path)
                for row in self._written.to_pandas().to_dict("records"):
                    self._rows[str(row["config_hash"])] = {str(k): (None if _missing(v) else v) for k, v in row.items()}
            elif not overwrite:
                raise UsvlabError(
                    f"{self.root} already holds a results table with {len(pd.read_parquet(self.path))} run(s): "
                    "give --resume to add the missing runs, --overwrite to start again, or another --out"
                )
        self.root.mkdir(parents=True, exist_ok=True)

    def __len__(self) -> int:
        return len(self._rows)

    def done(self) -> set[str]:
        """Config hashes of the runs that finished well (a resumed batch skips them; failed runs run again)."""
        return {k for k, r in self._rows.items() if r.get("status") == "ok"}

    def row(self, key: str) -> dict[str, Any] | None:
        """The stored row of the run with config hash ``key``."""
        return self._rows.get(key)

    def add(self, row: Mapping[str, Any]) -> None:
        """Add (or replace, by ``config_hash``) one run's row; the table is written if it is due."""
        key = str(row["config_hash"])
        self._rows[key] = self._pending[key] = {k: cell(v) for k, v in row.items()}
        if time.monotonic() - self._last_flush >= max(self.flush_interval, 50.0 * self._last_cost):
            self.flush()

    def update(self, rows: Iterable[Mapping[str, Any]]) -> None:
        """Replace the values of stored rows (matched by ``config_hash``), then write the table."""
        for r in rows:
            key = str(r["config_hash"])
            merged = {**self._rows.get(key, {}), **{k: cell(v) for k, v in r.items()}}
            self._rows[key] = self._pending[key] = merged
        self.flush(final=True)

    def frame(self) -> pd.DataFrame:
        """Every row as a table, meta columns first, the others sorted, rows by scenario and policy."""
        return _ordered(pd.DataFrame(list(self._rows.values())), sort=True)

    def flush(self, *, final: bool = False) -> None:
        """Write the table now (atomically) if anything changed; ``final`` also sorts its rows.

        The rows already written stay an Arrow table; only the new rows are converted, and the
        two are concatenated (types promoted where a column was empty before).
        """
        import pyarrow as pa
        import pyarrow.compute as pc
        import pyarrow.parquet as pq

        if not self._pending and not final:
            return
        t0 = time.perf_counter()
        new = pa.Table.from_pandas(pd.DataFrame(list(self._pending.values())), preserve_index=False)
        old = self._written
        if old.num_rows and self._pending:
            old = old.filter(pc.invert(pc.is_in(old["config_hash"].cast(pa.string()), pa.array(list(self._pending)))))
        table = pa.concat_tables([t for t in (old, new) if t.num_columns], promote_options="permissive").combine_chunks()
        names = table.column_names
        table = table.select([c for c in META_COLUMNS if c in names] + sorted(c for c in names if c not in META_COLUMNS))
        if final and table.num_rows:
            table = table.sort_by([("scenario", "ascending"), ("avoidance", "ascending")])
        with atomic_path(self.path) as tmp:
            pq.write_table(table, tmp)
        self._written = table
        self._pending.clear()
        self._last_cost = time.perf_counter() - t0
        self.flush_seconds += self._last_cost
        self._last_flush = time.monotonic()


def _empty_table() -> Any:
    import pyarrow as pa

    return pa.table({})


def _ordered(frame: pd.DataFrame, *, sort: bool) -> pd.DataFrame:
    """``frame`` with the meta columns first and the others sorted (rows by scenario and policy if ``sort``)."""
    if frame.empty and not len(frame.columns):
        return pd.DataFrame(columns=list(META_COLUMNS))
    for c in META_COLUMNS:
        if c not in frame.columns:
            frame[c] = None
    rest = sorted(c for c in frame.columns if c not in META_COLUMNS)
    frame = frame[[*META_COLUMNS, *rest]]
    if sort:
        frame = frame.sort_values(["scenario", "avoidance"], kind="stable").reset_index(drop=True)
    return frame


def _missing(v: Any) -> bool:
    try:
        return bool(pd.isna(v))
    except (TypeError, ValueError):  # arrays and the like
        return False
