"""The native vector environment (usvlab.app.gym_vector): the same episodes as SyncVectorEnv of EncounterEnv, in one batch."""

from __future__ import annotations

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium", reason="gymnasium is not installed (pip install 'usvlab[rl]')")

from usvlab.app import gym as usvgym  # noqa: E402
from usvlab.app.gym_vector import EncounterVectorEnv  # noqa: E402
from usvlab.contract.errors import SimulationError, UsvlabError  # noqa: E402
from usvlab.sim.config import load_scenario  # noqa: E402
from usvlab.sim.templates import template_path  # noqa: E402


def _head_on(**changes):
    return load_scenario(template_path("paper/head_on")).with_changes(changes)


def _close(a, b, atol: float, what: str) -> None:
    if isinstance(a, dict):
        for key in a:
            np.testing.assert_allclose(a[key], b[key], atol=atol, err_msg=f"{what} {key}")
    else:
        np.testing.assert_allclose(a, b, atol=atol, err_msg=what)


def _compare(scenario, n: int, steps: int, seed: int = 3, turn: float = 0.3, **kwargs) -> dict[str, int]:
    """Step the native and the synchronous vector of ``n`` with the same random actions; both must agree at every step."""
    native = EncounterVectorEnv(n, scenario, **kwargs)
    sync = gymnasium.vector.SyncVectorEnv([lambda: usvgym.EncounterEnv(scenario, **kwargs) for _ in range(n)])
    o1, _ = native.reset(seed=seed)
    o2, _ = sync.reset(seed=seed)
    _close(o1, o2, 1e-6, "reset")
    rng = np.random.default_rng(seed)
    seen = {"terminated": 0, "truncated": 0, "collision": 0, "grounded": 0}
    for k in range(steps):
        a = rng.uniform(-1.0, 1.0, (n, 2)).astype(np.float32)
        a[:, 0] *= turn
        o1, r1, te1, tr1, i1 = native.step(a)
        o2, r2, te2, tr2, i2 = sync.step(a)
        assert (te1 == te2).all() and (tr1 == tr2).all(), (k, te1, te2, tr1, tr2)
        _close(o1, o2, 1e-5, f"step {k}")
        np.testing.assert_allclose(r1, r2, atol=1e-6, err_msg=f"step {k}")
        np.testing.assert_allclose(i1["time"], i2["time"], atol=1e-9)
        assert (i1["collision"] == i2["collision"]).all()
        for name in i2.get("reward_terms", {}):
            if not name.startswith("_"):
                np.testing.assert_allclose(i1["reward_terms"][name], i2["reward_terms"][name], atol=1e-6, err_msg=name)
        seen["terminated"] += int(te1.sum())
        seen["truncated"] += int(tr1.sum())
        seen["collision"] += int((te1 & i1["collision"]).sum())
        seen["grounded"] += int((te1 & i1["grounded"]).sum())
        assert (i1["grounded"] == i2["grounded"]).all()
    native.close()
    sync.close()
    return seen


def test_make_vec_builds_the_native_vector_environment():
    envs = gymnasium.make_vec(usvgym.ENV_ID, num_envs=3, vectorization_mode="vector_entry_point", scenario="paper/head_on", k=2)
    assert isinstance(envs.unwrapped, EncounterVectorEnv)
    assert envs.observation_space.shape == (3, 6 + 2 * 6)
    assert envs.action_space.shape == (3, 2)
    obs, info = envs.reset(seed=0)
    assert envs.observation_space.contains(obs)
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    assert obs.shape == (3, 18) and reward.shape == (3,) and info["_time"].all()
    assert terminated.shape == truncated.shape == (3,) and not (terminated | truncated).any()
    assert set(info["reward_terms"]) >= {"progress", "collision", "port_turn"}


def test_the_native_batch_gives_the_synchronous_vectors_episodes_with_collisions_and_autoresets():
    # keeping the course into the head-on target: collisions, then each sub-environment resets itself
    seen = _compare("paper/head_on", n=3, steps=700, turn=0.02)
    assert seen["terminated"] >= 3 and seen["collision"] >= 3


def test_truncation_at_the_duration_and_generated_scenarios_agree_with_the_synchronous_vector():
    seen = _compare(_head_on(duration=12.0, obstacles=[]), n=2, steps=300)
    assert seen["truncated"] >= 4  # 121 samples an episode: every row truncated twice
    _compare({"generate": "colreg", "params": {"targets": [2, 3]}}, n=4, steps=250, observation_mode="dict", k=3)


def test_disturbances_and_land_agree_with_the_synchronous_vector():
    current = [{"kind": "current", "params": {"speed": 0.6, "direction": 1.2}}]
    _compare(_head_on(components={"disturbances": current}), n=2, steps=200, reward="path")
    seen = _compare("world/island_on_route", n=2, steps=1300, turn=0.0, max_speed=10.0)  # straight onto the island
    assert seen["grounded"] >= 2


def test_actions_of_the_wrong_shape_or_not_finite_are_refused_naming_the_rows():
    env = EncounterVectorEnv(2, "paper/head_on")
    env.reset(seed=0)
    with pytest.raises(UsvlabError, match=r"shape \(2, 2\)"):
        env.step(np.zeros(3))
    with pytest.raises(UsvlabError, match=r"sub-environments \[1\]"):
        env.step(np.array([[0.0, 0.0], [np.nan, 0.0]]))


def test_scenarios_that_cannot_share_one_batch_are_refused(tmp_path):
    slow = tmp_path / "suite"
    slow.mkdir()
    base = (template_path("paper/head_on")).read_text()
    (slow / "a.yaml").write_text(base)
    (slow / "b.yaml").write_text(base.replace("dt: 0.1 ", "dt: 0.05").replace("name: head_on", "name: fine_dt"))
    with pytest.raises(UsvlabError, match="vectorization_mode='sync'"):
        env = EncounterVectorEnv(6, slow)
        env.reset(seed=0)


def test_a_diverging_plant_stops_the_batch_with_a_message_naming_the_row():
    sc = _head_on(engine={"max_speed": 4.5})
    env = EncounterVectorEnv(2, sc, max_speed=8.0)
    env.reset(seed=0)
    with pytest.raises(SimulationError, match="sub-environment 0: the state became non-finite or diverged"):
        for _ in range(400):
            env.step(np.array([[0.0, 1.0], [0.0, 1.0]]))


def test_the_same_seed_gives_the_same_batch():
    spec = {"generate": "colreg", "params": {"targets": [1, 2]}}
    a, b = EncounterVectorEnv(3, spec), EncounterVectorEnv(3, spec)
    oa, _ = a.reset(seed=11)
    ob, _ = b.reset(seed=11)
    assert np.array_equal(oa, ob)
    for _ in range(30):
        act = np.tile(np.array([0.1, 0.2], dtype=np.float32), (3, 1))
        assert np.array_equal(a.step(act)[0], b.step(act)[0])


def test_the_batched_guidance_and_traffic_give_the_numbers_of_the_components_one_by_one():
    spec = {"generate": "colreg", "params": {"targets": [1, 3], "route_length": 300.0, "min_start_range": 60.0}}
    fast, slow = EncounterVectorEnv(4, spec), EncounterVectorEnv(4, spec, batch_guidance=False)
    o1, _ = fast.reset(seed=2)
    o2, _ = slow.reset(seed=2)
    assert fast.fleet is not None and fast.traffic_fleet is not None and slow.fleet is None and slow.traffic_fleet is None
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(1500):
        a = np.column_stack([rng.uniform(-0.2, 0.2, 4), rng.uniform(0.5, 1.0, 4)])
        o1, r1, te1, tr1, _ = fast.step(a)
        o2, r2, te2, tr2, _ = slow.step(a)
        np.testing.assert_allclose(o1, o2, atol=1e-6)
        np.testing.assert_allclose(r1, r2, atol=1e-9)
        assert (te1 == te2).all() and (tr1 == tr2).all()
        ends += int((te1 | tr1).sum())
    assert ends >= 4  # every row ended (and restarted, its law and traffic replaced in the batches) at least once
    assert fast.fleet is not None
