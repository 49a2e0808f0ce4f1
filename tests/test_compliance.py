"""COLREG compliance scores on hand-built trajectories whose right answer is obvious."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from usvlab.contract.extensions import Metric, RunRecord
from usvlab.sim.config import resolve_scenario

DT = 0.5
U = 5.0


def track(turn_deg: float, at: float, duration: float = 120.0, speed_factor: float = 1.0, rate_deg: float = 5.0):
    """Own ship from the origin heading north at 5 m/s; from ``at`` s it turns by ``turn_deg`` at ``rate_deg``/s."""
    t = np.arange(0.0, duration + DT / 2, DT)
    psi = np.radians(np.clip((t - at) * rate_deg, 0.0, abs(turn_deg)) * math.copysign(1.0, turn_deg)) if turn_deg else 0 * t
    u = np.where(t >= at, U * speed_factor, U)
    x = np.concatenate([[0.0], np.cumsum(u[:-1] * np.cos(psi[:-1]) * DT)])
    y = np.concatenate([[0.0], np.cumsum(u[:-1] * np.sin(psi[:-1]) * DT)])
    return t, x, y, psi, u


def record(registry, own, target_start, target_course_deg, target_speed):
    t, x, y, psi, u = own
    chi = math.radians(target_course_deg)
    bx = target_start[0] + target_speed * math.cos(chi) * t
    by = target_start[1] + target_speed * math.sin(chi) * t
    df = pd.DataFrame(
        {
            "t": t, "x": x, "y": y, "psi": psi, "u": u, "v": 0.0, "r": np.gradient(psi, DT),
            "obs.T1.x": bx, "obs.T1.y": by, "obs.T1.course": chi, "obs.T1.speed": target_speed,
            "obs.T1.distance": np.hypot(bx - x, by - y),
        }
    )  # fmt: skip
    sc = resolve_scenario(
        {
            "name": "hand_built",
            "duration": float(t[-1]),
            "dt": DT,
            "own_ship": {"position": [0.0, 0.0], "heading": 0.0, "speed": U, "waypoints": [[0.0, 0.0], [1000.0, 0.0]]},
            "obstacles": [
                {"name": "T1", "position": list(target_start), "heading_deg": target_course_deg, "speed": target_speed}
            ],
        },
        source="test",
        registry=registry,
    )
    return RunRecord(sc, df, 0.0, registry)


@pytest.fixture(scope="module")
def colregs(shared_registry):
    return shared_registry.build(Metric, "colregs", {})


def head_on(registry, turn_deg, at=15.0):
    # meets at 60 s, 300 m north: the risk (TCPA <= t_max = 50 s, DCPA <= d_min) starts at 10 s
    return record(registry, track(turn_deg, at), (600.0, 0.0), 180.0, U)


def test_a_clear_early_starboard_turn_in_a_head_on_passes(shared_registry, colregs):
    out = colregs.compute(head_on(shared_registry, 35.0))
    e = out["colregs"]["T1"]
    assert (e["type"], e["role"]) == ("head_on", "give_way")
    assert e["to_starboard"] == 1.0 and e["passing_side"] == "port"
    assert out["colreg_rule14"] == 1.0 and out["colreg_rule16"] == 1.0 and out["colreg_rule8"] == 1.0
    assert out["give_way_starboard"] is True and out["colreg_score"] == 1.0


def test_a_port_turn_in_a_head_on_fails_rule_14(shared_registry, colregs):
    out = colregs.compute(head_on(shared_registry, -35.0))
    e = out["colregs"]["T1"]
    assert e["to_starboard"] == 0.0 and e["passing_side"] == "starboard"
    assert out["colreg_rule14"] == 0.0 and out["give_way_starboard"] is False
    assert out["colreg_score"] < 1.0


def test_a_late_small_turn_is_neither_early_nor_readily_apparent(shared_registry, colregs):
    late = colregs.compute(head_on(shared_registry, 10.0, at=50.0))["colregs"]["T1"]
    assert late["early"] < 0.5 and late["readily_apparent"] == pytest.approx(10.0 / 30.0, abs=0.02)
    assert colregs.compute(head_on(shared_registry, 10.0, at=50.0))["colreg_rule16"] < 0.5


def test_no_action_as_give_way_scores_zero_for_rule_16(shared_registry, colregs):
    out = colregs.compute(head_on(shared_registry, 0.0))
    assert out["colregs"]["T1"]["action_time"] is None
    assert out["colreg_rule16"] == 0.0 and out["colreg_rule8"] < 0.5


def stand_on(registry, turn_deg, at=15.0):
    # a target from the port side crossing to starboard (course 90 deg), passing 20 m ahead of the
    # own ship at 60 s: a risk (d_min 20 m) but no collision (hulls 8 m), so the rules are scored
    return record(registry, track(turn_deg, at), (320.0, -240.0), 90.0, 4.0)


def test_a_stand_on_vessel_that_keeps_course_and_speed_passes(shared_registry, colregs):
    out = colregs.compute(stand_on(shared_registry, 0.0))
    e = out["colregs"]["T1"]
    assert (e["type"], e["role"]) == ("crossing_stand_on", "stand_on")
    assert e["kept_course_and_speed"] == 1.0 and out["colreg_rule17"] == 1.0 and out["stand_on_kept"] is True


def test_a_stand_on_vessel_that_turns_early_fails_rule_17(shared_registry, colregs):
    out = colregs.compute(stand_on(shared_registry, 40.0))
    assert out["colregs"]["T1"]["kept_course_and_speed"] == 0.0
    assert out["colreg_rule17"] == 0.0 and out["stand_on_kept"] is False


def test_a_stand_on_vessel_that_slows_down_early_fails_rule_17(shared_registry, colregs):
    rec = record(shared_registry, track(0.0, 15.0, speed_factor=0.4), (320.0, -240.0), 90.0, 4.0)
    assert colregs.compute(rec)["colreg_rule17"] == 0.0


def test_crossing_ahead_of_a_give_way_target_fails_rule_15(shared_registry, colregs):
    # a target from starboard (course 270 deg); turning to port takes the own ship across its bow
    ahead = colregs.compute(record(shared_registry, track(-40.0, 15.0), (300.0, 240.0), 270.0, 4.0))
    astern = colregs.compute(record(shared_registry, track(60.0, 15.0), (300.0, 240.0), 270.0, 4.0))
    assert ahead["colregs"]["T1"]["type"] == "crossing_give_way"
    assert ahead["colregs"]["T1"]["crossed_ahead"] is True and ahead["colreg_rule15"] == 0.0
    assert astern["colregs"]["T1"]["crossed_ahead"] is False and astern["colreg_rule15"] == 1.0


def test_a_target_that_never_poses_a_risk_is_not_scored(shared_registry, colregs):
    out = colregs.compute(record(shared_registry, track(0.0, 0.0), (600.0, 300.0), 180.0, U))
    assert out["colregs"]["T1"]["risk"] is False
    assert out["colreg_score"] is None and out["encounter"] == "none"


def test_thresholds_are_parameters(shared_registry):
    strict = shared_registry.build(Metric, "colregs", {"early_tcpa": 59.0, "late_tcpa": 58.0})
    rec = head_on(shared_registry, 35.0)
    assert strict.compute(rec)["colregs"]["T1"]["early"] == 0.0


def test_a_give_way_duty_to_another_vessel_ends_the_stand_on_hold(shared_registry, colregs):
    # stand-on to T1 (from port) and give-way to T2 (head-on) at once: the turn for T2 is no breach of rule 17
    own = track(35.0, 15.0)
    rec = record(shared_registry, own, (300.0, -240.0), 90.0, 4.0)
    t, x, y = own[0], own[1], own[2]
    rec.trajectory = rec.trajectory.assign(
        **{"obs.T2.x": 600.0 - U * t, "obs.T2.y": 0.0, "obs.T2.course": math.pi, "obs.T2.speed": U}
    )
    rec.trajectory["obs.T2.distance"] = np.hypot(rec.trajectory["obs.T2.x"] - x, -y)
    rec.scenario = rec.scenario.with_changes(
        {"obstacles": [*[o.model_dump() for o in rec.scenario.obstacles],
                       {"name": "T2", "position": [600.0, 0.0], "heading_deg": 180.0, "speed": U}]},
        registry=shared_registry,
    )  # fmt: skip
    out = colregs.compute(rec)
    assert out["colregs"]["T2"]["role"] == "give_way" and out["colregs"]["T1"]["role"] == "stand_on"
    assert out["colregs"]["T1"]["give_way_elsewhere_at"] is not None
    assert out["colregs"]["T1"]["kept_course_and_speed"] == 1.0
    alone = colregs.compute(record(shared_registry, own, (300.0, -240.0), 90.0, 4.0))
    assert alone["colregs"]["T1"]["kept_course_and_speed"] == 0.0  # the same turn without the other duty
