"""Closed-loop seamanship of pvo with its defaults (docs/seamanship.md): what a seaman would not accept.

Each test runs a whole encounter and asserts something the policy got wrong before: it overtook a
slower vessel and then held its course past the goal; it crossed an overtaken vessel's track astern
of it; as stand-on vessel to two crossing vessels it altered course 17 times; it handed back to the
path with a constant-course prediction of the guidance and came within 20.7 m of a crossing vessel
(d_min 20 m, safety margin 2 m).  The encounters other than the canonical one are COLREG encounters
drawn by ``usvlab generate colreg --seed 1 --set targets=[1,3]`` (scenarios 255, 684 and 557 of
1,000), restated here on the canonical own ship and its 800 m route.
"""

import math
from pathlib import Path

import numpy as np
import pytest

import usvlab
from usvlab.sim.registry import default_registry
from usvlab.study.montecarlo import load_spec, samples

pytestmark = pytest.mark.slow

CANONICAL = Path(__file__).resolve().parents[1] / "scenarios" / "canonical"
D_MIN, SAFETY_MARGIN = 20.0, 2.0


def encounter(name, obstacles):
    """A generated COLREG encounter: the canonical own ship at 5 m/s on an 800 m route north, these targets
    ``(north, east, heading rad, speed m/s)``, the run ended at the goal (passed or reached)."""
    return usvlab.resolve_scenario(
        {
            "name": name,
            "duration": 240.0,
            "dt": 0.1,
            "d_min": D_MIN,
            "own_ship": {"position": [0.0, 0.0], "heading": 0.0, "speed": 5.0, "waypoints": [[0.0, 0.0], [800.0, 0.0]]},
            "obstacles": [
                {"name": f"T{i + 1}", "position": [x, y], "heading": h, "speed": u} for i, (x, y, h, u) in enumerate(obstacles)
            ],
            "engine": {"stop_at_goal": True},
            "components": {"avoidance": {"kind": "pvo"}, "guidance": {"kind": "los", "params": {"switch_on_passing": True}}},
        }
    )


def test_an_overtaking_vessel_returns_to_the_route_and_reaches_its_goal():
    """A vessel 30 % slower on the route to the goal and beyond, one crossing from starboard meanwhile: past and
    clear, back to the route ahead of it, at the goal within 1.5 times the nominal 120 s (before: a course kept
    past the goal, never reached)."""
    r = usvlab.run(CANONICAL / "overtaking_70pct__give_way_315.yaml")
    m, df = r.metrics, r.trajectory
    assert m.reached_goal and m.time_to_goal is not None and m.time_to_goal <= 1.5 * 120.0
    assert not m.collided and m.min_distance >= D_MIN + SAFETY_MARGIN / 2
    last = df.index[df["avoiding"]].max()
    assert df.loc[last, "x"] >= df.loc[last, "obs.T1.x"] + D_MIN - 1.0  # handed back once ahead of the slower vessel


def test_an_overtaken_vessel_is_passed_on_one_side_only():
    """Overtaking a slow vessel on an oblique course: the own ship keeps to one side of its track while it passes
    (before: it crossed the track 40 m astern of it to pass on the other side)."""
    r = usvlab.run(encounter("overtaking_255", [(194.748, 43.931, -0.31489, 2.0796)]))
    df = r.trajectory
    c = df["obs.T1.course"].to_numpy()
    dx, dy = df["x"].to_numpy() - df["obs.T1.x"].to_numpy(), df["y"].to_numpy() - df["obs.T1.y"].to_numpy()
    along, across = dx * np.cos(c) + dy * np.sin(c), -dx * np.sin(c) + dy * np.cos(c)
    passing = (along > -40.0) & (along < 20.0) & (np.abs(across) > 1.0)
    assert passing.any() and (along > 20.0).any()  # it did pass
    assert len(set(np.sign(across[passing]).tolist())) == 1
    assert r.metrics.reached_goal and r.metrics.min_distance >= D_MIN + SAFETY_MARGIN / 2


def test_a_stand_on_vessel_to_two_crossing_vessels_alters_course_a_few_times():
    """Two vessels crossing from port, the own ship stand-on to both: at most 6 alterations (before: 17), and an
    action that is readily apparent (rule 8(b)): a course alteration, or the speed cut by at least half (this one
    slows from 5 to 2.5 m/s on its course)."""
    r = usvlab.run(encounter("stand_on_684", [(347.746, -212.304, 1.80126, 3.5384), (26.456, -288.813, 0.8952, 7.1943)]))
    m = r.metrics
    assert {e["role"] for e in m.encounters.values()} == {"stand_on"}
    assert m.course_alterations <= 6
    assert m.course_alterations >= 1 or float(r.trajectory["u_d"].min()) <= 0.5 * 5.0 + 1e-9
    assert m.reached_goal and not m.collided and m.min_distance >= D_MIN + SAFETY_MARGIN / 2


def test_the_safety_margin_holds_in_the_closed_loop():
    """Give way to a vessel crossing from starboard: the closest approach is at least d_min + safety_margin / 2
    (before: the hand-back predicted the guidance as a constant course and the run came to 20.7 m)."""
    r = usvlab.run(encounter("give_way_557", [(28.626, 303.709, -0.8686, 7.1763)]))
    m = r.metrics
    assert m.encounters["T1"]["role"] == "give_way"
    assert m.min_distance >= D_MIN + SAFETY_MARGIN / 2
    heading = np.degrees(usvlab.wrap_angle(r.trajectory["psi"].to_numpy()))
    assert heading.max() >= 30.0 - 1e-6 and math.isfinite(m.min_distance)


def test_a_change_of_speed_alone_predicted_until_the_speed_settles_avoids_a_series_of_small_alterations():
    """Random encounter 79 of ``scenarios/montecarlo/random_encounters.yaml``: the search chose to slow the ship from
    4 to 3.5 m/s on its heading.  With the paper's criterion (the default) such a candidate is accomplished at once,
    at the present speed, so every speed on the present heading looks alike to the search, and each later check,
    made as the speed falls, finds the decision at risk: 9 alterations of 2-4 deg.  Predicted until the speed
    settles (``speed_tolerance: 0.3``), at most 6.  The screen of that prediction's transient has tests of its own
    (``tests/test_policies.py``)."""
    spec_path = Path(__file__).resolve().parents[1] / "scenarios" / "montecarlo" / "random_encounters.yaml"
    drawn = samples(load_spec(spec_path), default_registry(), relative_to=spec_path.parent)[79]
    assert drawn.name == "random_encounters_0079" and drawn.components.avoidance.kind == "pvo"
    paper = usvlab.run(drawn).metrics
    assert paper.course_alterations > 6  # the series this option is for
    m = usvlab.run(drawn, ["components.avoidance.params.speed_tolerance=0.3"]).metrics
    assert 1 <= m.course_alterations <= 6
    assert m.reached_goal and not m.collided and m.min_distance >= drawn.d_min + SAFETY_MARGIN / 2
