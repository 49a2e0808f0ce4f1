"""The parameters of ``vo`` and ``pvo``: one flat model for the user, the scenario's ``params``.

Each collaborator of the search reads its own part of them, grouped in a small frozen settings
object built once when the policy is reset (:mod:`usvlab_avoidance.colreg_duties`,
:mod:`usvlab_avoidance.decisions`, :mod:`usvlab_avoidance.handback`,
:mod:`usvlab_avoidance.screening`, :mod:`usvlab_avoidance.search`).  Defaults from Table 2 of the
paper; ``d_min`` left out (``None``) is the scenario's safe distance, handed to the policy in its
:class:`usvlab.AvoidanceContext`.
"""

from __future__ import annotations

import math
from typing import Any, Literal

from pydantic import Field, model_validator

from usvlab import ComponentParams
from usvlab.contract.colregs import EncounterSectors, StandOnTrigger

from .disturbance import Mode, mode_field
from .velocity_obstacle import domain_radius_b

EncounterName = Literal["head_on", "overtaking", "overtaken", "crossing_give_way", "crossing_stand_on"]
DEFAULT_RESTRICTED: tuple[EncounterName, ...] = ("head_on", "crossing_give_way")


class SearchParams(ComponentParams):
    """Parameters shared by ``vo`` and ``pvo``; defaults from Table 2 of the paper."""

    d_min: float | None = Field(
        None,
        gt=0,
        description="safe distance d_min of eqs. (2), (5), (14), m (Table 2); None: the scenario's d_min "
        "(a value given here overrides it for the policy only)",
    )
    t_max: float = Field(50.0, gt=0, description="latest time to act t_max of eqs. (5), (15), s (Table 2)")
    own_domain_radius: float = Field(8.0, gt=0, description="own ship domain radius r_A of eq. (6), m (Table 2 'R = 8 m')")
    obstacle_domain_radius: float | None = Field(
        None, gt=0, description="obstacle domain radius r_B, m; default d_min - r_A + safety_margin (eq. 6)"
    )
    safety_margin: float = Field(
        2.0,
        ge=0,
        description="r_A + r_B - d_min when obstacle_domain_radius is not given, m; 0 is eq. (6)'s boundary (pvo with "
        "its defaults keeps d_min + safety_margin / 2 in the closed loop: every canonical and generated encounter)",
    )
    vo_horizon: float | None = Field(None, gt=0, description="VO cones truncated at this time, s; default t_max")
    decision_hysteresis: float = Field(
        0.0,
        ge=0,
        le=1,
        description="this fraction of safety_margin is a hysteresis on the cones: a decision in force stays valid "
        "until it enters the cones shrunk by it, and a review takes only a decision clear of the cones grown by it "
        "(decisions not chosen on the boundary they would leave at the next sample); 0: the cones of eq. (6) alone",
    )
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
        description="while the guidance's path is not clear (its command at risk, or within the hand-back's margins "
        "of any vessel), search again this often and take the new decision if it is cheaper than the kept one by "
        "review_gain (lets go of a course that no longer leads anywhere; a review is a correction, not a first "
        "action, and may turn back to port as far as the heading the give-way duty began with), s; None: never",
    )
    review_gain: float = Field(
        2.0, ge=0, description="cost improvement (eq. 16, configured scale) a review needs to switch (pvo: 0.5)"
    )
    progress_review: bool = Field(
        False,
        description="a kept decision that no longer brings the own ship nearer its goal (closes the route's last "
        "waypoint, beyond it the last leg, at less than progress_fraction of the command's speed: an escape that "
        "sails away, a slow or diverging course kept past the goal) is searched again, at most every "
        "progress_period, among the courses around the guidance's command, and replaced by the new decision if "
        "that brings the ship nearer its goal faster (by 0.1 m/s); False: only the reviews of review_period (pvo: "
        "True)",
    )
    progress_period: float = Field(
        10.0, gt=0, description="how often (and how long after its search) a decision that makes no progress is reviewed, s"
    )
    progress_fraction: float = Field(
        0.6,
        ge=0,
        le=1,
        description="a kept decision makes no progress when it closes the goal at less than this fraction of the "
        "command's speed (0: only one that sails away from it)",
    )
    handback: Literal["clear", "immediate"] = Field(
        "clear",
        description="back to the path once the command (with guidance_prediction los: the path LOS would sail) has "
        "been free of risk with the margins for handback_hold, with every vessel, not only those avoided; with "
        "colreg_duties rules also not while alongside a vessel being overtaken (neither ahead of it by d_min nor "
        "astern of it, rule 13) nor by a turn to port of the give-way duty's heading (of the present heading, for a "
        "vessel the own ship stands on to) while the risk of eq. (5) exists on the velocities of the path (rules 14, "
        "15, 17) (clear); or as soon as the command is free of risk (immediate, the paper)",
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
        "rules",
        description="COLREG responsibilities of rules 8 and 13-17 (rules) or Step 1 alone (paper); with rules an "
        "overtaken vessel's track is not crossed astern of it once the own ship has acted for it (one side only, "
        "rule 13), and no course is taken to port of the heading a give-way duty began with (the heading the "
        "avoidance started from), nor to port at all while a stand-on duty is pending towards a vessel closing "
        "from forward of the own port quarter",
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
    prediction_disturbance: Mode = mode_field()
    d_min_static: float = Field(
        15.0, gt=0, description="clearance a predicted path keeps from static obstacles (land), m (scenarios with land)"
    )
    land_horizon: float = Field(
        30.0, gt=0, description="how long a candidate's course is followed after its manoeuvre when checked against land, s"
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
        if self.d_min is not None:
            self.cone_radius(self.d_min)
        return self

    def cone_radius(self, d_min: float) -> float:
        """``r_A + r_B`` of eq. (6), the radius of every obstacle's velocity-obstacle cone, for the safe distance ``d_min``.

        ``r_B`` is ``obstacle_domain_radius`` if given, else the smallest radius eq. (6) allows plus
        ``safety_margin``.

        Raises
        ------
        ValueError
            If the given ``obstacle_domain_radius`` violates eq. (6), ``r_A + r_B >= d_min``.
        """
        smallest = domain_radius_b(d_min, self.own_domain_radius)
        if self.obstacle_domain_radius is None:
            return self.own_domain_radius + (smallest + self.safety_margin)
        if self.obstacle_domain_radius < smallest:
            raise ValueError(f"eq. (6) requires r_A + r_B >= d_min (d_min = {d_min:g} m)")
        return self.own_domain_radius + self.obstacle_domain_radius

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


class PVOParams(SearchParams):
    """Parameters of ``pvo``: those of ``vo`` plus the closed-loop prediction's."""

    course_tolerance_deg: float = Field(1.0, gt=0, description="course change accomplished below this heading error, deg")
    rollout_cap: float = Field(15.0, gt=0, description="longest prediction of a manoeuvre, s")
    prediction_step: float | None = Field(
        None, gt=0, description="integration step of the prediction, s; default the sampling period T"
    )
    speed_tolerance: float | None = Field(
        None,
        gt=0,
        description="a candidate that keeps the present heading (within course_tolerance_deg) changes its speed "
        "alone: with a tolerance, m/s, its manoeuvre is accomplished once the surge speed error is below it, within "
        "rollout_cap, and its transient is screened too (fewer alterations in the random encounters, more in a "
        "harbour replay: docs/seamanship.md); null (default): at once, the paper's criterion, which predicts such a "
        "candidate at the present speed",
    )
    post_manoeuvre_velocity: Literal["predicted", "candidate"] = Field(
        "predicted", description="velocity used after t_i: the predicted one (paper) or the candidate's"
    )
    decision_hysteresis: float = Field(
        0.5,
        ge=0,
        le=1,
        description="this fraction of safety_margin is a hysteresis on the cones (see vo; 0 for vo, whose linear "
        "prediction would spend it: kept longer, its decisions come closer)",
    )
    review_gain: float = Field(
        0.5,
        ge=0,
        description="cost improvement (eq. 16, configured scale) a review needs to switch: a quarter of the vo default, "
        "so that a course that diverges from a path at risk is let go of (a parallel course, a faster one)",
    )
    progress_review: bool = Field(
        True, description="review a kept decision that no longer brings the own ship nearer its goal (see vo)"
    )
    guidance_prediction: Literal["los", "command"] = Field(
        "los",
        description="how the risk check, the reviews and the hand-back predict the path-following command: as the law "
        "it comes from, LOS towards the route (psi_d = psi_p + atan(-e / guidance_lookahead), eq. 17, on the context's "
        "route), rolled forward in closed loop until the goal, with the risk anywhere on that path within the horizon "
        "(los; a command LOS does not explain at the present position within 2 deg, a ship settled on the line or "
        "beyond its goal fall back to command), or as the command held as a constant course (command, the paper)",
    )
    guidance_lookahead: float = Field(
        40.0,
        gt=0,
        description="the look-ahead distance Delta the guidance prediction assumes (the scenario's is not visible to "
        "the policy), m (Table 2)",
    )
    guidance_segment: float = Field(1.0, gt=0, description="the guidance prediction holds each LOS heading this long, s")
