"""The hand-back of the VO search policies: when to return from avoidance to path following.

``immediate`` (the paper) hands back as soon as the guidance's command is free of risk.
``clear`` (the default) adds hysteresis: the guidance's predicted path must have been free of
risk with every vessel for ``hold`` seconds with margins on ``d_min`` and ``t_max`` (the policy
says what is at risk: the path LOS would sail for ``pvo``, a constant course, with the sway of the
turn back persisting or decaying, for ``vo``; and, under the rules, a vessel overtaken alongside
or a turn to port at risk); with ``requires_opening`` also every obstacle avoided in the episode
must be past its closest approach and opening.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from usvlab import Array, Obstacles

from .colreg_duties import opening
from .decisions import KeptDecision
from .screening import RiskScreen


@dataclass(frozen=True)
class HandBackSettings:
    """What the hand-back reads of the parameters.

    Attributes
    ----------
    clear
        Hand back with hysteresis (``handback: clear``); else at once (``immediate``).
    hold
        How long the command must stay free of risk with margins (s).
    requires_opening
        Also wait until every avoided obstacle is past and opening.
    margins
        The risk test with the margins: ``d_min + handback_margin``, ``t_max + handback_time_margin``.
    """

    clear: bool
    hold: float
    requires_opening: bool
    margins: RiskScreen


class HandBack:
    """Decides, at each sample of an episode, whether the policy returns to path following."""

    def __init__(self, settings: HandBackSettings) -> None:
        self.settings = settings

    def due(
        self,
        t: float,
        kept: KeptDecision,
        threatened: bool,
        margin_risk: Callable[[RiskScreen], np.ndarray],
        obstacles: Obstacles,
        acting: np.ndarray,
        eta: Array,
        v_own: Array,
    ) -> bool:
        """Hand back at ``t`` (s)?

        Parameters
        ----------
        kept
            The episode; its ``free_since`` is kept up to date here.
        threatened
            The guidance's command is at risk for an obstacle the own ship acts for.
        margin_risk
            Per obstacle, the guidance's predicted path at risk by the screen it is given (the margins).
        acting
            Per obstacle: the own ship acts for it.
        eta, v_own
            The own pose and NED velocity.
        """
        s = self.settings
        if threatened:
            kept.free_since = None
            return False
        if not s.clear:
            return True
        if margin_risk(s.margins).any():  # every obstacle: a return to the path into a new risk is no hand-back
            kept.free_since = None
        elif kept.free_since is None:
            kept.free_since = t
        if kept.free_since is None or t - kept.free_since < s.hold - 1e-9:
            return False
        if not s.requires_opening:
            return True
        past = opening(eta, v_own, obstacles)
        return all(past[j] for j, n in enumerate(obstacles.names) if n in kept.threats)
