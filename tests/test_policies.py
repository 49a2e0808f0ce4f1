"""Avoidance policies in isolation: contracts, invariants, compiled vs reference paths."""

import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from usvlab import GuidanceCommand, Obstacles
from usvlab.contract.integrators import semi_implicit_euler
from usvlab.contract.kinematics import course_velocity, wrap_angle
from usvlab.contract.rollout import ReferenceRollout
from usvlab.sim.vessel import RunSettings, bound_policy
from usvlab_avoidance.prediction import ClosedLoopPrediction
from usvlab_avoidance.sbg_srf import radial_compensation
from usvlab_avoidance.screening import transient_distances
from usvlab_avoidance.velocity_obstacle import in_total_velocity_obstacle


def make(registry, name, **params):
    # use_compiled=False: the numpy reference everywhere, the rollout included
    return bound_policy(registry, name, params, settings=RunSettings(compiled_rollout=params.get("use_compiled", True)))


def command(u, psi):
    return GuidanceCommand(np.array([u]), np.array([psi]), np.zeros(1), np.zeros(1))


def obstacles(pos, vel):
    pos, vel = np.atleast_2d(np.asarray(pos, float)), np.atleast_2d(np.asarray(vel, float))
    return Obstacles(tuple(f"OB{i}" for i in range(len(pos))), pos, vel, np.full(len(pos), 8.0))


POLICIES = ["vo", "pvo", "sbg_srf", "none"]
coord = st.floats(-300, 300)
scene = st.tuples(
    st.floats(-math.pi, math.pi),  # own heading
    st.floats(1.0, 6.0),  # own speed
    st.lists(st.tuples(coord, coord, st.floats(-math.pi, math.pi), st.floats(0.0, 5.0)), min_size=1, max_size=4),
)


@pytest.mark.parametrize("name", POLICIES)
@given(heading=st.floats(-math.pi, math.pi), u=st.floats(0.5, 7.0), psi_d=st.floats(-math.pi, math.pi))
@settings(max_examples=25)
def test_no_obstacle_returns_guidance_command(shared_registry, name, heading, u, psi_d):
    pol = make(shared_registry, name)
    d = pol.decide(0.0, np.array([0.0, 0.0, heading]), np.array([u, 0.0, 0.0]), Obstacles.empty(), command(u, psi_d))
    assert d.speed == u and d.heading == psi_d and d.mode == "path_following"


@pytest.mark.parametrize("name", ["vo", "pvo", "sbg_srf"])
def test_far_obstacle_means_path_following(shared_registry, name):
    pol = make(shared_registry, name)
    obs = obstacles([[1000.0, 1000.0]], [[0.0, 1.0]])
    d = pol.decide(0.0, np.array([0.0, 0.0, 0.0]), np.array([4.0, 0.0, 0.0]), obs, command(4.0, 0.0))
    assert (d.speed, d.heading, d.mode) == (4.0, 0.0, "path_following")


@pytest.mark.parametrize("name", ["vo", "pvo"])
def test_head_on_turns_to_starboard(shared_registry, name):
    pol = make(shared_registry, name)
    obs = obstacles([[200.0, 0.0]], [[-3.0, 0.0]])
    d = pol.decide(0.0, np.array([0.0, 0.0, 0.0]), np.array([4.0, 0.0, 0.0]), obs, command(4.0, 0.0))
    assert d.mode == "avoiding" and d.heading > 0.0
    assert pol.encounter("OB0") == "head_on"


def rotate_scene(theta, own_heading, u, obs_list):
    R = np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])
    pos = np.array([[o[0], o[1]] for o in obs_list])
    vel = course_velocity([o[3] for o in obs_list], [o[2] for o in obs_list])
    return (np.array([0.0, 0.0, wrap_angle(own_heading + theta)]), obstacles(pos @ R.T, vel @ R.T))


def on_a_sector_boundary(heading, o, tol=1e-6):
    """The obstacle sits on a boundary of the encounter sectors (bearings or course difference)."""
    bearing = math.degrees(math.atan2(o[1], o[0]) - heading) % 360.0
    back = math.degrees(math.atan2(-o[1], -o[0]) - o[2]) % 360.0  # own ship seen from the obstacle
    diff = abs(math.degrees(math.remainder(heading - o[2], 2 * math.pi)))
    edges = (0.0, 10.0, 112.5, 247.5, 350.0, 360.0)
    return any(abs(bearing - e) < tol or abs(back - e) < tol for e in edges) or abs(diff - 170.0) < tol or abs(diff - 180.0) < tol


@pytest.mark.parametrize("name", ["vo", "pvo", "sbg_srf"])
@given(scene, st.floats(-math.pi, math.pi))
@settings(max_examples=30)
def test_choice_rotates_with_the_scene(shared_registry, name, sc, theta):
    heading, u, obs_list = sc
    assume(all(math.hypot(o[0], o[1]) > 25.0 for o in obs_list))
    assume(not any(on_a_sector_boundary(heading, o) for o in obs_list))  # where rounding decides the encounter
    if name == "sbg_srf":
        # away from SRF's switching surface sigma_dot = 0, where any rounding decides the mode
        near = min(obs_list, key=lambda o: math.hypot(o[0], o[1]))
        rel_v = course_velocity(u, heading) - course_velocity(near[3], near[2])
        assume(abs(-(near[0] * rel_v[0] + near[1] * rel_v[1]) / math.hypot(near[0], near[1])) > 1e-6)
    pol_a, pol_b = make(shared_registry, name), make(shared_registry, name)
    nu = np.array([u, 0.0, 0.0])
    eta0, obs0 = rotate_scene(0.0, heading, u, obs_list)
    eta1, obs1 = rotate_scene(theta, heading, u, obs_list)
    d0 = pol_a.decide(0.0, eta0, nu, obs0, command(u, heading))
    d1 = pol_b.decide(0.0, eta1, nu, obs1, command(u, wrap_angle(heading + theta)))
    assert d0.mode == d1.mode
    assert d0.speed == pytest.approx(d1.speed, abs=1e-9)
    assert abs(wrap_angle(d1.heading - d0.heading - theta)) < 1e-6


@pytest.mark.parametrize("name", ["vo", "pvo"])
@given(scene)
@settings(max_examples=40)
def test_choice_is_outside_the_tvo_whenever_a_free_candidate_exists(shared_registry, name, sc):
    heading, u, obs_list = sc
    pol = make(shared_registry, name)
    eta, obs = rotate_scene(0.0, heading, u, obs_list)
    d = pol.decide(0.0, eta, np.array([u, 0.0, 0.0]), obs, command(u, heading))
    if d.mode in pol.passive_modes:  # no search: the command passed through (following the path, or standing on)
        assert pol.last is None or d.mode == "path_following"
        return
    grid_v = course_velocity(pol.grid_speeds, eta[2] + pol.grid_offsets)
    tvo = in_total_velocity_obstacle(eta[:2], grid_v, obs.position, obs.velocity, pol.radius, pol.horizon)
    chosen = in_total_velocity_obstacle(
        eta[:2], course_velocity(d.speed, d.heading)[None, :], obs.position, obs.velocity, pol.radius, pol.horizon
    )[0]
    if pol.last["free"].any():
        assert d.mode == "avoiding" and not chosen
        assert pol.last["free"][pol.last["index"]]
    else:
        assert d.mode == "no_free_velocity"
    assert not (pol.last["free"] & tvo).any()  # V_c never holds a velocity inside the TVO


@pytest.mark.parametrize("name", ["vo", "pvo"])
def test_policy_answers_when_no_candidate_is_free(shared_registry, name):
    # inside the position obstacle of two vessels: every velocity is in the TVO
    pol = make(shared_registry, name)
    obs = obstacles([[10.0, 0.0], [-10.0, 5.0]], [[-1.0, 0.0], [1.0, 0.0]])
    d = pol.decide(0.0, np.array([0.0, 0.0, 0.0]), np.array([3.0, 0.0, 0.0]), obs, command(3.0, 0.0))
    assert d.mode == "no_free_velocity"
    assert not pol.last["free"].any()
    assert math.isfinite(d.speed) and math.isfinite(d.heading)
    # the fallback takes the candidate whose predicted closest approach to its nearest obstacle is largest
    eta, nu = np.array([0.0, 0.0, 0.0]), np.array([3.0, 0.0, 0.0])
    _, future = pol.screen(eta, nu, obs, pol.grid_speeds, wrap_angle(pol.grid_offsets))
    _, chosen = pol.screen(eta, nu, obs, np.array([d.speed]), np.array([d.heading]))
    assert chosen[0] == pytest.approx(future.max(), abs=1e-6)
    assert chosen[0] > 9.0  # the obstacle 10 m ahead closes in at 1 m/s and no course in the window runs away from it


@given(scene)
@settings(max_examples=30)
def test_early_stopping_search_equals_exhaustive_search(shared_registry, sc):
    heading, u, obs_list = sc
    eta, obs = rotate_scene(0.0, heading, u, obs_list)
    nu = np.array([u, 0.05, 0.01])
    a = make(shared_registry, "pvo").decide(0.0, eta, nu, obs, command(u, heading))
    b = make(shared_registry, "pvo", exhaustive_search=True).decide(0.0, eta, nu, obs, command(u, heading))
    assert (a.speed, a.heading, a.mode) == (b.speed, b.heading, b.mode)


@pytest.mark.parametrize("name", ["vo", "pvo"])
@given(scene)
@settings(max_examples=25)
def test_compiled_kernels_agree_with_numpy_reference(shared_registry, name, sc):
    heading, u, obs_list = sc
    eta, obs = rotate_scene(0.0, heading, u, obs_list)
    nu = np.array([u, -0.1, 0.02])
    fast, ref = make(shared_registry, name), make(shared_registry, name, use_compiled=False)
    a = fast.decide(0.0, eta, nu, obs, command(u, heading))
    b = ref.decide(0.0, eta, nu, obs, command(u, heading))
    assert (a.speed, a.mode) == (b.speed, b.mode)
    assert a.heading == pytest.approx(b.heading, abs=1e-12)
    if fast.last is not None:
        np.testing.assert_array_equal(fast.last["free"], ref.last["free"])


@given(
    u=st.floats(0.0, 8.0),
    v=st.floats(-1.0, 1.0),
    r=st.floats(-0.3, 0.3),
    psi=st.floats(-math.pi, math.pi),
    speeds=st.lists(st.floats(0.0, 8.0), min_size=1, max_size=30),
    offsets=st.lists(st.floats(-1.6, 1.6), min_size=30, max_size=30),
)
@settings(max_examples=40)
def test_compiled_rollout_equals_reference_rollout(shared_registry, u, v, r, psi, speeds, offsets):
    plant = shared_registry.make("plant", "fossen3dof")
    ctl = shared_registry.make("controller", "pd")
    ctl.bind(plant)
    fast = shared_registry.closed_loop_rollout(plant, ctl, "semi_implicit_euler")
    assert fast is not None
    eta0, nu0 = np.array([3.0, -7.0, psi]), np.array([u, v, r])
    s = np.array(speeds)
    c = psi + np.array(offsets[: len(s)])
    reference = ReferenceRollout(ctl, lambda e, n, tau, h: semi_implicit_euler(plant, e, n, tau, h))
    for speed_tolerance in (math.inf, 0.3):  # the heading's settling alone, and with the speed's
        a = fast(eta0, nu0, s, c, 0.1, math.radians(1.0), 150, speed_tolerance=speed_tolerance)
        b = reference(eta0, nu0, s, c, 0.1, math.radians(1.0), 150, speed_tolerance=speed_tolerance)
        np.testing.assert_array_equal(a.t, b.t)
        assert a.steps == b.steps
        np.testing.assert_allclose(a.eta, b.eta, atol=1e-8)
        np.testing.assert_allclose(a.nu, b.nu, atol=1e-10)


@given(u=st.floats(1.0, 6.0), change=st.floats(0.5, 2.0), sign=st.sampled_from([-1.0, 1.0]), psi=st.floats(-3.0, 3.0))
@settings(max_examples=25)
def test_a_speed_tolerance_rolls_a_speed_change_on_until_the_speed_has_settled(shared_registry, u, change, sign, psi):
    """A change of speed alone is accomplished at once by the heading's criterion (``t_i = 0``, the present speed);
    with a speed tolerance the loop runs until the surge speed is within it of the candidate's, or to the cap."""
    plant = shared_registry.make("plant", "fossen3dof")
    ctl = shared_registry.make("controller", "pd")
    ctl.bind(plant)
    fast = shared_registry.closed_loop_rollout(plant, ctl, "semi_implicit_euler")
    assert fast is not None
    target = max(u + sign * change, 0.0)
    assume(abs(target - u) > 0.3)
    eta0, nu0 = np.array([0.0, 0.0, psi]), np.array([u, 0.0, 0.0])
    speeds, headings = np.array([target]), np.array([psi])
    plain = fast(eta0, nu0, speeds, headings, 0.1, math.radians(1.0), 150)
    assert plain.t[0] == 0.0 and plain.nu[0, 0] == u
    settled = fast(eta0, nu0, speeds, headings, 0.1, math.radians(1.0), 150, speed_tolerance=0.3)
    assert settled.t[0] > 0.0
    assert abs(settled.nu[0, 0] - target) < 0.3 or settled.t[0] == pytest.approx(15.0)
    assert abs(settled.nu[0, 0] - target) < abs(u - target)  # on its way to the candidate's speed


@given(u=st.floats(1.0, 6.0), psi=st.floats(-3.0, 3.0), offsets=st.lists(st.floats(-1.5, 1.5), min_size=4, max_size=4))
@settings(max_examples=25)
def test_pvo_predicts_a_change_of_speed_alone_until_the_speed_settles(shared_registry, u, psi, offsets):
    """``speed_tolerance``: a candidate keeping the present heading is rolled on until its speed is within the
    tolerance (or to the cap); every candidate that turns is predicted as with the paper's criterion."""
    plant = shared_registry.make("plant", "fossen3dof")
    ctl = shared_registry.make("controller", "pd")
    ctl.bind(plant)
    fast = shared_registry.closed_loop_rollout(plant, ctl, "semi_implicit_euler")
    assert fast is not None
    paper = ClosedLoopPrediction.of(fast, 0.1, 1.0, 15.0, False)
    settled = ClosedLoopPrediction.of(fast, 0.1, 1.0, 15.0, False, 0.3)
    eta, nu = np.array([0.0, 0.0, psi]), np.array([u, 0.0, 0.0])
    speeds = np.array([u, u - 0.8, u + 1.5, *(u + np.arange(4) - 1.5)])
    courses = np.array([psi, psi, psi, *(psi + np.array(offsets))])
    t_a, p_a, v_a = paper(eta, nu, speeds, courses)
    t_b, p_b, v_b = settled(eta, nu, speeds, courses)
    # both from the same rollouts (the land screen's and the traffic's predictions of one grid)
    pair = settled.paired(eta, nu, speeds, courses)
    for got, want in zip((*pair[0], *pair[1]), (t_b, p_b, v_b, t_a, p_a, v_a)):
        np.testing.assert_array_equal(got, want)
    turns = t_a > 0.0
    np.testing.assert_array_equal(t_a[turns], t_b[turns])
    np.testing.assert_array_equal(p_a[turns], p_b[turns])
    assert t_a[0] == t_b[0] == 0.0  # no change at all
    for i in (1, 2):  # speed alone: at once and at the present speed before, at (or towards) the candidate's now
        assert t_a[i] == 0.0 and np.hypot(*v_a[i]) == pytest.approx(u)
        assert t_b[i] > 0.0
        assert abs(np.hypot(*v_b[i]) - speeds[i]) < 0.3 + 1e-9 or t_b[i] == pytest.approx(15.0)


@given(
    start=st.tuples(coord, coord),
    heading=st.floats(-math.pi, math.pi),
    speeds=st.lists(
        st.tuples(st.floats(0.0, 8.0), st.floats(0.5, 15.0), st.floats(0.2, 20.0), st.booleans()), min_size=1, max_size=3
    ),
    u0=st.floats(0.0, 8.0),
    obs=st.lists(st.tuples(coord, coord, st.floats(-5.0, 5.0), st.floats(-5.0, 5.0)), min_size=1, max_size=3),
)
@settings(max_examples=60)
def test_the_transient_screen_bounds_the_distance_of_a_monotone_change_of_speed(start, heading, speeds, u0, obs):
    """``transient_distances`` is a lower bound on the distance of every obstacle from a ship that changes its speed
    alone, monotonically (a first-order settling of time constant ``T``, or a ramp), on a held heading; and it is that
    distance exactly when the speed does not change."""
    o = obstacles([(x, y) for x, y, _, _ in obs], [(vx, vy) for _, _, vx, vy in obs])
    a, d = np.array(start), np.array([math.cos(heading), math.sin(heading)])
    tau = np.linspace(0.0, 1.0, 4001)
    ends, v_ends, t_is, truths = [], [], [], []
    for u1, t_i, time_constant, ramp in speeds:
        t = tau * t_i
        if ramp:  # u0 to u1 at a constant rate over t_i
            s_along, u_end = u0 * t + 0.5 * (u1 - u0) * t * t / t_i, u1
        else:
            s_along = u1 * t + (u0 - u1) * time_constant * (1.0 - np.exp(-t / time_constant))
            u_end = u1 + (u0 - u1) * math.exp(-t_i / time_constant)
        own = a[None, :] + s_along[:, None] * d[None, :]
        rel = own[:, None, :] - (o.position[None, :, :] + o.velocity[None, :, :] * t[:, None, None])
        truths.append(np.hypot(rel[..., 0], rel[..., 1]).min(axis=0))
        ends.append(own[-1])
        v_ends.append(u_end * d)
        t_is.append(t_i)
    bound = transient_distances(a, u0 * d, np.array(t_is), np.array(ends), np.array(v_ends), o)
    assert bound.shape == (len(speeds), len(obs))
    assert (bound <= np.array(truths) + 1e-6).all()
    # a speed held: the uniform motion itself, its closest point found between the samples
    same = transient_distances(a, u0 * d, np.array([10.0]), (a + 10.0 * u0 * d)[None, :], (u0 * d)[None, :], o)
    t = tau * 10.0
    rel = (a[None, :] + (u0 * t)[:, None] * d[None, :])[:, None, :] - (
        o.position[None, :, :] + o.velocity[None, :, :] * t[:, None, None]
    )
    sampled = np.hypot(rel[..., 0], rel[..., 1]).min(axis=0)
    reach = (u0 + np.hypot(o.velocity[:, 0], o.velocity[:, 1])) * 10.0 / 4000
    assert (same[0] <= sampled + 1e-9).all() and (same[0] >= sampled - reach - 1e-9).all()


def test_the_transient_screen_of_a_ship_moving_with_the_obstacle_is_their_distance():
    """No relative motion over the transient: the distance now, for every ``t_i``."""
    o = obstacles([[30.0, 40.0]], [[1.0, 2.0]])
    v = np.array([1.0, 2.0])
    got = transient_distances(np.zeros(2), v, np.array([1.0, 7.5]), np.array([v * 1.0, v * 7.5]), np.array([v, v]), o)
    np.testing.assert_allclose(got, [[50.0], [50.0]])


def crossing_mid_transient(policy, eta, nu, speed):
    """A vessel crossing the own ship's track at 6 m/s, at the own ship's predicted position half way through its
    slow-down to ``speed``: clear now and from ``t_i`` on."""
    t_i, p_i, v_i = policy.predict(eta, nu, np.array([speed]), np.array([float(eta[2])]))
    assert t_i[0] > 3.0  # rolled on: the speed takes seconds to settle
    half = p_i[0] * 0.5
    o = obstacles([[half[0], half[1] + 6.0 * t_i[0] / 2]], [[0.0, -6.0]])
    assert np.hypot(*o.position[0]) > 20.0  # clear now
    risk_from_t_i, _ = policy.risk.screen((t_i, p_i, v_i), o)
    assert not risk_from_t_i[0]  # from t_i on the vessel is past and opening
    return o


def test_pvo_screens_the_transient_of_a_change_of_speed_alone(shared_registry):
    """A vessel crossing the own ship's track while it slows down, unseen by the paper's screen from ``t_i``: the
    slow-down is rolled on to its settled speed (``speed_tolerance``) and its transient screened."""
    eta, nu = np.array([0.0, 0.0, 0.0]), np.array([4.0, 0.0, 0.0])
    pvo = make(shared_registry, "pvo", speed_tolerance=0.3)
    speeds, courses = np.array([2.0]), np.array([0.0])
    o = crossing_mid_transient(pvo, eta, nu, 2.0)
    f, closest = pvo.screen(eta, nu, o, speeds, courses)
    assert f[0] and closest[0] <= 20.0


def test_pvo_screens_the_transient_of_the_guidance_commands_change_of_speed(shared_registry):
    """The guidance command slows the ship on its heading (no route: the command is predicted as a constant course)
    while a vessel crosses mid-transient: with ``speed_tolerance`` the command is at risk and pvo avoids, where from
    ``t_i`` on it is clear."""
    eta, nu = np.array([0.0, 0.0, 0.0]), np.array([4.0, 0.0, 0.0])
    pvo = make(shared_registry, "pvo", speed_tolerance=0.3)
    o = crossing_mid_transient(pvo, eta, nu, 2.0)
    d = pvo.decide(0.0, eta, nu, o, command(2.0, 0.0))
    assert d.mode != "path_following"


def test_no_compiled_rollout_for_other_integrators(shared_registry):
    plant = shared_registry.make("plant", "fossen3dof")
    ctl = shared_registry.make("controller", "pd")
    assert shared_registry.closed_loop_rollout(plant, ctl, "rk4") is None


def test_pvo_prediction_differs_from_linear_prediction(shared_registry):
    """PVO's rollout puts the ship where the dynamics take it, not where eq. (13) does (Fig. 7)."""
    pvo, vo = make(shared_registry, "pvo"), make(shared_registry, "vo")
    eta, nu = np.array([0.0, 0.0, 0.0]), np.array([4.0, 0.0, 0.0])
    s, c = np.array([4.0, 4.0]), np.array([0.0, 1.0])
    t_p, p_p, v_p = pvo.predict(eta, nu, s, c)
    t_l, p_l, v_l = vo.predict(eta, nu, s, c)
    assert t_p[0] == 0.0 and t_p[1] > 1.0 and np.all(t_l == 0.0)
    assert p_p[1, 0] > 1.0 and p_p[1, 1] > 0.0  # advanced and drifted to starboard during the turn
    # heading reached, but the velocity lags it by the sideslip of the turn (sway to port in a starboard turn)
    assert 0.5 < math.atan2(v_p[1, 1], v_p[1, 0]) < 1.0
    assert np.allclose(v_l[1], [4 * math.cos(1.0), 4 * math.sin(1.0)]) and np.allclose(p_l, 0.0)


@given(U=st.floats(0.5, 8.0), v0=st.floats(-5.0, 5.0), e=st.floats(-30.0, 30.0), lookahead=st.floats(5.0, 80.0))
def test_srf_compensation_solves_its_quadratic(U, v0, e, lookahead):
    k = radial_compensation(U, v0, e, lookahead)
    if abs(v0) >= U:
        assert math.isinf(k) or v0 == 0.0
        return
    assume(abs(v0) > 1e-6)
    assert math.copysign(1.0, k) == math.copysign(1.0, v0)
    # the extra radial speed U k / sqrt(Delta^2 + (e + k)^2) equals v0
    assert U * k / math.hypot(lookahead, e + k) == pytest.approx(v0, rel=1e-6, abs=1e-9)


def test_srf_keeps_the_obstacle_to_port_in_head_on(shared_registry):
    pol = make(shared_registry, "sbg_srf")
    obs = obstacles([[30.0, 0.0]], [[-3.0, 0.0]])
    d = pol.decide(0.0, np.array([0.0, 0.0, 0.0]), np.array([4.0, 0.0, 0.0]), obs, command(4.0, 0.0))
    assert d.mode == "collision_avoidance" and d.heading > 0.0 and pol.lam == -1.0


def test_srf_switches_only_inside_the_switching_radius(shared_registry):
    pol = make(shared_registry, "sbg_srf")
    obs = obstacles([[45.0, 0.0]], [[-3.0, 0.0]])
    d = pol.decide(0.0, np.array([0.0, 0.0, 0.0]), np.array([4.0, 0.0, 0.0]), obs, command(4.0, 0.0))
    assert d.mode == "path_following"
    # moving away inside r_m: path following does not decrease the distance
    obs = obstacles([[-30.0, 0.0]], [[-3.0, 0.0]])
    d = pol.decide(0.0, np.array([0.0, 0.0, 0.0]), np.array([4.0, 0.0, 0.0]), obs, command(4.0, 0.0))
    assert d.mode == "path_following"


def test_colreg_constraints_are_relaxed_in_the_documented_order(shared_registry):
    """Precedence: the rule-8 minimum, the side constraints, then everything but the VOs, safety first (rule 2(b))."""
    pol = make(shared_registry, "pvo")
    eta, nu = np.array([0.0, 0.0, 0.0]), np.array([5.0, 0.0, 0.0])
    obs = Obstacles(("A",), np.array([[200.0, 0.0]]), np.array([[-5.0, 0.0]]), np.array([8.0]))  # head-on: give way
    restricted, no_port = np.array([True]), np.array([True])
    free = pol._search(eta, nu, obs, command(5.0, 0.0), restricted, no_port, True)
    assert free.mode == "avoiding" and math.degrees(free.heading) >= 30.0 - 1e-9  # all constraints hold
    port_only = pol.grid_offsets < -1e-9

    pol.free_velocities = lambda p_a, v, o, side: port_only.copy()  # pretend every starboard velocity is in a VO
    relaxed = pol._search(eta, nu, obs, command(5.0, 0.0), restricted, no_port, True)
    assert relaxed.mode == "avoiding" and relaxed.heading < 0.0  # the side constraints gave way to safety


def test_give_way_duty_takes_precedence_over_standing_on():
    """Head-on target (give way) and a crossing target from port (stand on): act for the first at once, to starboard."""
    from pathlib import Path

    import usvlab

    path = Path(__file__).resolve().parents[1] / "scenarios" / "canonical" / "head_on__stand_on_090.yaml"
    r = usvlab.run(path)
    m, df = r.metrics, r.trajectory
    assert m.avoidance_onset_time == 0.0
    assert {e["role"] for e in m.encounters.values()} == {"give_way", "stand_on"}
    decisions = df[df["searched"]]
    assert math.degrees(decisions["psi_d"].iloc[0]) >= 30.0 - 1e-6
    # no decision turns to port of the heading the give-way duty began with (the compliance metric's reference;
    # a review may turn back towards it from the first, larger alteration)
    start = float(decisions["psi"].iloc[0])
    assert (np.degrees(wrap_angle(decisions["psi_d"] - start)) > -1.0).all()
    assert (np.degrees(wrap_angle(df["psi"] - start))[df["avoiding"]] > -5.0).all()


def test_a_policy_sees_the_route_and_the_active_leg_as_the_guidance_does(tmp_path):
    """A policy meaning "45 deg to starboard of the path" can say it: the context holds the route and
    every command the active leg's bearing (an L-shaped route: the second leg heads east)."""
    import usvlab
    from usvlab.app import api
    from usvlab.sim.registry import make_registry

    seen = []

    class OffPath(usvlab.AvoidancePolicy):
        kind = "off_path"

        def decide(self, t, eta, nu, obstacles, command):
            route = self.context.route
            seen.append((route.copy(), float(command.path_angle[0]), route.flags.writeable))
            if 5.0 <= t < 5.05:  # one sample 45 deg to starboard of the path
                off = float(command.path_angle[0]) + math.radians(45)
                return usvlab.AvoidanceDecision(float(command.speed[0]), off, "avoiding")
            return self.passes_through(command)

    class Plugin:
        @usvlab.hookimpl
        def usvlab_register_avoidance(self, register):
            register(OffPath)

    reg = make_registry([Plugin()])
    sc = usvlab.resolve_scenario(
        {
            "name": "l_route", "duration": 60.0,
            "own_ship": {"position": [0.0, 0.0], "heading": 0.0, "speed": 4.0, "waypoints": [[0, 0], [60, 0], [60, 300]]},
            "obstacles": [], "components": {"avoidance": {"kind": "off_path"}},
        },
        registry=reg,
    )  # fmt: skip
    res = api.run(sc, registry=reg)
    assert np.array_equal(seen[0][0], [[0, 0], [60, 0], [60, 300]])
    angles = {round(a, 6) for _, a, _ in seen}
    assert angles == {0.0, round(math.pi / 2, 6)}  # north on the first leg, east on the second
    assert seen[-1][1] == pytest.approx(math.pi / 2) and not any(w for _, _, w in seen)  # the route is read-only
    df = res.trajectory
    assert df.loc[df["t"].sub(5.0).abs() < 1e-9, "psi_d"].iloc[0] == pytest.approx(math.radians(45))
