"""Velocity-obstacle search policies: ``vo`` (the paper's baseline) and ``pvo`` (the proposed method).

Both follow the four steps of section 3.3 of Wang, Du and Tao inside the
set-based guidance of Fig. 10:

0. Risk check (Fig. 10): the guidance's ``(u_d, psi_d)`` is screened with the
   policy's own prediction (eqs. 14-15).  Without risk the policy is in
   ``path_following`` and passes the command through.
1. COLREG set ``V_c`` (Step 1, Fig. 5): candidates outside the total velocity
   obstacle of eq. (9) (cones of radius ``r_A + r_B``, eq. 6, truncated at
   ``t_max``), and, for obstacles at risk in a head-on or give-way crossing
   encounter, not in ``V2`` (passing with the obstacle to starboard).
2. Feasible window (eq. 10): speeds ``[u_min, u_max]``, courses
   ``psi_now +- course_window``.
3. Grid ``V_l`` (Fig. 6): speeds every ``speed_step``, courses every
   ``course_step_deg``.  Every candidate is predicted:

   * ``vo``: linearly (eq. 13), the ship assumed to take the new velocity at once;
   * ``pvo``: nonlinearly (eqs. 11-12, Fig. 7), the configured controller on the
     configured plant rolled forward from the present state until the course
     change is accomplished (``t_i``), the obstacles moved linearly to ``t_i``.

   ``f_CPA = 1`` when, from the predicted state, some obstacle is within
   ``d_min`` (eq. 14) or in collision risk by CPA (eq. 15).
4. Cost eq. (16) over ``V_c ∩ V_l``:
   ``alpha (u - u_d)^2 + beta (psi - psi_d)^2 + gamma f_CPA``, the course
   difference wrapped to ``(-pi, pi]``.

Equal costs (a symmetric overtaking, say) go to the starboard alteration, then
to the lower speed.  If ``V_c ∩ V_l`` is empty the policy still answers (mode
``no_free_velocity``): the candidate with the largest predicted future
closest approach to its nearest obstacle, ties broken by the cost.

Decisions over time (``decision``): with ``every_sample`` (the paper read literally) the
search runs afresh at every sampling period while there is a risk.  With ``persistent`` (the
default) a decision, once made, is kept while it stays valid by the policy's own criteria:
outside the total VO of the present geometry, still COLREG-admissible, and free of risk by the
policy's own prediction (``f_CPA = 0``); only then is the search run again (and not more often
than ``min_decision_period``).  This is the mechanism of the paper's Remark 1: a VO decision,
made on a linear prediction, tends to fall into the velocity obstacle in the next period and is
searched again; a PVO decision, made on the closed-loop prediction, stays valid.

COLREG duties (``colreg_duties``): ``paper`` is Step 1 alone (no ``V2`` for head-on and give-way
crossing encounters).  ``rules`` (the default) adds the responsibilities of rules 8 and 13-17,
per obstacle, its encounter latched at first sight until it is past and clear:

* give-way (head-on, crossing from starboard; rules 14-16): no ``V2`` (no crossing ahead, pass
  port to port), no alteration to port, and a first action that is readily apparent (rule 8:
  at least ``min_alteration_deg`` of course, or a speed cut by ``min_speed_change``);
* overtaking (rule 13): keep out of the way until past and clear (either side);
* stand-on (crossing from port, being overtaken; rule 17): keep course and speed (the mode is
  ``standing_on``, a passive mode) until the give-way vessel evidently does not act
  (:class:`usvlab.colregs.StandOnTrigger`), then act without altering to port for a vessel on
  the own port side (17(c)).

Precedence with several targets: every obstacle's velocity obstacle always counts; the side
constraints of all acting obstacles apply together.  If no candidate meets them all they are
relaxed in this order, safety first (rule 2(b)): the rule-8 minimum alteration, then the side
constraints of stand-on obstacles, then those of give-way obstacles.

Hand-back (``handback``): ``immediate`` returns to the path as soon as the guidance's command
is free of risk (the paper).  ``clear`` (the default) waits until the command has been free of
risk for ``handback_hold`` seconds with margins (``handback_margin`` on ``d_min``,
``handback_time_margin`` on ``t_max``), whether the sway of the turn back persists (the
prediction) or decays (the command's own velocity); with ``handback_requires_opening`` also
until every avoided obstacle is past its closest approach and opening.  The side on which each
obstacle is passed, and whether the own ship has already acted for it, are kept until the
obstacle is past and clear, across episodes: a vessel being overtaken is passed on one side only
(rule 13), and a renewed risk is met by a correction, not by a new first action.

Cost scale (``cost_scale``): eq. (16) weighs ``(u - u_d)^2`` (m^2/s^2) against
``(psi - psi_d)^2`` (rad^2) and the Boolean ``f_CPA``; the paper's ordering ``gamma > alpha >
beta`` only compares like with like when the terms are dimensionless.  ``window`` (the default)
divides the speed difference by the speed window ``u_max - u_min`` and the heading difference
by the course window, so that every term lies in ``[0, 1]`` and a risk-free candidate always
beats a risky one; ``paper`` uses the raw differences.
"""

from __future__ import annotations

import math
from abc import abstractmethod
from dataclasses import dataclass, field
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field, model_validator

from usvlab import (
    Array,
    AvoidanceContext,
    AvoidanceDecision,
    AvoidancePolicy,
    ClosedLoopRollout,
    ComponentParams,
    GuidanceCommand,
    Obstacles,
)
from usvlab.colregs import Encounter, EncounterSectors, Role, StandOnTrigger, classify, role_of, stand_on_may_act
from usvlab.cpa import collision_risk, cpa
from usvlab.kinematics import body_to_ned, course_velocity, ned_velocity, relative_bearing, wrap_angle

from . import kernels
from .velocity_obstacle import (
    V1_MOVING_AWAY,
    V2_PASS_B_TO_STARBOARD,
    V3_PASS_B_TO_PORT,
    in_total_velocity_obstacle,
    partition,
)

EncounterName = Literal["head_on", "overtaking", "overtaken", "crossing_give_way", "crossing_stand_on"]
#: Encounters whose give-way duties restrict the side of passing and the direction of the alteration.
SIDE_RESTRICTED = frozenset((int(Encounter.HEAD_ON), int(Encounter.CROSSING_GIVE_WAY)))
#: Encounters in which the own ship is the stand-on vessel (rule 17).
STAND_ON_CODES = frozenset(int(c) for c in Encounter if role_of(c) in (Role.STAND_ON, Role.OVERTAKEN))
DEFAULT_RESTRICTED: tuple[EncounterName, ...] = ("head_on", "crossing_give_way")


class SearchParams(ComponentParams):
    """Parameters shared by ``vo`` and ``pvo``; defaults from Table 2 of the paper."""

    d_min: float = Field(20.0, gt=0, description="safe distance d_min of eqs. (2), (5), (14), m (Table 2)")
    t_max: float = Field(50.0, gt=0, description="latest time to act t_max of eqs. (5), (15), s (Table 2)")
    own_domain_radius: float = Field(8.0, gt=0, description="own ship domain radius r_A of eq. (6), m (Table 2 'R = 8 m')")
    obstacle_domain_radius: float | None = Field(
        None, gt=0, description="obstacle domain radius r_B, m; default d_min - r_A + safety_margin (eq. 6)"
    )
    safety_margin: float = Field(
        2.0, ge=0, description="r_A + r_B - d_min when obstacle_domain_radius is not given, m; 0 is eq. (6)'s boundary"
    )
    vo_horizon: float | None = Field(None, gt=0, description="VO cones truncated at this time, s; default t_max")
    speed_min: float = Field(0.0, ge=0, description="lower speed bound u_min of eq. (10), m/s (Table 2)")
    speed_max: float = Field(8.0, gt=0, description="upper speed bound u_max of eq. (10), m/s (Table 2)")
    course_window: float = Field(1.57, gt=0, le=math.pi, description="course window psi_now +- this, rad (Table 2)")
    speed_step: float = Field(0.5, gt=0, description="speed sampling interval N_u, m/s")
    course_step_deg: float = Field(2.0, gt=0, description="course sampling interval N_psi, deg")
    alpha: float = Field(8.0, ge=0, description="speed weight of eq. (16) (Table 2)")
    beta: float = Field(4.0, ge=0, description="course weight of eq. (16) (Table 2)")
    gamma: float = Field(20.0, ge=0, description="risk weight of eq. (16) (Table 2); the paper asks gamma > alpha > beta")
    colregs: bool = Field(True, description="restrict V_c to COLREG-compliant velocities (Step 1)")
    restricted_encounters: list[EncounterName] = Field(
        default_factory=lambda: list(DEFAULT_RESTRICTED),
        description="encounters in which passing with the obstacle to starboard (V2) is excluded",
    )
    sectors: EncounterSectors = Field(default_factory=EncounterSectors, description="encounter classification sectors")
    exhaustive_search: bool = Field(
        False, description="screen every candidate of V_c instead of stopping early (same choice; for verification and cost maps)"
    )
    screening_chunk: int = Field(96, ge=1, description="candidates screened per batch in the early-stopping search")
    decision: Literal["persistent", "every_sample"] = Field(
        "persistent",
        description="keep a decision while it stays valid (persistent) or search afresh at every sample (the paper "
        "read literally)",
    )
    min_decision_period: float = Field(0.0, ge=0, description="a kept decision is searched again at most this often, s")
    review_period: float | None = Field(
        20.0,
        gt=0,
        description="while the guidance's command stays at risk, search again this often and take the new decision "
        "if it is cheaper than the kept one by review_gain (lets go of a course that no longer leads anywhere), s; "
        "None: never",
    )
    review_gain: float = Field(2.0, ge=0, description="cost improvement (eq. 16, configured scale) a review needs to switch")
    handback: Literal["clear", "immediate"] = Field(
        "clear",
        description="back to the path once the command is free of risk for handback_hold and the avoided obstacles "
        "are past and opening (clear), or as soon as it is free of risk (immediate, the paper)",
    )
    handback_hold: float = Field(2.0, ge=0, description="how long the guidance's command must stay free of risk, s")
    handback_margin: float = Field(
        2.0, ge=0, description="to hand back, the command's predicted closest approach must exceed d_min by this, m"
    )
    handback_time_margin: float = Field(
        10.0, ge=0, description="and be free of risk within t_max plus this, s (no flicker at the horizon t_max)"
    )
    handback_requires_opening: bool = Field(
        False, description="also wait until every avoided obstacle is past its closest approach and opening"
    )
    colreg_duties: Literal["rules", "paper"] = Field(
        "rules", description="COLREG responsibilities of rules 8 and 13-17 (rules) or Step 1 alone (paper)"
    )
    min_alteration_deg: float = Field(
        30.0, ge=0, description="a give-way vessel's first course alteration is at least this (rule 8), deg"
    )
    min_speed_change: float = Field(
        0.5, ge=0, le=1, description="or its speed is cut by at least this fraction (rule 8, 'marked' change)"
    )
    stand_on: StandOnTrigger = Field(
        default_factory=StandOnTrigger, description="when a stand-on vessel may act (rule 17(a)(ii))"
    )
    hold_inside_domain: bool = Field(
        False,
        description="inside an obstacle's disc r_A + r_B, take its VO as the velocities that close in further; "
        "False (default): every velocity is in it (the geometric definition), the escape rule applies",
    )
    escape_horizon: float | None = Field(
        10.0,
        gt=0,
        description="without a free velocity, among the candidates of largest predicted closest approach take the one "
        "farthest from the obstacles this long after its manoeuvre, s; None: the cost decides (the paper)",
    )
    cost_scale: Literal["window", "paper"] = Field(
        "window",
        description="eq. (16) on differences divided by the speed and course windows (window) or on raw differences (paper)",
    )
    use_compiled: bool = Field(
        True,
        description="screen candidates with the compiled kernels; False: the numpy reference functions "
        "(the rollout is the engine's choice: engine.compiled_rollout)",
    )

    @model_validator(mode="after")
    def _consistent(self) -> SearchParams:
        if self.speed_max < self.speed_min:
            raise ValueError("speed_max must not be below speed_min")
        if self.obstacle_domain_radius is not None and self.own_domain_radius + self.obstacle_domain_radius < self.d_min:
            raise ValueError("eq. (6) requires r_A + r_B >= d_min")
        return self

    @classmethod
    def paper_literal(cls) -> dict[str, Any]:
        """The parameters that read the paper literally: every-sample search, Step 1 duties, no margin."""
        return {
            "decision": "every_sample",
            "handback": "immediate",
            "colreg_duties": "paper",
            "cost_scale": "paper",
            "safety_margin": 0.0,
            "escape_horizon": None,
            "review_period": None,
        }


@dataclass
class _Episode:
    """One avoidance episode: the decision in force and the obstacles avoided."""

    speed: float
    heading: float
    searched_at: float
    threats: set[str] = field(default_factory=set)
    free_since: float | None = None
    first: bool = True


class _VelocitySearch(AvoidancePolicy):
    """The common search; subclasses supply the prediction of each candidate.

    After a search, ``last`` holds its diagnostics: the ``V_c`` mask over the grid (``free``),
    the cost without the risk term (``base_cost``), ``f_CPA`` where screened (``nan``
    elsewhere), the chosen grid ``index`` and the grid's ``speeds`` and ``courses``.
    ``searches`` counts the searches of the run.
    """

    modes: ClassVar[tuple[str, ...]] = ("path_following", "standing_on", "avoiding", "no_free_velocity")
    passive_modes: ClassVar[frozenset[str]] = frozenset({"path_following", "standing_on"})
    Params = SearchParams
    params: SearchParams

    def __init__(self, params: Any = None, **kwargs: Any) -> None:
        super().__init__(params, **kwargs)
        p = self.params
        r_b = (
            p.obstacle_domain_radius if p.obstacle_domain_radius is not None else p.d_min - p.own_domain_radius + p.safety_margin
        )
        self.radius = p.own_domain_radius + r_b
        self.horizon = p.vo_horizon if p.vo_horizon is not None else p.t_max
        n_u = int(math.floor((p.speed_max - p.speed_min) / p.speed_step + 1e-9)) + 1
        speeds = p.speed_min + p.speed_step * np.arange(n_u)
        step = math.radians(p.course_step_deg)
        n_half = int(math.floor(p.course_window / step + 1e-9))
        # starboard first: equal costs are resolved towards a starboard alteration (rules 8, 14-15)
        offsets = step * np.arange(n_half, -n_half - 1, -1)
        self.speed_values, self.course_offsets = speeds, offsets
        su, so = np.meshgrid(speeds, offsets, indexing="ij")  # speed-major: index = i_speed * n_courses + i_course
        self.grid_speeds, self.grid_offsets = su.ravel(), so.ravel()
        self._restricted = np.array([Encounter[e.upper()] for e in p.restricted_encounters], dtype=np.int8)
        self._rules = p.colreg_duties == "rules"
        if p.cost_scale == "window":
            self._speed_scale = max(p.speed_max - p.speed_min, 1e-9)
            self._course_scale = p.course_window
        else:
            self._speed_scale = self._course_scale = 1.0
        self._latched: dict[str, int] = {}
        self._acting: set[str] = set()
        self._sides: dict[str, int] = {}
        self._acted: set[str] = set()
        self.episode: _Episode | None = None
        self.last: dict[str, Any] | None = None
        self.searches = 0

    def reset(self, context: AvoidanceContext) -> None:
        """Forget the latched encounters, the episode and the last diagnostics."""
        super().reset(context)
        self._latched = {}
        self._acting = set()
        self._sides = {}
        self._acted = set()
        self.episode = None
        self.last = None
        self.searches = 0

    # -- prediction -------------------------------------------------------------------------
    @abstractmethod
    def predict(self, eta: Array, nu: Array, speeds: Array, courses: Array) -> tuple[Array, Array, Array]:
        """The state after each candidate's manoeuvre.

        Parameters
        ----------
        eta, nu
            Present state, shape ``(3,)``.
        speeds, courses
            Candidate speeds (m/s) and courses (rad), shape ``(n,)``.

        Returns
        -------
        t_i, position, velocity
            Time (s) ``(n,)``, NED position (m) ``(n, 2)`` and velocity (m/s) ``(n, 2)``.
        """

    def screen(self, eta: Array, nu: Array, obstacles: Obstacles, speeds: Array, courses: Array) -> tuple[np.ndarray, Array]:
        """``f_CPA`` (eqs. 14-15) and the predicted smallest future closest approach (m), per candidate ``(n,)``."""
        p = self.params
        t_i, p_i, v_i = self.predict(eta, nu, speeds, courses)
        if p.use_compiled:
            return kernels.screen(p_i, v_i, t_i, obstacles.position, obstacles.velocity, p.d_min, p.t_max)
        p_obs = obstacles.position[None, :, :] + obstacles.velocity[None, :, :] * t_i[:, None, None]
        dist = np.hypot(p_i[:, None, 0] - p_obs[..., 0], p_i[:, None, 1] - p_obs[..., 1])
        t_cpa, d_cpa = cpa(p_i[:, None, :], v_i[:, None, :], p_obs, obstacles.velocity[None, :, :])
        risk = (dist <= p.d_min) | collision_risk(t_cpa, d_cpa, p.t_max, p.d_min)
        future = np.where(t_cpa > 0.0, d_cpa, dist)
        return np.asarray(risk.any(axis=1)), np.asarray(future.min(axis=1))

    # -- decision ---------------------------------------------------------------------------
    def decide(self, t: float, eta: Array, nu: Array, obstacles: Obstacles, command: GuidanceCommand) -> AvoidanceDecision:
        """One decision of the set-based flow (see the module docstring)."""
        pf = self.passes_through(command)
        if len(obstacles) == 0:
            self._latched.clear()
            self._acting.clear()
            self.episode = None
            return pf
        if not self._rules and self.params.decision == "every_sample" and self.params.handback == "immediate":
            return self._decide_literal(eta, nu, obstacles, command, pf)
        return self._decide(t, eta, nu, obstacles, command, pf)

    def _decide_literal(
        self, eta: Array, nu: Array, obstacles: Obstacles, command: GuidanceCommand, pf: AvoidanceDecision
    ) -> AvoidanceDecision:
        """The paper read literally: at every sample, screen the command and search while it is at risk."""
        u_d, psi_d = float(command.speed[0]), float(command.heading[0])
        risk_pf, _ = self.screen(eta, nu, obstacles, np.array([u_d]), np.array([psi_d]))
        if not risk_pf[0]:
            self._latched.clear()
            return pf
        if any(name not in self._latched for name in obstacles.names):
            for name, code in zip(obstacles.names, self._classify(eta, nu, obstacles)):
                self._latched.setdefault(name, code)
        restricted = np.array([self._latched[n] in self._restricted for n in obstacles.names], dtype=bool)
        if not self.params.colregs:
            restricted[:] = False
        return self._search(eta, nu, obstacles, command, restricted, np.zeros(len(obstacles), dtype=bool), False)

    def _decide(
        self, t: float, eta: Array, nu: Array, obstacles: Obstacles, command: GuidanceCommand, pf: AvoidanceDecision
    ) -> AvoidanceDecision:
        """Persistent decisions, COLREG duties and hand-back (see the module docstring)."""
        p = self.params
        u_d, psi_d = float(command.speed[0]), float(command.heading[0])
        names = obstacles.names
        v_own = ned_velocity(eta, nu)
        # the guidance command predicted once: the risk check and the hand-back's margin checks share it
        prediction = self.predict(eta, nu, np.array([u_d]), np.array([psi_d]))
        risk_each = self.risk_each(prediction, obstacles, u_d, psi_d)
        if self.episode is None and not risk_each.any():
            if self._latched:
                self._release(eta, v_own, obstacles, risk_each)
            return pf
        codes = self._latch(eta, nu, obstacles, risk_each)
        acting = self._acting_mask(eta, v_own, obstacles, codes, risk_each)
        threat = risk_each & acting
        ep = self.episode
        if ep is None:
            self._release(eta, v_own, obstacles, risk_each)
            if not threat.any():
                return pf if not risk_each.any() else self.passes_through(command, "standing_on")
            ep = self.episode = _Episode(u_d, psi_d, t)
        ep.threats |= {n for n, th in zip(names, threat) if th}
        if not threat.any() and p.handback == "clear":
            # free of risk with margins, whether the sway of the turn back persists (the prediction) or decays
            d_h, t_h = p.d_min + p.handback_margin, p.t_max + p.handback_time_margin
            margin_free = not (
                (
                    self.risk_each(prediction, obstacles, u_d, psi_d, d_h, t_h)
                    | self.risk_each(prediction, obstacles, u_d, psi_d, d_h, t_h, True)
                )
                & acting
            ).any()
            ep.free_since = (t if ep.free_since is None else ep.free_since) if margin_free else None
            opening = self._opening(eta, v_own, obstacles)
            clear = not p.handback_requires_opening or all(opening[j] for j, n in enumerate(names) if n in ep.threats)
            if ep.free_since is not None and t - ep.free_since >= p.handback_hold - 1e-9 and clear:
                self.episode = None
                self._release(eta, v_own, obstacles, risk_each)
                return pf
        elif not threat.any():  # immediate hand-back
            self.episode = None
            self._release(eta, v_own, obstacles, risk_each)
            return pf
        else:
            ep.free_since = None
        restricted = (
            np.array([bool(a) and int(c) in SIDE_RESTRICTED for a, c in zip(acting, codes)])
            if self._rules
            else (np.isin(codes, self._restricted))
        )
        if not p.colregs:
            restricted[:] = False
        keep = not ep.first and p.decision == "persistent"
        review = False
        if keep and (self._still_valid(eta, nu, obstacles, ep, restricted) or t - ep.searched_at < p.min_decision_period - 1e-9):
            review = p.review_period is not None and threat.any() and t - ep.searched_at >= p.review_period - 1e-9
            if not review:
                return AvoidanceDecision(ep.speed, ep.heading, "avoiding")
        sides = np.array([self._sides.get(n, 0) for n in names], dtype=np.int8) if self._rules else None
        first_action = self._rules and any(th and n not in self._acted for n, th in zip(names, threat))
        # the direction of the alteration (rules 14, 15, 17(c)) is asked of the action and its corrections; a
        # review that lets go of a course leading nowhere (back towards the path) may turn to port for a vessel
        # once it is in the own stern sector (more than 22.5 deg abaft the beam), keeping the side of passing
        no_port = np.zeros(len(names), bool)
        if self._rules and p.colregs:
            no_port = self._no_port_turn(eta, obstacles, codes, acting)
            if review:
                no_port &= ~self._in_stern_sector(eta, obstacles)
        decision = self._search(eta, nu, obstacles, command, restricted, no_port, first_action, sides)
        if review:  # a valid decision is replaced only by a clearly cheaper one (eq. 16 at the present command)
            kept, new = (
                self._base_cost(ep.speed, ep.heading, u_d, psi_d),
                self._base_cost(decision.speed, decision.heading, u_d, psi_d),
            )
            if decision.mode != "avoiding" or new + p.review_gain > kept:
                ep.searched_at = t
                return AvoidanceDecision(ep.speed, ep.heading, "avoiding", searched=True)
        ep.speed, ep.heading, ep.searched_at, ep.first = decision.speed, decision.heading, t, False
        self._acted |= ep.threats
        if self._rules and decision.mode == "avoiding":
            label = partition(
                eta[None, :2], course_velocity(decision.speed, decision.heading)[None, :], obstacles.position, obstacles.velocity
            )
            for n, lab in zip(names, label):
                if n in ep.threats and n not in self._sides and lab != V1_MOVING_AWAY:
                    self._sides[n] = int(lab)
        return decision

    # -- COLREG bookkeeping ---------------------------------------------------------------------
    def _classify(self, eta: Array, nu: Array, obstacles: Obstacles) -> list[int]:
        codes = classify(
            eta[:2], eta[2], ned_velocity(eta, nu), obstacles.position, obstacles.course, obstacles.velocity, self.params.sectors
        )
        return [int(c) for c in codes]

    def _latch(self, eta: Array, nu: Array, obstacles: Obstacles, risk: np.ndarray) -> np.ndarray:
        """Encounter code per obstacle (``-1`` for none), classified at its first risk and kept until it is past
        and clear."""
        if any(r and name not in self._latched for name, r in zip(obstacles.names, risk)):
            for name, code, r in zip(obstacles.names, self._classify(eta, nu, obstacles), risk):
                if r:
                    self._latched.setdefault(name, code)
        return np.array([self._latched.get(n, -1) for n in obstacles.names], dtype=np.int8)

    def _acting_mask(self, eta: Array, v_own: Array, obstacles: Obstacles, codes: np.ndarray, risk: np.ndarray) -> np.ndarray:
        """Obstacles the own ship acts for: give-way and overtaking always, stand-on once the trigger fires."""
        if not self._rules:
            return np.ones(len(obstacles), dtype=bool)
        stand_on = np.array([int(c) in STAND_ON_CODES for c in codes.tolist()])
        pending = stand_on & risk & np.array([n not in self._acting for n in obstacles.names])
        if pending.any():
            fire = stand_on_may_act(
                self.params.stand_on, eta[:2], v_own, obstacles.position, obstacles.velocity, self.params.d_min
            )
            self._acting |= {n for n, pe, f in zip(obstacles.names, pending, fire) if pe and f}
        return np.array([not so or n in self._acting for n, so in zip(obstacles.names, stand_on)])

    def _release(self, eta: Array, v_own: Array, obstacles: Obstacles, risk: np.ndarray) -> None:
        """Forget the encounter of every obstacle that is past and clear (opening, no risk)."""
        opening = self._opening(eta, v_own, obstacles)
        for n, o, r in zip(obstacles.names, opening, risk):
            if o and not r:
                self._latched.pop(n, None)
                self._acting.discard(n)
                self._sides.pop(n, None)
                self._acted.discard(n)

    def _in_stern_sector(self, eta: Array, obstacles: Obstacles) -> np.ndarray:
        """Per obstacle: seen more than 22.5 deg abaft the own beam (the sectors' stern sector)."""
        bearing = np.degrees(np.atleast_1d(relative_bearing(eta[:2], eta[2], obstacles.position)))
        lo = self.params.sectors.stern_sector_deg
        return np.asarray((bearing >= lo) & (bearing <= 360.0 - lo))

    @staticmethod
    def _opening(eta: Array, v_own: Array, obstacles: Obstacles) -> np.ndarray:
        """Per obstacle: past the closest approach, the range opening (present velocities)."""
        dp = obstacles.position - eta[None, :2]
        dv = obstacles.velocity - v_own[None, :]
        return np.asarray(np.einsum("ij,ij->i", dp, dv) > 0.0)

    def _no_port_turn(self, eta: Array, obstacles: Obstacles, codes: np.ndarray, acting: np.ndarray) -> np.ndarray:
        """Obstacles for which an alteration to port is not allowed: give-way head-on and crossing
        (rules 14-15), and stand-on vessels acting for a target on the own port side (rule 17(c))."""
        bearing = np.atleast_1d(relative_bearing(eta[:2], eta[2], obstacles.position))
        port = bearing > math.pi
        out = np.zeros(len(obstacles), dtype=bool)
        for j, (c, a) in enumerate(zip(codes, acting)):
            if c < 0 or not a:
                continue
            out[j] = int(c) in SIDE_RESTRICTED or (int(c) in STAND_ON_CODES and bool(port[j]))
        return out

    def _still_valid(self, eta: Array, nu: Array, obstacles: Obstacles, ep: _Episode, restricted: np.ndarray) -> bool:
        """The decision in force is outside the TVO of the present geometry, COLREG-admissible and free of risk."""
        v = course_velocity(ep.speed, ep.heading)[None, :]
        if not self.free_velocities(eta[:2], v, obstacles, restricted)[0]:
            return False
        f_cpa, _ = self.screen(eta, nu, obstacles, np.array([ep.speed]), np.array([ep.heading]))
        return not bool(f_cpa[0])

    def risk_each(
        self,
        prediction: tuple[Array, Array, Array],
        obstacles: Obstacles,
        speed: float,
        heading: float,
        d_min: float | None = None,
        t_max: float | None = None,
        steady: bool = False,
    ) -> np.ndarray:
        """Eqs. (14)-(15) for one candidate, per obstacle ``(m,)``, from the policy's own ``prediction`` of it
        (``predict`` of the one-row candidate ``speed``, ``heading``), by default with the policy's ``d_min``
        and ``t_max``; ``steady``: with the candidate's own velocity after the manoeuvre."""
        p = self.params
        d_min = p.d_min if d_min is None else d_min
        t_max = p.t_max if t_max is None else t_max
        t_i, p_i, v_i = prediction
        if steady:
            v_i = course_velocity(np.array([speed]), np.array([heading]))
        if p.use_compiled:
            return kernels.risk_per_obstacle(p_i[0], v_i[0], float(t_i[0]), obstacles.position, obstacles.velocity, d_min, t_max)
        p_obs = obstacles.position + obstacles.velocity * t_i[0]
        dist = np.hypot(p_i[0, 0] - p_obs[:, 0], p_i[0, 1] - p_obs[:, 1])
        t_cpa, d_cpa = cpa(p_i[0][None, :], v_i[0][None, :], p_obs, obstacles.velocity)
        return np.asarray((dist <= d_min) | collision_risk(t_cpa, d_cpa, t_max, d_min))

    def _base_cost(self, speed: float, heading: float, u_d: float, psi_d: float) -> float:
        """The first two terms of eq. (16) for one velocity (on the configured scale)."""
        p = self.params
        return float(
            p.alpha * ((speed - u_d) / self._speed_scale) ** 2 + p.beta * (wrap_angle(heading - psi_d) / self._course_scale) ** 2
        )

    def _distance_after(
        self, eta: Array, nu: Array, obstacles: Obstacles, speeds: Array, courses: Array, horizon: float
    ) -> Array:
        """Per candidate, the distance (m) to the nearest obstacle ``horizon`` s after its predicted manoeuvre."""
        t_i, p_i, v_i = self.predict(eta, nu, speeds, courses)
        t_end = t_i[:, None] + horizon
        p_obs = obstacles.position[None, :, :] + obstacles.velocity[None, :, :] * t_end[..., None]
        p_own = p_i[:, None, :] + v_i[:, None, :] * horizon
        return np.asarray(np.hypot(*(p_own - p_obs).transpose(2, 0, 1)).min(axis=1))

    # -- the search ------------------------------------------------------------------------------
    def _search(
        self,
        eta: Array,
        nu: Array,
        obstacles: Obstacles,
        command: GuidanceCommand,
        restricted: np.ndarray,
        no_port: np.ndarray,
        substantial: bool,
        sides: np.ndarray | None = None,
    ) -> AvoidanceDecision:
        """Steps 1-4 of section 3.3 with the side constraints; relaxes them in the documented order if needed."""
        p = self.params
        u_d, psi_d = float(command.speed[0]), float(command.heading[0])
        self.searches += 1
        # Steps 2-3: the grid V_l around the present heading (eq. 10, Fig. 6), speed-major
        gs = self.grid_speeds
        courses = wrap_angle(eta[2] + self.course_offsets)
        gc = np.tile(courses, len(self.speed_values))
        v_lin = (self.speed_values[:, None, None] * course_velocity(1.0, courses)[None, :, :]).reshape(-1, 2)
        # the heading difference from the offsets, so that mirror candidates cost exactly the same
        d_psi = np.asarray(wrap_angle(self.course_offsets + wrap_angle(float(eta[2]) - psi_d)))
        base = (
            (p.alpha * ((self.speed_values - u_d) / self._speed_scale) ** 2)[:, None]
            + (p.beta * (d_psi / self._course_scale) ** 2)[None, :]
        ).ravel()
        # Step 1: V_c, outside the TVO (present geometry, eq. 9) and COLREG-compliant; relaxed in order
        stages = []
        starboard_only = self.grid_offsets >= -1e-12
        if substantial:
            apparent = (np.abs(self.grid_offsets) >= math.radians(p.min_alteration_deg) - 1e-9) | (
                self.grid_speeds <= (1.0 - p.min_speed_change) * max(float(nu[0]), 0.0) + 1e-9
            )
        else:
            apparent = np.ones(len(gs), dtype=bool)
        give_way_side = no_port & restricted
        everywhere = np.ones(len(gs), dtype=bool)
        same_side = everywhere
        if sides is not None and sides.any():  # keep passing each obstacle on the side chosen in this episode
            label = partition(eta[None, None, :2], v_lin[:, None, :], obstacles.position[None], obstacles.velocity[None])
            other = np.where(sides == V2_PASS_B_TO_STARBOARD, V3_PASS_B_TO_PORT, V2_PASS_B_TO_STARBOARD)
            same_side = ~((sides[None, :] != 0) & (label == other[None, :])).any(axis=1)
        turn_ok = starboard_only if no_port.any() else everywhere
        stages.append((restricted, apparent & same_side & turn_ok))
        stages.append((restricted, same_side & turn_ok))
        stages.append((restricted, starboard_only if give_way_side.any() else everywhere))
        stages.append((np.zeros(len(obstacles), dtype=bool), everywhere))
        free = np.zeros(len(gs), dtype=bool)
        for side, allowed in stages:
            free = self.free_velocities(eta[:2], v_lin, obstacles, side) & allowed
            if free.any():
                break
        # Step 4: the cost of eq. (16) over V_c ∩ V_l
        if free.any():
            i, f_cpa = self._cheapest(eta, nu, obstacles, gs, gc, base, np.nonzero(free)[0])
            mode = "avoiding"
        else:
            f_cpa, score = self.screen(eta, nu, obstacles, gs, gc)
            best = score >= score.max() - 1e-6
            if p.escape_horizon is not None:  # among those, the one that opens the distance fastest
                escape = self._distance_after(eta, nu, obstacles, gs, gc, p.escape_horizon)
                best &= escape >= np.max(np.where(best, escape, -np.inf)) - 1e-6
            i = int(np.argmin(np.where(best, base + p.gamma * f_cpa, np.inf)))
            mode = "no_free_velocity"
        self.last = {"free": free, "base_cost": base, "f_cpa": f_cpa, "index": i, "speeds": gs, "courses": gc}
        return AvoidanceDecision(float(gs[i]), float(gc[i]), mode, searched=True)

    def _cheapest(
        self, eta: Array, nu: Array, obstacles: Obstacles, speeds: Array, courses: Array, base: Array, candidates: np.ndarray
    ) -> tuple[int, Array]:
        """Index of the minimum of ``base + gamma f_CPA`` over ``candidates`` (lowest index on ties).

        With ``exhaustive_search`` every candidate is screened.  Otherwise the
        candidates are screened in order of increasing ``base`` cost, a chunk
        at a time, stopping once no unscreened candidate can beat the best so
        far (its cost is at least its base cost): the same answer with far
        fewer predictions.  Returns the index and ``f_CPA`` per grid candidate
        (``nan`` where not screened).
        """
        gamma = self.params.gamma
        f_cpa = np.full(len(speeds), np.nan)
        if self.params.exhaustive_search:
            order = candidates
            chunk = len(candidates)
        else:
            order = candidates[np.argsort(base[candidates], kind="stable")]
            chunk = self.params.screening_chunk
        best_cost, best = np.inf, -1
        for start in range(0, len(order), chunk):
            if base[order[start]] > best_cost:
                break
            idx = order[start : start + chunk]
            f, _ = self.screen(eta, nu, obstacles, speeds[idx], courses[idx])
            f_cpa[idx] = f
            cost = base[idx] + gamma * f
            k = int(np.argmin(cost))
            # lowest grid index among the equal minima, as np.argmin over the whole grid would give
            ties = idx[cost == cost[k]]
            if cost[k] < best_cost or (cost[k] == best_cost and ties.min() < best):
                best_cost, best = float(cost[k]), int(ties.min())
        return best, f_cpa

    def free_velocities(self, p_a: Array, v: Array, obstacles: Obstacles, restricted: np.ndarray) -> np.ndarray:
        """``V_c`` membership of own velocities ``v`` ``(n, 2)``: outside the TVO, not ``V2`` of a restricted obstacle."""
        radius: float | Array = self.radius
        if self.params.hold_inside_domain and len(obstacles):
            # already inside an obstacle's disc r_A + r_B: its VO is the set of velocities that close in further
            dist = np.hypot(obstacles.position[:, 0] - p_a[0], obstacles.position[:, 1] - p_a[1])
            radius = np.minimum(self.radius, 0.999 * dist)
        if self.params.use_compiled:
            return kernels.free_velocities(p_a, v, obstacles.position, obstacles.velocity, radius, self.horizon, restricted)
        free = ~in_total_velocity_obstacle(p_a, v, obstacles.position, obstacles.velocity, radius, self.horizon)
        if restricted.any():
            side = partition(p_a[None, None, :], v[:, None, :], obstacles.position[None], obstacles.velocity[None])
            free &= ~((side == V2_PASS_B_TO_STARBOARD) & restricted[None, :]).any(axis=1)
        return free

    def encounter(self, name: str) -> str | None:
        """The encounter latched for obstacle ``name`` in the present avoidance, if any."""
        code = self._latched.get(name)
        return None if code is None else Encounter(code).label


class VO(_VelocitySearch):
    """The paper's comparison method: the search with the linear prediction of eq. (13).

    Each candidate is assumed to be taken at once from the present position:
    ``t_i = 0`` and the velocity is ``u (cos psi, sin psi)``.
    """

    kind: ClassVar[str] = "vo"
    Params = SearchParams

    def predict(self, eta: Array, nu: Array, speeds: Array, courses: Array) -> tuple[Array, Array, Array]:
        """Linear prediction, eq. (13): the candidate velocity from the present position at ``t_i = 0``."""
        n = len(speeds)
        return np.zeros(n), np.broadcast_to(eta[:2], (n, 2)), course_velocity(speeds, courses)


class PVOParams(SearchParams):
    """Parameters of ``pvo``: those of ``vo`` plus the closed-loop prediction's."""

    course_tolerance_deg: float = Field(1.0, gt=0, description="course change accomplished below this heading error, deg")
    rollout_cap: float = Field(15.0, gt=0, description="longest prediction of a manoeuvre, s")
    prediction_step: float | None = Field(
        None, gt=0, description="integration step of the prediction, s; default the sampling period T"
    )
    post_manoeuvre_velocity: Literal["predicted", "candidate"] = Field(
        "predicted", description="velocity used after t_i: the predicted one (paper) or the candidate's"
    )


class PVO(_VelocitySearch):
    """Proactive VO (Wang, Du and Tao): the search with the closed-loop prediction of eqs. (11)-(12).

    For every candidate the configured controller on the configured plant is
    rolled forward from the present state until the heading error is below
    ``course_tolerance_deg`` or ``rollout_cap`` seconds have passed (Fig. 7);
    the screening of eqs. (14)-(15) uses the predicted position and velocity
    at that time ``t_i``.  With ``post_manoeuvre_velocity="candidate"`` the
    velocity after ``t_i`` is taken as the candidate's instead of the
    predicted one.  The rollout is the one the context carries: a plugin's compiled rollout
    (hook ``usvlab_closed_loop_rollout``) when offered, otherwise the vectorised reference.
    """

    kind: ClassVar[str] = "pvo"
    Params = PVOParams
    params: PVOParams

    def reset(self, context: AvoidanceContext) -> None:
        """Take the context's rollout and fix the prediction step, cap and tolerance."""
        super().reset(context)
        p = self.params
        self.dt_pred = p.prediction_step or context.dt
        self.max_steps = int(math.ceil(p.rollout_cap / self.dt_pred - 1e-9))
        self.tolerance = math.radians(p.course_tolerance_deg)
        self.rollout: ClosedLoopRollout = context.rollout
        self.candidate_steps = 0

    def predict(self, eta: Array, nu: Array, speeds: Array, courses: Array) -> tuple[Array, Array, Array]:
        """Closed-loop prediction, eqs. (11)-(12): the state when the heading change is accomplished."""
        res = self.rollout(eta, nu, speeds, courses, self.dt_pred, self.tolerance, self.max_steps)
        self.candidate_steps += res.steps
        if not (np.isfinite(res.eta).all() and np.isfinite(res.nu).all()):
            raise FloatingPointError(
                "the closed-loop prediction diverged (non-finite predicted state): "
                "the controller gains or the plant make the loop unstable"
            )
        if self.params.post_manoeuvre_velocity == "predicted":
            vel = body_to_ned(res.eta[:, 2], res.nu)[:, :2]
        else:
            vel = course_velocity(speeds, courses)
        return res.t, res.eta[:, :2], vel
