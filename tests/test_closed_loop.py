"""Closed-loop behaviour of LOS + PD on the Fossen model (no obstacles)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import usvlab
from usvlab.sim.config import resolve_scenario


def straight_path(offset: float, heading: float, speed: float, duration: float = 200.0):
    return {
        "name": "path",
        "duration": duration,
        "own_ship": {
            "position": [0.0, offset],
            "heading": heading,
            "speed": speed,
            "waypoints": [[0.0, 0.0], [2000.0, 0.0]],
        },
    }


@settings(max_examples=12)
@given(
    offset=st.floats(-60.0, 60.0),
    heading=st.floats(-math.radians(60), math.radians(60)),
    speed=st.floats(2.0, 6.0),
)
@pytest.mark.slow
def test_los_pd_drives_cross_track_error_to_zero(offset, heading, speed):
    """Envelope: |e0| <= 60 m, |psi0 - psi_p| <= 60 deg, 2 <= u <= 6 m/s; |e| < 1 m after 150 s."""
    sc = resolve_scenario(straight_path(offset, heading, speed))
    df = usvlab.run(sc).trajectory
    late = df[df["t"] >= 150.0]
    assert late["cross_track_error"].abs().max() < 1.0
    assert abs(df["cross_track_error"].iloc[0] - offset) < 1e-9


def test_cross_track_error_sign_and_steering():
    # 30 m to starboard (east) of a north-going path: the LOS commands a port turn first
    df = usvlab.run(resolve_scenario(straight_path(30.0, 0.0, 4.0, 20.0))).trajectory
    assert df["cross_track_error"].iloc[0] == 30.0
    assert df["psi_d"].iloc[0] < 0
    assert df["psi"].iloc[50] < 0


def test_surge_tracks_reference_with_first_order_response():
    # u_dot = K_pu (u_d - u) after the model's damping and Coriolis are cancelled (eq. 19)
    sc = resolve_scenario(
        {
            **straight_path(0.0, 0.0, 2.0, 30.0),
            "own_ship": {
                "position": [0.0, 0.0],
                "heading": 0.0,
                "speed": 2.0,
                "cruise_speed": 5.0,
                "waypoints": [[0.0, 0.0], [2000.0, 0.0]],
            },
        }
    )
    df = usvlab.run(sc).trajectory
    t = df["t"].to_numpy()
    expected = 5.0 - 3.0 * (1 - 0.1 * 0.1) ** np.round(t / 0.1)  # exact discrete solution with T = 0.1 s
    np.testing.assert_allclose(df["u"], expected, atol=1e-9)


def test_waypoint_switching_by_acceptance_circle():
    sc = resolve_scenario(
        {
            "name": "dogleg",
            "duration": 200.0,
            "own_ship": {
                "position": [0.0, 0.0],
                "heading": 0.0,
                "speed": 4.0,
                "waypoints": [[0.0, 0.0], [200.0, 0.0], [200.0, 200.0]],
            },
        }
    )
    df = usvlab.run(sc).trajectory
    switch = df.index[df["waypoint"] == 2][0]
    x, y = df.loc[switch - 1, ["x", "y"]]
    assert math.hypot(200 - x, 0 - y) > 10.0 - 0.5  # not yet inside the circle one step before
    x, y = df.loc[switch, ["x", "y"]]
    assert math.hypot(200 - x, 0 - y) <= 10.0 + 0.5
    assert df["goal_reached"].iloc[-1]
    gx, gy = df[["x", "y"]].iloc[-1]
    assert math.hypot(200 - gx, 200 - gy) <= 10.0


def test_switch_on_passing_catches_a_missed_acceptance_circle():
    # start 30 m abeam of the path with a short route: the circle of the goal is missed
    base = {
        "name": "miss",
        "duration": 60.0,
        "own_ship": {"position": [0.0, 30.0], "heading": 0.0, "speed": 4.0, "waypoints": [[0.0, 0.0], [40.0, 0.0]]},
    }
    strict = usvlab.run(resolve_scenario(base)).metrics
    base["components"] = {"guidance": {"kind": "los", "params": {"switch_on_passing": True}}}
    lenient = usvlab.run(resolve_scenario(base))
    assert not strict.reached_goal
    assert lenient.metrics.reached_goal
    row = lenient.trajectory[lenient.trajectory["goal_reached"]].iloc[0]
    assert row["x"] >= 40.0 - 0.5  # it passed the waypoint's normal line
