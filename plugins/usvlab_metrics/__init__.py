"""Built-in metrics of usvlab: the run's core figures, the closest approach at the onset of
avoidance, efficiency against the run without obstacles, control effort, and a COLREG
compliance evaluation (:mod:`usvlab_metrics.colregs`)."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from usvlab import hookimpl
from usvlab.extensions import Metric, MetricValue, RunRecord

from .colregs import ColregCompliance


class CoreMetrics(Metric):
    """Safety, path following, alterations and encounters of one run (``metrics.json``'s fields)."""

    kind = "core"
    columns: ClassVar[dict[str, str]] = {
        "min_distance": "closest distance to any obstacle, m",
        "safety_violated": "min_distance below evaluation.d_min",
        "collided": "hulls touched (distance below the half-lengths' sum)",
        "reached_goal": "the last waypoint was reached",
        "time_to_goal": "time the goal was reached, s",
        "course_alterations": "distinct commanded course alterations while avoiding",
        "small_alterations": "alterations below evaluation.small_alteration_deg",
        "time_in_avoidance": "time in an avoidance mode, s",
        "path_length": "distance sailed, m",
        "max_cross_track_error": "max |cross-track error|, m",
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
        from usvlab.metrics import compute_metrics

        m = compute_metrics(run.scenario, run.trajectory, run.wall_time).model_dump(mode="json")
        for key in ("scenario", "avoidance", "status", "wall_time"):  # the row's wall_time is the batch's
            m.pop(key)
        return m


def _first_risk_cpa(run: RunRecord, k: int) -> tuple[float | None, float | None, float | None]:
    """TCPA, DCPA and range at row ``k`` of the obstacle with the smallest DCPA ahead (present velocities)."""
    from usvlab.cpa import cpa
    from usvlab.engine import obstacle_column
    from usvlab.kinematics import course_velocity, ned_velocity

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


BUILTIN_METRICS = (CoreMetrics, OnsetCPA, Efficiency, ControlEffort, ColregCompliance)


@hookimpl
def usvlab_register_metrics(register: Callable[[type[Metric]], None]) -> None:
    for cls in BUILTIN_METRICS:
        register(cls)


__all__ = ["BUILTIN_METRICS", "ColregCompliance", "ControlEffort", "CoreMetrics", "Efficiency", "OnsetCPA"]
