"""Recorded AIS position reports as continuous vessel tracks in a scenario's local NED frame.

Cleaning (:func:`clean`)
    Each vessel's reports are taken in time order.  The first is kept; every later report is compared
    with the last report *kept*: if reaching it needs a speed above ``max_speed`` (great-circle
    distance on a sphere of the Earth's mean radius, over the time between them), it is an outlier,
    dropped and counted.  Because the comparison is with the last kept report and not the previous
    one, a single wild jump drops only that report; the reports after it are judged against the good
    position before it and kept.  One exception guards the start of a track: when the first report
    is out of reach of the second but the second and the third agree, the first is the outlier.
    Two reports of one vessel at the same time and different positions count as infinitely fast.

Tracks (:class:`TrackSet`)
    Positions are projected with :func:`usvlab.contract.geo.to_ned` about the scenario origin, times
    are seconds after ``start``.  The velocity of a report is its SOG along its COG (north, east); a
    report with SOG 0 stands still; a report without SOG or COG takes the velocity of the chord to
    its next report (to its previous one when it is the last, or the next is beyond ``max_gap``; zero
    when it has no neighbour within ``max_gap``).  Of reports of one vessel at the same time, the
    first is kept.

    Between two consecutive reports ``i`` and ``i+1`` no more than ``max_gap`` apart the position
    blends two dead reckonings, forward from report ``i`` and backward from report ``i+1``, with the
    smoothstep weight ``w = 3 s^2 - 2 s^3`` of ``s = (t - t_i) / (t_{i+1} - t_i)``::

        p(t) = (1 - w) (p_i + v_i (t - t_i)) + w (p_{i+1} - v_{i+1} (t_{i+1} - t))

    and the velocity is its exact time derivative (``w' = 6 s (1 - s) / (t_{i+1} - t_i)``), so the
    position passes through every report with the reported velocity there and is continuously
    differentiable.  A vessel is present from its first report to its last; inside a gap longer than
    ``max_gap`` it is absent (it is present at the report before the gap, and again from the report
    after it).  Absent vessels have NaN position and velocity.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from usvlab.contract.geo import to_ned

__all__ = ["EARTH_RADIUS", "TrackSet", "clean"]

EARTH_RADIUS = 6_371_008.8
GAP_TOLERANCE = 1e-6
"""Slack (s) on ``max_gap``: a gap of exactly ``max_gap`` keeps the vessel present, whatever the rounding of stored times."""
"""The Earth's mean radius (m), for the distances of :func:`clean`."""


def _distance(lat1: float, lon1: float, lat2: float, lon2: float) -> float:
    """Great-circle distance (m) between two points (deg) on the mean-radius sphere."""
    p1, p2 = math.radians(lat1), math.radians(lat2)
    dp, dl = p2 - p1, math.radians(lon2 - lon1)
    h = math.sin(dp / 2.0) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(dl / 2.0) ** 2
    return 2.0 * EARTH_RADIUS * math.asin(min(1.0, math.sqrt(h)))


def _too_fast(t1: float, lat1: float, lon1: float, t2: float, lat2: float, lon2: float, max_speed: float) -> bool:
    d = _distance(lat1, lon1, lat2, lon2)
    dt = abs(t2 - t1)
    return d > max_speed * dt if dt > 0 else d > 0.0


def clean(reports: pd.DataFrame, max_speed: float = 25.7) -> tuple[pd.DataFrame, int]:
    """The reports without their position outliers (rule: module docstring), and how many were dropped.

    ``max_speed`` (m/s; 25.7 is 50 kn) is the fastest a vessel is believed to move.  The result keeps the
    input's columns and is sorted by ``mmsi`` and ``time``.
    """
    ordered = reports.sort_values(["mmsi", "time"], kind="stable").reset_index(drop=True)
    keep = np.ones(len(ordered), dtype=bool)
    mmsi = ordered["mmsi"].to_numpy()
    t = ordered["time"].to_numpy(dtype=float)
    lat = ordered["lat"].to_numpy(dtype=float)
    lon = ordered["lon"].to_numpy(dtype=float)
    bounds = np.flatnonzero(np.r_[True, mmsi[1:] != mmsi[:-1], True])
    for a, b in itertools.pairwise(bounds):
        first = int(a)
        if (
            b - a >= 3
            and _too_fast(t[a], lat[a], lon[a], t[a + 1], lat[a + 1], lon[a + 1], max_speed)
            and not _too_fast(t[a + 1], lat[a + 1], lon[a + 1], t[a + 2], lat[a + 2], lon[a + 2], max_speed)
        ):
            keep[a] = False
            first = int(a) + 1
        last = first
        for j in range(first + 1, b):
            if _too_fast(t[last], lat[last], lon[last], t[j], lat[j], lon[j], max_speed):
                keep[j] = False
            else:
                last = j
    dropped = int((~keep).sum())
    return ordered[keep].reset_index(drop=True), dropped


class TrackSet:
    """The tracks of ``m`` vessels, evaluated at any time by :meth:`at` (rules: module docstring).

    Build one with :meth:`from_reports` (or :meth:`from_recording`).  Vessel ``i`` is ``mmsi[i]``
    (ascending), named ``names[i]``, ``lengths[i]`` m long (NaN when unknown).  Times are seconds after
    ``start`` (POSIX s); positions NED ``[north, east]`` (m) about ``origin`` ``(lat, lon)``.
    """

    def __init__(
        self,
        *,
        origin: tuple[float, float],
        start: float,
        max_gap: float,
        mmsi: np.ndarray,
        names: list[str],
        lengths: np.ndarray,
        offsets: np.ndarray,
        times: np.ndarray,
        positions: np.ndarray,
        velocities: np.ndarray,
    ) -> None:
        self.origin = (float(origin[0]), float(origin[1]))
        self.start = float(start)
        self.max_gap = float(max_gap)
        self.mmsi = np.asarray(mmsi, dtype=np.int64)
        self.names = list(names)
        self.lengths = np.asarray(lengths, dtype=float)
        self._off = np.asarray(offsets, dtype=np.int64)  # reports of vessel i: [off[i], off[i+1])
        self.times = np.asarray(times, dtype=float)  # (N,) s after start, ascending per vessel
        self.positions = np.asarray(positions, dtype=float)  # (N, 2) NED m
        self.velocities = np.asarray(velocities, dtype=float)  # (N, 2) NED m/s
        self._vessel = np.repeat(np.arange(len(self.mmsi)), np.diff(self._off))
        if len(self.times):
            self._t0 = float(self.times.min())
            self._width = float(self.times.max() - self._t0) + 2.0
        else:
            self._t0, self._width = 0.0, 2.0
        # one ascending key over all reports: the vessels' times side by side, vessel i shifted by i * width
        self._key = (self.times - self._t0) + self._vessel * self._width

    def __len__(self) -> int:
        return len(self.mmsi)

    @classmethod
    def from_reports(
        cls,
        reports: pd.DataFrame,
        origin: tuple[float, float],
        max_gap: float = 60.0,
        start: float | None = None,
        names: Mapping[int, str | None] | None = None,
        lengths: Mapping[int, float | None] | None = None,
    ) -> TrackSet:
        """Tracks from position reports (the columns of :data:`usvlab_ais.recording.REPORT_COLUMNS`).

        ``start`` (POSIX s) defaults to the first report's time; ``names`` and ``lengths`` by MMSI default to
        the MMSI as text and NaN.  Clean the reports first (:func:`clean`) when they may hold outliers.
        """
        if max_gap <= 0:
            raise ValueError(f"max_gap must be positive, not {max_gap}")
        rep = reports.sort_values(["mmsi", "time"], kind="stable")
        rep = rep[~rep.duplicated(["mmsi", "time"], keep="first")].reset_index(drop=True)
        t0 = float(rep["time"].min()) if start is None and len(rep) else float(start or 0.0)
        mmsi_col = rep["mmsi"].to_numpy(dtype=np.int64)
        ids, first_idx = np.unique(mmsi_col, return_index=True)
        offsets = np.r_[first_idx, len(rep)].astype(np.int64)
        times = rep["time"].to_numpy(dtype=float) - t0
        if len(rep):
            positions = to_ned(origin, rep["lon"].to_numpy(dtype=float), rep["lat"].to_numpy(dtype=float))
        else:
            positions = np.zeros((0, 2))
        sog = rep["sog"].to_numpy(dtype=float)
        cog = rep["cog"].to_numpy(dtype=float)
        velocities = np.column_stack([sog * np.cos(cog), sog * np.sin(cog)])
        velocities[sog == 0.0] = 0.0
        velocities = _fill_chords(velocities, times, positions, offsets, max_gap)
        name_of = dict(names or {})
        length_of = dict(lengths or {})
        return cls(
            origin=origin,
            start=t0,
            max_gap=max_gap,
            mmsi=ids,
            names=[name_of.get(int(m)) or str(int(m)) for m in ids],
            lengths=np.array([_or_nan(length_of.get(int(m))) for m in ids], dtype=float),
            offsets=offsets,
            times=times,
            positions=positions,
            velocities=velocities,
        )

    @classmethod
    def from_recording(
        cls,
        recording: Any,
        origin: tuple[float, float],
        max_gap: float = 60.0,
        start: float | None = None,
        max_speed: float | None = 25.7,
    ) -> TrackSet:
        """Tracks of a :class:`usvlab_ais.recording.Recording`, cleaned with ``max_speed`` (None: not cleaned)."""
        reports = recording.reports
        if max_speed is not None:
            reports, _ = clean(reports, max_speed)
        vessels = recording.vessels
        return cls.from_reports(
            reports,
            origin,
            max_gap=max_gap,
            start=start,
            names={m: v.name for m, v in vessels.items()},
            lengths={m: v.length for m, v in vessels.items()},
        )

    def span(self, i: int) -> tuple[float, float]:
        """The first and last report times (s after start) of vessel ``i``."""
        a, b = int(self._off[i]), int(self._off[i + 1])
        return float(self.times[a]), float(self.times[b - 1])

    def _locate(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per vessel: the index of its last report at or before ``t`` (-1: none), its first and last index."""
        m = len(self.mmsi)
        first, last = self._off[:-1], self._off[1:] - 1
        local = min(max(float(t) - self._t0, -0.5), self._width - 1.0)
        query = local + np.arange(m) * self._width
        k = np.searchsorted(self._key, query, side="right") - 1
        k = np.where(k >= first, k, -1)
        return k, first, last

    def at(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(present (m,) bool, position (m, 2) m, velocity (m, 2) m/s)`` of every vessel at ``t`` s after start."""
        m = len(self.mmsi)
        present = np.zeros(m, dtype=bool)
        pos = np.full((m, 2), np.nan)
        vel = np.full((m, 2), np.nan)
        if m == 0:
            return present, pos, vel
        k, _first, last = self._locate(t)
        found = k >= 0
        kk = np.where(found, k, 0)
        nxt = np.minimum(kk + 1, np.maximum(last, 0))
        t_i = self.times[kk]
        at_report = found & (t_i == t)
        h = self.times[nxt] - t_i
        between = found & (kk < last) & (h <= self.max_gap + GAP_TOLERANCE) & ~at_report
        present = at_report | between

        pos[at_report] = self.positions[kk[at_report]]
        vel[at_report] = self.velocities[kk[at_report]]

        i, j = kk[between], nxt[between]
        if len(i):
            hb = h[between]
            before = t - self.times[i]
            after = self.times[j] - t
            s = before / hb
            w = (3.0 - 2.0 * s) * s * s
            dw = 6.0 * s * (1.0 - s) / hb
            vi, vj = self.velocities[i], self.velocities[j]
            fwd = self.positions[i] + vi * before[:, None]
            bwd = self.positions[j] - vj * after[:, None]
            pos[between] = (1.0 - w)[:, None] * fwd + w[:, None] * bwd
            vel[between] = (1.0 - w)[:, None] * vi + w[:, None] * vj + dw[:, None] * (bwd - fwd)
        return present, pos, vel

    def first_present(self, after: float) -> np.ndarray:
        """Per vessel, the first time at or after ``after`` (s after start) at which it is present; NaN: never."""
        m = len(self.mmsi)
        out = np.full(m, np.nan)
        if m == 0:
            return out
        present, _, _ = self.at(after)
        k, first, last = self._locate(after)
        # not present now: it appears at its next report (its first one, or the one after a gap), if any
        nxt = np.where(k < 0, first, k + 1)
        has_next = nxt <= last
        out[has_next] = self.times[np.minimum(nxt, len(self.times) - 1)[has_next]]
        out[present] = float(after)
        return out


def _or_nan(value: float | None) -> float:
    return float("nan") if value is None else float(value)


def _fill_chords(velocities: np.ndarray, times: np.ndarray, positions: np.ndarray, offsets: np.ndarray,
                 max_gap: float) -> np.ndarray:  # fmt: skip
    """Reports without a velocity take the chord to their next report (else the previous; else zero), within max_gap."""
    out = velocities.copy()
    missing = ~np.isfinite(out).all(axis=1)
    if not missing.any():
        return out
    n = len(times)
    vessel_end = np.repeat(offsets[1:], np.diff(offsets))
    vessel_start = np.repeat(offsets[:-1], np.diff(offsets))
    idx = np.arange(n)
    nxt = np.minimum(idx + 1, n - 1)
    prv = np.maximum(idx - 1, 0)
    ok_next = (idx + 1 < vessel_end) & (times[nxt] - times <= max_gap)
    ok_prev = (idx - 1 >= vessel_start) & (times - times[prv] <= max_gap)
    with np.errstate(divide="ignore", invalid="ignore"):
        chord_next = (positions[nxt] - positions) / (times[nxt] - times)[:, None]
        chord_prev = (positions - positions[prv]) / (times - times[prv])[:, None]
    chord = np.where(ok_next[:, None], chord_next, np.where(ok_prev[:, None], chord_prev, 0.0))
    out[missing] = chord[missing]
    return out
