"""The reward family: the built-in rewards ``path`` and ``colreg`` term by term, and the conformance check ``check_reward``.

The COLREG steps are built by hand in NED (x north, y east, headings clockwise from north, so a
turn to port is a negative heading change): the own ship at the origin heading north at 4 m/s and
one target in a known geometry, moved along straight lines.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import usvlab
from usvlab import ComponentParams, make_registry
from usvlab.contract.colregs import Encounter, classify
from usvlab.contract.families import ALL_FAMILIES
from usvlab.contract.learning import Reward, RewardEpisode, RewardStep
from usvlab.sim.registry import Registry
from usvlab.study.conformance import check_component
from usvlab_rewards import ColregReward, PathReward

DT = 0.5
D_MIN = 50.0
U_MAX = 6.0
QUARTER = 0.5 * math.pi
PATH_TERMS = ("progress", "collision", "grounding", "d_min", "cross_track")
COLREG_TERMS = ("port_turn", "crossed_ahead", "port_to_port", "stand_on")


@cache
def registry() -> Registry:
    return make_registry()


def build(kind: str, **params: float) -> Reward:
    """A reward from the registry, sized for one row and started."""
    reward = registry().build(Reward, kind, params)
    start(reward, 1)
    return reward


def episode(d_min: float = D_MIN, u_max: float = U_MAX) -> RewardEpisode:
    return RewardEpisode(np.array([[0.0, 0.0], [1000.0, 0.0]]), d_min, DT, u_max, 0.5)


def start(reward: Reward, n: int, episodes: list[RewardEpisode] | None = None) -> None:
    reward.reset(n)
    reward.start(list(range(n)), episodes or [episode() for _ in range(n)])


def step(
    own: tuple[float, float] = (0.0, 0.0),
    psi: float = 0.0,
    speed: float = 4.0,
    *,
    psi_before: float | None = None,
    speed_before: float | None = None,
    obstacles: tuple[tuple[float, float, float, float], ...] = (),
    progress: float = 0.0,
    cross_track: float = 0.0,
    collided: bool = False,
    grounded: bool = False,
    goal: bool = False,
    d_min: float = D_MIN,
) -> RewardStep:
    """One row: the own ship at ``own`` heading ``psi`` at ``speed`` (over ground, no drift), obstacles ``(x, y, course,
    speed)``; ``psi_before``/``speed_before`` the state the step started from (default: the same)."""
    psi_before = psi if psi_before is None else psi_before
    speed_before = speed if speed_before is None else speed_before
    m = len(obstacles)
    pos = np.array([[o[0], o[1]] for o in obstacles], dtype=float).reshape(1, m, 2)
    vel = np.array([[o[3] * math.cos(o[2]), o[3] * math.sin(o[2])] for o in obstacles], dtype=float).reshape(1, m, 2)
    return RewardStep(
        dt=DT,
        eta=np.array([[own[0], own[1], psi]]),
        nu=np.array([[speed, 0.0, 0.0]]),
        eta_before=np.array(
            [[own[0] - speed * DT * math.cos(psi_before), own[1] - speed * DT * math.sin(psi_before), psi_before]]
        ),
        nu_before=np.array([[speed_before, 0.0, 0.0]]),
        velocity=np.array([[speed * math.cos(psi), speed * math.sin(psi)]]),
        progress=np.array([progress]),
        cross_track=np.array([cross_track]),
        obstacle_position=pos,
        obstacle_velocity=vel,
        present=np.ones((1, m), dtype=bool),
        contact=np.full((1, m), 10.0),
        d_min=np.array([d_min]),
        collided=np.array([collided]),
        grounded=np.array([grounded]),
        goal=np.array([goal]),
    )


def rows(*steps: RewardStep) -> RewardStep:
    """One-row steps stacked into one step of as many rows, the obstacle slots padded with absent ones."""
    m = max(s.obstacle_position.shape[1] for s in steps)

    def pad(a: np.ndarray, fill: float | bool) -> np.ndarray:
        out = np.full((1, m, *a.shape[2:]), fill, dtype=a.dtype)
        out[:, : a.shape[1]] = a
        return out

    fields = {}
    for name in (
        "eta",
        "nu",
        "eta_before",
        "nu_before",
        "velocity",
        "progress",
        "cross_track",
        "d_min",
        "collided",
        "grounded",
        "goal",
    ):
        fields[name] = np.concatenate([getattr(s, name) for s in steps])
    fields["obstacle_position"] = np.concatenate([pad(s.obstacle_position, 0.0) for s in steps])
    fields["obstacle_velocity"] = np.concatenate([pad(s.obstacle_velocity, 0.0) for s in steps])
    fields["contact"] = np.concatenate([pad(s.contact, 0.0) for s in steps])
    fields["present"] = np.concatenate([pad(s.present, False) for s in steps])
    return RewardStep(dt=DT, **fields)


def term(reward: Reward, s: RewardStep, name: str) -> float:
    out = reward.terms(s)
    assert out[name].shape == (1,)
    return float(out[name][0])


def straight(t: float, *targets: tuple[float, float, float, float], **kw: float) -> RewardStep:
    """Time ``t`` of the own ship running north from the origin at 4 m/s and each target ``(x0, y0, course, speed)``
    on its straight course from its position at ``t = 0``."""
    moved = tuple((x + v * math.cos(c) * t, y + v * math.sin(c) * t, c, v) for x, y, c, v in targets)
    return step((4.0 * t, 0.0), obstacles=moved, **kw)


def run(reward: Reward, target: tuple[float, float, float, float], t0: float, t1: float, name: str) -> np.ndarray:
    """The term ``name`` of every step from ``t0`` to ``t1`` of :func:`straight`."""
    return np.array([term(reward, straight(t, target), name) for t in np.arange(t0, t1, DT)])


# --------------------------------------------------------------------------- the registry and the environment
def test_the_registry_offers_both_kinds_with_colreg_the_default():
    reg = registry()
    assert {"path", "colreg"} <= set(reg.names("reward"))
    assert type(reg.build(Reward, "colreg")) is ColregReward and type(reg.build(Reward, "path")) is PathReward
    assert ALL_FAMILIES["reward"].default == "colreg"
    assert tuple(PathReward.terms_of) == PATH_TERMS
    assert tuple(ColregReward.terms_of) == PATH_TERMS + COLREG_TERMS


def test_the_environments_reward_is_the_sum_of_its_terms():
    gymnasium = pytest.importorskip("gymnasium")
    from usvlab.app import gym as usvgym

    usvgym.register_envs()
    env = gymnasium.make(usvgym.ENV_ID, scenario="paper/head_on", reward="path", reward_params={"collision": 20})
    env.reset(seed=3)
    assert env.unwrapped.reward.params.collision == 20.0 and type(env.unwrapped.reward) is PathReward
    for _ in range(20):
        _, r, terminated, truncated, info = env.step(env.action_space.sample())
        assert set(info["reward_terms"]) == set(PATH_TERMS)
        assert r == pytest.approx(math.fsum(info["reward_terms"].values()), abs=1e-12)
        if terminated or truncated:
            break
    env.close()


# --------------------------------------------------------------------------- path
def test_progress_is_the_weight_times_the_progress():
    for w in (1.0, 2.5):
        reward = build("path", progress=w)
        for p in (0.004, -0.002, 0.0):
            assert term(reward, step(progress=p), "progress") == pytest.approx(w * p, abs=1e-15)


def test_collision_and_grounding_cost_their_weight_on_the_flagged_step_only():
    reward = build("path", collision=20.0, grounding=7.0)
    out = reward.terms(rows(step(), step(collided=True), step(grounded=True), step(collided=True, grounded=True)))
    assert out["collision"].tolist() == [0.0, -20.0, 0.0, -20.0]
    assert out["grounding"].tolist() == [0.0, 0.0, -7.0, -7.0]
    after = reward.terms(step())  # the step after: nothing (the environment flags the collision's step only)
    assert after["collision"][0] == 0.0 and after["grounding"][0] == 0.0


def test_the_d_min_term_is_zero_beyond_d_min_and_linear_inside():
    w = 3.0
    reward = build("path", d_min=w)
    for d in (D_MIN, 60.0, 400.0):
        assert term(reward, step(obstacles=((d, 0.0, 0.0, 0.0),)), "d_min") == 0.0
    for d in (0.0, 10.0, 25.0, 49.0):
        expected = -w * DT * (1.0 - d / D_MIN)
        assert term(reward, step(obstacles=((0.0, d, 1.0, 2.0),)), "d_min") == pytest.approx(expected, rel=1e-12, abs=1e-15)
    # the nearest obstacle counts, once
    two = step(obstacles=((30.0, 0.0, 0.0, 0.0), (0.0, 20.0, 0.0, 0.0)))
    assert term(reward, two, "d_min") == pytest.approx(-w * DT * (1.0 - 20.0 / D_MIN))
    assert term(reward, step(), "d_min") == 0.0  # no obstacle


def test_the_cross_track_term_saturates_at_its_scale():
    w, scale = 0.2, 500.0
    reward = build("path", cross_track=w, cross_track_scale=scale)
    for e in (0.0, 100.0, -250.0, 499.0):
        assert term(reward, step(cross_track=e), "cross_track") == pytest.approx(-w * DT * abs(e) / scale, abs=1e-15)
    for e in (500.0, -800.0, 1e6):
        assert term(reward, step(cross_track=e), "cross_track") == pytest.approx(-w * DT)


def test_weights_of_zero_switch_the_terms_off():
    for kind, names in (("path", PATH_TERMS), ("colreg", PATH_TERMS + COLREG_TERMS)):
        reward = registry().build(Reward, kind, dict.fromkeys(names, 0.0))
        start(reward, 2)
        for t, psi in ((0.0, 0.0), (0.5, -0.3), (1.0, 0.4)):
            kw = {"progress": 0.01, "cross_track": 300.0, "collided": True, "grounded": True}
            s = straight(t, HEAD_ON, psi=psi, psi_before=0.0, **kw)
            s = rows(s, step(obstacles=((5.0, 0.0, 0.0, 0.0),), psi=0.2, psi_before=0.0, speed_before=1.0))
            out = reward.terms(s)
            assert set(out) == set(names)
            assert all(np.all(v == 0.0) for v in out.values()), out


# --------------------------------------------------------------------------- colreg: head-on and crossing give-way
HEAD_ON = (300.0, 5.0, math.pi, 3.0)  # dead ahead, reciprocal course: d_CPA 5 m within 43 s


def test_the_geometry_of_the_tests_is_what_classify_says():
    own, v = np.zeros(2), np.array([4.0, 0.0])

    def code(x, y, course, speed):
        return Encounter(
            int(classify(own, 0.0, v, [[x, y]], [course], [[speed * math.cos(course), speed * math.sin(course)]])[0])
        )

    assert code(*HEAD_ON) is Encounter.HEAD_ON
    assert code(*GIVE_WAY) is Encounter.CROSSING_GIVE_WAY
    assert code(*STAND_ON) is Encounter.CROSSING_STAND_ON


def test_a_port_turn_at_risk_head_on_costs_its_share_of_a_quarter_turn():
    w = 2.0
    for dpsi in (-0.05, -0.2):
        reward = build("colreg", port_turn=w)
        assert term(reward, step(obstacles=(HEAD_ON,)), "port_turn") == 0.0  # at risk, classified, no turn
        turned = step(psi=dpsi, psi_before=0.0, obstacles=(HEAD_ON,))
        assert term(reward, turned, "port_turn") == pytest.approx(-w * abs(dpsi) / QUARTER, rel=1e-12)
    reward = build("colreg", port_turn=w)
    reward.terms(step(obstacles=(HEAD_ON,)))
    assert term(reward, step(psi=0.2, psi_before=0.0, obstacles=(HEAD_ON,)), "port_turn") == 0.0  # to starboard


def test_the_heading_change_wraps_at_south():
    reward = build("colreg")
    wrapped = step(psi=math.pi - 0.1, psi_before=-math.pi + 0.1, obstacles=((-300.0, 5.0, 0.0, 3.0),))  # heading south
    reward.terms(step(psi=-math.pi + 0.1, obstacles=((-300.0, 5.0, 0.0, 3.0),)))
    assert term(reward, wrapped, "port_turn") == pytest.approx(-0.2 / QUARTER, rel=1e-9)


def test_no_port_turn_penalty_without_a_risk():
    far = (420.0, 5.0, math.pi, 3.0)  # closing, but the CPA is 60 s away (t_max 50 s)
    clear = (300.0, 200.0, math.pi, 3.0)  # passing 200 m off (d_min 50 m)
    opening = (-100.0, 5.0, math.pi, 3.0)  # behind, going away
    for target in (far, clear, opening):
        reward = build("colreg")
        reward.terms(step(obstacles=(target,)))
        assert term(reward, step(psi=-0.01, psi_before=0.0, obstacles=(target,)), "port_turn") == 0.0
    # the horizon is t_max: with 80 s the far target is at risk
    reward = build("colreg", t_max=80.0)
    reward.terms(step(obstacles=(far,)))
    assert term(reward, step(psi=-0.01, psi_before=0.0, obstacles=(far,)), "port_turn") == pytest.approx(-0.01 / QUARTER)


def test_a_port_turn_once_the_risk_is_over_is_no_port_turn():
    """Back to the path after giving way to starboard: the encounter holds (not yet passed) but the risk is over."""
    reward = build("colreg")
    reward.terms(straight(0.0, HEAD_ON))  # head-on at risk
    away = 0.6  # turned to starboard: d_CPA now some 190 m
    assert term(reward, straight(5.0, HEAD_ON, psi=away, psi_before=away - 0.05), "port_turn") == 0.0
    assert term(reward, straight(5.5, HEAD_ON, psi=away - 0.1, psi_before=away), "port_turn") == 0.0
    assert reward.code[0, 0] == Encounter.HEAD_ON  # still classified


# on the starboard bow running west: d_CPA 16 m at t = 52.4 s, the own ship crosses its track line 20 m ahead at t = 50 s
GIVE_WAY = (200.0, 170.0, -0.5 * math.pi, 3.0)
# the same, but the own ship crosses 50 m astern of it (d_CPA 40 m)
ASTERN = (200.0, 100.0, -0.5 * math.pi, 3.0)


def test_a_port_turn_is_penalised_in_a_crossing_give_way():
    reward = build("colreg")
    reward.terms(straight(10.0, GIVE_WAY))
    assert term(reward, straight(10.5, GIVE_WAY, psi=-0.1, psi_before=0.0), "port_turn") == pytest.approx(-0.1 / QUARTER)


def test_crossing_ahead_of_a_give_way_target_costs_once():
    w = 3.0
    terms = run(build("colreg", crossed_ahead=w), GIVE_WAY, 10.0, 70.0, "crossed_ahead")
    (at,) = np.flatnonzero(terms)
    assert terms.sum() == -w and terms[at] == -w
    assert abs(10.0 + at * DT - 50.0) <= DT  # the step the own ship (4t north) passes the target's track line x = 200 m
    # astern of it, or ahead beyond crossing_range: nothing
    assert not run(build("colreg", crossed_ahead=w), ASTERN, 10.0, 70.0, "crossed_ahead").any()
    assert not run(build("colreg", crossed_ahead=w, crossing_range=15.0), GIVE_WAY, 10.0, 70.0, "crossed_ahead").any()


def test_crossing_the_track_line_astern_of_the_target_is_no_crossing_ahead():
    """Steps by hand, the target running west on the line x = 200 m: the own ship crosses it (before the CPA)
    5 m ahead of the target running north, or 50 m astern of it chasing it west."""
    west, north = -0.5 * math.pi, 0.0
    ahead = [((199.0, 0.0), north, 6.5), ((201.0, 0.0), north, 5.0)]  # (own position, heading, target's y)
    astern = [((190.0, 0.0), west, -48.5), ((205.0, 0.0), west, -50.0)]
    for steps, expected in ((ahead, -2.0), (astern, 0.0)):
        reward = build("colreg", crossed_ahead=2.0)
        reward.terms(step((40.0, 0.0), obstacles=((200.0, 130.0, west, 3.0),)))  # a crossing with the target to starboard
        assert reward.code[0, 0] == Encounter.CROSSING_GIVE_WAY
        got = [term(reward, step(own, psi, obstacles=((200.0, y, west, 3.0),)), "crossed_ahead") for own, psi, y in steps]
        assert got == [0.0, expected]


def test_a_track_line_crossed_before_the_encounter_began_is_no_crossing():
    west = -0.5 * math.pi
    reward = build("colreg")
    before = step((199.0, 0.0), obstacles=((200.0, 6.5, west, 3.0),), d_min=1.0)  # no risk (d_CPA 4.6 m > 1 m)
    assert term(reward, before, "crossed_ahead") == 0.0
    at_risk = step((201.0, 0.0), obstacles=((200.0, 5.0, west, 3.0),))  # across the line: a crossing begins
    assert term(reward, at_risk, "crossed_ahead") == 0.0
    assert reward.code[0, 0] == Encounter.CROSSING_GIVE_WAY


def test_crossing_ahead_of_a_stand_on_or_head_on_target_is_not_this_term():
    assert not run(build("colreg"), STAND_ON, 10.0, 70.0, "crossed_ahead").any()


# --------------------------------------------------------------------------- colreg: stand-on
STAND_ON = (200.0, -200.0, 0.5 * math.pi, 3.0)  # on the port bow running east: d_CPA 40 m at t = 56 s


def test_a_stand_on_vessel_pays_for_manoeuvring_until_it_may_act():
    w = 2.0
    reward = build("colreg", stand_on=w)
    assert term(reward, straight(10.0, STAND_ON), "stand_on") == 0.0  # classified at t_CPA 46 s, steady
    turned = straight(10.5, STAND_ON, psi=0.1, psi_before=0.0)  # t_CPA 45.5 s > 25 s, range 230 m > 80 m
    assert term(reward, turned, "stand_on") == pytest.approx(-w * 0.1 / QUARTER)
    slowed = straight(11.0, STAND_ON, speed_before=4.9)
    assert term(reward, slowed, "stand_on") == pytest.approx(-w * 0.9 / U_MAX)
    port = straight(11.5, STAND_ON, psi=-0.1, psi_before=0.0, speed_before=3.4)
    assert term(reward, port, "stand_on") == pytest.approx(-w * (0.1 / QUARTER + 0.6 / U_MAX))
    # t = 35 s: t_CPA 21 s <= stand_on_tcpa (25 s) with d_CPA 40 m < d_min: it may act, from now on
    assert term(reward, straight(35.0, STAND_ON, psi=0.05, psi_before=0.0), "stand_on") == 0.0
    assert term(reward, straight(35.5, STAND_ON, psi=0.3, psi_before=0.0, speed_before=2.0), "stand_on") == 0.0


def test_the_give_way_vessel_acting_gives_the_stand_on_vessel_no_licence():
    """t_CPA within stand_on_tcpa, but the target has turned to pass 70 m off (> d_min): keep standing on."""
    reward = build("colreg")
    reward.terms(straight(10.0, STAND_ON))
    gave_way = step((140.0, 0.0), psi=0.02, psi_before=0.0, obstacles=((200.0, -95.0, 0.5 * math.pi + 0.8, 3.0),))
    assert term(reward, gave_way, "stand_on") == pytest.approx(-0.02 / QUARTER)


def test_an_overtaken_vessel_stands_on():
    overtaking = (-90.0, 5.0, 0.0, 6.0)  # astern, 2 m/s faster: t_CPA 45 s, d_CPA 5 m
    reward = build("colreg")
    reward.terms(step(obstacles=(overtaking,)))
    assert reward.code[0, 0] == Encounter.OVERTAKEN
    assert term(reward, step(psi=0.1, psi_before=0.0, obstacles=(overtaking,)), "stand_on") == pytest.approx(-0.1 / QUARTER)


def test_an_absent_slot_holds_no_duty():
    """A stand-on encounter's slot becomes absent (``present`` false, zeros): no obstacle, nothing to stand on for."""
    reward = build("colreg")
    reward.terms(straight(10.0, STAND_ON))
    gone = vars(straight(30.0, STAND_ON, psi=0.1, psi_before=0.0))
    zeros = {
        "present": np.zeros((1, 1), dtype=bool),
        "obstacle_position": np.zeros((1, 1, 2)),
        "obstacle_velocity": np.zeros((1, 1, 2)),
    }
    gone = RewardStep(**{**gone, **zeros})
    assert term(reward, gone, "stand_on") == 0.0


def test_the_stand_on_range_lets_it_act_earlier():
    reward = build("colreg", stand_on_tcpa=1.0, stand_on_range=250.0)  # the range 233 m at t = 10 s
    reward.terms(straight(10.0, STAND_ON))
    assert term(reward, straight(10.5, STAND_ON, psi=0.1, psi_before=0.0), "stand_on") == 0.0
    strict = build("colreg", stand_on_tcpa=1.0, stand_on_range=10.0)
    strict.terms(straight(10.0, STAND_ON))
    assert term(strict, straight(40.0, STAND_ON, psi=0.1, psi_before=0.0), "stand_on") < 0.0  # t_CPA 16 s: not yet


def test_no_stand_on_duty_without_a_risk_or_while_giving_way_to_another():
    clear = (200.0, -400.0, 0.5 * math.pi, 3.0)  # passes 200 m ahead
    reward = build("colreg")
    reward.terms(straight(10.0, clear))
    assert term(reward, straight(10.5, clear, psi=0.1, psi_before=0.0), "stand_on") == 0.0
    # a head-on target at risk as well: rule 2(b), the give-way duty wins
    ahead = (340.0, 5.0, math.pi, 3.0)  # 300 m ahead at t = 10 s
    alone, both = build("colreg"), build("colreg")
    alone.terms(straight(10.0, STAND_ON))
    both.terms(straight(10.0, STAND_ON, ahead))
    assert term(alone, straight(10.5, STAND_ON, psi=0.1, psi_before=0.0), "stand_on") < 0.0
    assert term(both, straight(10.5, STAND_ON, ahead, psi=0.1, psi_before=0.0), "stand_on") == 0.0


# --------------------------------------------------------------------------- colreg: passing head-on
def test_a_head_on_target_opening_on_the_starboard_side_costs_port_to_port_once():
    w = 4.0
    starboard = run(build("colreg", port_to_port=w), (300.0, 20.0, math.pi, 3.0), 0.0, 80.0, "port_to_port")
    assert starboard.sum() == -w and np.count_nonzero(starboard) == 1
    (at,) = np.flatnonzero(starboard)
    assert 300.0 / 7.0 < at * DT < 300.0 / 7.0 + DT  # the step past the closest approach
    port = run(build("colreg", port_to_port=w), (300.0, -20.0, math.pi, 3.0), 0.0, 80.0, "port_to_port")
    assert not port.any()
    # a crossing target passed on the starboard side is no head-on
    assert not run(build("colreg", port_to_port=w), ASTERN, 0.0, 80.0, "port_to_port").any()


# --------------------------------------------------------------------------- colreg: memory per row
def test_start_clears_a_rows_memory():
    target = (300.0, 20.0, math.pi, 3.0)
    before, after = straight(0.0, target), straight(45.0, target)  # at risk head-on, then opened on the starboard side
    reward = build("colreg")
    reward.terms(before)
    assert term(reward, after, "port_to_port") == -1.0
    reward = build("colreg")
    reward.terms(before)
    reward.start([0], [episode()])
    assert term(reward, after, "port_to_port") == 0.0
    # the crossing's side of the track line too: the line crossed after a restart is no crossing
    reward = build("colreg")
    reward.terms(straight(49.5, GIVE_WAY))
    assert term(reward, straight(50.5, GIVE_WAY), "crossed_ahead") == -1.0
    reward = build("colreg")
    reward.terms(straight(49.5, GIVE_WAY))
    reward.start([0], [episode()])
    assert term(reward, straight(50.5, GIVE_WAY), "crossed_ahead") == 0.0
    # and a stand-on vessel's licence to act
    reward = build("colreg")
    reward.terms(straight(35.0, STAND_ON))  # may act already
    reward.start([0], [episode()])
    reward.terms(straight(10.0, STAND_ON))  # a new episode: standing on
    assert term(reward, straight(10.5, STAND_ON, psi=0.1, psi_before=0.0), "stand_on") < 0.0


def test_rows_do_not_influence_each_other():
    """Four rows stepped together (slots padded, other d_min and u_max) give each row's terms of its episode alone."""
    times = np.arange(10.0, 70.0, DT)
    episodes = [
        # head-on passed starboard to starboard after a port turn, d_min 35 m
        [straight(t - 10.0, (300.0, 20.0, math.pi, 3.0), psi=-0.05 * (t < 15), psi_before=0.0, d_min=35.0) for t in times],
        [straight(t, GIVE_WAY) for t in times],  # crossing ahead of a give-way target
        [  # two targets that stay put
            step((4.0 * t, 0.0), psi=0.05 * (t > 13), psi_before=0.0, obstacles=(HEAD_ON, STAND_ON), progress=0.001)
            for t in times
        ],
        # standing on (d_min 45 m), manoeuvring while the other rows give way
        [straight(t, STAND_ON, psi=0.05 * (t < 20), psi_before=0.0, speed_before=3.5, d_min=45.0) for t in times],
    ]
    setups = [episode(35.0, 5.0), episode(), episode(), episode(45.0, 8.0)]
    alone = []
    for ep, setup in zip(episodes, setups, strict=True):
        reward = registry().build(Reward, "colreg")
        start(reward, 1, [setup])
        alone.append([reward.terms(s) for s in ep])
    together = registry().build(Reward, "colreg")
    start(together, 4, setups)
    for k, steps in enumerate(zip(*episodes, strict=True)):
        out = together.terms(rows(*steps))
        for i in range(4):
            for name, v in alone[i][k].items():
                assert out[name][i] == v[0], (k, i, name)
    exercised = ((0, "port_to_port"), (0, "port_turn"), (1, "crossed_ahead"), (3, "stand_on"), (0, "d_min"), (2, "progress"))
    for i, name in exercised:
        assert any(a[name][0] != 0.0 for a in alone[i]), (i, name)  # the episodes do exercise the terms


def test_a_restart_clears_only_its_own_rows():
    target = (300.0, 20.0, math.pi, 3.0)
    reward = registry().build(Reward, "colreg")
    start(reward, 3)
    reward.terms(rows(*[straight(0.0, target)] * 3))  # all three at risk head-on
    reward.start([1], [episode()])
    assert reward.terms(rows(*[straight(45.0, target)] * 3))["port_to_port"].tolist() == [-1.0, 0.0, -1.0]


# --------------------------------------------------------------------------- properties on random steps
@st.composite
def random_episode(draw: st.DrawFn) -> list[RewardStep]:
    """A few consecutive steps of ``n`` rows with ``m`` obstacle slots (some absent) passing near the own ship."""
    n, m, k = draw(st.integers(1, 4)), draw(st.integers(0, 3)), draw(st.integers(1, 6))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    eta = np.column_stack([rng.uniform(-500, 500, (n, 2)), rng.uniform(-math.pi, math.pi, n)])
    nu = np.column_stack([rng.uniform(0, 6, n), rng.uniform(-0.3, 0.3, n), rng.uniform(-0.2, 0.2, n)])
    pos = eta[:, None, :2] + rng.uniform(-300, 300, (n, m, 2))
    course = np.arctan2(eta[:, None, 1] - pos[..., 1], eta[:, None, 0] - pos[..., 0]) + rng.normal(0, 0.3, (n, m))
    vel = rng.uniform(0, 6, (n, m, 1)) * np.stack([np.cos(course), np.sin(course)], axis=-1)
    present = rng.random((n, m)) < 0.75
    steps = []
    for _ in range(k):
        before, nu_before = eta, nu
        nu = nu_before + rng.normal(0, [0.3, 0.05, 0.1], (n, 3))
        velocity = np.column_stack([nu[:, 0] * np.cos(before[:, 2]), nu[:, 0] * np.sin(before[:, 2])])
        eta = np.column_stack([before[:, :2] + velocity * DT, before[:, 2] + nu[:, 2] * DT])
        pos = pos + vel * DT
        steps.append(
            RewardStep(
                dt=DT,
                eta=eta,
                nu=nu,
                eta_before=before,
                nu_before=nu_before,
                velocity=velocity,
                progress=rng.normal(0, 0.01, n) * (rng.random(n) < 0.8),
                cross_track=rng.normal(0, 500, n),
                obstacle_position=np.where(present[..., None], pos, 0.0),
                obstacle_velocity=np.where(present[..., None], vel, 0.0),
                present=present,
                contact=np.full((n, m), 10.0),
                d_min=rng.uniform(20, 100, n),
                collided=rng.random(n) < 0.1,
                grounded=rng.random(n) < 0.1,
                goal=rng.random(n) < 0.1,
            )
        )
    return steps


weights = st.fixed_dictionaries({name: st.just(0.0) | st.floats(0.01, 20.0) for name in PATH_TERMS + COLREG_TERMS})


@given(random_episode(), weights)
@settings(max_examples=60)
def test_random_steps_give_finite_terms_of_the_right_signs(episode_steps, w):
    path = registry().build(Reward, "path", {k: w[k] for k in PATH_TERMS})
    colreg = registry().build(Reward, "colreg", w)
    n = episode_steps[0].n
    start(path, n)
    start(colreg, n)
    for s in episode_steps:
        p, c = path.terms(s), colreg.terms(s)
        assert set(c) == set(PATH_TERMS + COLREG_TERMS) and set(p) == set(PATH_TERMS)
        for name, v in c.items():
            assert v.shape == (n,) and np.all(np.isfinite(v)), name
            if name != "progress":
                assert np.all(v <= 0.0), name
        for name in PATH_TERMS:
            np.testing.assert_array_equal(c[name], p[name])
        if w["progress"] > 0:
            np.testing.assert_array_equal(np.sign(c["progress"]), np.sign(s.progress))


# --------------------------------------------------------------------------- the conformance check
class WrongShape(PathReward):
    """Returns one number for all rows (test component)."""

    kind = "wrong_shape"

    def terms(self, step):
        return {k: np.atleast_1d(np.sum(v)) for k, v in super().terms(step).items()}


class Undeclared(PathReward):
    """Returns a term terms_of does not name, and misses one (test component)."""

    kind = "undeclared"

    def terms(self, step):
        out = super().terms(step)
        out["bonus"] = out.pop("progress")
        return out


class Nosy(PathReward):
    """Adds the mean progress of all rows (test component)."""

    kind = "nosy"

    def terms(self, step):
        out = super().terms(step)
        out["progress"] = out["progress"] + np.mean(step.progress)
        return out


class NoObstacles(PathReward):
    """Fails without obstacles (test component)."""

    kind = "needs_obstacles"

    def terms(self, step):
        out = super().terms(step)
        out["d_min"] = out["d_min"] + 0.0 * step.obstacle_position[:, 0, 0]
        return out


class Silent(Reward):
    """Declares no terms (test component)."""

    kind = "silent"

    class Params(ComponentParams):
        pass

    def terms(self, step):
        return {}


class NotFinite(PathReward):
    """An infinite cross-track term (test component)."""

    kind = "not_finite"

    def terms(self, step):
        out = super().terms(step)
        out["cross_track"] = out["cross_track"] + np.inf
        return out


class BrokenRewards:
    @usvlab.hookimpl
    def usvlab_register_rewards(self, register):
        for cls in (WrongShape, Undeclared, Nosy, NoObstacles, Silent, NotFinite):
            register(cls)


@pytest.fixture(scope="module")
def broken_registry():
    return make_registry([BrokenRewards()])


def test_the_built_in_rewards_conform():
    for kind in ("path", "colreg"):
        assert check_component(registry(), "reward", kind) == []


@pytest.mark.parametrize(
    ("kind", "expected"),
    [
        ("wrong_shape", "has shape (1,)"),
        ("undeclared", "missing ['progress'], undeclared ['bonus']"),
        ("nosy", "the terms of row 0 change when the other rows' inputs change"),
        ("needs_obstacles", "without obstacles (m = 0)"),
        ("silent", "terms_of must be a non-empty dict"),
        ("not_finite", "non-finite values"),
    ],
)
def test_a_broken_reward_is_caught(broken_registry, kind, expected):
    problems = check_component(broken_registry, "reward", kind)
    assert any(expected in p for p in problems), problems


WRONG_SHAPE_PLUGIN = """\
import numpy as np

import usvlab
from usvlab_rewards import PathReward


class OneNumber(PathReward):
    kind = "one_number"

    def terms(self, step):
        return {k: np.atleast_1d(np.sum(v)) for k, v in super().terms(step).items()}


@usvlab.hookimpl
def usvlab_register_rewards(register):
    register(OneNumber)
"""


def test_usvlab_check_covers_the_rewards_and_reports_a_broken_one(tmp_path, usvlab_cmd):
    import os

    dist = tmp_path / "one_number_reward-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: one-number-reward\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[usvlab]\none_number_reward = one_number_reward\n")
    (tmp_path / "one_number_reward.py").write_text(WRONG_SHAPE_PLUGIN)
    env = {**os.environ, "PYTHONPATH": str(tmp_path)}
    items = ["reward/path", "reward/colreg", "reward/one_number"]
    p = subprocess.run([*usvlab_cmd, "check", *items], capture_output=True, text=True, env=env, timeout=300)
    assert p.returncode == 1, p.stdout + p.stderr
    assert "ok   reward/path (usvlab" in p.stdout and "ok   reward/colreg (usvlab" in p.stdout
    assert "FAIL reward/one_number (one-number-reward 0.1)" in p.stdout and "has shape (1,)" in p.stdout
    assert "Traceback" not in p.stderr


# --------------------------------------------------------------------------- the documentation's example
def test_the_example_reward_of_the_documentation_works(tmp_path, monkeypatch):
    pytest.importorskip("gymnasium")
    page = (Path(__file__).resolve().parents[1] / "docs" / "rewards.md").read_text(encoding="utf-8")
    blocks = re.findall(r'^```python(?: title="(?P<title>[^"]+)")?\n(.*?)^```$', page, re.M | re.S)
    (module,) = [body for title, body in blocks if title == "my_rewards.py"]
    (trial,) = [body for _, body in blocks if "import my_rewards" in body]
    (tmp_path / "my_rewards.py").write_text(module, encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "my_rewards", raising=False)
    namespace: dict = {}
    exec(compile(trial, "docs/rewards.md", "exec"), namespace)  # the page's own check: it conforms
    env = namespace["env"]
    env.reset(seed=0)
    assert type(env.unwrapped.reward).kind == "cautious" and env.unwrapped.reward.params.closing == 1.0
    closing = []
    for _ in range(40):
        _, r, terminated, truncated, info = env.step(np.array([0.0, 0.2], dtype=np.float32))
        assert set(info["reward_terms"]) == {"progress", "closing", "collision"}
        assert r == pytest.approx(math.fsum(info["reward_terms"].values()), abs=1e-12)
        closing.append(info["reward_terms"]["closing"])
        if terminated or truncated:
            break
    assert min(closing) < 0.0  # the head-on target comes closer
    env.close()
