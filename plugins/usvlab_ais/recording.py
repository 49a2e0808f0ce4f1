"""Recorded AIS traffic read from a file: NMEA sentences or an archive's CSV, as one table of position reports.

:func:`read_recording` looks at a file's content (never its name) and reads one of three layouts:

``nmea``
    One AIS sentence per line (``!AIVDM``, ``!AIVDO``, ``!BSVDM``, ... any two-letter talker), each line
    carrying its reception time in one of two ways: an NMEA 4.0 tag block ``\\s:...,c:<unix seconds>*hh\\``
    in front of the sentence (a ``c:`` of 13 digits or more is taken as milliseconds), or a leading
    timestamp ``YYYY-MM-DDTHH:MM:SS[.fff][Z|+hh:mm]`` (a space may replace the ``T``; without an offset
    the time is UTC) followed by a separator (space, comma, semicolon, tab or ``|``).  A leading
    timestamp wins over a tag block.  The sentences are decoded with pyais: position reports of types
    1, 2, 3 (class A), 18 and 19 (class B); static data of types 5 (class A, two sentences assembled into
    one message), 24 (part A the name, part B ship type and dimensions) and 19 (both).  The fragments of
    a multi-sentence message are grouped by their sequence id, channel, talker and fragment count, in
    the order they arrive; a message is complete when all its fragments came in order, and takes the
    time of its last fragment.
``dma``
    The Danish Maritime Authority's AIS archive (daily ``aisdk-YYYY-MM-DD.csv``): header ``# Timestamp,
    Type of mobile,MMSI,Latitude,Longitude,Navigational status,ROT,SOG,COG,Heading,IMO,Callsign,Name,Ship
    type,Cargo type,Width,Length,...``, times ``DD/MM/YYYY HH:MM:SS`` (UTC), ship type as a phrase
    (``Cargo``, ``Passenger``, ...; mapped back to its AIS code).  Rows of base stations, aids to
    navigation and aircraft are left out (``not_vessel``).
``marinecadastre``
    The US MarineCadastre (NOAA/BOEM) archive: header ``MMSI,BaseDateTime,LAT,LON,SOG,COG,Heading,
    VesselName,IMO,CallSign,VesselType,Status,Length,Width,Draft,Cargo,TransceiverClass`` (older files
    spell the last column ``TranscieverClass`` or lack it; the 2024 files' ``mmsi,base_date_time,
    longitude,latitude,...`` is read too), times ISO ``2023-01-01T00:00:00`` (UTC).

Values become usvlab's units: time POSIX seconds (float, UTC); SOG m/s (knots x 1852/3600); COG and
heading radians clockwise from north.  AIS's "not available" values become NaN: SOG 102.3 kn (and
above), COG 360 deg (and above, or negative), heading 511 (anything above 359).  A latitude of 91 or a
longitude of 181 (or anything outside +-90 / +-180) is no position: the report is rejected
(``no_position``).  Rows that are exact duplicates of an earlier one are dropped (``duplicate``).

Every line or row that does not become a report is counted under ``Recording.rejects`` by its reason:
``undecodable`` (not an AIS sentence pyais can read, a wrong checksum, a malformed tag block, a CSV row
whose MMSI or numbers do not parse), ``no_time`` (no time found or the time does not parse),
``not_ais`` (another NMEA sentence, e.g. ``$GPRMC``), ``incomplete`` (a fragment of a multi-sentence
message whose other fragments never came), ``no_position``, ``not_vessel``, ``duplicate``.  Decoded
messages of other types are counted in ``messages`` and otherwise left alone.

A file that cannot be read, a CSV whose header matches no known layout, or a file without a single
usable position report raises :class:`usvlab.contract.errors.ConfigError` naming the file and ``field``.
"""

from __future__ import annotations

import io
import math
import re
from collections import Counter
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from pyais import NMEAMessage, TagBlock

from usvlab.contract.errors import ConfigError

__all__ = [
    "DMA_COLUMNS",
    "MARINECADASTRE_COLUMNS",
    "REPORT_COLUMNS",
    "Recording",
    "VesselInfo",
    "read_recording",
    "summary",
]

KNOT = 1852.0 / 3600.0
"""One knot in m/s."""

REPORT_COLUMNS = ("mmsi", "time", "lat", "lon", "sog", "cog", "heading", "msg_type")
"""The columns of :attr:`Recording.reports`, in order."""

DMA_COLUMNS = (
    "# Timestamp", "Type of mobile", "MMSI", "Latitude", "Longitude", "Navigational status", "ROT", "SOG", "COG",
    "Heading", "IMO", "Callsign", "Name", "Ship type", "Cargo type", "Width", "Length",
    "Type of position fixing device", "Draught", "Destination", "ETA", "Data source type", "A", "B", "C", "D",
)  # fmt: skip
"""The header of the Danish Maritime Authority's daily CSV files."""

MARINECADASTRE_COLUMNS = (
    "MMSI", "BaseDateTime", "LAT", "LON", "SOG", "COG", "Heading", "VesselName", "IMO", "CallSign", "VesselType",
    "Status", "Length", "Width", "Draft", "Cargo", "TransceiverClass",
)  # fmt: skip
"""The header of the MarineCadastre CSV files up to 2023."""

POSITION_TYPES = frozenset({1, 2, 3, 18, 19})

# The columns each CSV layout needs, by usvlab's name; a header is recognised when it holds all of them.
_DMA_NEEDS = {"time": "Timestamp", "mmsi": "MMSI", "lat": "Latitude", "lon": "Longitude", "sog": "SOG", "cog": "COG",
              "heading": "Heading"}  # fmt: skip
_DMA_STATIC = {"name": "Name", "ship_type": "Ship type", "beam": "Width", "length": "Length", "mobile": "Type of mobile"}
_MC_NEEDS = {"mmsi": "MMSI", "time": "BaseDateTime", "lat": "LAT", "lon": "LON", "sog": "SOG", "cog": "COG",
             "heading": "Heading"}  # fmt: skip
_MC_STATIC = {"name": "VesselName", "ship_type": "VesselType", "length": "Length", "beam": "Width"}
_MC2024_NEEDS = {"mmsi": "mmsi", "time": "base_date_time", "lat": "latitude", "lon": "longitude", "sog": "sog",
                 "cog": "cog", "heading": "heading"}  # fmt: skip
_MC2024_STATIC = {"name": "vessel_name", "ship_type": "vessel_type", "length": "length", "beam": "width"}

# The DMA archive writes the ship type as a phrase; the AIS code each phrase stands for (first code of its range).
DMA_SHIP_TYPES: dict[str, int] = {
    "WIG": 20, "Fishing": 30, "Towing": 31, "Towing long/wide": 32, "Dredging": 33, "Diving": 34, "Military": 35,
    "Sailing": 36, "Pleasure": 37, "HSC": 40, "Pilot": 50, "SAR": 51, "Tug": 52, "Port tender": 53,
    "Anti-pollution": 54, "Law enforcement": 55, "Medical": 58, "Not party to conflict": 59, "Passenger": 60,
    "Cargo": 70, "Tanker": 80, "Other": 90,
}  # fmt: skip
_DMA_NOT_VESSEL = {"base station", "aton", "sar airborne"}

_SENTENCE = re.compile(rb"[!$][A-Z]{2}VD[MO],")
_OTHER_SENTENCE = re.compile(rb"[!$][A-Z]{5},")
_LEADING_TIME = re.compile(rb"^\s*(\d{4}-\d{2}-\d{2}[T ]\d{2}:\d{2}:\d{2}(?:\.\d+)?(?:Z|[+-]\d{2}:?\d{2})?)[\s,;|]+(?=[!$\\])")


@dataclass(frozen=True)
class VesselInfo:
    """What a recording says about one vessel besides its positions (None: never said)."""

    name: str | None = None
    length: float | None = None  # m, bow to stern
    beam: float | None = None  # m, port to starboard
    ship_type: int | None = None  # the AIS ship and cargo type code


@dataclass(frozen=True)
class Recording:
    """One file of recorded AIS traffic.

    ``reports`` holds one row per usable position report (columns :data:`REPORT_COLUMNS`: ``mmsi`` int64,
    ``time`` POSIX s, ``lat``/``lon`` deg, ``sog`` m/s, ``cog``/``heading`` rad clockwise from north,
    ``msg_type`` the AIS message type, 0 for a CSV row), sorted by ``mmsi`` then ``time``.
    ``messages`` counts what was read by message type (``"1"``, ``"5"``, ``"24"``, ...; ``"csv"`` for CSV
    rows); ``rejects`` counts what was left out, by reason (module docstring).
    """

    source: str
    layout: str
    reports: pd.DataFrame
    vessels: dict[int, VesselInfo] = field(default_factory=dict)
    messages: dict[str, int] = field(default_factory=dict)
    rejects: dict[str, int] = field(default_factory=dict)


class _Static:
    """Mutable collector of the static data of the vessels, merged message by message (later values win)."""

    def __init__(self) -> None:
        self.data: dict[int, dict[str, Any]] = {}

    def update(self, mmsi: int, **values: Any) -> None:
        entry = self.data.setdefault(mmsi, {})
        for key, val in values.items():
            if val is not None:
                entry[key] = val

    def vessels(self, mmsis: Any) -> dict[int, VesselInfo]:
        return {int(m): VesselInfo(**self.data.get(int(m), {})) for m in mmsis}


def _text(value: Any) -> str | None:
    """A name field without AIS padding; None when empty."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return None
    out = str(value).replace("@", " ").strip()
    return out or None


def _dimension(*parts: Any) -> float | None:
    """Sum of AIS dimension fields (m); None when all are zero or missing."""
    try:
        total = float(sum(int(p or 0) for p in parts))
    except (TypeError, ValueError):
        return None
    return total if total > 0 else None


def _sog(knots: float) -> float:
    return float("nan") if not math.isfinite(knots) or knots >= 102.25 or knots < 0 else knots * KNOT


def _cog(deg: float) -> float:
    return math.radians(deg) if math.isfinite(deg) and 0.0 <= deg < 360.0 else float("nan")


def _heading(deg: float) -> float:
    return math.radians(deg) if math.isfinite(deg) and 0.0 <= deg < 360.0 else float("nan")


def _valid_position(lat: float, lon: float) -> bool:
    return math.isfinite(lat) and math.isfinite(lon) and abs(lat) <= 90.0 and abs(lon) <= 180.0


def _parse_iso(text: str) -> float:
    """An ISO-8601 time (UTC unless it says otherwise) as POSIX seconds."""
    stamp = datetime.fromisoformat(text.strip().replace("Z", "+00:00"))
    if stamp.tzinfo is None:
        stamp = stamp.replace(tzinfo=UTC)
    return stamp.timestamp()


# --------------------------------------------------------------------------------------------- NMEA


def _split_time(line: bytes) -> tuple[float | None, bytes]:
    """(time or None, the sentence without any time) of one line; ValueError if its tag block is malformed."""
    when: float | None = None
    match = _LEADING_TIME.match(line)
    if match:
        when = _parse_iso(match.group(1).decode("ascii"))
        line = line[match.end() :]
    if line.startswith(b"\\"):
        end = line.find(b"\\", 1)
        if end < 0:
            raise ValueError("unterminated tag block")
        tag = TagBlock(line[1:end])
        tag.init()
        if not tag.is_valid:
            raise ValueError("tag block checksum")
        line = line[end + 1 :]
        if when is None and tag.receiver_timestamp is not None:
            stamp = float(tag.receiver_timestamp)
            when = stamp / 1000.0 if stamp >= 1e11 else stamp
    return when, line.strip()


def _read_nmea(raw: bytes) -> tuple[pd.DataFrame, _Static, Counter[str], Counter[str]]:
    rows: list[tuple[Any, ...]] = []
    static = _Static()
    messages: Counter[str] = Counter()
    rejects: Counter[str] = Counter()
    pending: dict[tuple[Any, ...], list[Any]] = {}

    for line in raw.splitlines():
        line = line.strip()
        if not line:
            continue
        try:
            when, sentence = _split_time(line)
        except (ValueError, OverflowError):
            rejects["undecodable"] += 1
            continue
        if not _SENTENCE.match(sentence):
            rejects["not_ais" if _OTHER_SENTENCE.match(sentence) else "undecodable"] += 1
            continue
        if when is None:
            rejects["no_time"] += 1
            continue
        try:
            msg = NMEAMessage(sentence)
            ok = msg.is_valid
        except Exception:  # pyais raises its own and plain Python errors on malformed input
            ok = False
        if not ok:
            rejects["undecodable"] += 1
            continue
        if msg.is_single:
            complete = msg
        else:
            slot = (msg.seq_id, msg.channel, msg.talker_id, msg.type, msg.frag_cnt)
            if msg.frag_num == 1:
                if slot in pending:  # a message whose later fragments never came
                    rejects["incomplete"] += len(pending[slot])
                pending[slot] = [msg]
                continue
            parts = pending.get(slot)
            if parts is None or len(parts) + 1 != msg.frag_num:
                rejects["incomplete"] += 1 + (len(pending.pop(slot)) if parts is not None else 0)
                continue
            parts.append(msg)
            if len(parts) < msg.frag_cnt:
                continue
            del pending[slot]
            try:
                complete = NMEAMessage.assemble_from_iterable(parts)
            except Exception:
                rejects["undecodable"] += len(parts)
                continue
        try:
            decoded = complete.decode()
        except Exception:
            rejects["undecodable"] += 1
            continue
        _take(decoded, float(when), rows, static, messages, rejects)
    for parts in pending.values():
        rejects["incomplete"] += len(parts)
    return pd.DataFrame(rows, columns=list(REPORT_COLUMNS)), static, messages, rejects


def _take(decoded: Any, when: float, rows: list[tuple[Any, ...]], static: _Static, messages: Counter[str],
          rejects: Counter[str]) -> None:  # fmt: skip
    """File one decoded message: a position report as a row, static data into ``static``."""
    kind = int(decoded.msg_type)
    mmsi = int(decoded.mmsi)
    messages[str(kind)] += 1
    if kind in POSITION_TYPES:
        lat, lon = float(decoded.lat), float(decoded.lon)
        if _valid_position(lat, lon):
            rows.append((mmsi, when, lat, lon, _sog(float(decoded.speed)), _cog(float(decoded.course)),
                         _heading(float(decoded.heading)), kind))  # fmt: skip
        else:
            rejects["no_position"] += 1
    if kind in (5, 19):
        static.update(
            mmsi,
            name=_text(decoded.shipname),
            length=_dimension(decoded.to_bow, decoded.to_stern),
            beam=_dimension(decoded.to_port, decoded.to_starboard),
            ship_type=int(decoded.ship_type) or None,
        )
    elif kind == 24:
        if int(decoded.partno) == 0:
            static.update(mmsi, name=_text(decoded.shipname))
        else:
            static.update(
                mmsi,
                ship_type=int(decoded.ship_type) or None,
                length=_dimension(getattr(decoded, "to_bow", 0), getattr(decoded, "to_stern", 0)),
                beam=_dimension(getattr(decoded, "to_port", 0), getattr(decoded, "to_starboard", 0)),
            )


# --------------------------------------------------------------------------------------------- CSV


def _layout_of(columns: list[str]) -> tuple[str, dict[str, str], dict[str, str]] | None:
    """(layout, needed columns, static columns) of a CSV header, None when it is no known layout."""
    names = {c.lstrip("#").strip() for c in columns}
    for layout, needs, extra in (
        ("dma", _DMA_NEEDS, _DMA_STATIC),
        ("marinecadastre", _MC_NEEDS, _MC_STATIC),
        ("marinecadastre", _MC2024_NEEDS, _MC2024_STATIC),
    ):
        if set(needs.values()) <= names:
            return layout, needs, extra
    return None


def _numbers(column: pd.Series) -> np.ndarray:
    return np.asarray(pd.to_numeric(column.str.strip(), errors="coerce"), dtype=float)


def _read_csv(path: Path, text: str) -> tuple[str, pd.DataFrame, _Static, Counter[str], Counter[str]]:
    """The layout, reports, static data, message counts and rejects of a CSV recording ``text`` read from ``path``."""
    # long: the layout found, every column converted and checked, the rows rejected by reason, one pass each
    header = text.splitlines()[0] if text else ""
    columns = [c.strip() for c in header.split(",")]
    found = _layout_of(columns)
    if found is None:
        seen = ", ".join(repr(c[:40]) for c in columns[:30]) + (", ..." if len(columns) > 30 else "")
        raise ConfigError(
            str(path),
            [("layout", f"not an AIS recording usvlab knows: no NMEA sentences, and the CSV header matches neither "
                        f"the Danish Maritime Authority layout (dma: {', '.join(DMA_COLUMNS[:10])}, ...) nor the "
                        f"MarineCadastre layout (marinecadastre: {', '.join(MARINECADASTRE_COLUMNS[:7])}, ...); "
                        f"columns seen: {seen}")],
        )  # fmt: skip
    layout, needs, extra = found
    try:
        wanted = set(needs.values()) | set(extra.values())
        usecols = [c for c in columns if c.lstrip("#").strip() in wanted]
        table = pd.read_csv(io.StringIO(text), dtype=str, keep_default_na=False, skipinitialspace=True, usecols=usecols)
    except (pd.errors.ParserError, ValueError) as err:
        raise ConfigError(str(path), [("layout", f"the {layout} CSV does not parse: {err}")]) from None
    table.columns = [c.lstrip("#").strip() for c in table.columns]
    messages: Counter[str] = Counter({"csv": len(table)})
    rejects: Counter[str] = Counter()
    static = _Static()
    if len(table) == 0:
        return layout, pd.DataFrame(columns=list(REPORT_COLUMNS)), static, messages, rejects

    keep = np.ones(len(table), dtype=bool)
    if "mobile" in extra and extra["mobile"] in table:
        not_vessel = table[extra["mobile"]].str.strip().str.lower().isin(_DMA_NOT_VESSEL).to_numpy()
        rejects["not_vessel"] += int(not_vessel.sum())
        keep &= ~not_vessel

    mmsi = pd.to_numeric(table[needs["mmsi"]].str.strip(), errors="coerce").to_numpy(dtype=float)
    bad_mmsi = keep & ~np.isfinite(mmsi)
    rejects["undecodable"] += int(bad_mmsi.sum())
    keep &= ~bad_mmsi

    stamps = table[needs["time"]].str.strip()
    if layout == "dma":
        parsed = pd.to_datetime(stamps, format="%d/%m/%Y %H:%M:%S", errors="coerce", utc=True)
    else:
        parsed = pd.to_datetime(stamps.str.replace("Z", "", regex=False), format="ISO8601", errors="coerce", utc=True)
    when = (parsed - pd.Timestamp("1970-01-01", tz="UTC")).dt.total_seconds().to_numpy(dtype=float)
    no_time = keep & ~np.isfinite(when)
    rejects["no_time"] += int(no_time.sum())
    keep &= ~no_time

    lat, lon = _numbers(table[needs["lat"]]), _numbers(table[needs["lon"]])
    no_pos = keep & ~(np.isfinite(lat) & np.isfinite(lon) & (np.abs(lat) <= 90.0) & (np.abs(lon) <= 180.0))
    rejects["no_position"] += int(no_pos.sum())
    keep &= ~no_pos

    sog = _numbers(table[needs["sog"]])
    sog = np.where((sog >= 0.0) & (sog < 102.25), sog * KNOT, np.nan)
    cog = _numbers(table[needs["cog"]])
    cog = np.where((cog >= 0.0) & (cog < 360.0), np.radians(cog), np.nan)
    heading = _numbers(table[needs["heading"]])
    heading = np.where((heading >= 0.0) & (heading < 360.0), np.radians(heading), np.nan)

    rows = pd.DataFrame({
        "mmsi": mmsi[keep].astype(np.int64), "time": when[keep], "lat": lat[keep], "lon": lon[keep], "sog": sog[keep],
        "cog": cog[keep], "heading": heading[keep], "msg_type": np.zeros(int(keep.sum()), dtype=np.int64),
    })  # fmt: skip

    # static data: per vessel, the last value a kept row gives
    def column(name: str) -> pd.Series:
        return table[extra[name]].str.strip() if extra[name] in table else pd.Series([""] * len(table), dtype=str)

    codes = column("ship_type")
    names = column("name").str.replace("@", " ").str.strip()
    numeric = pd.to_numeric(codes, errors="coerce")
    facts = pd.DataFrame({
        "mmsi": rows["mmsi"].to_numpy(),
        "name": names.where(names != "").to_numpy()[keep],
        "length": np.where(_numbers(column("length")) > 0, _numbers(column("length")), np.nan)[keep],
        "beam": np.where(_numbers(column("beam")) > 0, _numbers(column("beam")), np.nan)[keep],
        "ship_type": numeric.where(numeric > 0, codes.map(DMA_SHIP_TYPES)).to_numpy(dtype=float)[keep],
    })  # fmt: skip
    for name in ("name", "length", "beam", "ship_type"):
        last = facts.dropna(subset=[name]).groupby("mmsi")[name].last()
        for m, value in last.items():
            val = str(value) if name == "name" else int(value) if name == "ship_type" else float(value)
            static.update(int(m), **{name: val})  # type: ignore[call-overload]
    return layout, rows, static, messages, rejects


# --------------------------------------------------------------------------------------------- entry points


def _looks_like_nmea(raw: bytes) -> bool:
    """True when one of the first 50 non-empty lines holds an AIS sentence."""
    seen = 0
    for line in raw.splitlines():
        if not line.strip():
            continue
        if _SENTENCE.search(line):
            return True
        seen += 1
        if seen >= 50:
            break
    return False


def read_recording(path: Path | str, *, field: str = "file") -> Recording:
    """Read a recording of AIS traffic (layouts and rules: the module docstring).

    Raises :class:`ConfigError` ``(str(path), [(field, message)])`` when the file is missing or unreadable, is
    no known layout, or holds no usable position report.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise ConfigError(str(path), [(field, f"the AIS recording {str(path)!r} does not exist")]) from None
    except IsADirectoryError:
        raise ConfigError(str(path), [(field, f"the AIS recording {str(path)!r} is a directory, not a file")]) from None
    except OSError as err:
        raise ConfigError(str(path), [(field, f"the AIS recording cannot be read: {err.strerror or err}")]) from None
    if not raw.strip():
        raise ConfigError(str(path), [(field, "the AIS recording is empty")])

    if _looks_like_nmea(raw):
        layout = "nmea"
        rows, static, messages, rejects = _read_nmea(raw)
    else:
        try:
            layout, rows, static, messages, rejects = _read_csv(path, raw.decode("utf-8-sig", errors="replace"))
        except ConfigError as err:
            raise ConfigError(str(path), [(field, msg) for _, msg in err.problems]) from None

    reports = rows.astype({"mmsi": "int64", "time": "float64", "lat": "float64", "lon": "float64", "sog": "float64",
                              "cog": "float64", "heading": "float64", "msg_type": "int64"})  # fmt: skip
    duplicated = reports.duplicated(keep="first")
    if duplicated.any():
        rejects["duplicate"] += int(duplicated.sum())
        reports = reports[~duplicated]
    reports = reports.sort_values(["mmsi", "time"], kind="stable").reset_index(drop=True)
    if reports.empty:
        counted = ", ".join(f"{k}: {v}" for k, v in sorted(rejects.items())) or "nothing"
        raise ConfigError(str(path), [(field, f"no usable AIS position report in the {layout} recording (rejected: {counted})")])
    return Recording(
        source=str(path),
        layout=layout,
        reports=reports,
        vessels=static.vessels(reports["mmsi"].unique()),
        messages=dict(sorted(messages.items(), key=lambda kv: (not kv[0].isdigit(), int(kv[0]) if kv[0].isdigit() else 0))),
        rejects={k: v for k, v in sorted(rejects.items()) if v},
    )


def _iso(t: float) -> str:
    return datetime.fromtimestamp(float(t), tz=UTC).isoformat().replace("+00:00", "Z")


def summary(recording: Recording) -> dict[str, Any]:
    """A JSON-friendly account of a recording: its vessels, time span, area, message counts and rejects."""
    rep = recording.reports
    vessels = []
    for _, group in rep.groupby("mmsi", sort=True):
        mmsi = int(group["mmsi"].iloc[0])
        info = recording.vessels.get(mmsi, VesselInfo())
        vessels.append({
            "mmsi": mmsi,
            "name": info.name,
            "length": info.length,
            "reports": len(group),
            "first": _iso(group["time"].min()),
            "last": _iso(group["time"].max()),
        })  # fmt: skip
    start, end = float(rep["time"].min()), float(rep["time"].max())
    return {
        "source": recording.source,
        "layout": recording.layout,
        "reports": len(rep),
        "vessels": vessels,
        "time": {"start": _iso(start), "end": _iso(end), "seconds": end - start},
        "area": {
            "lat_min": float(rep["lat"].min()),
            "lat_max": float(rep["lat"].max()),
            "lon_min": float(rep["lon"].min()),
            "lon_max": float(rep["lon"].max()),
        },
        "messages": dict(recording.messages),
        "rejects": dict(recording.rejects),
    }
