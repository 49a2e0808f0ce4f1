"""The native vector environment of ``usvlab/Encounter-v0``: ``N`` encounters stepped as one batch.

::

    import gymnasium, usvlab.app.gym
    envs = gymnasium.make_vec("usvlab/Encounter-v0", num_envs=64, vectorization_mode="vector_entry_point",
                              scenario={"generate": "colreg", "params": {}})
    obs, info = envs.reset(seed=1)
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())

Every sub-environment is an episode of :class:`usvlab.app.gym.EncounterEnv` (the same scenarios
drawn from the same seeds, the same observation, action, reward and termination; the tests compare
the two step by step), but the own ships of all ``N`` are one ``(N, 3)`` state: the controller and
the plant's integrator run once per step on all of them (the contract's batch interfaces), and the
observations and rewards are computed on arrays.  What stays per sub-environment is its guidance
law (its own route), its traffic model and its disturbances.  No trajectory is recorded (there is
no ``render``); use :class:`usvlab.app.gym.EncounterEnv` to watch an episode.

The ``N`` scenarios must share the plant and controller (kind and parameters), the sampling period
and the engine's settings, so that one controller and one integrator serve all rows; a source
whose scenarios differ is refused with the difference named (``SyncVectorEnv`` takes any mix).
The own-ship disturbance observer (``Scenario.estimation``) is not run: the agent, not a policy,
decides.

Sub-environments reset automatically in Gymnasium's ``next-step`` mode: the step after one ends
returns its first observation, a reward of 0 and neither flag.  ``info`` holds, per
sub-environment, ``time``, ``min_distance``, ``collision``, ``grounded``, ``goal_reached`` and
``reward_terms`` (a mapping of arrays), each with its ``_key`` mask, as Gymnasium's vector
environments do.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from ..contract.components import Array, GuidanceFleet, TrafficFleet, TrafficModel
from ..contract.defaults import FAMILY_DEFAULTS, NO_AVOIDANCE
from ..contract.errors import SimulationError, UsvlabError
from ..contract.kinematics import wrap_angle
from ..contract.land import point_distance
from ..contract.learning import RewardStep
from ..contract.observation import SPEED_FACTOR, ObservationScales, observe_rows
from ..sim.config import MAX_SEED, Scenario
from ..sim.registry import Registry, default_registry
from ..sim.simulation import Simulation, observe, run_settings
from ..sim.vessel import OWN_STATE, PLANT_INPUTS, TRAFFIC_INPUTS, ClosedLoopVessel, call
from .gym import _Source, make_reward, reward_episode, spaces_of

__all__ = ["EncounterVectorEnv"]


def _shared(scenario: Scenario) -> tuple[Any, ...]:
    """What every row of one batch must have in common (one controller and integrator serve them all)."""
    return (
        scenario.component("plant").model_dump(),
        scenario.component("controller").model_dump(),
        scenario.dt,
        scenario.engine.model_dump(),
    )


class _Row:
    """One sub-environment's episode: its scenario, guidance, traffic and world (the state lives in the batch)."""

    __slots__ = ("current", "edges", "environment", "last", "length", "scenario", "traffic", "vessel")

    def __init__(self, scenario: Scenario, sim: Simulation) -> None:
        self.scenario = scenario
        self.vessel: ClosedLoopVessel = sim.vessel
        self.traffic: TrafficModel = sim.traffic
        env = sim.vessel.environment
        self.environment = env
        self.current = np.zeros(2) if env is None else env.current(0.0)
        chart = sim.chart
        self.edges = chart.edges if len(chart) else None
        self.last = scenario.n_steps
        self.length = float(scenario.own_ship.length)


class EncounterVectorEnv(gym.vector.VectorEnv[Any, np.ndarray, np.ndarray]):
    """``N`` sub-environments of ``usvlab/Encounter-v0`` stepped as one batch (module docstring).

    Parameters
    ----------
    num_envs
        Number of sub-environments ``N``.
    scenario, k, observation_mode, course_window, max_speed, distance_scale, yaw_rate_scale, reward, reward_params, avoidance
        As for :class:`usvlab.app.gym.EncounterEnv`, shared by every sub-environment.
    render_mode
        Only ``None`` (no trajectory is recorded).
    registry
        Where the components come from; ``None``: the default registry.
    batch_guidance
        Step the guidance laws and observe the traffic as batches where a plugin offers them (hooks
        ``usvlab_guidance_fleet``, ``usvlab_traffic_fleet``; ``los`` and ``constant_velocity`` do);
        ``False``: one by one (the same numbers, slower).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}  # noqa: RUF012 (Gymnasium's)

    def __init__(
        self,
        num_envs: int = 1,
        scenario: Any = "paper/head_on",
        *,
        k: int = 4,
        observation_mode: str = "box",
        course_window: float = math.radians(90.0),
        max_speed: float | None = None,
        distance_scale: float = 1000.0,
        yaw_rate_scale: float = 0.5,
        reward: str = FAMILY_DEFAULTS["reward"],
        reward_params: Mapping[str, Any] | None = None,
        avoidance: str | None = NO_AVOIDANCE,
        render_mode: str | None = None,
        registry: Registry | None = None,
        batch_guidance: bool = True,
    ) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise UsvlabError(f"num_envs must be an integer >= 1, not {num_envs!r}")
        if render_mode is not None:
            raise UsvlabError(f"render_mode {render_mode!r} is not offered by the vector environment: use EncounterEnv")
        self.num_envs = n = num_envs
        self.single_observation_space, self.single_action_space = spaces_of(k, observation_mode)
        self.observation_space = batch_space(self.single_observation_space, n)
        self.action_space = batch_space(self.single_action_space, n)
        self.registry = default_registry() if registry is None else registry
        self.source = _Source(scenario, avoidance, self.registry)
        self.k, self.observation_mode = k, observation_mode
        self.course_window, self.max_speed = float(course_window), max_speed
        self.scales = ObservationScales(k, 1.0, self.course_window, float(distance_scale), float(yaw_rate_scale))
        self.reward = make_reward(reward, reward_params, self.registry)
        self.reward.reset(n)
        self.rows: list[_Row | None] = [None] * n
        self.rngs: list[np.random.Generator] = [np.random.default_rng() for _ in range(n)]
        self._shared: tuple[Any, ...] | None = None
        self.eta, self.nu = np.zeros((n, 3)), np.zeros((n, 3))
        self.t, self.steps = np.zeros(n), np.zeros(n, dtype=int)
        self.u_max = np.ones(n)
        self.heading, self.path_angle, self.cross_track = np.zeros(n), np.zeros(n), np.zeros(n)
        self.goal, self.route_length = np.zeros((n, 2)), np.ones(n)
        self.min_distance = np.full(n, math.inf)
        self.collided, self.grounded = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        self.autoreset = np.zeros(n, dtype=bool)
        self.finished, self.stop_at_goal = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        self.worldly, self.reactive = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        self.last = np.zeros(n, dtype=int)
        self.fleet: GuidanceFleet | None = None
        self.traffic_fleet: TrafficFleet | None = None
        self.batch_guidance = bool(batch_guidance)
        # the traffic of every row, padded to the most obstacles of any row so far (``present`` marks the real ones)
        self.position: Array = np.zeros((n, 0, 2))
        self.velocity: Array = np.zeros((n, 0, 2))
        self.present: np.ndarray = np.zeros((n, 0), dtype=bool)
        self.contact: Array = np.zeros((n, 0))

    # -- the padded traffic --------------------------------------------------------------------
    def _obstacles(self, m: int) -> None:
        """Room for ``m`` obstacles per row (grown, never shrunk)."""
        n, grow = self.num_envs, m - self.position.shape[1]
        if grow <= 0:
            return
        self.position = np.concatenate([self.position, np.zeros((n, grow, 2))], axis=1)
        self.velocity = np.concatenate([self.velocity, np.zeros((n, grow, 2))], axis=1)
        self.present = np.concatenate([self.present, np.zeros((n, grow), dtype=bool)], axis=1)
        self.contact = np.concatenate([self.contact, np.zeros((n, grow))], axis=1)

    def _see(self, i: int, t: float) -> None:
        """Row ``i``'s traffic at ``t`` into the padded arrays."""
        row = self.rows[i]
        assert row is not None
        obs = observe(row.traffic, t, len(row.scenario.obstacles))
        m = len(obs)
        self.position[i, :m] = obs.position
        self.velocity[i, :m] = obs.velocity

    def _guide(self, i: int, t: float) -> None:
        """Row ``i``'s guidance command at its present state (its leg as of the last update)."""
        row = self.rows[i]
        assert row is not None
        cmd = call("guidance", t, row.vessel.guidance.guide, t, self.eta[i : i + 1], self.nu[i : i + 1], given=OWN_STATE)
        heading = float(cmd.heading[0])
        self.heading[i] = heading
        self.path_angle[i] = heading if cmd.path_angle is None else float(cmd.path_angle[0])
        self.cross_track[i] = float(cmd.cross_track_error[0])

    def _guide_all(self, rows: np.ndarray) -> None:
        """The guidance commands of ``rows`` (``(n,)`` bool) at their present states: the fleet's, or law by law."""
        if self.fleet is None:
            for i in np.flatnonzero(rows):
                self._guide(int(i), float(self.t[i]))
            return
        cmd = self.fleet.guide(self.t, self.eta, self.nu)
        heading = np.asarray(cmd.heading)
        path = heading if cmd.path_angle is None else np.asarray(cmd.path_angle)
        self.heading = np.where(rows, heading, self.heading)
        self.path_angle = np.where(rows, path, self.path_angle)
        self.cross_track = np.where(rows, np.asarray(cmd.cross_track_error), self.cross_track)

    # -- episodes ------------------------------------------------------------------------------
    def _start(self, i: int) -> None:
        """A new episode in row ``i``, drawn from its generator as :meth:`EncounterEnv.reset` draws one."""
        rng = self.rngs[i]
        episode_seed = int(rng.integers(0, MAX_SEED))
        sc = self.source.draw(rng, episode_seed)
        shared = _shared(sc)
        if self._shared is None:
            self._shared = shared
        elif shared != self._shared:
            raise UsvlabError(
                f"scenario {sc.name!r} differs from the others of the vector environment in its plant, controller, dt or "
                "engine settings (one controller and integrator serve every row): use "
                "gymnasium.make_vec(..., vectorization_mode='sync') for a mix"
            )
        sim = Simulation(sc, self.registry)
        sim.reset(episode_seed)
        row = _Row(sc, sim)
        self.rows[i] = row
        if i == 0 or not hasattr(self, "controller"):
            self.controller, self.integrate = row.vessel.controller, row.vessel.integrate
            self.settings = run_settings(sc)
        eta, nu = sim.own_state
        self.eta[i], self.nu[i] = eta, nu
        self.t[i], self.steps[i] = 0.0, 0
        self.u_max[i] = float(self.max_speed or SPEED_FACTOR * float(sc.own_ship.cruise_speed or sc.own_ship.speed))
        route = np.asarray(sc.own_ship.waypoints, dtype=float)
        self.goal[i] = route[-1]
        self.route_length[i] = max(float(np.sum(np.hypot(*np.diff(route, axis=0).T))), 1e-9)
        m = len(sc.obstacles)
        self._obstacles(m)
        self.present[i] = False
        self.present[i, :m] = True
        self.contact[i] = 0.0
        self.contact[i, :m] = [0.5 * (sc.own_ship.length + o.length) for o in sc.obstacles]
        self.position[i], self.velocity[i] = 0.0, 0.0
        self._see(i, 0.0)
        self._guide(i, 0.0)
        self.min_distance[i], self.collided[i], self.grounded[i] = math.inf, False, False
        self.finished[i] = False
        self.last[i], self.stop_at_goal[i] = row.last, sc.engine.stop_at_goal
        self.worldly[i] = row.edges is not None or row.environment is not None
        self.reactive[i] = type(row.traffic).advance is not TrafficModel.advance
        if self.fleet is not None and not self.fleet.replace(i, row.vessel.guidance):
            self.fleet = None  # a law the fleet cannot take: every law steps on its own from now on
        if self.traffic_fleet is not None and not self.traffic_fleet.replace(i, row.traffic):
            self.traffic_fleet = None
        self.reward.start([i], [reward_episode(sc, self.u_max[i], self.scales.yaw_rate_scale)])
        self._contact(np.array([i]))

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Start every sub-environment; ``seed`` (an int: ``seed + i`` for row ``i``, as ``SyncVectorEnv`` seeds them)
        gives the same episodes as :class:`EncounterEnv` reset with those seeds."""
        n = self.num_envs
        seeds = [None if seed is None else seed + i for i in range(n)] if not isinstance(seed, list) else seed
        if len(seeds) != n:
            raise UsvlabError(f"reset() got {len(seeds)} seeds for {n} sub-environments")
        for i, s in enumerate(seeds):
            self.rngs[i], _ = gym.utils.seeding.np_random(s)
        self.fleet, self.traffic_fleet = None, None
        for i in range(n):
            self._start(i)
        self.fleet = (
            self.registry.guidance_fleet([r.vessel.guidance for r in self.rows if r is not None]) if self.batch_guidance else None
        )
        if self.batch_guidance:
            self.traffic_fleet = self.registry.traffic_fleet([r.traffic for r in self.rows if r is not None])
        self.autoreset[:] = False
        return self._observation(), self._info(None)

    # -- one step ------------------------------------------------------------------------------
    def step(self, actions: Any) -> tuple[Any, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One sample of every sub-environment (rows that ended last step start a new episode instead)."""
        # long: the batch's sample in the order Simulation.step runs it, rows gathered once per stage
        n = self.num_envs
        try:
            a = np.asarray(actions, dtype=float).reshape(n, 2)
        except (TypeError, ValueError):
            raise UsvlabError(
                f"the actions must be an array of shape ({n}, 2), not {np.shape(actions)} ({type(actions).__name__})"
            ) from None
        if not np.isfinite(a).all():
            bad = sorted({int(i) for i in np.flatnonzero(~np.isfinite(a).all(axis=1))})
            raise UsvlabError(f"the actions of sub-environments {bad} are not finite: {a[bad].tolist()}")
        for i in np.flatnonzero(self.autoreset):
            self._start(int(i))
        live = ~self.autoreset
        dt = self.settings.dt
        eta0, nu0 = self.eta.copy(), self.nu.copy()
        rows = [r for r in self.rows if r is not None]
        loads = np.zeros((n, 3))
        any_world = False
        for i in np.flatnonzero(live & self.worldly):  # land and disturbances at t (which act until t + dt)
            row, t = rows[i], float(self.t[i])
            if row.edges is not None:
                self.grounded[i] |= point_distance(float(self.eta[i, 0]), float(self.eta[i, 1]), row.edges) < 0.5 * row.length
            env = row.environment
            if env is not None:
                any_world = True
                row.current = env.current(t)
                lo, _ = call("disturbance", t, env.loads, t, self.eta[i : i + 1], self.nu[i : i + 1], row.length, given=OWN_STATE)
                if lo is not None:
                    loads[i] = lo[0]
        if self.fleet is not None:
            self.fleet.update(self.t, self.eta, self.nu, dt, live)
            self.finished = self.fleet.finished
        else:
            for i in np.flatnonzero(live):
                law, t = rows[i].vessel.guidance, float(self.t[i])
                call("guidance", t, law.update, t, self.eta[i], self.nu[i], dt, given=OWN_STATE)
                self.finished[i] = bool(law.finished)
        moving = live & ~((self.finished & self.stop_at_goal) | self.grounded | (self.steps >= self.last))
        speed = (np.clip(a[:, 1], -1.0, 1.0) + 1.0) / 2.0 * self.u_max
        course = wrap_angle(self.heading + np.clip(a[:, 0], -1.0, 1.0) * self.course_window)
        t0 = float(self.t[0])
        tau = call("controller", t0, self.controller.control, self.eta, self.nu, speed, course, np.zeros(n), given=OWN_STATE)
        for i in np.flatnonzero(moving & self.reactive):
            t = float(self.t[i])
            call("traffic", t, rows[i].traffic.advance, t, dt, eta0[i], nu0[i], given=TRAFFIC_INPUTS)
        tau_env = loads if any_world else None
        eta, nu = call("plant", t0, self.integrate, self.eta, self.nu, tau, dt, tau_env, given=PLANT_INPUTS)
        eta = np.array(eta, dtype=float)
        nu = np.array(nu, dtype=float)
        if any_world:
            eta[:, :2] += dt * np.array([r.current for r in rows])
        self._check(eta, nu, moving)
        psi = eta[:, 2]
        wrapped = math.pi - np.fmod(np.fmod(math.pi - psi, 2.0 * math.pi) + 2.0 * math.pi, 2.0 * math.pi)
        eta[:, 2] = np.where((psi > -math.pi) & (psi <= math.pi), psi, wrapped)  # the engine's scalar wrap, row by row
        self.eta = np.where(moving[:, None], eta, self.eta)
        self.nu = np.where(moving[:, None], nu, self.nu)
        self.steps += moving
        for i in np.flatnonzero(moving & self.worldly):
            env = rows[i].environment
            if env is not None:
                t = float(self.t[i])
                call("disturbance", t, env.advance, t, dt)
        for i in np.flatnonzero(moving):
            self.t[i] = round(int(self.steps[i]) * dt, 9)  # the engine's clock
        if self.traffic_fleet is not None:
            self.traffic_fleet.observe(self.t, moving, self.position, self.velocity)
        else:
            for i in np.flatnonzero(moving):
                self._see(int(i), float(self.t[i]))
        self._guide_all(live)
        was = self.collided.copy()
        self._contact(np.flatnonzero(live))
        moved = self.eta[:, :2] - eta0[:, :2]
        progress = (
            moved[:, 0] * np.cos(self.path_angle_before) + moved[:, 1] * np.sin(self.path_angle_before)
        ) / self.route_length
        finished = self.finished.copy()
        velocity = self._velocity(rows)
        step = RewardStep(
            dt=dt,
            eta=self.eta,
            nu=self.nu,
            eta_before=eta0,
            nu_before=nu0,
            velocity=velocity,
            progress=progress,
            cross_track=self.cross_track.copy(),
            obstacle_position=self.position,
            obstacle_velocity=self.velocity,
            present=self.present,
            contact=self.contact,
            d_min=np.array([r.scenario.d_min for r in rows]),
            collided=self.collided & ~was,
            grounded=self.grounded.copy(),
            goal=finished,
        )
        terms = self.reward.terms(step)
        rewards = np.where(live, np.sum(list(terms.values()), axis=0) if terms else 0.0, 0.0)
        terminated = live & (finished | self.collided | self.grounded)
        truncated = live & ~terminated & ~moving  # a row that stops without ending is at its last sample
        self.autoreset = terminated | truncated
        info = self._info({name: np.where(live, v, 0.0) for name, v in terms.items()})
        return self._observation(), rewards, terminated, truncated, info

    def _velocity(self, rows: list[_Row]) -> Array:
        """Own velocity over ground of every row (NED, m/s)."""
        c, s = np.cos(self.eta[:, 2]), np.sin(self.eta[:, 2])
        v = np.stack([c * self.nu[:, 0] - s * self.nu[:, 1], s * self.nu[:, 0] + c * self.nu[:, 1]], axis=1)
        for i, r in enumerate(rows):
            if r.environment is not None:
                v[i] += r.current
        return v

    def _check(self, eta: Array, nu: Array, moving: np.ndarray) -> None:
        """A non-finite or diverged state of a moving row stops the batch with a message naming the row."""
        bad = moving & ~(np.isfinite(eta).all(axis=1) & np.isfinite(nu).all(axis=1))
        s = self.settings
        bad |= moving & ((np.abs(nu[:, :2]) > s.max_speed).any(axis=1) | (np.abs(nu[:, 2]) > s.max_yaw_rate))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise SimulationError(
                f"sub-environment {i}: the state became non-finite or diverged (eta={eta[i].tolist()}, nu={nu[i].tolist()}; "
                f"limits |u|,|v| <= {s.max_speed} m/s, |r| <= {s.max_yaw_rate} rad/s)",
                time=float(self.t[i]) + s.dt,
                component="plant",
            )

    def _contact(self, idx: np.ndarray) -> None:
        """The nearest obstacle of rows ``idx``: the minimum distance so far and a collision noted."""
        if not len(idx) or self.position.shape[1] == 0:
            return
        rel = self.position[idx] - self.eta[idx, None, :2]
        d = np.where(self.present[idx], np.hypot(rel[..., 0], rel[..., 1]), np.inf)
        self.collided[idx] |= (d < self.contact[idx]).any(axis=1)
        self.min_distance[idx] = np.minimum(self.min_distance[idx], d.min(axis=1))

    # -- what the agents see -------------------------------------------------------------------
    def _observation(self) -> Any:
        self.path_angle_before = self.path_angle.copy()
        own, slots = observe_rows(
            self.scales,
            self.eta,
            self.nu,
            self.path_angle,
            self.cross_track,
            self.goal,
            self.position,
            self.velocity,
            self.present,
            u_max=self.u_max,
        )
        if self.observation_mode == "dict":
            return {"own": own, "obstacles": slots}
        return np.concatenate([own, slots.reshape(self.num_envs, -1)], axis=1)

    def _info(self, terms: dict[str, Array] | None) -> dict[str, Any]:
        n = self.num_envs
        every = np.ones(n, dtype=bool)
        info: dict[str, Any] = {
            "time": self.t.copy(),
            "min_distance": self.min_distance.copy(),
            "collision": self.collided.copy(),
            "grounded": self.grounded.copy(),
            "goal_reached": self.finished.copy(),
        }
        if terms is not None:
            info["reward_terms"] = {**terms, **{f"_{k}": every for k in terms}}
        for key in list(info):
            info[f"_{key}"] = every
        return info
