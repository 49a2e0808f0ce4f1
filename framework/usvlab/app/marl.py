"""A PettingZoo environment over a scenario's vessels: every vessel is an agent (needs ``pip install 'usvlab[rl]'``).

:func:`parallel_env` makes a :class:`ParallelEncounterEnv`, a ``pettingzoo.ParallelEnv`` in which
the own ship (agent ``"own"``) and every obstacle of the scenario (agent named as the obstacle)
steer themselves, each with the observation and the action of the single-agent environment
``usvlab/Encounter-v0`` (:mod:`usvlab.app.gym`, :mod:`usvlab.contract.observation`)::

    import usvlab.marl
    env = usvlab.marl.parallel_env(scenario="paper/head_on")
    observations, infos = env.reset(seed=1)
    while env.agents:
        actions = {agent: env.action_space(agent).sample() for agent in env.agents}
        observations, rewards, terminations, truncations, infos = env.step(actions)

``scenario`` is what ``usvlab/Encounter-v0`` takes: a scenario file or a bundled template name, a
suite folder or manifest (one scenario drawn at each reset), a generator spec
``{"generate": KIND, "params": {...}}`` or a :class:`usvlab.Scenario`; ``reset(seed=s)`` gives the
same scenario and the same episode every time.

**Vessels.**  Every agent is a :class:`usvlab.sim.vessel.ClosedLoopVessel`, the vessel reactive
traffic is made of: the own ship is the engine's (:func:`usvlab.sim.simulation.own_vessel`, with
the avoidance policy ``avoidance``, default the no-avoidance policy), each obstacle is built by
the run's vessel factory (:func:`usvlab.sim.vessel.vessel_factory`, the one the engine hands to a
traffic model) from ``obstacle_components`` (default: the own ship's plant, guidance law and
controller, and the no-avoidance policy :data:`usvlab.contract.defaults.NO_AVOIDANCE`).  An
obstacle follows its ``waypoints``, or else a straight route of ``route_length`` m (default 5000)
along its initial heading, at its initial speed.  The scenario's traffic model is not used: the
obstacles move only as their agents steer them.

**Action** of an agent, ``Box(-1, 1, (2,))``: the course offset ``a[0] * course_window`` from its
own guidance's heading and the speed ``(a[1] + 1) / 2 * u_max``, with the agent's ``u_max`` =
``max_speed``, or 1.5 x its path speed (the own ship's cruise speed, an obstacle's speed).  The
action becomes the :class:`usvlab.AvoidanceDecision` of its vessel at that sample, in the first
non-passive mode of the vessel's policy (its only mode for the no-avoidance policy).  Actions are
clipped to [-1, 1]; one of another shape, non-finite, or missing for a live agent is refused with a
:class:`usvlab.UsvlabError` naming the agent (nothing has moved then).  Actions of agents that are
done are ignored.

**Observation** of an agent: the Box (or, with ``observation_mode="dict"``, the Dict) of
``usvlab/Encounter-v0``, from its own state relative to its own route (its guidance's path angle
and cross-track error, the distance to its route's last waypoint) and the other vessels as its
obstacles (the ``k`` nearest, in its body frame).

**Step.**  Every live agent's vessel decides at ``t`` on the states at ``t`` (the others as it
sees them), then all advance to ``t + dt``, then the disturbances (if the scenario has any).

**Termination** of an agent: its goal reached (its guidance law ``finished``), a collision with
any other vessel (the distance below the sum of the half lengths; both vessels terminate if both
were live) or grounding on land (within half a length of a static obstacle's edge).  **Truncation**
of every live agent at the scenario's duration (after ``round(duration / dt)`` steps, ``t =
duration``).  An agent that is done leaves :attr:`ParallelEncounterEnv.agents` (PettingZoo's
semantics) and no longer moves; **the others still see it where it stopped, with velocity 0** (a
vessel at its goal or a wreck is still something to keep clear of, and to collide with).

**Reward**: one component of the family ``reward`` (:mod:`usvlab.contract.learning`; ``reward``,
default ``colreg``, and ``reward_params`` as for ``usvlab/Encounter-v0``), evaluated on one row per
possible agent: each row's obstacles are the other vessels of the episode (a vessel that is done
stays present, as it stays visible; a row whose agent is done or not in the episode has no obstacle
present and its terms are not reported).  The reward of an agent is the sum of its row's terms,
which are in its ``info["reward_terms"]``.

``infos`` per agent: ``time`` (s), ``min_distance`` so far to any other vessel (m), ``collision``,
``grounded``, ``goal_reached``, ``mode``, ``scenario`` (its name) and, after a step,
``reward_terms``.

The agents of a scenario with ``m`` obstacles are ``possible_agents = ["own", *names]``; with a
suite, ``possible_agents`` holds the names of all its scenarios' obstacles (each episode's
``agents`` are those of its scenario); with a generator, the names of the scenario it generates
with seed 0, or ``possible_obstacles`` if given (a drawn scenario with another name is refused).
Rendering is not offered (``metadata["render_modes"]`` is empty).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from pettingzoo import ParallelEnv  # type: ignore[import-untyped]
from pydantic import ValidationError

from ..contract.components import (
    Array,
    AvoidanceDecision,
    AvoidancePolicy,
    Component,
    ComponentChoice,
    Controller,
    GuidanceLaw,
    Obstacles,
    PlantModel,
)
from ..contract.defaults import FAMILY_DEFAULTS, NO_AVOIDANCE
from ..contract.errors import ConfigError, SimulationError, UsvlabError
from ..contract.land import point_distance
from ..contract.learning import RewardEpisode, RewardStep
from ..contract.observation import OBSTACLE_FEATURES, OWN_FEATURES, SPEED_FACTOR, ObservationScales, decision_of, observe
from ..sim.config import MAX_SEED, Scenario, validation_problems
from ..sim.environment import Environment
from ..sim.registry import Registry, default_registry
from ..sim.simulation import chart_of, environment_of, own_vessel, run_settings
from ..sim.vessel import ClosedLoopVessel, call, vessel_factory
from .gym import _Source, make_reward

__all__ = ["OWN", "ParallelEncounterEnv", "parallel_env"]

#: The own ship's agent.
OWN = "own"
#: The families of an obstacle vessel's components, with the base class each is built as.
VESSEL_BASES: dict[str, type[Component]] = {
    "plant": PlantModel,
    "guidance": GuidanceLaw,
    "avoidance": AvoidancePolicy,
    "controller": Controller,
}


def parallel_env(scenario: Any = "paper/head_on", **kwargs: Any) -> ParallelEncounterEnv:
    """A :class:`ParallelEncounterEnv` of ``scenario`` (PettingZoo's conventional constructor; ``kwargs`` as the class's)."""
    return ParallelEncounterEnv(scenario, **kwargs)


def _check_choices(choices: Mapping[str, ComponentChoice] | None, registry: Registry) -> dict[str, dict[str, Any]]:
    """``obstacle_components`` checked: known families, ``{kind, params}`` each, kinds registered, parameters valid."""
    if choices is None:
        return {}
    if not isinstance(choices, Mapping):
        raise UsvlabError(f"obstacle_components must map families to {{'kind': ..., 'params': {{...}}}}, not {choices!r}")
    out: dict[str, dict[str, Any]] = {}
    for family, choice in choices.items():
        if family not in VESSEL_BASES:
            raise UsvlabError(f"obstacle_components: {family!r} is not one of the families {', '.join(VESSEL_BASES)}")
        if isinstance(choice, str):
            choice = {"kind": choice}
        if not isinstance(choice, Mapping) or not isinstance(choice.get("kind"), str) or set(choice) - {"kind", "params"}:
            raise UsvlabError(f"obstacle_components[{family!r}] must be {{'kind': KIND, 'params': {{...}}}}, not {choice!r}")
        kind, params = choice["kind"], dict(choice.get("params") or {})
        try:
            registry.build(VESSEL_BASES[family], kind, params)
        except ValidationError as exc:
            problems = validation_problems(exc, registry.get(family, kind).Params, (family, "params"))
            raise ConfigError("obstacle_components", problems) from None
        out[family] = {"kind": kind, "params": params}
    return out


@dataclass(eq=False)
class _Agent:
    """One vessel of an episode and what the environment keeps of it."""

    name: str
    row: int  # its index in possible_agents: its row of the reward
    vessel: ClosedLoopVessel
    route: Array
    scales: ObservationScales
    mode: str
    guidance_name: str  # the guidance law's name in error messages
    live: bool = True
    collided: bool = False
    grounded: bool = False
    goal: bool = False
    min_distance: float = math.inf
    command: tuple[float, float, float] = (0.0, 0.0, 0.0)  # guidance heading, path angle, cross-track error
    route_length: float = field(init=False)

    def __post_init__(self) -> None:
        self.route_length = max(float(np.sum(np.hypot(*np.diff(self.route, axis=0).T))), 1e-9)

    @property
    def velocity(self) -> Array:
        """NED velocity over ground (m/s); 0 once the agent is done (it stays where it stopped)."""
        return np.array(self.vessel.velocity, dtype=float) if self.live else np.zeros(2)


class ParallelEncounterEnv(ParallelEnv):
    """Every vessel of a scenario an agent steered by course offset and speed (module docstring).

    Parameters
    ----------
    scenario
        A scenario file or template name, a suite folder or manifest, a generator spec, or a :class:`usvlab.Scenario`.
    k
        Obstacle slots of each observation (the ``k`` nearest other vessels).
    observation_mode
        ``"box"`` (flat) or ``"dict"``.
    course_window
        Largest course offset (rad) of the action.
    max_speed
        ``u_max`` (m/s) of every agent; ``None``: 1.5 x each vessel's path speed.
    distance_scale, yaw_rate_scale
        Scales of the observation (m, rad/s).
    reward, reward_params
        The reward component's kind and its parameters (the weights).
    avoidance
        The own ship's policy kind (its modes are the decisions'); ``None``: the scenario's.
    obstacle_components
        ``{family: {kind, params}}`` of the obstacle vessels' ``plant``, ``guidance``, ``avoidance``,
        ``controller``; a family not given: the own ship's (the avoidance: the no-avoidance policy).
    route_length
        Length (m) of the straight route of an obstacle without waypoints.
    possible_obstacles
        The obstacle names episodes may have (default: those of the scenarios, or of the generator's at seed 0).
    render_mode
        ``None`` only (no rendering is offered).
    registry
        Where the components come from; ``None``: the default registry.
    """

    metadata = {"name": "usvlab_encounter_v0", "render_modes": [], "is_parallelizable": True}  # noqa: RUF012 (PettingZoo's)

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
        obstacle_components: Mapping[str, ComponentChoice] | None = None,
        route_length: float = 5000.0,
        possible_obstacles: Sequence[str] | None = None,
        render_mode: str | None = None,
        registry: Registry | None = None,
    ) -> None:
        if render_mode is not None:
            raise UsvlabError(f"render_mode {render_mode!r} is not offered: the parallel environment does not render")
        if observation_mode not in ("box", "dict"):
            raise UsvlabError(f"observation_mode must be 'box' or 'dict', not {observation_mode!r}")
        if isinstance(k, bool) or not isinstance(k, int) or k < 0:
            raise UsvlabError(f"k must be an integer >= 0, not {k!r}")
        if max_speed is not None and not (isinstance(max_speed, int | float) and math.isfinite(max_speed) and max_speed > 0):
            raise UsvlabError(f"max_speed must be a positive number (m/s) or None, not {max_speed!r}")
        if not (isinstance(route_length, int | float) and math.isfinite(route_length) and route_length > 0):
            raise UsvlabError(f"route_length must be a positive number (m), not {route_length!r}")
        self.registry = default_registry() if registry is None else registry
        self.source = _Source(scenario, avoidance, self.registry)
        self.obstacle_components = _check_choices(obstacle_components, self.registry)
        self.k, self.observation_mode, self.render_mode = k, observation_mode, render_mode
        self.course_window, self.max_speed, self.route_length = float(course_window), max_speed, float(route_length)
        self.distance_scale, self.yaw_rate_scale = float(distance_scale), float(yaw_rate_scale)
        self.possible_agents: list[str] = [OWN, *self._obstacle_names(possible_obstacles)]
        self.agents: list[str] = []
        self.reward = make_reward(reward, reward_params, self.registry)
        self.reward.reset(len(self.possible_agents))
        own = spaces.Box(-1.0, 1.0, (OWN_FEATURES,), dtype=np.float32)
        slots = spaces.Box(-1.0, 1.0, (k, OBSTACLE_FEATURES), dtype=np.float32)
        self._observation_spaces: dict[str, spaces.Space[Any]] = {}
        self._action_spaces: dict[str, spaces.Box] = {}
        for agent in self.possible_agents:
            if observation_mode == "dict":
                self._observation_spaces[agent] = spaces.Dict({"own": own, "obstacles": slots})
            else:
                self._observation_spaces[agent] = spaces.Box(-1.0, 1.0, (OWN_FEATURES + k * OBSTACLE_FEATURES,), dtype=np.float32)
            self._action_spaces[agent] = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self._np_random: np.random.Generator | None = None
        self.scenario: Scenario | None = None
        self._vessels: list[_Agent] = []
        self._environment: Environment | None = None
        self._edges: Array | None = None
        self._k, self.time, self._over = 0, 0.0, True

    def _obstacle_names(self, given: Sequence[str] | None) -> list[str]:
        """The obstacle agents: ``given``, or the names in the source's scenarios (the generator's at seed 0)."""
        if given is not None:
            names = [str(n) for n in given]
            if len(set(names)) != len(names) or OWN in names:
                raise UsvlabError(f"possible_obstacles must be distinct names other than {OWN!r}, not {names!r}")
            return names
        scenarios = self.source.fixed or [self.source.draw(np.random.default_rng(0), 0)]
        out: dict[str, None] = {}
        for sc in scenarios:
            out.update(dict.fromkeys(o.name for o in sc.obstacles))
        if OWN in out:
            raise UsvlabError(f"an obstacle is named {OWN!r}, the own ship's agent: rename it")
        return list(out)

    # -- the spaces --------------------------------------------------------------------------
    def _known(self, agent: str) -> str:
        if agent not in self._action_spaces:
            raise UsvlabError(f"unknown agent {agent!r}: the agents are {', '.join(map(repr, self.possible_agents))}")
        return agent

    def observation_space(self, agent: str) -> spaces.Space[Any]:
        """The observation space of ``agent`` (the same object at every call, as PettingZoo asks)."""
        return self._observation_spaces[self._known(agent)]

    def action_space(self, agent: str) -> spaces.Space[Any]:
        """The action space of ``agent``: ``Box(-1, 1, (2,))`` (the same object at every call)."""
        return self._action_spaces[self._known(agent)]

    @property
    def np_random(self) -> np.random.Generator:
        """The generator the episodes' seeds are drawn from (seeded by ``reset(seed=...)``)."""
        if self._np_random is None:
            self._np_random, _ = seeding.np_random()
        return self._np_random

    def vessel(self, agent: str) -> ClosedLoopVessel:
        """The closed-loop vessel of ``agent`` in the present episode (its state, components, last decision)."""
        for a in self._vessels:
            if a.name == agent:
                return a.vessel
        raise UsvlabError(f"agent {agent!r} is not in the present episode (agents: {', '.join(a.name for a in self._vessels)})")

    # -- episodes ----------------------------------------------------------------------------
    def reset(self, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict[str, Any], dict[str, Any]]:
        """Start an episode: every vessel of the drawn scenario an agent; the same ``seed`` gives the same episode."""
        if seed is not None:
            self._np_random, _ = seeding.np_random(seed)
        episode_seed = int(self.np_random.integers(0, MAX_SEED))
        sc = self.source.draw(self.np_random, episode_seed)
        unknown = [o.name for o in sc.obstacles if o.name not in self.possible_agents]
        if unknown:
            raise UsvlabError(
                f"scenario {sc.name!r} has obstacles {unknown} that are not among the possible agents "
                f"{self.possible_agents}: give possible_obstacles=[...] with every name the episodes may have"
            )
        self._over, self.agents = True, []  # until the episode is built
        self.scenario = sc.with_changes({"seed": episode_seed}, registry=self.registry) if sc.seed != episode_seed else sc
        self._build(self.scenario, episode_seed)
        self.agents = [a.name for a in self._vessels]
        self._k, self.time, self._over = 0, 0.0, False
        self.reward.start(
            [a.row for a in self._vessels],
            [RewardEpisode(a.route, float(sc.d_min), float(sc.dt), a.scales.u_max, self.yaw_rate_scale) for a in self._vessels],
        )
        self._contacts()
        self._commands()
        observations = self._observations(self._vessels)
        return observations, {a.name: self._info(a, None) for a in self._vessels}

    def _build(self, sc: Scenario, seed: int) -> None:
        """The episode's vessels: the obstacles from the run's vessel factory (their seeds drawn first, as reactive
        traffic's are), then the own ship; the disturbances and the land."""
        rng = np.random.default_rng(seed)
        env = environment_of(sc, self.registry, seed)
        chart = chart_of(sc)
        self._environment = None if env.calm else env
        self._edges = chart.edges if len(chart) else None
        make_vessel = vessel_factory(self.registry, run_settings(sc), env, chart)
        components: dict[str, Any] = {f: sc.component(f).model_dump() for f in ("plant", "guidance", "controller")}
        components["avoidance"] = {"kind": NO_AVOIDANCE, "params": {}}
        components.update(self.obstacle_components)
        row = {name: i for i, name in enumerate(self.possible_agents)}
        obstacles = []
        for state in sc.obstacle_states():
            start = np.asarray(state.position, dtype=float)
            heading = np.array([math.cos(state.heading), math.sin(state.heading)])
            route = state.waypoints if state.waypoints is not None else np.array([start, start + self.route_length * heading])
            speed = state.speed if state.speed > 0 else 1.0
            vessel = make_vessel(state, route, speed, components, int(rng.integers(2**63)))
            assert isinstance(vessel, ClosedLoopVessel)  # the factory of usvlab.sim.vessel builds these
            obstacles.append(self._agent(state.name, row[state.name], vessel, route, speed, f"traffic {state.name} guidance"))
        own = sc.own_ship
        vessel = own_vessel(sc, self.registry, rng, env, chart)
        route = np.asarray(own.waypoints, dtype=float)
        self._vessels = [self._agent(OWN, 0, vessel, route, float(own.cruise_speed or own.speed), "guidance"), *obstacles]

    def _agent(self, name: str, row: int, vessel: ClosedLoopVessel, route: Array, speed: float, guidance: str) -> _Agent:
        u_max = float(self.max_speed or SPEED_FACTOR * speed)
        scales = ObservationScales(self.k, u_max, self.course_window, self.distance_scale, self.yaw_rate_scale)
        policy = vessel.avoidance
        modes, passive = tuple(policy.modes), type(policy).passive_modes
        mode = next((m for m in modes if m not in passive), modes[0])
        return _Agent(name, row, vessel, np.asarray(route, dtype=float), scales, mode, guidance)

    def step(
        self, actions: Mapping[str, Any]
    ) -> tuple[dict[str, Any], dict[str, float], dict[str, bool], dict[str, bool], dict[str, Any]]:
        """One sample: every live agent's action as its vessel's decision, all vessels advance, the rewards."""
        if self._over or not self.agents:
            raise UsvlabError("the episode is over (or has not started): call reset()")
        acting = [a for a in self._vessels if a.live]
        decisions = self._decisions(actions, acting)
        sc = self.scenario
        assert sc is not None
        t, dt = self.time, sc.dt
        before = {a.name: (np.array(a.vessel.eta), np.array(a.vessel.nu)) for a in acting}
        try:
            self._advance(t, acting, decisions)
        except SimulationError:
            self._over, self.agents = True, []
            raise
        self._k += 1
        self.time = round(self._k * dt, 9)
        self._contacts()
        self._grounding(acting)
        for a in acting:
            a.goal = bool(a.vessel.guidance.finished)
        psi_p = {a.name: a.command[1] for a in acting}  # the active leg's bearing the step was made along
        self._commands()
        terms = self._rewards(acting, before, psi_p)
        truncate = self._k >= sc.n_steps
        terminated = {a.name: a.collided or a.grounded or a.goal for a in acting}
        truncated = {a.name: truncate and not terminated[a.name] for a in acting}
        rewards = {a.name: math.fsum(terms[a.name].values()) for a in acting}
        observations = self._observations(acting)
        infos = {a.name: self._info(a, terms[a.name]) for a in acting}
        for a in acting:
            if terminated[a.name] or truncated[a.name]:
                a.live = False
        self.agents = [a.name for a in self._vessels if a.live]
        self._over = not self.agents
        return observations, rewards, terminated, truncated, infos

    def _decisions(self, actions: Mapping[str, Any], acting: list[_Agent]) -> list[AvoidanceDecision]:
        """Every live agent's action checked and turned into its decision (a bad one names the agent; nothing moves)."""
        if not isinstance(actions, Mapping):
            raise UsvlabError(f"step() takes a dict of actions by agent, not {type(actions).__name__}")
        for name in actions:
            if name not in self._action_spaces:
                raise UsvlabError(f"action for an unknown agent {name!r}: the agents are {', '.join(map(repr, self.agents))}")
        out = []
        for a in acting:
            if a.name not in actions:
                raise UsvlabError(f"no action for agent {a.name!r}: every live agent ({', '.join(self.agents)}) needs one")
            try:
                action = np.asarray(actions[a.name], dtype=float)
            except (TypeError, ValueError):
                raise UsvlabError(f"the action of agent {a.name!r} is not an array of numbers: {actions[a.name]!r}") from None
            if action.shape != (2,):
                raise UsvlabError(f"the action of agent {a.name!r} has shape {action.shape}, expected (2,)")
            if not np.isfinite(action).all():
                raise UsvlabError(f"the action of agent {a.name!r} is not finite: {action.tolist()}")
            speed, heading = decision_of(a.scales, action, a.command[0])
            out.append(AvoidanceDecision(speed=speed, heading=heading, mode=a.mode))
        return out

    def _advance(self, t: float, acting: list[_Agent], decisions: list[AvoidanceDecision]) -> None:
        """All live vessels decide on the states at ``t``, then all advance to ``t + dt``, then the disturbances."""
        seen = {a.name: self._others(a) for a in acting}
        for a, decision in zip(acting, decisions, strict=True):
            a.vessel.decide(t, seen[a.name], decision)
        for a in acting:
            a.vessel.advance(t)
        env = self._environment
        if env is not None:
            assert self.scenario is not None
            call("disturbance", t, env.advance, t, self.scenario.dt)

    # -- what the vessels see and touch ------------------------------------------------------
    def _others(self, agent: _Agent) -> Obstacles:
        """The other vessels of the episode as ``agent`` sees them (one that is done: where it stopped, at rest)."""
        others = [a for a in self._vessels if a is not agent]
        return Obstacles(
            tuple(a.name for a in others),
            np.array([a.vessel.eta[:2] for a in others], dtype=float).reshape(-1, 2),
            np.array([a.velocity for a in others], dtype=float).reshape(-1, 2),
            np.array([a.vessel.length for a in others], dtype=float),
        )

    def _contacts(self) -> None:
        """Every live agent's nearest distance so far, and its collisions (with any other vessel, done or not)."""
        pos = np.array([a.vessel.eta[:2] for a in self._vessels], dtype=float)
        length = np.array([a.vessel.length for a in self._vessels], dtype=float)
        d = np.hypot(*(pos[:, None, :] - pos[None, :, :]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        touch = d < 0.5 * (length[:, None] + length[None, :])
        for i, a in enumerate(self._vessels):
            if a.live:
                a.min_distance = min(a.min_distance, float(d[i].min(initial=math.inf)))
                a.collided = a.collided or bool(touch[i].any())

    def _grounding(self, acting: list[_Agent]) -> None:
        """The agents whose hull touches land (within half a length of a static obstacle's edge)."""
        if self._edges is None:
            return
        for a in acting:
            eta = a.vessel.eta
            a.grounded = a.grounded or point_distance(float(eta[0]), float(eta[1]), self._edges) < 0.5 * a.vessel.length

    def _commands(self) -> None:
        """Every live agent's guidance command at the present state: heading, path angle (its heading if none), e."""
        for a in self._vessels:
            if a.live:
                v = a.vessel
                cmd = call(a.guidance_name, self.time, v.guidance.guide, self.time, v.eta[None, :], v.nu[None, :])
                heading = float(cmd.heading[0])
                a.command = (
                    heading,
                    heading if cmd.path_angle is None else float(cmd.path_angle[0]),
                    float(cmd.cross_track_error[0]),
                )

    def _observations(self, agents: list[_Agent]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for a in agents:
            _, psi_p, e = a.command
            own32, slots32 = observe(a.scales, a.vessel.eta, a.vessel.nu, psi_p, e, a.route[-1], self._others(a))
            out[a.name] = (
                {"own": own32, "obstacles": slots32}
                if self.observation_mode == "dict"
                else np.concatenate([own32, slots32.reshape(-1)])
            )
        return out

    # -- rewards and infos -------------------------------------------------------------------
    def _rewards(
        self, acting: list[_Agent], before: dict[str, tuple[Array, Array]], psi_p: dict[str, float]
    ) -> dict[str, dict[str, float]]:
        """The reward's terms of every acting agent: one row per possible agent, the other vessels its obstacles."""
        sc = self.scenario
        assert sc is not None
        n = len(self.possible_agents)
        by_row = {a.row: a for a in self._vessels}
        eta, nu, eta0, nu0 = (np.zeros((n, 3)) for _ in range(4))
        velocity, position, length = np.zeros((n, 2)), np.zeros((n, 2)), np.zeros(n)
        in_episode = np.zeros(n, dtype=bool)
        for a in self._vessels:
            eta[a.row], nu[a.row], velocity[a.row] = a.vessel.eta, a.vessel.nu, a.velocity
            position[a.row], length[a.row], in_episode[a.row] = a.vessel.eta[:2], a.vessel.length, True
        eta0[:], nu0[:] = eta, nu
        progress, cross_track = np.zeros(n), np.zeros(n)
        rows = np.zeros(n, dtype=bool)
        collided, grounded, goal = (np.zeros(n, dtype=bool) for _ in range(3))
        for a in acting:
            i = a.row
            eta0[i], nu0[i] = before[a.name]
            moved = eta[i, :2] - eta0[i, :2]
            progress[i] = (moved[0] * math.cos(psi_p[a.name]) + moved[1] * math.sin(psi_p[a.name])) / a.route_length
            cross_track[i] = a.command[2]
            rows[i], collided[i], grounded[i], goal[i] = True, a.collided, a.grounded, a.goal
        slot = np.array([[j for j in range(n) if j != i] for i in range(n)], dtype=int).reshape(n, n - 1)
        step = RewardStep(
            dt=sc.dt,
            eta=eta,
            nu=nu,
            eta_before=eta0,
            nu_before=nu0,
            velocity=velocity,
            progress=progress,
            cross_track=cross_track,
            obstacle_position=position[slot],
            obstacle_velocity=velocity[slot],
            present=rows[:, None] & in_episode[slot],
            contact=0.5 * (length[:, None] + length[slot]),
            d_min=np.full(n, float(sc.d_min)),
            collided=collided,
            grounded=grounded,
            goal=goal,
        )
        terms = self.reward.terms(step)
        return {by_row[i].name: {t: float(v[i]) for t, v in terms.items()} for i in range(n) if rows[i]}

    def _info(self, a: _Agent, terms: dict[str, float] | None) -> dict[str, Any]:
        assert self.scenario is not None
        info: dict[str, Any] = {
            "time": self.time,
            "min_distance": a.min_distance,
            "collision": a.collided,
            "grounded": a.grounded,
            "goal_reached": a.goal,
            "mode": a.mode,
            "scenario": self.scenario.name,
        }
        if terms is not None:
            info["reward_terms"] = dict(terms)
        return info

    def render(self) -> None:
        """Not offered: ``None``."""
        return None

    def close(self) -> None:
        """Nothing to release."""
