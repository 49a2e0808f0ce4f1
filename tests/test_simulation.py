"""A simulation stepped one sampling period at a time (usvlab.Simulation): the same run as usvlab.run,
episodes that depend on their seed only, decisions handed in for a sample, and what a caller sees."""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pandas as pd
import pytest

import usvlab
from usvlab.contract.errors import SimulationError, UsvlabError
from usvlab.sim.config import resolve_scenario
from usvlab.sim.simulation import Recorder, Simulation, observe, own_vessel, traffic_model
from usvlab.sim.vessel import TRAFFIC_INPUTS, call

ROOT = Path(__file__).resolve().parents[1]
MULTI_VESSEL = ROOT / "scenarios" / "paper" / "multi_vessel.yaml"
RECIPROCAL = ROOT / "scenarios" / "examples" / "reciprocal_head_on.yaml"  # reactive traffic: both vessels run pvo


class Jitter(usvlab.AvoidancePolicy):
    """Test policy: the guidance's heading plus noise from the run's generator (a policy that uses its rng)."""

    kind: ClassVar[str] = "jitter"
    modes: ClassVar[tuple[str, ...]] = ("path_following", "jittering")

    class Params(usvlab.ComponentParams):
        sigma: float = 0.05  # rad

    def decide(self, t, eta, nu, obstacles, command):
        d = self.passes_through(command)
        noise = float(self.context.rng.normal(0.0, self.params.sigma))
        return usvlab.AvoidanceDecision(d.speed, d.heading + noise, "jittering", d.yaw_rate)


class Failing(usvlab.AvoidancePolicy):
    """Test policy: fails from t = 1 s on."""

    kind: ClassVar[str] = "failing"

    class Params(usvlab.ComponentParams):
        pass

    def decide(self, t, eta, nu, obstacles, command):
        if t >= 1.0:
            raise RuntimeError("boom")
        return self.passes_through(command)


class TestPolicies:
    @usvlab.hookimpl
    def usvlab_register_avoidance(self, register):
        register(Jitter)
        register(Failing)


@pytest.fixture(scope="module")
def reg():
    return usvlab.make_registry([TestPolicies()])


@pytest.fixture
def crossing(crossing_dict, reg):
    crossing_dict["duration"] = 20.0
    return resolve_scenario(crossing_dict, registry=reg)


def run_to_end(sim: Simulation, seed: int | None = None) -> pd.DataFrame:
    sim.reset(seed)
    while not sim.done:
        sim.step()
    return sim.result().trajectory


def metrics_without_wall_time(m: usvlab.Metrics) -> dict[str, Any]:
    return m.model_dump(exclude={"wall_time"})


def test_the_root_names_it():
    assert usvlab.Simulation is Simulation and "Simulation" in usvlab.__all__


def reference_loop(sc: usvlab.Scenario, reg: Any) -> pd.DataFrame:
    """The fixed-step loop written out from the pieces of a run, as the engine ran it before it could be stepped."""
    rng = np.random.default_rng(sc.seed)
    traffic = traffic_model(sc, reg, rng)
    vessel = own_vessel(sc, reg, rng)
    rec = Recorder(tuple(o.name for o in sc.obstacles))
    for k in range(sc.n_steps + 1):
        t = round(k * sc.dt, 9)
        obstacles = observe(traffic, t, len(sc.obstacles))
        vessel.decide(t, obstacles)
        rec.record(t, vessel, obstacles)
        if k == sc.n_steps or (sc.engine.stop_at_goal and vessel.guidance.finished):
            break
        call("traffic", t, traffic.advance, t, sc.dt, vessel.eta, vessel.nu, given=TRAFFIC_INPUTS)
        vessel.advance(t)
    return rec.frame(vessel.avoidance.modes)


@pytest.mark.parametrize("path", [MULTI_VESSEL, RECIPROCAL], ids=["multi_vessel", "reciprocal"])
def test_the_steps_are_the_fixed_step_loop(reg, path):
    sc = usvlab.load_scenario(path, registry=reg)
    expected = reference_loop(sc, reg)
    assert run_to_end(Simulation(sc, reg)).equals(expected)
    assert usvlab.run(sc, registry=reg).trajectory.equals(expected)


@pytest.mark.parametrize("policy", ["pvo", "none"])
def test_stepping_to_the_end_is_usvlab_run(reg, policy):
    sc = usvlab.load_scenario(MULTI_VESSEL, registry=reg).with_component("avoidance", policy, registry=reg)
    expected = usvlab.run(sc, registry=reg)
    sim = Simulation(sc, reg)
    sim.reset()
    steps = 0
    while not sim.done:
        assert sim.time == expected.trajectory["t"].iloc[steps] and sim.step_count == steps
        sim.step()
        steps += 1
    got = sim.result()
    assert got.trajectory.equals(expected.trajectory)
    assert metrics_without_wall_time(got.metrics) == metrics_without_wall_time(expected.metrics)
    assert got.scenario == sc and sim.step_count == steps == len(expected.trajectory)
    assert sim.time == expected.trajectory["t"].iloc[-1]  # the state of the last sample: no advance after it


def test_the_default_registry_is_used_without_one(crossing_dict):
    sc = resolve_scenario(crossing_dict)
    assert run_to_end(Simulation(sc)).equals(usvlab.run(sc).trajectory)


def test_an_episode_depends_on_its_seed_only(crossing, reg):
    sc = crossing.with_component("avoidance", "jitter", registry=reg)
    sim = Simulation(sc, reg)
    a = run_to_end(sim, seed=7)
    assert sim.result().scenario.seed == 7  # the seed is recorded: the result's scenario reruns the episode
    assert usvlab.run(sim.result().scenario, registry=reg).trajectory.equals(a)
    b = run_to_end(sim, seed=7)
    c = run_to_end(sim, seed=8)
    assert a.equals(b)
    assert sim.result().scenario.seed == 8
    assert not np.array_equal(a["psi_d"].to_numpy(), c["psi_d"].to_numpy())  # the randomness is the seed's
    assert a["guidance_psi_d"].iloc[0] == c["guidance_psi_d"].iloc[0]  # the rest is the scenario's
    default = run_to_end(sim)  # no seed: the scenario's
    assert sim.result().scenario.seed == sc.seed == 0
    assert default.equals(usvlab.run(sc, registry=reg).trajectory) and not default.equals(a)


def test_a_seed_must_be_a_valid_one(crossing, reg):
    sim = Simulation(crossing, reg)
    for bad in (-1, 2**63, True, 1.5):
        with pytest.raises(UsvlabError, match="seed"):
            sim.reset(bad)


def test_a_reset_reuses_nothing_of_the_episode_before(crossing, reg):
    sc = crossing.with_component("avoidance", "jitter", registry=reg)
    fresh = run_to_end(Simulation(sc, reg))
    sim = Simulation(sc, reg)
    sim.reset()
    first = sim.vessel, sim.vessel.avoidance, sim.traffic
    for _ in range(50):
        sim.step()
    sim.reset()
    assert (sim.time, sim.step_count, sim.done) == (0.0, 0, False)
    assert sim.vessel is not first[0] and sim.vessel.avoidance is not first[1] and sim.traffic is not first[2]
    while not sim.done:
        sim.step()
    assert sim.result().trajectory.equals(fresh)  # the 50 steps before left nothing behind (not even in the rng)


def test_a_decision_handed_in_replaces_the_policys_for_that_sample_only(crossing, reg):
    sc = crossing.with_changes({"obstacles": []}, registry=reg).with_component("avoidance", "vo", registry=reg)
    base = usvlab.run(sc, registry=reg).trajectory
    k = 5
    assert set(base["mode"].astype(str)) == {"path_following"}  # no traffic: vo passes the command through
    sim = Simulation(sc, reg)
    sim.reset()
    for _ in range(k):
        sim.step()
    heading = float(base["guidance_psi_d"].iloc[k]) + 0.5
    sim.step(usvlab.AvoidanceDecision(2.0, heading, "avoiding", target="OV"))
    while not sim.done:
        sim.step()
    df = sim.result().trajectory
    same = ["avoidance_target"]  # its categories now hold the decision's target too
    assert df.iloc[:k].drop(columns=same).equals(base.iloc[:k].drop(columns=same))
    assert (df["avoidance_target"].astype(str) == "").drop(index=k).all()
    row, after = df.iloc[k], df.iloc[k + 1]
    assert row["psi_d"] == pytest.approx(heading) and row["u_d"] == 2.0
    assert row["mode"] == "avoiding" and row["avoiding"] and row["avoidance_target"] == "OV"
    assert row["guidance_psi_d"] == base["guidance_psi_d"].iloc[k]  # the guidance still ran
    assert row["tau_r"] != base["tau_r"].iloc[k]  # and the controller acted on the decision
    assert after["mode"] == "path_following" and after["psi_d"] == after["guidance_psi_d"]  # the policy again
    assert after["psi"] != base["psi"].iloc[k + 1]  # the plant ran with it


@pytest.mark.parametrize(
    "decision, needle",
    [
        (usvlab.AvoidanceDecision(3.0, 0.0, "bogus"), "mode 'bogus' is not one of the modes of the avoidance policy 'vo'"),
        (usvlab.AvoidanceDecision(3.0, float("nan"), "avoiding"), "must be finite"),
        (usvlab.AvoidanceDecision(float("inf"), 0.0, "avoiding"), "must be finite"),
        ((3.0, 0.0, "avoiding"), "takes a usvlab.AvoidanceDecision"),
    ],
)
def test_a_wrong_decision_is_refused_and_changes_nothing(crossing, reg, decision, needle):
    sc = crossing.with_component("avoidance", "vo", registry=reg)
    sim = Simulation(sc, reg)
    sim.reset()
    sim.step()
    with pytest.raises(UsvlabError, match=needle) as ei:
        sim.step(decision)
    assert not isinstance(ei.value, SimulationError)
    assert (sim.step_count, sim.time, sim.done) == (1, 0.1, False)
    while not sim.done:
        sim.step()
    assert sim.result().trajectory.equals(usvlab.run(sc, registry=reg).trajectory)


def test_done_at_the_goal(crossing_dict, reg):
    crossing_dict["duration"] = 80.0  # 200 m at 4 m/s: the goal comes first
    sc = resolve_scenario(crossing_dict, registry=reg)
    assert sc.engine.stop_at_goal
    sim = Simulation(sc, reg)
    sim.reset()
    goal_seen = []
    while not sim.done:
        sim.step()
        goal_seen.append(bool(sim.vessel.guidance.finished))
    df = sim.result().trajectory
    assert goal_seen[-1] and not any(goal_seen[:-1])  # done at the first sample the goal is reached
    assert bool(df["goal_reached"].iloc[-1]) and sim.time == df["t"].iloc[-1] < 80.0
    assert sim.result().metrics.reached_goal
    with pytest.raises(UsvlabError, match=r"the episode ended at t = .* call reset"):
        sim.step()


def test_done_at_the_last_sample_without_stop_at_goal(crossing_dict, reg):
    crossing_dict["duration"] = 3.0
    sim = Simulation(resolve_scenario(crossing_dict, registry=reg), reg)
    sim.reset()
    while not sim.done:
        sim.step()
    assert sim.step_count == 31 and sim.time == 3.0


def test_what_a_caller_sees_is_read_only_and_the_present_state(crossing, reg):
    sim = Simulation(crossing, reg)
    sim.reset()
    for _ in range(10):
        sim.step()
    eta, nu = sim.own_state
    obstacles = sim.obstacles
    assert eta.shape == nu.shape == (3,) and obstacles.position.shape == obstacles.velocity.shape == (1, 2)
    for a in (eta, nu, obstacles.position, obstacles.velocity):
        with pytest.raises(ValueError, match="read-only"):
            a[0] = 1.0
    t = sim.time
    sim.step()
    row = sim.result().trajectory.iloc[-1]  # the sample just run is the state seen before it
    assert row["t"] == t
    assert [row[c] for c in ("x", "y", "psi", "u", "v", "r")] == [*eta.tolist(), *nu.tolist()]
    assert [row["obs.OV.x"], row["obs.OV.y"]] == obstacles.position[0].tolist()
    assert sim.modes == ("path_following",)


def test_the_result_mid_episode_holds_the_steps_so_far(crossing, reg):
    full = usvlab.run(crossing, registry=reg).trajectory
    sim = Simulation(crossing, reg)
    sim.reset()
    for _ in range(30):
        sim.step()
    mid = sim.result()
    assert len(mid.trajectory) == 30 and mid.trajectory.equals(full.iloc[:30])
    assert mid.metrics.sim_time == full["t"].iloc[29] and not sim.done
    sim.step()
    assert len(sim.result().trajectory) == 31 and len(mid.trajectory) == 30  # a fresh table each time


def test_nothing_runs_before_a_reset_or_a_first_step(crossing, reg):
    sim = Simulation(crossing, reg)
    with pytest.raises(UsvlabError, match=r"call reset\(\) first"):
        sim.step()
    with pytest.raises(UsvlabError, match=r"call reset\(\) first"):
        sim.own_state  # noqa: B018
    sim.reset()
    with pytest.raises(UsvlabError, match="no step has run yet"):
        sim.result()
    with pytest.raises(UsvlabError, match=r"usvlab\.Scenario"):
        Simulation(str(MULTI_VESSEL), reg)


def test_a_component_failure_ends_the_episode(crossing, reg):
    sim = Simulation(crossing.with_component("avoidance", "failing", registry=reg), reg)
    sim.reset()
    with pytest.raises(SimulationError, match="boom") as ei:
        while True:
            sim.step()
    assert ei.value.component == "avoidance" and ei.value.time == 1.0
    assert sim.done and sim.step_count == 10  # the rows before the failure are kept
    assert len(sim.result().trajectory) == 10
    with pytest.raises(UsvlabError, match="stopped with an error"):
        sim.step()
