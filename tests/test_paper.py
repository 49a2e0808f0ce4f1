"""Closed-loop reproduction of the paper's experiments (Tables 3-4, Figs. 14-18).

Each test states what this implementation does; where that differs from the
paper, the README's "Reproducing the paper" section explains it with figures.
"""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import usvlab

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"

pytestmark = pytest.mark.slow

SCENARIO_NAMES = ["head_on", "overtaking", "crossing", "multi_vessel"]
D_MIN = 20.0


def run(name, policy, *extra):
    ov = [f"components.avoidance.kind={policy}", "engine.stop_at_goal=false", "duration=100"]
    if policy != "pvo":
        ov.append("components.avoidance.params={}")
    return usvlab.run(SCENARIOS / "paper" / f"{name}.yaml", ov + list(extra))


@pytest.fixture(scope="module")
def results():
    return {(s, p): run(s, p) for s in SCENARIO_NAMES for p in ("pvo", "vo", "sbg_srf")}


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_pvo_keeps_clear_of_every_obstacle(results, name):
    m = results[name, "pvo"].metrics
    assert not m.collided
    # within 1.5 % of d_min everywhere (the d_min line is touched after the return to the path, see README)
    assert m.min_distance >= 0.985 * D_MIN
    assert m.min_distance >= results[name, "vo"].metrics.min_distance


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_pvo_returns_to_the_path(results, name):
    r = results[name, "pvo"]
    m = r.metrics
    assert m.max_cross_track_error > 10.0  # it did leave the path to avoid
    assert m.final_cross_track_error < 0.5
    assert m.path_recovery_time is not None
    last_avoid = r.trajectory.index[r.trajectory["mode"].astype(str) != "path_following"].max()
    assert (r.trajectory.loc[last_avoid + 1 :, "mode"].astype(str) == "path_following").all()


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_pvo_turns_no_later_and_alters_course_in_fewer_small_steps_than_vo(results, name):
    pvo, vo = results[name, "pvo"].metrics, results[name, "vo"].metrics
    assert pvo.avoidance_onset_time is not None and vo.avoidance_onset_time is not None
    assert pvo.avoidance_onset_time <= vo.avoidance_onset_time
    assert pvo.small_alterations <= vo.small_alterations


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_pvo_first_turn_is_larger_than_vos(results, name):
    """Fig. 14-16(c): PVO's course changes faster at the start of the avoidance."""
    p, v = results[name, "pvo"].trajectory, results[name, "vo"].trajectory
    t5 = p["t"] <= 5.0
    dev_p = np.abs(usvlab.wrap_angle(p.loc[t5, "psi"] - p.loc[0, "psi"])).max()
    dev_v = np.abs(usvlab.wrap_angle(v.loc[t5, "psi"] - v.loc[0, "psi"])).max()
    assert dev_p >= dev_v


def test_head_on_passes_port_to_port(results):
    for policy in ("pvo", "vo", "sbg_srf"):
        df = results["head_on", policy].trajectory
        assert df["cross_track_error"].max() > 10.0  # to starboard (east) of the path
        assert df["cross_track_error"].min() > -2.0


def test_multi_vessel_srf_baseline(results):
    """Fig. 18 reports SBG-SRF colliding with OV1 at about 22 s; this faithful SRF keeps d_min (README)."""
    m = results["multi_vessel", "sbg_srf"].metrics
    df = results["multi_vessel", "sbg_srf"].trajectory
    assert not m.collided
    assert m.min_distance_by_obstacle["OV1"] >= D_MIN
    # one obstacle at a time: the set task is first about OV2, then switches to OV1
    targets = [t for t in df["avoidance_target"].astype(str) if t]
    assert targets[0] == "OV2" and "OV1" in targets
    assert (df.loc[df["avoidance_target"].astype(str) != "", "mode"].astype(str) == "collision_avoidance").all()


def test_pvo_compiled_and_reference_closed_loops_agree():
    a = run("multi_vessel", "pvo").trajectory
    b = run("multi_vessel", "pvo", "components.avoidance.params.use_compiled=false", "engine.compiled_rollout=false").trajectory
    pd.testing.assert_series_equal(a["mode"], b["mode"])
    np.testing.assert_allclose(a[["x", "y", "psi"]].to_numpy(), b[["x", "y", "psi"]].to_numpy(), atol=1e-6)


def test_enu_reading_reproduces_the_srf_turn_to_port_of_fig_18():
    """Under the ENU reading of the tables OV1 is on the starboard side: SBG-SRF, busy with OV2, turns to port
    (the paper: 'suddenly sails to the left') across OV1's track and loops, while PVO passes to starboard."""
    srf = usvlab.run(
        SCENARIOS / "paper_enu" / "multi_vessel.yaml", ["components.avoidance.kind=sbg_srf", "components.avoidance.params={}"]
    )
    pvo = usvlab.run(SCENARIOS / "paper_enu" / "multi_vessel.yaml")
    assert srf.trajectory["cross_track_error"].min() < -20.0  # far to port of the path
    assert pvo.trajectory["cross_track_error"].min() > -2.0
    assert srf.metrics.path_length > 1.5 * pvo.metrics.path_length
    assert not srf.metrics.collided and not pvo.metrics.collided


def test_readings_agree_where_the_scene_is_symmetric():
    """Head-on and overtaking are mirror-symmetric: both readings give the same run, rotated."""
    a = usvlab.run(SCENARIOS / "paper" / "head_on.yaml").metrics
    b = usvlab.run(SCENARIOS / "paper_enu" / "head_on.yaml").metrics
    assert a.min_distance == pytest.approx(b.min_distance, abs=1e-6)
    assert a.course_alterations == b.course_alterations
