"""A synthetic AIS recording: five simulated vessels near an origin, encoded as NMEA with pyais.

:func:`write_synthetic` simulates about 20 minutes of harbour traffic and writes what an AIS receiver
would log: one sentence per line, each behind an NMEA 4.0 tag block ``\\s:usvlab,c:<unix seconds>*hh\\``
whose checksum is the XOR of the characters between the backslash and the ``*``.  The vessels
(``VESSELS``) move on straight legs and one constant-rate turn, at 3 to 12 m/s, all within about 3 km of
the origin; their positions are exact at the (whole-second) report times.

Reporting follows the nominal intervals of ITU-R M.1371 (Annex 2, the Class A and Class B tables):

==================================================  ==========
Class A, at anchor or moored, not faster than 3 kn   3 min
Class A, 0-14 kn                                     10 s
Class A, 0-14 kn and changing course                 3 1/3 s
Class A, 14-23 kn                                    6 s
Class A, 14-23 kn and changing course                2 s
Class A, faster than 23 kn                           2 s
Class B "CS", faster than 2 kn                       30 s
Class B "CS", not faster than 2 kn                   3 min
static and voyage data (type 5; types 24 A and B)    6 min
==================================================  ==========

Class A vessels send type 1 on a steady course and type 3 while turning (the extra reports of a rate
change); the class B vessel sends type 18, and type 24 part B 30 s after each part A.  Report times
are rounded to whole seconds (the tag block's ``c:`` resolution), each vessel with its own phase.

Faults are injected on purpose, for the readers' tests: one impossible jump of the ferry (2 km sideways
in one report), a 3-minute silence of the cargo vessel, and two corrupted lines (a payload character
changed, so the checksum fails; a sentence cut short).  :func:`write_csv` writes the same position
reports (all that the NMEA file delivers, the jump included) in the DMA or MarineCadastre CSV layout.

``python -m usvlab_ais.synthetic OUT [--seed N]`` regenerates a recording; the same seed gives the same
bytes.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
from pyais import encode_dict

from usvlab.contract.geo import from_ned

from .recording import DMA_COLUMNS, DMA_SHIP_TYPES, KNOT, MARINECADASTRE_COLUMNS

__all__ = ["VESSELS", "Report", "SyntheticVessel", "main", "simulate", "write_csv", "write_synthetic"]

Fields = dict[str, str | int | float | bytes | bool]
"""The fields of one message, as pyais's ``encode_dict`` takes them."""

ORIGIN = (63.44, 10.38)
START = "2026-06-01T12:00:00Z"


@dataclass(frozen=True)
class SyntheticVessel:
    """One simulated vessel: identity, dimensions (m), and its motion as legs ``(duration s, speed m/s, turn deg/s)``."""

    mmsi: int
    name: str
    cls: str  # "A" or "B"
    ship_type: int
    bow: int
    stern: int
    port: int
    starboard: int
    begin: float  # s after the start
    position: tuple[float, float]  # NED (m) at ``begin``
    course: float  # deg at ``begin``
    legs: tuple[tuple[float, float, float], ...]

    @property
    def end(self) -> float:
        return self.begin + sum(leg[0] for leg in self.legs)

    def state(self, t: float) -> tuple[float, float, float, float, bool]:
        """(north, east, speed, course deg, turning) at ``t`` s after the start (begin <= t <= end)."""
        north, east = self.position
        course = self.course
        elapsed = max(0.0, t - self.begin)
        speed, turn = self.legs[0][1], self.legs[0][2]
        for duration, speed, turn in self.legs:
            dt = min(duration, elapsed)
            h0 = math.radians(course)
            if turn == 0.0:
                north += speed * dt * math.cos(h0)
                east += speed * dt * math.sin(h0)
            else:
                omega = math.radians(turn)
                h1 = h0 + omega * dt
                north += speed / omega * (math.sin(h1) - math.sin(h0))
                east -= speed / omega * (math.cos(h1) - math.cos(h0))
            course = (course + turn * dt) % 360.0
            elapsed -= dt
            if elapsed <= 0.0:
                break
        return north, east, speed, course, turn != 0.0


VESSELS: tuple[SyntheticVessel, ...] = (
    SyntheticVessel(257100010, "USVLAB FERRY", "A", 60, 50, 30, 7, 7, 30.0, (-2000.0, -2000.0), 45.0,
                    ((540.0, 10.0, 0.0),)),
    SyntheticVessel(257200020, "USVLAB TRADER", "A", 70, 90, 30, 10, 10, 0.0, (2700.0, 400.0), 180.0,
                    ((1200.0, 4.5, 0.0),)),
    SyntheticVessel(257300030, "USVLAB TUG", "A", 52, 15, 10, 4, 5, 0.0, (-600.0, 1500.0), 0.0,
                    ((300.0, 4.0, 0.0), (300.0, 4.0, 0.6), (500.0, 4.0, 0.0))),
    SyntheticVessel(257400040, "USVLAB SAILOR", "B", 36, 8, 4, 2, 2, 15.0, (-1500.0, -2200.0), 90.0,
                    ((1170.0, 3.0, 0.0),)),
    SyntheticVessel(257500050, "USVLAB EXPRESS", "A", 40, 28, 12, 5, 5, 420.0, (-1900.0, 1900.0), 315.0,
                    ((400.0, 12.0, 0.0),)),
)  # fmt: skip
"""The simulated vessels: a ferry (19 kn, 6 s), a cargo vessel (8.7 kn, 10 s; the 3-minute gap), a tug that
turns 180 deg (7.8 kn; 10 s, 3 1/3 s in the turn), a class B sailing yacht (5.8 kn, 30 s) and a fast craft
(23.3 kn, 2 s)."""

OUTLIER = (257100010, 300.0, (0.0, 2000.0))  # vessel, about when, NED offset (m) of the one wild report
GAP = (257200020, 600.0, 780.0)  # vessel, last report before, first report after (s)
CORRUPT = ((257200020, 300.0, "payload"), (257500050, 600.0, "truncate"))  # vessel, about when, how


@dataclass(frozen=True)
class Report:
    """One delivered position report: time (POSIX s, whole), position (deg), SOG (kn, tenths), COG (deg, tenths), heading."""

    vessel: SyntheticVessel
    time: int
    msg_type: int
    lat: float
    lon: float
    sog_kn: float
    cog_deg: float
    heading: int  # deg, 511 when not available


def _interval(vessel: SyntheticVessel, speed: float, turning: bool) -> float:
    """The nominal reporting interval (s) of ITU-R M.1371 for the vessel's class, speed (m/s) and turning."""
    knots = speed / KNOT
    if vessel.cls == "B":
        return 30.0 if knots > 2.0 else 180.0
    if knots <= 3.0:
        return 180.0
    if knots <= 14.0:
        return 10.0 / 3.0 if turning else 10.0
    if knots <= 23.0:
        return 2.0 if turning else 6.0
    return 2.0


def _start_epoch(start: str) -> int:
    stamp = datetime.fromisoformat(start.replace("Z", "+00:00"))
    if stamp.tzinfo is None:
        stamp = stamp.replace(tzinfo=UTC)
    return int(round(stamp.timestamp()))


def _tenths(value: float) -> float:
    return round(value * 10.0) / 10.0


def simulate(
    origin: tuple[float, float] = ORIGIN, start: str = START, seed: int = 0
) -> tuple[list[Report], list[tuple[int, Fields]]]:
    """The position reports (sorted by time) and the static messages ``(time, pyais dict)`` of the recording.

    The reports include the injected jump and leave out the gap; the corrupted lines are applied later.
    """
    rng = np.random.default_rng(seed)
    t0 = _start_epoch(start)
    reports: list[Report] = []
    statics: list[tuple[int, Fields]] = []
    for vessel in VESSELS:
        phase = float(rng.integers(0, 5))
        times: list[int] = []
        t = vessel.begin + phase
        while t <= vessel.end:
            whole = int(round(t))
            if not times or whole > times[-1]:
                times.append(whole)
            _, _, speed, _, turning = vessel.state(float(whole))
            t += _interval(vessel, speed, turning)
        if vessel.mmsi == GAP[0]:
            times = [s for s in times if not GAP[1] < s < GAP[2]]
            times = sorted(set(times) | {int(GAP[1]), int(GAP[2])})
        jump_at = min(times, key=lambda s: abs(s - OUTLIER[1])) if vessel.mmsi == OUTLIER[0] else None
        ned, rows = [], []
        for s in times:
            north, east, speed, course, turning = vessel.state(float(s))
            if s == jump_at:
                north, east = north + OUTLIER[2][0], east + OUTLIER[2][1]
            ned.append((north, east))
            sog = _tenths(speed / KNOT)
            cog = _tenths(course) % 360.0
            heading = 511 if vessel.cls == "B" else int(round(course + rng.normal(0.0, 1.5))) % 360
            kind = 18 if vessel.cls == "B" else (3 if turning else 1)
            rows.append((s, kind, sog, cog, heading))
        lon, lat = from_ned(origin, np.asarray(ned, dtype=float))
        for (s, kind, sog, cog, heading), la, lo in zip(rows, lat, lon):
            reports.append(Report(vessel, t0 + s, kind, float(la), float(lo), sog, cog, heading))

        static_every = 360.0
        first = times[0] + 3
        k = 0
        while first + k * static_every <= times[-1]:
            at = int(first + k * static_every)
            k += 1
            if vessel.mmsi == GAP[0] and GAP[1] < at < GAP[2]:
                continue
            common: Fields = {"mmsi": vessel.mmsi, "shipname": vessel.name}
            dims = {"to_bow": vessel.bow, "to_stern": vessel.stern, "to_port": vessel.port,
                    "to_starboard": vessel.starboard}  # fmt: skip
            if vessel.cls == "A":
                callsign = f"LU{vessel.mmsi % 10000:04d}"
                statics.append((t0 + at, {"type": 5, **common, **dims, "ship_type": vessel.ship_type,
                                          "callsign": callsign, "destination": "TRONDHEIM", "draught": 3.5}))  # fmt: skip
            else:
                statics.append((t0 + at, {"type": 24, "partno": 0, **common}))
                statics.append((t0 + at + 30, {"type": 24, "partno": 1, "mmsi": vessel.mmsi, "ship_type": vessel.ship_type,
                                               "callsign": "LU4040", **dims}))  # fmt: skip
    reports.sort(key=lambda r: (r.time, r.vessel.mmsi))
    statics.sort(key=lambda s: (s[0], int(s[1]["mmsi"])))
    return reports, statics


def tag_block(source: str, unix: int) -> str:
    """An NMEA 4.0 tag block ``\\s:<source>,c:<unix>*hh\\`` with its checksum (XOR of the characters inside)."""
    body = f"s:{source},c:{unix}"
    check = 0
    for char in body.encode("ascii"):
        check ^= char
    return f"\\{body}*{check:02X}\\"


def _position_dict(report: Report) -> Fields:
    # pyais truncates tenths (int(value * 10)); a quarter tenth above the value keeps the intended digit
    return {
        "type": report.msg_type,
        "msg_type": report.msg_type,  # pyais's type 3 would otherwise keep type 1's default
        "mmsi": report.vessel.mmsi,
        "lat": report.lat,
        "lon": report.lon,
        "speed": report.sog_kn + 0.025,
        "course": report.cog_deg + 0.025,
        "heading": report.heading,
        "second": report.time % 60,
        "status": 0,
        "turn": 36.0 if report.msg_type == 3 else 0.0,
        "cs": report.msg_type == 18,
    }


def _corrupt(line: str, how: str) -> str:
    """A damaged copy of one sentence line: its payload with one character changed, or cut short."""
    if how == "truncate":
        return line[: line.index("!") + 24]
    cut = line.rindex("\\") + 1
    fields = line[cut:].split(",")
    payload = fields[5]
    fields[5] = payload[:7] + ("0" if payload[7] != "0" else "1") + payload[8:]
    return line[:cut] + ",".join(fields)


def nmea_lines(origin: tuple[float, float] = ORIGIN, start: str = START, seed: int = 0) -> tuple[list[str], list[Report]]:
    """The lines of the synthetic recording, and the position reports they deliver (the corrupted ones left out)."""
    reports, statics = simulate(origin, start, seed)
    t0 = _start_epoch(start)
    corrupt_at: dict[int, str] = {}
    for mmsi, about, how in CORRUPT:
        mine = [i for i, r in enumerate(reports) if r.vessel.mmsi == mmsi]
        corrupt_at[min(mine, key=lambda i: abs(reports[i].time - t0 - about))] = how
    events: list[tuple[int, int, list[str]]] = []
    delivered: list[Report] = []
    seq = 0
    for i, report in enumerate(reports):
        channel = "A" if i % 2 == 0 else "B"
        sentences = encode_dict(_position_dict(report), talker_id="AI", sentence_type="VDM", radio_channel=channel)
        lines = [tag_block("usvlab", report.time) + s for s in sentences]
        if i in corrupt_at:
            lines = [_corrupt(lines[0], corrupt_at[i])]
        else:
            delivered.append(report)
        events.append((report.time, report.vessel.mmsi, lines))
    for j, (when, data) in enumerate(statics):
        channel = "B" if j % 2 == 0 else "A"
        sentences = encode_dict(data, talker_id="AI", sentence_type="VDM", radio_channel=channel, seq_id=seq % 10)
        if len(sentences) > 1:
            seq += 1
        events.append((when, int(data["mmsi"]), [tag_block("usvlab", when) + s for s in sentences]))
    events.sort(key=lambda e: (e[0], e[1]))
    return [line for _, _, lines in events for line in lines], delivered


def write_synthetic(path: Path | str, origin: tuple[float, float] = ORIGIN, start: str = START, seed: int = 0) -> Path:
    """Write the synthetic NMEA recording to ``path`` (module docstring); the same arguments give the same bytes."""
    path = Path(path)
    lines, _ = nmea_lines(origin, start, seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_bytes(("\n".join(lines) + "\n").encode("ascii"))
    return path


_DMA_PHRASE = {code: phrase for phrase, code in DMA_SHIP_TYPES.items()}


def _dma_row(r: Report) -> str:
    v = r.vessel
    stamp = datetime.fromtimestamp(r.time, tz=UTC).strftime("%d/%m/%Y %H:%M:%S")
    mobile = "Class A" if v.cls == "A" else "Class B"
    status = "Under way using engine" if v.cls == "A" else "Unknown value"
    heading = "" if r.heading == 511 else str(r.heading)
    fields = [stamp, mobile, str(v.mmsi), f"{r.lat:.6f}", f"{r.lon:.6f}", status, "", f"{r.sog_kn:.1f}", f"{r.cog_deg:.1f}",
              heading, "Unknown", "Unknown", v.name, _DMA_PHRASE.get(v.ship_type, "Undefined"), "",
              str(v.port + v.starboard), str(v.bow + v.stern), "GPS", "", "Unknown", "", "AIS", "", "", "", ""]  # fmt: skip
    return ",".join(fields)


def _mc_row(r: Report) -> str:
    v = r.vessel
    stamp = datetime.fromtimestamp(r.time, tz=UTC).strftime("%Y-%m-%dT%H:%M:%S")
    status = "0" if v.cls == "A" else ""
    fields = [str(v.mmsi), stamp, f"{r.lat:.6f}", f"{r.lon:.6f}", f"{r.sog_kn:.1f}", f"{r.cog_deg:.1f}",
              f"{float(r.heading):.1f}", v.name, "", f"LU{v.mmsi % 10000:04d}", str(v.ship_type), status,
              str(v.bow + v.stern), str(v.port + v.starboard), "", "", v.cls]  # fmt: skip
    return ",".join(fields)


def write_csv(path: Path | str, layout: str, origin: tuple[float, float] = ORIGIN, start: str = START, seed: int = 0) -> Path:
    """Write the position reports the synthetic NMEA recording delivers as a ``"dma"`` or ``"marinecadastre"`` CSV."""
    if layout not in ("dma", "marinecadastre"):
        raise ValueError(f"layout must be 'dma' or 'marinecadastre', not {layout!r}")
    _, delivered = nmea_lines(origin, start, seed)
    if layout == "dma":
        header, rows = ",".join(DMA_COLUMNS), [_dma_row(r) for r in delivered]
    else:
        header, rows = ",".join(MARINECADASTRE_COLUMNS), [_mc_row(r) for r in delivered]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(header + "\n" + "\n".join(rows) + "\n", encoding="utf-8", newline="\n")
    return path


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m usvlab_ais.synthetic OUT [--seed N] [--csv DIR]``: write the synthetic recording (and its CSVs)."""
    parser = argparse.ArgumentParser(prog="python -m usvlab_ais.synthetic", description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="the NMEA file to write")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--csv", type=Path, default=None, help="also write synthetic_dma.csv and synthetic_marinecadastre.csv here"
    )
    args = parser.parse_args(argv)
    write_synthetic(args.out, seed=args.seed)
    if args.csv is not None:
        write_csv(args.csv / "synthetic_dma.csv", "dma", seed=args.seed)
        write_csv(args.csv / "synthetic_marinecadastre.csv", "marinecadastre", seed=args.seed)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
