"""The safe distance ``d_min`` is stated once, at the scenario's top level (``Scenario.d_min``).

The avoidance policy (through :attr:`usvlab.AvoidanceContext.d_min`) and the evaluation both
take it unless one of them gives its own: ``components.avoidance.params.d_min`` (``safe_radius``
for ``sbg_srf``) overrides it for the policy only, ``evaluation.d_min`` for the evaluation only.
"""

import subprocess
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import usvlab
from usvlab import SimulationError, VesselState
from usvlab.sim.config import apply_overrides, read_config_file, resolve_scenario
from usvlab.sim.vessel import RunSettings, avoidance_context, start_episode, vessel_factory

HEAD_ON = Path(__file__).resolve().parents[1] / "scenarios" / "paper" / "head_on.yaml"


@pytest.fixture(scope="module")
def default_run():
    return usvlab.run(HEAD_ON)


def test_bundled_scenarios_state_d_min_once():
    root = HEAD_ON.parents[1]
    for path in sorted(root.glob("*/*.yaml")):
        data = read_config_file(path)
        if "own_ship" not in data:  # not a scenario (a Monte-Carlo spec takes its base scenario's, a variants file)
            continue
        if path.parent.name not in ("vessels", "ais"):  # published vessels and recorded traffic: a d_min of their scale
            assert data.get("d_min") == 20.0, path
        else:
            assert isinstance(data.get("d_min"), float), path
        assert "d_min" not in (data.get("evaluation") or {}), path
        avoidance = (data.get("components") or {}).get("avoidance") or {}
        assert "d_min" not in (avoidance.get("params") or {}), path


@pytest.mark.parametrize("policy", ["pvo", "vo", "sbg_srf"])
def test_scenario_d_min_moves_the_policy_and_the_evaluation(default_run, policy):
    base = usvlab.load_scenario(HEAD_ON).with_component("avoidance", policy)
    narrow = usvlab.run(base) if policy != "pvo" else default_run
    wide = usvlab.run(base, ["d_min=30"])
    assert narrow.metrics.d_min == 20.0 and wide.metrics.d_min == 30.0
    assert wide.metrics.min_distance > narrow.metrics.min_distance + 5.0  # the policy keeps the wider distance
    assert wide.metrics.min_distance >= 30.0


def test_set_d_min_on_the_command_line(tmp_path, usvlab_cmd):
    out = tmp_path / "run"
    p = subprocess.run(
        [*usvlab_cmd, "run", str(HEAD_ON), "--set", "d_min=30", "--out", str(out), "--no-figures"],
        capture_output=True,
        text=True,
    )
    assert p.returncode == 0, p.stderr
    config = read_config_file(out / "config.yaml")
    assert config["d_min"] == 30.0 and config["evaluation"]["d_min"] is None  # written as "the scenario's"
    assert config["components"]["avoidance"]["params"]["d_min"] is None
    again = usvlab.run(out / "config.yaml")
    assert again.metrics.d_min == 30.0 and again.metrics.min_distance >= 30.0


def test_explicit_policy_d_min_overrides_the_scenario_for_the_policy_only(default_run):
    r = usvlab.run(HEAD_ON, ["d_min=30", "components.avoidance.params.d_min=20"])
    pd.testing.assert_frame_equal(r.trajectory, default_run.trajectory)  # the policy kept 20 m
    assert r.metrics.d_min == 30.0  # the evaluation took the scenario's


def test_explicit_evaluation_d_min_overrides_the_scenario_for_the_evaluation_only(default_run):
    r = usvlab.run(HEAD_ON, ["evaluation.d_min=35"])
    pd.testing.assert_frame_equal(r.trajectory, default_run.trajectory)  # the policy took the scenario's 20 m
    assert r.metrics.d_min == 35.0
    assert r.metrics.safety_violated == (r.metrics.min_distance < 35.0)


def test_both_given_with_different_values_each_keeps_its_own():
    data = read_config_file(HEAD_ON)
    sc = resolve_scenario(apply_overrides(data, ["components.avoidance.params.d_min=25", "evaluation.d_min=30"]))
    assert sc.d_min == 20.0 and sc.evaluation.d_min == 30.0
    assert sc.component("avoidance").params["d_min"] == 25.0
    assert usvlab.run(sc).metrics.d_min == 30.0


def test_inherited_evaluation_d_min_survives_a_dump():
    sc = usvlab.load_scenario(HEAD_ON)
    dumped = sc.model_dump(mode="json")
    assert dumped["evaluation"]["d_min"] is None and dumped["d_min"] == 20.0
    assert sc.evaluation.d_min == 20.0
    moved = sc.with_changes({"d_min": 30.0})
    assert moved.evaluation.d_min == 30.0
    kept = resolve_scenario(apply_overrides(dumped, ["evaluation.d_min=22", "d_min=30"]))
    assert kept.evaluation.d_min == 22.0 and kept.model_dump()["evaluation"]["d_min"] == 22.0
    assert kept.with_changes({"d_min": 40.0}).evaluation.d_min == 22.0


def test_policies_read_d_min_from_their_context(shared_registry):
    plant = shared_registry.make("plant", "fossen3dof")
    ctl = shared_registry.make("controller", "pd")
    ctl.bind(plant)
    ctx = avoidance_context(shared_registry, plant, ctl, RunSettings(d_min=30.0))
    pvo = shared_registry.make("avoidance", "pvo")
    start_episode(pvo, ctx)
    assert pvo.d_min == 30.0 and pvo.radius == 8.0 + (30.0 - 8.0 + 2.0)  # r_A + r_B, eq. (6) with the 2 m margin
    given = shared_registry.make("avoidance", "pvo", {"d_min": 15.0})
    start_episode(given, ctx)
    assert given.d_min == 15.0 and given.radius == 17.0
    srf = shared_registry.make("avoidance", "sbg_srf")
    start_episode(srf, ctx)
    assert (srf.safe_radius, srf.switching_radius) == (30.0, 60.0)  # r0 = d_min, r_m = 2 r0
    srf = shared_registry.make("avoidance", "sbg_srf", {"safe_radius": 25.0, "switching_radius": 45.0})
    start_episode(srf, ctx)
    assert (srf.safe_radius, srf.switching_radius) == (25.0, 45.0)


def test_traffic_vessels_take_the_scenario_d_min(shared_registry):
    make_vessel = vessel_factory(shared_registry, RunSettings(d_min=30.0))
    state = VesselState("OV", np.array([100.0, 0.0]), np.pi, 3.0, 8.0)
    route = np.array([[100.0, 0.0], [-300.0, 0.0]])
    kinds = {"plant": "fossen3dof", "guidance": "los", "avoidance": "pvo", "controller": "pd"}
    components = {family: {"kind": kind} for family, kind in kinds.items()}
    vessel = make_vessel(state, route, 3.0, components, 0)
    assert vessel.avoidance.d_min == 30.0


def test_eq6_is_checked_against_the_scenario_d_min():
    """A given r_B that eq. (6) allows at 20 m but not at 30 m: the run stops at reset, naming the policy."""
    ok = usvlab.run(HEAD_ON, ["components.avoidance.params.obstacle_domain_radius=12"])
    assert ok.metrics.d_min == 20.0
    with pytest.raises(SimulationError, match=r"eq\. \(6\).*d_min = 30"):
        usvlab.run(HEAD_ON, ["d_min=30", "components.avoidance.params.obstacle_domain_radius=12"])


def test_a_policy_is_bound_once_and_reset_per_episode_and_the_old_verb_still_works(shared_registry):
    import warnings

    from usvlab import AvoidancePolicy

    plant = shared_registry.make("plant", "fossen3dof")
    ctl = shared_registry.make("controller", "pd")
    ctl.bind(plant)
    ctx = avoidance_context(shared_registry, plant, ctl, RunSettings(d_min=25.0))
    pvo = shared_registry.make("avoidance", "pvo")
    start_episode(pvo, ctx)
    first = pvo.tvo
    start_episode(pvo, ctx)  # a second episode: fresh collaborators from the same context
    assert pvo.context is ctx and pvo.tvo is not first and pvo.d_min == 25.0

    class OldStyle(AvoidancePolicy):
        kind = "old_style"

        def reset(self, context):  # the verb before bind() existed
            self.seen = context

        def decide(self, t, eta, nu, obstacles, command):
            return self.passes_through(command)

    old = OldStyle()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        start_episode(old, ctx)
    assert old.seen is ctx and old.context is ctx
    assert any(issubclass(w.category, DeprecationWarning) and "bind(context)" in str(w.message) for w in caught)
