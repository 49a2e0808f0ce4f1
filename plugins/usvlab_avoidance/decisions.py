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
    """

    speed: float
    heading: float
    searched_at: float
    threats: set[str] = field(default_factory=set)
    free_since: float | None = None
    first: bool = True

    def adopt(self, t: float, decision: AvoidanceDecision) -> None:
        """``decision``, searched at ``t`` (s), is the one in force."""
        self.speed, self.heading, self.searched_at, self.first = decision.speed, decision.heading, t, False


class Verdict(enum.Enum):
    """What to do with the kept decision at a sample."""

    KEEP = "keep"
    """Still valid: keep it without a search."""
    REVIEW = "review"
    """Still valid, but due for a review: search, and switch only to a clearly cheaper decision."""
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
    """

    persistent: bool
    min_period: float
    review_period: float | None
    review_gain: float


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
        """The decision in force is outside the TVO of the present geometry, COLREG-admissible and free of risk."""
        v = course_velocity(kept.speed, kept.heading)[None, :]
        if not self.model.free_velocities(eta[:2], v, obstacles, restricted)[0]:
            return False
        f_cpa, _ = self.model.screen(eta, nu, obstacles, np.array([kept.speed]), np.array([kept.heading]))
        return not bool(f_cpa[0])

    def verdict(
        self, kept: KeptDecision, t: float, threatened: bool, eta: Array, nu: Array, obstacles: Obstacles, restricted: np.ndarray
    ) -> Verdict:
        """Keep, review or search again at ``t`` (s); ``threatened``: the guidance's command is at risk."""
        s = self.settings
        if kept.first or not s.persistent:
            return Verdict.SEARCH
        if self.still_valid(kept, eta, nu, obstacles, restricted) or t - kept.searched_at < s.min_period - 1e-9:
            due = s.review_period is not None and threatened and t - kept.searched_at >= s.review_period - 1e-9
            return Verdict.REVIEW if due else Verdict.KEEP
        return Verdict.SEARCH

    def review_keeps(self, kept_cost: float, new_cost: float, new: AvoidanceDecision) -> bool:
        """A review keeps the decision in force unless the new one avoids and is cheaper by ``review_gain``."""
        return new.mode != "avoiding" or new_cost + self.settings.review_gain > kept_cost
