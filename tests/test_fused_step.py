"""The compiled own-ship step (hook usvlab_fused_step): the same runs as the components' Python step, and a fallback."""

from __future__ import annotations

import numpy as np
import pytest

import usvlab
from usvlab.sim.config import config_hash, load_scenario
from usvlab.sim.registry import default_registry
from usvlab.sim.simulation import Simulation
from usvlab.sim.templates import template_path

CURRENT_AND_WIND = [
    {"kind": "current", "params": {"speed": 0.5, "direction": 1.0}},
    {"kind": "wind", "params": {"speed": 10.0, "direction": 2.0}},
]


def _both(sc):
    fused = usvlab.run(sc.with_changes({"engine": {"compiled_step": True}}))
    python = usvlab.run(sc.with_changes({"engine": {"compiled_step": False}}))
    return fused, python


def _assert_same_run(a, b) -> None:
    assert len(a.trajectory) == len(b.trajectory)
    for col in a.trajectory.columns:
        if a.trajectory[col].dtype.kind == "f":
            np.testing.assert_allclose(a.trajectory[col], b.trajectory[col], rtol=0, atol=1e-9, err_msg=col)
        else:
            assert a.trajectory[col].equals(b.trajectory[col]), col


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper/head_on", "paper/multi_vessel"])
@pytest.mark.parametrize("policy", ["pvo", "vo", "sbg_srf", "none"])
def test_the_fused_step_runs_the_python_steps_run(name, policy):
    fused, python = _both(load_scenario(template_path(name)).with_component("avoidance", policy))
    assert fused.metrics.compiled_step is True and python.metrics.compiled_step is False
    _assert_same_run(fused, python)


@pytest.mark.slow
def test_the_fused_step_carries_the_loads_and_the_current_and_the_waypoint_switches():
    sc = load_scenario(template_path("paper/multi_vessel")).with_changes({"components": {"disturbances": CURRENT_AND_WIND}})
    fused, python = _both(sc)
    assert fused.metrics.compiled_step
    _assert_same_run(fused, python)
    # a route of several legs (the leg switches are the law's own update) among the harbour's land
    fused, python = _both(load_scenario(template_path("world/harbour_approach")))
    assert fused.trajectory["waypoint"].nunique() == 3 and fused.metrics.reached_goal
    _assert_same_run(fused, python)


def test_reactive_traffic_vessels_step_fused_too():
    sc = load_scenario(template_path("paper/head_on"), ["components.traffic.kind=reactive", "duration=20"])
    sim = Simulation(sc)
    sim.reset()
    assert sim.compiled_step and all(v.fused is not None for v in sim.traffic.vessels)


def test_a_stack_the_hook_does_not_compute_falls_back_to_the_components_and_says_so():
    reg = default_registry()
    base = load_scenario(template_path("paper/head_on"), ["duration=10"])
    for changes in (
        {"engine": {"integrator": "rk4"}},  # another integrator
        {"engine": {"compiled_step": False}},  # asked not to
        {"components": {"guidance": {"kind": "los", "params": {"after_last": "stop"}}}},  # still computed
    ):
        sc = base.with_changes(changes)
        sim = Simulation(sc, reg)
        sim.reset()
        expected = "compiled_step" not in changes.get("engine", {}) and "integrator" not in changes.get("engine", {})
        assert sim.compiled_step is expected, changes
        assert usvlab.run(sc, registry=reg).metrics.compiled_step is expected


@pytest.mark.example_plugin
def test_a_guidance_law_of_its_own_is_stepped_by_its_own_methods():
    sc = load_scenario(template_path("paper/head_on"), ["components.guidance.kind=ilos", "duration=10"])
    sim = Simulation(sc)
    sim.reset()
    assert not sim.compiled_step


def test_the_default_compiled_step_leaves_the_scenarios_key_unchanged():
    sc = load_scenario(template_path("paper/head_on"))
    assert config_hash(sc) == config_hash(sc.with_changes({"engine": {"compiled_step": True}}))
    assert config_hash(sc) != config_hash(sc.with_changes({"engine": {"compiled_step": False}}))
