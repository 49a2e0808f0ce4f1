"""The tracker ``kalman``: a constant-velocity Kalman filter per track (filterpy), with association and track management.

Each track is a :class:`filterpy.kalman.KalmanFilter` on the state ``[north, east, v_north, v_east]`` with the
continuous white-noise-acceleration model of intensity ``process_noise`` (Bar-Shalom, Li and Kirubarajan,
*Estimation with Applications to Tracking and Navigation*, 2001, ch. 6). A labelled measurement (AIS) updates the
track of its label (position and velocity); an unlabelled one (radar, position only) is associated with the
unlabelled tracks by global nearest neighbour (the assignment of least total squared Mahalanobis distance, scipy's
``linear_sum_assignment``) inside a chi-square gate. A detection no track takes starts a tentative track, confirmed
after ``confirm_hits`` detections within its first ``confirm_window`` scans and dropped as soon as it can no longer
be; a confirmed track is deleted after ``max_misses`` scans in a row without a detection, and any track after
``max_age`` seconds without one. The policy sees the confirmed tracks, predicted to the present, with their
covariances.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
from filterpy.kalman import KalmanFilter
from pydantic import Field
from scipy.optimize import linear_sum_assignment

from usvlab.contract.components import Array, ComponentParams
from usvlab.contract.sensing import Measurements, Tracker, Tracks

from .truth import ASSUMED_LENGTH

_H_POSITION = np.hstack([np.eye(2), np.zeros((2, 2))])
_H_STATE = np.eye(4)


def transition(dt: float) -> Array:
    """The constant-velocity transition over ``dt`` (s), ``(4, 4)``."""
    F = np.eye(4)
    F[0, 2] = F[1, 3] = dt
    return F


def process_noise(dt: float, q: float) -> Array:
    """The process noise over ``dt`` (s) of a continuous white-noise acceleration of intensity ``q`` (m^2/s^3), ``(4, 4)``."""
    a, b, c = q * (dt**3 / 3.0), q * (dt**2 / 2.0), q * dt
    Q = np.zeros((4, 4))
    Q[0, 0] = Q[1, 1] = a  # the block q [[dt^3/3, dt^2/2], [dt^2/2, dt]] on (north, v_north) and (east, v_east)
    Q[0, 2] = Q[2, 0] = Q[1, 3] = Q[3, 1] = b
    Q[2, 2] = Q[3, 3] = c
    return Q


@dataclass
class Track:
    """One track: its filter (state at ``time``), its bookkeeping."""

    id: str
    label: str
    kf: KalmanFilter
    time: float
    length: float
    confirmed: bool
    hits: list[bool] = field(default_factory=list)  # per scan since it started: detected or not
    misses: int = 0  # scans in a row without a detection
    updates: int = 1  # measurements taken in (the first started it)
    updated: bool = False  # at this sample
    first: tuple[Array, Array] = (np.zeros(2), np.zeros((2, 2)))  # the first detection and its covariance

    def predicted(self, t: float, q: float) -> tuple[Array, Array]:
        """State ``(4,)`` and covariance ``(4, 4)`` at ``t`` (s), the filter left as it is."""
        dt = t - self.time
        x, P = self.kf.x.reshape(4), self.kf.P
        if dt <= 0.0:
            return x.copy(), P.copy()
        F = transition(dt)
        return F @ x, F @ P @ F.T + process_noise(dt, q)


def predicted_all(tracks: list[Track], t: float, q: float) -> tuple[Array, Array]:
    """:meth:`Track.predicted` of every track at ``t`` (s) at once: states ``(k, 4)`` and covariances ``(k, 4, 4)``.

    ``F P F^T`` by its blocks (``F = [[I, dt I], [0, I]]``): with ``P = [[A, B], [C, D]]``, ``A + dt (B + C) + dt^2
    D``, ``B + dt D``, ``C + dt D`` and ``D`` (the products with the zeros and ones of ``F`` left out)."""
    dt = np.maximum(np.array([t - tr.time for tr in tracks]), 0.0)
    x = np.array([tr.kf.x.reshape(4) for tr in tracks])
    P = np.array([tr.kf.P for tr in tracks])
    h = dt[:, None, None]
    A, B, C, D = P[:, :2, :2], P[:, :2, 2:], P[:, 2:, :2], P[:, 2:, 2:]
    out = np.empty_like(P)
    out[:, :2, :2] = A + h * (B + C) + (h * h) * D
    out[:, :2, 2:] = B + h * D
    out[:, 2:, :2] = C + h * D
    out[:, 2:, 2:] = D
    a, b, c = q * (dt**3 / 3.0), q * (dt**2 / 2.0), q * dt  # the process noise of process_noise(dt, q)
    for i in (0, 1):
        out[:, i, i] += a
        out[:, i, i + 2] += b
        out[:, i + 2, i] += b
        out[:, i + 2, i + 2] += c
    xp = x.copy()
    xp[:, :2] += dt[:, None] * x[:, 2:]
    return xp, out


class KalmanTracker(Tracker):
    """Constant-velocity Kalman filters (filterpy), gated global-nearest-neighbour association, M-of-N initiation."""

    kind: ClassVar[str] = "kalman"
    needs_states: ClassVar[bool] = False

    class Params(ComponentParams):
        process_noise: float = Field(
            0.05, gt=0.0, description="intensity q of the white-noise acceleration of the constant-velocity model, m^2/s^3"
        )
        gate: float = Field(
            13.82,
            gt=0.0,
            description="association gate on the squared Mahalanobis distance (13.82: 99.9 % of a chi-square with 2 dof)",
        )
        confirm_hits: int = Field(3, ge=1, description="M of M-of-N initiation: detections that confirm a tentative track")
        confirm_window: int = Field(5, ge=1, description="N of M-of-N initiation: the first scans of a tentative track")
        max_misses: int = Field(
            3, ge=1, description="a confirmed track is deleted after this many scans in a row without a detection"
        )
        max_age: float = Field(200.0, gt=0.0, description="any track is deleted after this long without a measurement, s")
        initial_velocity_std: float = Field(
            5.0, gt=0.0, description="standard deviation of the unknown velocity of a track started from a position, m/s"
        )
        assumed_length: float = Field(ASSUMED_LENGTH, gt=0.0, description="hull length of a track whose sensor reports none, m")

    params: Params

    def reset(self, rng: np.random.Generator, dt: float) -> None:
        """No track."""
        self.tracks: list[Track] = []
        self._ids = itertools.count(1)

    # -- one sample --------------------------------------------------------------------------
    def update(self, t: float, measurements: Measurements, own_eta: Array, own_nu: Array) -> Tracks:
        """Associate and filter the measurements of ``t``, manage the tracks, return the confirmed ones at ``t``."""
        m, p = measurements, self.params
        for tr in self.tracks:
            tr.updated = False
        labelled = [i for i, label in enumerate(m.labels) if label]
        unlabelled = [i for i, label in enumerate(m.labels) if not label]
        for i in labelled:
            self._labelled(m, i)
        if unlabelled:
            self._associate(m, unlabelled)
        if m.scanned:
            self._count_scan()
        self.tracks = [tr for tr in self.tracks if self._alive(tr, t)]
        shown = [tr for tr in self.tracks if tr.confirmed]
        if not shown:
            return Tracks.none()
        x, P = predicted_all(shown, t, p.process_noise)
        return Tracks(
            tuple(tr.id for tr in shown), x[:, :2], x[:, 2:], np.array([tr.length for tr in shown]), P[:, :2, :2], P[:, 2:, 2:]
        )

    def _alive(self, tr: Track, t: float) -> bool:
        p = self.params
        if t - tr.time > p.max_age:
            return False
        if tr.confirmed:
            return tr.misses < p.max_misses
        return sum(tr.hits) + max(0, p.confirm_window - len(tr.hits)) >= p.confirm_hits

    def _count_scan(self) -> None:
        p = self.params
        for tr in self.tracks:
            tr.misses = 0 if tr.updated else tr.misses + 1
            if not tr.confirmed:
                tr.hits.append(tr.updated)
                if sum(tr.hits) >= p.confirm_hits and len(tr.hits) <= p.confirm_window:
                    tr.confirmed = True

    # -- tracks ------------------------------------------------------------------------------
    def _start(self, m: Measurements, i: int, label: str) -> Track:
        p = self.params
        kf = KalmanFilter(dim_x=4, dim_z=2)
        v = m.velocity[i]
        has_velocity = bool(np.isfinite(v).all())
        kf.x = np.concatenate([m.position[i], v if has_velocity else np.zeros(2)]).reshape(4, 1)
        P = np.zeros((4, 4))
        P[:2, :2] = m.position_cov[i]
        P[2:, 2:] = (
            m.velocity_cov[i] if has_velocity and np.isfinite(m.velocity_cov[i]).all() else p.initial_velocity_std**2 * np.eye(2)
        )
        kf.P = P
        length = float(m.length[i]) if np.isfinite(m.length[i]) else p.assumed_length
        tr = Track(label or f"T{next(self._ids)}", label, kf, float(m.time[i]), length, confirmed=bool(label))
        tr.first = (np.array(m.position[i]), np.array(m.position_cov[i]))
        tr.updated = True
        self.tracks.append(tr)
        return tr

    def _filter(self, tr: Track, m: Measurements, i: int) -> None:
        """Predict ``tr`` to the measurement's time and update it with measurement ``i``."""
        p = self.params
        dt = float(m.time[i]) - tr.time
        if dt < 0.0:  # older than the track's state (out of sequence): not used
            return
        if dt > 0.0:
            tr.kf.predict(F=transition(dt), Q=process_noise(dt, p.process_noise))
        v = m.velocity[i]
        jitter = 1e-9 * np.eye(2)  # keeps the innovation covariance invertible after an exact measurement
        if tr.updates == 1 and not tr.label and dt > 0.0:  # the second detection: two-point differencing
            self._two_point(tr, m, i, dt)
        elif np.isfinite(v).all() and np.isfinite(m.velocity_cov[i]).all():
            R = np.zeros((4, 4))
            R[:2, :2], R[2:, 2:] = m.position_cov[i] + jitter, m.velocity_cov[i] + jitter
            tr.kf.update(np.concatenate([m.position[i], v]).reshape(4, 1), R=R, H=_H_STATE)
        else:
            tr.kf.update(m.position[i].reshape(2, 1), R=m.position_cov[i] + jitter, H=_H_POSITION)
        tr.time = float(m.time[i])
        tr.updated = True
        tr.updates += 1
        if np.isfinite(m.length[i]):
            tr.length = float(m.length[i])

    @staticmethod
    def _two_point(tr: Track, m: Measurements, i: int, dt: float) -> None:
        """Start ``tr``'s state afresh from its first detection and detection ``i``, ``dt`` (s) later: the position of
        the second, the velocity of their difference, and the covariance that follows from the two detections' noise
        (two-point differencing)."""
        first, R0 = tr.first
        z, R = m.position[i], m.position_cov[i]
        tr.kf.x = np.concatenate([z, (z - first) / dt]).reshape(4, 1)
        P = np.zeros((4, 4))
        P[:2, :2], P[:2, 2:], P[2:, :2], P[2:, 2:] = R, R / dt, R / dt, (R + R0) / dt**2
        tr.kf.P = P

    def _labelled(self, m: Measurements, i: int) -> None:
        label = m.labels[i]
        tr = next((tr for tr in self.tracks if tr.label == label), None)
        if tr is None:
            self._start(m, i, label)
        else:
            self._filter(tr, m, i)

    def distances(self, m: Measurements, detections: list[int]) -> Array:
        """Squared Mahalanobis distances ``(tracks, detections)`` of the unlabelled tracks to the detections."""
        candidates = [tr for tr in self.tracks if not tr.label]
        d2 = np.full((len(candidates), len(detections)), np.inf)
        for a, tr in enumerate(candidates):
            for b, i in enumerate(detections):
                x, P = tr.predicted(float(m.time[i]), self.params.process_noise)
                y = m.position[i] - x[:2]
                S = P[:2, :2] + m.position_cov[i] + 1e-9 * np.eye(2)
                d2[a, b] = float(y @ np.linalg.solve(S, y))
        return d2

    def _associate(self, m: Measurements, detections: list[int]) -> None:
        """Global nearest neighbour inside the gate; the detections left over start tentative tracks."""
        candidates = [tr for tr in self.tracks if not tr.label]
        taken: set[int] = set()
        if candidates:
            d2 = self.distances(m, detections)
            gated = np.where(d2 <= self.params.gate, d2, 1e12)
            rows, cols = linear_sum_assignment(gated)
            for a, b in zip(rows.tolist(), cols.tolist()):
                if d2[a, b] <= self.params.gate:
                    self._filter(candidates[a], m, detections[b])
                    taken.add(b)
        for b, i in enumerate(detections):
            if b not in taken:
                self._start(m, i, "")
