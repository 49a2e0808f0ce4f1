"""The hand-back of the VO search policies: when to return from avoidance to path following.

``immediate`` (the paper) hands back as soon as the guidance's command is free of risk.
``clear`` (the default) adds hysteresis: the command must have been free of risk for ``hold``
seconds with margins on ``d_min`` and ``t_max``, whether the sway of the turn back persists (the
command's prediction) or decays (the command's own velocity after the manoeuvre); with
``requires_opening`` also every obstacle avoided in the episode must be past its closest
approach and opening.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from usvlab import Array, Obstacles

from .colreg_duties import opening
from .decisions import KeptDecision
from .screening import Prediction, RiskScreen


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
        command: tuple[float, float],
        prediction: Prediction,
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
        command, prediction
            The guidance's ``(u_d, psi_d)`` and the policy's prediction of it.
        acting
            Per obstacle: the own ship acts for it (the margins count for these only).
        eta, v_own
            The own pose and NED velocity.
        """
        s = self.settings
        if threatened:
            kept.free_since = None
            return False
        if not s.clear:
            return True
        u_d, psi_d = command
        at_risk = s.margins.risk_each(prediction, obstacles, u_d, psi_d) | s.margins.risk_each(
            prediction, obstacles, u_d, psi_d, True
        )
        if (at_risk & acting).any():
            kept.free_since = None
        elif kept.free_since is None:
            kept.free_since = t
        if kept.free_since is None or t - kept.free_since < s.hold - 1e-9:
            return False
        if not s.requires_opening:
            return True
        past = opening(eta, v_own, obstacles)
        return all(past[j] for j, n in enumerate(obstacles.names) if n in kept.threats)
