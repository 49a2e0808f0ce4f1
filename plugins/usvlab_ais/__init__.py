"""Recorded AIS traffic replayed: the traffic kind ``ais_replay`` and the tools of ``usvlab ais``.

* :mod:`usvlab_ais.recording` reads a recording (NMEA sentences decoded with pyais, or the CSV
  layouts of the Danish Maritime Authority's and the US MarineCadastre's archives).
* :mod:`usvlab_ais.tracks` drops impossible jumps and turns the reports into continuous tracks in
  the scenario's NED frame (dead reckoning blended between reports; absent in long gaps).
* :class:`AISReplay` is the traffic model.  At load time (:meth:`AISReplay.prepare_scenario`) it
  reads ``file`` beside the scenario, projects the reports about the scenario's ``origin``, keeps
  the vessels reported within the run (``start`` to ``start + duration``, the ``mmsi`` filter), and
  writes them into the scenario: one obstacle per vessel (at its first reported state in the run)
  and the reports themselves into ``tracks``.  The scenario is then self-contained: its stored
  config replays the same traffic without the file, and its hash covers the reports.  A vessel is
  observed only while present (:attr:`usvlab.TrafficModel.may_be_absent`).
* :mod:`usvlab_ais.synthetic` wrote the bundled recording ``scenarios/ais/synthetic_harbour.nmea``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
from pydantic import Field, field_validator

import usvlab
from usvlab import ComponentParams, ConfigError, Obstacles, TrafficModel, VesselState
from usvlab.contract.geo import to_ned

__all__ = ["AISReplay"]

FIELD = "components.traffic.params"
_NOT_NAME = re.compile(r"[^A-Za-z0-9_\-]+")


def _posix(text: str, field: str, source: str) -> float:
    """An ISO-8601 time (UTC unless it says otherwise) as POSIX seconds."""
    try:
        when = datetime.fromisoformat(text.replace("Z", "+00:00"))
    except ValueError:
        raise ConfigError(source, [(field, f"{text!r} is not an ISO-8601 time such as 2026-06-01T12:00:00Z")]) from None
    if when.tzinfo is None:
        when = when.replace(tzinfo=UTC)
    return when.timestamp()


def _number(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _window(params: Any, origin: tuple[float, float], duration: float | None) -> dict[str, Any]:
    """What a cut of the recording depends on: a scenario whose ``tracks`` were cut for another window is cut again."""
    return {
        "file": params.file,
        "start": params.start,
        "duration": None if duration is None else float(duration),
        "origin": [float(origin[0]), float(origin[1])],
        "mmsi": params.mmsi,
        "max_gap": params.max_gap,
        "max_speed": params.max_speed,
        "default_length": params.default_length,
    }


def _iso(t: float) -> str:
    return datetime.fromtimestamp(float(t), tz=UTC).isoformat().replace("+00:00", "Z")


def _names(mmsi: Sequence[int], names: Sequence[str]) -> list[str]:
    """Obstacle names: the vessel's name made safe (letters, digits, ``_``, ``-``, starting with a letter), else
    ``mmsi_<MMSI>``; unique."""
    out: list[str] = []
    for m, name in zip(mmsi, names):
        label = _NOT_NAME.sub("_", (name or "").strip()).strip("_")[:60]
        if not label or not label[0].isalpha() or label == str(m):
            label = f"mmsi_{m}"
        base, k = label, 2
        while label in out:
            label, k = f"{base}_{k}", k + 1
        out.append(label)
    return out


class AISReplay(TrafficModel):
    """Vessels replayed from an AIS recording (see the module docstring)."""

    kind: ClassVar[str] = "ais_replay"
    may_be_absent: ClassVar[bool] = True

    class Params(ComponentParams):
        """Where the recording is and what of it is replayed."""

        file: str = Field(
            description="the recording, relative to the scenario's folder: NMEA sentences (each with a time: an NMEA "
            "4.0 tag block c: or a leading ISO time) or a CSV of the Danish Maritime Authority's or MarineCadastre's layout"
        )
        mmsi: list[int] | None = Field(None, description="replay only these vessels (MMSI); None: every vessel")
        start: str | None = Field(
            None, description="the recording's time at t = 0, ISO 8601 (UTC unless it says otherwise); None: its first report"
        )
        max_gap: float = Field(60.0, gt=0, description="a vessel is absent within a gap between reports longer than this, s")
        max_speed: float = Field(
            25.7, gt=0, description="a report needing a speed above this from the last kept one is an outlier, dropped, m/s"
        )
        default_length: float = Field(20.0, gt=0, description="hull length of a vessel without static data, m")
        tracks: dict[str, Any] | None = Field(
            None,
            description="filled at load from file (leave it out): per vessel its MMSI, name, length and reports "
            "[t s, north m, east m, v_north m/s, v_east m/s] in the run's time and frame, and the counts of outliers and "
            "rejects",
        )

        @field_validator("start", mode="before")
        @classmethod
        def _start(cls, v: Any) -> Any:
            if isinstance(v, datetime):  # YAML reads an unquoted time as one; naive means UTC
                return _iso((v if v.tzinfo is not None else v.replace(tzinfo=UTC)).timestamp())
            return v

        @field_validator("mmsi")
        @classmethod
        def _mmsi(cls, v: list[int] | None) -> list[int] | None:
            if v is not None and (not v or any(not 0 < m < 1_000_000_000 for m in v)):
                raise ValueError("MMSI are 9-digit numbers; give at least one or leave mmsi out")
            return v

    params: Params

    # -- load time --------------------------------------------------------------------------
    @classmethod
    def prepare_scenario(cls, data: dict[str, Any], base_dir: Path, source: str) -> dict[str, Any]:
        """Read ``file`` and write its vessels into the scenario (the module docstring); a scenario whose ``tracks``
        are filled already (a stored run's config) is returned unchanged."""
        # long: read, window, select and write back, each problem named by its field
        from .recording import read_recording
        from .tracks import TrackSet, clean

        spec = data["components"]["traffic"]
        if not isinstance(spec.get("params") or {}, dict):
            return data  # the schema reports it
        raw = dict(spec.get("params") or {})
        try:
            params = cls.Params.model_validate(raw)
        except Exception:
            return data  # the schema reports what is wrong with the parameters
        origin, duration, dt = data.get("origin"), data.get("duration"), data.get("dt", 0.1)
        if not isinstance(origin, dict) or not {"lat", "lon"} <= set(origin):
            raise ConfigError(source, [("origin", "replayed AIS positions are projected about the origin: {lat: ..., lon: ...}")])
        if not all(_number(v) for v in (origin["lat"], origin["lon"], dt)) or not (
            -90.0 <= origin["lat"] <= 90.0 and -180.0 <= origin["lon"] <= 180.0 and dt > 0.0
        ):
            return data  # the schema reports the origin or dt
        if duration is not None and not (_number(duration) and duration > 0.0):
            return data  # the schema reports the duration
        where = (float(origin["lat"]), float(origin["lon"]))
        filled = params.tracks
        if filled is not None:
            window = _window(params, where, duration)
            if filled.get("window") == window:
                return data  # cut for this very window: a stored config, or a scenario loaded again
            # changed since it was cut (another duration, start, vessels): cut again from the recording it came from
            path = Path(str(filled.get("path", base_dir / params.file)))
            if not path.is_file():
                raise ConfigError(
                    source,
                    [
                        (
                            f"{FIELD}.tracks",
                            f"cut for {filled.get('window')}, the scenario now asks for {window}: the recording {path} is "
                            "needed to cut it again (or restore the fields)",
                        )
                    ],
                )
            raw = {k: v for k, v in raw.items() if k != "tracks"}
            data = {**data, "obstacles": []}
        else:
            path = (base_dir / params.file).resolve()
        if data.get("obstacles"):
            raise ConfigError(source, [("obstacles", "ais_replay makes the obstacles from the recording: leave them out")])
        try:
            recording = read_recording(path, field=f"{FIELD}.file")
        except ConfigError as exc:
            raise ConfigError(source, [(f, f"{exc.source}: {m}") for f, m in exc.problems]) from None
        reports = recording.reports
        if params.mmsi is not None:
            reports = reports[reports["mmsi"].isin(params.mmsi)]
            if reports.empty:
                raise ConfigError(source, [(f"{FIELD}.mmsi", f"no vessel {params.mmsi} in {path.name}")])
        reports, outliers = clean(reports, params.max_speed)
        first, last = float(reports["time"].min()), float(reports["time"].max())
        t0 = first if params.start is None else _posix(params.start, f"{FIELD}.start", source)
        t0 = round(t0, 3)  # to the millisecond: the times stored and compared are those
        if not first - 1e-3 <= t0 <= last:
            raise ConfigError(
                source,
                [(f"{FIELD}.start", f"{params.start} is outside the recording {path.name} ({_iso(first)} to {_iso(last)})")],
            )
        if duration is None:  # to the last report, a whole number of samples
            duration = round(math.floor((last - t0) / float(dt) + 1e-9) * float(dt), 6)
            if duration <= 0.0:
                raise ConfigError(
                    source, [(f"{FIELD}.start", f"{_iso(t0)} leaves nothing of the recording {path.name} to replay")]
                )
        duration = float(duration)
        infos = recording.vessels
        tracks = TrackSet.from_reports(
            reports,
            where,
            max_gap=params.max_gap,
            start=t0,
            names={m: v.name for m, v in infos.items()},
            lengths={m: v.length for m, v in infos.items()},
        )
        appear = tracks.first_present(0.0)
        chosen = [i for i in range(len(tracks)) if math.isfinite(appear[i]) and appear[i] <= duration]
        if not chosen:
            raise ConfigError(
                source, [(f"{FIELD}.start", f"no vessel of {path.name} is reported from {_iso(t0)} for {duration:g} s")]
            )
        names = _names([int(tracks.mmsi[i]) for i in chosen], [tracks.names[i] for i in chosen])
        vessels, obstacles = [], []
        for name, i in zip(names, chosen):
            a, b = int(tracks._off[i]), int(tracks._off[i + 1])
            t = tracks.times[a:b]
            # the reports of the window, and one on either side of it for the interpolation at its edges
            lo = max(int(np.searchsorted(t, 0.0, side="right")) - 1, 0)
            hi = min(int(np.searchsorted(t, duration, side="left")) + 1, len(t))
            rows = np.column_stack([t, tracks.positions[a:b], tracks.velocities[a:b]])[lo:hi]
            length = float(tracks.lengths[i]) if math.isfinite(tracks.lengths[i]) else params.default_length
            vessels.append({"mmsi": int(tracks.mmsi[i]), "name": name, "length": length, "reports": np.round(rows, 4).tolist()})
            _, pos, vel = tracks.at(float(appear[i]))
            p, v = pos[i], vel[i]
            obstacles.append(
                {
                    "name": name,
                    "position": [round(float(p[0]), 3), round(float(p[1]), 3)],
                    "heading": round(math.atan2(float(v[1]), float(v[0])), 6),
                    "speed": round(math.hypot(float(v[0]), float(v[1])), 4),
                    "length": length,
                }
            )
        raw = {**raw, "start": _iso(t0)}
        filled_params = {
            **raw,
            "tracks": {
                "source": path.name,
                "path": str(path),
                "window": _window(cls.Params.model_validate(raw), where, duration),
                "outliers": int(outliers),
                "rejects": dict(recording.rejects),
                "vessels": vessels,
            },
        }
        components = {**data["components"], "traffic": {**spec, "params": filled_params}}
        return {**data, "duration": duration, "obstacles": obstacles, "components": components}

    # -- the tools of usvlab ais ------------------------------------------------------------
    @classmethod
    def example_recording(cls, folder: Path) -> tuple[Path, tuple[float, float]]:
        """The bundled synthetic recording (:mod:`usvlab_ais.synthetic`) written into ``folder``, and its origin."""
        from .synthetic import ORIGIN, write_synthetic

        return write_synthetic(Path(folder) / "synthetic_harbour.nmea"), ORIGIN

    @classmethod
    def summarise(cls, path: Path) -> dict[str, Any]:
        """What the recording holds (:func:`usvlab_ais.recording.summary`), with the outliers :func:`clean` drops."""
        from .recording import read_recording, summary
        from .tracks import clean

        recording = read_recording(path, field="file")
        info = summary(recording)
        _, outliers = clean(recording.reports)
        info["rejects"] = {**info["rejects"], **({"outlier": outliers} if outliers else {})}
        return info

    @classmethod
    def cut_scenario(
        cls,
        path: Path,
        *,
        origin: tuple[float, float],
        start: str | None,
        duration: float,
        route: Sequence[tuple[float, float]] | None,
        speed: float,
        name: str,
        file: str,
    ) -> dict[str, Any]:
        """A scenario replaying ``path`` (see :class:`usvlab.contract.components.RecordedTraffic`): the paper's own
        ship and stack (LOS, pvo), ``d_min`` 20 m, the run ended at the goal."""
        if route is None:
            waypoints = [[0.0, 0.0], [round(speed * duration, 3), 0.0]]
        else:
            lat = np.array([p[0] for p in route], dtype=float)
            lon = np.array([p[1] for p in route], dtype=float)
            waypoints = np.round(to_ned(origin, lon, lat), 3).tolist()
        (n0, e0), (n1, e1) = waypoints[0], waypoints[1]
        params: dict[str, Any] = {"file": file}
        if start is not None:
            params["start"] = start
        return {
            "name": name,
            "description": f"AIS traffic replayed from {Path(path).name}",
            "duration": float(duration),
            "dt": 0.1,
            "d_min": 20.0,
            "origin": {"lat": float(origin[0]), "lon": float(origin[1])},
            "own_ship": {
                "position": [n0, e0],
                "heading": round(math.atan2(e1 - e0, n1 - n0), 9),
                "speed": float(speed),
                "length": 8.0,
                "waypoints": waypoints,
            },
            "engine": {"stop_at_goal": True},
            "components": {
                "traffic": {"kind": cls.kind, "params": params},
                "guidance": {"kind": "los", "params": {"switch_on_passing": True}},
                "avoidance": {"kind": "pvo"},
            },
        }

    # -- run time ---------------------------------------------------------------------------
    def reset(self, vessels: Sequence[VesselState], rng: np.random.Generator) -> None:
        """The tracks of the scenario's obstacles (their names) from ``tracks``."""
        from .tracks import TrackSet

        tracks = self.params.tracks
        if tracks is None:
            raise ConfigError("<scenario>", [(f"{FIELD}.tracks", "not filled: load the scenario from its file")])
        by_name = {v["name"]: v for v in tracks["vessels"]}
        names = [v.name for v in vessels]
        missing = [n for n in names if n not in by_name]
        if missing:
            raise ConfigError("<scenario>", [(f"{FIELD}.tracks", f"no reports of the obstacles {missing}")])
        rows = [np.asarray(by_name[n]["reports"], dtype=float).reshape(-1, 5) for n in names]
        counts = [len(r) for r in rows]
        allrows = np.concatenate(rows) if rows else np.zeros((0, 5))
        self._names = tuple(names)
        self._length = np.array([v.length for v in vessels], dtype=float)
        self._tracks = TrackSet(
            origin=(0.0, 0.0),
            start=0.0,
            max_gap=self.params.max_gap,
            mmsi=np.array([int(by_name[n]["mmsi"]) for n in names], dtype=np.int64),
            names=list(names),
            lengths=self._length,
            offsets=np.r_[0, np.cumsum(counts)].astype(np.int64),
            times=allrows[:, 0],
            positions=allrows[:, 1:3],
            velocities=allrows[:, 3:5],
        )

    def observe(self, t: float) -> Obstacles:
        """The vessels present at ``t`` (s), in the scenario's order."""
        present, pos, vel = self._tracks.at(t)
        if present.all():
            return Obstacles(self._names, pos, vel, self._length)
        keep = np.flatnonzero(present)
        return Obstacles(tuple(self._names[i] for i in keep), pos[keep], vel[keep], self._length[keep])


@usvlab.hookimpl
def usvlab_register_traffic(register: Any) -> None:
    """Register ``ais_replay``."""
    register(AISReplay)
