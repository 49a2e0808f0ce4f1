"""The result store of a batch: every finished run durable at once, each run counted once.

A store is a folder::

    DIR/results.parquet   the compacted table: one row per run (see "Batches" in the documentation)
    DIR/journal.jsonl     the rows finished since the last compaction, one JSON object a line
    DIR/batch.json        every invocation of the batch: sources, variants, executor, versions
    DIR/runs/<scenario>/<variant>/   each run's outputs, with --keep-runs

**Durable when finished.** A finished run's row is appended to the journal and flushed to disk
(``fsync``) before the batch goes on, so a crash, a ``kill -9`` or a full disk loses at most the
runs in flight.  The journal is compacted into ``results.parquet`` (rewritten atomically) every
few seconds and when the batch ends; the compaction writes the table first and empties the
journal after, and loading replays the journal over the table by run, so a crash between the two
loses and doubles nothing.  :func:`load_results` reads both; ``pandas.read_parquet(DIR /
"results.parquet")`` gives the table as of the last compaction.

**Counted once.** A run's identity is ``(scenario, variant, seed)``; its configuration is
``config_hash`` (SHA-256 of the resolved scenario).  A row's ``state`` says whether it counts:

* ``current``: the run of this identity as the suite now stands;
* ``superseded``: kept for history, never counted: a later invocation changed its configuration
  (the scenario file was edited, ``--set`` changed, the variant's parameters changed);
* ``removed``: its scenario is no longer in its suite.

Reports and paired statistics read the ``current`` rows only (:func:`current_results`), and
refuse a table holding two current rows of one identity.

The store does not lock its folder: the caller holds :func:`usvlab.contract.storage.folder_lock` for as
long as it writes (``usvlab batch`` does), so two batches never write into one store.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd

from ..contract.errors import OutputError, UsvlabError
from ..contract.storage import atomic_path

RESULTS_FILE = "results.parquet"
JOURNAL_FILE = "journal.jsonl"

#: Columns every row has, first and in this order; the metrics' columns follow.
META_COLUMNS = (
    "scenario",
    "variant",
    "avoidance",
    "seed",
    "state",
    "status",
    "error",
    "config_hash",
    "base_hash",
    "variant_hash",
    "variant_params",
    "invocation",
    "suite",
    "wall_time",
    "versions",
)
#: The columns without which a table is not a usvlab result table.
REQUIRED_COLUMNS = ("scenario", "avoidance", "status", "config_hash")

CURRENT, SUPERSEDED, REMOVED = "current", "superseded", "removed"


class StoreError(UsvlabError):
    """A result store that cannot be read or written; the message says what to do."""


class StoreWriteError(StoreError, OutputError):
    """The store's journal or table could not be written (a full disk): the batch stops, keeping what finished."""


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


def identity(row: Mapping[str, Any]) -> tuple[str, str, str]:
    """A row's identity ``(scenario, variant, seed)`` (the variant of a row without one is its policy)."""
    variant = row.get("variant")
    if variant is None or _missing(variant):
        variant = row.get("avoidance")
    seed = row.get("seed")
    return str(row.get("scenario")), str(variant), "-" if seed is None or _missing(seed) else str(int(seed))


def run_key(row: Mapping[str, Any]) -> str:
    """The key of one run in the store: its identity and configuration (a re-run of the same replaces it)."""
    return "|".join((*identity(row), str(row.get("config_hash"))))


def _read_table(root: Path) -> Any:
    """The compacted table of the store at ``root`` (an Arrow table), checked to be a usvlab table."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = results_path(root)
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise StoreError(
            f"{path} cannot be read ({str(exc).splitlines()[0][:200]}): it is damaged or not a Parquet file. "
            f"Move it away and run the batch again (--overwrite), or restore it from a copy"
        ) from None
    missing = [c for c in REQUIRED_COLUMNS if c not in table.column_names]
    if missing and table.num_rows:
        raise StoreError(
            f"{path} is not a usvlab result table: it lacks the column(s) {', '.join(missing)}. "
            "Choose another --out, or move that file away"
        )
    return table


def _read_journal(root: Path) -> tuple[list[dict[str, Any]], int]:
    """The rows of the journal and the number of torn lines dropped (only a last line can be torn)."""
    path = Path(root) / JOURNAL_FILE
    if not path.is_file():
        return [], 0
    rows, torn = [], 0
    with open(path, "rb") as f:
        lines = f.read().split(b"\n")
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except (json.JSONDecodeError, UnicodeDecodeError):
            if any(rest.strip() for rest in lines[i + 1 :]):
                raise StoreError(
                    f"{path}, line {i + 1}: not a JSON row; the journal is damaged. Move it away to keep the "
                    f"compacted table only (the runs it held will run again with --resume)"
                ) from None
            torn += 1  # a row cut by a crash while it was written: that run was in flight
            continue
        if not isinstance(row, dict) or any(c not in row for c in REQUIRED_COLUMNS):
            raise StoreError(f"{path}, line {i + 1}: not a usvlab result row")
        rows.append(row)
    return rows, torn


def load_results(root: str | Path) -> pd.DataFrame:
    """Every row of the store at ``root``, history included (also while its batch runs).

    Raises
    ------
    StoreError
        If there is no store there, or its table or journal cannot be read (the message says
        what to do).
    """
    root = Path(root)
    path = results_path(root)
    has_journal = (root / JOURNAL_FILE).is_file()
    if not path.is_file() and not has_journal:
        raise StoreError(f"{root} holds no results table ({RESULTS_FILE}); run 'usvlab batch ... --out {root}' first")
    rows = _Rows()
    if path.is_file():
        for row in _read_table(root).to_pylist():
            rows.put(row)
    for row in _read_journal(root)[0]:
        rows.put(row)
    return _ordered(pd.DataFrame(list(rows.rows.values())), sort=True)


def current_results(results: pd.DataFrame) -> pd.DataFrame:
    """The rows that count: state ``current`` (a table written before states existed counts whole).

    Raises
    ------
    StoreError
        If two current rows share an identity ``(scenario, variant, seed)``: the table would
        count a run twice.
    """
    frame = results.copy()
    if "variant" not in frame or frame["variant"].isna().all():
        frame["variant"] = frame["avoidance"]
    frame["variant"] = frame["variant"].fillna(frame["avoidance"])
    if "state" in frame:
        frame = frame[frame["state"].isna() | (frame["state"] == CURRENT)]
    keys = frame.apply(lambda r: identity(r), axis=1) if len(frame) else pd.Series(dtype=object)
    dup = keys[keys.duplicated(keep=False)]
    if len(dup):
        s, v, seed = dup.iloc[0]
        raise StoreError(
            f"the table holds {len(dup)} current rows for {dup.nunique()} run identity(ies), e.g. scenario {s!r}, "
            f"variant {v!r}, seed {seed}: each run must be counted once. Run 'usvlab batch ... --resume' to settle "
            "the store, or start it again with --overwrite"
        )
    return frame.reset_index(drop=True)


class _Rows:
    """Rows by run key, and the current run of each identity: a later current row of an identity
    supersedes the earlier one (replaying the journal gives the same rows as writing it)."""

    def __init__(self) -> None:
        self.rows: dict[str, dict[str, Any]] = {}
        self.current: dict[tuple[str, str, str], str] = {}

    def put(self, row: dict[str, Any]) -> None:
        key, ident = run_key(row), identity(row)
        self.rows[key] = row
        if (row.get("state") or CURRENT) == CURRENT:
            old = self.current.get(ident)
            if old is not None and old != key:
                self.rows[old] = {**self.rows[old], "state": SUPERSEDED}
            self.current[ident] = key
        elif self.current.get(ident) == key:
            del self.current[ident]


@dataclass
class Reconciled:
    """What a resumed batch did to the stored rows before running (:meth:`ResultStore.reconcile`)."""

    superseded: int = 0
    removed_scenarios: list[str] = field(default_factory=list)
    removed_rows: int = 0

    def summary(self) -> str:
        """One line, e.g. ``3 rows superseded, 1 scenario removed (2 rows)``; empty if nothing changed."""
        parts = []
        if self.superseded:
            parts.append(f"{self.superseded} row(s) superseded (configuration changed)")
        if self.removed_scenarios:
            parts.append(
                f"{len(self.removed_scenarios)} scenario(s) removed from the suite ({self.removed_rows} row(s)): "
                + ", ".join(self.removed_scenarios[:5])
                + (" ..." if len(self.removed_scenarios) > 5 else "")
            )
        return "; ".join(parts)


class ResultStore:
    """The rows of a batch: journaled as they come, compacted into ``results.parquet``.

    Parameters
    ----------
    root
        The store's folder (created).
    resume
        Keep the rows already in the store; :meth:`reconcile` and :meth:`done` tell which runs
        need not run again.
    overwrite
        Start empty even if the folder holds a table.  Without ``resume`` or ``overwrite`` a
        folder that holds a table is refused, so no result is lost by mistake; both together
        are refused too.
    flush_interval
        Seconds between two compactions while rows arrive; the interval grows to 50 times the
        duration of the last compaction, so that compacting never takes more than about 2 % of
        a long batch however large its table.
    """

    def __init__(self, root: str | Path, *, resume: bool = False, overwrite: bool = False, flush_interval: float = 2.0):
        if resume and overwrite:
            raise StoreError("give --resume (keep the stored runs) or --overwrite (start again), not both")
        self.root = Path(root)
        self.path = results_path(self.root)
        self.journal_path = self.root / JOURNAL_FILE
        self.flush_interval = flush_interval
        self._table = _Rows()
        self._rows = self._table.rows
        self._current = self._table.current
        self._dirty = False
        self._journal: int | None = None  # the journal's descriptor, open while rows arrive
        self._last_flush = time.monotonic()
        self._last_cost = 0.0
        self.flush_seconds = 0.0  # time spent journaling and compacting, for the benchmark
        self.torn_rows = 0
        exists = self.path.exists() or self.journal_path.exists()
        if exists and resume:
            for row in load_results(self.root).to_dict("records"):
                self._put({str(k): (None if _missing(v) else v) for k, v in row.items()})
            self.torn_rows = _read_journal(self.root)[1]
        elif exists and not overwrite:
            try:
                n = f"{len(load_results(self.root))} run(s)"
            except StoreError:
                n = "a table that cannot be read"
            raise StoreError(
                f"{self.root} already holds a result store with {n}: give --resume to add the missing runs, "
                "--overwrite to start again, or another --out"
            )
        self.root.mkdir(parents=True, exist_ok=True)
        if exists and overwrite:
            for p in (self.path, self.journal_path):
                if p.exists():
                    p.unlink()

    # -- reading ---------------------------------------------------------------------------

    def __len__(self) -> int:
        return len(self._rows)

    def row(self, key: str) -> dict[str, Any] | None:
        """The stored row of the run with run key ``key`` (:func:`run_key`)."""
        return self._rows.get(key)

    def done(self) -> set[str]:
        """Run keys of the current runs that finished well (a resumed batch skips them; failed runs run again)."""
        return {k for k in self._current.values() if self._rows[k].get("status") == "ok"}

    def frame(self) -> pd.DataFrame:
        """Every row (history included) as a table, meta columns first, rows by scenario and variant."""
        return _ordered(pd.DataFrame(list(self._rows.values())), sort=True)

    def variant_records(self) -> dict[str, tuple[str, str]]:
        """``{label: (variant_hash, description)}`` of the variants of the current rows."""
        out: dict[str, tuple[str, str]] = {}
        for key in self._current.values():
            r = self._rows[key]
            if r.get("variant_hash"):
                desc = f"{r.get('avoidance')}:{r.get('variant_params') or '{}'}"
                out[str(r.get("variant"))] = (str(r["variant_hash"]), desc)
        return out

    # -- changing --------------------------------------------------------------------------

    def reconcile(
        self,
        planned: Sequence[Mapping[str, Any]],
        suites: Iterable[str],
    ) -> Reconciled:
        """Settle the stored rows against the runs a resumed batch is about to make.

        A current row of a planned identity with another configuration, or of a planned
        scenario whose ``base_hash`` changed (a variant not run this time included), is marked
        ``superseded``.  The changed rows are journaled at once.

        Parameters
        ----------
        planned
            One mapping per planned run with ``scenario``, ``variant``, ``seed``,
            ``config_hash`` and ``base_hash`` (the scenario as the suite gives it, with the
            batch's overrides, before the variant).
        suites
            The suites of this invocation: a current row of one of them whose scenario is
            not planned any more is marked ``removed``.
        """
        out = Reconciled()
        by_ident = {identity(p): p for p in planned}
        base = {str(p["scenario"]): p.get("base_hash") for p in planned}
        suite_set = set(suites)
        removed: dict[str, int] = {}
        changed = []
        for ident, key in list(self._current.items()):
            row = self._rows[key]
            scenario = ident[0]
            plan = by_ident.get(ident)
            if plan is not None:
                stale = str(plan["config_hash"]) != str(row.get("config_hash"))
            elif scenario in base:
                stale = row.get("base_hash") is not None and row.get("base_hash") != base[scenario]
            elif row.get("suite") in suite_set:
                removed[scenario] = removed.get(scenario, 0) + 1
                changed.append({**row, "state": REMOVED})
                continue
            else:
                continue
            if stale:
                out.superseded += 1
                changed.append({**row, "state": SUPERSEDED})
        for row in changed:
            self._put(row)
            self._append(row)
        out.removed_scenarios = sorted(removed)
        out.removed_rows = sum(removed.values())
        return out

    def add(self, row: Mapping[str, Any]) -> None:
        """Add one finished run's row as the current row of its identity, durably (journaled, fsynced).

        Raises
        ------
        StoreError
            If the journal cannot be written (a full disk): the batch must stop, since what
            runs after would not be kept.
        """
        r = {k: cell(v) for k, v in row.items()}
        r.setdefault("state", CURRENT)
        t0 = time.perf_counter()
        self._put(r)
        self._append(r)
        self.flush_seconds += time.perf_counter() - t0
        if time.monotonic() - self._last_flush >= max(self.flush_interval, 50.0 * self._last_cost):
            self.flush()

    def update(self, rows: Iterable[Mapping[str, Any]]) -> None:
        """Replace values of stored rows (matched by :func:`run_key`), then compact the table."""
        for r in rows:
            key = run_key(r)
            merged = {**self._rows.get(key, {}), **{k: cell(v) for k, v in r.items()}}
            self._put(merged)
            self._append(merged)
        self.flush(final=True)

    def _put(self, row: dict[str, Any]) -> None:
        self._table.put(row)
        self._dirty = True

    def _append(self, row: Mapping[str, Any]) -> None:
        """Append one row to the journal as one line and flush it to disk.

        A line that cannot be written whole (a full disk) is cut off again, so the journal never
        keeps half a row.
        """
        data = json.dumps(_json_row(row), sort_keys=True, allow_nan=False).encode() + b"\n"
        start = None
        try:
            if self._journal is None:
                self.root.mkdir(parents=True, exist_ok=True)
                self._journal = os.open(self.journal_path, os.O_RDWR | os.O_APPEND | os.O_CREAT | os.O_NOFOLLOW, 0o644)
                _cut_torn_tail(self._journal)
            start = os.lseek(self._journal, 0, os.SEEK_END)
            view = memoryview(data)
            while view:
                view = view[os.write(self._journal, view) :]
            os.fsync(self._journal)
        except OSError as exc:
            if start is not None and self._journal is not None:
                with contextlib.suppress(OSError):
                    os.ftruncate(self._journal, start)
            raise StoreWriteError(
                f"cannot write the journal {self.journal_path}: {exc.strerror or exc}; the runs finished before "
                "are kept, the batch stops (free space, then --resume)"
            ) from None

    def flush(self, *, final: bool = False) -> None:
        """Compact: write the whole table atomically, then empty the journal.

        A failed compaction (a full disk) leaves the journal as it is, so nothing is lost; it
        raises :class:`StoreError` only when ``final``.
        """
        import pyarrow.parquet as pq

        if not self._dirty and not final:
            return
        t0 = time.perf_counter()
        try:
            table = _to_table(list(self._rows.values()))
            with atomic_path(self.path) as tmp:
                pq.write_table(table, tmp)
            self._truncate_journal()
        except OSError as exc:
            self._last_flush = time.monotonic()
            if final:
                raise StoreWriteError(
                    f"cannot write {self.path}: {exc.strerror or exc}; every finished run is kept in "
                    f"{self.journal_path} (free space, then 'usvlab batch ... --resume' compacts it)"
                ) from None
            return
        self._dirty = False
        self._last_cost = time.perf_counter() - t0
        self.flush_seconds += self._last_cost
        self._last_flush = time.monotonic()

    def _truncate_journal(self) -> None:
        if self._journal is not None:
            os.ftruncate(self._journal, 0)
            os.fsync(self._journal)
        elif self.journal_path.exists():
            with open(self.journal_path, "r+b") as f:
                f.truncate(0)
                os.fsync(f.fileno())

    def close(self) -> None:
        """Compact one last time (if anything changed) and close the journal; an empty journal is removed."""
        try:
            if self._dirty:
                self.flush(final=True)
        finally:
            if self._journal is not None:
                os.close(self._journal)
                self._journal = None
            if self.journal_path.exists() and self.journal_path.stat().st_size == 0 and self.path.exists():
                self.journal_path.unlink()


def _cut_torn_tail(fd: int) -> None:
    """Cut a journal's last line if a crash left it without its newline (the run was in flight), so
    that the next row starts a line of its own."""
    size = os.lseek(fd, 0, os.SEEK_END)
    if size == 0 or os.pread(fd, 1, size - 1) == b"\n":
        return
    tail = os.pread(fd, min(size, 1 << 20), max(0, size - (1 << 20)))
    keep = size - len(tail) + tail.rfind(b"\n") + 1 if b"\n" in tail else 0
    os.ftruncate(fd, keep)


def _json_row(row: Mapping[str, Any]) -> dict[str, Any]:
    """A row with plain JSON values (numpy scalars as numbers, non-finite floats as null)."""
    out: dict[str, Any] = {}
    for k, v in row.items():
        if hasattr(v, "item") and not isinstance(v, str | bytes):
            v = v.item()
        if isinstance(v, float) and not math.isfinite(v):
            v = None
        elif not isinstance(v, str | int | float | bool | type(None)):
            v = str(v)
        out[k] = v
    return out


def _to_table(rows: list[dict[str, Any]]) -> Any:
    """The rows as one Arrow table, meta columns first, rows by scenario and variant.

    A column whose cells do not share one type (a plugin changed what it returns between two
    versions) is stored as text rather than failing the write.
    """
    import pyarrow as pa

    frame = _ordered(pd.DataFrame(rows), sort=True)
    try:
        return pa.Table.from_pandas(frame, preserve_index=False)
    except (pa.ArrowInvalid, pa.ArrowTypeError):
        for c in frame.columns:
            try:
                pa.array(frame[c], from_pandas=True)
            except (pa.ArrowInvalid, pa.ArrowTypeError):
                frame[c] = frame[c].map(lambda v: None if _missing(v) else str(v))
        return pa.Table.from_pandas(frame, preserve_index=False)


def _ordered(frame: pd.DataFrame, *, sort: bool) -> pd.DataFrame:
    """``frame`` with the meta columns first and the others sorted (rows by scenario and variant if ``sort``)."""
    if frame.empty and not len(frame.columns):
        return pd.DataFrame(columns=list(META_COLUMNS))
    frame = frame.copy()
    for c in META_COLUMNS:
        if c not in frame.columns:
            frame[c] = None
    if frame["variant"].isna().any():
        frame["variant"] = frame["variant"].fillna(frame["avoidance"])
    rest = sorted(c for c in frame.columns if c not in META_COLUMNS)
    frame = frame[[*META_COLUMNS, *rest]]
    if sort:
        frame = frame.sort_values(["scenario", "variant"], kind="stable").reset_index(drop=True)
    return frame


def _missing(v: Any) -> bool:
    try:
        return bool(pd.isna(v))
    except (TypeError, ValueError):  # arrays and the like
        return False
