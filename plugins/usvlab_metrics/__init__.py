"""Built-in metrics of usvlab: the run's core figures, the closest approach at the onset of
avoidance, efficiency against the run without obstacles, control effort, a COLREG
compliance evaluation (:mod:`usvlab_metrics.colregs`), and the world's (grounding, land, drift)."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from usvlab import hookimpl
from usvlab.contract.extensions import Metric, MetricValue, RunRecord

from .colregs import ColregCompliance


class CoreMetrics(Metric):
    """Safety, path following, alterations and encounters of one run (``metrics.json``'s fields)."""

    kind = "core"
    columns: ClassVar[dict[str, str]] = {
        "min_distance": "closest distance to any obstacle, m",
        "min_distance_by_obstacle": "closest distance per obstacle, m (JSON)",
        "time_of_min_distance": "when the closest distance occurred, s",
        "d_min": "the safety distance the run was evaluated with, m",
        "safety_violated": "min_distance below d_min",
        "collided": "hulls touched (distance below the half-lengths' sum)",
        "reached_goal": "the last waypoint was reached",
        "time_to_goal": "time the goal was reached, s",
        "max_cross_track_error": "max |cross-track error|, m",
        "final_cross_track_error": "|cross-track error| at the end, m",
        "path_length": "distance sailed, m",
        "course_alterations": "distinct commanded course alterations while avoiding",
        "small_alterations": "alterations below evaluation.small_alteration_deg",
        "course_total_variation": "sum of |heading changes| over the run, rad",
        "avoidance_onset_time": "first time in an avoidance mode, s",
        "time_in_avoidance": "time in an avoidance mode, s",
        "max_cross_track_error_after_avoidance": "max |cross-track error| after the last avoiding step, m",
        "path_recovery_time": "from the last avoiding step until the cross-track error settles, s",
        "searches": "decisions that came from a full search",
        "mode_switches": "steps at which the policy's mode changed",
        "command_reversals": "sign changes of the commanded heading rate per minute",
        "command_chatter": "commands that returned to their value of two steps before",
        "encounters": "per obstacle: encounter type and own role at the first risk (JSON)",
        "sim_time": "simulated time, s",
    }
    # the types of every field of usvlab.Metrics this metric returns (all are columns)
    column_types: ClassVar[dict[str, str]] = {
        "min_distance_by_obstacle": "json",
        "encounters": "json",
        "safety_violated": "bool",
        "collided": "bool",
        "reached_goal": "bool",
        **dict.fromkeys(("course_alterations", "small_alterations", "searches", "mode_switches", "command_chatter"), "int"),
    }

    def compute(self, run: RunRecord) -> dict[str, MetricValue]:
        from usvlab.contract.trajectory import compute_metrics

        m = compute_metrics(run.scenario, run.trajectory, run.wall_time).model_dump(mode="json")
        for key in ("scenario", "avoidance", "status", "wall_time", "compiled_step"):  # the row's wall_time is the batch's
            m.pop(key)
        return m


def _first_risk_cpa(run: RunRecord, k: int) -> tuple[float | None, float | None, float | None]:
    """TCPA, DCPA and range at row ``k`` of the obstacle with the smallest DCPA ahead (present velocities)."""
    from usvlab.contract.cpa import cpa
    from usvlab.contract.kinematics import course_velocity, ned_velocity
    from usvlab.contract.trajectory import obstacle_column

    df = run.trajectory
    row = df.iloc[k]
    eta = np.array([[row["x"], row["y"], row["psi"]]])
    v_a = ned_velocity(eta, np.array([[row["u"], row["v"], row["r"]]]))
    best: tuple[float | None, float | None, float | None] = (None, None, None)
    for o in run.scenario.obstacles:
        col = lambda f, n=o.name: float(row[obstacle_column(n, f)])  # noqa: E731
        p_b = np.array([[col("x"), col("y")]])
        v_b = course_velocity(np.array([col("speed")]), np.array([col("course")]))
        t, d = cpa(eta[:, :2], v_a, p_b, v_b)
        tcpa, dcpa = float(t[0]), float(d[0])
        if tcpa >= 0.0 and (best[1] is None or dcpa < best[1]):
            best = (tcpa, dcpa, col("distance"))
    return best


class OnsetCPA(Metric):
    """Closest approach predicted at the onset of avoidance: how much warning the policy took."""

    kind = "cpa_at_onset"
    columns: ClassVar[dict[str, str]] = {
        "onset_tcpa": "TCPA at the first avoiding step, of the obstacle with the smallest DCPA ahead, s",
        "onset_dcpa": "DCPA at the first avoiding step (present velocities), m",
        "onset_range": "range to that obstacle at the first avoiding step, m",
    }

    def compute(self, run: RunRecord) -> dict[str, MetricValue]:
        avoiding = run.trajectory["avoiding"].to_numpy(dtype=bool)
        if not avoiding.any() or not run.scenario.obstacles:
            return dict.fromkeys(self.columns)
        tcpa, dcpa, rng = _first_risk_cpa(run, int(np.argmax(avoiding)))
        return {"onset_tcpa": tcpa, "onset_dcpa": dcpa, "onset_range": rng}


def _to_goal(df: Any) -> tuple[float | None, float]:
    """Time the goal was reached (``None`` if never) and the path length sailed until then (or in all)."""
    goal = df["goal_reached"].to_numpy(dtype=bool)
    xy = df[["x", "y"]].to_numpy()
    end = int(np.argmax(goal)) + 1 if goal.any() else len(df)
    length = float(np.sum(np.hypot(*np.diff(xy[:end], axis=0).T))) if end > 1 else 0.0
    return (float(df["t"].iloc[end - 1]) if goal.any() else None), length


class Efficiency(Metric):
    """Time lost and extra distance sailed, against the same scenario without obstacles or avoidance."""

    kind = "efficiency"
    columns: ClassVar[dict[str, str]] = {
        "time_lost": "time to the goal minus that of the run without obstacles, s (None unless both reach it)",
        "extra_path_length": "path to the goal minus that of the run without obstacles, m",
        "path_ratio": "path to the goal over that of the run without obstacles",
    }

    def compute(self, run: RunRecord) -> dict[str, MetricValue]:
        t_run, l_run = _to_goal(run.trajectory)
        t_ref, l_ref = _to_goal(run.baseline())
        if t_run is None or t_ref is None:
            return dict.fromkeys(self.columns)
        return {
            "time_lost": t_run - t_ref,
            "extra_path_length": l_run - l_ref,
            "path_ratio": l_run / l_ref if l_ref > 0 else None,
        }


class ControlEffort(Metric):
    """Integrals of the absolute surge force and yaw moment over the run."""

    kind = "control_effort"
    columns: ClassVar[dict[str, str]] = {
        "effort_surge": "integral of |tau_u| over time, N s",
        "effort_yaw": "integral of |tau_r| over time, N m s",
    }

    def compute(self, run: RunRecord) -> dict[str, MetricValue]:
        dt = run.scenario.dt
        df = run.trajectory
        return {
            "effort_surge": float(np.abs(df["tau_u"].to_numpy()).sum() * dt),
            "effort_yaw": float(np.abs(df["tau_r"].to_numpy()).sum() * dt),
        }


class InitialGeometry(Metric):
    """The encounter as it starts: per target, the geometry a generator draws (type, range, bearing,
    TCPA, DCPA, speed ratio), read from the first row of the run, so outcomes can be analysed against
    initial conditions (``usvlab report`` plots them).

    The *primary* target, whose figures fill the scalar columns, is the one with the smallest DCPA
    among those approaching (TCPA >= 0), else the nearest.
    """

    kind = "initial_geometry"
    columns: ClassVar[dict[str, str]] = {
        "initial_encounter": "encounter types of the targets at t = 0, '+'-joined and sorted",
        "initial_range": "range to the primary target at t = 0, m",
        "initial_bearing_deg": "relative bearing of the primary target at t = 0, deg clockwise from the bow, [0, 360)",
        "initial_tcpa": "TCPA of the primary target at t = 0 (present velocities), s",
        "initial_dcpa": "DCPA of the primary target at t = 0, m",
        "initial_speed_ratio": "speed of the primary target over the own ship's at t = 0",
        "initial_geometry": "per target at t = 0: type, range, bearing_deg, tcpa, dcpa, speed_ratio (JSON)",
    }
    column_types: ClassVar[dict[str, str]] = {"initial_encounter": "text", "initial_geometry": "json"}

    def compute(self, run: RunRecord) -> dict[str, MetricValue]:
        from usvlab.contract.colregs import Encounter, classify
        from usvlab.contract.cpa import cpa
        from usvlab.contract.kinematics import course_velocity, ned_velocity, relative_bearing
        from usvlab.contract.trajectory import obstacle_column

        if not run.scenario.obstacles:
            return dict.fromkeys(self.columns)
        row = run.trajectory.iloc[0]
        eta = np.array([row["x"], row["y"], row["psi"]], dtype=float)
        v_a = ned_velocity(eta[None, :], np.array([[row["u"], row["v"], row["r"]]], dtype=float))[0]
        own_speed = float(np.hypot(*v_a))
        per: dict[str, dict[str, Any]] = {}
        for o in run.scenario.obstacles:
            col = lambda f, n=o.name: float(row[obstacle_column(n, f)])  # noqa: E731
            if math.isnan(col("x")):
                continue  # a recorded vessel not present at the start
            p_b = np.array([col("x"), col("y")])
            course = col("course")
            v_b = course_velocity(np.array([col("speed")]), np.array([course]))[0]
            t, d = cpa(eta[None, :2], v_a[None, :], p_b[None, :], v_b[None, :])
            code = int(classify(eta[:2], float(eta[2]), v_a, p_b[None, :], np.array([course]), v_b[None, :])[0])
            per[o.name] = {
                "type": Encounter(code).label,
                "range": float(np.hypot(*(p_b - eta[:2]))),
                "bearing_deg": float(np.degrees(np.atleast_1d(relative_bearing(eta[:2], float(eta[2]), p_b[None, :]))[0])),
                "tcpa": float(t[0]),
                "dcpa": float(d[0]),
                "speed_ratio": col("speed") / own_speed if own_speed > 0 else None,
            }
        ahead = {n: g for n, g in per.items() if g["tcpa"] >= 0.0}
        primary = min(ahead.values(), key=lambda g: g["dcpa"]) if ahead else min(per.values(), key=lambda g: g["range"])
        return {
            "initial_encounter": "+".join(sorted(g["type"] for g in per.values())),
            "initial_range": primary["range"],
            "initial_bearing_deg": primary["bearing_deg"],
            "initial_tcpa": primary["tcpa"],
            "initial_dcpa": primary["dcpa"],
            "initial_speed_ratio": primary["speed_ratio"],
            "initial_geometry": per,
        }


class WorldMetrics(Metric):
    """Land and the sea: grounding and the clearance from static obstacles, the current and the drift of the run.

    ``grounded`` is read from the trajectory's ``land_distance`` (the distance from the own ship's
    position to the nearest static obstacle, recorded when the scenario has any): the hull, a
    circle of half the ship's length as for collisions, touched land, which ends the run.
    ``max_drift_angle`` is the largest ``|cog - psi|`` while under way (faster than 0.5 m/s over
    ground): crab angle plus sideslip.
    """

    kind = "world"
    columns: ClassVar[dict[str, str]] = {
        "grounded": "the own hull touched a static obstacle (the run ended there)",
        "min_distance_to_land": "closest distance from the own position to a static obstacle, m (None: no land)",
        "mean_current_speed": "mean speed of the current at the own ship, m/s (0 in still water)",
        "max_drift_angle": "largest |course over ground - heading| under way, deg",
    }
    column_types: ClassVar[dict[str, str]] = {"grounded": "bool"}

    def compute(self, run: RunRecord) -> dict[str, MetricValue]:
        df = run.trajectory
        grounded, land = False, None
        if "land_distance" in df.columns and len(df):
            d = df["land_distance"].to_numpy(dtype=float)
            land = float(d.min())
            grounded = bool(land < 0.5 * run.scenario.own_ship.length)
        current = 0.0
        if "current_north" in df.columns and len(df):
            current = float(np.hypot(df["current_north"].to_numpy(), df["current_east"].to_numpy()).mean())
        drift = 0.0
        if "cog" in df.columns and len(df):
            moving = df["sog"].to_numpy() > 0.5
            if moving.any():
                diff = np.angle(np.exp(1j * (df["cog"].to_numpy()[moving] - df["psi"].to_numpy()[moving])))
                drift = float(np.degrees(np.abs(diff).max()))
        return {"grounded": grounded, "min_distance_to_land": land, "mean_current_speed": current, "max_drift_angle": drift}


BUILTIN_METRICS = (CoreMetrics, OnsetCPA, Efficiency, ControlEffort, ColregCompliance, InitialGeometry, WorldMetrics)


@hookimpl
def usvlab_register_metrics(register: Callable[[type[Metric]], None]) -> None:
    for cls in BUILTIN_METRICS:
        register(cls)


__all__ = ["BUILTIN_METRICS", "ColregCompliance", "ControlEffort", "CoreMetrics", "Efficiency", "OnsetCPA", "WorldMetrics"]
