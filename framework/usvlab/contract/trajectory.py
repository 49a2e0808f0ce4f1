"""The trajectory table's layout and the scalar metrics of one run computed from it.

The engine records one row per sampling period (own ship columns, ``obs.<name>.<field>`` per
obstacle, :func:`obstacle_column`); every function here reads only that table and the scenario,
so metric plugins and reports use them on stored runs as well as on fresh ones.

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
``searches``
    Number of decisions that came from a full search (the trajectory's ``searched`` column).
``mode_switches``
    Number of steps at which the policy's mode differs from the step before.
``command_reversals``
    Sign changes of the commanded heading rate per minute of simulated time (steps whose
    change of ``psi_d`` is within ``evaluation.alteration_tolerance_deg`` are skipped): a
    measure of chatter.
``command_chatter``
    Steps at which the commanded heading or speed returns, one step later, to the value it
    had one step before (``A, B, A`` at the sampling rate).
``encounters``
    Per obstacle, the encounter type and the own ship's role (``give_way``, ``stand_on``,
    ``overtaking``, ``overtaken``) at the first step with a collision risk by eq. (5) on the
    present velocities (``evaluation.t_max``, ``evaluation.d_min``), or at the start if there
    never is one; ``at`` is that time (s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pandas as pd
from pydantic import BaseModel, ConfigDict, Field

from .colregs import Encounter, classify, role_of
from .cpa import collision_risk, cpa
from .kinematics import course_velocity, ned_velocity, wrap_angle

if TYPE_CHECKING:  # pragma: no cover
    from ..sim.config import Scenario


def obstacle_column(name: str, field: str) -> str:
    """Column of obstacle ``name``'s ``field`` in the trajectory table: ``obs.<name>.<field>``."""
    return f"obs.{name}.{field}"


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
    searches: int = 0
    mode_switches: int = 0
    command_reversals: float = 0.0
    command_chatter: int = 0
    encounters: dict[str, dict[str, Any]] = Field(default_factory=dict)
    sim_time: float
    wall_time: float
    #: whether the own ship stepped through a plugin's compiled step (``None``: not known, a table read back)
    compiled_step: bool | None = None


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


def chatter(values: np.ndarray) -> int:
    """Steps ``k`` with ``values[k] != values[k-1]`` and ``values[k+1] == values[k-1]`` (an ``A, B, A`` pattern)."""
    if len(values) < 3:
        return 0
    a, b, c = values[:-2], values[1:-1], values[2:]
    return int(np.count_nonzero((b != a) & (c == a)))


@dataclass(frozen=True)
class EncounterGeometry:
    """The own ship and one obstacle over a run (arrays of one row per step).

    The CPA of the present velocities per step (eq. (4)), the collision risk by eq. (5) with
    ``evaluation.t_max`` and ``evaluation.d_min``, the first step at risk ``k0`` (0 if never),
    and the encounter type and own role classified at ``k0``.
    """

    t: np.ndarray
    eta: np.ndarray
    v_own: np.ndarray
    p_b: np.ndarray
    course_b: np.ndarray
    distance: np.ndarray
    tcpa: np.ndarray
    dcpa: np.ndarray
    risk: np.ndarray
    k0: int
    kind: str
    role: str


def encounter_geometry(scenario: Scenario, df: pd.DataFrame, name: str) -> EncounterGeometry:
    """The :class:`EncounterGeometry` of obstacle ``name`` in the trajectory table ``df``."""

    ev = scenario.evaluation
    eta = df[["x", "y", "psi"]].to_numpy()
    v_own = ned_velocity(eta, df[["u", "v", "r"]].to_numpy())
    p_b = df[[obstacle_column(name, "x"), obstacle_column(name, "y")]].to_numpy()
    course = df[obstacle_column(name, "course")].to_numpy()
    v_b = course_velocity(df[obstacle_column(name, "speed")].to_numpy(), course)
    t_cpa, d_cpa = cpa(eta[:, :2], v_own, p_b, v_b)
    risk = np.asarray(collision_risk(t_cpa, d_cpa, ev.t_max, ev.d_min))  # False while the vessel is absent (NaN)
    present = ~np.isnan(p_b[:, 0])
    k = int(np.argmax(risk)) if risk.any() else int(np.argmax(present))  # never at risk: classified when first seen
    code = int(classify(eta[k, :2], float(eta[k, 2]), v_own[k], p_b[k : k + 1], course[k : k + 1], v_b[k : k + 1])[0])
    return EncounterGeometry(
        df["t"].to_numpy(),
        eta,
        v_own,
        p_b,
        course,
        df[obstacle_column(name, "distance")].to_numpy(),
        t_cpa,
        d_cpa,
        risk,
        k,
        Encounter(code).label,
        role_of(code).value,
    )


def encounters(scenario: Scenario, df: pd.DataFrame) -> dict[str, dict[str, Any]]:
    """Encounter type and own role per obstacle at its first collision risk (see the module docstring)."""
    out: dict[str, dict[str, Any]] = {}
    for o in scenario.obstacles:
        if df[obstacle_column(o.name, "distance")].isna().all():
            continue  # a recorded vessel never present during the run
        g = encounter_geometry(scenario, df, o.name)
        out[o.name] = {"type": g.kind, "role": g.role, "at": float(g.t[g.k0])}
    return out


def compute_metrics(scenario: Scenario, df: pd.DataFrame, wall_time: float, compiled_step: bool | None = None) -> Metrics:
    """Metrics of a run from its trajectory table ``df`` (layout of :mod:`usvlab.sim.engine`)."""
    # long: one pass over the trajectory gives every field of Metrics, block by block as the module docstring defines them
    ev = scenario.evaluation
    t = df["t"].to_numpy()
    dt = scenario.dt
    by_obstacle: dict[str, float] = {}
    collided = False
    min_d, t_min = math.inf, None
    for o in scenario.obstacles:
        dist = df[obstacle_column(o.name, "distance")].to_numpy()
        if np.isnan(dist).all():
            continue  # a recorded vessel never present during the run (NaN while absent)
        i = int(np.nanargmin(dist))
        by_obstacle[o.name] = float(dist[i])
        if dist[i] < min_d:
            min_d, t_min = float(dist[i]), float(t[i])
        collided |= bool(np.any(dist < 0.5 * (scenario.own_ship.length + o.length)))
    has_obs = bool(by_obstacle)

    goal = df["goal_reached"].to_numpy()
    reached = bool(goal.any())
    xte = np.abs(df["cross_track_error"].to_numpy())
    xy = df[["x", "y"]].to_numpy()
    path_length = float(np.sum(np.hypot(*np.diff(xy, axis=0).T))) if len(xy) > 1 else 0.0

    avoiding = df["avoiding"].to_numpy(dtype=bool)
    # the command before the first step is the guidance's, so an avoidance from t = 0 has its onset counted
    psi_cmd = np.concatenate([df["guidance_psi_d"].to_numpy()[:1], df["psi_d"].to_numpy()])
    sizes = course_alterations(psi_cmd, np.concatenate([[False], avoiding]), math.radians(ev.alteration_tolerance_deg))
    small = sizes < math.radians(ev.small_alteration_deg) - 1e-9  # an alteration of exactly the threshold is not small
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
    d_psi = wrap_angle(np.diff(df["psi_d"].to_numpy()))
    moving = d_psi[np.abs(d_psi) > math.radians(ev.alteration_tolerance_deg)]
    reversals = int(np.count_nonzero(np.diff(np.sign(moving)) != 0)) if len(moving) > 1 else 0
    minutes = max(float(t[-1] - t[0]), dt) / 60.0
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
        searches=int(df["searched"].sum()) if "searched" in df else 0,
        mode_switches=int((df["mode"].astype(str).to_numpy()[1:] != df["mode"].astype(str).to_numpy()[:-1]).sum()),
        command_reversals=reversals / minutes,
        command_chatter=chatter(df["psi_d"].to_numpy()) + chatter(df["u_d"].to_numpy()),
        encounters=encounters(scenario, df),
        sim_time=float(t[-1]),
        wall_time=float(wall_time),
        compiled_step=compiled_step,
    )
