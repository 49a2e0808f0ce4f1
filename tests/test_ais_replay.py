"""Recorded AIS traffic replayed in closed loop (traffic kind ``ais_replay``, ``usvlab ais``).

The recording is the bundled synthetic one (``scenarios/ais/synthetic_harbour.nmea``, five vessels
encoded from simulated tracks with pyais).  What must hold: the replay reproduces the reported
positions at the report times to within a metre; vessels appear and disappear as the recording has
them (and a long gap takes a vessel away); the metrics are those of the vessels seen; a stored run's
config replays the same traffic without the file; bad input is named by file and field.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from datetime import UTC, datetime
from pathlib import Path

import numpy as np
import pytest

import usvlab
from usvlab.contract.geo import to_ned
from usvlab.sim.config import load_scenario, read_config_file, resolve_scenario
from usvlab.sim.simulation import Simulation
from usvlab_ais.recording import read_recording
from usvlab_ais.tracks import clean

ROOT = Path(__file__).resolve().parents[1]
FOLDER = ROOT / "scenarios" / "ais"
SCENARIO = FOLDER / "harbour_replay.yaml"
RECORDING = FOLDER / "synthetic_harbour.nmea"
START_DATETIME = datetime(2026, 6, 1, 12, 4, 18, tzinfo=UTC)
START = START_DATETIME.timestamp()
ORIGIN = (63.44, 10.38)


def _data(**changes):
    data = read_config_file(SCENARIO)
    return {**data, **changes}


@pytest.fixture(scope="module")
def replay():
    """The bundled replay run without stopping at the goal, 400 s (the cargo vessel's gap begins at 342 s)."""
    sc = resolve_scenario(_data(duration=400.0, engine={"stop_at_goal": False}), base_dir=FOLDER)
    return sc, usvlab.run(sc)


def test_the_replay_reproduces_the_reported_positions_at_the_report_times(replay):
    sc, result = replay
    df = result.trajectory.set_index(np.round(result.trajectory["t"].to_numpy(), 6))
    rec = read_recording(RECORDING)
    kept, outliers = clean(rec.reports)
    assert outliers == 1 and len(kept) == len(rec.reports) - 1  # the ferry's 2 km jump
    names = {o.name: o for o in sc.obstacles}
    checked = 0
    for mmsi, group in kept.groupby("mmsi"):
        name = next(n for n in names if n.endswith(rec.vessels[mmsi].name.split()[-1]))
        t = group["time"].to_numpy() - START
        inside = (t >= 0.0) & (t <= 399.0)
        expected = to_ned(ORIGIN, group["lon"].to_numpy()[inside], group["lat"].to_numpy()[inside])
        for tk, (n, e) in zip(t[inside], expected):
            x, y = df.loc[round(tk, 6), [f"obs.{name}.x", f"obs.{name}.y"]]
            if math.isnan(x):
                assert name == "USVLAB_TRADER" and tk > 342.0  # in its gap
                continue
            assert math.hypot(x - n, y - e) < 1.0, (name, tk)
            checked += 1
    assert checked > 150


def test_vessels_appear_and_disappear_as_the_recording_has_them(replay):
    sc, result = replay
    df = result.trajectory
    t = df["t"].to_numpy()
    present = {o.name: ~np.isnan(df[f"obs.{o.name}.x"].to_numpy()) for o in sc.obstacles}
    # the fast ferry's first report is 164 s into the replay, the ferry's last at 310 s
    assert not present["USVLAB_EXPRESS"][t < 163.95].any() and present["USVLAB_EXPRESS"][(t >= 164.0) & (t < 300.0)].all()
    assert present["USVLAB_FERRY"][(t > 130.0) & (t <= 310.0)].all() and not present["USVLAB_FERRY"][t > 310.05].any()
    # the cargo vessel's 180 s silence from 342 s (max_gap 60 s): absent after its last report before the gap
    trader = present["USVLAB_TRADER"]
    assert trader[t <= 342.0].all() and not trader[t > 342.05].any()
    # the distances and the metrics are of the vessels while present
    dist = df["obs.USVLAB_TRADER.distance"].to_numpy()
    assert np.isnan(dist[t > 342.05]).all() and np.isfinite(dist[t <= 342.0]).all()
    m = result.metrics
    assert m.min_distance == pytest.approx(min(m.min_distance_by_obstacle.values()))
    assert set(m.min_distance_by_obstacle) == set(m.encounters) == {o.name for o in sc.obstacles}
    assert m.encounters["USVLAB_TRADER"]["role"] == "give_way"


def test_the_bundled_replay_gives_way_to_the_cargo_vessel_and_keeps_d_min():
    result = usvlab.run(SCENARIO)
    m = result.metrics
    assert m.reached_goal and not m.collided and not m.safety_violated
    assert m.min_distance_by_obstacle["USVLAB_TRADER"] >= m.d_min
    # it gave way by a turn to starboard (north, for a ship heading west) and passed astern of the cargo vessel
    df = result.trajectory
    assert df["y"].min() < -500.0 and df.loc[df["avoiding"], "x"].max() > 1000.0 + 20.0


def test_a_stored_config_replays_the_same_traffic_without_the_recording(replay, tmp_path):
    sc, result = replay
    copy = tmp_path / "config.yaml"
    copy.write_text(sc.to_yaml(), encoding="utf-8")  # no recording beside it
    again = load_scenario(copy)
    assert again.components.traffic.params["tracks"] == sc.components.traffic.params["tracks"]
    assert usvlab.run(again).trajectory.equals(result.trajectory)


def test_a_replay_through_radar_and_a_kalman_tracker_sees_tracks_of_the_replayed_vessels():
    sc = load_scenario(SCENARIO, ["duration=120", "components.sensor.kind=radar", "components.tracker.kind=kalman"])
    r = usvlab.run(sc)
    assert r.trajectory["tracks"].max() >= 2 and r.metrics.sim_time == pytest.approx(120.0)
    sc = load_scenario(SCENARIO, ["duration=120", "components.sensor.kind=ais"])
    assert usvlab.run(sc).trajectory["tracks"].max() >= 2


@pytest.mark.parametrize(
    ("change", "field", "words"),
    [
        ({"start": "2027-01-01T00:00:00Z"}, "components.traffic.params.start", "outside the recording"),
        ({"start": "noon"}, "components.traffic.params.start", "ISO-8601"),
        ({"file": "missing.nmea"}, "components.traffic.params.file", "missing.nmea"),
        ({"mmsi": [123456789]}, "components.traffic.params.mmsi", "no vessel"),
    ],
)
def test_bad_replay_input_names_the_file_and_the_field(change, field, words):
    data = _data()
    data["components"]["traffic"]["params"] = {**data["components"]["traffic"]["params"], **change}
    with pytest.raises(usvlab.ConfigError) as err:
        resolve_scenario(data, source="replay.yaml", base_dir=FOLDER)
    assert err.value.source == "replay.yaml"
    assert any(f == field and words in m for f, m in err.value.problems), err.value.problems


def test_a_replay_needs_an_origin_and_makes_its_own_obstacles():
    data = _data()
    del data["origin"]
    with pytest.raises(usvlab.ConfigError, match="origin"):
        resolve_scenario(data, base_dir=FOLDER)
    data = _data(obstacles=[{"name": "A", "position": [0.0, 0.0], "heading": 0.0, "speed": 1.0}])
    with pytest.raises(usvlab.ConfigError, match="obstacles"):
        resolve_scenario(data, base_dir=FOLDER)


def test_a_csv_recording_in_an_unknown_layout_is_refused_by_field(tmp_path):
    shutil.copy(ROOT / "tests" / "data" / "ais" / "unknown_layout.csv", tmp_path / "x.csv")
    data = _data()
    data["components"]["traffic"]["params"] = {"file": "x.csv"}
    with pytest.raises(usvlab.ConfigError) as err:
        resolve_scenario(data, source="s.yaml", base_dir=tmp_path)
    (field, message), *_ = err.value.problems
    assert field == "components.traffic.params.file" and "layout" in message and "x.csv" in message


def _cli(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "usvlab.app.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_usvlab_ais_summarises_a_recording():
    out = _cli("ais", str(RECORDING), "--json")
    assert out.returncode == 0, out.stderr
    info = json.loads(out.stdout)
    assert info["layout"] == "nmea" and len(info["vessels"]) == 5
    assert info["rejects"] == {"undecodable": 2, "outlier": 1}
    assert info["messages"]["5"] == 11 and info["time"]["seconds"] == pytest.approx(1190.0)
    text = _cli("ais", str(RECORDING))
    assert text.returncode == 0 and "USVLAB TRADER" in text.stdout and "undecodable: 2" in text.stdout


def test_usvlab_ais_cuts_a_scenario_that_runs(tmp_path):
    out = tmp_path / "cut" / "replay.yaml"
    args = ["ais", str(RECORDING), "--to-scenario", "--origin", "63.44,10.38", "--start", "2026-06-01T12:04:18Z"]
    args += ["--duration", "200", "--route", "63.449,10.40", "--route", "63.449,10.37", "--d-min", "100", "--out", str(out)]
    done = _cli(*args)
    assert done.returncode == 0, done.stderr
    assert "5 replayed vessel(s)" in done.stdout
    sc = load_scenario(out)  # the recording is read again, relative to the scenario's folder
    assert sc.d_min == 100.0 and sc.duration == 200.0 and len(sc.obstacles) == 5
    assert abs(sc.own_ship.heading + math.pi / 2) < 0.01  # westbound, as the route says
    again = _cli(*args)
    assert again.returncode != 0 and "exists" in again.stderr  # not replaced without --force
    bad = _cli("ais", str(RECORDING), "--to-scenario", "--origin", "63.44", "--out", str(tmp_path / "b.yaml"))
    assert bad.returncode != 0 and "LAT,LON" in bad.stderr and not (tmp_path / "b.yaml").exists()
    late = _cli("ais", str(RECORDING), "--to-scenario", "--origin", "63.44,10.38", "--start", "2026-06-02T00:00:00Z")
    assert late.returncode != 0


def test_a_recording_with_nothing_usable_is_a_clear_error():
    out = _cli("ais", str(ROOT / "tests" / "data" / "ais" / "nothing_usable.nmea"))
    assert out.returncode != 0 and "Traceback" not in out.stderr and "nothing_usable.nmea" in out.stderr


def test_replayed_traffic_on_a_simulation_observes_the_present_vessels_only():
    sc = load_scenario(SCENARIO)
    sim = Simulation(sc)
    sim.reset()
    assert "USVLAB_EXPRESS" not in sim.obstacles.names  # first reported 164 s in
    assert list(sim.obstacles.names) == [o.name for o in sc.obstacles if o.name in sim.obstacles.names]


def test_a_replay_changed_after_loading_is_cut_again_for_its_new_window(replay, tmp_path):
    sc, _ = replay
    longer = sc.with_changes({"duration": 700.0})  # the 400 s cut does not cover it: read the recording again
    vessels = {v["name"]: v["reports"] for v in longer.components.traffic.params["tracks"]["vessels"]}
    assert vessels["USVLAB_TRADER"][-1][0] > 690.0 and longer.components.traffic.params["tracks"]["window"]["duration"] == 700
    assert vessels["USVLAB_EXPRESS"][-1][0] == pytest.approx(562.0)  # its last report, beyond the 400 s cut
    # without the recording a changed window is refused, naming the field, rather than replayed from the old cut
    data = sc.model_dump(mode="json")
    data["components"]["traffic"]["params"]["tracks"]["path"] = str(tmp_path / "gone.nmea")
    data["duration"] = 700.0
    with pytest.raises(usvlab.ConfigError) as err:
        resolve_scenario(data, source="moved.yaml", base_dir=tmp_path)
    assert err.value.problems[0][0] == "components.traffic.params.tracks" and "needed to cut it again" in err.value.problems[0][1]


def test_malformed_replay_fields_are_reported_by_the_schema_not_a_traceback():
    for change in ({"duration": "abc"}, {"origin": {"lat": "north", "lon": 10.0}}, {"origin": {"lat": 95.0, "lon": 10.0}}):
        with pytest.raises(usvlab.ConfigError) as err:
            resolve_scenario(_data(**change), source="bad.yaml", base_dir=FOLDER)
        assert err.value.source == "bad.yaml" and err.value.problems
    data = _data()
    data["components"]["traffic"]["params"] = {**data["components"]["traffic"]["params"], "start": START_DATETIME}
    assert resolve_scenario(data, base_dir=FOLDER).components.traffic.params["start"] == "2026-06-01T12:04:18Z"


def test_the_learning_environments_refuse_replayed_traffic():
    from usvlab.app.gym import EncounterEnv

    with pytest.raises(usvlab.UsvlabError, match="appear and disappear"):
        EncounterEnv(SCENARIO)
