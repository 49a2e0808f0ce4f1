"""Decision keeping for the VO search policies: the decision in force, whether it still holds, when it is reviewed.

With ``decision: persistent`` a decision, once made, is kept while it stays valid by the
policy's own criteria: outside the total VO of the present geometry, still COLREG-admissible and
free of risk by the policy's own prediction (``f_CPA = 0``); only then is the search run again,
and not more often than ``min_decision_period``.  While the guidance's command stays at risk a
kept decision is reviewed every ``review_period``: a new search whose answer replaces it only if
it is cheaper by ``review_gain`` (eq. 16).  With ``every_sample`` the search runs afresh at
every sampling period.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field

import numpy as np

from usvlab import Array, AvoidanceDecision, Obstacles
from usvlab.contract.kinematics import course_velocity

from .screening import CandidateModel


@dataclass
class KeptDecision:
    """One avoidance episode: the decision in force and the obstacles avoided.

    Attributes
    ----------
    speed, heading
        The decision in force (m/s, rad).
    searched_at
        When it was last searched for (s).
    threats
        The obstacles avoided in this episode.
    free_since
        Since when the guidance's command has been free of risk with margins (s), ``None`` while it is not.
    first
        No search has been made in this episode yet (the decision is the guidance's command).
    origin
        The guidance's heading (rad) when the episode began.
    """

    speed: float
    heading: float
    searched_at: float
    threats: set[str] = field(default_factory=set)
    free_since: float | None = None
    first: bool = True
    origin: float = 0.0

    def __post_init__(self) -> None:
        self.origin = self.heading

    def adopt(self, t: float, decision: AvoidanceDecision) -> None:
        """``decision``, searched at ``t`` (s), is the one in force."""
        self.speed, self.heading, self.searched_at, self.first = decision.speed, decision.heading, t, False


class Verdict(enum.Enum):
    """What to do with the kept decision at a sample."""

    KEEP = "keep"
    """Still valid: keep it without a search."""
    REVIEW = "review"
    """Still valid, but due for a review: search, and switch only to a clearly cheaper decision."""
    PROGRESS = "progress"
    """Still valid, but no longer bringing the own ship nearer its goal: search, and switch to a decision that does
    more."""
    SEARCH = "search"
    """No longer valid (or none made yet, or every-sample decisions): search afresh."""


@dataclass(frozen=True)
class KeepingSettings:
    """What decision keeping reads of the parameters.

    Attributes
    ----------
    persistent
        Keep decisions while valid (``decision: persistent``); else search at every sample.
    min_period
        A kept decision is searched again at most this often (s).
    review_period
        Review period (s) while the command stays at risk; ``None``: never.
    review_gain
        Cost improvement a review needs to switch.
    goal
        The route's last waypoint ``[north, east]`` (m) and the bearing (rad) of its last leg, or ``None``: a kept
        decision that no longer brings the own ship nearer its goal (beyond it: along the last leg) is reviewed.
    progress_period
        Such a decision is reviewed at most this often (s).
    progress_fraction
        "No longer nearer": the decision closes the goal at less than this fraction of the command's speed.
    """

    persistent: bool
    min_period: float
    review_period: float | None
    review_gain: float
    goal: tuple[float, float, float] | None = None
    progress_period: float = 10.0
    progress_fraction: float = 0.0


class DecisionKeeping:
    """The kept decision of the present episode (:attr:`kept`), its validity and its reviews."""

    def __init__(self, settings: KeepingSettings, model: CandidateModel) -> None:
        self.settings = settings
        self.model = model
        self.kept: KeptDecision | None = None

    def start(self, t: float, speed: float, heading: float) -> KeptDecision:
        """A new episode at ``t`` (s), starting from the guidance's command."""
        self.kept = KeptDecision(speed, heading, t)
        return self.kept

    def end(self) -> None:
        """The episode is over (back to path following)."""
        self.kept = None

    def still_valid(self, kept: KeptDecision, eta: Array, nu: Array, obstacles: Obstacles, restricted: np.ndarray) -> bool:
        """The decision in force is outside the TVO of the present geometry (its cones shrunk by the hysteresis,
        ``decision_hysteresis``), COLREG-admissible and free of risk."""
        v = course_velocity(kept.speed, kept.heading)[None, :]
        if not self.model.kept_free(eta[:2], v, obstacles, restricted)[0]:
            return False
        f_cpa, _ = self.model.screen(eta, nu, obstacles, np.array([kept.speed]), np.array([kept.heading]))
        return not bool(f_cpa[0])

    def verdict(
        self,
        kept: KeptDecision,
        t: float,
        threatened: bool,
        eta: Array,
        nu: Array,
        obstacles: Obstacles,
        restricted: np.ndarray,
        speed: float = 0.0,
    ) -> Verdict:
        """Keep, review or search again at ``t`` (s); ``threatened``: the guidance's command is at risk, ``speed`` its
        speed (m/s)."""
        s = self.settings
        if kept.first or not s.persistent:
            return Verdict.SEARCH
        if self.still_valid(kept, eta, nu, obstacles, restricted) or t - kept.searched_at < s.min_period - 1e-9:
            since = t - kept.searched_at
            stalled = s.goal is not None and since >= s.progress_period - 1e-9
            if stalled and self.progress(kept.speed, kept.heading, eta) < s.progress_fraction * speed:
                return Verdict.PROGRESS
            due = s.review_period is not None and threatened and since >= s.review_period - 1e-9
            return Verdict.REVIEW if due else Verdict.KEEP
        return Verdict.SEARCH

    def progress(self, speed: float, heading: float, eta: Array) -> float:
        """How fast (m/s) the velocity ``speed``, ``heading`` brings the own ship at ``eta`` nearer its goal: towards
        the last waypoint while it is ahead along the last leg, along the last leg beyond it; ``inf`` without a
        route."""
        goal = self.settings.goal
        if goal is None:
            return math.inf
        gx, gy, leg = goal
        dx, dy = gx - float(eta[0]), gy - float(eta[1])
        if dx * math.cos(leg) + dy * math.sin(leg) > 0.0:
            bearing = math.atan2(dy, dx)
        else:
            bearing = leg
        return speed * math.cos(heading - bearing)

    def progress_keeps(self, kept: KeptDecision, new: AvoidanceDecision, eta: Array) -> bool:
        """A progress review keeps the decision in force unless the new one avoids and brings the own ship nearer
        its goal faster."""
        if new.mode != "avoiding":
            return True
        return self.progress(new.speed, new.heading, eta) <= self.progress(kept.speed, kept.heading, eta) + 0.1

    def review_keeps(self, kept_cost: float, new_cost: float, new: AvoidanceDecision) -> bool:
        """A review keeps the decision in force unless the new one avoids and is cheaper by ``review_gain``."""
        return new.mode != "avoiding" or new_cost + self.settings.review_gain > kept_cost
