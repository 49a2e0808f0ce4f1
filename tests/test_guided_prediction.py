"""The prediction under LOS guidance (pvo's hand-back and review checks): the compiled kernel is the reference.

``usvlab.contract.rollout.reference_guided`` is the prediction written on any closed-loop rollout; the
Fossen/PD rollout offers it compiled (``FossenPDRollout.guided``).  The two must agree to 1e-9 on every
state, route and disturbance, and a whole pvo run must not change with the one or the other.  The path
screen's kernel (``kernels.path_distances``) must be the numpy expression it replaced.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import usvlab
import usvlab_avoidance.prediction as prediction_module
from usvlab.contract.environment import DisturbanceEstimate
from usvlab.contract.integrators import semi_implicit_euler
from usvlab.contract.rollout import GuidedRollout, ReferenceRollout, guided, reference_guided
from usvlab.sim.config import load_scenario
from usvlab.sim.registry import default_registry
from usvlab.sim.templates import template_path
from usvlab_avoidance import kernels
from usvlab_avoidance.prediction import path_times
from usvlab_avoidance.screening import GuidancePath, along_path
from usvlab_pd.rollout import FossenPDRollout


@pytest.fixture(scope="module")
def stack():
    reg = default_registry()
    plant = reg.make("plant", "fossen3dof")
    ctl = reg.make("controller", "pd")
    ctl.bind(plant)
    fast = reg.closed_loop_rollout(plant, ctl, "semi_implicit_euler")
    assert isinstance(fast, FossenPDRollout) and isinstance(fast, GuidedRollout)

    def integrate(e, n, tau, dt, loads=None):
        return semi_implicit_euler(plant, e, n, tau, dt, loads)

    return fast, ReferenceRollout(ctl, integrate)


_coord = st.floats(-300.0, 300.0)
_routes = st.lists(st.tuples(_coord, _coord), min_size=2, max_size=4).filter(
    lambda r: all(math.hypot(b[0] - a[0], b[1] - a[1]) > 20.0 for a, b in itertools.pairwise(r))
)


@settings(max_examples=60, deadline=None)
@given(
    route=_routes,
    x=_coord,
    y=_coord,
    psi=st.floats(-math.pi, math.pi),
    u=st.floats(0.0, 3.0),
    v=st.floats(-0.3, 0.3),
    r=st.floats(-0.1, 0.1),
    speed=st.floats(0.5, 3.0),
    lookahead=st.floats(10.0, 80.0),
    horizon=st.floats(1.0, 90.0),
    leg_pick=st.integers(0, 10),
    disturbed=st.booleans(),
)
def test_the_compiled_guided_prediction_is_the_reference(
    stack, route, x, y, psi, u, v, r, speed, lookahead, horizon, leg_pick, disturbed
):
    fast, _ = stack
    route = np.array(route, dtype=float)
    leg = 1 + leg_pick % (len(route) - 1)
    times = path_times(1.0, 0.1, round(horizon, 6))
    eta, nu = np.array([x, y, psi]), np.array([u, v, r])
    dist = DisturbanceEstimate(np.array([0.3, -0.2]), np.array([40.0, -25.0]), 5.0) if disturbed else None
    a = fast.guided(eta, nu, speed, route, leg, lookahead, times, 0.1, disturbance=dist)
    b = reference_guided(fast, eta, nu, speed, route, leg, lookahead, times, 0.1, disturbance=dist)
    assert a.count == b.count and a.eta.shape == (a.count, 3)
    np.testing.assert_allclose(a.eta, b.eta, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.nu, b.nu, rtol=0, atol=1e-9)


def test_the_reference_on_the_components_rollout_follows_the_route_to_the_goal(stack):
    fast, ref = stack
    route = np.array([[0.0, 0.0], [200.0, 0.0], [200.0, 150.0]])
    eta, nu = np.array([10.0, 30.0, 0.4]), np.array([2.0, 0.0, 0.0])
    times = path_times(1.0, 0.1, 400.0)
    a = guided(fast, eta, nu, 2.0, route, 1, 40.0, times, 0.1)
    b = guided(ref, eta, nu, 2.0, route, 1, 40.0, times, 0.1)  # no compiled variant: the reference loop
    assert a.count == b.count < len(times)  # the path ends at the goal
    np.testing.assert_allclose(a.eta, b.eta, rtol=0, atol=1e-6)
    end = a.eta[-1, :2]
    assert abs(end[0] - 200.0) < 1.0 and 150.0 <= end[1] <= 160.0  # the first sample past the goal, on the last leg
    # the first leg's cross-track error (30 m to starboard of it) is taken out before its end
    on_first = a.eta[:, 0] < 180.0
    assert abs(a.eta[on_first][-1, 1]) < 2.0


@settings(max_examples=80, deadline=None)
@given(
    st.lists(st.tuples(_coord, _coord), min_size=1, max_size=12),
    st.lists(st.tuples(_coord, _coord, st.floats(-8.0, 8.0), st.floats(-8.0, 8.0)), min_size=0, max_size=6),
    st.floats(0.0, 100.0),
    st.floats(0.0, 50.0),
)
def test_the_path_screen_kernel_is_the_numpy_expression(points, obstacles, horizon, d_min):
    k = len(points)
    path = GuidancePath(np.arange(k, dtype=float) * 2.0, np.array(points, dtype=float), np.zeros((k, 2)), np.zeros(k))
    obs = usvlab.Obstacles(
        tuple(f"o{i}" for i in range(len(obstacles))),
        np.array([o[:2] for o in obstacles], dtype=float).reshape(-1, 2),
        np.array([o[2:] for o in obstacles], dtype=float).reshape(-1, 2),
        np.full(len(obstacles), 10.0),
    )
    risk_c, dist_c = along_path(path, obs, horizon, d_min, compiled=True)
    risk_n, dist_n = along_path(path, obs, horizon, d_min, compiled=False)
    np.testing.assert_allclose(dist_c, dist_n, rtol=1e-12, atol=1e-9)
    agree = np.abs(dist_n - d_min) > 1e-9  # the flags agree away from the exact boundary
    np.testing.assert_array_equal(risk_c[agree], risk_n[agree])
    assert kernels.path_distances(path.t, path.position, obs.position, obs.velocity).shape == (len(obstacles),)


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper/multi_vessel", "canonical/overtaking_70pct__stand_on_090"])
def test_a_pvo_run_is_the_same_with_the_reference_guided_prediction(name, monkeypatch):
    sc = load_scenario(template_path(name)).with_component("avoidance", "pvo")
    fast = usvlab.run(sc)
    monkeypatch.setattr(prediction_module, "guided", reference_guided)
    slow = usvlab.run(sc)
    assert len(fast.trajectory) == len(slow.trajectory)
    for col in ("x", "y", "psi", "u_d", "psi_d"):
        np.testing.assert_allclose(fast.trajectory[col], slow.trajectory[col], rtol=0, atol=1e-9, err_msg=col)
    assert list(fast.trajectory["mode"]) == list(slow.trajectory["mode"])
