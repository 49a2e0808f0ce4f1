"""The simulation loop: determinism, recorded layout, blow-ups, outputs."""

import json

import numpy as np
import pandas as pd
import pytest

import usvlab
from usvlab.contract.errors import SimulationError
from usvlab.sim.config import resolve_scenario
from usvlab.sim.registry import make_registry
from usvlab_fossen import Fossen3DOF


def test_same_config_gives_same_run(crossing_dict):
    a = usvlab.run(resolve_scenario(crossing_dict))
    b = usvlab.run(resolve_scenario(crossing_dict))
    pd.testing.assert_frame_equal(a.trajectory, b.trajectory)


def test_trajectory_layout(crossing_dict):
    df = usvlab.run(resolve_scenario(crossing_dict)).trajectory
    for c in [
        "t",
        "x",
        "y",
        "psi",
        "u",
        "v",
        "r",
        "u_d",
        "psi_d",
        "mode",
        "cross_track_error",
        "obs.OV.x",
        "obs.OV.y",
        "obs.OV.course",
        "obs.OV.speed",
        "obs.OV.distance",
    ]:
        assert c in df.columns
    assert df["t"].iloc[1] == pytest.approx(0.1)
    # constant-velocity traffic, eq. (13)
    row = df.iloc[100]
    assert row["obs.OV.x"] == pytest.approx(50.0 + 3.0 * np.cos(2.35619449) * row["t"])
    assert row["obs.OV.distance"] == pytest.approx(np.hypot(row["obs.OV.x"] - row["x"], row["obs.OV.y"] - row["y"]))
    assert set(df["mode"].astype(str)) == {"path_following"}


def test_path_following_collides_in_the_crossing(crossing_dict):
    m = usvlab.run(resolve_scenario(crossing_dict)).metrics
    assert m.collided and m.safety_violated and m.min_distance < 8.0
    assert m.min_distance_by_obstacle["OV"] == m.min_distance


def test_rk4_and_euler_runs_agree_roughly(crossing_dict):
    a = usvlab.run(resolve_scenario(crossing_dict)).trajectory
    crossing_dict["engine"] = {"integrator": "rk4"}
    b = usvlab.run(resolve_scenario(crossing_dict)).trajectory
    n = min(len(a), len(b))
    assert np.max(np.abs(a["x"].to_numpy()[:n] - b["x"].to_numpy()[:n])) < 1.0


class Exploding(Fossen3DOF):
    """Unstable plant: an unmodelled force feeds the velocity back (test component)."""

    kind = "exploding"

    class Params(Fossen3DOF.Params):
        growth_rate: float = 2.0  # 1/s

    def nu_dot(self, eta, nu, tau):
        return super().nu_dot(eta, nu, tau) + self.params.growth_rate * nu


class NaNPlant(Fossen3DOF):
    kind = "nan_plant"

    def nu_dot(self, eta, nu, tau):
        out = super().nu_dot(eta, nu, tau)
        if eta[0, 0] > -90.0:
            out[:] = np.nan
        return out


class TestPlants:
    @usvlab.hookimpl
    def usvlab_register_plants(self, register):
        register(Exploding)
        register(NaNPlant)


@pytest.mark.parametrize("kind, needle", [("exploding", "diverged"), ("nan_plant", "non-finite")])
def test_blow_up_stops_with_time_and_component(crossing_dict, kind, needle):
    reg = make_registry([TestPlants()])
    crossing_dict["components"] = {"plant": {"kind": kind}}
    with pytest.raises(SimulationError) as ei:
        usvlab.run(resolve_scenario(crossing_dict, registry=reg), registry=reg)
    assert ei.value.component == "plant" and needle in str(ei.value)
    assert 0 < ei.value.time < 10
    assert f"t = {ei.value.time:.2f} s" in str(ei.value)


def test_save_writes_complete_outputs(tmp_path, crossing_dict):
    result = usvlab.run(resolve_scenario(crossing_dict))
    out = result.save(tmp_path / "run")
    names = {p.name for p in out.iterdir()}
    assert {
        "config.yaml",
        "trajectory.parquet",
        "metrics.json",
        "trajectory.png",
        "distance_xte.png",
        "course_speed.png",
    } <= names
    assert not [n for n in names if n.endswith(".tmp")]
    back = pd.read_parquet(out / "trajectory.parquet")
    np.testing.assert_array_equal(back["x"].to_numpy(), result.trajectory["x"].to_numpy())
    m = json.loads((out / "metrics.json").read_text())
    for key in [
        "scenario",
        "avoidance",
        "min_distance",
        "min_distance_by_obstacle",
        "time_of_min_distance",
        "d_min",
        "safety_violated",
        "collided",
        "reached_goal",
        "time_to_goal",
        "max_cross_track_error",
        "path_length",
        "sim_time",
        "wall_time",
    ]:
        assert key in m
    # the written config reruns the same run
    again = usvlab.run(out / "config.yaml")
    pd.testing.assert_frame_equal(again.trajectory, result.trajectory)


def test_stop_at_goal_can_be_switched_off(crossing_dict):
    crossing_dict["obstacles"] = []
    crossing_dict["engine"] = {"stop_at_goal": False}
    crossing_dict["duration"] = 80.0
    m = usvlab.run(resolve_scenario(crossing_dict)).metrics
    assert m.reached_goal and m.sim_time == pytest.approx(80.0)
    assert m.time_to_goal == pytest.approx(47.5, abs=0.5)
