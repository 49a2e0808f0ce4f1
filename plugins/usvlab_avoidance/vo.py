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
searched again; a PVO decision, made on the closed-loop prediction, stays valid.  With
``decision_hysteresis`` (pvo) a kept decision stays valid until it enters the cones shrunk by that
fraction of the safety margin, and a review takes only a decision clear of the cones grown by it.
A kept decision is reviewed every ``review_period`` while the guidance's path is not clear (a new
search, adopted if cheaper by ``review_gain`` and readily apparent, rule 8(b)), and, with
``progress_review`` (pvo), every ``progress_period`` while it no longer brings the own ship nearer
its goal (a new search around the guidance's command, adopted if it does so faster).

COLREG duties (``colreg_duties``): ``paper`` is Step 1 alone (no ``V2`` for head-on and give-way
crossing encounters).  ``rules`` (the default) adds the responsibilities of rules 8 and 13-17,
per obstacle, its encounter latched at first sight until it is past and clear:

* give-way (head-on, crossing from starboard; rules 14-16): no ``V2`` (no crossing ahead, pass
  port to port), no alteration to port, and a first action that is readily apparent (rule 8:
  at least ``min_alteration_deg`` of course, or a speed cut by ``min_speed_change``);
* overtaking (rule 13): keep out of the way until past and clear, on one side: once acted for,
  the overtaken vessel's track is not crossed astern of it;
* stand-on (crossing from port, being overtaken; rule 17): keep course and speed (the mode is
  ``standing_on``, a passive mode) until the give-way vessel evidently does not act
  (:class:`usvlab.contract.colregs.StandOnTrigger`), then act without altering to port for a vessel on
  the own port side (17(c)).

Precedence with several targets: every obstacle's velocity obstacle always counts; the side
constraints of all acting obstacles apply together.  If no candidate meets them all they are
relaxed in this order, safety first (rule 2(b)): the rule-8 minimum alteration, then the side
constraints of stand-on obstacles, then those of give-way obstacles.

Hand-back (``handback``): ``immediate`` returns to the path as soon as the guidance's command
is free of risk (the paper).  ``clear`` (the default) waits until the command has been free of
risk with every vessel for ``handback_hold`` seconds with margins (``handback_margin`` on
``d_min``, ``handback_time_margin`` on ``t_max``).  ``pvo`` predicts the command as the law it
comes from (``guidance_prediction: los``, :class:`~usvlab_avoidance.prediction.LOSGuidancePrediction`:
LOS towards the route in closed loop, until the goal), so the risk check, the reviews and the
hand-back see the path the ship will sail back; under the rules it does not hand back alongside
a vessel it overtakes, nor into a turn to port at risk (rules 14, 15, 17).  ``vo`` predicts it as
a constant course, whether the sway of the turn back persists (the prediction) or decays (the
command's own velocity).  With ``handback_requires_opening`` also until every avoided obstacle is
past its closest approach and opening.  The side on which each
obstacle is passed, and whether the own ship has already acted for it, are kept until the
obstacle is past and clear, across episodes: a vessel being overtaken is passed on one side only
(rule 13), and a renewed risk is met by a correction, not by a new first action.

Cost scale (``cost_scale``): eq. (16) weighs ``(u - u_d)^2`` (m^2/s^2) against
``(psi - psi_d)^2`` (rad^2) and the Boolean ``f_CPA``; the paper's ordering ``gamma > alpha >
beta`` only compares like with like when the terms are dimensionless.  ``window`` (the default)
divides the speed difference by the speed window ``u_max - u_min`` and the heading difference
by the course window, so that every term lies in ``[0, 1]`` and a risk-free candidate always
beats a risky one; ``paper`` uses the raw differences.

Safe distance: ``d_min`` left out (the default) is the scenario's (``Scenario.d_min``, handed over
in :attr:`usvlab.AvoidanceContext.d_min`); a value given in the parameters overrides it for the
policy only.

Structure: the policy (:class:`VelocitySearchPolicy`) runs the flow above and delegates each part
to a collaborator built from its parameters in ``reset``: the COLREG duties per obstacle
(:class:`~usvlab_avoidance.colreg_duties.ColregDuties`), the decision in force and its reviews
(:class:`~usvlab_avoidance.decisions.DecisionKeeping`), the hand-back
(:class:`~usvlab_avoidance.handback.HandBack`) and the candidate search
(:class:`~usvlab_avoidance.search.CandidateSearch` over the
:class:`~usvlab_avoidance.search.CandidateGrid`, with the TVO test and the risk screen of
:mod:`usvlab_avoidance.screening`).  The subclasses supply the prediction
(:mod:`usvlab_avoidance.prediction`).
"""

from __future__ import annotations

import math
from abc import abstractmethod
from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any, ClassVar

import numpy as np

from usvlab import Array, AvoidanceDecision, AvoidancePolicy, GuidanceCommand, Obstacles
from usvlab.contract.colregs import Encounter
from usvlab.contract.environment import DisturbanceEstimate
from usvlab.contract.kinematics import ned_velocity, wrap_angle

from .colreg_duties import ColregDuties, DutySettings
from .decisions import DecisionKeeping, KeepingSettings, KeptDecision, Verdict
from .disturbance import Disturbed
from .handback import HandBack, HandBackSettings
from .params import DEFAULT_RESTRICTED, EncounterName, PVOParams, SearchParams
from .prediction import ClosedLoopPrediction, LOSGuidancePrediction, linear_prediction
from .screening import GuidancePath, Prediction, RiskScreen, TotalVelocityObstacle, transient_distances
from .search import CandidateGrid, CandidateSearch, CostTerms, SearchSettings, SideConstraints
from .static import StaticClearance

#: How long (s) a predicted path of the guidance is read on while the ship follows it.
GUIDANCE_REUSE = 10.0
#: A predicted path of the guidance is predicted again at most this often (s), even while the ship leaves it.
GUIDANCE_PERIOD = 0.3
#: Fewest candidates whose prediction :meth:`PVO.predict` keeps for the next call (a search's grid).
GRID_MEMO = 64

__all__ = ["DEFAULT_RESTRICTED", "PVO", "VO", "EncounterName", "PVOParams", "SearchParams", "VelocitySearchPolicy"]


class VelocitySearchPolicy(AvoidancePolicy):
    """The common flow of ``vo`` and ``pvo`` (see the module docstring); subclasses supply :meth:`predict`.

    Built in :meth:`reset` from the parameters and the context: :attr:`duties`
    (:class:`~usvlab_avoidance.colreg_duties.ColregDuties`), :attr:`decisions`
    (:class:`~usvlab_avoidance.decisions.DecisionKeeping`), :attr:`handback`
    (:class:`~usvlab_avoidance.handback.HandBack`), :attr:`search`
    (:class:`~usvlab_avoidance.search.CandidateSearch`) with its :attr:`grid` and :attr:`cost`, the
    TVO test :attr:`tvo` and the risk screen :attr:`risk`.  After a search, :attr:`last` holds its
    diagnostics (:class:`~usvlab_avoidance.search.CandidateSearch`); :attr:`searches` counts the
    searches of the run.
    """

    modes: ClassVar[tuple[str, ...]] = ("path_following", "standing_on", "avoiding", "no_free_velocity")
    passive_modes: ClassVar[frozenset[str]] = frozenset({"path_following", "standing_on"})
    handles_static_obstacles: ClassVar[bool] = True
    Params = SearchParams
    params: SearchParams

    def reset(self) -> None:
        """Build the collaborators for this run; ``d_min`` is the parameters' or else the context's (the scenario's).

        Raises
        ------
        ValueError
            If a given ``obstacle_domain_radius`` violates eq. (6) for that ``d_min``.
        """
        super().reset()
        context = self.context
        p = self.params
        d_min = context.d_min if p.d_min is None else p.d_min
        compiled = p.use_compiled
        self.d_min = d_min
        horizon = p.t_max if p.vo_horizon is None else p.vo_horizon
        self.tvo = TotalVelocityObstacle(p.cone_radius(d_min), horizon, p.hold_inside_domain, compiled)
        # a kept decision stays valid until it enters the cones shrunk by decision_hysteresis x safety_margin
        band = p.decision_hysteresis * p.safety_margin
        keep_radius = max(p.cone_radius(d_min) - band, d_min)
        self.tvo_kept = TotalVelocityObstacle(keep_radius, horizon, p.hold_inside_domain, compiled)
        # and a review (a voluntary change) takes only a decision clear of the cones grown by as much
        review_radius = p.cone_radius(d_min) + band
        self.tvo_review = TotalVelocityObstacle(review_radius, horizon, p.hold_inside_domain, compiled)
        self.risk = RiskScreen(d_min, p.t_max, compiled)
        self.grid = CandidateGrid.of(p.speed_min, p.speed_max, p.speed_step, p.course_window, p.course_step_deg)
        window = p.cost_scale == "window"
        self.cost = CostTerms(
            p.alpha,
            p.beta,
            p.gamma,
            max(p.speed_max - p.speed_min, 1e-9) if window else 1.0,
            p.course_window if window else 1.0,
        )
        settings = SearchSettings(
            math.radians(p.min_alteration_deg), p.min_speed_change, p.exhaustive_search, p.screening_chunk, p.escape_horizon
        )
        self.search = CandidateSearch(self.grid, self.cost, settings, self)
        restricted = np.array([Encounter[e.upper()] for e in p.restricted_encounters], dtype=np.int8)
        duties = DutySettings(p.colreg_duties == "rules", p.colregs, restricted, p.sectors, p.stand_on, d_min)
        self.duties = ColregDuties(duties)
        route = context.route
        goal = None
        if p.progress_review and route is not None and len(route) >= 2:
            (ax, ay), (gx, gy) = (float(v) for v in route[-2]), (float(v) for v in route[-1])
            goal = (gx, gy, math.atan2(gy - ay, gx - ax))
        keeping = KeepingSettings(
            p.decision == "persistent",
            p.min_decision_period,
            p.review_period,
            p.review_gain,
            goal,
            p.progress_period,
            p.progress_fraction,
        )
        self.decisions = DecisionKeeping(keeping, self)
        margins = RiskScreen(d_min + p.handback_margin, p.t_max + p.handback_time_margin, compiled)
        self.handback = HandBack(HandBackSettings(p.handback == "clear", p.handback_hold, p.handback_requires_opening, margins))
        # the paper read literally: a search at every sample while the command is at risk, nothing kept
        self._literal = p.colreg_duties == "paper" and p.decision == "every_sample" and p.handback == "immediate"
        self.disturbed = Disturbed(context, p.prediction_disturbance)
        chart = context.chart
        self.land: StaticClearance | None = None
        if chart is not None and len(chart):
            reach = p.speed_max * (self._longest_manoeuvre() + p.land_horizon) + p.d_min_static
            self.land = StaticClearance(chart, p.d_min_static, p.land_horizon, reach + p.handback_margin, p.handback_margin)
        self._land_kept: tuple[float, float] | None = None  # the land avoidance in force: speed, heading
        self._speed_now = 0.0  # the present surge speed (m/s), the least a path to land is checked at
        self._land_free: tuple[Array, tuple[float, float], np.ndarray] | None = None  # the last grid's land test

    # -- what tools and tests read -------------------------------------------------------------
    @property
    def grid_speeds(self) -> Array:
        """Speed per grid candidate (m/s), speed-major."""
        return self.grid.speeds

    @property
    def grid_offsets(self) -> Array:
        """Course offset from the present heading per grid candidate (rad), starboard first."""
        return self.grid.offsets

    @property
    def radius(self) -> float:
        """``r_A + r_B`` (m), the radius of the velocity-obstacle cones (eq. 6)."""
        return self.tvo.radius

    @property
    def horizon(self) -> float:
        """The cones are truncated at this time (s)."""
        return self.tvo.horizon

    @property
    def last(self) -> dict[str, Any] | None:
        """The diagnostics of the last search (:class:`~usvlab_avoidance.search.CandidateSearch`), ``None`` before one."""
        return self.search.last

    @property
    def searches(self) -> int:
        """Searches made in this run."""
        return self.search.searches

    def encounter(self, name: str) -> str | None:
        """The encounter latched for obstacle ``name`` in the present avoidance, if any."""
        return self.duties.encounter(name)

    # -- prediction and the tests of a candidate -----------------------------------------------
    @abstractmethod
    def predict(self, eta: Array, nu: Array, speeds: Array, courses: Array) -> Prediction:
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

    def _longest_manoeuvre(self) -> float:
        """The longest a predicted manoeuvre lasts (s): 0 for a linear prediction."""
        return 0.0

    def guidance_path(self, t: float, eta: Array, nu: Array, command: GuidanceCommand, horizon: float) -> GuidancePath | None:
        """The path the guidance law would sail from here (at ``t``, s) over ``horizon`` (s), ``None`` where the policy
        predicts the command as a constant course instead (``vo`` always: eq. 13 knows no law)."""
        return None

    def screen(self, eta: Array, nu: Array, obstacles: Obstacles, speeds: Array, courses: Array) -> tuple[np.ndarray, Array]:
        """``f_CPA`` (eqs. 14-15) and the predicted smallest future closest approach (m), per candidate ``(n,)``;
        near land, plus the land penalty (:mod:`usvlab_avoidance.static`), the closest approach including land."""
        prediction = self.predict(eta, nu, speeds, courses)
        if self.land is None:
            return self.traffic_screen(eta, nu, prediction, obstacles, courses)
        if len(obstacles):
            f, future = self.traffic_screen(eta, nu, prediction, obstacles, courses)
        else:
            f, future = np.zeros(len(speeds), dtype=bool), np.full(len(speeds), np.inf)
        if self._land_out_of_reach(eta, float(np.max(speeds, initial=0.0))):
            return f, future
        clearance = self.land.of(eta, self.land_prediction(eta, nu, speeds, courses, prediction), courses, abs(float(nu[0])))
        return f + self.land.penalty(clearance), np.minimum(future, clearance)

    def traffic_screen(
        self, eta: Array, nu: Array, prediction: Prediction, obstacles: Obstacles, courses: Array
    ) -> tuple[np.ndarray, Array]:
        """``f_CPA`` (eqs. 14-15) of the candidates' predictions ``prediction`` (of ``courses``, rad, from ``eta``,
        ``nu``) against the traffic from ``t_i`` on, and the predicted smallest future closest approach (m); a change
        of speed alone predicted to its settling (:meth:`speed_changes`) is screened over its transient too
        (:func:`~usvlab_avoidance.screening.transient_distances`)."""
        f, future = self.risk.screen(prediction, obstacles)
        changes = self.speed_changes(eta, prediction[0], courses)
        if not len(changes) or not len(obstacles):
            return f, future
        closest = self._transients(eta, nu, prediction, changes, obstacles).min(axis=1)
        f, future = f.copy(), future.copy()
        f[changes] |= closest <= self.risk.d_min
        future[changes] = np.minimum(future[changes], closest)
        return f, future

    def command_risk(
        self,
        eta: Array,
        nu: Array,
        prediction: Prediction,
        obstacles: Obstacles,
        speed: float,
        heading: float,
        screen: RiskScreen,
    ) -> np.ndarray:
        """Per obstacle ``(m,)``: eqs. (14)-(15) by ``screen`` for the guidance command ``speed`` (m/s), ``heading``
        (rad) predicted as a constant course (``prediction``, one row), its transient included if it changes the
        speed alone (:meth:`speed_changes`)."""
        risk = screen.risk_each(prediction, obstacles, speed, heading)
        changes = self.speed_changes(eta, prediction[0], np.array([heading]))
        if len(changes) and len(obstacles):
            risk = risk | (self._transients(eta, nu, prediction, changes, obstacles)[0] <= screen.d_min)
        return risk

    def _transients(self, eta: Array, nu: Array, prediction: Prediction, rows: np.ndarray, obstacles: Obstacles) -> Array:
        """The lower bound on the distances (m) ``(k, m)`` of the transients of the predicted ``rows``."""
        t_i, p_i, v_i = prediction
        return transient_distances(eta[:2], ned_velocity(eta, nu), t_i[rows], p_i[rows], v_i[rows], obstacles)

    def speed_changes(self, eta: Array, t_i: Array, courses: Array) -> np.ndarray:
        """The indices of the candidates whose prediction runs a change of speed alone to its settling (a transient
        from now to ``t_i`` on the present heading); none for eq. (13), whose ``t_i`` is 0."""
        return np.zeros(0, dtype=np.intp)

    def land_prediction(self, eta: Array, nu: Array, speeds: Array, courses: Array, prediction: Prediction | None) -> Prediction:
        """The prediction the land screen takes: the traffic's (``prediction`` if made already, else :meth:`predict`)."""
        return self.predict(eta, nu, speeds, courses) if prediction is None else prediction

    def _land_out_of_reach(self, eta: Array, speed: float) -> bool:
        """No path of these candidates (the fastest at ``speed`` m/s through the water) can come near land."""
        assert self.land is not None
        p = self.params
        fastest = max(speed, self._speed_now) + float(np.hypot(*self.disturbed.now.current))
        return self.land.out_of_reach(
            eta, fastest, self._longest_manoeuvre() + p.land_horizon, p.d_min_static + p.handback_margin
        )

    def free_velocities(self, p_a: Array, v: Array, obstacles: Obstacles, restricted: np.ndarray) -> np.ndarray:
        """``V_c`` membership of own velocities ``v`` ``(n, 2)``: outside the TVO, not ``V2`` of a restricted obstacle,
        and, near land, clear of it sailed straight for ``land_horizon`` (:meth:`StaticClearance.clear_velocities`)."""
        free = self.tvo.free(p_a, v, obstacles, restricted) if len(obstacles) else np.ones(len(v), dtype=bool)
        if self.land is None:
            return free
        cached = self._land_free
        if cached is not None and cached[0] is v and cached[1] == (float(p_a[0]), float(p_a[1])):
            return free & cached[2]  # the stages of one search test the same grid: land's part once
        fastest = float(np.max(np.hypot(v[:, 0], v[:, 1]), initial=0.0))
        if self.land.out_of_reach(p_a, max(fastest, self._speed_now), self.params.land_horizon, self.params.d_min_static):
            clear = np.ones(len(v), dtype=bool)
        else:
            clear = self.land.clear_velocities(p_a, v, self._speed_now)
        self._land_free = (v, (float(p_a[0]), float(p_a[1])), clear)
        return free & clear

    def kept_free(self, p_a: Array, v: Array, obstacles: Obstacles, restricted: np.ndarray) -> np.ndarray:
        """:meth:`free_velocities` for a decision in force: outside the cones shrunk by the hysteresis."""
        with self._cones(self.tvo_kept):
            return self.free_velocities(p_a, v, obstacles, restricted)

    @contextmanager
    def _cones(self, tvo: TotalVelocityObstacle) -> Iterator[None]:
        """The TVO test with ``tvo``'s cones for the time of a block."""
        present, self.tvo = self.tvo, tvo
        try:
            yield
        finally:
            self.tvo = present

    # -- decision ---------------------------------------------------------------------------
    def decide(self, t: float, eta: Array, nu: Array, obstacles: Obstacles, command: GuidanceCommand) -> AvoidanceDecision:
        """One decision of the set-based flow (see the module docstring).

        With a known disturbance (``prediction_disturbance``) everything below sees the own ship's
        motion over ground (:meth:`usvlab_avoidance.disturbance.Disturbed.ground_nu`)."""
        pf = self.passes_through(command)
        self.disturbed.update()
        nu = self.disturbed.ground_nu(eta, nu)
        self._speed_now = abs(float(nu[0]))
        if len(obstacles) == 0:
            self.duties.forget_encounters()
            self.decisions.end()
            decision = pf
        elif self._literal:
            decision = self._decide_literal(eta, nu, obstacles, command, pf)
        else:
            decision = self._decide(t, eta, nu, obstacles, command, pf)
        if self.land is None:
            return decision
        return self._clear_of_land(eta, nu, obstacles, command, decision)

    def _clear_of_land(
        self, eta: Array, nu: Array, obstacles: Obstacles, command: GuidanceCommand, decision: AvoidanceDecision
    ) -> AvoidanceDecision:
        """``decision`` if its predicted path keeps ``d_min_static`` from land, else the land decision in force while
        its own path keeps clear, else a search among the candidates that do (the traffic's velocity obstacles
        still count), kept from then on.  A land avoidance hands back once the decision's path keeps
        ``d_min_static + handback_margin`` (hysteresis)."""
        assert self.land is not None
        p = self.params
        if decision.searched and decision.mode == "avoiding":  # a search just made screened land already
            self._land_kept = None
            return decision
        if self._land_kept is None and decision.mode not in self.passive_modes:
            return decision  # a decision for the traffic: its search, or its validity check, screened land already
        passive = decision.mode in self.passive_modes
        needed = p.d_min_static + (p.handback_margin if self._land_kept is not None and passive else 0.0)
        fastest = max(abs(decision.speed), math.hypot(float(nu[0]), float(nu[1]))) + float(np.hypot(*self.disturbed.now.current))
        if self._land_kept is None and self.land.out_of_reach(eta, fastest, self._longest_manoeuvre() + p.land_horizon, needed):
            return decision  # no path this fast can come near land: nothing to predict
        if self._path_clearance(eta, nu, decision.speed, decision.heading) >= needed:
            self._land_kept = None
            return decision
        kept = self._land_kept
        if kept is not None and self._path_clearance(eta, nu, *kept) >= p.d_min_static:
            return AvoidanceDecision(kept[0], kept[1], "avoiding", target="land")
        none = np.zeros(len(obstacles), dtype=bool)
        # the first alteration for land is made readily apparent (rule 8's minimum), later ones as small as will do
        found = self._search(eta, nu, obstacles, command, none, none, kept is None)
        self._land_kept = (found.speed, found.heading)
        return AvoidanceDecision(found.speed, found.heading, found.mode, target="land", searched=True)

    def _path_clearance(self, eta: Array, nu: Array, speed: float, heading: float) -> float:
        """The clearance (m) from land of one velocity's predicted path."""
        assert self.land is not None
        speeds, headings = np.array([speed]), np.array([heading])
        prediction = self.land_prediction(eta, nu, speeds, headings, None)
        return float(self.land.of(eta, prediction, headings, abs(float(nu[0])))[0])

    def _decide_literal(
        self, eta: Array, nu: Array, obstacles: Obstacles, command: GuidanceCommand, pf: AvoidanceDecision
    ) -> AvoidanceDecision:
        """The paper read literally: at every sample, screen the command and search while it is at risk."""
        u_d, psi_d = float(command.speed[0]), float(command.heading[0])
        risk_pf, _ = self.screen(eta, nu, obstacles, np.array([u_d]), np.array([psi_d]))
        if not risk_pf[0]:
            self.duties.forget_encounters()
            return pf
        self.duties.latch_all(eta, nu, obstacles)
        restricted = self.duties.restricted_latched(obstacles.names)
        return self._search(eta, nu, obstacles, command, restricted, np.zeros(len(obstacles), dtype=bool), False)

    def _decide(
        self, t: float, eta: Array, nu: Array, obstacles: Obstacles, command: GuidanceCommand, pf: AvoidanceDecision
    ) -> AvoidanceDecision:
        """Persistent decisions, COLREG duties and hand-back (see the module docstring)."""
        u_d, psi_d = float(command.speed[0]), float(command.heading[0])
        v_own = ned_velocity(eta, nu)
        # the guidance command predicted once: the risk check and the hand-back's margin checks share it
        prediction = self.predict(eta, nu, np.array([u_d]), np.array([psi_d]))
        t_i = float(prediction[0][0])
        path = self.guidance_path(t, eta, nu, command, t_i + self.params.t_max + self.params.handback_time_margin)
        if path is None:
            risk = self.command_risk(eta, nu, prediction, obstacles, u_d, psi_d, self.risk)
        else:
            risk = self.risk.along(path, obstacles, t_i + self.params.t_max)[0]

        def margin_risk(screen: RiskScreen) -> np.ndarray:
            if path is not None:
                port = self.duties.port_turn_at_risk(eta, nu, path, obstacles, codes, self.params.t_max)
                alongside = self.duties.not_past(eta, obstacles)
                return screen.along(path, obstacles, t_i + screen.t_max)[0] | port | alongside
            steady = screen.risk_each(prediction, obstacles, u_d, psi_d, True)
            return self.command_risk(eta, nu, prediction, obstacles, u_d, psi_d, screen) | steady

        duties, kept = self.duties, self.decisions.kept
        if kept is None and not risk.any():
            if duties.any_latched:
                duties.release(eta, v_own, obstacles, risk)
            return pf
        codes = duties.latch(eta, nu, obstacles, risk, None if kept is None else kept.origin)
        acting = duties.acting(eta, v_own, obstacles, codes, risk)
        threat = risk & acting
        if kept is None:
            duties.release(eta, v_own, obstacles, risk)
            if not threat.any():
                return pf if not risk.any() else self.passes_through(command, "standing_on")
            kept = self.decisions.start(t, u_d, psi_d)
        kept.threats |= {n for n, th in zip(obstacles.names, threat) if th}
        threatened = bool(threat.any())
        if self.handback.due(t, kept, threatened, margin_risk, obstacles, acting, eta, v_own):
            self.decisions.end()
            duties.release(eta, v_own, obstacles, risk)
            return pf
        restricted = duties.restricted(codes, acting)
        # reviewed while the guidance's path is not clear: at risk, or within the hand-back's margins of any vessel
        blocked = threatened or kept.free_since is None
        verdict = self.decisions.verdict(kept, t, blocked, eta, nu, obstacles, restricted, u_d)
        if verdict is Verdict.KEEP:
            return AvoidanceDecision(kept.speed, kept.heading, "avoiding")
        return self._search_again(t, eta, nu, obstacles, command, kept, codes, acting, threat, restricted, verdict)

    def _search_again(
        self,
        t: float,
        eta: Array,
        nu: Array,
        obstacles: Obstacles,
        command: GuidanceCommand,
        kept: KeptDecision,
        codes: np.ndarray,
        acting: np.ndarray,
        threat: np.ndarray,
        restricted: np.ndarray,
        verdict: Verdict,
    ) -> AvoidanceDecision:
        """A search within an episode under the COLREG duties; a review keeps the decision in force unless the
        new one is clearly cheaper (eq. 16 at the present command), a progress review unless the new one brings the
        own ship nearer its goal faster."""
        duties, names = self.duties, obstacles.names
        review = verdict is not Verdict.SEARCH
        no_port = duties.no_port_turn(eta, obstacles, codes, acting, review)
        constraints = SideConstraints(
            restricted,
            no_port,
            not review and duties.first_action(names, threat),  # a review corrects a course that keeps clear already
            duties.sides(names),
            duties.no_astern(names),
            duties.port_limit(eta, ned_velocity(eta, nu), obstacles, no_port),
        )
        # a decision that makes no progress is reviewed against the candidates around the guidance's command
        centre = float(command.heading[0]) if verdict is Verdict.PROGRESS else None
        with self._cones(self.tvo_review if review else self.tvo):
            decision = self.search.run(eta, nu, obstacles, command, constraints, centre)
        if verdict is Verdict.REVIEW:
            u_d, psi_d = float(command.speed[0]), float(command.heading[0])
            kept_cost = self.cost.base(kept.speed, kept.heading, u_d, psi_d)
            new_cost = self.cost.base(decision.speed, decision.heading, u_d, psi_d)
            keep = self.decisions.review_keeps(kept_cost, new_cost, decision) or not self._apparent(kept, decision)
        else:
            keep = verdict is Verdict.PROGRESS and self.decisions.progress_keeps(kept, decision, eta)
        if keep:
            kept.searched_at = t
            return AvoidanceDecision(kept.speed, kept.heading, "avoiding")  # kept: not a decision of this search
        kept.adopt(t, decision)
        duties.note_decision(eta, decision, obstacles, kept.threats)
        return decision

    def _apparent(self, kept: KeptDecision, new: AvoidanceDecision) -> bool:
        """A review's change of the decision in force is readily apparent (rule 8(b): a succession of small
        alterations is avoided): its course by at least ``min_alteration_deg``, or its speed by ``min_speed_change``
        of the kept speed."""
        p = self.params
        turn = abs(math.degrees(wrap_angle(new.heading - kept.heading)))
        return turn >= p.min_alteration_deg - 1e-6 or abs(new.speed - kept.speed) >= p.min_speed_change * kept.speed - 1e-9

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
        return self.search.run(eta, nu, obstacles, command, SideConstraints(restricted, no_port, substantial, sides))


class VO(VelocitySearchPolicy):
    """The paper's comparison method: the search with the linear prediction of eq. (13).

    Each candidate is assumed to be taken at once from the present position:
    ``t_i = 0`` and the velocity is ``u (cos psi, sin psi)``.
    """

    kind: ClassVar[str] = "vo"
    Params = SearchParams

    def predict(self, eta: Array, nu: Array, speeds: Array, courses: Array) -> Prediction:
        """Linear prediction, eq. (13): the candidate velocity from the present position at ``t_i = 0`` (plus the
        known current)."""
        return linear_prediction(eta, nu, speeds, courses, None if self.disturbed.calm else self.disturbed.now)


class PVO(VelocitySearchPolicy):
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

    def reset(self) -> None:
        """The collaborators of :meth:`VelocitySearchPolicy.reset` and the closed-loop prediction on the context's rollout."""
        super().reset()
        context = self.context
        p = self.params
        self.prediction = ClosedLoopPrediction.of(
            context.rollout,
            p.prediction_step or context.dt,
            p.course_tolerance_deg,
            p.rollout_cap,
            p.post_manoeuvre_velocity == "candidate",
            p.speed_tolerance,
        )
        route = context.route
        self._grid_prediction: tuple[tuple[Any, ...], Prediction, Prediction] | None = None
        self._guidance_cache: tuple[float, GuidancePath, tuple[float, float], float] | None = None
        self.guidance_prediction: LOSGuidancePrediction | None = None
        if p.guidance_prediction == "los" and route is not None and len(route) >= 2:
            self.guidance_prediction = LOSGuidancePrediction(
                context.rollout,
                np.asarray(route, dtype=float),
                p.guidance_lookahead,
                p.prediction_step or context.dt,
                p.guidance_segment,
            )

    def land_prediction(self, eta: Array, nu: Array, speeds: Array, courses: Array, prediction: Prediction | None) -> Prediction:
        """The land screen predicts every candidate to its heading's settling, a change of speed alone at once
        (``speed_tolerance`` is the traffic's): its path runs on at no less than the present speed
        (:meth:`usvlab_avoidance.static.StaticClearance.of`), so a later start would only lengthen it.  For a grid
        just predicted (:meth:`predict`) that is the kept prediction's pair, from the same rollouts."""
        if self.params.speed_tolerance is None:
            return super().land_prediction(eta, nu, speeds, courses, prediction)
        memo = self._grid_prediction
        if memo is not None and prediction is memo[1] and self._same_grid(memo[0], speeds, courses, eta, nu):
            return memo[2]
        return self._closed_loop(eta, nu, speeds, courses, settle_speed=False)

    def speed_changes(self, eta: Array, t_i: Array, courses: Array) -> np.ndarray:
        """With ``speed_tolerance``, the candidates the closed-loop prediction rolled on to a settled speed
        (:meth:`ClosedLoopPrediction.rolled_on`): the paper's screen starts at ``t_i``, which for a turn is the few
        seconds of its heading change, for a change of speed up to ``rollout_cap``."""
        return self.prediction.rolled_on(float(eta[2]), t_i, courses)

    def _in_water(self, eta: Array, nu: Array) -> tuple[Array, DisturbanceEstimate | None]:
        """``nu`` (over ground) through the water and the known disturbance the prediction integrates (``None``:
        calm)."""
        if self.disturbed.calm:
            return nu, None
        return self.disturbed.water_nu(eta, nu), self.disturbed.now

    def _closed_loop(self, eta: Array, nu: Array, speeds: Array, courses: Array, settle_speed: bool = True) -> Prediction:
        """The closed-loop prediction through the water, in the known disturbance (``nu`` over ground)."""
        water, disturbance = self._in_water(eta, nu)
        return self.prediction(eta, water, speeds, courses, disturbance, settle_speed)

    def _closed_loop_paired(self, eta: Array, nu: Array, speeds: Array, courses: Array) -> tuple[Prediction, Prediction]:
        """:meth:`_closed_loop` and, from the same rollouts, with ``settle_speed=False``."""
        water, disturbance = self._in_water(eta, nu)
        return self.prediction.paired(eta, water, speeds, courses, disturbance)

    def _longest_manoeuvre(self) -> float:
        """``rollout_cap`` (s)."""
        return float(self.params.rollout_cap)

    def guidance_path(self, t: float, eta: Array, nu: Array, command: GuidanceCommand, horizon: float) -> GuidancePath | None:
        """With ``guidance_prediction: los``, the closed loop under LOS towards the route
        (:class:`~usvlab_avoidance.prediction.LOSGuidancePrediction`), ``None`` where LOS does not explain the command.

        A path is predicted again only when the ship has left the last one (by 0.3 m or 0.5 deg, as while it
        avoids), after 10 s, or for another command speed or leg; otherwise the last one is read from where the
        ship is on it (the same path: the ship follows the law it predicts)."""
        los = self.guidance_prediction
        if los is None or command.path_angle is None:
            return None
        u_d, psi_d, leg = float(command.speed[0]), float(command.heading[0]), float(command.path_angle[0])
        cached = self._guidance_cache
        if cached is not None and self.disturbed.calm:
            t0, last, key, asked = cached
            age = t - t0
            at_goal = last.t[-1] < asked - 1e-9  # the path ended at the goal: it covers all there is
            covers = last.t[-1] >= age + horizon - 1e-9 or (at_goal and age < last.t[-1])
            if key == (u_d, leg) and age <= GUIDANCE_REUSE - 1e-9 and covers:
                p, h = last.at(age)
                on_it = math.hypot(p[0] - eta[0], p[1] - eta[1]) < 0.3 and abs(wrap_angle(h - float(eta[2]))) < math.radians(0.5)
                if on_it or age < GUIDANCE_PERIOD - 1e-9:
                    return last.since(age, eta[:2], ned_velocity(eta, nu), float(eta[2]))
        e = float(command.cross_track_error[0])
        asked = horizon + GUIDANCE_REUSE
        if self.disturbed.calm:
            path = los(eta, nu, u_d, psi_d, leg, e, asked)
        else:
            path = los(eta, self.disturbed.water_nu(eta, nu), u_d, psi_d, leg, e, horizon, self.disturbed.now)
        self._guidance_cache = None if path is None else (t, path, (u_d, leg), asked)
        return path

    def predict(self, eta: Array, nu: Array, speeds: Array, courses: Array) -> Prediction:
        """Closed-loop prediction, eqs. (11)-(12): the state when the heading change is accomplished (through the
        water, in the known disturbance; ``nu`` is the motion over ground :meth:`decide` works with).

        The prediction of a whole grid is kept (read-only) for the next call with the same candidate arrays from the
        same state: the stages of one search (the escape's screen and its distance after the manoeuvre) share it."""
        memo = self._grid_prediction
        if memo is not None and self._same_grid(memo[0], speeds, courses, eta, nu):
            return memo[1]
        if len(speeds) < GRID_MEMO:
            return self._closed_loop(eta, nu, speeds, courses)
        result, at_once = self._closed_loop_paired(eta, nu, speeds, courses)
        for part in (*result, *at_once):
            part.setflags(write=False)
        self._grid_prediction = ((speeds, courses, tuple(eta.tolist()), tuple(nu.tolist()), self.disturbed.now), result, at_once)
        return result

    def _same_grid(self, key: tuple[Any, ...], speeds: Array, courses: Array, eta: Array, nu: Array) -> bool:
        """``key`` is that of the same candidate arrays from the same state in the same disturbance."""
        return (
            key[0] is speeds
            and key[1] is courses
            and key[4] is self.disturbed.now
            and key[2] == tuple(eta.tolist())
            and key[3] == tuple(nu.tolist())
        )
