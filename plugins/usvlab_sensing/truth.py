"""The exact truth (sensor ``ground_truth``) and the tracker that passes labelled states through (``none``)."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from usvlab.contract.components import Array, Obstacles
from usvlab.contract.sensing import Measurements, Sensor, Tracker, Tracks

#: The hull length (m) of a vessel whose sensor reports none: the scenario's default hull length.
ASSUMED_LENGTH = 8.0


class GroundTruth(Sensor):
    """The true state of every vessel at every sample, without noise (labelled by name; covariances zero)."""

    kind: ClassVar[str] = "ground_truth"
    gives_states: ClassVar[bool] = True

    def measure(self, t: float, own_eta: Array, own_nu: Array, truth: Obstacles) -> Measurements:
        """The truth at ``t``."""
        m = len(truth)
        return Measurements(
            float(t),
            tuple(truth.names),
            np.full(m, float(t)),
            np.array(truth.position, dtype=float),
            np.zeros((m, 2, 2)),
            np.array(truth.velocity, dtype=float),
            np.zeros((m, 2, 2)),
            np.array(truth.length, dtype=float),
            scanned=True,
        )


class PassThrough(Tracker):
    """No tracking: the last measurement of each labelled vessel, dead-reckoned to the present.

    A vessel once measured stays a track, named by its label, at its last measured position moved
    on with its last measured velocity over the time since that measurement was valid (position
    covariance grown by the velocity's, times that time squared); its length is the reported one
    (:data:`ASSUMED_LENGTH` if none).  For ``ground_truth`` this is the truth itself, bit for bit.
    It takes complete, labelled states only (``needs_states``): a scenario pairing it with a sensor
    of unlabelled detections (``radar``) is refused when it is loaded.
    """

    kind: ClassVar[str] = "none"
    needs_states: ClassVar[bool] = True

    def reset(self, rng: np.random.Generator, dt: float) -> None:
        """No vessel known yet."""
        self._last: dict[str, tuple[float, Array, Array, float, Array, Array]] = {}

    def update(self, t: float, measurements: Measurements, own_eta: Array, own_nu: Array) -> Tracks:
        """The last state of every vessel measured so far, at ``t``."""
        m = measurements
        for i, label in enumerate(m.labels):
            if label and np.isfinite(m.velocity[i]).all():
                length = float(m.length[i]) if np.isfinite(m.length[i]) else ASSUMED_LENGTH
                self._last[label] = (float(m.time[i]), m.position[i], m.velocity[i], length, m.position_cov[i], m.velocity_cov[i])
        if not self._last:
            return Tracks.none()
        names = tuple(self._last)
        rows = list(self._last.values())
        pos, vel = np.array([r[1] for r in rows]), np.array([r[2] for r in rows])
        pcov, vcov = np.array([r[4] for r in rows]), np.array([r[5] for r in rows])
        age = t - np.array([r[0] for r in rows])
        if age.any():  # dead reckoning; a measurement valid at t stays exactly as measured
            pos = np.where(age[:, None] != 0.0, pos + vel * age[:, None], pos)
            pcov = pcov + vcov * (age**2)[:, None, None]
        return Tracks(names, pos, vel, np.array([r[3] for r in rows]), pcov, vcov)
