"""The sensor ``radar``: unlabelled detections in range and bearing, once per antenna revolution.

At every scan (every ``scan_period`` seconds from ``t = 0``) each vessel within ``max_range`` of the
own ship is detected with probability ``detection_probability``; a detection is its true range and
bearing with Gaussian noise, given in NED with the noise covariance of the linearised polar-to-
Cartesian conversion (the converted measurements of Bar-Shalom, Li and Kirubarajan 2001).  A scan may add clutter: a
Poisson number (mean ``clutter_rate``) of false detections spread uniformly over the covered disk.
Every detection of a scan is valid at the scan's time; none carries an identity or a velocity.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import ClassVar

import numpy as np
from pydantic import Field

from usvlab.contract.components import Array, ComponentParams, Obstacles
from usvlab.contract.sensing import Measurements, Sensor


def polar_covariance(r: Array, bearing: Array, range_std: float, bearing_std: float) -> Array:
    """NED covariances ``(k, 2, 2)`` (m^2) of detections at ranges ``r`` (m) and bearings (rad) with the given noise."""
    c, s = np.cos(bearing), np.sin(bearing)
    jac = np.stack([np.stack([c, -r * s], axis=-1), np.stack([s, r * c], axis=-1)], axis=-2)  # d(n, e) / d(r, b)
    noise = np.diag([range_std**2, bearing_std**2])
    out: Array = jac @ noise @ np.swapaxes(jac, -1, -2)
    return out


class Radar(Sensor):
    """Range and bearing detections of the vessels in range, once per scan, without identity (optionally clutter)."""

    kind: ClassVar[str] = "radar"
    gives_states: ClassVar[bool] = False

    class Params(ComponentParams):
        range_std: float = Field(5.0, ge=0.0, description="noise of the measured range, m")
        bearing_std_deg: float = Field(1.0, ge=0.0, description="noise of the measured bearing, deg")
        detection_probability: float = Field(
            0.9, ge=0.0, le=1.0, description="probability of detecting a vessel in range per scan"
        )
        max_range: float = Field(1500.0, gt=0.0, description="largest range at which a vessel is detected, m")
        scan_period: float = Field(2.5, gt=0.0, description="time of one antenna revolution, s (2.5 s: 24 rpm)")
        clutter_rate: float = Field(0.0, ge=0.0, description="mean number of false detections per scan within max_range")

    params: Params

    def reset(self, names: Sequence[str], rng: np.random.Generator, dt: float) -> None:
        """The first scan at ``t = 0``."""
        self._rng = rng
        self._next = 0.0

    def measure(self, t: float, own_eta: Array, own_nu: Array, truth: Obstacles) -> Measurements:
        """The detections of the scan at ``t``, if one falls at this sample."""
        p, rng = self.params, self._rng
        if t + 1e-9 < self._next:
            return Measurements.empty(t)
        while self._next <= t + 1e-9:
            self._next += p.scan_period
        own = np.asarray(own_eta[:2], dtype=float)
        rel = np.asarray(truth.position, dtype=float) - own
        r, b = np.hypot(rel[:, 0], rel[:, 1]), np.arctan2(rel[:, 1], rel[:, 0])
        m = len(r)
        draw, noise = rng.random(m), rng.normal(0.0, 1.0, (m, 2))  # drawn for every vessel: a stable stream
        seen = (r <= p.max_range) & (draw < p.detection_probability)
        sigma_b = math.radians(p.bearing_std_deg)
        r_m = np.abs(r[seen] + p.range_std * noise[seen, 0])
        b_m = b[seen] + sigma_b * noise[seen, 1]
        if p.clutter_rate > 0.0:
            n_false = int(rng.poisson(p.clutter_rate))
            r_m = np.concatenate([r_m, p.max_range * np.sqrt(rng.random(n_false))])
            b_m = np.concatenate([b_m, rng.uniform(-math.pi, math.pi, n_false)])
        k = len(r_m)
        pos = own + np.column_stack([r_m * np.cos(b_m), r_m * np.sin(b_m)])
        cov = polar_covariance(r_m, b_m, p.range_std, sigma_b)
        return Measurements.of(t, ("",) * k, np.full(k, float(t)), pos, cov, scanned=True)
