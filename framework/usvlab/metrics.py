"""Scalar metrics of one run, computed from its trajectory table.

Definitions (all in SI units, angles in rad unless the name says otherwise):

``min_distance``
    Smallest centre-to-centre distance to any obstacle over the run (m);
    ``min_distance_by_obstacle`` gives it per obstacle, ``time_of_min_distance``
    when the overall minimum occurred.
``safety_violated``
    ``min_distance < evaluation.d_min`` (eq. 2).
``collided``
    Some distance fell below the sum of the hull radii, half of each vessel's
    length.
``reached_goal`` / ``time_to_goal``
    The guidance reported the last waypoint's acceptance circle reached, and when.
``max_cross_track_error``
    ``max |e|`` over the run (m).
``path_length``
    Distance sailed (m).
``course_alterations``
    Number of distinct commanded course changes while avoiding (in a mode the
    policy does not declare passive: the trajectory's ``avoiding`` column), the
    change at the onset of avoidance included.  A step *changes* the command when ``|wrap(psi_d[k] -
    psi_d[k-1])|`` exceeds ``evaluation.alteration_tolerance_deg``;
    consecutive changing steps turning the same way form one alteration (a
    continuous sweep, as a circle-following law produces, is one alteration;
    a reversal starts a new one).  Its size is the net change over its steps.
``small_alterations``
    Those alterations smaller than ``evaluation.small_alteration_deg``:
    changes not "readily apparent" in the sense of COLREG rule 8.
``course_total_variation``
    ``sum |wrap(psi[k+1] - psi[k])|`` of the actual heading over the run (rad).
``avoidance_onset_time`` / ``time_in_avoidance``
    First time in an avoidance mode (``None`` if never) and total time in one (s).
``final_cross_track_error``
    ``|e|`` at the end of the run (m).
``max_cross_track_error_after_avoidance``
    ``max |e|`` after the last step in an avoidance mode (m; ``None`` if the
    policy never avoided or the run ended while avoiding).
``path_recovery_time``
    Time from the last avoidance step until ``|e|`` stays below
    ``evaluation.xte_settle_threshold`` for the rest of the run (s; ``None``
    if it never settles or never avoided).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict

from .config import Scenario
from .engine import obstacle_column
from .kinematics import wrap_angle


class Metrics(BaseModel):
    """The metrics written to ``metrics.json`` (see the module docstring for definitions)."""

    model_config = ConfigDict(extra="forbid")

    scenario: str
    avoidance: str
    status: str = "ok"
    min_distance: float | None
    min_distance_by_obstacle: dict[str, float]
    time_of_min_distance: float | None
    d_min: float
    safety_violated: bool
    collided: bool
    reached_goal: bool
    time_to_goal: float | None
    max_cross_track_error: float
    final_cross_track_error: float
    path_length: float
    course_alterations: int
    small_alterations: int
    course_total_variation: float
    avoidance_onset_time: float | None
    time_in_avoidance: float
    max_cross_track_error_after_avoidance: float | None
    path_recovery_time: float | None
    sim_time: float
    wall_time: float


def _opt(x: Any) -> float | None:
    return None if x is None or (isinstance(x, float) and math.isnan(x)) else float(x)


def course_alterations(psi_d: np.ndarray, avoiding: np.ndarray, tolerance: float) -> np.ndarray:
    """Sizes (rad) of the distinct commanded course alterations while avoiding (see the module docstring)."""
    if len(psi_d) < 2:
        return np.zeros(0)
    d = wrap_angle(np.diff(psi_d))
    changing = avoiding[1:] & (np.abs(d) > tolerance)
    sizes: list[float] = []
    run, sign = 0.0, 0.0
    for dk, ch in zip(d, changing):
        s = math.copysign(1.0, dk)
        if ch and run != 0.0 and s == sign:
            run += dk
            continue
        if run != 0.0:
            sizes.append(abs(run))
        run, sign = (dk, s) if ch else (0.0, 0.0)
    if run != 0.0:
        sizes.append(abs(run))
    return np.asarray(sizes)


def compute_metrics(scenario: Scenario, df: pd.DataFrame, wall_time: float) -> Metrics:
    """Metrics of a run from its trajectory table ``df`` (layout of :mod:`usvlab.engine`)."""
    ev = scenario.evaluation
    t = df["t"].to_numpy()
    dt = scenario.dt
    by_obstacle: dict[str, float] = {}
    collided = False
    min_d, t_min = math.inf, None
    for o in scenario.obstacles:
        dist = df[obstacle_column(o.name, "distance")].to_numpy()
        i = int(np.argmin(dist))
        by_obstacle[o.name] = float(dist[i])
        if dist[i] < min_d:
            min_d, t_min = float(dist[i]), float(t[i])
        collided |= bool(np.any(dist < 0.5 * (scenario.own_ship.length + o.length)))
    has_obs = bool(scenario.obstacles)

    goal = df["goal_reached"].to_numpy()
    reached = bool(goal.any())
    xte = np.abs(df["cross_track_error"].to_numpy())
    xy = df[["x", "y"]].to_numpy()
    path_length = float(np.sum(np.hypot(*np.diff(xy, axis=0).T))) if len(xy) > 1 else 0.0

    avoiding = df["avoiding"].to_numpy(dtype=bool)
    sizes = course_alterations(df["psi_d"].to_numpy(), avoiding, math.radians(ev.alteration_tolerance_deg))
    small = sizes < math.radians(ev.small_alteration_deg)
    tv = float(np.sum(np.abs(wrap_angle(np.diff(df["psi"].to_numpy()))))) if len(df) > 1 else 0.0

    onset = float(t[np.argmax(avoiding)]) if avoiding.any() else None
    after_max = recovery = None
    if avoiding.any():
        last = int(len(avoiding) - 1 - np.argmax(avoiding[::-1]))
        if last < len(df) - 1:
            tail = xte[last + 1 :]
            after_max = float(tail.max())
            above = np.nonzero(tail >= ev.xte_settle_threshold)[0]
            if len(above) == 0:
                recovery = 0.0
            elif above[-1] < len(tail) - 1:
                recovery = float(t[last + 1 + above[-1] + 1] - t[last])
    return Metrics(
        scenario=scenario.name,
        avoidance=scenario.components.avoidance.kind,
        min_distance=min_d if has_obs else None,
        min_distance_by_obstacle=by_obstacle,
        time_of_min_distance=t_min,
        d_min=ev.d_min,
        safety_violated=bool(has_obs and min_d < ev.d_min),
        collided=collided,
        reached_goal=reached,
        time_to_goal=float(t[np.argmax(goal)]) if reached else None,
        max_cross_track_error=float(xte.max()),
        final_cross_track_error=float(xte[-1]),
        path_length=path_length,
        course_alterations=len(sizes),
        small_alterations=int(small.sum()),
        course_total_variation=tv,
        avoidance_onset_time=onset,
        time_in_avoidance=float(avoiding.sum() * dt),
        max_cross_track_error_after_avoidance=_opt(after_max),
        path_recovery_time=_opt(recovery),
        sim_time=float(t[-1]),
        wall_time=float(wall_time),
    )
