"""The reward ``colreg`` (the default): ``path`` and the COLREG duties the compliance metric scores, step by step.

Each obstacle's encounter is classified once, at the first step with a collision risk (eq. (5) of
the paper on the present velocities over ground: ``d_CPA < d_min`` within ``0 <= t_CPA <= t_max``),
with :func:`usvlab.contract.colregs.classify`, as the metric ``colregs`` does; the classification
holds until the obstacle opens (``t_CPA < 0``) or its slot is no longer ``present``.  While it
holds, the terms are (heading changes ``dpsi`` per step, rad; the weights ``w``):

* ``port_turn`` (rules 14, 15): a give-way vessel (head-on, or crossing with the target to
  starboard) at risk pays ``w max(0, -dpsi) / (pi/2)``: a quarter turn to port costs ``w``;
* ``crossed_ahead`` (rule 15): ``-w`` once when, as give-way vessel in a crossing, the own ship
  crosses the target's track line ahead of it within ``crossing_range``;
* ``port_to_port`` (rule 14): ``-w`` once when a head-on target opens on the own starboard side;
* ``stand_on`` (rule 17(a)(i)): a stand-on vessel (crossing with the target to port, or being
  overtaken) pays ``w (|dpsi| / (pi/2) + |du| / u_max)`` until it may act (the closest approach
  below ``d_min`` and within ``stand_on_tcpa`` s, or the range within ``stand_on_range`` m: usvlab's
  stand-on trigger, :class:`usvlab.contract.colregs.StandOnTrigger`), or while it has a give-way
  duty towards another obstacle at risk (rule 2(b)).

Rule 8 (safe distance) and rule 13 (keep clear when overtaking) are the ``d_min`` and
``collision`` terms of ``path``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import ClassVar

import numpy as np
from pydantic import Field

from usvlab import Array
from usvlab.contract.colregs import Encounter, classify
from usvlab.contract.cpa import cpa
from usvlab.contract.kinematics import wrap_angle
from usvlab.contract.learning import RewardEpisode, RewardStep

from .path import PathReward

QUARTER_TURN = 0.5 * math.pi
_NONE = -1
_GIVE_WAY = (int(Encounter.HEAD_ON), int(Encounter.CROSSING_GIVE_WAY))
_STAND_ON = (int(Encounter.CROSSING_STAND_ON), int(Encounter.OVERTAKEN))


class ColregReward(PathReward):
    """``path`` plus the COLREG terms of rules 14, 15 and 17 (module docstring)."""

    kind: ClassVar[str] = "colreg"
    terms_of: ClassVar[dict[str, str]] = {
        **PathReward.terms_of,
        "port_turn": "minus the weight per quarter turn to port while giving way at risk (rules 14, 15)",
        "crossed_ahead": "minus the weight once for crossing ahead of a crossing give-way target (rule 15)",
        "port_to_port": "minus the weight once for a head-on target passed on the starboard side (rule 14)",
        "stand_on": "minus the weight per quarter turn or u_max of speed change while standing on (rule 17)",
    }

    class Params(PathReward.Params):
        """The weights of the path-following and COLREG terms, and the thresholds of the duties."""

        port_turn: float = Field(1.0, ge=0, description="penalty of a quarter turn to port while giving way")
        crossed_ahead: float = Field(1.0, ge=0, description="penalty of crossing ahead of a give-way target")
        port_to_port: float = Field(1.0, ge=0, description="penalty of passing a head-on target starboard to starboard")
        stand_on: float = Field(1.0, ge=0, description="penalty of a quarter turn (or u_max of speed) while standing on")
        t_max: float = Field(50.0, gt=0, description="horizon of the collision-risk test that dates an encounter, s")
        stand_on_tcpa: float = Field(25.0, gt=0, description="the stand-on vessel may act once TCPA is this near, s")
        stand_on_range: float = Field(80.0, gt=0, description="... or the range this near (with DCPA < d_min), m")
        crossing_range: float = Field(300.0, gt=0, description="crossing the target's track ahead within this range counts, m")

    params: Params

    def reset(self, n: int) -> None:
        """Memory for ``n`` rows; the obstacle slots grow with the first step that has more."""
        super().reset(n)
        self.code = np.full((self.n, 0), _NONE, dtype=np.int8)  # the latched encounter per slot
        self.acting = np.zeros((self.n, 0), dtype=bool)  # a stand-on latch whose vessel may act by now
        self.side = np.zeros((self.n, 0))  # the own ship's side of the target's track line, last step

    def start(self, rows: Sequence[int], episodes: Sequence[RewardEpisode]) -> None:
        """Clear the rows' encounters."""
        super().start(rows, episodes)
        idx = np.asarray(rows, dtype=int)
        self.code[idx] = _NONE
        self.acting[idx] = False
        self.side[idx] = 0.0

    def _grow(self, m: int) -> None:
        extra = m - self.code.shape[1]
        if extra > 0:
            self.code = np.hstack([self.code, np.full((self.n, extra), _NONE, dtype=np.int8)])
            self.acting = np.hstack([self.acting, np.zeros((self.n, extra), dtype=bool)])
            self.side = np.hstack([self.side, np.zeros((self.n, extra))])

    def terms(self, step: RewardStep) -> dict[str, Array]:
        """The path-following terms and the COLREG terms of every row."""
        # long: the duties' bookkeeping of every row and slot in one pass, each term named in the docstring
        out = super().terms(step)
        p, n, m = self.params, step.n, step.obstacle_position.shape[1]
        self._grow(m)
        code, acting, side = self.code[:, :m], self.acting[:, :m], self.side[:, :m]
        p_a, v_a = step.eta[:, None, :2], step.velocity[:, None, :]
        p_b, v_b = step.obstacle_position, step.obstacle_velocity
        t_cpa, d_cpa = cpa(p_a, v_a, p_b, v_b)
        present = step.present
        d_min = step.d_min[:, None]
        risk = present & (d_cpa < d_min) & (t_cpa >= 0.0) & (t_cpa <= p.t_max)
        opened = present & (code != _NONE) & (t_cpa < 0.0)
        rel = p_b - p_a
        bearing = np.arctan2(rel[..., 1], rel[..., 0]) - step.eta[:, 2:3]  # of the target from the own bow
        starboard = np.sin(bearing) > 0.0
        port_to_port = np.sum(opened & (code == Encounter.HEAD_ON) & starboard, axis=1).astype(float)
        ended = opened | ~present  # an empty slot holds no encounter (rows pad their slots)
        code[ended] = _NONE
        acting[ended] = False
        for i in np.flatnonzero((risk & (code == _NONE)).any(axis=1)):
            new = np.flatnonzero(risk[i] & (code[i] == _NONE))
            course_b = np.arctan2(v_b[i, new, 1], v_b[i, new, 0])
            code[i, new] = classify(step.eta[i, :2], float(step.eta[i, 2]), step.velocity[i], p_b[i, new], course_b, v_b[i, new])
        give_way = np.isin(code, _GIVE_WAY) & risk
        stand_on = np.isin(code, _STAND_ON)
        rng = np.hypot(rel[..., 0], rel[..., 1])
        may_act = (d_cpa < d_min) & (((t_cpa >= 0.0) & (t_cpa <= p.stand_on_tcpa)) | (rng <= p.stand_on_range))
        acting |= stand_on & may_act
        duty_elsewhere = give_way.any(axis=1)
        standing = (stand_on & ~acting).any(axis=1) & ~duty_elsewhere
        # the own ship's side of each crossing target's track line, and whether it is ahead of the target
        speed_b = np.maximum(np.hypot(v_b[..., 0], v_b[..., 1]), 1e-9)
        across = (v_b[..., 0] * -rel[..., 1] - v_b[..., 1] * -rel[..., 0]) / speed_b
        ahead = -(v_b[..., 0] * rel[..., 0] + v_b[..., 1] * rel[..., 1]) / speed_b
        now = np.sign(across)
        crossing = present & (code == Encounter.CROSSING_GIVE_WAY)
        crossed = crossing & (side != 0.0) & (now != side) & (ahead > 0.0) & (ahead <= p.crossing_range)
        side[:] = np.where(crossing, now, 0.0)
        dpsi = wrap_angle(step.eta[:, 2] - step.eta_before[:, 2])
        du = np.abs(step.nu[:, 0] - step.nu_before[:, 0])
        u_max = np.array([e.u_max if e is not None else 1.0 for e in self.episodes[:n]])
        port = np.maximum(0.0, -dpsi) / QUARTER_TURN
        out["port_turn"] = -p.port_turn * np.where(give_way.any(axis=1), port, 0.0)
        out["crossed_ahead"] = -p.crossed_ahead * crossed.sum(axis=1).astype(float)
        out["port_to_port"] = -p.port_to_port * port_to_port
        out["stand_on"] = -p.stand_on * np.where(standing, np.abs(dpsi) / QUARTER_TURN + du / u_max, 0.0)
        return out
