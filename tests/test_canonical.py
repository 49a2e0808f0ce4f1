"""Closed-loop behaviour on the canonical encounter suite (scenarios/canonical/, see its generate.py).

With its defaults, pvo must behave like a good seaman on every encounter: no collision, the
safe distance kept, the goal reached, a handful of course alterations (bound below), no chatter,
back on the path at the end, and the passing side and timing that rules 13-17 require.
"""

import math
from pathlib import Path

import numpy as np
import pytest

import usvlab

CANONICAL = Path(__file__).resolve().parents[1] / "scenarios" / "canonical"
FILES = sorted(CANONICAL.glob("*.yaml"))
SINGLE = [f for f in FILES if "__" not in f.stem]
#: A slower vessel on the own route, through the goal and beyond (the part ``overtaking_<pct>pct``).
SLOWER = [f for f in FILES if f.stem.startswith("overtaking_") and "pct" in f.stem.split("__")[0]]
D_MIN = 20.0
#: The own ship's nominal time to its goal (600 m at 5 m/s), s.
NOMINAL_TIME = 120.0
#: One alteration to leave the path, at most a few corrections of it while the encounter develops
#: (measured: at most 6, overtaking two slower vessels on the route); the return to the path is path
#: following and not counted.  The paper-literal search made 40-480 per run on the same suite.
MAX_ALTERATIONS = 6
#: Decisions taken from a search (a review that keeps the decision in force is not one); measured: at most 7.
MAX_SEARCHES = 8

pytestmark = pytest.mark.slow


def run(path, policy):
    sc = usvlab.load_scenario(path)
    return usvlab.run(sc.with_component("avoidance", policy))


@pytest.fixture(scope="module")
def pvo():
    return {f.stem: run(f, "pvo") for f in FILES}


@pytest.fixture(scope="module")
def vo():
    return {f.stem: run(f, "vo") for f in FILES}


def at_cpa(result, name):
    """Own position, heading, obstacle position and velocity at the closest approach to ``name``."""
    df = result.trajectory
    k = int(np.argmin(df[f"obs.{name}.distance"].to_numpy()))
    own = df[["x", "y"]].iloc[k].to_numpy()
    obs = np.array([df[f"obs.{name}.x"].iloc[k], df[f"obs.{name}.y"].iloc[k]])
    c, s = df[f"obs.{name}.course"].iloc[k], df[f"obs.{name}.speed"].iloc[k]
    return k, own, float(df["psi"].iloc[k]), obs, s * np.array([math.cos(c), math.sin(c)])


def test_the_suite_is_the_documented_one():
    assert len(FILES) == 30 and len(SINGLE) == 12 and len(SLOWER) == 8
    for f in FILES:
        assert f.read_text().startswith("# Canonical encounter"), f


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.stem)
def test_pvo_is_safe_reaches_the_goal_and_alters_course_a_few_times(pvo, path):
    r = pvo[path.stem]
    m = r.metrics
    assert not m.collided and m.min_distance >= D_MIN
    assert m.reached_goal and m.final_cross_track_error < 2.0
    assert 1 <= m.course_alterations <= MAX_ALTERATIONS
    assert m.searches <= MAX_SEARCHES
    assert m.command_chatter == 0
    assert not r.trajectory["avoiding"].iloc[-1]


def test_head_on_passes_port_to_port(pvo):
    r = pvo["head_on"]
    _, own, psi, obs, _ = at_cpa(r, "T1")
    bearing = (math.atan2(obs[1] - own[1], obs[0] - own[0]) - psi) % (2 * math.pi)
    assert bearing > math.pi  # the target is on the own port side at the closest approach
    assert r.trajectory["cross_track_error"].min() > -2.0  # never to port of the path


@pytest.mark.parametrize("name", ["give_way_225", "give_way_270", "give_way_315"])
def test_give_way_crossing_passes_astern_after_a_starboard_alteration(pvo, name):
    r = pvo[name]
    k, own, _, obs, v_obs = at_cpa(r, "T1")
    assert float((own - obs) @ v_obs) < 0.0  # astern of the target: it did not cross ahead (rule 15)
    df = r.trajectory.iloc[:k]
    avoiding = df[df["avoiding"]]
    assert avoiding["t"].iloc[0] == 0.0  # early: from the first risk (rule 16)
    first = math.degrees(usvlab.wrap_angle(avoiding["psi_d"].iloc[0] - avoiding["guidance_psi_d"].iloc[0]))
    assert first >= 30.0 - 1e-6  # readily apparent and to starboard (rule 8, rules 14-15)
    decisions = avoiding[avoiding["searched"]]
    # never to port of the heading at the first risk (a course back to a parallel one is no alteration to port)
    onset = avoiding["guidance_psi_d"].iloc[0]
    assert (np.degrees(usvlab.wrap_angle(decisions["psi_d"] - onset)) > -1.0).all()


@pytest.mark.parametrize("name", ["stand_on_045", "stand_on_090", "stand_on_135", "overtaken"])
def test_stand_on_vessel_keeps_course_then_does_not_turn_to_port(pvo, name):
    r = pvo[name]
    m = r.metrics
    assert m.encounters["T1"]["role"] in ("stand_on", "overtaken")
    assert m.avoidance_onset_time is not None and m.avoidance_onset_time >= 15.0  # stood on first (rule 17(a))
    df = r.trajectory
    early = df[df["t"] < m.avoidance_onset_time]
    np.testing.assert_allclose(early["psi_d"], early["guidance_psi_d"])  # course and speed kept
    np.testing.assert_allclose(early["u_d"], early["guidance_u_d"])
    assert set(early["mode"].astype(str)) <= {"path_following", "standing_on"}
    k, *_ = at_cpa(r, "T1")
    decisions = df.iloc[:k][df.iloc[:k]["searched"]]
    assert len(decisions) >= 1
    # to port of the heading the own ship acted from (a course back towards it is no alteration to port)
    acted_from = float(df.loc[df["avoiding"], "psi"].iloc[0])
    port_turn = np.asarray(np.degrees(usvlab.wrap_angle(decisions["psi_d"] - acted_from)) < -1.0)
    bearing = np.degrees(
        np.mod(
            np.arctan2(decisions["obs.T1.y"] - decisions["y"], decisions["obs.T1.x"] - decisions["x"]) - decisions["psi"],
            2 * np.pi,
        )
    )
    in_stern_sector = np.asarray((bearing >= 112.5) & (bearing <= 247.5))
    # rule 17(c): no alteration to port for the vessel on the port side, until it is well abaft the beam
    assert not port_turn[0]
    assert (~port_turn | in_stern_sector).all()


def test_overtaking_keeps_out_of_the_way_until_past_and_clear(pvo):
    r = pvo["overtaking"]
    df = r.trajectory
    last = df.index[df["avoiding"]].max()
    assert df.loc[last, "x"] > df.loc[last, "obs.T1.x"] + 10.0  # handed back only once ahead of the overtaken vessel
    assert r.metrics.min_distance >= D_MIN


def relative_track(df, name):
    """The own ship's position along and across the track of obstacle ``name`` (m, positive ahead, to starboard)."""
    c = df[f"obs.{name}.course"].to_numpy()
    dx = df["x"].to_numpy() - df[f"obs.{name}.x"].to_numpy()
    dy = df["y"].to_numpy() - df[f"obs.{name}.y"].to_numpy()
    return dx * np.cos(c) + dy * np.sin(c), -dx * np.sin(c) + dy * np.cos(c)


def passed_on(df, name):
    """The side of ``name``'s track the own ship is on while passing it (from 40 m astern to 20 m ahead of it), or
    ``None`` if it was on both; and whether it got 20 m ahead of it."""
    along, across = relative_track(df, name)
    zone = (along > -40.0) & (along < 20.0) & (np.abs(across) > 1.0)
    sides = set(np.sign(across[zone]).tolist())
    return (sides.pop() if len(sides) == 1 else None), bool((along > 20.0).any())


@pytest.mark.parametrize("path", SLOWER, ids=lambda p: p.stem)
def test_a_slower_vessel_on_the_route_is_passed_on_one_side_and_the_goal_reached_in_time(pvo, path):
    """Rule 13 to the end: past and clear of the slower vessel on one side, back to the route ahead of it, at the goal
    within 1.5 times the nominal time."""
    r = pvo[path.stem]
    m, df = r.metrics, r.trajectory
    assert m.reached_goal and m.time_to_goal is not None and m.time_to_goal <= 1.5 * NOMINAL_TIME
    for name in [n for n, e in m.encounters.items() if e["type"] == "overtaking"]:
        side, ahead = passed_on(df, name)
        assert side is not None and ahead, name
        last = df.index[df["avoiding"]].max()
        along, _ = relative_track(df.loc[[last]], name)
        assert along[0] >= D_MIN - 1.0 or along[0] <= 0.0, name  # not handed back alongside: past (or still astern)


def test_roles_are_recorded_per_obstacle(pvo):
    enc = pvo["head_on__give_way_270__stand_on_090"].metrics.encounters
    assert {n: e["role"] for n, e in enc.items()} == {"T1": "give_way", "T2": "give_way", "T3": "stand_on"}
    assert {n: e["type"] for n, e in enc.items()} == {"T1": "head_on", "T2": "crossing_give_way", "T3": "crossing_stand_on"}


def test_vo_never_collides_and_re_decides_more_often_than_pvo(pvo, vo):
    """Remark 1 on the suite: VO's linear prediction invalidates its decisions; PVO's closed loop does not."""
    assert not any(r.metrics.collided for r in vo.values())
    assert sum(r.metrics.searches for r in vo.values()) > 2 * sum(r.metrics.searches for r in pvo.values())
    assert sum(r.metrics.small_alterations for r in vo.values()) > 2 * sum(r.metrics.small_alterations for r in pvo.values())
