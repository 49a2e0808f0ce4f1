"""Properties of CPA (eq. 4), risk (eq. 5) and the velocity obstacle (eqs. 6-9)."""

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from usvlab.contract.cpa import EPS_SPEED, collision_risk, cpa
from usvlab_avoidance.velocity_obstacle import (
    V1_MOVING_AWAY,
    V2_PASS_B_TO_STARBOARD,
    V3_PASS_B_TO_PORT,
    domain_radius_b,
    in_total_velocity_obstacle,
    in_velocity_obstacle,
    partition,
)

coord = st.floats(-500, 500, allow_nan=False)
vel = st.floats(-10, 10, allow_nan=False)
points = st.tuples(coord, coord).map(np.array)
vels = st.tuples(vel, vel).map(np.array)
angles = st.floats(-math.pi, math.pi)


def rot(theta):
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


def brute_force_min_distance(pa, va, pb, vb, t_end=400.0, n=200001):
    t = np.linspace(0.0, t_end, n)
    d = (pa - pb)[None, :] + (va - vb)[None, :] * t[:, None]
    return np.hypot(d[:, 0], d[:, 1]).min()


@given(points, vels, points, vels, st.floats(5.0, 60.0))
def test_vo_proposition(pa, va, pb, vb, radius):
    """Outside VO_A|B: future d_CPA >= r_A + r_B; inside: d_CPA < r_A + r_B with t_CPA >= 0."""
    assume(np.hypot(*(pb - pa)) > radius)  # A starts outside the position obstacle
    t, d = cpa(pa, va, pb, vb, future_only=True)
    inside = bool(in_velocity_obstacle(pa, va, pb, vb, radius))
    if inside:
        assert d < radius and t >= 0.0
    else:
        assert d >= radius - 1e-9
    # the ray geometry agrees with a brute-force search along the future trajectories
    assume(abs(d - radius) > 1e-3 * radius and t < 300.0)
    brute = brute_force_min_distance(pa, va, pb, vb)
    assert (brute < radius) == inside


@given(points, vels, points, vels)
def test_cpa_matches_eq4_and_is_the_minimum(pa, va, pb, vb):
    dv = va - vb
    assume(np.hypot(*dv) > 1e-3)
    t, d = cpa(pa, va, pb, vb)
    assert math.isclose(t, float((pb - pa) @ dv / (dv @ dv)), rel_tol=1e-9, abs_tol=1e-9)
    assert math.isclose(d, float(np.hypot(*((pa + va * t) - (pb + vb * t)))), rel_tol=1e-9, abs_tol=1e-6)
    for dt in (-1.0, 1.0):  # nothing is closer than the CPA
        q = (pa + va * (t + dt)) - (pb + vb * (t + dt))
        assert np.hypot(*q) >= d - 1e-9


@given(points, vels, points, vels, points, angles)
def test_cpa_invariant_under_translation_and_rotation(pa, va, pb, vb, shift, theta):
    """Invariant up to the rounding of the moved inputs, amplified by the conditioning of eq. (4).

    Rounding perturbs the relative velocity by about ``dv_err`` and the relative position by
    ``dp_err``; ``t_CPA = dp . dv / |dv|^2`` then moves by up to ``(|dp| dv_err + |dv| dp_err) / |dv|^2``,
    which is large when the velocities are nearly equal: the time to CPA of two ships on almost
    the same velocity is ill-conditioned, the distance much less so.  Near the equal-velocity
    threshold ``EPS_SPEED`` one side may count as "equal" and the other not: excluded.
    """
    eps = np.finfo(float).eps
    dv, dp = float(np.hypot(*(va - vb))), float(np.hypot(*(pb - pa)))
    assume(dv == 0.0 or dv > 1e3 * EPS_SPEED)
    R = rot(theta)
    t0, d0 = cpa(pa, va, pb, vb)
    t1, d1 = cpa(R @ pa + shift, R @ va, R @ pb + shift, R @ vb)
    dv_err = 8 * eps * (np.hypot(*va) + np.hypot(*vb))
    dp_err = 8 * eps * (np.hypot(*pa) + np.hypot(*pb) + 2 * np.hypot(*shift))
    t_tol = 1e-6 + ((dp * dv_err + dv * dp_err) / dv**2 if dv > 0 else 0.0)
    assert abs(t0 - t1) <= t_tol + 1e-6 * abs(t0)
    assert abs(d0 - d1) <= 1e-6 * (1 + d0) + dv * t_tol + dp_err


def test_cpa_time_is_ill_conditioned_for_nearly_equal_velocities():
    """The case hypothesis once found: 1e-6 m/s of relative speed almost perpendicular to the line
    of sight; rotating the scene changes t_CPA by far more than 1e-6 s, within the bound above."""
    pa, pb = np.array([0.0, 0.0]), np.array([100.0, 0.0])
    va, vb = np.array([5.0, 3.0]), np.array([5.0, 3.0 + 1e-6])
    t0, _ = cpa(pa, va, pb, vb)
    assert t0 == pytest.approx(0.0, abs=1e-6)
    spread = [cpa(rot(th) @ pa, rot(th) @ va, rot(th) @ pb, rot(th) @ vb)[0] for th in np.linspace(-3, 3, 61)]
    bound = (100.0 * 8 * np.finfo(float).eps * 12) / 1e-12
    assert 1e-3 < max(abs(t) for t in spread) <= bound


@given(points, vels, points, vels)
def test_cpa_symmetric_in_a_and_b(pa, va, pb, vb):
    t0, d0 = cpa(pa, va, pb, vb)
    t1, d1 = cpa(pb, vb, pa, va)
    assert math.isclose(t0, t1, rel_tol=1e-9, abs_tol=1e-9)
    assert math.isclose(d0, d1, rel_tol=1e-9, abs_tol=1e-9)


@given(points, vels, points)
def test_equal_velocities_give_present_distance(pa, v, pb):
    t, d = cpa(pa, v, pb, v)
    assert t == 0.0
    assert math.isclose(d, float(np.hypot(*(pb - pa))), rel_tol=1e-12, abs_tol=1e-12)


def test_risk_condition_eq5():
    assert collision_risk(10.0, 5.0, 50.0, 20.0)
    assert not collision_risk(-1.0, 5.0, 50.0, 20.0)  # already past the CPA
    assert not collision_risk(60.0, 5.0, 50.0, 20.0)  # too far in the future
    assert not collision_risk(10.0, 25.0, 50.0, 20.0)  # passes clear
    # the bounds of eq. (5) are inclusive: t_CPA = 0 (the closest approach is now), t_CPA = t_max, d_CPA = d_min
    assert collision_risk(0.0, 5.0, 50.0, 20.0)
    assert collision_risk(50.0, 20.0, 50.0, 20.0)
    assert not collision_risk(np.nextafter(0.0, -1.0), 5.0, 50.0, 20.0)
    assert not collision_risk(np.nextafter(50.0, 51.0), 5.0, 50.0, 20.0)
    assert not collision_risk(10.0, np.nextafter(20.0, 21.0), 50.0, 20.0)
    assert collision_risk(np.array([0.0, -1.0]), np.array([5.0, 5.0]), 50.0, 20.0).dtype == np.bool_
    assert domain_radius_b(20.0, 8.0) == 12.0  # eq. (6) with Table 2: r_A + r_B = d_min


@given(points, vels, points, vels, st.floats(5.0, 40.0), st.floats(5.0, 100.0))
def test_truncated_vo_is_subset_and_matches_risk_horizon(pa, va, pb, vb, radius, horizon):
    assume(np.hypot(*(pb - pa)) > radius)
    full = bool(in_velocity_obstacle(pa, va, pb, vb, radius))
    trunc = bool(in_velocity_obstacle(pa, va, pb, vb, radius, horizon))
    assert not trunc or full
    t, _ = cpa(pa, va, pb, vb)
    if full and t <= horizon:
        assert trunc


@given(st.lists(st.tuples(points, vels), min_size=1, max_size=5), st.lists(vels, min_size=1, max_size=20))
def test_tvo_is_the_union(obstacles, candidates):
    pa = np.zeros(2)
    pb = np.array([o[0] for o in obstacles])
    vb = np.array([o[1] for o in obstacles])
    va = np.array(candidates)
    tvo = in_total_velocity_obstacle(pa, va, pb, vb, 20.0)
    for i, v in enumerate(va):
        assert tvo[i] == any(bool(in_velocity_obstacle(pa, v, pb[j], vb[j], 20.0)) for j in range(len(pb)))


def test_partition_of_a_head_on_encounter():
    # own ship at the origin heading north, target 200 m ahead heading south
    pa, pb, vb = np.zeros(2), np.array([200.0, 0.0]), np.array([-3.0, 0.0])
    starboard = np.array([4 * math.cos(0.5), 4 * math.sin(0.5)])  # turned to starboard (east)
    port = np.array([4 * math.cos(-0.5), 4 * math.sin(-0.5)])
    away = np.array([-4.0, 0.0])
    assert partition(pa, starboard, pb, vb) == V3_PASS_B_TO_PORT
    assert partition(pa, port, pb, vb) == V2_PASS_B_TO_STARBOARD
    assert partition(pa, away, pb, np.zeros(2)) == V1_MOVING_AWAY
    assert in_velocity_obstacle(pa, np.array([4.0, 0.0]), pb, vb, 20.0)
    assert not in_velocity_obstacle(pa, starboard, pb, vb, 20.0)


@pytest.mark.parametrize("theta", [0.0, 1.0, -2.5])
def test_partition_rotates_with_the_scene(theta):
    R = rot(theta)
    pa, pb, vb = np.zeros(2), np.array([150.0, 40.0]), np.array([-2.0, 1.0])
    vs = [np.array([4 * math.cos(a), 4 * math.sin(a)]) for a in np.linspace(-math.pi, math.pi, 25)]
    for v in vs:
        assert partition(pa, v, pb, vb) == partition(R @ pa, R @ v, R @ pb, R @ vb)
