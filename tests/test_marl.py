"""The PettingZoo environment usvlab.marl.parallel_env (usvlab.app.marl): API, agents, episodes, the reward, bad input."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

pettingzoo = pytest.importorskip("pettingzoo", reason="pettingzoo is not installed (pip install 'usvlab[rl]')")

from pettingzoo.test import parallel_api_test  # noqa: E402

import usvlab  # noqa: E402
import usvlab.marl  # noqa: E402
from usvlab.app import gym as usvgym  # noqa: E402
from usvlab.app import marl  # noqa: E402
from usvlab.contract.defaults import NO_AVOIDANCE  # noqa: E402
from usvlab.sim.config import load_scenario, resolve_scenario  # noqa: E402
from usvlab.sim.simulation import Simulation  # noqa: E402
from usvlab.sim.templates import template_path  # noqa: E402


def _template(name: str, **changes):
    sc = load_scenario(template_path(name))
    return sc.with_changes(changes) if changes else sc


def _edited(name: str, edit) -> usvlab.Scenario:
    """Template ``name`` as a mapping changed in place by ``edit``."""
    data = load_scenario(template_path(name)).model_dump(mode="json")
    edit(data)
    return resolve_scenario(data)


def _cruise(env, agent: str, offset: float = 0.0) -> np.ndarray:
    """The action holding ``agent``'s path speed, ``offset`` its course offset (of the window)."""
    vessel = env.unwrapped._vessels[[a.name for a in env.unwrapped._vessels].index(agent)]
    return np.array([offset, 2.0 * (vessel.scales.u_max / 1.5) / vessel.scales.u_max - 1.0])


def _run(env, actions, limit: int = 5000, first: bool = False):
    """Step with ``actions(env)`` until every agent is done (``first``: until one is); the last step's returns and the count."""
    steps, last, n = 0, None, len(env.agents)
    while env.agents and steps < limit and not (first and len(env.agents) < n):
        act = actions(env)
        last = env.step({a: act[a] for a in env.agents if a in act})
        steps += 1
    return last, steps


@pytest.mark.parametrize(
    "scenario, mode",
    [
        ("paper/head_on", "box"),
        ("paper/multi_vessel", "dict"),
        ("canonical/head_on__give_way_225__give_way_315", "box"),
        (_template("paper/head_on", duration=2.0), "box"),  # every agent truncated within the cycles
        ({"generate": "colreg", "params": {"targets": [2, 3]}}, "dict"),  # two or three targets an episode
    ],
)
def test_pettingzoos_parallel_api_test_passes(scenario, mode):
    env = usvlab.marl.parallel_env(scenario=scenario, observation_mode=mode, k=2)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the API test's complaints are warnings
        parallel_api_test(env, num_cycles=40)
    obs, infos = env.reset(seed=0)
    assert set(obs) == set(infos) == set(env.agents) and env.agents[0] == "own" and set(env.agents) <= set(env.possible_agents)
    for agent in env.agents:
        assert env.observation_space(agent).contains(obs[agent])
        assert env.action_space(agent).shape == (2,)


def test_usvlab_marl_re_exports_the_environment():
    assert usvlab.marl.parallel_env is marl.parallel_env and usvlab.marl.ParallelEncounterEnv is marl.ParallelEncounterEnv
    env = usvlab.marl.parallel_env(scenario="paper/multi_vessel")
    assert isinstance(env, pettingzoo.ParallelEnv)
    assert env.possible_agents == ["own", "OV1", "OV2"] and env.agents == []
    env.reset(seed=0)
    assert env.agents == ["own", "OV1", "OV2"] and env.num_agents == env.max_num_agents == 3
    assert env.observation_space("OV1").shape == (6 + 4 * 6,)
    generated = marl.ParallelEncounterEnv({"generate": "colreg", "params": {}})
    assert generated.possible_agents == ["own", "T1"]


def test_each_vessel_is_a_closed_loop_vessel_of_the_run_factory():
    env = marl.parallel_env("paper/head_on", obstacle_components={"avoidance": {"kind": "pvo"}})
    _, infos = env.reset(seed=0)
    own, ov = env.vessel("own"), env.vessel("OV")
    assert own.avoidance.kind == NO_AVOIDANCE and infos["own"]["mode"] == "path_following"
    assert (ov.plant.kind, ov.guidance.kind, ov.controller.kind) == (own.plant.kind, own.guidance.kind, own.controller.kind)
    assert ov.guidance.params == own.guidance.params  # the own ship's lookahead, not the kind's default
    assert ov.avoidance.kind == "pvo" and infos["OV"]["mode"] not in type(ov.avoidance).passive_modes
    assert marl.parallel_env("paper/head_on").reset(seed=0)[1]["OV"]["mode"] == "path_following"


def test_guidance_passed_through_by_every_agent_is_reactive_traffic_without_avoidance():
    """Every agent holding its guidance's heading and path speed = the engine running reactive traffic of the same
    vessels, in the same (random) current drawn from the episode's seed."""
    current = {"kind": "current", "params": {"speed": 0.5, "direction": 1.0, "variation": {"speed_std": 0.3, "time_constant": 5}}}
    sc = _edited("paper/multi_vessel", lambda data: data["components"].update(disturbances=[current]))
    stack = {f: sc.component(f).model_dump() for f in ("plant", "guidance", "controller")}
    reactive = sc.with_component("traffic", "reactive", {**stack, "avoidance": {"kind": "none", "params": {}}})
    sim = Simulation(reactive.with_component("avoidance", "none"))
    env = marl.parallel_env(sc)
    env.reset(seed=3)
    sim.reset(env.scenario.seed)  # the episode's seed
    for _ in range(150):
        env.step({a: _cruise(env, a) for a in env.agents})
        sim.step()
    assert np.allclose(env.vessel("own").eta, sim.own_state[0], rtol=0.0, atol=1e-9)  # (bit for bit here)
    for j, name in enumerate(("OV1", "OV2")):
        assert np.allclose(env.vessel(name).eta[:2], sim.obstacles.position[j], rtol=0.0, atol=1e-9)
    assert np.linalg.norm(env.vessel("OV1").eta[:2] - np.array([130.0, 20.0])) > 40.0  # it did move
    other = marl.parallel_env(sc)
    other.reset(seed=4)  # another seed, another current
    for _ in range(150):
        other.step({a: _cruise(other, a) for a in other.agents})
    assert not np.allclose(other.vessel("own").eta, env.vessel("own").eta, atol=1e-3)


def test_the_agents_observations_are_the_single_agent_environments():
    env = marl.parallel_env("paper/head_on", k=2)
    obs, _ = env.reset(seed=0)
    single, _ = usvgym.EncounterEnv("paper/head_on", k=2).reset(seed=0)
    assert np.allclose(obs["own"], single, atol=1e-6)  # the obstacle at t = 0 is where the traffic model puts it
    ov = obs["OV"]
    assert ov[0] == pytest.approx(3.0 / 4.5)  # its surge over its own u_max (1.5 x 3 m/s)
    assert ov[5] == 1.0  # its straight route's end, 5000 m away, clipped
    assert ov[6] == pytest.approx(0.2) and abs(ov[7]) < 1e-6  # the own ship 200 m dead ahead of it
    assert ov[8] == pytest.approx(-7.0 / (2 * 4.5), abs=1e-4)  # closing at 3 + 4 m/s, over its 2 u_max
    assert ov[11] == 1.0 and ov[12:].tolist() == [0.0] * 6


def _rollout(env, seed: int, n: int = 60) -> list[dict]:
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [obs]
    for _ in range(n):
        if not env.agents:
            break
        obs, *_ = env.step({a: rng.uniform(-1, 1, 2) for a in env.agents})
        out.append(obs)
    return out


def _same(a: list[dict], b: list[dict]) -> bool:
    return len(a) == len(b) and all(x.keys() == y.keys() and all(np.array_equal(x[k], y[k]) for k in x) for x, y in zip(a, b))


def test_the_same_seed_and_actions_give_the_same_episode():
    env = marl.parallel_env("paper/multi_vessel")
    a, b, c = _rollout(env, 3), _rollout(env, 3), _rollout(env, 4)
    assert len(a) == 61 and _same(a, b) and not _same(a, c)
    gen = marl.parallel_env({"generate": "colreg", "params": {}}, k=1)
    first = [gen.reset(seed=s)[0]["own"] for s in (1, 1, 2)]
    assert np.array_equal(first[0], first[1]) and not np.array_equal(first[0], first[2])


def test_keeping_course_head_on_ends_in_a_collision_of_both():
    env = marl.parallel_env("paper/head_on")
    env.reset(seed=0)
    (obs, rewards, terminated, truncated, infos), steps = _run(env, lambda e: {a: _cruise(e, a) for a in e.agents})
    assert terminated == {"own": True, "OV": True} and truncated == {"own": False, "OV": False}
    assert 200 < steps < 320 and env.agents == [] and set(obs) == {"own", "OV"}  # closing 200 m at 7 m/s: about 27 s
    penalty = env.reward.params.collision
    for agent in ("own", "OV"):
        info = infos[agent]
        assert info["collision"] and not info["goal_reached"] and info["min_distance"] < 8.0
        assert info["reward_terms"]["collision"] == -penalty and rewards[agent] < -penalty + 0.5
        assert math.isclose(rewards[agent], math.fsum(info["reward_terms"].values()))
    with pytest.raises(usvlab.UsvlabError, match="call reset"):
        env.step({})


def test_the_own_ship_turning_away_avoids_the_obstacle():
    env = marl.parallel_env(_template("paper/head_on", duration=40.0))
    env.reset(seed=0)
    act = lambda e: {"own": _cruise(e, "own", offset=0.5), "OV": _cruise(e, "OV")}  # noqa: E731 (45 deg to starboard)
    (_, rewards, terminated, truncated, infos), steps = _run(env, act)
    assert steps == 400 and truncated == {"own": True, "OV": True} and terminated == {"own": False, "OV": False}
    for agent in ("own", "OV"):
        assert not infos[agent]["collision"] and infos[agent]["min_distance"] > 20.0 and infos[agent]["time"] == 40.0
        assert infos[agent]["reward_terms"]["collision"] == 0.0 and rewards[agent] > -1.0


def test_an_agent_that_is_done_leaves_the_agents_and_stays_where_it_stopped():
    def far(data):  # the obstacle 1 km east of the own ship's route, running north with it
        data["obstacles"][0].update(position=[-100.0, 1100.0], heading=0.0)

    env = marl.parallel_env(_edited("paper/head_on", far))
    env.reset(seed=0)
    (_, _, terminated, _, infos), steps = _run(env, lambda e: {a: _cruise(e, a) for a in e.agents}, limit=900, first=True)
    assert env.agents == ["OV"] and terminated == {"own": True, "OV": False}  # the own ship's last step
    assert 450 < steps < 700  # 200 m at 4 m/s, less the acceptance radius
    assert infos["own"]["goal_reached"] and not infos["OV"]["goal_reached"]
    stopped = np.array(env.vessel("own").eta)
    ov_start = np.array(env.vessel("OV").eta)
    for _ in range(5):  # an action for the agent that is done is ignored
        obs, rewards, terminated, truncated, infos = env.step({"own": np.array([1.0, 1.0]), "OV": _cruise(env, "OV")})
    assert set(obs) == set(rewards) == set(terminated) == set(truncated) == set(infos) == {"OV"}
    assert np.array_equal(env.vessel("own").eta, stopped) and not np.array_equal(env.vessel("OV").eta, ov_start)
    slot = obs["OV"][6:12]  # the own ship as the obstacle sees it: at rest, so closing at minus its own velocity
    u_ov = env.vessel("OV").nu[0]
    assert slot[5] == 1.0 and slot[2] == pytest.approx(-u_ov / (2 * 4.5), abs=1e-3)


def test_grounding_on_land_ends_that_agents_episode_only():
    def near(data):  # the own ship 70 m short of the island's south shore (north 20 m)
        data["own_ship"].update(position=[-50.0, 0.0], waypoints=[[-50.0, 0.0], [800.0, 0.0]])

    env = marl.parallel_env(_edited("world/island_on_route", near))
    env.reset(seed=0)
    (_, rewards, terminated, _, infos), steps = _run(env, lambda e: {a: _cruise(e, a) for a in e.agents}, limit=300, first=True)
    assert terminated == {"own": True, "OV": False} and env.agents == ["OV"] and 100 < steps < 300
    assert infos["own"]["grounded"] and infos["own"]["reward_terms"]["grounding"] == -env.reward.params.grounding
    assert not infos["OV"]["grounded"] and infos["OV"]["reward_terms"]["grounding"] == 0.0
    assert rewards["own"] < -env.reward.params.grounding + 0.5


def test_bad_input_is_a_clear_usvlab_error():
    with pytest.raises(usvlab.UsvlabError):
        marl.parallel_env("paper/no_such_template")
    with pytest.raises(usvlab.UsvlabError, match="k must be"):
        marl.parallel_env("paper/head_on", k=-1)
    with pytest.raises(usvlab.UsvlabError, match="observation_mode"):
        marl.parallel_env("paper/head_on", observation_mode="list")
    with pytest.raises(usvlab.UsvlabError, match="not offered"):
        marl.parallel_env("paper/head_on", render_mode="human")
    with pytest.raises(usvlab.UsvlabError, match="'sensor' is not one of the families"):
        marl.parallel_env("paper/head_on", obstacle_components={"sensor": {"kind": "x"}})
    with pytest.raises(usvlab.UsvlabError, match="lookahead"):
        marl.parallel_env("paper/head_on", obstacle_components={"guidance": {"kind": "los", "params": {"lookahead": -1}}})
    few = marl.parallel_env({"generate": "colreg", "params": {"targets": [3, 3]}}, possible_obstacles=["T1"])
    with pytest.raises(usvlab.UsvlabError, match=r"obstacles \['T2', 'T3'\] that are not among the possible agents"):
        few.reset(seed=0)
    env = marl.parallel_env("paper/head_on")
    with pytest.raises(usvlab.UsvlabError, match="reset"):
        env.step({"own": [0, 0], "OV": [0, 0]})
    with pytest.raises(usvlab.UsvlabError, match="unknown agent 'OV9'"):
        env.observation_space("OV9")
    env.reset(seed=0)
    before = np.array(env.vessel("own").eta)
    for actions, message in [
        ({"own": [0.0, 0.0], "OV": [0.0, 0.0, 0.0]}, r"agent 'OV' has shape \(3,\)"),
        ({"own": [0.0, math.nan], "OV": [0.0, 0.0]}, "agent 'own' is not finite"),
        ({"own": [0.0, 0.0]}, "no action for agent 'OV'"),
        ({"own": "fast", "OV": [0.0, 0.0]}, "agent 'own' is not an array of numbers"),
        ({"own": [0.0, 0.0], "OV": [0.0, 0.0], "OV2": [0.0, 0.0]}, "unknown agent 'OV2'"),
    ]:
        with pytest.raises(usvlab.UsvlabError, match=message):
            env.step(actions)
    assert np.array_equal(env.vessel("own").eta, before) and env.time == 0.0  # nothing moved
    env.step({"own": [0.0, 0.0], "OV": [0.0, 0.0]})
    assert env.time == pytest.approx(0.1)


def _spy(env) -> list:
    """The reward steps ``env`` scores, appended as they come."""
    seen, terms = [], env.reward.terms

    def spy(step):
        seen.append(step)
        return terms(step)

    env.reward.terms = spy
    return seen


def test_the_reward_rows_are_the_possible_agents_with_the_others_as_obstacles():
    suite = marl.parallel_env(str(template_path("paper/head_on").parent))  # the paper's four scenarios
    assert suite.possible_agents == ["own", "OV", "OV1", "OV2"]
    seed = next(s for s in range(20) if suite.reset(seed=s)[1]["own"]["scenario"] != "multi_vessel")
    suite.reset(seed=seed)
    assert suite.agents == ["own", "OV"]
    steps = _spy(suite)
    suite.step({"own": [0.0, 0.0], "OV": [0.0, 0.0]})
    (step,) = steps
    assert step.n == 4 and step.present.shape == (4, 3)  # row i's slots: the other possible agents in order
    assert step.present.tolist() == [[True, False, False], [True, False, False], [False] * 3, [False] * 3]
    assert np.array_equal(step.obstacle_position[0, 0], suite.vessel("OV").eta[:2])
    assert np.array_equal(step.obstacle_position[1, 0], suite.vessel("own").eta[:2])
    assert step.contact[0, 0] == pytest.approx(8.0)  # the half lengths of two 8 m hulls

    def far(data):
        data["obstacles"][0].update(position=[-100.0, 1100.0], heading=0.0)

    env = marl.parallel_env(_edited("paper/head_on", far))
    env.reset(seed=0)
    _run(env, lambda e: {a: _cruise(e, a) for a in e.agents}, limit=900, first=True)
    steps = _spy(env)
    _, rewards, *_ = env.step({"OV": _cruise(env, "OV")})
    (step,) = steps
    assert set(rewards) == {"OV"}
    assert step.present.tolist() == [[False], [True]]  # the own ship's row is done; it stays the obstacle's obstacle
    assert step.velocity[0].tolist() == [0.0, 0.0] and step.obstacle_velocity[1, 0].tolist() == [0.0, 0.0]
