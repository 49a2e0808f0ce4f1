"""Reactive traffic: obstacles running their own stacks (the paper's future work)."""

from pathlib import Path

import numpy as np
import pytest

import usvlab
from usvlab.contract.errors import ConfigError
from usvlab.sim.config import resolve_scenario

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"

RECIPROCAL = SCENARIOS / "examples" / "reciprocal_head_on.yaml"


def test_nested_component_params_are_validated_at_load(crossing_dict):
    crossing_dict["components"] = {
        "traffic": {"kind": "reactive", "params": {"avoidance": {"kind": "pvo", "params": {"gama": 3}}}}
    }
    with pytest.raises(ConfigError) as ei:
        resolve_scenario(crossing_dict, source="f.yaml")
    field, msg = ei.value.problems[0]
    assert field == "components.traffic.params.avoidance.params.gama" and "did you mean 'gamma'" in msg
    crossing_dict["components"]["traffic"]["params"]["avoidance"] = {"kind": "pov"}
    with pytest.raises(ConfigError, match="Did you mean 'pvo'"):
        resolve_scenario(crossing_dict)
    crossing_dict["components"]["traffic"]["params"] = {}
    sc = resolve_scenario(crossing_dict)
    assert sc.components.traffic.params["avoidance"]["params"]["gamma"] == 20.0  # defaults spelled out


@pytest.mark.slow
def test_reactive_traffic_without_avoidance_moves_like_constant_velocity(crossing_dict):
    a = usvlab.run(resolve_scenario(crossing_dict)).trajectory
    crossing_dict["components"] = {"traffic": {"kind": "reactive", "params": {"avoidance": {"kind": "none"}}}}
    b = usvlab.run(resolve_scenario(crossing_dict)).trajectory
    np.testing.assert_allclose(b[["obs.OV.x", "obs.OV.y"]].to_numpy(), a[["obs.OV.x", "obs.OV.y"]].to_numpy(), atol=1e-6)


@pytest.mark.slow
def test_reciprocal_head_on_both_vessels_turn_to_starboard():
    r = usvlab.run(RECIPROCAL)
    df = r.trajectory
    assert not r.metrics.collided and r.metrics.min_distance >= 20.0
    assert df["cross_track_error"].max() > 5.0  # own ship to starboard (east) of its path
    assert df["obs.OV.y"].min() < 100.0 - 5.0  # the OV, heading south, moved to its starboard (west)
    # both give way, so the own ship deviates much less than against an OV that keeps its course
    alone = usvlab.run(SCENARIOS / "paper" / "head_on.yaml").metrics
    assert df["cross_track_error"].abs().max() < 0.6 * alone.max_cross_track_error
