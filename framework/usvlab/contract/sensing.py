"""Imperfect sensing: the sensors and trackers between the true traffic and the avoidance policy.

Two component families (``components.sensor`` and ``components.tracker`` of a scenario, one
choice each) stand between the traffic model's truth and what the own ship's policy decides on:

``truth (Obstacles) --Sensor.measure--> Measurements --Tracker.update--> Tracks --> AvoidancePolicy.decide``

A :class:`Sensor` turns the true states of the other vessels at a sample into what was measured
at that sample (:class:`Measurements`): possibly nothing, possibly reports labelled by the
vessel's identity (AIS: the name), possibly unlabelled detections (radar), each with its noise
covariance and its time of validity (``<= t``: latency).  A :class:`Tracker` turns the stream of
measurements into the tracks the policy sees (:class:`Tracks`, an :class:`usvlab.Obstacles` whose
names are track ids, with the covariance of each track's position and velocity).

The metrics are computed on the truth (the trajectory's ``obs.<name>.*`` columns); the tracks are
recorded beside it (``track.<id>.*``).  With the defaults (``ground_truth`` and ``none``) the
engine skips the layer and the policy sees the truth itself, exactly as before the layer existed.

Randomness: a sensor draws its noise from the generator it is reset with (seeded from the run's
seed, independent of the generator the other components get), so a run is reproducible and the
other components' draws do not depend on the sensor.
"""

from __future__ import annotations

from abc import abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np

from .components import Array, Component, Obstacles

__all__ = ["TRACK_FIELDS", "Measurements", "Sensor", "Tracker", "Tracks", "track_column"]

#: The fields the trajectory table records of every track: position (m), course over ground (rad), speed (m/s) and
#: the position's standard deviation ``sqrt(trace(P) / 2)`` (m, 0 without a covariance).
TRACK_FIELDS: tuple[str, ...] = ("x", "y", "course", "speed", "position_std")


def track_column(track: str, field: str) -> str:
    """Column of track ``track``'s ``field`` in the trajectory table: ``track.<id>.<field>`` (NaN while it does not exist)."""
    return f"track.{track}.{field}"


def _nan(shape: tuple[int, ...]) -> Array:
    return np.full(shape, np.nan)


@dataclass(frozen=True)
class Measurements:
    """What a sensor measured at one sample: ``k`` measurements, in NED.

    Attributes
    ----------
    t
        The sample's time (s): when the measurements are available to the tracker.
    labels
        Per measurement, the identity of the vessel it is of (AIS: the vessel's name), or ``""``
        for an unlabelled detection (radar), ``k`` in all.
    time
        Time of validity of each measurement (s), shape ``(k,)``, ``<= t`` (the difference is the
        sensor's latency).
    position
        Measured positions ``[north, east]`` (m), shape ``(k, 2)``.
    position_cov
        Their noise covariance (m^2), shape ``(k, 2, 2)`` (a radar's range and bearing noise
        turned into NED by the linearised conversion).
    velocity
        Measured velocities over ground ``[v_north, v_east]`` (m/s), shape ``(k, 2)``; NaN where
        the sensor measures none (radar).
    velocity_cov
        Their noise covariance (m^2/s^2), shape ``(k, 2, 2)``; NaN where there is no velocity.
    length
        Hull lengths (m) the sensor reports (AIS static data), shape ``(k,)``; NaN where unknown.
    scanned
        The sensor looked at its whole coverage at this sample (a radar scan, the ground truth):
        a vessel in coverage that is not among the measurements was missed.  ``False`` for a
        sensor whose reports arrive on their own schedule (AIS): an absent report is no miss.
    """

    t: float
    labels: tuple[str, ...]
    time: Array
    position: Array
    position_cov: Array
    velocity: Array
    velocity_cov: Array
    length: Array
    scanned: bool = False

    @classmethod
    def empty(cls, t: float, scanned: bool = False) -> Measurements:
        """Nothing measured at ``t``."""
        z2, z22 = np.zeros((0, 2)), np.zeros((0, 2, 2))
        return cls(float(t), (), np.zeros(0), z2, z22, z2.copy(), z22.copy(), np.zeros(0), scanned)

    @classmethod
    def of(
        cls,
        t: float,
        labels: Sequence[str],
        time: Sequence[float] | Array,
        position: Array,
        position_cov: Array,
        velocity: Array | None = None,
        velocity_cov: Array | None = None,
        length: Array | None = None,
        scanned: bool = False,
    ) -> Measurements:
        """Measurements from arrays; a missing velocity, velocity covariance or length is NaN."""
        k = len(labels)
        return cls(
            float(t),
            tuple(labels),
            np.asarray(time, dtype=float).reshape(k),
            np.asarray(position, dtype=float).reshape(k, 2),
            np.asarray(position_cov, dtype=float).reshape(k, 2, 2),
            _nan((k, 2)) if velocity is None else np.asarray(velocity, dtype=float).reshape(k, 2),
            _nan((k, 2, 2)) if velocity_cov is None else np.asarray(velocity_cov, dtype=float).reshape(k, 2, 2),
            _nan((k,)) if length is None else np.asarray(length, dtype=float).reshape(k),
            scanned,
        )

    def __len__(self) -> int:
        return len(self.labels)


@dataclass(frozen=True)
class Tracks(Obstacles):
    """The tracks a tracker holds at one instant, as the policy sees them: an :class:`usvlab.Obstacles`.

    ``names`` are the track ids (a labelled track keeps the vessel's label, e.g. its AIS name; an
    unlabelled one is ``T<n>``), ``position`` and ``velocity`` the estimates at the instant,
    ``length`` the hull lengths (reported or assumed).  A policy that ignores uncertainty reads
    them as obstacles; one that does not reads the covariances (``getattr(obstacles,
    "position_cov", None)``: plain :class:`usvlab.Obstacles` carry none).

    Attributes
    ----------
    position_cov
        Covariance of each position estimate (m^2), shape ``(m, 2, 2)``.
    velocity_cov
        Covariance of each velocity estimate (m^2/s^2), shape ``(m, 2, 2)``.
    """

    position_cov: Array = field(default_factory=lambda: np.zeros((0, 2, 2)))
    velocity_cov: Array = field(default_factory=lambda: np.zeros((0, 2, 2)))

    @classmethod
    def none(cls) -> Tracks:
        """No track at all."""
        return cls((), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros(0), np.zeros((0, 2, 2)), np.zeros((0, 2, 2)))


class Sensor(Component):
    """What the own ship measures of the other vessels (``components.sensor``).

    Per run: :meth:`reset` once, then :meth:`measure` at every sample, ``t`` increasing by the
    run's ``dt``.  A sensor whose every measurement is a complete, labelled state (a position and
    a velocity, a label) sets :attr:`gives_states`; a tracker that needs such states
    (:attr:`Tracker.needs_states`) is refused with any other sensor when a scenario is loaded.
    """

    family: ClassVar[str] = "sensor"
    #: Every measurement is labelled and carries a velocity (a complete state of a known vessel).
    gives_states: ClassVar[bool] = True

    def reset(self, names: Sequence[str], rng: np.random.Generator, dt: float) -> None:
        """Start a run at ``t = 0``.

        Parameters
        ----------
        names
            The names of the vessels of the traffic, in the order of the truth's rows (what an
            identity-labelled sensor labels them by).
        rng
            The sensor's own generator (seeded from the run's seed): every random draw comes from it.
        dt
            The run's sampling period (s).
        """

    @abstractmethod
    def measure(self, t: float, own_eta: Array, own_nu: Array, truth: Obstacles) -> Measurements:
        """What is measured at ``t`` (s) from the own ship at ``own_eta``, ``own_nu`` (shape ``(3,)``) of the true
        traffic ``truth`` (read-only)."""


class Tracker(Component):
    """From the measurements to the tracks the avoidance policy sees (``components.tracker``).

    Per run: :meth:`reset` once, then :meth:`update` at every sample with that sample's
    measurements (possibly none), ``t`` increasing.  It returns the tracks at ``t`` (extrapolated
    to ``t`` from measurements valid earlier).
    """

    family: ClassVar[str] = "tracker"
    #: The tracker passes states through and cannot associate unlabelled detections or estimate
    #: velocities: a scenario pairing it with a sensor that does not give states is refused.
    needs_states: ClassVar[bool] = False

    def reset(self, rng: np.random.Generator, dt: float) -> None:
        """Start a run at ``t = 0`` with no track; ``rng`` for any random choice, ``dt`` the sampling period (s)."""

    @abstractmethod
    def update(self, t: float, measurements: Measurements, own_eta: Array, own_nu: Array) -> Tracks:
        """The tracks at ``t`` (s) after taking in ``measurements`` (read-only); the own ship's state ``(3,)``
        for trackers that work relative to it."""
