"""Sensors and trackers: what the own ship knows of the other vessels (the families ``sensor`` and ``tracker``).

Registered kinds (``docs/sensing.md`` gives the models, their sources and their parameters):

* sensor ``ground_truth`` (:class:`~usvlab_sensing.truth.GroundTruth`, the default): the true states, every sample;
* sensor ``ais`` (:class:`~usvlab_sensing.ais.AIS`): position reports labelled by the vessel's name at the
  reporting intervals of ITU-R M.1371 (class A or B), with position, SOG and COG noise, latency and dropouts;
* sensor ``radar`` (:class:`~usvlab_sensing.radar.Radar`): unlabelled range and bearing detections once per scan,
  with noise, a detection probability, a maximum range and optional clutter;
* tracker ``none`` (:class:`~usvlab_sensing.truth.PassThrough`, the default): the last report of each labelled
  vessel, dead-reckoned to the present (the truth itself for ``ground_truth``);
* tracker ``kalman`` (:class:`~usvlab_sensing.kalman.KalmanTracker`): a constant-velocity Kalman filter per track
  (filterpy), gated nearest-neighbour association, M-of-N initiation, deletion after missed scans.
"""

from __future__ import annotations

from collections.abc import Callable

import usvlab
from usvlab.contract.sensing import Sensor, Tracker

from .ais import AIS, report_interval
from .kalman import KalmanTracker
from .radar import Radar
from .truth import GroundTruth, PassThrough

__all__ = ["AIS", "GroundTruth", "KalmanTracker", "PassThrough", "Radar", "report_interval"]


@usvlab.hookimpl
def usvlab_register_sensors(register: Callable[[type[Sensor]], None]) -> None:
    """Register ``ground_truth``, ``ais`` and ``radar``."""
    for cls in (GroundTruth, AIS, Radar):
        register(cls)


@usvlab.hookimpl
def usvlab_register_trackers(register: Callable[[type[Tracker]], None]) -> None:
    """Register ``none`` and ``kalman``."""
    for cls in (PassThrough, KalmanTracker):
        register(cls)
