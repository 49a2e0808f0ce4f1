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
"""

from __future__ import annotations

import math
from abc import abstractmethod
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import Field, model_validator

from usvlab import (
    Array,
    AvoidanceContext,
    AvoidanceDecision,
    AvoidancePolicy,
    ClosedLoopRollout,
    ComponentParams,
    GuidanceCommand,
    Obstacles,
)
from usvlab.colregs import Encounter, EncounterSectors, classify
from usvlab.cpa import collision_risk, cpa
from usvlab.kinematics import body_to_ned, course_velocity, ned_velocity, wrap_angle

from . import kernels
from .velocity_obstacle import V2_PASS_B_TO_STARBOARD, in_total_velocity_obstacle, partition

EncounterName = Literal["head_on", "overtaking", "overtaken", "crossing_give_way", "crossing_stand_on"]
DEFAULT_RESTRICTED: tuple[EncounterName, ...] = ("head_on", "crossing_give_way")


class SearchParams(ComponentParams):
    """Parameters shared by ``vo`` and ``pvo``; defaults from Table 2 of the paper."""

    d_min: float = Field(20.0, gt=0, description="safe distance d_min of eqs. (2), (5), (14), m (Table 2)")
    t_max: float = Field(50.0, gt=0, description="latest time to act t_max of eqs. (5), (15), s (Table 2)")
    own_domain_radius: float = Field(8.0, gt=0, description="own ship domain radius r_A of eq. (6), m (Table 2 'R = 8 m')")
    obstacle_domain_radius: float | None = Field(
        None, gt=0, description="obstacle domain radius r_B, m; default d_min - r_A (eq. 6), so r_A + r_B = d_min"
    )
    vo_horizon: float | None = Field(None, gt=0, description="VO cones truncated at this time, s; default t_max")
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
    use_compiled: bool = Field(
        True,
        description="screen candidates with the compiled kernels; False: the numpy reference functions "
        "(the rollout is the engine's choice: engine.compiled_rollout)",
    )

    @model_validator(mode="after")
    def _consistent(self) -> SearchParams:
        if self.speed_max < self.speed_min:
            raise ValueError("speed_max must not be below speed_min")
        if self.obstacle_domain_radius is not None and self.own_domain_radius + self.obstacle_domain_radius < self.d_min:
            raise ValueError("eq. (6) requires r_A + r_B >= d_min")
        return self


class _VelocitySearch(AvoidancePolicy):
    """The common search; subclasses supply the prediction of each candidate.

    After an avoiding decision, ``last`` holds its diagnostics: the ``V_c``
    mask over the grid (``free``), the cost without the risk term
    (``base_cost``), ``f_CPA`` where screened (``nan`` elsewhere), the chosen
    grid ``index`` and the grid's ``speeds`` and ``courses``.
    """

    modes: ClassVar[tuple[str, ...]] = ("path_following", "avoiding", "no_free_velocity")
    passive_modes: ClassVar[frozenset[str]] = frozenset({"path_following"})
    Params = SearchParams
    params: SearchParams

    def __init__(self, params: Any = None, **kwargs: Any) -> None:
        super().__init__(params, **kwargs)
        p = self.params
        self.radius = p.own_domain_radius + (
            p.obstacle_domain_radius if p.obstacle_domain_radius is not None else p.d_min - p.own_domain_radius
        )
        self.horizon = p.vo_horizon if p.vo_horizon is not None else p.t_max
        n_u = int(math.floor((p.speed_max - p.speed_min) / p.speed_step + 1e-9)) + 1
        speeds = p.speed_min + p.speed_step * np.arange(n_u)
        step = math.radians(p.course_step_deg)
        n_half = int(math.floor(p.course_window / step + 1e-9))
        # starboard first: equal costs are resolved towards a starboard alteration (rules 8, 14-15)
        offsets = step * np.arange(n_half, -n_half - 1, -1)
        self.speed_values, self.course_offsets = speeds, offsets
        su, so = np.meshgrid(speeds, offsets, indexing="ij")  # speed-major: index = i_speed * n_courses + i_course
        self.grid_speeds, self.grid_offsets = su.ravel(), so.ravel()
        self._restricted = np.array([Encounter[e.upper()] for e in p.restricted_encounters], dtype=np.int8)
        self._latched: dict[str, int] = {}
        self.last: dict[str, Any] | None = None

    def reset(self, context: AvoidanceContext) -> None:
        """Forget the latched encounters and the last diagnostics."""
        super().reset(context)
        self._latched = {}
        self.last = None

    # -- prediction -------------------------------------------------------------------------
    @abstractmethod
    def predict(self, eta: Array, nu: Array, speeds: Array, courses: Array) -> tuple[Array, Array, Array]:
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

    def screen(self, eta: Array, nu: Array, obstacles: Obstacles, speeds: Array, courses: Array) -> tuple[np.ndarray, Array]:
        """``f_CPA`` (eqs. 14-15) and the predicted smallest future closest approach (m), per candidate ``(n,)``."""
        p = self.params
        t_i, p_i, v_i = self.predict(eta, nu, speeds, courses)
        if p.use_compiled:
            return kernels.screen(p_i, v_i, t_i, obstacles.position, obstacles.velocity, p.d_min, p.t_max)
        p_obs = obstacles.position[None, :, :] + obstacles.velocity[None, :, :] * t_i[:, None, None]
        dist = np.hypot(p_i[:, None, 0] - p_obs[..., 0], p_i[:, None, 1] - p_obs[..., 1])
        t_cpa, d_cpa = cpa(p_i[:, None, :], v_i[:, None, :], p_obs, obstacles.velocity[None, :, :])
        risk = (dist <= p.d_min) | collision_risk(t_cpa, d_cpa, p.t_max, p.d_min)
        future = np.where(t_cpa > 0.0, d_cpa, dist)
        return np.asarray(risk.any(axis=1)), np.asarray(future.min(axis=1))

    # -- decision ---------------------------------------------------------------------------
    def decide(self, t: float, eta: Array, nu: Array, obstacles: Obstacles, command: GuidanceCommand) -> AvoidanceDecision:
        """One decision of the set-based flow (see the module docstring)."""
        p = self.params
        u_d, psi_d = float(command.speed[0]), float(command.heading[0])
        pf = self.passes_through(command)
        if len(obstacles) == 0:
            self._latched.clear()
            return pf
        # Fig. 10: is there a collision risk if the ship follows the guidance?
        risk_pf, _ = self.screen(eta, nu, obstacles, np.array([u_d]), np.array([psi_d]))
        if not risk_pf[0]:
            self._latched.clear()
            return pf

        # Steps 2-3: the grid V_l around the present course (eq. 10, Fig. 6), speed-major
        gs = self.grid_speeds
        courses = wrap_angle(eta[2] + self.course_offsets)
        gc = np.tile(courses, len(self.speed_values))
        # Step 1: V_c, outside the TVO (present geometry, eq. 9) and COLREG-compliant
        v_lin = (self.speed_values[:, None, None] * course_velocity(1.0, courses)[None, :, :]).reshape(-1, 2)
        if p.colregs:
            restricted = self._restricted_obstacles(eta, nu, obstacles)
        else:
            restricted = np.zeros(len(obstacles), dtype=bool)
        free = self.free_velocities(eta[:2], v_lin, obstacles, restricted)
        base = (
            (p.alpha * (self.speed_values - u_d) ** 2)[:, None] + (p.beta * wrap_angle(courses - psi_d) ** 2)[None, :]
        ).ravel()
        # Step 4: the cost of eq. (16) over V_c ∩ V_l
        if free.any():
            i, f_cpa = self._cheapest(eta, nu, obstacles, gs, gc, base, np.nonzero(free)[0])
            mode = "avoiding"
        else:
            f_cpa, score = self.screen(eta, nu, obstacles, gs, gc)
            best = score >= score.max() - 1e-6
            i = int(np.argmin(np.where(best, base + p.gamma * f_cpa, np.inf)))
            mode = "no_free_velocity"
        self.last = {"free": free, "base_cost": base, "f_cpa": f_cpa, "index": i, "speeds": gs, "courses": gc}
        return AvoidanceDecision(float(gs[i]), float(gc[i]), mode)

    def _cheapest(
        self, eta: Array, nu: Array, obstacles: Obstacles, speeds: Array, courses: Array, base: Array, candidates: np.ndarray
    ) -> tuple[int, Array]:
        """Index of the minimum of ``base + gamma f_CPA`` over ``candidates`` (lowest index on ties).

        With ``exhaustive_search`` every candidate is screened.  Otherwise the
        candidates are screened in order of increasing ``base`` cost, a chunk
        at a time, stopping once no unscreened candidate can beat the best so
        far (its cost is at least its base cost): the same answer with far
        fewer predictions.  Returns the index and ``f_CPA`` per grid candidate
        (``nan`` where not screened).
        """
        gamma = self.params.gamma
        f_cpa = np.full(len(speeds), np.nan)
        if self.params.exhaustive_search:
            order = candidates
            chunk = len(candidates)
        else:
            order = candidates[np.argsort(base[candidates], kind="stable")]
            chunk = self.params.screening_chunk
        best_cost, best = np.inf, -1
        for start in range(0, len(order), chunk):
            if base[order[start]] > best_cost:
                break
            idx = order[start : start + chunk]
            f, _ = self.screen(eta, nu, obstacles, speeds[idx], courses[idx])
            f_cpa[idx] = f
            cost = base[idx] + gamma * f
            k = int(np.argmin(cost))
            # lowest grid index among the equal minima, as np.argmin over the whole grid would give
            ties = idx[cost == cost[k]]
            if cost[k] < best_cost or (cost[k] == best_cost and ties.min() < best):
                best_cost, best = float(cost[k]), int(ties.min())
        return best, f_cpa

    def free_velocities(self, p_a: Array, v: Array, obstacles: Obstacles, restricted: np.ndarray) -> np.ndarray:
        """``V_c`` membership of own velocities ``v`` ``(n, 2)``: outside the TVO, not ``V2`` of a restricted obstacle."""
        if self.params.use_compiled:
            return kernels.free_velocities(p_a, v, obstacles.position, obstacles.velocity, self.radius, self.horizon, restricted)
        free = ~in_total_velocity_obstacle(p_a, v, obstacles.position, obstacles.velocity, self.radius, self.horizon)
        if restricted.any():
            side = partition(p_a[None, None, :], v[:, None, :], obstacles.position[None], obstacles.velocity[None])
            free &= ~((side == V2_PASS_B_TO_STARBOARD) & restricted[None, :]).any(axis=1)
        return free

    def _restricted_obstacles(self, eta: Array, nu: Array, obstacles: Obstacles) -> np.ndarray:
        """Obstacles whose encounter (latched when the avoidance started) forbids ``V2``.

        The encounter of every obstacle is classified once, at the first
        avoiding step, and kept until the policy returns to path following.
        """
        if any(name not in self._latched for name in obstacles.names):
            v_a = ned_velocity(eta, nu)
            codes = classify(eta[:2], eta[2], v_a, obstacles.position, obstacles.course, obstacles.velocity, self.params.sectors)
            for j, name in enumerate(obstacles.names):
                self._latched.setdefault(name, int(codes[j]))
        return np.array([self._latched[name] in self._restricted for name in obstacles.names], dtype=bool)

    def encounter(self, name: str) -> str | None:
        """The encounter latched for obstacle ``name`` in the present avoidance, if any."""
        code = self._latched.get(name)
        return None if code is None else Encounter(code).label


class VO(_VelocitySearch):
    """The paper's comparison method: the search with the linear prediction of eq. (13).

    Each candidate is assumed to be taken at once from the present position:
    ``t_i = 0`` and the velocity is ``u (cos psi, sin psi)``.
    """

    kind: ClassVar[str] = "vo"
    Params = SearchParams

    def predict(self, eta: Array, nu: Array, speeds: Array, courses: Array) -> tuple[Array, Array, Array]:
        """Linear prediction, eq. (13): the candidate velocity from the present position at ``t_i = 0``."""
        n = len(speeds)
        return np.zeros(n), np.broadcast_to(eta[:2], (n, 2)), course_velocity(speeds, courses)


class PVOParams(SearchParams):
    """Parameters of ``pvo``: those of ``vo`` plus the closed-loop prediction's."""

    course_tolerance_deg: float = Field(1.0, gt=0, description="course change accomplished below this heading error, deg")
    rollout_cap: float = Field(15.0, gt=0, description="longest prediction of a manoeuvre, s")
    prediction_step: float | None = Field(
        None, gt=0, description="integration step of the prediction, s; default the sampling period T"
    )
    post_manoeuvre_velocity: Literal["predicted", "candidate"] = Field(
        "predicted", description="velocity used after t_i: the predicted one (paper) or the candidate's"
    )


class PVO(_VelocitySearch):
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

    def reset(self, context: AvoidanceContext) -> None:
        """Take the context's rollout and fix the prediction step, cap and tolerance."""
        super().reset(context)
        p = self.params
        self.dt_pred = p.prediction_step or context.dt
        self.max_steps = int(math.ceil(p.rollout_cap / self.dt_pred - 1e-9))
        self.tolerance = math.radians(p.course_tolerance_deg)
        self.rollout: ClosedLoopRollout = context.rollout
        self.candidate_steps = 0

    def predict(self, eta: Array, nu: Array, speeds: Array, courses: Array) -> tuple[Array, Array, Array]:
        """Closed-loop prediction, eqs. (11)-(12): the state when the heading change is accomplished."""
        res = self.rollout(eta, nu, speeds, courses, self.dt_pred, self.tolerance, self.max_steps)
        self.candidate_steps += res.steps
        if self.params.post_manoeuvre_velocity == "predicted":
            vel = body_to_ned(res.eta[:, 2], res.nu)[:, :2]
        else:
            vel = course_velocity(speeds, courses)
        return res.t, res.eta[:, :2], vel
