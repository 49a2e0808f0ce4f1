"""The candidate search of the VO policies: Steps 1-4 of section 3.3 over the grid ``V_l``.

* :class:`CandidateGrid`: the grid ``V_l`` (Fig. 6) in the feasible window (eq. 10);
* :class:`CostTerms`: the cost of eq. (16);
* :class:`SideConstraints`: what the COLREG duties ask of this search;
* :class:`CandidateSearch`: ``V_c`` by the policy's TVO test with the side constraints (relaxed in
  the documented order when nothing meets them), then the cheapest candidate of ``V_c ∩ V_l``
  by the policy's prediction and risk screen, or, if ``V_c ∩ V_l`` is empty, the escape.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from usvlab import Array, AvoidanceDecision, GuidanceCommand, Obstacles
from usvlab.contract.kinematics import course_velocity, wrap_angle

from . import kernels
from .screening import CandidateModel
from .velocity_obstacle import V2_PASS_B_TO_STARBOARD, V3_PASS_B_TO_PORT, partition


@dataclass(frozen=True)
class CandidateGrid:
    """The grid ``V_l`` (Fig. 6): speeds every ``speed_step`` in ``[u_min, u_max]``, courses every
    ``course_step`` within ``psi_now +- course_window``, flattened speed-major.

    Attributes
    ----------
    speed_values
        The speeds (m/s) ``(n_u,)``.
    course_offsets
        The course offsets from the present heading (rad) ``(n_psi,)``, starboard first: equal
        costs are resolved towards a starboard alteration (rules 8, 14-15).
    speeds, offsets
        Per grid candidate ``(n_u n_psi,)``: index ``i_speed * n_psi + i_course``.
    """

    speed_values: Array
    course_offsets: Array
    speeds: Array
    offsets: Array

    @classmethod
    def of(
        cls, speed_min: float, speed_max: float, speed_step: float, course_window: float, course_step_deg: float
    ) -> CandidateGrid:
        """The grid of the window ``[speed_min, speed_max]`` (m/s) x ``+- course_window`` (rad)."""
        n_u = int(math.floor((speed_max - speed_min) / speed_step + 1e-9)) + 1
        speeds: Array = speed_min + speed_step * np.arange(n_u, dtype=np.float64)
        step = math.radians(course_step_deg)
        n_half = int(math.floor(course_window / step + 1e-9))
        offsets: Array = step * np.arange(n_half, -n_half - 1, -1, dtype=np.float64)
        su, so = np.meshgrid(speeds, offsets, indexing="ij")
        return cls(speeds, offsets, np.asarray(su.ravel(), dtype=np.float64), np.asarray(so.ravel(), dtype=np.float64))


@dataclass(frozen=True)
class CostTerms:
    """Eq. (16): ``alpha ((u - u_d) / s_u)^2 + beta ((psi - psi_d) / s_psi)^2 + gamma f_CPA``, the course
    difference wrapped to ``(-pi, pi]``; the scales ``s_u``, ``s_psi`` are the windows (``cost_scale:
    window``) or 1 (``paper``)."""

    alpha: float
    beta: float
    gamma: float
    speed_scale: float
    course_scale: float

    def base(self, speed: float, heading: float, u_d: float, psi_d: float) -> float:
        """The first two terms for one velocity."""
        return float(
            self.alpha * ((speed - u_d) / self.speed_scale) ** 2
            + self.beta * (wrap_angle(heading - psi_d) / self.course_scale) ** 2
        )

    def base_on_grid(self, grid: CandidateGrid, heading_now: float, u_d: float, psi_d: float) -> Array:
        """The first two terms per grid candidate around ``heading_now`` (rad)."""
        # the heading difference from the offsets, so that mirror candidates cost exactly the same
        d_psi = np.asarray(wrap_angle(grid.course_offsets + wrap_angle(heading_now - psi_d)))
        return np.asarray(
            (
                (self.alpha * ((grid.speed_values - u_d) / self.speed_scale) ** 2)[:, None]
                + (self.beta * (d_psi / self.course_scale) ** 2)[None, :]
            ).ravel()
        )


@dataclass(frozen=True)
class SideConstraints:
    """What the COLREG duties ask of one search.

    Attributes
    ----------
    restricted
        Per obstacle: its ``V2`` is excluded.
    no_port
        Per obstacle: no alteration to port for it.
    substantial
        A first action: at least the rule-8 alteration or speed cut.
    sides
        Per obstacle, the side it is passed on (0: not chosen), or ``None``.
    port_limit
        With ``no_port``, the smallest course offset (rad) from the present heading allowed: 0 is starboard
        only, a negative value allows a turn back to port as far as that (the heading the duty began with).
    no_astern
        Per obstacle: its track line may not be crossed astern of it (an overtaken vessel is passed on the side
        chosen, rule 13), or ``None``.
    """

    restricted: np.ndarray
    no_port: np.ndarray
    substantial: bool
    sides: np.ndarray | None = None
    no_astern: np.ndarray | None = None
    port_limit: float = 0.0


def crosses_astern(p_a: Array, v: Array, p_b: Array, v_b: Array) -> np.ndarray:
    """Per own velocity ``v`` ``(n, 2)`` and obstacle ``(m,)``: sailed straight from ``p_a``, the own ship crosses the
    obstacle's track line (through ``p_b`` along ``v_b``) astern of it, i.e. changes the side it is on behind it."""
    speed = np.hypot(v_b[:, 0], v_b[:, 1])
    c = v_b / np.where(speed > 1e-6, speed, 1.0)[:, None]
    r = p_a[None, :] - p_b
    along = np.einsum("mi,mi->m", r, c)
    lateral = c[:, 0] * r[:, 1] - c[:, 1] * r[:, 0]
    w = v[:, None, :] - v_b[None, :, :]
    w_along = np.einsum("nmi,mi->nm", w, c)
    w_lat = c[None, :, 0] * w[..., 1] - c[None, :, 1] * w[..., 0]
    closing = lateral[None, :] * w_lat < 0.0
    t_cross = -lateral[None, :] / np.where(closing, w_lat, 1.0)
    return np.asarray(closing & (along[None, :] + w_along * t_cross < 0.0) & (speed[None, :] > 1e-6))


@dataclass(frozen=True)
class SearchSettings:
    """What the search reads of the parameters besides the grid and the cost.

    Attributes
    ----------
    min_alteration
        Rule 8: a first course alteration of at least this (rad) ...
    min_speed_change
        ... or a speed cut by this fraction.
    exhaustive
        Screen every candidate of ``V_c`` instead of stopping early.
    chunk
        Candidates screened per batch in the early-stopping search.
    escape_horizon
        Without a free velocity, tie-break on the distance this long (s) after the manoeuvre; ``None``: the cost.
    """

    min_alteration: float
    min_speed_change: float
    exhaustive: bool
    chunk: int
    escape_horizon: float | None


class CandidateSearch:
    """Steps 1-4 of section 3.3; the candidates are predicted and tested by the policy (``model``).

    After a search, :attr:`last` holds its diagnostics: the ``V_c`` mask over the grid
    (``free``), the cost without the risk term (``base_cost``), ``f_CPA`` where screened
    (``nan`` elsewhere), the chosen grid ``index`` and the grid's ``speeds`` and ``courses``.
    :attr:`searches` counts the searches.
    """

    def __init__(self, grid: CandidateGrid, cost: CostTerms, settings: SearchSettings, model: CandidateModel) -> None:
        self.grid, self.cost, self.settings, self.model = grid, cost, settings, model
        self.last: dict[str, Any] | None = None
        self.searches = 0

    def run(
        self,
        eta: Array,
        nu: Array,
        obstacles: Obstacles,
        command: GuidanceCommand,
        constraints: SideConstraints,
        centre: float | None = None,
    ) -> AvoidanceDecision:
        """The decision of one search from the pose ``eta`` and velocities ``nu`` for the guidance's command; the
        course window is centred on the present heading (eq. 10), or on ``centre`` (rad) if given."""
        u_d, psi_d = float(command.speed[0]), float(command.heading[0])
        self.searches += 1
        g = self.grid
        # Steps 2-3: the grid V_l around the present heading (eq. 10, Fig. 6), speed-major
        mid = float(eta[2]) if centre is None else centre
        courses = wrap_angle(mid + g.course_offsets)
        gc = np.tile(courses, len(g.speed_values))
        v_lin = (g.speed_values[:, None, None] * course_velocity(1.0, courses)[None, :, :]).reshape(-1, 2)
        base = self.cost.base_on_grid(g, mid, u_d, psi_d)
        # Step 1: V_c, outside the TVO (present geometry, eq. 9) and COLREG-compliant; relaxed in order
        turn = g.offsets if centre is None else np.asarray(wrap_angle(gc - float(eta[2])))
        free = self._admissible(eta, nu, obstacles, v_lin, constraints, turn)
        # Step 4: the cost of eq. (16) over V_c ∩ V_l
        if free.any():
            i, f_cpa = self._cheapest(eta, nu, obstacles, g.speeds, gc, base, np.nonzero(free)[0])
            mode = "avoiding"
        else:
            i, f_cpa = self._escape(eta, nu, obstacles, g.speeds, gc, base)
            mode = "no_free_velocity"
        self.last = {"free": free, "base_cost": base, "f_cpa": f_cpa, "index": i, "speeds": g.speeds, "courses": gc}
        return AvoidanceDecision(float(g.speeds[i]), float(gc[i]), mode, searched=True)

    def _admissible(
        self, eta: Array, nu: Array, obstacles: Obstacles, v_lin: Array, c: SideConstraints, turn: Array
    ) -> np.ndarray:
        """``V_c`` over the grid: the first non-empty stage of the side constraints, relaxed safety first (rule
        2(b)): the rule-8 minimum alteration, then the side constraints of stand-on obstacles, then those of
        give-way obstacles; the velocity obstacles always count.  ``turn``: each candidate's course change (rad)
        from the present heading."""
        s, g = self.settings, self.grid
        n = len(g.speeds)
        starboard_only = turn >= -1e-12
        if c.substantial:
            apparent = (np.abs(turn) >= s.min_alteration - 1e-9) | (
                g.speeds <= (1.0 - s.min_speed_change) * max(float(nu[0]), 0.0) + 1e-9
            )
        else:
            apparent = np.ones(n, dtype=bool)
        give_way_side = c.no_port & c.restricted
        everywhere = np.ones(n, dtype=bool)
        same_side = everywhere
        if c.sides is not None and c.sides.any():  # keep passing each obstacle on the side chosen in this episode
            label = partition(eta[None, None, :2], v_lin[:, None, :], obstacles.position[None], obstacles.velocity[None])
            other = np.where(c.sides == V2_PASS_B_TO_STARBOARD, V3_PASS_B_TO_PORT, V2_PASS_B_TO_STARBOARD)
            same_side = ~((c.sides[None, :] != 0) & (label == other[None, :])).any(axis=1)
        if c.no_astern is not None and c.no_astern.any():  # and an overtaken vessel on the side it is passed on
            astern = crosses_astern(eta[:2], v_lin, obstacles.position[c.no_astern], obstacles.velocity[c.no_astern])
            same_side = same_side & ~astern.any(axis=1)
        no_port_of = turn >= min(c.port_limit, 0.0) - 1e-12
        turn_ok = (starboard_only if c.substantial else no_port_of) if c.no_port.any() else everywhere
        stages = [
            (c.restricted, apparent & same_side & turn_ok),
            (c.restricted, same_side & turn_ok),
            (c.restricted, starboard_only if give_way_side.any() else everywhere),
            (np.zeros(len(obstacles), dtype=bool), everywhere),
        ]
        free = np.zeros(n, dtype=bool)
        for side, allowed in stages:
            free = self.model.free_velocities(eta[:2], v_lin, obstacles, side) & allowed
            if free.any():
                break
        return free

    def _cheapest(
        self, eta: Array, nu: Array, obstacles: Obstacles, speeds: Array, courses: Array, base: Array, candidates: np.ndarray
    ) -> tuple[int, Array]:
        """Index of the minimum of ``base + gamma f_CPA`` over ``candidates`` (lowest index on ties).

        With ``exhaustive`` every candidate is screened.  Otherwise the candidates are screened in
        order of increasing ``base`` cost, a chunk at a time, stopping once no unscreened candidate
        can beat the best so far (its cost is at least its base cost): the same answer with far
        fewer predictions.  Returns the index and ``f_CPA`` per grid candidate (``nan`` where not
        screened).
        """
        gamma = self.cost.gamma
        f_cpa = np.full(len(speeds), np.nan)
        if self.settings.exhaustive:
            order = candidates
            chunk = len(candidates)
        else:
            order = candidates[np.argsort(base[candidates], kind="stable")]
            chunk = self.settings.chunk
        best_cost, best = np.inf, -1
        for start in range(0, len(order), chunk):
            if base[order[start]] > best_cost:
                break
            idx = order[start : start + chunk]
            f, _ = self.model.screen(eta, nu, obstacles, speeds[idx], courses[idx])
            f_cpa[idx] = f
            cost = base[idx] + gamma * f
            k = int(np.argmin(cost))
            # lowest grid index among the equal minima, as np.argmin over the whole grid would give
            ties = idx[cost == cost[k]]
            if cost[k] < best_cost or (cost[k] == best_cost and ties.min() < best):
                best_cost, best = float(cost[k]), int(ties.min())
        return best, f_cpa

    def _escape(
        self, eta: Array, nu: Array, obstacles: Obstacles, speeds: Array, courses: Array, base: Array
    ) -> tuple[int, Array]:
        """Without a free velocity: the candidate with the largest predicted future closest approach to its
        nearest obstacle (then, with ``escape_horizon``, the farthest from the obstacles that long after its
        manoeuvre), ties broken by the cost.  Returns the index and ``f_CPA`` per grid candidate."""
        f_cpa, score = self.model.screen(eta, nu, obstacles, speeds, courses)
        best = score >= score.max() - 1e-6
        horizon = self.settings.escape_horizon
        if horizon is not None:  # among those, the one that opens the distance fastest
            escape = self._distance_after(eta, nu, obstacles, speeds, courses, horizon)
            best &= escape >= np.max(np.where(best, escape, -np.inf)) - 1e-6
        return int(np.argmin(np.where(best, base + self.cost.gamma * f_cpa, np.inf))), f_cpa

    def _distance_after(
        self, eta: Array, nu: Array, obstacles: Obstacles, speeds: Array, courses: Array, horizon: float
    ) -> Array:
        """Per candidate, the distance (m) to the nearest obstacle ``horizon`` s after its predicted manoeuvre."""
        t_i, p_i, v_i = self.model.predict(eta, nu, speeds, courses)
        return kernels.distance_after(p_i, v_i, t_i, obstacles.position, obstacles.velocity, horizon)
