"""Closed-loop reproduction of the paper's experiments (Tables 3-4, Figs. 14-18).

Each test states what this implementation does, with its defaults (persistent decisions, COLREG
duties, a 2 m margin on eq. (6)) and with the paper read literally (search at every sample, Step
1 alone, zero margin); docs/paper.md discusses both with the ablation table.
"""

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import usvlab
from usvlab_avoidance.vo import SearchParams

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"

pytestmark = pytest.mark.slow

SCENARIO_NAMES = ["head_on", "overtaking", "crossing", "multi_vessel"]
D_MIN = 20.0
LITERAL = [f"components.avoidance.params.{k}={'null' if v is None else v}" for k, v in SearchParams.paper_literal().items()]


def run(name, policy, *extra, folder="paper"):
    sc = usvlab.load_scenario(SCENARIOS / folder / f"{name}.yaml", ["engine.stop_at_goal=false", "duration=100"])
    return usvlab.run(sc.with_component("avoidance", policy), list(extra))


@pytest.fixture(scope="module")
def results():
    return {(s, p): run(s, p) for s in SCENARIO_NAMES for p in ("pvo", "vo", "sbg_srf")}


@pytest.fixture(scope="module")
def literal():
    return {(s, p): run(s, p, *LITERAL) for s in SCENARIO_NAMES for p in ("pvo", "vo")}


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_pvo_keeps_d_min_and_returns_to_the_path(results, name):
    r = results[name, "pvo"]
    m = r.metrics
    assert not m.collided and m.min_distance >= D_MIN
    assert m.reached_goal and m.max_cross_track_error > 10.0  # it did leave the path to avoid
    assert m.final_cross_track_error < 2.0
    assert not r.trajectory["avoiding"].iloc[-1]
    last_avoid = r.trajectory.index[r.trajectory["avoiding"]].max()
    assert not r.trajectory.loc[last_avoid + 1 :, "avoiding"].any()  # one episode, no flipping back
    assert m.command_chatter == 0


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_remark_1_pvo_searches_and_alters_no_more_than_vo(results, name):
    """With decisions kept while valid, PVO's closed-loop prediction keeps its decision; VO's may not."""
    pvo, vo = results[name, "pvo"].metrics, results[name, "vo"].metrics
    assert pvo.searches <= vo.searches
    assert pvo.small_alterations <= vo.small_alterations
    assert pvo.course_alterations <= 5


def test_remark_1_in_the_overtaking_case_vo_makes_a_series_of_small_changes(results):
    pvo, vo = results["overtaking", "pvo"].metrics, results["overtaking", "vo"].metrics
    assert vo.searches > 4 * pvo.searches and vo.small_alterations > 4 * pvo.small_alterations


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_literal_reading_touches_d_min_and_searches_every_sample(literal, name):
    """The paper read literally: zero margin (the sampled loop undercuts d_min by a few decimetres),
    a search at every sample while at risk, dozens of small alterations for both policies."""
    pvo, vo = literal[name, "pvo"].metrics, literal[name, "vo"].metrics
    assert not pvo.collided and pvo.min_distance >= 0.985 * D_MIN
    assert pvo.min_distance >= vo.min_distance
    assert pvo.searches == int(literal[name, "pvo"].trajectory["avoiding"].sum())
    assert pvo.small_alterations >= 30 and vo.small_alterations >= 30
    assert pvo.small_alterations <= vo.small_alterations


@pytest.mark.parametrize("name", SCENARIO_NAMES)
def test_literal_pvo_turns_no_later_and_faster_than_vo(literal, name):
    """Fig. 14-16(c): PVO's course changes faster at the start of the avoidance."""
    p, v = literal[name, "pvo"].trajectory, literal[name, "vo"].trajectory
    assert literal[name, "pvo"].metrics.avoidance_onset_time <= literal[name, "vo"].metrics.avoidance_onset_time
    t5 = p["t"] <= 5.0
    dev_p = np.abs(usvlab.wrap_angle(p.loc[t5, "psi"] - p.loc[0, "psi"])).max()
    dev_v = np.abs(usvlab.wrap_angle(v.loc[t5, "psi"] - v.loc[0, "psi"])).max()
    assert dev_p >= dev_v


def test_head_on_passes_port_to_port(results):
    for policy in ("pvo", "vo", "sbg_srf"):
        df = results["head_on", policy].trajectory
        assert df["cross_track_error"].max() > 10.0  # to starboard (east) of the path
        assert df["cross_track_error"].min() > -2.0


def test_encounters_are_recorded_with_the_own_role(results):
    enc = {name: results[name, "pvo"].metrics.encounters["OV"] for name in ("head_on", "overtaking", "crossing")}
    assert enc["head_on"] == {"type": "head_on", "role": "give_way", "at": 0.0}
    assert enc["overtaking"]["role"] == "overtaking"
    assert enc["crossing"]["role"] == "stand_on"  # the (north, east) reading puts the crossing OV on the port bow
    roles = results["multi_vessel", "pvo"].metrics.encounters
    assert set(roles) == {"OV1", "OV2"}


def test_multi_vessel_srf_baseline(results):
    """Fig. 18 reports SBG-SRF colliding with OV1 at about 22 s; this faithful SRF keeps d_min (docs/paper.md)."""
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
    sc = usvlab.load_scenario(SCENARIOS / "paper_enu" / "multi_vessel.yaml")
    srf, pvo = usvlab.run(sc.with_component("avoidance", "sbg_srf")), usvlab.run(sc)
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
