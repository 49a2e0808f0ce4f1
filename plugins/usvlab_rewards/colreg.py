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

import numba
import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from usvlab import Array
from usvlab.contract.colregs import Encounter, classify
from usvlab.contract.cpa import EPS_SPEED
from usvlab.contract.learning import RewardEpisode, RewardStep

from .path import PathReward

QUARTER_TURN = 0.5 * math.pi
_NONE = -1
_HEAD_ON, _CROSSING_GIVE_WAY = int(Encounter.HEAD_ON), int(Encounter.CROSSING_GIVE_WAY)
_CROSSING_STAND_ON, _OVERTAKEN = int(Encounter.CROSSING_STAND_ON), int(Encounter.OVERTAKEN)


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
        """The path-following terms and the COLREG terms of every row (two compiled passes over the slots)."""
        out = super().terms(step)
        p, n, m = self.params, step.n, step.obstacle_position.shape[1]
        self._grow(m)
        if self.code.shape[1] != m:  # the memory is wider than this step's slots: work on a copy of the slots in use
            code, acting, side = self.code[:, :m].copy(), self.acting[:, :m].copy(), self.side[:, :m].copy()
        else:
            code, acting, side = self.code, self.acting, self.side
        eta, velocity = np.ascontiguousarray(step.eta, dtype=float), np.ascontiguousarray(step.velocity, dtype=float)
        p_b = np.ascontiguousarray(step.obstacle_position, dtype=float)
        v_b = np.ascontiguousarray(step.obstacle_velocity, dtype=float)
        present = np.ascontiguousarray(step.present, dtype=np.bool_)
        d_min = np.ascontiguousarray(step.d_min, dtype=float)
        t_cpa, d_cpa, risk, port_to_port = _encounters(eta, velocity, p_b, v_b, present, d_min, p.t_max, code, acting)
        for i in np.flatnonzero((risk & (code == _NONE)).any(axis=1)):  # new encounters: classified as the metric does
            new = np.flatnonzero(risk[i] & (code[i] == _NONE))
            course_b = np.arctan2(v_b[i, new, 1], v_b[i, new, 0])
            code[i, new] = classify(eta[i, :2], float(eta[i, 2]), velocity[i], p_b[i, new], course_b, v_b[i, new])
        u_max = np.array([e.u_max if e is not None else 1.0 for e in self.episodes[:n]])
        port, crossed, standing = _duties(
            eta,
            np.ascontiguousarray(step.eta_before, dtype=float),
            np.ascontiguousarray(step.nu, dtype=float),
            np.ascontiguousarray(step.nu_before, dtype=float),
            p_b,
            v_b,
            present,
            d_min,
            u_max,
            t_cpa,
            d_cpa,
            risk,
            code,
            acting,
            side,
            p.stand_on_tcpa,
            p.stand_on_range,
            p.crossing_range,
        )
        if code is not self.code:
            self.code[:, :m], self.acting[:, :m], self.side[:, :m] = code, acting, side
        out["port_turn"] = -p.port_turn * port
        out["crossed_ahead"] = -p.crossed_ahead * crossed
        out["port_to_port"] = -p.port_to_port * port_to_port
        out["stand_on"] = -p.stand_on * standing
        return out


@numba.njit(cache=True, nogil=True)
def _encounters(
    eta: Array,
    velocity: Array,
    p_b: Array,
    v_b: Array,
    present: NDArray[np.bool_],
    d_min: Array,
    t_max: float,
    code: NDArray[np.int8],
    acting: NDArray[np.bool_],
) -> tuple[Array, Array, NDArray[np.bool_], Array]:  # pragma: no cover - compiled
    """Per slot the closest approach (eq. (4), as :func:`usvlab.contract.cpa.cpa`) and the risk (eq. (5)); the
    encounters that opened (or whose slot is empty) end, counting head-on targets opened on the own starboard side."""
    n, m = p_b.shape[0], p_b.shape[1]
    t_cpa, d_cpa = np.zeros((n, m)), np.zeros((n, m))
    risk = np.zeros((n, m), dtype=np.bool_)
    port_to_port = np.zeros(n)
    for i in range(n):
        for j in range(m):
            dpx, dpy = p_b[i, j, 0] - eta[i, 0], p_b[i, j, 1] - eta[i, 1]
            dvx, dvy = velocity[i, 0] - v_b[i, j, 0], velocity[i, 1] - v_b[i, j, 1]
            dv2 = dvx**2 + dvy**2
            t = (dpx * dvx + dpy * dvy) / dv2 if dv2 > EPS_SPEED**2 else 0.0
            t_cpa[i, j], d_cpa[i, j] = t, math.hypot(dvx * t - dpx, dvy * t - dpy)
            if not present[i, j]:
                code[i, j], acting[i, j] = _NONE, False
                continue
            risk[i, j] = d_cpa[i, j] < d_min[i] and 0.0 <= t <= t_max
            if code[i, j] != _NONE and t < 0.0:
                if code[i, j] == _HEAD_ON and math.sin(math.atan2(dpy, dpx) - eta[i, 2]) > 0.0:
                    port_to_port[i] += 1.0
                code[i, j], acting[i, j] = _NONE, False
    return t_cpa, d_cpa, risk, port_to_port


@numba.njit(cache=True, nogil=True)
def _duties(
    eta: Array,
    eta_before: Array,
    nu: Array,
    nu_before: Array,
    p_b: Array,
    v_b: Array,
    present: NDArray[np.bool_],
    d_min: Array,
    u_max: Array,
    t_cpa: Array,
    d_cpa: Array,
    risk: NDArray[np.bool_],
    code: NDArray[np.int8],
    acting: NDArray[np.bool_],
    side: Array,
    stand_on_tcpa: float,
    stand_on_range: float,
    crossing_range: float,
) -> tuple[Array, Array, Array]:  # pragma: no cover - compiled
    """Per row the port turn while giving way, the track lines crossed ahead and the change while standing on
    (unweighted, module docstring); updates the stand-on licences and the track-line sides."""
    n, m = p_b.shape[0], p_b.shape[1]
    port, crossed, standing = np.zeros(n), np.zeros(n), np.zeros(n)
    for i in range(n):
        give_way, stand_on = False, False
        for j in range(m):
            c = code[i, j]
            rn, re = p_b[i, j, 0] - eta[i, 0], p_b[i, j, 1] - eta[i, 1]
            if (c in (_HEAD_ON, _CROSSING_GIVE_WAY)) and risk[i, j]:
                give_way = True
            if c in (_CROSSING_STAND_ON, _OVERTAKEN):
                t = t_cpa[i, j]
                if d_cpa[i, j] < d_min[i] and ((0.0 <= t <= stand_on_tcpa) or math.hypot(rn, re) <= stand_on_range):
                    acting[i, j] = True
                if not acting[i, j]:
                    stand_on = True
            if present[i, j] and c == _CROSSING_GIVE_WAY:  # the own ship's side of the target's track line
                vn, ve = v_b[i, j, 0], v_b[i, j, 1]
                speed = max(math.hypot(vn, ve), 1e-9)
                across = (vn * -re - ve * -rn) / speed
                ahead = -(vn * rn + ve * re) / speed
                now = 1.0 if across > 0.0 else (-1.0 if across < 0.0 else 0.0)
                if side[i, j] != 0.0 and now != side[i, j] and 0.0 < ahead <= crossing_range:
                    crossed[i] += 1.0
                side[i, j] = now
            else:
                side[i, j] = 0.0
        dpsi = eta[i, 2] - eta_before[i, 2]
        if not (-math.pi < dpsi <= math.pi):
            dpsi = math.pi - np.mod(math.pi - dpsi, 2.0 * math.pi)
        if give_way:
            port[i] = max(0.0, -dpsi) / QUARTER_TURN
        elif stand_on:  # rule 2(b): no stand-on duty while giving way to another
            standing[i] = abs(dpsi) / QUARTER_TURN + abs(nu[i, 0] - nu_before[i, 0]) / u_max[i]
    return port, crossed, standing
