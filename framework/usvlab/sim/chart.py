"""Static obstacles of a scenario: polygons checked, GeoJSON coastlines projected, a chart built, land queried.

A scenario's land is a list of polygons in the local NED frame (``[north, east]`` m, the frame
every position of a scenario is in).  A polygon is given either directly (``polygon:``) or as
a GeoJSON file in longitude/latitude (``geojson:``), which the loader of :mod:`usvlab.sim.config`
replaces by the polygons it holds, projected about the scenario's ``origin`` with
:func:`read_geojson`.  This module takes plain data (names, lists of vertices), not scenario
objects: the loader calls it while it builds one.

**The projection.**  Longitude/latitude on WGS84 become NED metres by the azimuthal
equidistant projection of :mod:`usvlab.contract.geo` centred at the origin, whose scale error
(``1e-5`` at 50 km) is far below what a chart's coastline is accurate to.  Vertices farther than :data:`MAX_RANGE`
from the origin are refused: a flat NED frame over more than that is no longer the local frame
the vessels' kinematics assume.

**Holes are refused.**  A GeoJSON polygon with interior rings (a lake on an island, water
enclosed by land) is an error, not a polygon with its holes silently dropped (which would turn
water into land); split such a polygon into polygons without holes.

:class:`LandGeometry` holds a chart's polygons as shapely geometries in an ``STRtree`` for
exact queries (validation, metrics on stored runs); the compiled kernels that the engine and
the policies call at every step are in :mod:`usvlab.contract.land`.
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from ..contract.components import Array
from ..contract.environment import Chart
from ..contract.errors import ConfigError
from ..contract.geo import from_ned, to_ned

__all__ = [
    "MAX_RANGE",
    "LandGeometry",
    "chart_of",
    "from_ned",
    "polygon_problems",
    "read_geojson",
    "to_ned",
    "world_problems",
]

#: Farthest a GeoJSON vertex may lie from the scenario's origin (m).
MAX_RANGE = 100_000.0
#: Most problems one GeoJSON file reports (the rest are counted).
MAX_PROBLEMS = 20
#: Longest name made from a GeoJSON feature's name or a file's stem (room left for suffixes).
MAX_NAME = 80
_NAME = re.compile(r"^[A-Za-z][A-Za-z0-9_\-]*$")
_NOT_NAME = re.compile(r"[^A-Za-z0-9_\-]+")
Problems = list[tuple[str, str]]


# --------------------------------------------------------------------------- polygons in NED
def _number(x: Any) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def _vertex_problem(i: int, v: Any) -> str | None:
    if not (isinstance(v, list | tuple) and len(v) == 2 and all(_number(c) for c in v)):
        return f"vertex {i} must be [north, east] in m, got {v!r}"[:160]
    if not all(math.isfinite(c) for c in v):
        return f"vertex {i} {list(v)} is not finite"
    return None


def _shape_problem(ring: Array) -> str | None:
    """What makes ``ring`` ``(k, 2)`` no simple polygon of positive area (``None``: nothing)."""
    if len(np.unique(ring, axis=0)) < 3:
        return f"has {len(np.unique(ring, axis=0))} distinct vertices; a polygon needs at least 3"
    poly = shapely.Polygon(ring)
    if not poly.convex_hull.area > 0.0:
        return "has no area: its vertices lie on one line"
    if not poly.is_valid:
        reason = shapely.is_valid_reason(poly)
        found = re.match(r"([^\[]*)\[([-\d.eE+]+) ([-\d.eE+]+)\]", reason)
        if found:
            what, n, e = found.group(1).strip(), float(found.group(2)), float(found.group(3))
            reason = f"{what.lower()} near [north {n:.6g}, east {e:.6g}]"
        return f"is not a simple polygon ({reason}): its edges must not cross or touch"
    return None


def polygon_problems(name: str, ring: Sequence[Sequence[float]], field: str) -> Problems:
    """The problems of a polygon given in NED, as ``(field, message)`` pairs (empty: a valid polygon).

    A valid polygon has at least 3 vertices ``[north, east]`` (m), all finite, the first not
    repeated at the end (the ring closes itself), at least 3 distinct, and is simple (no edges
    that cross or touch) with a positive area.
    """
    label = f"polygon {name!r}"
    if not isinstance(ring, list | tuple):
        return [(field, f"{label} must be a list of vertices [north, east], got {ring!r}"[:200])]
    bad = [p for p in (_vertex_problem(i, v) for i, v in enumerate(ring)) if p is not None]
    if bad:
        return [(field, f"{label}: {p}") for p in bad[:MAX_PROBLEMS]]
    if len(ring) < 3:
        return [(field, f"{label} has {len(ring)} vertices; a polygon needs at least 3")]
    if list(ring[0]) == list(ring[-1]):
        return [(field, f"{label}: the last vertex repeats the first; leave it out (the ring closes itself)")]
    shape = _shape_problem(np.asarray(ring, dtype=float))
    return [] if shape is None else [(field, f"{label} {shape}")]


def chart_of(names: Sequence[str], rings: Sequence[Sequence[Sequence[float]]]) -> Chart:
    """The :class:`Chart` of polygons ``rings`` (each ``[[north, east], ...]``, m) named ``names``."""
    if len(names) != len(rings):
        raise ValueError(f"{len(names)} names for {len(rings)} polygons")
    return Chart.of(tuple(names), tuple(np.asarray(r, dtype=np.float64).reshape(-1, 2) for r in rings))


# --------------------------------------------------------------------------- GeoJSON
def _safe(text: str) -> str:
    """``text`` made a name: runs of other characters become ``_``; a name starts with a letter."""
    s = _NOT_NAME.sub("_", text).strip("_")[:MAX_NAME]
    return s if _NAME.match(s) else f"land_{s}".rstrip("_")


def _polygons_in(obj: Any, where: str, label: str | None) -> Iterator[tuple[str, str | None, Any]]:
    """``(where, name from properties, coordinates)`` per Polygon of a GeoJSON object; a string for what is not one."""
    kind = obj.get("type") if isinstance(obj, dict) else None
    if kind == "FeatureCollection":
        features = obj.get("features")
        if not isinstance(features, list):
            yield where, None, "a FeatureCollection needs a list 'features'"
            return
        for i, f in enumerate(features):
            yield from _polygons_in(f, f"features[{i}]", None)
    elif kind == "Feature":
        props = obj.get("properties")
        name = props.get("name") if isinstance(props, dict) else None
        name = name if isinstance(name, str) and name.strip() else None
        where_f = f"{where} ({name!r})" if name else where
        if not isinstance(obj.get("geometry"), dict):
            yield where_f, name, "a Feature without a geometry is not a polygon"
            return
        yield from _polygons_in(obj["geometry"], where_f, name)
    elif kind == "GeometryCollection" and isinstance(obj.get("geometries"), list):
        for i, g in enumerate(obj["geometries"]):
            yield from _polygons_in(g, f"{where}, geometry {i}", label)
    elif kind == "Polygon":
        yield where, label, obj.get("coordinates")
    elif kind == "MultiPolygon" and isinstance(obj.get("coordinates"), list):
        parts = obj["coordinates"]
        for k, coords in enumerate(parts):
            yield f"{where}, part {k}", (f"{label}_{k}" if label and len(parts) > 1 else label), coords
    elif isinstance(kind, str):
        article = "an" if kind[:1] in "AEIOU" else "a"
        hint = " (close the coastline into a Polygon)" if "Line" in kind else ""
        yield where, None, f"{article} {kind} is not a polygon{hint}"
    else:
        yield where, None, "not a GeoJSON object (no 'type' of FeatureCollection, Feature, Polygon or MultiPolygon)"


def _lonlat_ring(coords: Any) -> tuple[Array | None, str | None]:
    """The exterior ring of GeoJSON Polygon coordinates as ``(k, 2)`` lon/lat, the closing vertex dropped; or a problem."""
    if not (isinstance(coords, list) and coords and all(isinstance(r, list) for r in coords)):
        return None, "a Polygon's coordinates must be a list of rings"
    if len(coords) > 1:
        return None, (
            f"the polygon has {len(coords) - 1} hole(s) (interior rings), which usvlab does not model: "
            "split it into polygons without holes"
        )
    ring = coords[0]
    if not all(isinstance(p, list) and 2 <= len(p) <= 3 and all(_number(c) for c in p) for p in ring):
        return None, "every position must be [longitude, latitude] (degrees), optionally with an altitude"
    pts = np.array([p[:2] for p in ring], dtype=float).reshape(-1, 2)
    if not np.isfinite(pts).all():
        return None, "the coordinates are not all finite numbers"
    if (np.abs(pts[:, 0]) > 180.0).any() or (np.abs(pts[:, 1]) > 90.0).any():
        return None, "a position is outside longitude [-180, 180] or latitude [-90, 90] (GeoJSON gives [longitude, latitude])"
    if len(pts) > 1 and (pts[0] == pts[-1]).all():
        pts = pts[:-1]
    if len(np.unique(pts, axis=0)) < 3:
        return None, f"the polygon has {len(np.unique(pts, axis=0))} distinct vertices; it needs at least 3"
    return pts, None


def _read(path: Path, field: str, text: str | None) -> Any:
    """The parsed JSON of ``path`` (``text`` if given), errors re-labelled with ``field``."""
    if text is None:
        from .config import read_text_bounded  # config.py imports this module: the loader passes text= instead

        try:
            text = read_text_bounded(path)
        except ConfigError as exc:
            raise ConfigError(exc.source, [(field, msg) for _, msg in exc.problems]) from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise ConfigError(str(path), [(field, f"not a JSON file: {exc.msg} at line {exc.lineno}, column {exc.colno}")]) from None
    except RecursionError:
        raise ConfigError(str(path), [(field, "not a GeoJSON file: nested too deeply")]) from None


def read_geojson(
    path: Path, origin: tuple[float, float], *, name: str | None, field: str, text: str | None = None
) -> list[tuple[str, list[list[float]]]]:
    """The polygons of a GeoJSON file, projected to NED about ``origin``: ``(name, ring)`` per polygon.

    Parameters
    ----------
    path
        A GeoJSON file (RFC 7946: a FeatureCollection, a Feature, a Polygon, a MultiPolygon or a
        GeometryCollection of them) with positions ``[longitude, latitude]`` in degrees (WGS84).
    origin
        ``(lat, lon)`` (deg) of the scenario's NED origin: the centre of the projection.
    name
        Prefix of the names of polygons whose feature has no ``properties.name``; default the
        file's stem.  Polygon ``j`` (from 0, in file order) of such a feature is ``<prefix>_<j>``;
        a named feature gives its name (made a valid name: other characters than ASCII letters,
        digits, ``_`` and ``-`` become ``_``, at most :data:`MAX_NAME` characters; the parts of a
        MultiPolygon get ``_<k>``).  Names repeated within the file get ``_2``, ``_3``, ...
    field
        The scenario field the file was named in (``static_obstacles.1.geojson``), for errors.
    text
        The file's text, if the caller has read it (bounded); otherwise it is read here.

    Returns
    -------
    list of (str, list of [north, east])
        One exterior ring per polygon, in m, the closing vertex left out.

    Raises
    ------
    ConfigError
        Naming the file and ``field``: the file missing or unreadable, not JSON, a geometry that
        is not a polygon, a polygon with holes, fewer than 3 distinct vertices, non-finite or
        out-of-range coordinates, a vertex farther than :data:`MAX_RANGE` from the origin, a
        polygon that is not simple.
    """
    data = _read(path, field, text)
    prefix = _safe(name or path.stem)
    out: list[tuple[str, list[list[float]]]] = []
    problems: Problems = []
    for j, (where, label, coords) in enumerate(_polygons_in(data, "the file", None)):
        ring, problem = (None, coords) if isinstance(coords, str) else _lonlat_ring(coords)
        if ring is not None:
            ned = to_ned(origin, ring[:, 0], ring[:, 1])
            far = float(np.hypot(ned[:, 0], ned[:, 1]).max())
            shape = _shape_problem(ned)
            if far > MAX_RANGE:
                problem = (
                    f"a vertex lies {far / 1000:.1f} km from the origin, beyond the {MAX_RANGE / 1000:g} km of a local frame"
                )
            elif shape is not None:
                problem = f"the polygon {shape}"
            else:
                out.append((_safe(label) if label else f"{prefix}_{j}", ned.tolist()))
        if problem is not None:
            problems.append((field, f"{where}: {problem}"))
    if not problems and not out:
        problems.append((field, "the file holds no polygon"))
    if problems:
        extra = len(problems) - MAX_PROBLEMS
        shown = problems[:MAX_PROBLEMS] + ([(field, f"... and {extra} more")] if extra > 0 else [])
        raise ConfigError(str(path), shown)
    return _unique(out)


def _unique(polygons: list[tuple[str, list[list[float]]]]) -> list[tuple[str, list[list[float]]]]:
    seen: dict[str, int] = {}
    out = []
    for label, ring in polygons:
        seen[label] = seen.get(label, 0) + 1
        out.append((label if seen[label] == 1 else f"{label}_{seen[label]}", ring))
    return out


# --------------------------------------------------------------------------- queries
class LandGeometry:
    """A chart's polygons as shapely geometries with an ``STRtree``: exact distances and containment.

    Coordinates are NED ``[north, east]`` (m) throughout (shapely's ``x`` is north).  A point on
    a coastline counts as on land.
    """

    def __init__(self, chart: Chart) -> None:
        self.chart = chart
        self.polygons = tuple(shapely.Polygon(r) for r in chart.polygons)
        self.tree = shapely.STRtree(self.polygons)

    def nearest(self, points: Array) -> tuple[np.ndarray, Array]:
        """Per point ``(n, 2)``: the index of the nearest polygon (``-1`` without land) and the distance to it (m, 0 inside)."""
        pts = np.asarray(points, dtype=float).reshape(-1, 2)
        index, dist = np.full(len(pts), -1, dtype=np.int64), np.full(len(pts), math.inf)
        if self.polygons and len(pts):
            (which, poly), d = self.tree.query_nearest(shapely.points(pts), return_distance=True, all_matches=False)
            index[which], dist[which] = poly, d
        return index, dist

    def distance(self, points: Array) -> Array:
        """Distance (m) from each point ``(n, 2)`` to land: ``0`` on or inside a polygon, ``inf`` without land."""
        return self.nearest(points)[1]

    def contains(self, points: Array) -> np.ndarray:
        """Whether each point ``(n, 2)`` lies on land (inside a polygon or on its coast)."""
        return self.distance(points) == 0.0

    def name(self, index: int) -> str:
        """The name of polygon ``index``."""
        return self.chart.names[index]


def world_problems(chart: Chart, points: Mapping[str, Sequence[float]], radii: Mapping[str, float]) -> Problems:
    """What of a scenario's start is on land: ``(field, message)`` per point on land or hull touching it.

    Parameters
    ----------
    chart
        The scenario's land.
    points
        ``{field: [north, east]}``: vessels' initial positions (``own_ship.position``,
        ``obstacles.0.position``), waypoints (``own_ship.waypoints.3``), ...
    radii
        ``{field: radius}`` (m) for the points that are a hull's centre (half its length); a
        hull closer to land than its radius touches it.  Points without a radius only must not
        be on land.

    A route leg that crosses land is no problem: an island on the route is a scenario for the
    avoidance to solve.
    """
    if not len(chart) or not points:
        return []
    geo = LandGeometry(chart)
    fields = list(points)
    index, dist = geo.nearest(np.array([points[f] for f in fields], dtype=float).reshape(-1, 2))
    out: Problems = []
    for f, k, d in zip(fields, index, dist):
        n, e = (float(c) for c in points[f])
        at, land = f"[{n:g}, {e:g}]", geo.name(int(k))
        r = float(radii.get(f, 0.0))
        if d == 0.0:
            out.append((f, f"{at} is on land: inside the polygon {land!r}"))
        elif d < r:
            out.append((f, f"the hull at {at} (radius {r:g} m, half its length) touches the polygon {land!r}, {d:.3g} m away"))
    return out
