"""Sensors and trackers: the defaults are the exact truth, AIS follows the ITU-R M.1371 intervals, the noise and the
detection statistics are the parameters', the Kalman tracker converges, starts, deletes and associates tracks, and
bad configurations are refused with the field named."""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import usvlab
from usvlab.contract.families import FAMILIES
from usvlab.contract.sensing import Measurements, Tracks, track_column
from usvlab.sim.config import config_hash
from usvlab.study.conformance import check_component
from usvlab_sensing import AIS, GroundTruth, KalmanTracker, PassThrough, Radar, report_interval
from usvlab_sensing.ais import KNOT

KEYED = {
    "name": "keyed",
    "duration": 30.0,
    "own_ship": {"position": [0.0, 0.0], "heading": 0.0, "speed": 3.0, "waypoints": [[0.0, 0.0], [200.0, 0.0]]},
    "obstacles": [{"name": "A", "position": [150.0, 5.0], "heading": 3.14, "speed": 2.0}],
}
#: The key of :data:`KEYED` computed before the sensing families existed (commit aa5e89d).
KEYED_HASH = "fc262904fa833e05"


class TruthCopy(GroundTruth):
    """The ground truth under another name: the engine cannot tell it is the default, so it runs the sensing layer."""

    kind: ClassVar[str] = "truth_copy"


class _CopyPlugin:
    @usvlab.hookimpl
    def usvlab_register_sensors(self, register):
        register(TruthCopy)


@pytest.fixture(scope="module")
def registry():
    return usvlab.make_registry([_CopyPlugin()])


@pytest.fixture(scope="module")
def head_on(registry):
    return usvlab.load_scenario("scenarios/paper/head_on.yaml", registry=registry)


def with_sensing(sc, sensor, tracker, sensor_params=None, tracker_params=None, registry=None):
    comps = sc.model_dump(mode="json")["components"]
    comps["sensor"] = {"kind": sensor, "params": sensor_params or {}}
    comps["tracker"] = {"kind": tracker, "params": tracker_params or {}}
    return sc.with_changes({"components": comps}, registry=registry)


# --------------------------------------------------------------------------- the defaults are the truth
def test_the_defaults_are_the_truth_bit_for_bit(registry, head_on):
    assert (FAMILIES["sensor"].default, FAMILIES["tracker"].default) == ("ground_truth", "none")
    default = usvlab.run(head_on, registry=registry).trajectory
    explicit = usvlab.run(with_sensing(head_on, "ground_truth", "none", registry=registry), registry=registry).trajectory
    layered = usvlab.run(with_sensing(head_on, "truth_copy", "none", registry=registry), registry=registry).trajectory
    assert default.equals(explicit)
    tracks = [c for c in layered.columns if c.startswith("track")]
    assert tracks == ["tracks", *(track_column("OV", f) for f in ("x", "y", "course", "speed", "position_std"))]
    assert layered.drop(columns=tracks).equals(default)  # through the sensing layer: the same run, bit for bit
    assert np.array_equal(layered[track_column("OV", "x")], default["obs.OV.x"])
    assert (layered[track_column("OV", "position_std")] == 0.0).all()


def test_the_key_of_a_scenario_with_the_defaults_is_the_key_it_had_before():
    sc = usvlab.resolve_scenario(KEYED)
    assert config_hash(sc) == KEYED_HASH
    explicit = usvlab.resolve_scenario({**KEYED, "components": {"sensor": {"kind": "ground_truth"}, "tracker": {"kind": "none"}}})
    assert config_hash(explicit) == KEYED_HASH
    radar = usvlab.resolve_scenario({**KEYED, "components": {"sensor": {"kind": "radar"}, "tracker": {"kind": "kalman"}}})
    assert config_hash(radar) != KEYED_HASH


# --------------------------------------------------------------------------- AIS
def _straight(t: float, speed: float, turn_rate: float = 0.0) -> usvlab.Obstacles:
    course = turn_rate * t
    return usvlab.Obstacles(
        ("A",),
        np.array([[100.0 + speed * t, 50.0]]),
        np.array([[speed * math.cos(course), speed * math.sin(course)]]),
        np.array([10.0]),
    )


def _ais_times(params, speed, turn_rate, steps=1200, dt=0.1):
    ais = AIS({"latency": 0.0, "dropout": 0.0, "random_phase": False, **params})
    ais.reset(("A",), np.random.default_rng(1), dt)
    eta, nu = np.zeros(3), np.zeros(3)
    return [
        round(k * dt, 9) for k in range(steps) if len(ais.measure(round(k * dt, 9), eta, nu, _straight(k * dt, speed, turn_rate)))
    ]


@settings(max_examples=25, deadline=None)
@given(
    knots=st.floats(0.5, 40.0),
    turn_deg=st.one_of(st.floats(0.0, 0.9), st.floats(1.1, 8.0)),  # deg/s, either side of the 1 deg/s threshold
    ais_class=st.sampled_from(["A", "B"]),
)
def test_ais_reports_at_the_itu_r_m1371_intervals(knots, turn_deg, ais_class):
    rate, turning = math.radians(turn_deg), turn_deg > 1.0
    kn = knots * KNOT / KNOT  # the speed as the sensor sees it, in knots (to the last bit)
    expected = {
        "A": (10.0, 10.0 / 3.0) if kn <= 14 else (6.0, 2.0) if kn <= 23 else (2.0, 2.0),
        "B": (180.0, 180.0) if kn <= 2 else (30.0, 30.0),
    }[ais_class][int(turning)]
    assert report_interval(ais_class, knots * KNOT, turning) == pytest.approx(expected)
    times = _ais_times({"ais_class": ais_class}, knots * KNOT, rate, steps=4000 if ais_class == "B" else 400)
    gaps = np.diff(times)[1:]  # the first report is sent before any turn was seen
    assert len(gaps) >= 1 or expected > 100
    on_grid = math.ceil(expected / 0.1 - 1e-6) * 0.1  # a report goes out at the first sample at or after it is due
    assert np.allclose(gaps, on_grid, atol=1e-6)


def test_ais_noise_latency_and_dropout_are_the_parameters():
    ais = AIS({"position_std": 4.0, "sog_std": 0.2, "cog_std_deg": 2.0, "latency": 2.0, "dropout": 0.3})
    ais.reset(("A",), np.random.default_rng(5), 0.5)
    eta, nu, speed = np.zeros(3), np.zeros(3), 5.0 * KNOT  # 10 s reports
    reports, errors = [], []
    for k in range(40000):
        t = k * 0.5
        m = ais.measure(t, eta, nu, _straight(t, speed))
        for i in range(len(m)):
            truth = _straight(float(m.time[i]), speed)
            reports.append(float(t - m.time[i]))
            sog, cog = np.hypot(*m.velocity[i]), math.atan2(m.velocity[i][1], m.velocity[i][0])
            errors.append([*(m.position[i] - truth.position[0]), sog - speed, cog])
            assert m.labels[i] == "A" and m.length[i] == 10.0
    e = np.array(errors)
    assert np.allclose(reports, 2.0)  # received 2 s after their time of validity
    assert abs(len(e) / 2000 - 0.7) < 0.03  # 2000 reports sent, 30 % lost
    assert np.allclose(e.mean(axis=0), 0.0, atol=[0.3, 0.3, 0.02, 0.003])
    assert np.allclose(e.std(axis=0), [4.0, 4.0, 0.2, math.radians(2.0)], rtol=0.06)


# --------------------------------------------------------------------------- radar
def _radar_scans(params, truth, scans, seed=2):
    radar = Radar({"scan_period": 1.0, **params})
    radar.reset(truth.names, np.random.default_rng(seed), 1.0)
    eta, nu = np.zeros(3), np.zeros(3)
    return [radar.measure(float(k), eta, nu, truth) for k in range(scans)]


def test_radar_noise_detection_probability_and_range():
    near, far = [300.0, 400.0], [1200.0, 100.0]  # 500 m and 1204 m away
    truth = usvlab.Obstacles(("A", "B"), np.array([near, far]), np.zeros((2, 2)), np.array([8.0, 8.0]))
    scans = _radar_scans(
        {"range_std": 6.0, "bearing_std_deg": 0.5, "detection_probability": 0.8, "max_range": 1000.0}, truth, 5000
    )
    assert all(m.scanned and set(m.labels) <= {""} and np.isnan(m.velocity).all() for m in scans)
    detections = np.vstack([m.position for m in scans if len(m)])
    assert np.hypot(*detections.T).max() < 1000.0 + 50.0  # the far vessel is never seen
    assert abs(len(detections) / 5000 - 0.8) < 0.02
    r, b = np.hypot(*detections.T), np.arctan2(detections[:, 1], detections[:, 0])
    assert abs(r.mean() - 500.0) < 0.3 and abs(r.std() - 6.0) < 0.3
    assert abs(np.degrees(b.std()) - 0.5) < 0.03
    cov = next(m.position_cov[0] for m in scans if len(m))
    assert np.all(np.linalg.eigvalsh(cov) > 0)


def test_radar_scans_once_per_period_and_adds_clutter():
    truth = usvlab.Obstacles(("A",), np.array([[300.0, 0.0]]), np.zeros((1, 2)), np.array([8.0]))
    radar = Radar({"scan_period": 2.5, "detection_probability": 1.0, "clutter_rate": 2.0})
    radar.reset(("A",), np.random.default_rng(0), 0.1)
    ms = [radar.measure(round(k * 0.1, 9), np.zeros(3), np.zeros(3), truth) for k in range(2500)]
    scanned = [k for k, m in enumerate(ms) if m.scanned]
    assert scanned == list(range(0, 2500, 25))
    assert abs(np.mean([len(ms[k]) for k in scanned]) - 3.0) < 0.4  # the vessel and 2 false detections on average


# --------------------------------------------------------------------------- the Kalman tracker
def _detections(t, points, std=5.0, rng=None):
    rng = rng or np.random.default_rng(int(t * 10))
    pos = np.asarray(points, dtype=float).reshape(-1, 2) + std * rng.normal(size=(len(points), 2))
    return Measurements.of(t, ("",) * len(points), [t] * len(points), pos, [std**2 * np.eye(2)] * len(points), scanned=True)


def _tracker(**params):
    tracker = KalmanTracker(params)
    tracker.reset(np.random.default_rng(0), 1.0)
    return tracker


def test_kalman_converges_on_a_straight_line_target():
    tracker, rng = _tracker(), np.random.default_rng(3)
    track_err, raw_err = [], []
    for k in range(120):
        t = 2.0 * k
        truth = np.array([[100.0 + 3.0 * t, -50.0 + 1.0 * t]])
        m = _detections(t, truth, std=8.0, rng=rng)
        out = tracker.update(t, m, np.zeros(3), np.zeros(3))
        if k >= 80:
            assert out.names == ("T1",)
            track_err.append(float(np.hypot(*(out.position[0] - truth[0]))))
            raw_err.append(float(np.hypot(*(m.position[0] - truth[0]))))
    assert isinstance(out, Tracks) and out.position_cov.shape == (1, 2, 2)
    assert np.mean(track_err) < min(0.7 * np.mean(raw_err), 8.0)  # below the noise, better than a single detection
    assert np.allclose(out.velocity[0], [3.0, 1.0], atol=0.3)
    assert math.sqrt(np.trace(out.position_cov[0]) / 2) < 8.0


def test_tracks_start_after_m_of_n_hits_and_end_after_missed_scans():
    tracker = _tracker(confirm_hits=3, confirm_window=5, max_misses=3)
    counts = []
    for k in range(12):
        points = [[200.0 + 2.0 * k, 0.0]] if k < 6 else []  # the target vanishes after scan 5
        if k == 1:
            points.append([-400.0, 300.0])  # one false detection
        out = tracker.update(float(k), _detections(float(k), points, std=1.0), np.zeros(3), np.zeros(3))
        counts.append((len(out), len(tracker.tracks)))
    # shown from the third hit (scan 2) to the third missed scan (scan 8); the clutter's track never shown, dropped when
    # 3 hits in 5 scans are out of reach (scan 4)
    assert [c[0] for c in counts] == [0, 0, 1, 1, 1, 1, 1, 1, 0, 0, 0, 0]
    assert [c[1] for c in counts] == [1, 2, 2, 2, 1, 1, 1, 1, 0, 0, 0, 0]


def test_association_keeps_each_track_on_its_target():
    tracker, rng = _tracker(), np.random.default_rng(11)
    for k in range(40):
        t = float(k)
        a, b = [0.0 + 4.0 * t, 0.0], [0.0 + 4.0 * t, 60.0 - 1.0 * t]  # converging to 20 m apart
        points = [a, b] if k % 2 == 0 else [b, a]  # the detections in either order
        out = tracker.update(t, _detections(t, points, std=2.0, rng=rng), np.zeros(3), np.zeros(3))
        if k >= 3:
            assert out.names == ("T1", "T2")
            assert np.hypot(*(out.position[0] - a)) < 8.0 and np.hypot(*(out.position[1] - b)) < 8.0


def test_labelled_measurements_are_tracked_by_their_label():
    tracker = _tracker()
    for k in range(5):
        t = 10.0 * k
        m = Measurements.of(
            t, ("OV",), [t], [[3.0 * t, 0.0]], [np.eye(2)], [[3.0, 0.0]], [0.01 * np.eye(2)], [12.0], scanned=False
        )
        out = tracker.update(t, m, np.zeros(3), np.zeros(3))
        assert out.names == ("OV",) and out.length[0] == 12.0
    later = tracker.update(45.0, Measurements.empty(45.0), np.zeros(3), np.zeros(3))
    assert np.allclose(later.position[0], [135.0, 0.0], atol=1.0)  # predicted on between reports


def test_the_none_tracker_dead_reckons_the_last_report():
    tracker = PassThrough()
    tracker.reset(np.random.default_rng(0), 0.1)
    m = Measurements.of(2.0, ("OV",), [1.0], [[10.0, 5.0]], [np.eye(2)], [[2.0, -1.0]], [0.1 * np.eye(2)], [9.0])
    out = tracker.update(2.0, m, np.zeros(3), np.zeros(3))
    assert (
        out.names == ("OV",) and np.allclose(out.position[0], [12.0, 4.0]) and np.allclose(out.position_cov[0], 1.1 * np.eye(2))
    )
    out = tracker.update(4.0, Measurements.empty(4.0), np.zeros(3), np.zeros(3))
    assert np.allclose(out.position[0], [16.0, 2.0])


# --------------------------------------------------------------------------- closed loop
@pytest.mark.slow
def test_radar_and_kalman_keep_pvo_clear_on_head_on(registry, head_on):
    res = usvlab.run(with_sensing(head_on, "radar", "kalman", registry=registry), registry=registry)
    m = res.metrics
    assert m.status == "ok" and not m.collided and m.reached_goal
    assert m.min_distance > head_on.d_min
    df = res.trajectory
    assert df["tracks"].max() == 1 and track_column("T1", "x") in df
    default = usvlab.run(head_on, registry=registry).trajectory
    n = min(len(df), len(default))
    assert np.array_equal(df["obs.OV.x"][:n], default["obs.OV.x"][:n])  # the metrics' columns are the truth


def test_a_simulation_shows_the_tracks_the_policy_sees(registry, head_on):
    sim = usvlab.Simulation(
        with_sensing(head_on, "ais", "kalman", {"random_phase": False, "latency": 0.0}, registry=registry), registry
    )
    sim.reset()
    sim.step()
    assert isinstance(sim.tracks, Tracks) and sim.tracks.names == ("OV",)
    assert not sim.tracks.position_cov.flags.writeable
    assert sim.obstacles.names == ("OV",) and not isinstance(sim.obstacles, Tracks)


# --------------------------------------------------------------------------- bad input and conformance
@pytest.mark.parametrize(
    ("components", "field", "text"),
    [
        ({"sensor": {"kind": "radr"}, "tracker": {"kind": "kalman"}}, "components.sensor.kind", "radar"),
        ({"sensor": {"kind": "radar"}}, "components.tracker.kind", "kalman"),
        (
            {"sensor": {"kind": "radar", "params": {"detection_probability": 2}}, "tracker": {"kind": "kalman"}},
            "components.sensor.params.detection_probability",
            "less than or equal to 1",
        ),
        ({"sensor": {"kind": "ais", "params": {"ais_class": "C"}}}, "components.sensor.params.ais_class", "'A' or 'B'"),
        ({"tracker": {"kind": "kalman", "params": {"gates": 3}}}, "components.tracker.params.gates", "did you mean 'gate'"),
    ],
)
def test_bad_sensing_configurations_name_the_field(components, field, text):
    with pytest.raises(usvlab.ConfigError) as info:
        usvlab.resolve_scenario({**KEYED, "components": components})
    assert field in str(info.value) and text in str(info.value)


@pytest.mark.parametrize(
    ("family", "kind"),
    [("sensor", "ground_truth"), ("sensor", "ais"), ("sensor", "radar"), ("tracker", "none"), ("tracker", "kalman")],
)
def test_the_sensing_kinds_conform(registry, family, kind):
    assert check_component(registry, family, kind) == []


def test_the_kalman_trackers_batched_prediction_is_each_tracks_own():
    """The tracker predicts all its tracks to the present at once (the blocks of F P F^T): each is its own prediction."""
    from filterpy.kalman import KalmanFilter

    from usvlab_sensing.kalman import Track, predicted_all

    rng = np.random.default_rng(7)
    tracks = []
    for i in range(6):
        kf = KalmanFilter(dim_x=4, dim_z=2)
        kf.x = rng.normal(0.0, 100.0, (4, 1))
        a = rng.normal(size=(4, 4))
        kf.P = a @ a.T
        tracks.append(Track(str(i), "", kf, float(rng.uniform(0.0, 5.0)), 8.0, True))
    for t in (0.0, 2.5, 5.0, 11.3):
        x, P = predicted_all(tracks, t, 0.05)
        for k, tr in enumerate(tracks):
            x1, P1 = tr.predicted(t, 0.05)
            np.testing.assert_allclose(x[k], x1, rtol=1e-12, atol=1e-9)
            np.testing.assert_allclose(P[k], P1, rtol=1e-12, atol=1e-9)
