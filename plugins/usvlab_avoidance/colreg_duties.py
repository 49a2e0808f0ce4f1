"""The own ship's COLREG duties towards each obstacle (rules 8 and 13-17) for the VO search policies.

One :class:`ObstacleRecord` per obstacle keeps what the duties depend on until the obstacle is
past and clear (opening and free of risk): the encounter, latched at its first risk; whether the
own ship, as stand-on vessel, may now act (rule 17(a)(ii), :class:`usvlab.contract.colregs.StandOnTrigger`);
the side on which it is passed; whether the own ship has already acted for it (a renewed risk is
met by a correction, not by a new first action, rule 8).  :class:`ColregDuties` turns the records
into the constraints of the search:

* give-way (head-on, crossing from starboard; rules 14-16): no ``V2`` (no crossing ahead, pass
  port to port), no alteration to port, a readily apparent first action (rule 8);
* overtaking (rule 13): keep out of the way until past and clear, on one side;
* stand-on (crossing from port, being overtaken; rule 17): no action until the trigger fires,
  then no alteration to port for a vessel on the own port side (17(c)).

With ``colreg_duties: paper`` only Step 1 of the paper remains: the restricted encounters'
``V2`` excluded, every obstacle acted for at once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from usvlab import Array, AvoidanceDecision, Obstacles
from usvlab.contract.colregs import Encounter, EncounterSectors, Role, StandOnTrigger, classify, role_of, stand_on_may_act
from usvlab.contract.cpa import collision_risk, cpa
from usvlab.contract.kinematics import course_velocity, ned_velocity, relative_bearing, wrap_angle

from .screening import GuidancePath
from .velocity_obstacle import V1_MOVING_AWAY, partition

#: A heading this far to port of the duty's reference (rad) is an alteration to port (the compliance metric's 5 deg,
#: less a margin for the prediction).
PORT_TOLERANCE = math.radians(3.0)

#: Encounters whose give-way duties restrict the side of passing and the direction of the alteration.
SIDE_RESTRICTED = frozenset((int(Encounter.HEAD_ON), int(Encounter.CROSSING_GIVE_WAY)))
#: Encounters in which the own ship is the stand-on vessel (rule 17).
STAND_ON_CODES = frozenset(int(c) for c in Encounter if role_of(c) in (Role.STAND_ON, Role.OVERTAKEN))


def opening(eta: Array, v_own: Array, obstacles: Obstacles) -> np.ndarray:
    """Per obstacle: past the closest approach, the range opening (present velocities)."""
    dp = obstacles.position - eta[None, :2]
    dv = obstacles.velocity - v_own[None, :]
    return np.asarray(np.einsum("ij,ij->i", dp, dv) > 0.0)


def in_stern_sector(eta: Array, obstacles: Obstacles, sectors: EncounterSectors) -> np.ndarray:
    """Per obstacle: seen more than 22.5 deg abaft the own beam (the sectors' stern sector)."""
    bearing = np.degrees(np.atleast_1d(relative_bearing(eta[:2], eta[2], obstacles.position)))
    lo = sectors.stern_sector_deg
    return np.asarray((bearing >= lo) & (bearing <= 360.0 - lo))


@dataclass
class ObstacleRecord:
    """What the own ship keeps about one obstacle until it is past and clear.

    Attributes
    ----------
    encounter
        The :class:`usvlab.contract.colregs.Encounter` code latched at the obstacle's first risk (``None``:
        none latched).
    may_act
        As stand-on vessel, the own ship may act for it (the trigger has fired).
    side
        The partition label (``V2``/``V3``) of the side it is passed on, 0 while none is chosen.
    acted
        The own ship has acted for it (its next action is a correction, not a first action).
    heading
        The own heading (rad) when its duty began (a give-way encounter latched, a stand-on vessel allowed to
        act): no alteration to port is one that leaves the own heading to port of this.
    """

    encounter: int | None = None
    may_act: bool = False
    side: int = 0
    acted: bool = False
    heading: float | None = None


@dataclass(frozen=True)
class DutySettings:
    """What the duties read of the parameters.

    Attributes
    ----------
    rules
        The responsibilities of rules 8 and 13-17 (``colreg_duties: rules``); else Step 1 alone.
    colregs
        Restrict ``V_c`` at all (side of passing, direction of the alteration).
    restricted_codes
        With Step 1 alone, the encounters whose ``V2`` is excluded (``restricted_encounters``).
    sectors, stand_on
        The encounter sectors and the stand-on trigger.
    d_min
        The safe distance (m) the stand-on trigger uses.
    """

    rules: bool
    colregs: bool
    restricted_codes: np.ndarray
    sectors: EncounterSectors
    stand_on: StandOnTrigger
    d_min: float


class ColregDuties:
    """The roles per obstacle and the side constraints they put on the search (see the module docstring)."""

    def __init__(self, settings: DutySettings) -> None:
        self.settings = settings
        self.records: dict[str, ObstacleRecord] = {}

    # -- the records -----------------------------------------------------------------------
    def _record(self, name: str) -> ObstacleRecord:
        rec = self.records.get(name)
        if rec is None:
            rec = self.records[name] = ObstacleRecord()
        return rec

    def _code(self, name: str) -> int:
        rec = self.records.get(name)
        return -1 if rec is None or rec.encounter is None else rec.encounter

    def encounter(self, name: str) -> str | None:
        """The encounter latched for obstacle ``name``, if any."""
        code = self._code(name)
        return None if code < 0 else Encounter(code).label

    @property
    def any_latched(self) -> bool:
        """Some obstacle has an encounter latched."""
        return any(rec.encounter is not None for rec in self.records.values())

    def forget_encounters(self) -> None:
        """Forget every latched encounter and stand-on trigger; the sides of passing and the actions stay."""
        for rec in self.records.values():
            rec.encounter, rec.may_act = None, False

    def _classify(self, eta: Array, nu: Array, obstacles: Obstacles) -> list[int]:
        o = obstacles
        codes = classify(eta[:2], eta[2], ned_velocity(eta, nu), o.position, o.course, o.velocity, self.settings.sectors)
        return [int(c) for c in codes]

    def latch(self, eta: Array, nu: Array, obstacles: Obstacles, risk: np.ndarray, reference: float | None = None) -> np.ndarray:
        """Encounter code per obstacle (``-1`` for none), classified at its first risk and kept until it is past
        and clear; a give-way duty's reference heading (:meth:`port_limit`) is ``reference`` (rad; the heading the
        present avoidance began from), else the present heading."""
        names = obstacles.names
        if any(r and self._code(n) < 0 for n, r in zip(names, risk)):
            for n, code, r in zip(names, self._classify(eta, nu, obstacles), risk):
                if r:
                    rec = self._record(n)
                    if rec.encounter is None:
                        rec.encounter = code
                        if code in SIDE_RESTRICTED:
                            rec.heading = float(eta[2]) if reference is None else reference
        return np.array([self._code(n) for n in names], dtype=np.int8)

    def latch_all(self, eta: Array, nu: Array, obstacles: Obstacles) -> None:
        """Latch the encounter of every obstacle not latched yet (Step 1 read literally)."""
        if any(self._code(n) < 0 for n in obstacles.names):
            for n, code in zip(obstacles.names, self._classify(eta, nu, obstacles)):
                rec = self._record(n)
                if rec.encounter is None:
                    rec.encounter = code

    def release(self, eta: Array, v_own: Array, obstacles: Obstacles, risk: np.ndarray) -> None:
        """Forget every obstacle that is past and clear (opening, no risk): its record goes."""
        for n, o, r in zip(obstacles.names, opening(eta, v_own, obstacles), risk):
            if o and not r:
                self.records.pop(n, None)

    # -- roles -----------------------------------------------------------------------------
    def _may_act(self, name: str) -> bool:
        rec = self.records.get(name)
        return rec is not None and rec.may_act

    def acting(self, eta: Array, v_own: Array, obstacles: Obstacles, codes: np.ndarray, risk: np.ndarray) -> np.ndarray:
        """Obstacles the own ship acts for: give-way and overtaking always, stand-on once the trigger fires."""
        s = self.settings
        names = obstacles.names
        if not s.rules:
            return np.ones(len(obstacles), dtype=bool)
        stand_on = np.array([int(c) in STAND_ON_CODES for c in codes.tolist()])
        pending = stand_on & risk & np.array([not self._may_act(n) for n in names])
        if pending.any():
            fire = stand_on_may_act(s.stand_on, eta[:2], v_own, obstacles.position, obstacles.velocity, s.d_min)
            for n, pe, f in zip(names, pending, fire):
                if pe and f:
                    rec = self._record(n)
                    rec.may_act, rec.heading = True, float(eta[2])
        return np.array([not so or self._may_act(n) for n, so in zip(names, stand_on)])

    # -- constraints on the search ---------------------------------------------------------------
    def restricted(self, codes: np.ndarray, acting: np.ndarray) -> np.ndarray:
        """Per obstacle: its ``V2`` (passing it to starboard) is excluded from ``V_c``."""
        s = self.settings
        if s.rules:
            out = np.array([bool(a) and int(c) in SIDE_RESTRICTED for a, c in zip(acting, codes)])
        else:
            out = np.isin(codes, s.restricted_codes)
        if not s.colregs:
            out[:] = False
        return out

    def restricted_latched(self, names: tuple[str, ...]) -> np.ndarray:
        """:meth:`restricted` by the latched encounters alone (Step 1 read literally, every one latched)."""
        s = self.settings
        out = np.array([self._code(n) in s.restricted_codes for n in names], dtype=bool)
        if not s.colregs:
            out[:] = False
        return out

    def no_port_turn(self, eta: Array, obstacles: Obstacles, codes: np.ndarray, acting: np.ndarray, review: bool) -> np.ndarray:
        """Obstacles for which an alteration to port is not allowed: give-way head-on and crossing (rules 14-15),
        and stand-on vessels acting for a target on the own port side (rule 17(c)); see :meth:`port_limit` for
        what counts as one.

        The direction of the alteration is asked of the action and its corrections; a ``review``
        that lets go of a course leading nowhere (back towards the path) may turn to port for a
        vessel once it is in the own stern sector (more than 22.5 deg abaft the beam), keeping
        the side of passing.
        """
        s = self.settings
        out = np.zeros(len(obstacles), dtype=bool)
        if not (s.rules and s.colregs):
            return out
        port = np.atleast_1d(relative_bearing(eta[:2], eta[2], obstacles.position)) > math.pi
        for j, (c, a) in enumerate(zip(codes, acting)):
            if c < 0 or not a:
                continue
            out[j] = int(c) in SIDE_RESTRICTED or (int(c) in STAND_ON_CODES and bool(port[j]))
        if review:
            out &= ~in_stern_sector(eta, obstacles, s.sectors)
        return out

    def port_limit(self, eta: Array, v_own: Array, obstacles: Obstacles, no_port: np.ndarray) -> float:
        """The smallest course offset (rad) from the present heading a search may take: no course to port of the
        heading at which the duty towards any ``no_port`` obstacle began (0 for one without: the present heading).
        A course back towards that heading (a parallel course after a starboard alteration) is not an alteration
        to port; one beyond it is.  While a vessel to which the own ship is the stand-on vessel and which has not
        yet failed to act approaches from forward of the own port quarter, no turn to port at all (0): the own
        ship holds its course towards it (rule 17(a)(i)) and does not turn towards it (17(c))."""
        names = obstacles.names
        port = np.atleast_1d(relative_bearing(eta[:2], eta[2], obstacles.position)) > math.pi
        port &= ~in_stern_sector(eta, obstacles, self.settings.sectors) & ~opening(eta, v_own, obstacles)
        for n, p in zip(names, port):
            rec = self.records.get(n)
            if p and rec is not None and rec.encounter in STAND_ON_CODES and not rec.may_act:
                return 0.0
        limit = -math.pi
        for n, np_ in zip(names, no_port):
            if np_:
                limit = max(limit, float(wrap_angle(self._reference(n, float(eta[2])) - float(eta[2]))))
        return limit

    def port_turn_at_risk(
        self, eta: Array, nu: Array, path: GuidancePath, obstacles: Obstacles, codes: np.ndarray, t_max: float
    ) -> np.ndarray:
        """Per obstacle to which the own ship gives way (head-on, crossing) or stands on (crossing, being
        overtaken), by its latched encounter or, for one not latched, by its encounter now: somewhere on ``path``
        the own heading is to port of its reference (by more than the tolerance) while the collision risk of
        eq. (5) exists on the velocities there (``d_min``, ``t_max`` s).  The reference is the heading the
        give-way duty began with, the present heading for a stand-on vessel (which keeps its course, rule
        17(a)(i), and does not turn to port for a vessel on its port side, 17(c)).  A return to the path that way
        would be an alteration to port at risk."""
        s = self.settings
        out = np.zeros(len(obstacles), dtype=bool)
        if not (s.rules and s.colregs) or len(path.t) < 2:
            return out
        kinds = np.asarray(codes, dtype=np.int64).copy()
        if (kinds < 0).any():
            now = np.array(self._classify(eta, nu, obstacles))
            kinds = np.where(kinds < 0, now, kinds)
        give_way = np.array([int(c) in SIDE_RESTRICTED for c in kinds.tolist()], dtype=bool)
        stand_on = np.array([int(c) in STAND_ON_CODES for c in kinds.tolist()], dtype=bool)
        j = np.nonzero(give_way | stand_on)[0]
        if len(j) == 0:
            return out
        here = float(eta[2])
        ref = np.array([self._reference(obstacles.names[i], here) if give_way[i] else here for i in j])
        port = np.asarray(wrap_angle(path.heading[:, None] - ref[None, :])) < -PORT_TOLERANCE
        if not port.any():
            return out
        p_obs = obstacles.position[None, j, :] + obstacles.velocity[None, j, :] * path.t[:, None, None]
        t_cpa, d_cpa = cpa(path.position[:, None, :], path.velocity[:, None, :], p_obs, obstacles.velocity[None, j, :])
        risk = collision_risk(t_cpa, d_cpa, t_max, s.d_min)
        out[j] = (port & risk).any(axis=0)
        return out

    def not_past(self, eta: Array, obstacles: Obstacles) -> np.ndarray:
        """Per obstacle the own ship is overtaking (rule 13): it is not finally past it, neither ahead of it by
        ``d_min`` along its course nor astern of it (falling back); alongside, it may not return to the path."""
        s = self.settings
        out = np.zeros(len(obstacles), dtype=bool)
        if not s.rules:
            return out
        overtaking = int(Encounter.OVERTAKING)
        for j, n in enumerate(obstacles.names):
            if self._code(n) != overtaking:
                continue
            v = obstacles.velocity[j]
            speed = math.hypot(float(v[0]), float(v[1]))
            if speed < 1e-6:
                continue
            along = float((eta[:2] - obstacles.position[j]) @ v) / speed
            out[j] = 0.0 < along < s.d_min
        return out

    def _reference(self, name: str, heading: float) -> float:
        rec = self.records.get(name)
        return heading if rec is None or rec.heading is None else rec.heading

    def sides(self, names: tuple[str, ...]) -> np.ndarray | None:
        """The side each obstacle is passed on (0: not chosen), to keep it; ``None`` with Step 1 alone."""
        if not self.settings.rules:
            return None
        recs, overtaking = self.records, int(Encounter.OVERTAKING)
        # an overtaken vessel's side is the side of its track the own ship is on (no_astern), not a VO label
        return np.array([recs[n].side if n in recs and recs[n].encounter != overtaking else 0 for n in names], dtype=np.int8)

    def no_astern(self, names: tuple[str, ...]) -> np.ndarray | None:
        """Per obstacle: the own ship overtakes it and has acted for it (rule 13), so it keeps to the side of the
        vessel's track it is on and may not cross that track astern of it; ``None`` with Step 1 alone."""
        if not self.settings.rules:
            return None
        recs, overtaking = self.records, int(Encounter.OVERTAKING)
        return np.array([n in recs and recs[n].encounter == overtaking and recs[n].acted for n in names], dtype=bool)

    def first_action(self, names: tuple[str, ...], threat: np.ndarray) -> bool:
        """Some obstacle at risk has not been acted for yet: the action must be readily apparent (rule 8)."""
        recs = self.records
        return self.settings.rules and any(th and not (n in recs and recs[n].acted) for n, th in zip(names, threat))

    def note_decision(self, eta: Array, decision: AvoidanceDecision, obstacles: Obstacles, threats: set[str]) -> None:
        """A new decision is in force for ``threats``: they have been acted for, and each is passed on the
        side this decision takes (kept until it is past and clear); an escape (``no_free_velocity``) forgets
        the sides, for the next decision to choose them again."""
        for n in threats:
            self._record(n).acted = True
        if self.settings.rules and decision.mode == "no_free_velocity":
            for n in threats:  # an escape takes whatever side it must: the next decision chooses the side again
                self._record(n).side = 0
            return
        if not (self.settings.rules and decision.mode == "avoiding"):
            return
        v = course_velocity(decision.speed, decision.heading)[None, :]
        label = partition(eta[None, :2], v, obstacles.position, obstacles.velocity)
        for n, lab in zip(obstacles.names, label):
            if n in threats and lab != V1_MOVING_AWAY:
                rec = self._record(n)
                if rec.side == 0:
                    rec.side = int(lab)
