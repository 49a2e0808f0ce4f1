"""Encounter classification (rules 13-15) with the default sectors."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from usvlab.contract.colregs import Encounter, EncounterSectors, classify
from usvlab.contract.kinematics import course_velocity


def one(own_pos, own_course, own_speed, tgt_pos, tgt_course, tgt_speed, sectors=None):
    va = course_velocity(own_speed, own_course)
    vb = course_velocity(tgt_speed, tgt_course)[None, :]
    return Encounter(classify(np.array(own_pos), own_course, va, np.array([tgt_pos]), np.array([tgt_course]), vb, sectors)[0])


@pytest.mark.parametrize(
    "target, expected",
    [
        (((200.0, 0.0), math.pi, 3.0), Encounter.HEAD_ON),  # Table 3 head-on
        (((30.0, 0.0), 0.0, 2.0), Encounter.OVERTAKING),  # Table 3 overtaking: own ship astern of a slower target
        (((-30.0, 0.0), 0.0, 6.0), Encounter.OVERTAKEN),
        (((100.0, 100.0), -math.pi / 2, 3.0), Encounter.CROSSING_GIVE_WAY),  # target on the starboard bow
        (((100.0, -100.0), math.pi / 2, 3.0), Encounter.CROSSING_STAND_ON),  # target on the port bow
        (((150.0, -50.0), 0.75 * math.pi, 3.0), Encounter.CROSSING_STAND_ON),  # Table 3 crossing, NED reading
    ],
)
def test_examples(target, expected):
    (pos, course, speed) = target
    assert one((0.0, 0.0), 0.0, 4.0, pos, course, speed) == expected


def test_head_on_sector_is_configurable():
    # 15 deg off the bow: crossing by default, head-on with a 20 deg sector
    pos = (200 * math.cos(math.radians(15)), 200 * math.sin(math.radians(15)))
    assert one((0, 0), 0.0, 4.0, pos, math.pi, 3.0) == Encounter.CROSSING_GIVE_WAY
    wide = EncounterSectors(head_on_bow_deg=20.0)
    assert one((0, 0), 0.0, 4.0, pos, math.pi, 3.0, wide) == Encounter.HEAD_ON


@given(
    st.floats(-math.pi, math.pi),
    st.floats(-math.pi, math.pi),
    st.floats(20, 300),
    st.floats(-math.pi, math.pi),
    st.floats(0.5, 6),
    st.tuples(st.floats(-1e3, 1e3), st.floats(-1e3, 1e3)),
)
def test_classification_invariant_under_rotation_and_translation(theta, bearing, rng, tgt_course, tgt_speed, shift):
    own_course = 0.3
    pos = (rng * math.cos(own_course + bearing), rng * math.sin(own_course + bearing))
    base = one((0.0, 0.0), own_course, 4.0, pos, tgt_course, tgt_speed)
    c, s = math.cos(theta), math.sin(theta)
    rpos = (c * pos[0] - s * pos[1] + shift[0], s * pos[0] + c * pos[1] + shift[1])
    moved = one(shift, own_course + theta, 4.0, rpos, tgt_course + theta, tgt_speed)
    # on a sector boundary (bearings, course difference, closing speed 0) rounding may go either way;
    # away from them the class is the same
    rel = math.degrees((bearing) % (2 * math.pi))
    rel_b = math.degrees((math.atan2(-pos[1], -pos[0]) - tgt_course) % (2 * math.pi))
    diff = math.degrees(abs(math.remainder(own_course - tgt_course, 2 * math.pi)))
    closing = np.dot(pos, course_velocity(4.0, own_course) - course_velocity(tgt_speed, tgt_course))
    away = (
        min(abs(rel - b) for b in (0, 10, 112.5, 180, 247.5, 350, 360)) > 1e-6
        and min(abs(rel_b - b) for b in (112.5, 247.5)) > 1e-6
        and abs(diff - 170.0) > 1e-6
        and abs(closing) > 1e-6
    )
    if away:
        assert base == moved
