"""The Gymnasium environment usvlab/Encounter-v0 (usvlab.app.gym): API conformance, registration, determinism, episodes."""

from __future__ import annotations

import math
from importlib.metadata import entry_points

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium", reason="gymnasium is not installed (pip install 'usvlab[rl]')")

from gymnasium.utils.env_checker import check_env  # noqa: E402

from usvlab.app import gym as usvgym  # noqa: E402
from usvlab.sim.config import load_scenario, resolve_scenario  # noqa: E402
from usvlab.sim.templates import template_path  # noqa: E402


def _free():
    """The head-on template without its obstacle."""
    return load_scenario(template_path("paper/head_on")).with_changes({"obstacles": []})


def _cruise_action(env) -> np.ndarray:
    u = env.unwrapped
    return np.array([0.0, 2.0 * 4.0 / u.u_max - 1.0], dtype=np.float32)  # head_on's cruise speed is 4 m/s


def test_the_environment_passes_gymnasiums_checker():
    for mode in ("box", "dict"):
        env = usvgym.EncounterEnv("paper/head_on", observation_mode=mode, k=2)
        check_env(env)
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)


def test_the_entry_point_registers_the_id_gymnasium_makes():
    (ep,) = [e for e in entry_points(group="gymnasium.envs") if e.name == "usvlab"]
    gymnasium.registry.pop(usvgym.ENV_ID, None)
    with pytest.raises(gymnasium.error.Error):
        gymnasium.make(usvgym.ENV_ID)
    ep.load()()
    env = gymnasium.make(usvgym.ENV_ID, scenario="paper/head_on")
    assert isinstance(env.unwrapped, usvgym.EncounterEnv)
    assert gymnasium.make(f"usvlab.app.gym:{usvgym.ENV_ID}").spec.id == usvgym.ENV_ID


def _rollout(env, seed: int, n: int = 50) -> list[np.ndarray]:
    obs, _ = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [obs]
    for _ in range(n):
        obs, _, te, tr, _ = env.step(env.action_space.sample())
        out.append(obs)
        if te or tr:
            break
    return out


def test_the_same_seed_gives_the_same_episode():
    env = gymnasium.make(usvgym.ENV_ID, scenario="paper/crossing")
    a, b, c = _rollout(env, 3), _rollout(env, 3), _rollout(env, 4)
    assert len(a) == 51 and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=True))


def test_a_generator_spec_draws_the_scenario_from_the_reset_seed():
    env = usvgym.EncounterEnv({"generate": "colreg", "params": {}}, k=3)
    first = [env.reset(seed=s) for s in (1, 1, 2)]
    assert first[0][1]["scenario"] == first[1][1]["scenario"] and np.array_equal(first[0][0], first[1][0])
    assert not np.array_equal(first[0][0], first[2][0])  # another seed, another encounter
    assert len({env.reset(seed=s)[1]["scenario"] for s in range(6)}) > 1


def test_path_following_at_the_cruise_speed_reaches_the_goal():
    env = usvgym.EncounterEnv(_free())
    obs, info = env.reset(seed=0)
    assert obs[6:].tolist() == [0.0] * 24 and info["min_distance"] == math.inf  # every slot absent
    total, a = 0.0, _cruise_action(env)
    for _ in range(2000):
        obs, r, terminated, truncated, info = env.step(a)
        total += r
        if terminated or truncated:
            break
    assert terminated and not truncated and info["goal_reached"] and not info["collision"]
    assert 0.8 < total < 1.2  # the route's length made good, no penalty
    assert info["mode"] == "path_following"


def test_a_collision_course_ends_with_the_collision_penalty():
    env = usvgym.EncounterEnv("paper/head_on")
    env.reset(seed=0)
    a = _cruise_action(env)
    while True:
        _, r, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            break
    assert terminated and info["collision"] and not info["goal_reached"]
    collision = env.reward.params.collision
    assert info["reward_terms"]["collision"] == -collision
    assert r < -collision + 0.5
    assert math.isclose(r, math.fsum(info["reward_terms"].values()))
    assert info["min_distance"] < 8.0


def test_the_observation_sees_the_obstacle_ahead_in_the_body_frame():
    east = load_scenario(template_path("paper/head_on")).model_dump(mode="json")  # the head-on turned to run east
    east["own_ship"].update(position=[0.0, 0.0], heading=math.pi / 2, waypoints=[[0.0, 0.0], [0.0, 200.0]])
    east["obstacles"][0].update(position=[0.0, 200.0], heading=-math.pi / 2)
    env = usvgym.EncounterEnv(resolve_scenario(east), observation_mode="dict", k=2)
    obs, _ = env.reset(seed=0)
    slot, empty = obs["obstacles"]
    assert slot[0] == pytest.approx(200.0 / env.distance_scale) and abs(slot[1]) < 1e-6  # 200 m dead ahead
    assert slot[2] == pytest.approx(-7.0 / (2 * env.u_max), abs=1e-3)  # closing at 4 + 3 m/s
    assert slot[5] == 1.0 and empty.tolist() == [0.0] * 6


def test_rgb_array_rendering_draws_the_chart():
    env = usvgym.EncounterEnv("paper/head_on", render_mode="rgb_array")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert (frame < 250).any()  # something is drawn
    with pytest.raises(Exception, match="not offered"):
        usvgym.EncounterEnv("paper/head_on", render_mode="ansi")


def test_human_rendering_draws_the_chart_in_a_window_at_every_step(monkeypatch):
    import matplotlib

    matplotlib.use("Agg")  # no screen here: the window is a figure that is drawn, not shown
    import matplotlib.pyplot as plt

    monkeypatch.setitem(usvgym.EncounterEnv.metadata, "render_fps", 1000)
    env = usvgym.EncounterEnv("paper/head_on", render_mode="human")
    env.reset(seed=0)
    window = env._window
    assert window is not None and plt.fignum_exists(window.number)
    assert not window.axes[0].lines  # nothing to draw before the first step
    env.step(env.action_space.sample())
    env.step(env.action_space.sample())
    assert env._window is window and window.axes[0].lines  # the chart, redrawn in the same window
    assert env.render() is None
    env.close()
    assert not plt.fignum_exists(window.number)


def test_a_vector_of_three_environments_steps():
    envs = gymnasium.vector.SyncVectorEnv([lambda: gymnasium.make(usvgym.ENV_ID, scenario="paper/head_on") for _ in range(3)])
    obs, _ = envs.reset(seed=7)
    assert obs.shape == (3, 30)
    for _ in range(5):
        obs, rewards, te, tr, _ = envs.step(envs.action_space.sample())
    assert obs.shape == (3, 30) and rewards.shape == te.shape == tr.shape == (3,) and np.isfinite(rewards).all()
    assert envs.observation_space.contains(obs)
    envs.close()


@pytest.mark.slow
def test_async_and_sync_vectors_of_environments_give_the_same_episodes():
    """Worker processes (AsyncVectorEnv) step the same episodes as the calling process (SyncVectorEnv)."""
    fns = [lambda: gymnasium.make(usvgym.ENV_ID, scenario="paper/head_on") for _ in range(2)]
    sync, asyn = gymnasium.vector.SyncVectorEnv(fns), gymnasium.vector.AsyncVectorEnv(fns, context="fork")
    try:
        a, _ = sync.reset(seed=11)
        b, _ = asyn.reset(seed=11)
        assert np.array_equal(a, b)
        actions = np.random.default_rng(0).uniform(-1, 1, (20, 2, 2)).astype(np.float32)
        for act in actions:
            a, ra, _, _, _ = sync.step(act)
            b, rb, _, _, _ = asyn.step(act)
            assert np.array_equal(a, b) and np.array_equal(ra, rb)
    finally:
        sync.close()
        asyn.close()


def test_the_scenarios_duration_truncates_and_a_suite_folder_is_drawn_from():
    env = usvgym.EncounterEnv(_free().with_changes({"duration": 5.0}))
    env.reset(seed=0)
    steps, a = 0, _cruise_action(env)
    while True:
        _, _, terminated, truncated, info = env.step(a)
        steps += 1
        if terminated or truncated:
            break
    assert truncated and not terminated and info["time"] == 5.0 and steps == 51
    suite = usvgym.EncounterEnv(str(template_path("paper/head_on").parent))
    names = {suite.reset(seed=s)[1]["scenario"] for s in range(8)}
    assert len(names) > 1 and names <= {"head_on", "overtaking", "crossing", "multi_vessel"}


def test_a_bad_reward_names_the_field_and_an_unknown_kind_suggests_close_names():
    from usvlab.contract.errors import ConfigError, UnknownComponentError

    with pytest.raises(ConfigError, match=r"reward_params\.collision: Input should be greater than or equal to 0"):
        usvgym.EncounterEnv("paper/head_on", reward="colreg", reward_params={"collision": -1})
    with pytest.raises(UnknownComponentError, match="Did you mean 'colreg'"):
        usvgym.EncounterEnv("paper/head_on", reward="colrge")


def test_the_path_reward_has_no_colreg_terms_and_its_weights_apply():
    env = usvgym.EncounterEnv("paper/head_on", reward="path", reward_params={"progress": 2.0})
    env.reset(seed=0)
    a = _cruise_action(env)
    total = 0.0
    for _ in range(100):
        _, _, _, _, info = env.step(a)
        total += info["reward_terms"]["progress"]
    assert set(info["reward_terms"]) == {"progress", "collision", "grounding", "d_min", "cross_track"}
    # 100 samples at about 4 m/s along a 200 m route, weighted 2: close to 2 * 40 m / 200 m
    assert 0.3 < total < 0.45
