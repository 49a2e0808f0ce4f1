"""Properties aimed at the boundaries: the VO cone's edges, equal velocities, the disc, the COLREG sectors.

Uniformly drawn scenes almost never land near a boundary, so a VO shrunk by a few per cent, or a
sector edge moved by a degree, passes them (the reviewer's finding).  The strategies here build
the boundary cases on purpose:

* near-tangent relative velocities: at ``asin((r_A + r_B) / |p|) +- epsilon`` from the line of
  sight, on both edges of the cone, inside and outside, closing and receding;
* equal velocities: ``|v_A - v_B|`` of 0, ~1e-12 and either side of :data:`usvlab.contract.cpa.EPS_SPEED`;
* the own ship on the disc ``|p| = r_A + r_B`` and the truncated cone's horizon at the time of entry;
* exact lattice scenes (integer positions, power-of-two speeds, quarter turns) in which eq. (4) is
  computed without rounding: tangency ``d_CPA = r``, ``t_CPA = t_max``, ``t_CPA = 0`` exactly;
* relative bearings and course differences at 0/360, 10, 112.5, 247.5, 350 and 180 +- 10 deg
  +- epsilon, and the stand-on trigger's thresholds.

The oracle is eq. (4) in exact rational arithmetic (:class:`fractions.Fraction`) on the very
floats handed to the code, independent of :mod:`usvlab.contract.cpa`, so a wrong radius or threshold
shared by the numpy and the compiled path fails here on both.  Every property is stated once and
run on each path (``numpy``: :mod:`usvlab.contract.cpa` and :mod:`usvlab_avoidance.velocity_obstacle`;
``compiled``: the numba kernels of :mod:`usvlab_avoidance.kernels`).

Tolerance band: the floating-point result of eq. (4) is within a few ulps of the exact value
(the subtractions ``P_B - P_A`` and ``v_A - v_B`` are correctly rounded, so the errors are
relative to ``|p|``, not to the coordinates), so membership and risk must agree with the exact
definition whenever the exact distance is more than ``BAND * (r + |p|)`` from the radius
(``BAND = 1e-9``, some six orders of magnitude above the rounding).  The near-tangent strategies
stay at least 15 times the band away from the edge; on the lattice every value is exact and the
band is not needed.  See ``docs/mutation.md`` for the mutants these properties kill.
"""

from __future__ import annotations

import math
import os
from fractions import Fraction as Q

import numpy as np
import pytest
from hypothesis import Phase, assume, event, given, settings
from hypothesis import strategies as st

from usvlab.contract.colregs import (
    STILL_SPEED,
    Encounter,
    EncounterSectors,
    Role,
    StandOnTrigger,
    classify,
    role_of,
    stand_on_may_act,
)
from usvlab.contract.cpa import EPS_SPEED, collision_risk, cpa
from usvlab_avoidance import kernels
from usvlab_avoidance.velocity_obstacle import (
    V1_MOVING_AWAY,
    V2_PASS_B_TO_STARBOARD,
    V3_PASS_B_TO_PORT,
    in_total_velocity_obstacle,
    in_velocity_obstacle,
    partition,
)

BAND = 1e-9
EPS2 = Q(EPS_SPEED) ** 2

# `make mutation` sets USVLAB_MUTATION=1: a failing example is reported as found, not shrunk, so that a mutant fails in
# seconds (shrinking a failure of these multi-parameter properties can take longer than mutmut's time limit); the
# examples tried are the same (the profile, "ci" there, still decides them).
_PHASES = tuple(p for p in Phase if not (os.environ.get("USVLAB_MUTATION") and p in (Phase.shrink, Phase.explain)))


def boundary_settings(max_examples: int) -> settings:
    return settings(max_examples=max_examples, phases=_PHASES, report_multiple_bugs=not os.environ.get("USVLAB_MUTATION"))


# --------------------------------------------------------------------------------------------
# the two paths


def numpy_in_tvo(pa, v, pb, vb, radius, horizon=math.inf):
    """TVO membership ``(n,)`` of candidates ``v`` ``(n, 2)`` against obstacles ``pb``, ``vb`` ``(m, 2)``: numpy."""
    got = in_total_velocity_obstacle(pa, v, pb, vb, radius, horizon)
    assert got.dtype == np.bool_ and got.shape == (len(v),)  # a boolean mask (the policies negate it with ~)
    return got


def compiled_in_tvo(pa, v, pb, vb, radius, horizon=math.inf):
    """The same from the compiled kernel (``outside_tvo`` through its wrapper), no COLREG restriction."""
    pa, v, pb, vb = (np.asarray(x, float) for x in (pa, v, pb, vb))
    free = kernels.free_velocities(pa, v, pb, vb, radius, horizon, np.zeros(len(pb), dtype=bool))
    assert free.dtype == np.bool_ and free.shape == (len(v),)
    return ~free


def numpy_free(pa, v, pb, vb, radius, horizon, restricted):
    """``V_c``: outside the TVO and not in ``V2`` of a restricted obstacle, from the numpy functions."""
    free = ~numpy_in_tvo(pa, v, pb, vb, radius, horizon)
    if len(pb):
        side = partition(np.asarray(pa)[None, None, :], v[:, None, :], pb[None], vb[None])
        free &= ~((side == V2_PASS_B_TO_STARBOARD) & restricted[None, :]).any(axis=1)
    return free


def compiled_free(pa, v, pb, vb, radius, horizon, restricted):
    free = kernels.free_velocities(pa, v, pb, vb, radius, horizon, restricted)
    assert free.dtype == np.bool_
    return free


VO_PATHS = pytest.mark.parametrize("in_tvo", [numpy_in_tvo, compiled_in_tvo], ids=["numpy", "compiled"])
FREE_PATHS = pytest.mark.parametrize("free", [numpy_free, compiled_free], ids=["numpy", "compiled"])


def numpy_screen(p_i, v_i, t_i, p_b, v_b, d_min, t_max):
    """Eqs. (14)-(15) from ``cpa`` and ``collision_risk`` of :mod:`usvlab.contract.cpa`: ``(risk (n,), future (n,))``."""
    p_obs = p_b[None, :, :] + v_b[None, :, :] * t_i[:, None, None]
    dist = np.hypot(p_i[:, None, 0] - p_obs[..., 0], p_i[:, None, 1] - p_obs[..., 1])
    t, d = cpa(p_i[:, None, :], v_i[:, None, :], p_obs, v_b[None, :, :])
    risk = (dist <= d_min) | collision_risk(t, d, t_max, d_min)
    return np.asarray(risk.any(axis=1)), np.asarray(np.where(t > 0.0, d, dist).min(axis=1))


def compiled_screen(p_i, v_i, t_i, p_b, v_b, d_min, t_max):
    """The fused kernel ``screen_candidates``."""
    risk, future = kernels.screen(p_i, v_i, t_i, p_b, v_b, d_min, t_max)
    assert risk.dtype == np.bool_ and future.dtype == np.float64
    return risk, future


def compiled_risk_per_obstacle(p_i, v_i, t_i, p_b, v_b, d_min, t_max):
    """The per-obstacle kernel ``_risk_per_obstacle``, reduced over obstacles; it has no distance output."""
    per_obstacle = [kernels.risk_per_obstacle(p_i[i], v_i[i], float(t_i[i]), p_b, v_b, d_min, t_max) for i in range(len(p_i))]
    assert all(r.dtype == np.bool_ and r.shape == (len(p_b),) for r in per_obstacle)
    return np.array([r.any() for r in per_obstacle]), None


SCREEN_PATHS = pytest.mark.parametrize(
    "screen", [numpy_screen, compiled_screen, compiled_risk_per_obstacle], ids=["numpy", "compiled", "compiled_per_obstacle"]
)


# --------------------------------------------------------------------------------------------
# the exact oracle: eq. (4) in rational arithmetic


def q(x) -> tuple[Q, Q]:
    return Q(float(x[0])), Q(float(x[1]))


def exact_cpa(dp: tuple[Q, Q], w: tuple[Q, Q]) -> tuple[Q, Q, Q]:
    """``(t_CPA, w2, d_CPA^2)`` of eq. (4) for ``dp = P_B - P_A``, ``w = v_A - v_B``; ``|w| <= EPS_SPEED``: ``t = 0``."""
    w2 = w[0] * w[0] + w[1] * w[1]
    t = (dp[0] * w[0] + dp[1] * w[1]) / w2 if w2 > EPS2 else Q(0)
    return t, w2, dist2_at(dp, w, t)


def dist2_at(dp, w, s) -> Q:
    rx, ry = w[0] * s - dp[0], w[1] * s - dp[1]
    return rx * rx + ry * ry


def exact_vo(pa, va, pb, vb, radius, horizon=math.inf):
    """Membership by the definition and the closest distance over ``[0, horizon]`` (float, for the band).

    In ``VO`` iff A is inside the disc now, or the closest approach comes in the future (``t_CPA > 0``)
    closer than the radius, the closest point taken at ``min(t_CPA, horizon)``.
    """
    dp = (Q(float(pb[0])) - Q(float(pa[0])), Q(float(pb[1])) - Q(float(pa[1])))
    w = (Q(float(va[0])) - Q(float(vb[0])), Q(float(va[1])) - Q(float(vb[1])))
    r2 = Q(float(radius)) ** 2
    t, _, _ = exact_cpa(dp, w)
    s = max(Q(0), t if math.isinf(horizon) else min(t, Q(float(horizon))))
    d2s = dist2_at(dp, w, s)
    now2 = dp[0] ** 2 + dp[1] ** 2
    inside = now2 < r2 or (t > 0 and d2s < r2)
    return inside, math.sqrt(d2s), t


def in_band(pa, pb, radius, d_closest) -> bool:
    return abs(d_closest - radius) <= BAND * (radius + math.dist(pa, pb))


# --------------------------------------------------------------------------------------------
# strategies

coord = st.floats(-500, 500)
vel = st.floats(-10, 10)
points = st.tuples(coord, coord).map(np.array)
vels = st.tuples(vel, vel).map(np.array)
angles = st.floats(-math.pi, math.pi)
radii = st.floats(5.0, 60.0)


def unit(a: float) -> np.ndarray:
    return np.array([math.cos(a), math.sin(a)])


@st.composite
def near_tangent(draw):
    """Relative velocity at ``asin(r / |p|) -+ epsilon`` from the line of sight: just inside / outside an edge.

    ``receding`` turns it around (``pi - angle``): the same line behind A, outside whatever the distance.
    Returns ``(pa, va, pb, vb, radius, inside)`` with ``inside`` by construction.
    """
    radius = draw(radii)
    pa, los = draw(points), draw(angles)
    pb = pa + radius * draw(st.floats(1.05, 40.0)) * unit(los)
    rho = math.dist(pa, pb)  # the separation the code sees (rounded)
    phi0 = math.asin(radius / rho)
    eps = 10.0 ** draw(st.floats(-7.0, -3.0))
    inward, receding = draw(st.booleans()), draw(st.booleans())
    phi = phi0 - eps if inward else phi0 + eps
    if receding:
        phi = math.pi - phi
    side = draw(st.sampled_from([-1.0, 1.0]))  # the cone's two edges
    los_exact = math.atan2(pb[1] - pa[1], pb[0] - pa[0])
    vb = draw(vels)
    va = vb + 10.0 ** draw(st.floats(-1.5, 1.5)) * unit(los_exact + side * phi)
    return pa, va, pb, vb, radius, inward and not receding


@st.composite
def equal_velocities(draw):
    """``|v_A - v_B|`` of 0, ~1e-12 or either side of EPS_SPEED, aimed at B (inside the cone were it moving)."""
    radius, pa, los = draw(radii), draw(points), draw(angles)
    pb = pa + radius * draw(st.floats(1.05, 40.0)) * unit(los)
    speed = draw(st.sampled_from([0.0, 1e-15, 1e-12, 1e-10, 5e-10, 2e-9, 1e-8, 1e-6]))
    vb = draw(st.sampled_from([np.zeros(2), np.array([0.5, -0.25])]) | vels)
    aim = math.atan2(pb[1] - pa[1], pb[0] - pa[0]) + draw(st.floats(-0.01, 0.01))
    va = vb + speed * unit(aim)
    return pa, va, pb, vb, radius


@st.composite
def on_disc(draw):
    """A on (or a hair either side of) the circle ``|p| = r``, any relative velocity."""
    k = draw(st.integers(1, 12))
    triple = draw(st.sampled_from([(3, 4, 5), (5, 12, 13), (8, 15, 17), (0, 1, 1)]))
    quarter, flip = draw(st.integers(0, 3)), draw(st.booleans())
    dp = lattice_turn(np.array([triple[0] * k, triple[1] * k], float), quarter, flip)
    pa = np.array([float(draw(st.integers(-400, 400))), float(draw(st.integers(-400, 400)))])
    radius = float(triple[2] * k)
    radius = draw(st.sampled_from([radius, math.nextafter(radius, 0.0), math.nextafter(radius, math.inf)]))
    vb = draw(vels)
    va = vb + draw(st.floats(0.1, 10.0)) * unit(draw(angles))
    return pa, va, pa + dp, vb, radius


@st.composite
def horizon_edge(draw):
    """A ray well inside the cone and a horizon a relative ``delta`` either side of its time of entry into the disc."""
    radius, pa, los = draw(radii), draw(points), draw(angles)
    pb = pa + radius * draw(st.floats(1.2, 40.0)) * unit(los)
    rho = math.dist(pa, pb)
    aim = draw(st.floats(-0.8, 0.8)) * math.asin(radius / rho)
    speed = 10.0 ** draw(st.floats(-1.0, 1.5))
    vb = draw(vels)
    va = vb + speed * unit(math.atan2(pb[1] - pa[1], pb[0] - pa[0]) + aim)
    d = rho * abs(math.sin(aim))
    t_in = (rho * math.cos(aim) - math.sqrt(radius**2 - d**2)) / speed
    delta = draw(st.sampled_from([-1.0, 1.0])) * 10.0 ** draw(st.floats(-5.0, -1.0))
    return pa, va, pb, vb, radius, t_in * (1.0 + delta)


def lattice_turn(x: np.ndarray, quarter: int, flip: bool) -> np.ndarray:
    """A symmetry of the square lattice (quarter turns, a mirror): exact in floating point."""
    if flip:
        x = np.array([x[0], -x[1]])
    for _ in range(quarter):
        x = np.array([-x[1], x[0]])
    return x


@st.composite
def lattice(draw):
    """A scene in which eq. (4) is computed without rounding.

    ``P_B - P_A = (a, b)``, ``v_A - v_B = (s, 0)`` with ``s`` a power of two, then a lattice symmetry and an
    integer translation: ``t_CPA = a / s``, ``d_CPA = |b|`` exactly, and the present distance exactly for a
    Pythagorean ``(a, b)``.  Returns ``(pa, va, pb, vb, t_cpa, d_cpa, dist)`` with the exact values.
    """
    if draw(st.booleans()):
        k = draw(st.integers(1, 12))
        a, b, c = draw(st.sampled_from([(3, 4, 5), (4, 3, 5), (5, 12, 13), (12, 5, 13), (8, 15, 17), (0, 7, 7), (6, 0, 6)]))
        a, b = a * k * draw(st.sampled_from([-1, 1])), b * k * draw(st.sampled_from([-1, 1]))
        dist: float | None = float(c * k)
    else:
        a, b, dist = draw(st.integers(-80, 80)), draw(st.integers(-80, 80)), None
    s = 2.0 ** draw(st.integers(-3, 3))
    quarter, flip = draw(st.integers(0, 3)), draw(st.booleans())
    dp = lattice_turn(np.array([float(a), float(b)]), quarter, flip)
    w = lattice_turn(np.array([s, 0.0]), quarter, flip)
    pa = np.array([float(draw(st.integers(-400, 400))), float(draw(st.integers(-400, 400)))])
    vb = np.array([draw(st.integers(-80, 80)) / 8.0, draw(st.integers(-80, 80)) / 8.0])
    return pa, vb + w, pa + dp, vb, a / s, float(abs(b)), dist


@st.composite
def lattice_vo(draw):
    """A lattice scene with a radius at, or one metre either side of, ``d_CPA`` or the present distance."""
    pa, va, pb, vb, _, d, dist = draw(lattice())
    choices = [d, d + 1.0] + ([d - 1.0] if d > 1.0 else []) + ([dist, dist + 1.0] if dist else [])
    radius = draw(st.sampled_from(choices))
    assume(radius > 0.0)
    return pa, va, pb, vb, radius


boundary_scenes = st.one_of(
    near_tangent().map(lambda s: s[:5]),
    equal_velocities(),
    on_disc(),
    lattice_vo(),
)


# --------------------------------------------------------------------------------------------
# the velocity obstacle


@VO_PATHS
@given(near_tangent())
@boundary_settings(max_examples=400)
def test_near_tangent_velocities_fall_on_the_side_they_were_built_on(in_tvo, scene):
    """epsilon inside an edge of the cone is in the VO, epsilon outside (or the ray behind A) is not."""
    pa, va, pb, vb, radius, inside = scene
    exact, d_closest, _ = exact_vo(pa, va, pb, vb, radius)
    assert exact == inside and not in_band(pa, pb, radius, d_closest)  # the strategy does what it says
    event("inside" if inside else "outside")
    assert bool(in_tvo(pa, va[None], pb[None], vb[None], radius)[0]) == inside


@VO_PATHS
@given(boundary_scenes)
@boundary_settings(max_examples=400)
def test_vo_proposition_at_the_boundary(in_tvo, scene):
    """Section 3.2: outside ``VO_A|B`` the future ``d_CPA >= r_A + r_B``; inside, ``d_CPA < r_A + r_B`` with ``t_CPA > 0``.

    ``d_CPA`` is the exact future closest approach; the tolerance is the band ``BAND * (r + |p|)``.
    """
    pa, va, pb, vb, radius = scene
    inside = bool(in_tvo(pa, va[None], pb[None], vb[None], radius)[0])
    _, d_closest, t = exact_vo(pa, va, pb, vb, radius)
    tol = BAND * (radius + math.dist(pa, pb))
    already_inside = math.dist(pa, pb) < radius - tol
    if inside:
        assert d_closest < radius + tol and (t > 0 or math.dist(pa, pb) < radius + tol)
    else:
        assert d_closest >= radius - tol and not already_inside


@VO_PATHS
@given(st.one_of(boundary_scenes.map(lambda s: (*s, math.inf)), horizon_edge(), lattice_vo().map(lambda s: (*s, 7.5))))
@boundary_settings(max_examples=400)
def test_membership_is_the_cpa_definition_outside_the_band(in_tvo, scene):
    """Membership of the (truncated) cone equals the definition by eq. (4), away from the tolerance band."""
    pa, va, pb, vb, radius, horizon = scene
    exact, d_closest, _ = exact_vo(pa, va, pb, vb, radius, horizon)
    assume(not in_band(pa, pb, radius, d_closest))
    event("inside" if exact else "outside")
    assert bool(in_tvo(pa, va[None], pb[None], vb[None], radius, horizon)[0]) == exact


@VO_PATHS
@pytest.mark.parametrize("quarter", [0, 1, 2, 3])
@pytest.mark.parametrize("flip", [False, True])
def test_exact_tangent_is_outside_and_a_hair_inside_is_in(in_tvo, quarter, flip):
    """``d_CPA == r`` exactly (the documented tangent) is outside the VO; radius one ulp larger, inside."""
    dp = lattice_turn(np.array([100.0, 20.0]), quarter, flip)
    w = lattice_turn(np.array([2.0, 0.0]), quarter, flip)
    pa, vb = np.array([7.0, -3.0]), np.array([1.5, -0.25])
    assert cpa(pa, vb + w, pa + dp, vb)[1] == 20.0
    assert not in_tvo(pa, (vb + w)[None], (pa + dp)[None], vb[None], 20.0)[0]
    assert in_tvo(pa, (vb + w)[None], (pa + dp)[None], vb[None], math.nextafter(20.0, math.inf))[0]
    # the truncated cone: the tangent point at t = 50 s; a horizon of exactly 50 s keeps a hit at t_CPA = 50
    assert in_tvo(pa, (vb + w)[None], (pa + dp)[None], vb[None], 20.5, 50.0)[0]
    assert not in_tvo(pa, (vb + w)[None], (pa + dp)[None], vb[None], 20.5, 40.0)[0]
    # the truncated cone's far end: at the horizon the ray is exactly on the circle (30-40-50): outside, as a tangent
    dp = lattice_turn(np.array([100.0, 40.0]), quarter, flip)
    assert not in_tvo(pa, (vb + w)[None], (pa + dp)[None], vb[None], 50.0, 35.0)[0]
    assert in_tvo(pa, (vb + w)[None], (pa + dp)[None], vb[None], 50.0, math.nextafter(35.0, math.inf))[0]


@VO_PATHS
@given(equal_velocities())
@boundary_settings(max_examples=150)
def test_equal_velocities_never_enter_and_eps_speed_is_the_threshold(in_tvo, scene):
    """Below ``EPS_SPEED`` the velocities count as equal (the distance never changes): outside, ``t_CPA = 0``."""
    pa, va, pb, vb, radius = scene
    w = float(np.hypot(*(va - vb)))
    assume(abs(w - EPS_SPEED) > 1e-3 * EPS_SPEED)
    inside = bool(in_tvo(pa, va[None], pb[None], vb[None], radius)[0])
    assert inside == (w > EPS_SPEED)  # aimed at B: inside as soon as it moves at all
    if w <= EPS_SPEED:
        t, d = cpa(pa, va, pb, vb)
        assert t == 0.0 and d == pytest.approx(math.dist(pa, pb), rel=1e-15)


@VO_PATHS
def test_eps_speed_itself_counts_as_equal_velocities(in_tvo):
    """At exactly ``|v_A - v_B| = EPS_SPEED`` the pair is treated as not moving (``>`` in eq. 4's guard), on both paths."""
    pa, pb = np.zeros(2), np.array([100.0, 0.0])
    for w, expected in ((EPS_SPEED, False), (math.nextafter(EPS_SPEED, 1.0), True)):
        assert bool(in_tvo(pa, np.array([[w, 0.0]]), pb[None], np.zeros((1, 2)), 20.0)[0]) is expected
        t, _ = cpa(pa, np.array([w, 0.0]), pb, np.zeros(2))
        assert bool(t > 0.0) is expected


@SCREEN_PATHS
def test_eps_speed_on_the_screening_paths(screen):
    """The same threshold in eqs. (14)-(15): at ``EPS_SPEED`` exactly no closest approach in the future (``t_CPA = 0``,
    the present distance), one ulp above it the CPA 1e11 s ahead on B itself."""
    p_i, t_i, p_b, v_b = np.zeros((1, 2)), np.zeros(1), np.array([[100.0, 0.0]]), np.zeros((1, 2))
    for w, expected in ((EPS_SPEED, False), (math.nextafter(EPS_SPEED, 1.0), True)):
        risk, future = screen(p_i, np.array([[w, 0.0]]), t_i, p_b, v_b, 20.0, 1e12)
        assert bool(risk[0]) is expected
        if future is not None:
            assert (future[0] == 100.0) is not expected and future[0] < (100.0 if expected else math.inf)


@SCREEN_PATHS
@pytest.mark.parametrize("speed", [5e-10, 1e-12, 0.0])
def test_below_eps_speed_the_distance_is_frozen(screen, speed):
    """Below ``EPS_SPEED`` nothing moves relative to B: the future closest approach is the present distance, exactly
    (not the distance after any positive time), for the risk as for the reported distance."""
    p_i, t_i, p_b, v_b = np.zeros((1, 2)), np.zeros(1), np.array([[100.0, 0.0]]), np.zeros((1, 2))
    v_i = np.array([[speed, 0.0]])  # straight at B
    risk, future = screen(p_i, v_i, t_i, p_b, v_b, math.nextafter(100.0, 0.0), 1e12)
    assert not risk[0]
    if future is not None:
        assert future[0] == 100.0


@VO_PATHS
@pytest.mark.parametrize("speed", [5e-10, 1e-12])
def test_on_the_circle_below_eps_speed_is_outside(in_tvo, speed):
    """A exactly on the circle (30-40-50) and drifting inwards slower than ``EPS_SPEED``: equal velocities, outside."""
    pa, pb = np.zeros(2), np.array([30.0, 40.0])
    assert not in_tvo(pa, (speed * pb / 50.0)[None], pb[None], np.zeros((1, 2)), 50.0)[0]
    assert in_tvo(pa, (1e-6 * pb / 50.0)[None], pb[None], np.zeros((1, 2)), 50.0)[0]  # above it: closing in


@VO_PATHS
@given(on_disc())
@boundary_settings(max_examples=150)
def test_on_the_disc(in_tvo, scene):
    """``|p| < r``: every velocity is in the VO; ``|p| == r`` (on the circle): only those that close in."""
    pa, va, pb, vb, radius = scene
    inside = bool(in_tvo(pa, va[None], pb[None], vb[None], radius)[0])
    rho = math.dist(pa, pb)
    exact, d_closest, t = exact_vo(pa, va, pb, vb, radius)
    if rho < radius:
        assert inside
    elif t <= 0:
        assert not inside
    elif not in_band(pa, pb, radius, d_closest):
        assert inside == exact


@VO_PATHS
@given(
    st.lists(st.one_of(near_tangent().map(lambda s: s[:5]), lattice_vo(), equal_velocities()), min_size=1, max_size=6),
    st.integers(0, 5),
)
@boundary_settings(max_examples=150)
def test_tvo_is_the_union_at_the_boundary(in_tvo, scenes, inside_one):
    """Eq. (9) with per-obstacle radii: a candidate is in the TVO iff it is in some ``VO_A|B_j``; A in a disc: all are."""
    # move every scene to a common own position at the origin (the oracle sees the moved floats)
    pb = np.array([s[2] - s[0] for s in scenes])
    vb = np.array([s[3] for s in scenes])
    cand = np.array([s[1] for s in scenes])
    radius = np.array([s[4] for s in scenes])
    got = in_tvo(np.zeros(2), cand, pb, vb, radius)
    for i, v in enumerate(cand):
        verdicts = [exact_vo(np.zeros(2), v, pb[j], vb[j], radius[j]) for j in range(len(pb))]
        if not any(in_band(np.zeros(2), pb[j], radius[j], verdicts[j][1]) for j in range(len(pb))):
            assert got[i] == any(verdict[0] for verdict in verdicts)
    # A inside one obstacle's disc (another at index inside_one % m): the whole plane is in the TVO
    j = inside_one % len(pb)
    pb[j] = 0.5 * radius[j] * unit(1.0)
    assert in_tvo(np.zeros(2), cand, pb, vb, radius).all()


@VO_PATHS
def test_no_obstacle_no_velocity_obstacle(in_tvo):
    assert not in_tvo(np.zeros(2), np.array([[1.0, 0.0], [0.0, 0.0]]), np.zeros((0, 2)), np.zeros((0, 2)), 20.0).any()


def test_tvo_from_per_candidate_own_positions():
    """``p_a`` of shape ``(n, 2)``: each candidate is judged from its own position (eq. 9 row by row)."""
    pa = np.array([[0.0, 0.0], [0.0, 80.0], [-100.0, 10.0]])
    v = np.array([[4.0, 0.0], [4.0, 0.0], [4.0, 0.0]])
    pb, vb = np.array([[100.0, 0.0]]), np.zeros((1, 2))
    got = in_total_velocity_obstacle(pa, v, pb, vb, 20.0)
    assert got.tolist() == [bool(in_velocity_obstacle(pa[i], v[i], pb[0], vb[0], 20.0)) for i in range(3)] == [True, False, True]


# --------------------------------------------------------------------------------------------
# COLREG partition and the restricted V_c


def exact_partition(pa, va, pb, vb) -> int:
    dp = (Q(float(pb[0])) - Q(float(pa[0])), Q(float(pb[1])) - Q(float(pa[1])))
    w = (Q(float(va[0])) - Q(float(vb[0])), Q(float(va[1])) - Q(float(vb[1])))
    along, cross = dp[0] * w[0] + dp[1] * w[1], dp[0] * w[1] - dp[1] * w[0]
    if along < 0:
        return V1_MOVING_AWAY
    return V3_PASS_B_TO_PORT if cross > 0 else V2_PASS_B_TO_STARBOARD


@st.composite
def lattice_partition(draw):
    """Lattice scenes with the relative velocity along, across or against the line of sight (``along``/``cross`` = 0)."""
    pa, _, pb, vb, _, _, _ = draw(lattice())
    dp = pb - pa
    w = draw(st.sampled_from([dp, -dp, np.array([-dp[1], dp[0]]), np.array([dp[1], -dp[0]]), np.zeros(2)]))
    w = w * 2.0 ** draw(st.integers(-4, 0)) + draw(
        st.sampled_from([np.zeros(2), np.array([0.125, 0.0]), np.array([0.0, -0.125])])
    )
    return pa, vb + w, pb, vb


@given(st.one_of(lattice_partition(), near_tangent().map(lambda s: s[:4])))
@boundary_settings(max_examples=200)
def test_partition_signs_are_exact(scene):
    """Fig. 5: ``V1`` iff the relative velocity has a negative component along the line of sight; else ``V3`` iff it is
    turned clockwise (strictly); a relative velocity along the line of sight (``cross = 0``) is ``V2``."""
    pa, va, pb, vb = scene
    label = partition(pa, va, pb, vb)
    assert label.dtype == np.int8
    assert int(label) == exact_partition(pa, va, pb, vb)


@FREE_PATHS
@given(st.lists(st.one_of(lattice_partition(), near_tangent().map(lambda s: s[:4])), min_size=1, max_size=4), st.data())
@boundary_settings(max_examples=150)
def test_restricted_obstacles_exclude_v2(free, scenes, data):
    """``V_c`` = outside the TVO and, for each restricted obstacle, not ``V2`` (passing it to starboard), by the exact signs."""
    pb = np.array([s[2] - s[0] for s in scenes])
    vb = np.array([s[3] for s in scenes])
    cand = np.array([s[1] for s in scenes])
    restricted = np.array(data.draw(st.lists(st.booleans(), min_size=len(pb), max_size=len(pb))))
    radius = 4.0  # small: most candidates are outside the VO and the side decides
    got = free(np.zeros(2), cand, pb, vb, radius, math.inf, restricted)
    for i, v in enumerate(cand):
        verdicts = [exact_vo(np.zeros(2), v, pb[j], vb[j], radius) for j in range(len(pb))]
        if any(in_band(np.zeros(2), pb[j], radius, verdicts[j][1]) for j in range(len(pb))):
            continue
        v2 = [restricted[j] and exact_partition(np.zeros(2), v, pb[j], vb[j]) == V2_PASS_B_TO_STARBOARD for j in range(len(pb))]
        assert got[i] == (not any(x[0] for x in verdicts) and not any(v2))


@FREE_PATHS
@pytest.mark.parametrize("quarter", [0, 1, 2, 3])
def test_a_small_cross_product_still_decides_the_side(free, quarter):
    """Outside the VO, turned clockwise from the line of sight by a cross product of only 0.9 m^2/s: ``V3`` (free for a
    restricted obstacle); the mirror image, -0.9: ``V2`` (excluded)."""
    pb, vb = lattice_turn(np.array([[100.0, 0.0]])[0], quarter, False)[None], np.zeros((1, 2))
    v = np.array([lattice_turn(np.array([0.5, 0.009]), quarter, False), lattice_turn(np.array([0.5, -0.009]), quarter, False)])
    got = free(np.zeros(2), v, pb, vb, 1.0, math.inf, np.array([True]))
    assert got.tolist() == [True, False]
    assert free(np.zeros(2), v, pb, vb, 1.0, math.inf, np.array([False])).tolist() == [True, True]


# --------------------------------------------------------------------------------------------
# CPA and the risk screening (eqs. 4-5, 14-15)


def exact_screen(p_i, v_i, t_i, p_b, v_b, d_min, t_max):
    """Per candidate: risk by eqs. (14)-(15), the exact future closest approach, and whether it sits in the band."""
    risk, future, band = [], [], []
    for i in range(len(p_i)):
        r_i, f_i, b_i = False, math.inf, False
        for j in range(len(p_b)):
            pob = (
                Q(float(p_b[j, 0])) + Q(float(v_b[j, 0])) * Q(float(t_i[i])),
                Q(float(p_b[j, 1])) + Q(float(v_b[j, 1])) * Q(float(t_i[i])),
            )
            dp = (pob[0] - Q(float(p_i[i, 0])), pob[1] - Q(float(p_i[i, 1])))
            w = (Q(float(v_i[i, 0])) - Q(float(v_b[j, 0])), Q(float(v_i[i, 1])) - Q(float(v_b[j, 1])))
            t, w2, d2 = exact_cpa(dp, w)
            dist2 = dp[0] ** 2 + dp[1] ** 2
            dm2 = Q(float(d_min)) ** 2
            r_i |= dist2 <= dm2 or (0 <= t <= Q(float(t_max)) and d2 <= dm2)
            f_i = min(f_i, math.sqrt(d2 if t > 0 else dist2))
            # near a threshold but not exactly on it (exact ties are computed exactly on the lattice)
            scale = BAND * (math.sqrt(dist2) + float(d_min))
            tol_t = BAND * (abs(float(t)) + math.sqrt(dist2) / math.sqrt(w2)) if w2 > EPS2 else 0.0
            b_i |= (
                (dist2 != dm2 and abs(math.sqrt(dist2) - d_min) <= scale)
                or (d2 != dm2 and abs(math.sqrt(d2) - d_min) <= scale)
                or (t != Q(float(t_max)) and abs(float(t) - t_max) <= tol_t)
                or (t != 0 and abs(float(t)) <= tol_t)
                or (w2 != EPS2 and abs(float(w2 / EPS2) - 1.0) < 1e-6)
            )
        risk.append(r_i)
        future.append(f_i)
        band.append(b_i)
    return np.array(risk), np.array(future), np.array(band)


@st.composite
def lattice_screen(draw):
    """Lattice scenes with ``d_min`` and ``t_max`` exactly at ``d_CPA``, the present distance and ``t_CPA``, or 1/8 off."""
    pa, va, pb, vb, t, d, dist = draw(lattice())
    tau = draw(st.sampled_from([0.0, 0.25, 1.0, 3.0]))  # the candidate's state is predicted tau seconds ahead
    d_min = draw(st.sampled_from([d, d + 0.125, max(d - 0.125, 0.125)] + ([dist, dist - 0.125] if dist else [])))
    t_max = draw(st.sampled_from([abs(t), abs(t) + 0.125, max(abs(t) - 0.125, 0.0), 0.0, 1e3])) if t else 10.0
    # the scene above is at time tau: move the obstacle back so the kernels move it forward again, exactly
    return pa, va, tau, pb - vb * tau, vb, d_min, max(t_max, 0.0)


@st.composite
def near_threshold_screen(draw):
    """Near-tangent and equal-velocity scenes with ``d_min`` the radius the scene was built around."""
    pa, va, pb, vb, radius = draw(boundary_scenes)
    t_max = draw(st.sampled_from([5.0, 50.0, 500.0, 1e9]))
    return pa, va, 0.0, pb, vb, radius, t_max


screen_scenes = st.one_of(lattice_screen(), near_threshold_screen())


@SCREEN_PATHS
@given(st.lists(screen_scenes, min_size=1, max_size=4))
@boundary_settings(max_examples=250)
def test_risk_and_future_closest_approach_are_eqs_14_15(screen, scenes):
    """``risk``: the obstacle at the predicted time is within ``d_min``, or ``0 <= t_CPA <= t_max`` and ``d_CPA <= d_min``
    (eq. 5, bounds included); ``future``: ``d_CPA`` if ``t_CPA > 0``, else the present distance; min/any over obstacles.

    Candidate ``i`` is judged against the obstacles of all scenes, each moved so that its own ship is at the origin.
    """
    d_min, t_max = scenes[0][5], scenes[0][6]
    p_i = np.array([s[0] - s[0] for s in scenes])
    v_i = np.array([s[1] for s in scenes])
    t_i = np.array([s[2] for s in scenes])
    p_b = np.array([s[3] - s[0] for s in scenes])
    v_b = np.array([s[4] for s in scenes])
    risk, future = screen(p_i, v_i, t_i, p_b, v_b, d_min, t_max)
    exact_risk, exact_future, band = exact_screen(p_i, v_i, t_i, p_b, v_b, d_min, t_max)
    np.testing.assert_array_equal(risk[~band], exact_risk[~band])
    if future is not None:
        np.testing.assert_allclose(future, exact_future, rtol=1e-9, atol=1e-9)


@SCREEN_PATHS
@given(lattice_screen())
@boundary_settings(max_examples=200)
def test_risk_bounds_are_inclusive_on_exact_scenes(screen, scene):
    """On exact scenes nothing is in the band: ``d == d_min``, ``t_CPA == t_max`` and ``t_CPA == 0`` count as risk."""
    pa, va, tau, pb, vb, d_min, t_max = scene
    args = (pa[None], va[None], np.array([tau]), pb[None], vb[None], d_min, t_max)
    exact_risk, exact_future, band = exact_screen(*args)
    assert not band[0]
    risk, future = screen(*args)
    assert risk[0] == exact_risk[0]
    if future is not None:
        assert future[0] == pytest.approx(exact_future[0], rel=1e-15)


def rot(theta: float) -> np.ndarray:
    c, s = math.cos(theta), math.sin(theta)
    return np.array([[c, -s], [s, c]])


invariance_scenes = st.one_of(
    near_tangent().map(lambda s: s[:5]),
    st.tuples(points, vels, points, vels, radii).filter(lambda s: np.hypot(*(s[1] - s[3])) > 1e-3),
)


@pytest.mark.parametrize("screen", [numpy_screen, compiled_screen], ids=["numpy", "compiled"])
@given(invariance_scenes, points, angles, st.floats(0.0, 200.0))
@boundary_settings(max_examples=200)
def test_closest_approach_invariances(screen, scene, shift, theta, tau):
    """The future closest approach is invariant under a translation and a rotation of the scene, and under a time
    shift up to ``t_CPA``; after ``t_CPA`` it is the present distance, never less (within rounding)."""
    pa, va, pb, vb, radius = scene

    def future(pa, va, pb, vb, t_i=0.0):
        return float(screen(pa[None], va[None], np.array([t_i]), pb[None], vb[None], radius, 60.0)[1][0])

    f0 = future(pa, va, pb, vb)
    scale = 1.0 + math.dist(pa, pb) + float(np.abs(shift).max()) + np.hypot(*pa) + np.hypot(*pb)
    R = rot(theta)
    assert future(R @ pa + shift, R @ va, R @ pb + shift, R @ vb) == pytest.approx(f0, abs=1e-9 * scale)
    assert future(pa + shift, va, pb + shift, vb) == pytest.approx(f0, abs=1e-9 * scale)
    # the candidate's state predicted tau seconds ahead; the kernels move the obstacle there themselves
    t_cpa, _ = cpa(pa, va, pb, vb)
    f_tau = future(pa + va * tau, va, pb, vb, tau)
    assert f_tau == pytest.approx(future(pa + va * tau, va, pb + vb * tau, vb), abs=1e-9 * (scale + 20 * tau))
    tol = 1e-9 * (scale + 20 * tau)
    if tau <= t_cpa:
        assert f_tau == pytest.approx(f0, abs=tol)
    else:
        assert f_tau >= f0 - tol
        assert f_tau == pytest.approx(math.dist(pa + va * tau, pb + vb * tau), abs=tol)


@given(invariance_scenes, points, angles, st.floats(-200.0, 200.0))
@boundary_settings(max_examples=200)
def test_cpa_time_shifts_with_the_clock(scene, shift, theta, tau):
    """:func:`usvlab.contract.cpa.cpa`: moving both ships ``tau`` seconds along their velocities moves ``t_CPA`` by ``-tau`` and
    keeps ``d_CPA``; ``future_only`` clips ``t_CPA`` at 0 and then reports the present distance."""
    pa, va, pb, vb, _ = scene
    t0, d0 = cpa(pa, va, pb, vb)
    t1, d1 = cpa(pa + va * tau, va, pb + vb * tau, vb)
    w = float(np.hypot(*(va - vb)))
    scale = 1.0 + math.dist(pa, pb) + np.hypot(*pa) + np.hypot(*pb) + 20 * abs(tau)
    assert t1 == pytest.approx(t0 - tau, abs=1e-9 * scale / w)
    assert d1 == pytest.approx(d0, abs=1e-9 * scale)
    tf, df = cpa(pa, va, pb, vb, future_only=True)
    assert tf == max(t0, 0.0)
    assert df == (d0 if t0 > 0 else pytest.approx(math.dist(pa, pb), abs=1e-9 * scale))


# --------------------------------------------------------------------------------------------
# COLREG classification


BOW, STERN, HEAD_ON_COURSE = 10.0, 112.5, 10.0


def spec_encounter(beta_a: float, beta_b: float, course_diff: float, closing: bool, still: bool) -> Encounter:
    """The rules of :mod:`usvlab.contract.colregs` as documented, on the constructed (exact) angles in degrees."""
    if still:
        return Encounter.OVERTAKING
    if (beta_a <= BOW or beta_a >= 360.0 - BOW) and course_diff >= 180.0 - HEAD_ON_COURSE:
        return Encounter.HEAD_ON
    if STERN <= beta_b <= 360.0 - STERN and closing:
        return Encounter.OVERTAKING
    if STERN <= beta_a <= 360.0 - STERN and closing:
        return Encounter.OVERTAKEN
    return Encounter.CROSSING_GIVE_WAY if 0.0 < beta_a < STERN else Encounter.CROSSING_STAND_ON


BEARING_EDGES = [0.0, BOW, STERN, 360.0 - STERN, 360.0 - BOW, 360.0]
COURSE_EDGES = [180.0 - HEAD_ON_COURSE, 180.0]  # |course difference| at 170 deg, and the +-180 wrap


def edge_distance(x: float, edges: list[float]) -> float:
    return min(abs(x - e) for e in edges)


@st.composite
def sector_edges(draw):
    """Own ship, target bearing and course with one of ``beta_a``, ``beta_b`` (own ship from the target) or the
    course difference at a sector edge +- epsilon (1e-8 to 1e-2 deg); headings wrapped by whole turns."""
    eps = draw(st.sampled_from([-1.0, 1.0])) * 10.0 ** draw(st.floats(-8.0, -2.0))
    aimed = draw(st.sampled_from(["bow", "stern_a", "stern_b", "course"]))
    beta_a = draw(st.floats(0.0, 360.0, exclude_max=True))
    delta = draw(st.floats(-180.0, 180.0))  # psi_a - psi_b (deg)
    if aimed == "bow":
        beta_a = (draw(st.sampled_from([0.0, BOW, 360.0 - BOW])) + eps) % 360.0
        delta = draw(st.sampled_from([delta, math.copysign(draw(st.floats(170.5, 180.0)), delta)]))
    elif aimed == "stern_a":
        beta_a = draw(st.sampled_from([STERN, 360.0 - STERN])) + eps
    elif aimed == "stern_b":
        beta_b = draw(st.sampled_from([STERN, 360.0 - STERN])) + eps
        delta = (beta_b - beta_a - 180.0 + 180.0) % 360.0 - 180.0
    else:
        delta = draw(st.sampled_from([-1.0, 1.0])) * (draw(st.sampled_from(COURSE_EDGES)) + eps)
        beta_a = (draw(st.floats(-9.5, 9.5)) if draw(st.booleans()) else beta_a) % 360.0
    beta_b = (beta_a + 180.0 + delta) % 360.0
    course_diff = abs((delta + 180.0) % 360.0 - 180.0)
    psi_a = draw(angles) + 2.0 * math.pi * draw(st.integers(-2, 2))
    psi_b = psi_a - math.radians(delta) + 2.0 * math.pi * draw(st.integers(-2, 2))
    pa = draw(points)
    pb = pa + draw(st.floats(20.0, 2000.0)) * unit(psi_a + math.radians(beta_a))
    va = draw(st.floats(0.5, 8.0)) * unit(psi_a)
    vb = draw(st.floats(0.5, 8.0)) * unit(psi_b)
    closing = float(np.dot(pb - pa, va - vb))
    # only the aimed quantity may sit near an edge: the others keep clear of rounding (1e-9 deg)
    assume(edge_distance(beta_a, BEARING_EDGES) > 1e-9 or aimed in ("bow", "stern_a"))
    assume(edge_distance(beta_b, BEARING_EDGES) > 1e-9 or aimed == "stern_b")
    assume(edge_distance(course_diff, COURSE_EDGES) > 1e-9 or aimed == "course")
    assume(abs(closing) > 1e-9 * math.dist(pa, pb) * 16.0)
    return pa, psi_a, va, pb, psi_b, vb, spec_encounter(beta_a, beta_b, course_diff, closing > 0.0, False)


def classify_one(pa, psi_a, va, pb, psi_b, vb, sectors=None) -> Encounter:
    codes = classify(pa, psi_a, va, pb[None], np.array([psi_b]), vb[None], sectors)
    assert codes.dtype == np.int8 and codes.shape == (1,)
    return Encounter(int(codes[0]))


@given(sector_edges())
@boundary_settings(max_examples=600)
def test_classification_at_the_sector_edges(scene):
    """Head-on within 10 deg of the bow and 180 +- 10 deg of course difference (wrapping at 0/360 and +-180),
    overtaking/overtaken in [112.5, 247.5] deg and closing, crossing give-way in (0, 112.5) deg; headings of
    any number of whole turns classify alike."""
    *args, expected = scene
    event(expected.label)
    assert classify_one(*args) == expected


@st.composite
def collision_course(draw):
    """Both ships steer for the same point ``X`` and reach it at the same time (``d_CPA = 0``, ``t_CPA > 0``).

    The interior angles of the triangle A-B-X are the relative bearings (magnitudes) and the angle between the
    courses; one of the bearings (B from A, or A from B) or the course angle is aimed at a sector edge +- epsilon.
    """
    eps = draw(st.sampled_from([-1.0, 1.0])) * 10.0 ** draw(st.floats(-7.0, -1.0))
    aimed = draw(st.sampled_from(["a", "b", "course", "none"]))
    course = draw(st.sampled_from([draw(st.floats(1.0, 179.0)), draw(st.floats(170.5, 179.5))]))
    if aimed == "course":
        course = 180.0 - HEAD_ON_COURSE + eps
    edge = draw(st.sampled_from([BOW, STERN]))
    angle_a = edge + eps if aimed == "a" else (180.0 - course) * draw(st.floats(0.02, 0.98))
    angle_b = 180.0 - course - angle_a  # the interior angle at B
    if aimed == "b":
        angle_b = edge + eps
        angle_a = 180.0 - course - angle_b
    assume(angle_a > 0.2 and angle_b > 0.2)
    # only the aimed angle may sit near an edge: the others keep clear of rounding (1e-9 deg)
    assume(aimed == "course" or abs(course - (180.0 - HEAD_ON_COURSE)) > 1e-9)
    assume(aimed == "a" or edge_distance(angle_a, [BOW, STERN]) > 1e-9)
    assume(aimed == "b" or edge_distance(angle_b, [BOW, STERN]) > 1e-9)
    side = draw(st.sampled_from([-1.0, 1.0]))  # B to starboard (+) or port (-) of A
    psi_a = draw(angles)
    psi_b = psi_a - side * math.radians(course)  # B's course turned towards A's track
    speed_a = draw(st.floats(0.5, 8.0))
    speed_b = speed_a * math.sin(math.radians(angle_a)) / math.sin(math.radians(angle_b))  # law of sines
    assume(0.05 < speed_b < 15.0)
    t_meet = draw(st.floats(10.0, 600.0))
    x = draw(points)
    va, vb = speed_a * unit(psi_a), speed_b * unit(psi_b)
    return x - va * t_meet, psi_a, va, x - vb * t_meet, psi_b, vb


MIRROR = {
    Encounter.HEAD_ON: Encounter.HEAD_ON,
    Encounter.OVERTAKING: Encounter.OVERTAKEN,
    Encounter.OVERTAKEN: Encounter.OVERTAKING,
    Encounter.CROSSING_GIVE_WAY: Encounter.CROSSING_STAND_ON,
    Encounter.CROSSING_STAND_ON: Encounter.CROSSING_GIVE_WAY,
}


@given(collision_course())
@boundary_settings(max_examples=400)
def test_classification_is_symmetric_on_a_collision_course(scene):
    """On a collision course each ship's view mirrors the other's: head-on <-> head-on, overtaking <-> overtaken,
    crossing give-way <-> crossing stand-on (and so give-way role <-> stand-on role).

    Off a collision course the sectors are not symmetric (e.g. a target 9 deg off the bow on a course 171 deg
    from own sees the own ship 18 deg off its bow): the rules' pairing of duties is stated for risk of collision.
    """
    pa, psi_a, va, pb, psi_b, vb = scene
    t, d = cpa(pa, va, pb, vb)
    assert t > 0.0 and d < 1e-6 * (1.0 + math.dist(pa, pb))
    a_sees = classify_one(pa, psi_a, va, pb, psi_b, vb)
    b_sees = classify_one(pb, psi_b, vb, pa, psi_a, va)
    event(f"{a_sees.label} / {b_sees.label}")
    assert b_sees == MIRROR[a_sees]
    pair = {role_of(a_sees), role_of(b_sees)}
    if a_sees in (Encounter.CROSSING_GIVE_WAY, Encounter.CROSSING_STAND_ON):
        assert pair == {Role.GIVE_WAY, Role.STAND_ON}


def test_exact_edges_of_the_crossing_and_course_sectors():
    """Course difference exactly 180 - 45 = 135 deg is head-on; bearing exactly 0 deg or 135 deg is not give-way;
    a target exactly astern at the same velocity (closing speed 0) is neither overtaking nor overtaken."""
    s = EncounterSectors(head_on_bow_deg=45.0, head_on_course_deg=45.0, stern_sector_deg=135.0)
    pa, va = np.zeros(2), np.array([4.0, 0.0])
    ahead = np.array([300.0, 0.0])
    assert classify_one(pa, 0.0, va, ahead, -0.75 * math.pi, 3.0 * unit(-0.75 * math.pi), s) == Encounter.HEAD_ON
    assert classify_one(pa, 0.0, va, ahead, -0.5 * math.pi, 3.0 * unit(-0.5 * math.pi), s) == Encounter.CROSSING_STAND_ON
    # dead ahead, moving away on the same course: bearing 0 is not in (0, 112.5) and not overtaking (opening)
    assert classify_one(pa, 0.0, va, ahead, 0.0, np.array([5.0, 0.0])) == Encounter.CROSSING_STAND_ON
    # exactly astern, same velocity: closing speed exactly 0
    assert classify_one(pa, 0.0, va, np.array([-50.0, 0.0]), 0.0, va.copy()) == Encounter.CROSSING_STAND_ON
    # bearing exactly 90 deg, crossing courses, closing speed exactly 0: give-way (closing is not needed for crossing)
    assert classify_one(pa, 0.0, va, np.array([0.0, 100.0]), math.pi, np.array([-4.0, 0.0])) == Encounter.CROSSING_GIVE_WAY


def test_exact_bow_and_stern_edges():
    """Relative bearings computed exactly (45, 135, 225, 315 deg): the closed bow and stern sectors and the open
    give-way sector (0, stern)."""
    s = EncounterSectors(head_on_bow_deg=45.0, head_on_course_deg=45.0, stern_sector_deg=135.0)
    pa, va = np.zeros(2), np.array([0.5, 0.0])
    recip = (math.pi, np.array([-3.0, 0.0]))  # a reciprocal course: head-on when in the bow sector
    for pos in ((100.0, 100.0), (100.0, -100.0)):  # 45 and 315 deg: inside the bow sector
        assert classify_one(pa, 0.0, va, np.array(pos), *recip, s) == Encounter.HEAD_ON
    assert classify_one(pa, 0.0, va, np.array([100.0, 100.0 + 1e-9]), *recip, s) == Encounter.CROSSING_GIVE_WAY
    faster = (0.0, np.array([3.0, 0.0]))  # same course, faster: overtakes the own ship from astern
    for pos in ((-100.0, 100.0), (-100.0, -100.0)):  # 135 and 225 deg: inside the stern sector
        assert classify_one(pa, 0.0, va, np.array(pos), *faster, s) == Encounter.OVERTAKEN
    assert classify_one(pa, 0.0, va, np.array([-100.0, 100.0 + 1e-9]), *faster, s) == Encounter.CROSSING_GIVE_WAY
    # exactly 135 deg and not closing (same velocity): the give-way sector (0, 135) is open, so stand-on
    assert classify_one(pa, 0.0, va, np.array([-100.0, 100.0]), 0.0, va.copy(), s) == Encounter.CROSSING_STAND_ON
    # the own ship exactly 135 deg from a slower target it closes on: overtaking (the stern sector seen from B is closed)
    assert classify_one(np.array([-100.0, 100.0]), 0.0, np.array([3.0, 0.0]), pa, 0.0, va, s) == Encounter.OVERTAKING
    # and the target's view of the own ship: own ship slower, ahead at 45 deg from the target, which overtakes
    assert classify_one(np.array([-100.0, -100.0]), 0.0, np.array([3.0, 0.0]), pa, 0.0, va, s) == Encounter.OVERTAKING


@pytest.mark.parametrize(
    "speed, still", [(0.0, True), (0.5 * STILL_SPEED, True), (math.nextafter(STILL_SPEED, 0.0), True), (STILL_SPEED, False)]
)
def test_still_target_threshold(speed, still):
    """A target below ``STILL_SPEED`` has no course: the own ship keeps out of its way (overtaking); at it, it moves."""
    pa, va = np.zeros(2), np.array([4.0, 0.0])
    got = classify_one(pa, 0.0, va, np.array([0.0, 200.0]), math.pi, np.array([-speed, 0.0]))
    assert (got == Encounter.OVERTAKING) is still
    if not still:
        assert got == Encounter.CROSSING_GIVE_WAY


# --------------------------------------------------------------------------------------------
# the stand-on trigger (rule 17(a)(ii)): d_CPA < d_min and (0 <= t_CPA <= tcpa or range <= range)


def exact_stand_on(trigger: StandOnTrigger, pa, va, pb, vb, d_min) -> tuple[bool, bool]:
    dp = (Q(float(pb[0])) - Q(float(pa[0])), Q(float(pb[1])) - Q(float(pa[1])))
    w = (Q(float(va[0])) - Q(float(vb[0])), Q(float(va[1])) - Q(float(vb[1])))
    t, w2, d2 = exact_cpa(dp, w)
    rng2 = dp[0] ** 2 + dp[1] ** 2
    act = d2 < Q(d_min) ** 2 and (0 <= t <= Q(trigger.tcpa) or rng2 <= Q(trigger.range) ** 2)
    scale = BAND * (math.sqrt(rng2) + d_min + trigger.range)
    tol_t = BAND * (abs(float(t)) + math.sqrt(rng2) / math.sqrt(w2)) if w2 > EPS2 else 0.0
    band = (
        (d2 != Q(d_min) ** 2 and abs(math.sqrt(d2) - d_min) <= scale)
        or (rng2 != Q(trigger.range) ** 2 and abs(math.sqrt(rng2) - trigger.range) <= scale)
        or (t not in (0, Q(trigger.tcpa)) and (abs(float(t) - trigger.tcpa) <= tol_t or abs(float(t)) <= tol_t))
    )
    return act, band


@st.composite
def stand_on_scenes(draw):
    """Lattice scenes with ``d_min``, the trigger's ``tcpa`` and ``range`` at the exact ``d_CPA``, ``t_CPA`` and range,
    or 1/8 either side; and near-tangent scenes with ``d_min`` at the radius they were built around."""
    if draw(st.booleans()):
        pa, va, pb, vb, t, d, dist = draw(lattice())
        rng = dist if dist else math.dist(pa, pb)
        d_min = draw(st.sampled_from([d, d + 0.125, d + 50.0] + ([d - 0.125] if d > 0.125 else [])))
        tcpa = draw(st.sampled_from([abs(t), abs(t) + 0.125, abs(t) - 0.125, 25.0])) if abs(t) > 0.125 else 25.0
        range_ = draw(st.sampled_from([rng, rng + 0.125, rng - 0.125, 1.0])) if rng > 0.125 else 1.0
    else:
        pa, va, pb, vb, d_min = draw(boundary_scenes)
        tcpa = draw(st.sampled_from([5.0, 25.0, 250.0]))
        range_ = draw(st.sampled_from([1.0, 80.0, math.dist(pa, pb) * (1.0 + draw(st.sampled_from([-1e-6, 1e-6])))]))
    return StandOnTrigger(tcpa=tcpa, range=range_), pa, va, pb, vb, d_min


@given(st.lists(stand_on_scenes(), min_size=1, max_size=4))
@boundary_settings(max_examples=300)
def test_stand_on_trigger_thresholds(scenes):
    """``d_CPA < d_min`` (strict) and either ``0 <= t_CPA <= tcpa`` or ``range <= trigger.range`` (both inclusive),
    per target, against the exact values; several targets at once, each judged on its own."""
    trigger, pa, _, _, _, d_min = scenes[0]
    va = scenes[0][2]
    pb = np.array([s[3] - s[1] + pa for s in scenes])  # every target in its own scene's place relative to own ship
    vb = np.array([s[4] - s[2] + va for s in scenes])  # and with its relative velocity
    got = stand_on_may_act(trigger, pa, va, pb, vb, d_min)
    assert got.shape == (len(scenes),)
    for j in range(len(scenes)):
        act, band = exact_stand_on(trigger, pa, va, pb[j], vb[j], d_min)
        if not band:
            assert bool(got[j]) == act


def test_stand_on_trigger_exact_edges():
    """The four comparisons of the trigger on exact scenes (t_CPA = 25 s, d_CPA = 20 m, range = 100 m)."""
    pa, va = np.zeros(2), np.array([4.0, 0.0])
    pb, vb = np.array([[100.0, 20.0]]), np.zeros((1, 2))  # t_CPA = 25 s, d_CPA = 20 m, range = hypot(100, 20)

    def act(tcpa, range_, d_min, pb=pb, vb=vb):
        return bool(stand_on_may_act(StandOnTrigger(tcpa=tcpa, range=range_), pa, va, pb, vb, d_min)[0])

    assert act(25.0, 1.0, 20.5) and not act(24.875, 1.0, 20.5)  # t_CPA == tcpa acts
    assert not act(25.0, 1.0, 20.0)  # d_CPA == d_min does not
    triple = np.array([[60.0, 80.0]])  # range exactly 100 m, t_CPA = 15 s, d_CPA = 80 m
    assert act(1.0, 100.0, 81.0, triple) and not act(1.0, 99.875, 81.0, triple)  # range == trigger.range acts
    # t_CPA exactly 0 (moving across the line of sight): acts by time when within d_min, even out of range
    across = np.array([[0.0, 30.0]])
    assert act(25.0, 1.0, 31.0, across)
    # opening (t_CPA < 0) and out of range: does not act even with d_CPA < d_min
    assert not act(25.0, 1.0, 200.0, np.array([[-100.0, 20.0]]))


_xy = st.tuples(st.floats(-500.0, 500.0), st.floats(-500.0, 500.0))
_v = st.tuples(st.floats(-8.0, 8.0), st.floats(-8.0, 8.0))


@given(
    st.lists(st.tuples(_xy, _v, st.floats(0.0, 60.0)), min_size=1, max_size=20),
    st.lists(st.tuples(_xy, _v), min_size=0, max_size=8),
    st.floats(0.0, 120.0),
)
def test_the_escape_distance_kernel_is_the_numpy_expression(candidates, obstacles, horizon):
    p_i = np.array([c[0] for c in candidates], dtype=float)
    v_i = np.array([c[1] for c in candidates], dtype=float)
    t_i = np.array([c[2] for c in candidates], dtype=float)
    p_b = np.array([o[0] for o in obstacles], dtype=float).reshape(-1, 2)
    v_b = np.array([o[1] for o in obstacles], dtype=float).reshape(-1, 2)
    got = kernels.distance_after(p_i, v_i, t_i, p_b, v_b, horizon)
    t_end = t_i[:, None] + horizon
    p_obs = p_b[None, :, :] + v_b[None, :, :] * t_end[..., None]
    p_own = p_i[:, None, :] + v_i[:, None, :] * horizon
    if len(obstacles) == 0:
        assert np.isinf(got).all()
        return
    expected = np.hypot(*(p_own - p_obs).transpose(2, 0, 1)).min(axis=1)
    np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-9)
