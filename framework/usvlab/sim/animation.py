"""Watching a run: an animated chart of a stored run (``usvlab animate``, ``usvlab run --animate``).

The chart follows the figures' conventions (:mod:`usvlab.sim.plotting`): east on the horizontal
axis, north on the vertical axis, equal aspect.  It is drawn in *layers*, one function per layer
(:data:`LAYERS`); a layer draws its static part once and returns an update function that moves
its moving artists to another row of the trajectory.  :func:`render_frame` draws one frame with
them (a future Gymnasium ``render()`` can call it on its own figure), and :func:`animate` draws
the static part once and then only redraws the moving artists of each frame (blitting on the Agg
canvas), so a 200 s run at the defaults is a matter of seconds.

Frames sample the trajectory at ``fps`` frames per second of film, ``speed`` seconds of
simulation per second of film: frame ``j`` shows the first row at or after ``t_0 + j * speed /
fps``, and a run whose last row is at ``t_end`` has ``floor((t_end - t_0) * fps / speed) + 1``
frames (:func:`frame_rows`).

GIFs are written with Pillow (matplotlib's own dependency, the library its ``PillowWriter``
wraps: that writer re-renders the whole figure for every frame, so the frames are handed to
Pillow directly); MP4s with imageio and imageio-ffmpeg, the optional extra ``usvlab[animation]``.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

import numpy as np
import pandas as pd
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle, FancyArrowPatch, Polygon

from ..contract.errors import UsvlabError
from ..contract.storage import atomic_path
from ..contract.trajectory import obstacle_column
from .config import Scenario, load_scenario
from .plotting import COLORS, draw_land, hull_outline

if TYPE_CHECKING:  # pragma: no cover
    from PIL.Image import Image

#: Defaults of ``usvlab animate``: frames per second of film, simulated seconds per second of
#: film, seconds of track drawn behind each vessel.
DEFAULT_FPS = 10.0
DEFAULT_SPEED = 10.0
DEFAULT_TRAIL = 30.0
#: The animation's file name in a run folder (``usvlab run --animate``, ``usvlab animate``'s default).
ANIMATION_NAME = "animation.gif"
#: Output formats by suffix.
SUFFIXES = (".gif", ".mp4")
#: Most frames of a GIF: Pillow holds every frame until it writes the file (400 kB each at
#: 640 x 640 pixels); an MP4 is streamed and has no limit.
MAX_GIF_FRAMES = 1500
#: Size of a frame: inches at :data:`DPI` (640 x 640 pixels, a multiple of the 16 pixels video codecs work in).
FIGSIZE = (6.4, 6.4)
DPI = 100
OWN_COLOR = COLORS[0]
#: Columns the animation reads (``obs.<name>.x``, ``.y``, ``.course`` per obstacle besides).
OWN_COLUMNS = ("t", "x", "y", "psi", "psi_d", "mode", "avoiding")
OBSTACLE_FIELDS = ("x", "y", "course")
EXTRA_HINT = "pip install 'usvlab[animation]'"


@dataclass(frozen=True)
class Track:
    """One vessel's motion as arrays over the rows: north, east (m), heading or course (rad)."""

    name: str
    north: np.ndarray
    east: np.ndarray
    heading: np.ndarray
    length: float
    color: str


@dataclass(frozen=True)
class Scene:
    """What the layers draw: the scenario and the trajectory's columns as arrays (read once)."""

    scenario: Scenario
    t: np.ndarray
    own: Track
    obstacles: tuple[Track, ...]
    psi_d: np.ndarray
    mode: np.ndarray
    avoiding: np.ndarray
    trail: float

    @classmethod
    def of(cls, scenario: Scenario, trajectory: pd.DataFrame, trail: float = DEFAULT_TRAIL) -> Scene:
        """Check ``trajectory`` against ``scenario`` and take its columns.

        Raises
        ------
        UsvlabError
            If a column is missing, the table is empty or its times are not increasing, or
            ``trail`` is negative.
        """
        if not (math.isfinite(trail) and trail >= 0.0):
            raise UsvlabError(f"the trail must be a length of time >= 0 s, got {trail:g}")
        names = [o.name for o in scenario.obstacles]
        needed = list(OWN_COLUMNS) + [obstacle_column(n, f) for n in names for f in OBSTACLE_FIELDS]
        missing = [c for c in needed if c not in trajectory.columns]
        if missing:
            raise UsvlabError(f"the trajectory lacks the column(s) {', '.join(missing)} (not a run of this scenario?)")
        if trajectory.empty:
            raise UsvlabError("the trajectory has no rows")
        t = trajectory["t"].to_numpy(dtype=float)
        if not np.isfinite(t).all() or (np.diff(t) <= 0.0).any():
            raise UsvlabError("the trajectory's times are not finite and increasing")

        def col(name: str) -> np.ndarray:
            return trajectory[name].to_numpy(dtype=float)

        own = Track("USV", col("x"), col("y"), col("psi"), scenario.own_ship.length, OWN_COLOR)
        obstacles = tuple(
            Track(
                o.name,
                col(obstacle_column(o.name, "x")),
                col(obstacle_column(o.name, "y")),
                col(obstacle_column(o.name, "course")),
                o.length,
                COLORS[1 + j % (len(COLORS) - 1)],
            )
            for j, o in enumerate(scenario.obstacles)
        )
        mode = trajectory["mode"].astype(str).to_numpy()
        avoiding = trajectory["avoiding"].to_numpy(dtype=bool)
        return cls(scenario, t, own, obstacles, col("psi_d"), mode, avoiding, float(trail))

    @property
    def d_min(self) -> float:
        """The safe distance the run is scored against (``evaluation.d_min``, eq. 2)."""
        return float(self.scenario.evaluation.d_min)

    @property
    def tracks(self) -> tuple[Track, ...]:
        """The own ship's track, then the obstacles'."""
        return (self.own, *self.obstacles)

    def trail_start(self, k: int) -> int:
        """The first row of the trail that ends at row ``k``."""
        return int(np.searchsorted(self.t, self.t[k] - self.trail - 1e-9))


#: A layer's update: move its artists to row ``k`` and return the artists that move.
Update = Callable[[int], Sequence[Artist]]


class Layer(Protocol):
    """One layer of the chart: draws its static part into ``ax``; returns its update, or ``None`` if nothing moves."""

    def __call__(self, ax: Axes, scene: Scene) -> Update | None: ...


def land_layer(ax: Axes, scene: Scene) -> Update | None:
    """The scenario's static obstacles (land) as filled polygons beneath the rest, static (nothing without land)."""
    draw_land(ax, scene.scenario)
    return None


def route_layer(ax: Axes, scene: Scene) -> Update | None:
    """The planned route (the own ship's waypoints), static."""
    wp = np.asarray(scene.scenario.own_ship.waypoints, dtype=float)
    ax.plot(wp[:, 1], wp[:, 0], color="0.6", lw=1, ls="--", marker="s", ms=4, label="planned route")
    return None


def trail_layer(ax: Axes, scene: Scene) -> Update | None:
    """Every vessel's track over the last ``scene.trail`` seconds."""
    lines = [ax.plot([], [], color=tr.color, lw=1.4 if tr is scene.own else 1.0)[0] for tr in scene.tracks]

    def update(k: int) -> Sequence[Artist]:
        i = scene.trail_start(k)
        for line, tr in zip(lines, scene.tracks):
            line.set_data(tr.east[i : k + 1], tr.north[i : k + 1])
        return lines

    return update


def domain_layer(ax: Axes, scene: Scene) -> Update | None:
    """The ``d_min`` circle around the own ship (dashed) and each obstacle's hull-radius circle (half its length)."""
    rings = [Circle((0.0, 0.0), scene.d_min, fill=False, ec=OWN_COLOR, ls="--", lw=0.9)]
    rings += [Circle((0.0, 0.0), tr.length / 2.0, fill=False, ec=tr.color, ls=":", lw=0.9) for tr in scene.obstacles]
    for ring in rings:
        ax.add_patch(ring)
    tracks = scene.tracks

    def update(k: int) -> Sequence[Artist]:
        for ring, tr in zip(rings, tracks):
            ring.set_center((tr.east[k], tr.north[k]))
        return rings

    return update


def hull_layer(ax: Axes, scene: Scene) -> Update | None:
    """Every vessel as a pointed-bow outline of its length: the own ship by heading, obstacles by course over ground."""
    hulls = [Polygon(np.zeros((5, 2)), closed=True, fc=tr.color, ec="k", lw=0.5, alpha=0.9, label=tr.name) for tr in scene.tracks]
    for hull in hulls:
        ax.add_patch(hull)

    def update(k: int) -> Sequence[Artist]:
        for hull, tr in zip(hulls, scene.tracks):
            hull.set_xy(hull_outline(tr.north[k], tr.east[k], tr.heading[k], tr.length))
        return hulls

    return update


def command_layer(ax: Axes, scene: Scene) -> Update | None:
    """The commanded heading ``psi_d`` as an arrow from the own ship while it avoids (hidden otherwise)."""
    reach = max(scene.d_min, 3.0 * scene.own.length)
    arrow = FancyArrowPatch((0.0, 0.0), (0.0, 1.0), arrowstyle="-|>", mutation_scale=10, color="k", lw=1.0)
    ax.add_patch(arrow)
    own = scene.own

    def update(k: int) -> Sequence[Artist]:
        n, e, psi_d = own.north[k], own.east[k], scene.psi_d[k]
        arrow.set_positions((e, n), (e + reach * math.sin(psi_d), n + reach * math.cos(psi_d)))
        arrow.set_visible(bool(scene.avoiding[k]) and math.isfinite(psi_d))
        return [arrow]

    return update


def title_layer(ax: Axes, scene: Scene) -> Update | None:
    """The time, the policy's mode and the closest obstacle in the title."""
    sc = scene.scenario
    head = f"{sc.name} [{sc.component('avoidance').kind}]"
    title = ax.set_title(head, fontsize=9, family="monospace")
    own = scene.own

    def update(k: int) -> Sequence[Artist]:
        text = f"{head}  t = {scene.t[k]:6.1f} s  mode: {scene.mode[k]}"
        near = [(math.hypot(o.north[k] - own.north[k], o.east[k] - own.east[k]), o.name) for o in scene.obstacles]
        near = [(d, name) for d, name in near if math.isfinite(d)]  # a recorded vessel absent at this frame is not there
        if near:
            d, name = min(near)
            text += f"\nclosest: {name} at {d:6.1f} m (d_min {scene.d_min:g} m)"
        title.set_text(text)
        return [title]

    return update


#: The layers in drawing order, land first.  Disturbance (current, wind) arrows, when drawn,
#: become one more function here (a static layer returns ``None``, a moving one its update).
LAYERS: tuple[Layer, ...] = (land_layer, route_layer, trail_layer, domain_layer, hull_layer, command_layer, title_layer)


def _extent(scene: Scene, ratio: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """East and north limits holding every position, the route and the circles around them,
    widened to ``ratio`` (width over height) so that an equal aspect fills the axes."""
    wp = np.asarray(scene.scenario.own_ship.waypoints, dtype=float)
    east = np.concatenate([wp[:, 1], *(tr.east for tr in scene.tracks)])
    north = np.concatenate([wp[:, 0], *(tr.north for tr in scene.tracks)])
    east, north = east[np.isfinite(east)], north[np.isfinite(north)]
    pad = max(scene.d_min, *(tr.length for tr in scene.tracks)) * 1.2
    (e0, e1), (n0, n1) = (east.min() - pad, east.max() + pad), (north.min() - pad, north.max() + pad)
    width, height = max(e1 - e0, (n1 - n0) * ratio), max(n1 - n0, (e1 - e0) / ratio)
    ec, nc = (e0 + e1) / 2.0, (n0 + n1) / 2.0
    return (float(ec - width / 2.0), float(ec + width / 2.0)), (float(nc - height / 2.0), float(nc + height / 2.0))


@dataclass
class ChartView:
    """A chart drawn by :func:`render_frame`: ``update(k)`` moves it to row ``k``."""

    ax: Axes
    scene: Scene
    updates: list[Update]

    def update(self, k: int) -> list[Artist]:
        """Move every moving artist to row ``k`` of the trajectory; return them."""
        if not 0 <= k < len(self.scene.t):
            raise UsvlabError(f"row {k} is outside the trajectory (0 to {len(self.scene.t) - 1})")
        return [a for u in self.updates for a in u(k)]


def render_frame(
    scenario: Scenario,
    trajectory: pd.DataFrame,
    k: int,
    ax: Axes,
    *,
    trail: float = DEFAULT_TRAIL,
    layers: Sequence[Layer] = LAYERS,
) -> ChartView:
    """Draw row ``k`` of ``trajectory`` as a chart into ``ax``: the one drawing function of the animation.

    Every layer of ``layers`` (default :data:`LAYERS`: land, route, trails, domains, hulls,
    commanded heading, title) draws its static part, then the moving artists are put at row ``k``.  The
    limits hold the whole run, so every frame shows the same window.  The returned view's
    ``update(j)`` moves the chart to another row without drawing the static part again; that is
    how :func:`animate` makes its frames, and how a Gymnasium environment's ``render()`` can
    draw its state (``render_frame`` once on its own figure, then ``update`` and
    ``figure.canvas.draw()`` per step).  The window holds the vessels and the route, not
    necessarily all the land (a coastline may reach far beyond them).
    """
    scene = Scene.of(scenario, trajectory, trail)
    box = ax.get_window_extent()
    (e0, e1), (n0, n1) = _extent(scene, box.width / box.height)
    ax.set_xlim(e0, e1)
    ax.set_ylim(n0, n1)
    ax.set_aspect("equal", adjustable="box")
    ax.set_autoscale_on(False)
    ax.set_xlabel("east y [m]")
    ax.set_ylabel("north x [m]")
    ax.grid(True, alpha=0.3)
    updates = [u for u in (layer(ax, scene) for layer in layers) if u is not None]
    ax.legend(fontsize=7, loc="upper right")
    view = ChartView(ax, scene, updates)
    view.update(k)
    return view


def frame_rows(t: np.ndarray, fps: float, speed: float) -> np.ndarray:
    """The rows the frames show: frame ``j`` is the first row at or after ``t[0] + j * speed / fps``.

    There are ``floor((t[-1] - t[0]) * fps / speed) + 1`` frames.
    """
    check_rate(fps, speed)
    step = speed / fps
    n = int(math.floor((t[-1] - t[0]) / step + 1e-9)) + 1
    times = t[0] + step * np.arange(n)
    return np.clip(np.searchsorted(t, times - 1e-9), 0, len(t) - 1)


def check_rate(fps: float, speed: float) -> None:
    """Refuse a frame rate or a speed-up that is not a positive finite number."""
    for name, value in (("fps", fps), ("speed", speed)):
        if not (math.isfinite(value) and value > 0.0):
            raise UsvlabError(f"--{name} must be a positive number, got {value:g}")


class _Sink(Protocol):
    def append(self, frame: np.ndarray) -> None: ...
    def close(self) -> None: ...


class _GifSink:
    """Frames into a looping GIF (Pillow)."""

    def __init__(self, path: Path, fps: float) -> None:
        self.path, self.fps = path, fps
        self.frames: list[Image] = []

    def append(self, frame: np.ndarray) -> None:
        from PIL import Image

        img = Image.fromarray(frame, "RGB")
        if not self.frames:  # one palette for the film, from its first frame: no colour flicker, 5 ms a frame
            self.frames.append(img.quantize(colors=255))
        else:
            self.frames.append(img.quantize(palette=self.frames[0], dither=Image.Dither.NONE))

    def close(self) -> None:
        first, *rest = self.frames
        first.save(self.path, format="GIF", save_all=True, append_images=rest, duration=round(1000.0 / self.fps), loop=0)


class _Mp4Sink:
    """Frames into an H.264 MP4 (imageio with imageio-ffmpeg).

    imageio picks the container by the file's suffix, so the video is encoded into a file
    named ``<path>.mp4`` beside ``path`` and then moved onto ``path``.
    """

    def __init__(self, path: Path, fps: float) -> None:
        imageio = importlib.import_module("imageio.v2")  # optional (usvlab[animation]): checked by check_output
        self.path, self.video = path, path.with_name(path.name + ".mp4")
        self.writer: Any = imageio.get_writer(
            self.video,
            format="FFMPEG",
            fps=fps,
            codec="libx264",
            pixelformat="yuv420p",
            macro_block_size=16,
            ffmpeg_log_level="error",
        )

    def append(self, frame: np.ndarray) -> None:
        self.writer.append_data(frame)

    def close(self) -> None:
        try:
            self.writer.close()
            self.video.replace(self.path)
        finally:
            self.video.unlink(missing_ok=True)


def check_output(path: Path) -> str:
    """The format of ``path`` by its suffix (``.gif`` or ``.mp4``); MP4 needs the extra ``usvlab[animation]``.

    Raises
    ------
    UsvlabError
        For another suffix, or ``.mp4`` without imageio and imageio-ffmpeg.
    """
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise UsvlabError(f"cannot write an animation as {path.name!r}: give a file ending in {' or '.join(SUFFIXES)}")
    if suffix == ".mp4":
        try:
            importlib.import_module("imageio")
            importlib.import_module("imageio_ffmpeg")
        except ImportError as exc:
            raise UsvlabError(
                f"writing MP4 needs imageio and imageio-ffmpeg, the optional extra usvlab[animation]: {EXTRA_HINT} ({exc})"
            ) from None
    return suffix


def animate(
    scenario: Scenario,
    trajectory: pd.DataFrame,
    out: str | Path,
    *,
    fps: float = DEFAULT_FPS,
    speed: float = DEFAULT_SPEED,
    trail: float = DEFAULT_TRAIL,
    layers: Sequence[Layer] = LAYERS,
) -> Path:
    """Write the animation of a run to ``out`` (``.gif``, or ``.mp4`` with ``usvlab[animation]``), atomically.

    ``fps`` frames per second of film, ``speed`` seconds of simulation per second of film
    (:func:`frame_rows`), the last ``trail`` seconds of track behind each vessel.  The static
    layers are drawn once; each frame redraws only the moving artists.

    Raises
    ------
    UsvlabError
        For an unknown suffix, a missing extra, ``fps`` or ``speed`` not positive, ``trail``
        negative, a trajectory that does not fit ``scenario``, or a GIF of more than
        :data:`MAX_GIF_FRAMES` frames.
    """
    out = Path(out)
    suffix = check_output(out)
    check_rate(fps, speed)
    fig = Figure(figsize=FIGSIZE, dpi=DPI)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    fig.subplots_adjust(left=0.12, right=0.97, bottom=0.08, top=0.91)
    view = render_frame(scenario, trajectory, 0, ax, trail=trail, layers=layers)
    rows = frame_rows(view.scene.t, fps, speed)
    if suffix == ".gif" and len(rows) > MAX_GIF_FRAMES:
        raise UsvlabError(
            f"{len(rows)} frames are too many for a GIF (at most {MAX_GIF_FRAMES}, held in memory): "
            f"raise --speed, lower --fps, or write an MP4"
        )
    for artist in view.update(0):
        artist.set_animated(True)
    canvas.draw()
    background = canvas.copy_from_bbox(fig.bbox)
    with atomic_path(out) as tmp:
        sink: _Sink = _GifSink(tmp, fps) if suffix == ".gif" else _Mp4Sink(tmp, fps)
        try:
            for k in rows:
                canvas.restore_region(background)
                for artist in view.update(int(k)):
                    ax.draw_artist(artist)
                sink.append(np.asarray(canvas.buffer_rgba())[..., :3].copy())
        finally:
            sink.close()
    return out


def read_run(run_dir: str | Path) -> tuple[Scenario, pd.DataFrame]:
    """The resolved scenario (``config.yaml``) and the trajectory (``trajectory.parquet``) of a run folder.

    Raises
    ------
    UsvlabError
        If the folder is not a run folder or its trajectory cannot be read (truncated, not a
        Parquet file).
    """
    folder = Path(run_dir)
    if not folder.is_dir():
        raise UsvlabError(f"{folder} is not a folder (give a run folder written by usvlab run or usvlab batch --keep-runs)")
    for name in ("trajectory.parquet", "config.yaml"):
        if not (folder / name).is_file():
            raise UsvlabError(
                f"{folder} is not a run folder: it has no {name} (usvlab run and usvlab batch --keep-runs write one)"
            )
    scenario = load_scenario(folder / "config.yaml")
    try:
        trajectory = pd.read_parquet(folder / "trajectory.parquet")
    except Exception as exc:  # pyarrow raises ArrowInvalid, OSError, ... for a damaged file
        raise UsvlabError(f"cannot read {folder / 'trajectory.parquet'} (truncated or damaged?): {exc}") from None
    return scenario, trajectory


def animate_run(
    run_dir: str | Path,
    out: str | Path | None = None,
    *,
    fps: float = DEFAULT_FPS,
    speed: float = DEFAULT_SPEED,
    trail: float = DEFAULT_TRAIL,
) -> Path:
    """Animate a run folder (:func:`read_run`) into ``out`` (default ``run_dir/animation.gif``); see :func:`animate`."""
    target = Path(out) if out is not None else Path(run_dir) / ANIMATION_NAME
    check_output(target)
    check_rate(fps, speed)
    scenario, trajectory = read_run(run_dir)
    return animate(scenario, trajectory, target, fps=fps, speed=speed, trail=trail)
