"""Watching a run: ``usvlab animate`` and ``usvlab run --animate`` through the real command, and the
drawing function (:func:`usvlab.sim.animation.render_frame`) that the animation shares with a single frame."""

from __future__ import annotations

import importlib.util
import inspect
import itertools
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import FancyArrowPatch
from PIL import Image

from usvlab.app import cli
from usvlab.contract.errors import UsvlabError
from usvlab.sim import animation
from usvlab.sim.animation import animate, check_output, frame_rows, read_run, render_frame

ROOT = Path(__file__).resolve().parents[1]
DURATION = 20.0
#: Rows of the chart below the title (the axes start at 9 % of the height from the top).
BELOW_TITLE = slice(80, None)


def _usvlab() -> list[str]:
    exe = Path(sys.executable).with_name("usvlab")
    return [str(exe)]


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A 20 s head-on run, written by ``usvlab run --animate``."""
    out = tmp_path_factory.mktemp("anim") / "head_on"
    cmd = [*_usvlab(), "run", str(ROOT / "scenarios/paper/head_on.yaml"), "--set", f"duration={DURATION:g}"]
    done = subprocess.run([*cmd, "--out", str(out), "--no-figures", "--animate"], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    return out


def _gif_frames(path: Path) -> tuple[list[np.ndarray], list[int]]:
    with Image.open(path) as im:
        frames, durations = [], []
        for i in range(im.n_frames):
            im.seek(i)
            frames.append(np.asarray(im.convert("RGB")).copy())
            durations.append(im.info["duration"])
    return frames, durations


def _expected_frames(run: Path, fps: float, speed: float) -> int:
    t = pd.read_parquet(run / "trajectory.parquet")["t"].to_numpy()
    return math.floor((t[-1] - t[0]) * fps / speed + 1e-9) + 1


def _assert_moving(frames: list[np.ndarray]) -> None:
    chart = [f[BELOW_TITLE] for f in frames]
    assert all((a != b).any() for a, b in itertools.pairwise(chart)), "consecutive frames are identical below the title"
    assert (np.abs(chart[0].astype(int) - chart[-1].astype(int)).sum(axis=2) > 60).sum() > 200


def _run_cli(usvlab_cmd: list[str], *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*usvlab_cmd, "animate", *args], capture_output=True, text=True, timeout=120)


def test_run_animate_writes_a_gif_with_one_frame_per_speed_over_fps_seconds(run_dir: Path):
    frames, durations = _gif_frames(run_dir / "animation.gif")
    assert len(frames) == _expected_frames(run_dir, 10, 10) == int(DURATION) + 1
    assert frames[0].shape == (640, 640, 3)
    assert set(durations) == {100}
    _assert_moving(frames)


def test_the_animate_command_samples_at_fps_and_speed(run_dir: Path, usvlab_cmd: list[str], tmp_path: Path):
    out = tmp_path / "slow.gif"
    done = _run_cli(usvlab_cmd, str(run_dir), "--out", str(out), "--fps", "5", "--speed", "4", "--trail", "5")
    assert done.returncode == 0, done.stderr
    assert str(out) in done.stdout
    frames, durations = _gif_frames(out)
    assert len(frames) == _expected_frames(run_dir, 5, 4) == 26
    assert set(durations) == {200}
    _assert_moving(frames)


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--out", "{tmp}/x.txt"], "give a file ending in .gif or .mp4"),
        (["--fps", "0"], "--fps must be a positive number"),
    ],
)
def test_bad_options_are_refused_with_a_message(run_dir: Path, usvlab_cmd: list[str], tmp_path: Path, args, message):
    done = _run_cli(usvlab_cmd, str(run_dir), *(a.format(tmp=tmp_path) for a in args))
    assert done.returncode == 2
    assert message in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "x.txt").exists()


def test_a_folder_without_a_trajectory_is_refused(run_dir: Path, usvlab_cmd: list[str], tmp_path: Path):
    (tmp_path / "config.yaml").write_text((run_dir / "config.yaml").read_text())
    done = _run_cli(usvlab_cmd, str(tmp_path))
    assert done.returncode == 2
    assert "not a run folder: it has no trajectory.parquet" in done.stderr and "Traceback" not in done.stderr
    assert not (tmp_path / "animation.gif").exists()


def test_a_truncated_trajectory_is_refused(run_dir: Path, usvlab_cmd: list[str], tmp_path: Path):
    (tmp_path / "config.yaml").write_text((run_dir / "config.yaml").read_text())
    data = (run_dir / "trajectory.parquet").read_bytes()
    (tmp_path / "trajectory.parquet").write_bytes(data[: len(data) // 2])
    done = _run_cli(usvlab_cmd, str(tmp_path))
    assert done.returncode == 2
    assert "cannot read" in done.stderr and "truncated" in done.stderr and "Traceback" not in done.stderr


def test_a_trajectory_of_another_scenario_is_refused(run_dir: Path, tmp_path: Path):
    scenario, trajectory = read_run(run_dir)
    with pytest.raises(UsvlabError, match=r"lacks the column\(s\) obs\.OV\.course"):
        animate(scenario, trajectory.drop(columns=["obs.OV.course"]), tmp_path / "a.gif")
    with pytest.raises(UsvlabError, match="no rows"):
        animate(scenario, trajectory.iloc[:0], tmp_path / "a.gif")
    with pytest.raises(UsvlabError, match="trail"):
        animate(scenario, trajectory, tmp_path / "a.gif", trail=-1.0)
    with pytest.raises(UsvlabError, match="too many for a GIF"):
        animate(scenario, trajectory, tmp_path / "a.gif", fps=1000.0, speed=1.0)
    assert list(tmp_path.iterdir()) == []


def test_frame_rows_follow_the_documented_formula():
    t = np.round(np.arange(0, 201) * 0.1, 10)  # 0 .. 20 s
    rows = frame_rows(t, 10.0, 10.0)
    assert len(rows) == 21 and np.allclose(t[rows], np.arange(21.0))
    rows = frame_rows(t, 1.0, 3.0)  # every 3 s: 0, 3, ..., 18
    assert len(rows) == math.floor(20 / 3) + 1 and np.allclose(t[rows], np.arange(0.0, 19.0, 3.0))
    assert len(frame_rows(t[:1], 10.0, 10.0)) == 1
    for fps, speed in [(0.0, 1.0), (1.0, -2.0), (math.nan, 1.0), (1.0, math.inf)]:
        with pytest.raises(UsvlabError, match="must be a positive number"):
            frame_rows(t, fps, speed)


def _frame(scenario, trajectory, k: int) -> tuple[np.ndarray, animation.ChartView]:
    fig = Figure(figsize=(4, 4), dpi=80)
    canvas = FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    view = render_frame(scenario, trajectory, k, ax)
    canvas.draw()
    box = ax.get_window_extent()  # the chart without the title, which shows the time anyway
    pixels = np.asarray(canvas.buffer_rgba())[..., :3]
    height = pixels.shape[0]
    return pixels[int(height - box.y1) : int(height - box.y0), int(box.x0) : int(box.x1)].copy(), view


def test_render_frame_draws_the_vessels_where_they_are(run_dir: Path):
    scenario, trajectory = read_run(run_dir)
    first, _ = _frame(scenario, trajectory, 0)
    again, _ = _frame(scenario, trajectory, 0)
    later, _ = _frame(scenario, trajectory, len(trajectory) - 1)
    assert np.array_equal(first, again)
    assert (np.abs(first.astype(int) - later.astype(int)).sum(axis=2) > 60).sum() > 100


def test_the_commanded_heading_arrow_shows_only_while_avoiding(run_dir: Path):
    scenario, trajectory = read_run(run_dir)
    k = int(np.flatnonzero(trajectory["avoiding"].to_numpy())[-1])

    def arrow(df: pd.DataFrame) -> FancyArrowPatch:
        _, view = _frame(scenario, df, k)
        (found,) = [a for a in view.update(k) if isinstance(a, FancyArrowPatch)]
        return found

    shown = arrow(trajectory)
    assert shown.get_visible()
    (e0, n0), (e1, n1) = shown._posA_posB
    assert math.atan2(e1 - e0, n1 - n0) == pytest.approx(trajectory["psi_d"].iloc[k])
    assert not arrow(trajectory.assign(avoiding=False)).get_visible()


def test_an_unknown_row_is_refused(run_dir: Path):
    scenario, trajectory = read_run(run_dir)
    with pytest.raises(UsvlabError, match="outside the trajectory"):
        _frame(scenario, trajectory, len(trajectory))


def test_mp4_without_the_extra_names_it(monkeypatch: pytest.MonkeyPatch, tmp_path: Path):
    monkeypatch.setitem(sys.modules, "imageio_ffmpeg", None)
    with pytest.raises(UsvlabError, match=r"usvlab\[animation\]"):
        check_output(tmp_path / "a.mp4")
    assert check_output(tmp_path / "a.GIF") == ".gif"


@pytest.mark.skipif(
    importlib.util.find_spec("imageio_ffmpeg") is None or importlib.util.find_spec("imageio") is None,
    reason="MP4 needs the optional extra usvlab[animation] (pip install imageio imageio-ffmpeg)",
)
def test_the_animate_command_writes_an_mp4(run_dir: Path, usvlab_cmd: list[str], tmp_path: Path):
    import imageio.v2 as imageio

    out = tmp_path / "run.mp4"
    done = _run_cli(usvlab_cmd, str(run_dir), "--out", str(out))
    assert done.returncode == 0, done.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.mp4"]
    with imageio.get_reader(out) as reader:
        assert reader.get_meta_data()["fps"] == 10
        frames = [np.asarray(f) for f in reader]
    assert len(frames) == _expected_frames(run_dir, 10, 10)
    _assert_moving(frames)


def test_the_command_line_defaults_are_the_modules():
    params = inspect.signature(cli.animate_cmd).parameters
    assert (params["fps"].default, params["speed"].default, params["trail"].default) == (
        animation.DEFAULT_FPS,
        animation.DEFAULT_SPEED,
        animation.DEFAULT_TRAIL,
    )
