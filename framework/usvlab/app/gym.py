"""A Gymnasium environment over :class:`usvlab.Simulation`: ``usvlab/Encounter-v0`` (needs ``pip install 'usvlab[rl]'``).

The agent replaces the avoidance policy; the scenario's guidance law and controller stay in the
loop.  At every sample ``T`` (the scenario's ``dt``) the action becomes an
:class:`usvlab.AvoidanceDecision` handed to :meth:`usvlab.Simulation.step`::

    import gymnasium, usvlab.app.gym
    env = gymnasium.make("usvlab/Encounter-v0", scenario="paper/head_on")
    obs, info = env.reset(seed=1)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())

``scenario`` is a scenario file or a bundled template name (``paper/head_on``); a suite (a folder
of scenario files, or a suite manifest: one scenario drawn at each reset); or a generator spec
``{"generate": KIND, "params": {...}}`` (at each reset, the first scenario of generator ``KIND``
seeded with the episode's seed).  The episode's seed is drawn from the environment's
``np_random``, so ``reset(seed=s)`` gives the same scenario and the same episode every time.

Every scenario runs with the avoidance policy ``avoidance`` (default
:data:`usvlab.contract.defaults.NO_AVOIDANCE`, the guidance passed through; ``None`` keeps the
scenario's).  The decisions are made in the policy's first non-passive mode; the no-avoidance
policy has only its passive mode ``path_following``, so with it the agent's decisions are recorded
in that mode (``avoiding`` stays false in the trajectory table).

**Action** ``Box(-1, 1, (2,))``: ``a[0]`` is the course offset, ``a[0] * course_window`` (default
90 deg) added to the guidance's heading ``psi_d``; ``a[1]`` the speed, ``(a[1] + 1) / 2 * u_max``
with ``u_max`` = ``max_speed`` (default ``None``: 1.5 x the scenario's cruise speed).  The
guidance's command is the law's ``guide()`` at the present state (its active leg as of the last
sample).

**Observation** ``Box(-1, 1)`` float32, every entry divided by its scale and clipped to [-1, 1]
(:mod:`usvlab.contract.observation`, which the avoidance kind ``callable`` shares):

======================================  ===============================================
own surge ``u``, sway ``v``              ``u_max`` (m/s)
own yaw rate ``r``                       ``yaw_rate_scale`` (default 0.5 rad/s)
cross-track error ``e``                  ``distance_scale`` (default 1000 m)
heading error ``wrap(psi_p - psi)``      pi (``psi_p`` the command's path angle; its heading if none)
distance to the goal (last waypoint)     ``distance_scale``
per obstacle slot (``k`` nearest, by distance, default 4):
relative position, body frame (x fwd, y stbd)   ``distance_scale``
relative velocity, body frame            ``2 u_max``
distance                                 ``distance_scale``
presence mask                            1 (an absent slot is all zero)
======================================  ===============================================

``observation_mode="dict"`` gives ``Dict(own=Box(6), obstacles=Box((k, 6)))`` with the same entries.

**Reward**: a component of the family ``reward`` (:mod:`usvlab.contract.learning`), chosen by
``reward`` (a kind, default ``colreg``: progress along the path, collision, grounding, ``d_min`` and
cross-track penalties, and the COLREG terms of rules 14, 15 and 17) with ``reward_params`` (its
weights); ``usvlab plugins --family reward`` names the kinds and ``docs/components.md`` their parameters.  The
step's terms are in ``info["reward_terms"]``.

``terminated``: the goal reached (the guidance's last waypoint), a collision or a grounding;
``truncated``: the scenario's duration reached.  ``info``: ``time`` (s), ``min_distance`` so far (m, ``inf`` with no
traffic), ``mode``, ``collision``, ``grounded``, ``goal_reached``, ``scenario`` (its name), ``reward_terms``
(after a step).

``render_mode="rgb_array"``: the chart of :func:`usvlab.sim.animation.render_frame` at the present
step as an ``(H, W, 3)`` uint8 array (blank before the first step).  ``"human"``: the same chart in a
matplotlib window, redrawn at every reset and step and paced at ``metadata["render_fps"]`` (10 frames
a second; with a non-interactive backend such as Agg it only waits).

The environment is registered by :func:`register_envs`, called on import of this module and named
as the entry point ``usvlab`` of the group ``gymnasium.envs`` (read by Gymnasium before 1.0;
Gymnasium 1.x loads no plugins, so import ``usvlab.app.gym`` first, or make
``"usvlab.app.gym:usvlab/Encounter-v0"``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from pydantic import ValidationError

from ..contract.components import AvoidanceDecision
from ..contract.defaults import FAMILY_DEFAULTS, NO_AVOIDANCE
from ..contract.errors import ConfigError, UsvlabError
from ..contract.learning import Reward, RewardEpisode, RewardStep
from ..contract.observation import OBSTACLE_FEATURES, OWN_FEATURES, SPEED_FACTOR, ObservationScales, decision_of, observe
from ..sim.animation import DPI, FIGSIZE, render_frame
from ..sim.config import MAX_SEED, Scenario, load_scenario, read_config_file, validation_problems
from ..sim.registry import Registry, default_registry
from ..sim.simulation import Simulation
from ..sim.templates import list_templates
from ..study.suite import expand, generated, is_manifest

__all__ = ["ENV_ID", "EncounterEnv", "make_reward", "register_envs", "reward_episode", "spaces_of"]

ENV_ID = "usvlab/Encounter-v0"


def register_envs() -> None:
    """Register :data:`ENV_ID` with Gymnasium (the ``gymnasium.envs`` entry point; once only)."""
    if ENV_ID not in gym.registry:
        gym.register(
            id=ENV_ID, entry_point="usvlab.app.gym:EncounterEnv", vector_entry_point="usvlab.app.gym_vector:EncounterVectorEnv"
        )


def spaces_of(k: int, observation_mode: str) -> tuple[spaces.Space[Any], spaces.Box]:
    """The observation and action spaces of one own ship with ``k`` obstacle slots (module docstring)."""
    if observation_mode not in ("box", "dict"):
        raise UsvlabError(f"observation_mode must be 'box' or 'dict', not {observation_mode!r}")
    if isinstance(k, bool) or not isinstance(k, int) or k < 0:
        raise UsvlabError(f"k must be an integer >= 0, not {k!r}")
    action = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
    own = spaces.Box(-1.0, 1.0, (OWN_FEATURES,), dtype=np.float32)
    obs = spaces.Box(-1.0, 1.0, (k, OBSTACLE_FEATURES), dtype=np.float32)
    if observation_mode == "dict":
        return spaces.Dict({"own": own, "obstacles": obs}), action
    return spaces.Box(-1.0, 1.0, (OWN_FEATURES + k * OBSTACLE_FEATURES,), dtype=np.float32), action


def make_reward(kind: str, params: Mapping[str, Any] | None, registry: Registry) -> Reward:
    """The reward component ``kind`` with ``params`` (an unknown kind suggests close names, a bad weight names its field)."""
    try:
        return registry.build(Reward, kind, params)
    except ValidationError as exc:
        problems = validation_problems(exc, registry.get("reward", kind).Params, ("reward_params",))
        raise ConfigError(f"the reward {kind!r}", problems) from None


def reward_episode(scenario: Scenario, u_max: float, yaw_rate_scale: float) -> RewardEpisode:
    """What the reward knows of an episode of ``scenario``."""
    route = np.asarray(scenario.own_ship.waypoints, dtype=float)
    return RewardEpisode(route, float(scenario.d_min), float(scenario.dt), float(u_max), float(yaw_rate_scale))


class _Source:
    """Where an episode's scenario comes from: one scenario, a suite, or a generator."""

    def __init__(self, scenario: Any, avoidance: str | None, registry: Registry) -> None:
        self.registry, self.avoidance = registry, avoidance
        self.fixed: list[Scenario] = []
        self.generator: tuple[str, dict[str, Any]] | None = None
        if isinstance(scenario, Scenario):
            self.fixed = [self._policy(scenario)]
        elif isinstance(scenario, dict):
            if set(scenario) - {"generate", "params"} or not isinstance(scenario.get("generate"), str):
                raise UsvlabError(f"a generator spec is {{'generate': KIND, 'params': {{...}}}}, not {scenario!r}")
            self.generator = (scenario["generate"], dict(scenario.get("params") or {}))
            next(iter(generated(self.generator[0], 1, 0, self.generator[1], registry)))  # checked now
        elif isinstance(scenario, str | Path):
            path = list_templates().get(str(scenario), Path(scenario))
            if path.is_dir() or (path.is_file() and is_manifest(read_config_file(path))):
                self.fixed = [self._policy(sc) for _, sc in expand([path], registry)]
            else:
                self.fixed = [self._policy(load_scenario(path, registry=registry))]
        else:
            raise UsvlabError(f"scenario must be a file, template, suite folder or generator spec, not {scenario!r}")

    def _policy(self, scenario: Scenario) -> Scenario:
        traffic = scenario.component("traffic").kind
        if getattr(self.registry.get("traffic", traffic), "may_be_absent", False):
            raise UsvlabError(
                f"scenario {scenario.name!r}: traffic {traffic!r} has vessels that appear and disappear (recorded traffic); "
                "the learning environments observe a fixed set of vessels and do not take it"
            )
        if self.avoidance is None or scenario.component("avoidance").kind == self.avoidance:
            return scenario
        return scenario.with_component("avoidance", self.avoidance, registry=self.registry)

    def draw(self, rng: np.random.Generator, seed: int) -> Scenario:
        """The episode's scenario."""
        if self.generator is not None:
            kind, params = self.generator
            return self._policy(next(iter(generated(kind, 1, seed, params, self.registry))))
        return self.fixed[int(rng.integers(len(self.fixed)))] if len(self.fixed) > 1 else self.fixed[0]


class EncounterEnv(gym.Env[Any, np.ndarray]):
    """``usvlab/Encounter-v0``: one own ship among traffic, steered by course offset and speed (module docstring).

    Parameters
    ----------
    scenario
        A scenario file or template name, a suite folder or manifest, a generator spec, or a :class:`usvlab.Scenario`.
    k
        Obstacle slots of the observation (the ``k`` nearest).
    observation_mode
        ``"box"`` (flat) or ``"dict"``.
    course_window
        Largest course offset (rad) of the action.
    max_speed
        ``u_max`` (m/s) of the action and the speed scale; ``None``: 1.5 x the scenario's cruise speed.
    distance_scale, yaw_rate_scale
        Scales of the observation (m, rad/s).
    reward, reward_params
        The reward component's kind and its parameters (the weights).
    avoidance
        The policy kind the scenarios run with (its modes are the decisions'); ``None``: the scenario's.
    render_mode
        ``None`` or ``"rgb_array"``.
    """

    metadata = {"render_modes": ["rgb_array", "human"], "render_fps": 10}  # noqa: RUF012 (Gymnasium's class attribute)

    def __init__(
        self,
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
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise UsvlabError(f"render_mode {render_mode!r} is not offered: use None, 'rgb_array' or 'human'")
        self.observation_space, self.action_space = spaces_of(k, observation_mode)
        self.registry = default_registry() if registry is None else registry
        self.source = _Source(scenario, avoidance, self.registry)
        self.k, self.observation_mode, self.render_mode = k, observation_mode, render_mode
        self.course_window, self.max_speed = float(course_window), max_speed
        self.distance_scale, self.yaw_rate_scale = float(distance_scale), float(yaw_rate_scale)
        self.reward = make_reward(reward, reward_params, self.registry)
        self.reward.reset(1)
        self.sim: Simulation | None = None
        self.scenario: Scenario | None = None
        self._window: Any = None  # the matplotlib figure of render_mode "human"

    # -- episodes ----------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        """Start an episode; the same ``seed`` gives the same scenario and episode."""
        super().reset(seed=seed)
        episode_seed = int(self.np_random.integers(0, MAX_SEED))
        sc = self.source.draw(self.np_random, episode_seed)
        self.scenario, self.sim = sc, Simulation(sc, self.registry)
        self.sim.reset(episode_seed)
        policy = self.sim.vessel.avoidance
        passive = type(policy).passive_modes
        self.mode = next((m for m in self.sim.modes if m not in passive), self.sim.modes[0])
        self.u_max = float(self.max_speed or SPEED_FACTOR * float(sc.own_ship.cruise_speed or sc.own_ship.speed))
        self.scales = ObservationScales(self.k, self.u_max, self.course_window, self.distance_scale, self.yaw_rate_scale)
        route = np.asarray(sc.own_ship.waypoints, dtype=float)
        self.goal = route[-1]
        self.route_length = max(float(np.sum(np.hypot(*np.diff(route, axis=0).T))), 1e-9)
        self.hull = np.array([0.5 * (sc.own_ship.length + o.length) for o in sc.obstacles])
        self.min_distance, self.collided, self.grounded, self._had_collided = math.inf, False, False, False
        self.reward.start([0], [reward_episode(sc, self.u_max, self.yaw_rate_scale)])
        self.terms: dict[str, float] | None = None
        self._check_contact()
        if self.render_mode == "human":
            self.render()
        return self._observation(), self._info()

    def _command(self) -> tuple[float, float, float]:
        """The guidance's heading, path angle (its heading if none) and cross-track error at the present state."""
        assert self.sim is not None
        eta, nu = self.sim.own_state
        cmd = self.sim.vessel.guidance.guide(self.sim.time, eta[None, :], nu[None, :])
        psi_p = float(cmd.heading[0]) if cmd.path_angle is None else float(cmd.path_angle[0])
        return float(cmd.heading[0]), psi_p, float(cmd.cross_track_error[0])

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        """One sample: the action as a decision, the step, the reward."""
        sim = self.sim
        if sim is None or sim.done:
            raise UsvlabError("the episode is over (or has not started): call reset()")
        heading, psi_p, _ = self._command()
        speed, course = decision_of(self.scales, action, heading)
        decision = AvoidanceDecision(speed=speed, heading=course, mode=self.mode)
        eta0, nu0 = (np.array(a) for a in sim.own_state)
        sim.step(decision)
        eta, nu = (np.array(a) for a in sim.own_state)
        moved = eta[:2] - eta0[:2]
        self._check_contact()
        self.grounded = sim.grounded
        goal = bool(sim.vessel.guidance.finished)
        obstacles = sim.obstacles
        m = len(obstacles)
        step = RewardStep(
            dt=sim.scenario.dt,
            eta=eta[None, :],
            nu=nu[None, :],
            eta_before=eta0[None, :],
            nu_before=nu0[None, :],
            velocity=np.array(sim.vessel.velocity)[None, :],
            progress=np.array([(moved[0] * math.cos(psi_p) + moved[1] * math.sin(psi_p)) / self.route_length]),
            cross_track=np.array([self._command()[2]]),
            obstacle_position=np.array(obstacles.position).reshape(1, m, 2),
            obstacle_velocity=np.array(obstacles.velocity).reshape(1, m, 2),
            present=np.ones((1, m), dtype=bool),
            contact=self.hull[None, :],
            d_min=np.array([sim.scenario.d_min]),
            collided=np.array([self.collided and not self._had_collided]),
            grounded=np.array([self.grounded]),
            goal=np.array([goal]),
        )
        self._had_collided = self.collided
        self.terms = {name: float(v[0]) for name, v in self.reward.terms(step).items()}
        reward = math.fsum(self.terms.values())
        terminated = goal or self.collided or self.grounded
        truncated = sim.done and not terminated
        if self.render_mode == "human":
            self.render()
        return self._observation(), float(reward), terminated, truncated, self._info()

    def _check_contact(self) -> float:
        """The nearest obstacle's distance (m, ``inf`` with none); notes the minimum and a collision."""
        assert self.sim is not None
        pos = self.sim.obstacles.position
        if len(pos) == 0:
            return math.inf
        d = np.hypot(*(pos - self.sim.own_state[0][:2]).T)
        self.collided = self.collided or bool(np.any(d < self.hull))
        nearest = float(d.min())
        self.min_distance = min(self.min_distance, nearest)
        return nearest

    # -- what the agent sees -----------------------------------------------------------------
    def _observation(self) -> Any:
        assert self.sim is not None
        eta, nu = self.sim.own_state
        _, psi_p, e = self._command()
        own32, slots32 = observe(self.scales, eta, nu, psi_p, e, self.goal, self.sim.obstacles)
        if self.observation_mode == "dict":
            return {"own": own32, "obstacles": slots32}
        return np.concatenate([own32, slots32.reshape(-1)])

    def _info(self) -> dict[str, Any]:
        assert self.sim is not None and self.scenario is not None
        info: dict[str, Any] = {
            "time": self.sim.time,
            "min_distance": self.min_distance,
            "mode": self.mode,
            "collision": self.collided,
            "grounded": self.grounded,
            "goal_reached": bool(self.sim.vessel.guidance.finished),
            "scenario": self.scenario.name,
        }
        if self.terms is not None:
            info["reward_terms"] = dict(self.terms)
        return info

    def render(self) -> np.ndarray | None:
        """The chart at the present step: an RGB array (``render_mode="rgb_array"``), or drawn in a matplotlib
        window (``"human"``, paced at ``metadata["render_fps"]``; returns ``None``); ``None`` without a render mode."""
        if self.render_mode is None:
            return None
        if self.render_mode == "human":
            import matplotlib.pyplot as plt

            if self._window is None or not plt.fignum_exists(self._window.number):
                self._window = plt.figure(figsize=FIGSIZE, dpi=DPI)
            self._window.clf()
            self._draw(self._window.add_subplot())
            self._window.canvas.draw_idle()
            plt.pause(1.0 / float(self.metadata["render_fps"]))
            return None
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=FIGSIZE, dpi=DPI)
        canvas = FigureCanvasAgg(fig)
        self._draw(fig.add_subplot())
        canvas.draw()
        return np.asarray(canvas.buffer_rgba())[..., :3].copy()

    def _draw(self, ax: Any) -> None:
        """The chart of the present step into ``ax`` (nothing before the first step)."""
        if self.sim is not None and self.sim.step_count:
            df = self.sim.trajectory()
            render_frame(self.sim.scenario, df, len(df) - 1, ax)

    def close(self) -> None:
        """Close the ``"human"`` window, if one is open."""
        if self._window is not None:
            import matplotlib.pyplot as plt

            plt.close(self._window)
            self._window = None
        super().close()


register_envs()
