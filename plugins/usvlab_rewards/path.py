"""The reward ``path``: progress along the route, with penalties for contact, land, a closing obstacle and cross-track error."""

from __future__ import annotations

from typing import ClassVar

import numpy as np
from pydantic import Field

from usvlab import Array, ComponentParams
from usvlab.contract.learning import Reward, RewardStep


class PathReward(Reward):
    """Follow the route, keep ``d_min`` from the traffic, touch nothing.

    Per step and row (weights ``w``, sampling period ``T``):

    * ``progress``: ``w`` x the distance made good along the active leg over the route's length
      (a whole route followed earns about ``w``);
    * ``collision``: ``-w`` on the step a hull touches an obstacle's (the distance below the sum of
      the half lengths, as the metric ``collision``);
    * ``grounding``: ``-w`` on the step the hull touches land;
    * ``d_min``: ``-w max(0, 1 - d / d_min) T`` for the nearest obstacle at distance ``d``;
    * ``cross_track``: ``-w min(1, |e| / cross_track_scale) T``.
    """

    kind: ClassVar[str] = "path"
    terms_of: ClassVar[dict[str, str]] = {
        "progress": "distance made good along the active leg over the route's length, times the weight",
        "collision": "minus the weight on the step of a collision",
        "grounding": "minus the weight on the step of a grounding",
        "d_min": "minus the weight times max(0, 1 - d/d_min) times T, for the nearest obstacle",
        "cross_track": "minus the weight times min(1, |e|/cross_track_scale) times T",
    }

    class Params(ComponentParams):
        """The weights of the path-following terms."""

        progress: float = Field(1.0, ge=0, description="weight of the progress along the route")
        collision: float = Field(10.0, ge=0, description="penalty of a collision")
        grounding: float = Field(10.0, ge=0, description="penalty of a grounding")
        d_min: float = Field(1.0, ge=0, description="weight of the closeness penalty inside d_min, 1/s")
        cross_track: float = Field(0.1, ge=0, description="weight of the cross-track penalty, 1/s")
        cross_track_scale: float = Field(1000.0, gt=0, description="cross-track error of the largest penalty, m")

    params: Params

    def terms(self, step: RewardStep) -> dict[str, Array]:
        """The path-following terms of every row."""
        p, dt = self.params, step.dt
        nearest = step.distances().min(axis=1, initial=np.inf)
        closeness = np.where(np.isfinite(nearest), np.maximum(0.0, 1.0 - nearest / step.d_min), 0.0)
        return {
            "progress": p.progress * step.progress,
            "collision": -p.collision * step.collided.astype(float),
            "grounding": -p.grounding * step.grounded.astype(float),
            "d_min": -p.d_min * closeness * dt,
            "cross_track": -p.cross_track * np.minimum(1.0, np.abs(step.cross_track) / p.cross_track_scale) * dt,
        }
