"""Geographic positions and the local NED frame: one projection for charts and recorded traffic.

Longitude/latitude on WGS84 become NED metres ``[north, east]`` by PROJ's azimuthal equidistant
projection centred at a scenario's ``origin`` (``+proj=aeqd +lat_0=<lat> +lon_0=<lon>
+datum=WGS84``): the origin is ``[0, 0]``, north is the origin's meridian, and the distance and
the direction of every point from the origin are the geodesic ones (on the ellipsoid).  Between
two other points the scale across the radial direction is ``k = (d/R) / sin(d/R) ~ 1 + (d/R)^2 /
6`` at a distance ``d`` from the origin: ``4e-6`` at 30 km (4 mm per km), ``1e-5`` at 50 km.
GeoJSON coastlines (:mod:`usvlab.sim.chart`) and replayed AIS positions use it alike, so that a
recorded vessel and a charted coast meet where they meet on the water.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from pyproj import CRS, Transformer

from .components import Array

__all__ = ["from_ned", "to_ned"]


@lru_cache(maxsize=64)
def _transformer(lat: float, lon: float) -> Transformer:
    """lon/lat (WGS84) <-> east/north (m) about ``(lat, lon)``, azimuthal equidistant."""
    local = CRS.from_proj4(f"+proj=aeqd +lat_0={lat!r} +lon_0={lon!r} +datum=WGS84 +units=m +no_defs")
    return Transformer.from_crs(CRS.from_epsg(4326), local, always_xy=True)


def to_ned(origin: tuple[float, float], lon: Array, lat: Array) -> Array:
    """Longitudes and latitudes (deg, WGS84) as NED ``[north, east]`` (m) about ``origin`` ``(lat, lon)``: shape ``(n, 2)``."""
    east, north = _transformer(float(origin[0]), float(origin[1])).transform(np.asarray(lon, float), np.asarray(lat, float))
    return np.column_stack([np.atleast_1d(north), np.atleast_1d(east)])


def from_ned(origin: tuple[float, float], points: Array) -> tuple[Array, Array]:
    """NED points ``(n, 2)`` (m) about ``origin`` ``(lat, lon)`` as longitudes and latitudes (deg): :func:`to_ned` inverted."""
    pts = np.asarray(points, dtype=float).reshape(-1, 2)
    lon, lat = _transformer(float(origin[0]), float(origin[1])).transform(pts[:, 1], pts[:, 0], direction="INVERSE")
    return np.atleast_1d(lon), np.atleast_1d(lat)
