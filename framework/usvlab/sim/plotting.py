"""Figures of one or several runs of the same scenario (matplotlib, no pyplot state).

Charts follow the conventions of the documentation: east on the horizontal axis, north on the
vertical axis, equal aspect, so a starboard turn looks like a right turn.  A scenario's static
obstacles (land) are filled polygons beneath everything else; they do not widen the chart's
limits (a coastline read from GeoJSON may reach far beyond the vessels).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.collections import PolyCollection
from matplotlib.figure import Figure
from matplotlib.patches import Circle, Polygon

from ..contract.sensing import track_column
from ..contract.storage import atomic_path
from ..contract.trajectory import obstacle_column
from .config import Scenario

Run = tuple[str, pd.DataFrame]
COLORS = ("tab:blue", "tab:red", "tab:green", "tab:purple", "tab:orange", "tab:brown", "tab:pink")
OBSTACLE_STYLES = ("-", "--", ":", "-.")
#: Fill and outline of land (static obstacles); drawn beneath the tracks and the grid.
LAND_FACE, LAND_EDGE, LAND_ZORDER = "#e6dcc0", "#9c8a5e", 0.5


def hull_outline(north: float, east: float, heading: float, length: float) -> np.ndarray:
    """Ship-shaped outline as ``(k, 2)`` chart points ``[east, north]``."""
    f = np.array([0.5, 0.2, -0.5, -0.5, 0.2]) * length
    s = np.array([0.0, 0.17, 0.17, -0.17, -0.17]) * length
    c, si = np.cos(heading), np.sin(heading)
    return np.column_stack([east + f * si + s * c, north + f * c - s * si])


def land_outlines(scenario: Any) -> list[np.ndarray]:
    """The scenario's static obstacles as chart outlines ``(k, 2)`` ``[east, north]`` (none in open water)."""
    specs = getattr(scenario, "static_obstacles", None) or []
    return [np.asarray(s.polygon, dtype=float)[:, ::-1] for s in specs if getattr(s, "polygon", None)]


def draw_land(ax: Axes, scenario: Any) -> PolyCollection | None:
    """Fill the scenario's land into ``ax`` beneath everything else, without changing its limits; ``None`` without land."""
    outlines = land_outlines(scenario)
    if not outlines:
        return None
    land = PolyCollection(
        outlines, closed=True, facecolors=LAND_FACE, edgecolors=LAND_EDGE, linewidths=0.8, zorder=LAND_ZORDER, label="land"
    )
    ax.add_collection(land, autolim=False)
    return land


def _snapshot_times(scenario: Scenario, t_end: float) -> list[float]:
    if scenario.evaluation.snapshot_times:
        return [t for t in scenario.evaluation.snapshot_times if t <= t_end + 1e-9]
    return list(np.linspace(0.0, t_end, 4))


def _row_at(df: pd.DataFrame, t: float) -> pd.Series:
    i = int(np.clip(np.searchsorted(df["t"].to_numpy(), t - 1e-9), 0, len(df) - 1))
    return df.iloc[i]


def save_figure(fig: Figure, path: Path) -> Path:
    """Write ``fig`` as PNG, atomically."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, format="png", dpi=130, bbox_inches="tight")
    return path


def _same_traffic(runs: Sequence[Run], scenario: Scenario) -> bool:
    """True when every run saw the same obstacle motion (non-reactive traffic)."""
    cols = [obstacle_column(o.name, f) for o in scenario.obstacles for f in ("x", "y")]
    n = min(len(df) for _, df in runs)
    ref = runs[0][1][cols].to_numpy()[:n]
    return all(np.allclose(df[cols].to_numpy()[:n], ref, equal_nan=True) for _, df in runs[1:])  # NaN: a vessel absent


def plot_trajectories(runs: Sequence[Run], scenario: Scenario, path: Path, snapshot_times: Sequence[float] | None = None) -> Path:
    """Trajectory chart: planned path, own tracks of every run, obstacle tracks, vessel snapshots with domains.

    When the obstacles react to the own ship their tracks differ between runs
    and are drawn per run, in the run's colour.
    """
    # long: one chart drawn element by element (own track, obstacles, domains, marks, legend, axes)
    fig = Figure(figsize=(7.5, 7.0))
    ax = fig.add_subplot()
    draw_land(ax, scenario)
    wp = np.asarray(scenario.own_ship.waypoints)
    ax.plot(wp[:, 1], wp[:, 0], color="0.6", lw=1, ls="--", marker="s", ms=4, label="planned path")
    longest = max(runs, key=lambda r: r[1]["t"].iloc[-1])[1]
    times = list(snapshot_times) if snapshot_times is not None else _snapshot_times(scenario, float(longest["t"].iloc[-1]))
    d_min = scenario.evaluation.d_min
    shared = _same_traffic(runs, scenario)
    traffic_runs = (
        [("", longest, "0.3")] if shared else [(f" ({lb})", df, COLORS[i % len(COLORS)]) for i, (lb, df) in enumerate(runs)]
    )
    for j, o in enumerate(scenario.obstacles):
        for suffix, df, color in traffic_runs:
            ax.plot(
                df[obstacle_column(o.name, "y")],
                df[obstacle_column(o.name, "x")],
                color=color,
                ls=OBSTACLE_STYLES[(j + 1) % 4] if not shared else OBSTACLE_STYLES[j % 4],
                lw=1,
                label=f"{o.name} track{suffix}",
            )
    for i, (label, df) in enumerate(runs):  # what a sensing layer let each policy see: its tracks, thin and dotted
        ids = [c[len("track.") : -len(".x")] for c in df.columns if c.startswith("track.") and c.endswith(".x")]
        for k, tid in enumerate(ids):
            ax.plot(
                df[track_column(tid, "y")],
                df[track_column(tid, "x")],
                color=COLORS[i % len(COLORS)],
                lw=0.7,
                ls=":",
                alpha=0.8,
                label=f"tracks seen by {label}" if k == 0 else None,
            )
    for i, (label, df) in enumerate(runs):
        color = COLORS[i % len(COLORS)]
        ax.plot(df["y"], df["x"], color=color, lw=1.6, label=f"USV ({label})")
        for t in times:
            if t > df["t"].iloc[-1] + 1e-9:
                continue
            row = _row_at(df, t)
            ax.add_patch(
                Polygon(
                    hull_outline(row.x, row.y, row.psi, scenario.own_ship.length),
                    closed=True,
                    fc=color,
                    ec="k",
                    lw=0.5,
                    alpha=0.8,
                )
            )
    for t in times:
        for _, df, color in traffic_runs:
            if t > df["t"].iloc[-1] + 1e-9:
                continue
            row = _row_at(df, t)
            for o in scenario.obstacles:
                n, e = row[obstacle_column(o.name, "x")], row[obstacle_column(o.name, "y")]
                ax.add_patch(
                    Polygon(
                        hull_outline(n, e, row[obstacle_column(o.name, "course")], o.length),
                        closed=True,
                        fc="0.5",
                        ec=color if not shared else "k",
                        lw=0.8 if not shared else 0.5,
                    )
                )
                ax.add_patch(Circle((e, n), d_min, fill=False, ec=color if not shared else "0.4", ls=":", lw=0.8))
        row = _row_at(longest, t)
        ax.annotate(f"t={t:.0f}s", (row.y, row.x), textcoords="offset points", xytext=(6, -10), fontsize=7, color="0.2")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("east y [m]")
    ax.set_ylabel("north x [m]")
    ax.set_title(f"{scenario.name}: trajectories (dotted circles: d_min = {d_min:g} m around obstacles)", fontsize=9)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, loc="best")
    return save_figure(fig, path)


def plot_distance_and_xte(runs: Sequence[Run], scenario: Scenario, path: Path) -> Path:
    """Distance to each obstacle with the ``d_min`` line, and cross-track error, against time."""
    fig = Figure(figsize=(8, 6.5))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    for i, (label, df) in enumerate(runs):
        color = COLORS[i % len(COLORS)]
        for j, o in enumerate(scenario.obstacles):
            ax1.plot(
                df["t"],
                df[obstacle_column(o.name, "distance")],
                color=color,
                ls=OBSTACLE_STYLES[j % 4],
                label=f"{label}: {o.name}",
            )
        ax2.plot(df["t"], df["cross_track_error"], color=color, label=label)
    ax1.axhline(scenario.evaluation.d_min, color="k", lw=1, ls="--", label=f"d_min = {scenario.evaluation.d_min:g} m")
    ax1.set_ylabel("distance to obstacle [m]")
    ax1.set_ylim(bottom=0)
    ax1.grid(True, alpha=0.3)
    ax1.legend(fontsize=7, ncol=2)
    ax2.axhline(0.0, color="k", lw=0.6)
    ax2.set_ylabel("cross-track error y_e [m]\n(+ = starboard of path)")
    ax2.set_xlabel("t [s]")
    ax2.grid(True, alpha=0.3)
    ax2.legend(fontsize=7)
    ax1.set_title(f"{scenario.name}: distances and cross-track error", fontsize=9)
    return save_figure(fig, path)


def plot_course_and_speed(runs: Sequence[Run], scenario: Scenario, path: Path) -> Path:
    """Heading (actual and commanded) and surge speed against time; shaded where avoiding."""
    fig = Figure(figsize=(8, 6.5))
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    for i, (label, df) in enumerate(runs):
        color = COLORS[i % len(COLORS)]
        t = df["t"].to_numpy()
        ax1.plot(t, np.degrees(df["psi"]), color=color, label=f"{label}: psi")
        ax1.plot(t, np.degrees(df["psi_d"]), color=color, lw=0.8, ls="--", label=f"{label}: psi_d")
        ax2.plot(t, df["u"], color=color, label=f"{label}: u")
        ax2.plot(t, df["u_d"], color=color, lw=0.8, ls="--", label=f"{label}: u_d")
        avoiding = df["avoiding"].to_numpy(dtype=bool)
        if len(runs) == 1 and avoiding.any():
            ax1.fill_between(
                t, 0, 1, where=avoiding, transform=ax1.get_xaxis_transform(), color=color, alpha=0.08, label="avoiding"
            )
    ax1.set_ylabel("heading [deg, clockwise from north]")
    ax1.grid(True, alpha=0.3)
    ax1.legend(fontsize=7, ncol=2)
    ax2.set_ylabel("surge speed [m/s]")
    ax2.set_xlabel("t [s]")
    ax2.grid(True, alpha=0.3)
    ax2.legend(fontsize=7, ncol=2)
    ax1.set_title(f"{scenario.name}: course and speed", fontsize=9)
    return save_figure(fig, path)


def save_run_figures(
    runs: Sequence[Run], scenario: Scenario, out_dir: Path, snapshot_times: Sequence[float] | None = None
) -> list[Path]:
    """The three standard figures of one run (or overlaid runs) into ``out_dir``."""
    out_dir = Path(out_dir)
    return [
        plot_trajectories(runs, scenario, out_dir / "trajectory.png", snapshot_times),
        plot_distance_and_xte(runs, scenario, out_dir / "distance_xte.png"),
        plot_course_and_speed(runs, scenario, out_dir / "course_speed.png"),
    ]
