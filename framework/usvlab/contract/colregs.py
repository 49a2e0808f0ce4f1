"""Encounter classification under COLREG rules 13-15 (sectors configurable).

Defaults (see the documentation's "Conventions" page):

* head-on: target within ``head_on_bow_deg`` (10 deg) of own bow and the
  course difference within ``180 +- head_on_course_deg`` (10 deg);
* overtaking: own ship more than 22.5 deg abaft the target's beam (relative
  bearing of own ship from the target in ``[112.5, 247.5]`` deg) and closing;
* overtaken: the mirror case, target abaft own beam and closing;
* a target that does not move (below :data:`STILL_SPEED`) has no course: the own ship keeps
  out of its way, as when overtaking;
* crossing: otherwise; give-way with the target on own starboard side
  (relative bearing in ``(0, 112.5)`` deg), stand-on with it to port.
"""

from __future__ import annotations

import enum

import numpy as np
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field

from .cpa import cpa
from .kinematics import relative_bearing, wrap_angle

#: Below this speed (m/s) a target counts as not moving (it has no course to classify by).
STILL_SPEED = 1e-6


class Encounter(enum.IntEnum):
    HEAD_ON = 0
    OVERTAKING = 1
    OVERTAKEN = 2
    CROSSING_GIVE_WAY = 3
    CROSSING_STAND_ON = 4

    @property
    def label(self) -> str:
        return self.name.lower()


class EncounterSectors(BaseModel):
    """Angular sectors of the classification, in degrees."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    head_on_bow_deg: float = Field(10.0, ge=0, le=90, description="target within this angle of own bow (deg)")
    head_on_course_deg: float = Field(10.0, ge=0, le=90, description="course difference within 180 +- this (deg)")
    stern_sector_deg: float = Field(112.5, gt=90, lt=180, description="abaft the beam starts at this relative bearing (deg)")


def classify(
    p_a: ArrayLike,
    psi_a: float,
    v_a: ArrayLike,
    p_b: ArrayLike,
    psi_b: ArrayLike,
    v_b: ArrayLike,
    sectors: EncounterSectors | None = None,
) -> NDArray[np.int8]:
    """Encounter type of own ship A with each target B (``p_b`` shape ``(m, 2)``); returns ``(m,)`` codes.

    ``psi`` are headings (rad), ``v`` NED velocities (m/s).
    """
    s = sectors or EncounterSectors()
    p_a = np.asarray(p_a, dtype=float)
    p_b = np.atleast_2d(np.asarray(p_b, dtype=float))
    psi_b = np.atleast_1d(np.asarray(psi_b, dtype=float))
    v_b = np.atleast_2d(np.asarray(v_b, dtype=float))
    bearing_a = np.degrees(np.atleast_1d(relative_bearing(p_a, psi_a, p_b)))  # B seen from A
    bearing_b = np.degrees(np.atleast_1d(relative_bearing(p_b, psi_b, p_a)))  # A seen from B
    course_diff = np.degrees(np.abs(np.atleast_1d(wrap_angle(psi_a - psi_b))))
    dp = p_b - p_a
    closing = np.einsum("ij,ij->i", dp, np.asarray(v_a, dtype=float)[None, :] - v_b) > 0.0
    stern_lo, stern_hi = s.stern_sector_deg, 360.0 - s.stern_sector_deg

    out = np.where((bearing_a > 0.0) & (bearing_a < stern_lo), Encounter.CROSSING_GIVE_WAY, Encounter.CROSSING_STAND_ON)
    out = np.where((bearing_a >= stern_lo) & (bearing_a <= stern_hi) & closing, Encounter.OVERTAKEN, out)
    out = np.where((bearing_b >= stern_lo) & (bearing_b <= stern_hi) & closing, Encounter.OVERTAKING, out)
    ahead = (bearing_a <= s.head_on_bow_deg) | (bearing_a >= 360.0 - s.head_on_bow_deg)
    out = np.where(ahead & (course_diff >= 180.0 - s.head_on_course_deg), Encounter.HEAD_ON, out)
    # a target that does not move has no course: the own ship keeps out of its way, as when overtaking
    still = np.hypot(v_b[:, 0], v_b[:, 1]) < STILL_SPEED
    out = np.where(still, Encounter.OVERTAKING, out)
    return out.astype(np.int8)


class Role(enum.Enum):
    """The own ship's responsibility towards a target under rules 13-17."""

    GIVE_WAY = "give_way"  # head-on (rule 14) and crossing with the target to starboard (rule 15)
    STAND_ON = "stand_on"  # crossing with the target to port (rule 17)
    OVERTAKING = "overtaking"  # the own ship overtakes: keep out of the way (rule 13)
    OVERTAKEN = "overtaken"  # the own ship is overtaken: stand on (rules 13, 17)


ROLE_OF: dict[Encounter, Role] = {
    Encounter.HEAD_ON: Role.GIVE_WAY,
    Encounter.CROSSING_GIVE_WAY: Role.GIVE_WAY,
    Encounter.CROSSING_STAND_ON: Role.STAND_ON,
    Encounter.OVERTAKING: Role.OVERTAKING,
    Encounter.OVERTAKEN: Role.OVERTAKEN,
}


def role_of(code: int) -> Role:
    """The own ship's role in encounter ``code`` (an :class:`Encounter` value)."""
    return ROLE_OF[Encounter(int(code))]


class StandOnTrigger(BaseModel):
    """When a stand-on vessel may act (rule 17(a)(ii)): the give-way vessel evidently does not.

    With traffic that keeps its velocity the give-way vessel never acts, so this trigger decides
    when the own ship, as stand-on vessel, takes action of its own: once the closest approach
    of the present velocities is below ``d_min`` and either comes within ``tcpa`` seconds or the
    range is within ``range``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    tcpa: float = Field(25.0, gt=0, description="act when the closest approach is this near in time, s")
    range: float = Field(80.0, gt=0, description="act when the target is this near, m")


def stand_on_may_act(
    trigger: StandOnTrigger, p_a: ArrayLike, v_a: ArrayLike, p_b: ArrayLike, v_b: ArrayLike, d_min: float
) -> NDArray[np.bool_]:
    """Per target ``(m,)``: the stand-on vessel at ``p_a`` with velocity ``v_a`` may now act (see :class:`StandOnTrigger`).

    Positions ``[north, east]`` (m) and NED velocities (m/s): ``p_a``, ``v_a`` of shape ``(2,)``,
    ``p_b``, ``v_b`` of shape ``(m, 2)``.
    """

    p_b = np.atleast_2d(np.asarray(p_b, dtype=float))
    t, d = cpa(np.asarray(p_a, dtype=float)[None, :], np.asarray(v_a, dtype=float)[None, :], p_b, np.atleast_2d(v_b))
    rng = np.hypot(p_b[:, 0] - float(np.asarray(p_a)[0]), p_b[:, 1] - float(np.asarray(p_a)[1]))
    return np.asarray((d < d_min) & (((t >= 0.0) & (t <= trigger.tcpa)) | (rng <= trigger.range)))
