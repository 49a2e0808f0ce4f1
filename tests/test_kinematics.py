import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from usvlab.contract.kinematics import body_to_ned, relative_bearing, rotation, wrap_angle

angles = st.floats(-1e4, 1e4, allow_nan=False)


@given(angles)
def test_rotation_is_orthonormal_with_unit_determinant(psi):
    J = rotation(psi)
    np.testing.assert_allclose(J @ J.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(J) == np.float64(1.0) or abs(np.linalg.det(J) - 1.0) < 1e-12


@given(angles)
def test_wrap_angle_range_and_equivalence(a):
    w = wrap_angle(a)
    assert -np.pi < w <= np.pi
    assert abs(np.sin(w) - np.sin(a)) < 1e-8 and abs(np.cos(w) - np.cos(a)) < 1e-8


def test_wrap_angle_boundary():
    assert wrap_angle(np.pi) == np.pi
    assert wrap_angle(-np.pi) == np.pi


@given(angles, st.floats(-10, 10), st.floats(-10, 10), st.floats(-1, 1))
def test_body_to_ned_matches_rotation_matrix(psi, u, v, r):
    nu = np.array([[u, v, r]])
    np.testing.assert_allclose(body_to_ned(np.array([psi]), nu)[0], rotation(psi) @ nu[0], atol=1e-9)


def test_ned_conventions():
    # heading east (pi/2): surge moves the ship east, sway (to starboard) moves it south
    np.testing.assert_allclose(body_to_ned(np.array([np.pi / 2]), np.array([[1.0, 0, 0]]))[0], [0, 1, 0], atol=1e-12)
    np.testing.assert_allclose(body_to_ned(np.array([np.pi / 2]), np.array([[0, 1.0, 0]]))[0], [-1, 0, 0], atol=1e-12)
    # a target dead ahead-right of a north-going ship is on the starboard side
    assert 0 < relative_bearing([0, 0], 0.0, [10, 10]) < np.pi
    assert np.pi < relative_bearing([0, 0], 0.0, [10, -10]) < 2 * np.pi


# wrap-around: the headings and bearings that the COLREG sectors are read from


@given(st.floats(-50.0, 50.0), st.integers(-3, 3))
def test_wrap_angle_scalar_and_array_paths_agree(a, k):
    """The float path and the array path give the same angle in ``(-pi, pi]``, also for odd multiples of pi."""
    for x in (a, k * np.pi, a + 2 * np.pi * k):
        scalar, array = wrap_angle(float(x)), wrap_angle(np.array([x]))[0]
        assert -np.pi < scalar <= np.pi and -np.pi < array <= np.pi
        assert abs(scalar - array) < 1e-12 or {scalar, array} <= {np.pi, -np.pi}


def test_wrap_angle_across_pi():
    eps = 1e-12
    assert wrap_angle(np.pi + eps) == pytest.approx(-np.pi + eps, abs=1e-15)
    assert wrap_angle(-np.pi + eps) == -np.pi + eps
    assert wrap_angle(np.array([np.pi + eps]))[0] == pytest.approx(-np.pi + eps, abs=1e-15)
    assert wrap_angle(3 * np.pi) == np.pi and wrap_angle(-3 * np.pi) == np.pi


@given(st.floats(-np.pi, np.pi), st.floats(1e-9, 1e-3), st.integers(-3, 3), st.floats(10.0, 1e4))
def test_relative_bearing_wraps_at_the_bow(heading, eps, k, rng):
    """A target a hair to starboard of the bow is at ``eps``, a hair to port at ``2 pi - eps``, whatever whole number of
    turns the heading carries."""
    psi = heading + 2 * np.pi * k
    starboard = relative_bearing([0.0, 0.0], psi, [rng * np.cos(heading + eps), rng * np.sin(heading + eps)])
    port = relative_bearing([0.0, 0.0], psi, [rng * np.cos(heading - eps), rng * np.sin(heading - eps)])
    assert starboard == pytest.approx(eps, abs=1e-11)
    assert port == pytest.approx(2 * np.pi - eps, abs=1e-11)
    assert 0.0 <= starboard < np.pi < port < 2 * np.pi


def test_relative_bearing_stays_below_two_pi():
    # np.mod(-1e-17, 2 pi) rounds to 2 pi: a line of sight a hair anticlockwise of the bow must read 0, not 2 pi
    assert relative_bearing([0.0, 0.0], 1e-17, [1.0, 0.0]) == 0.0
    assert np.all(relative_bearing([0.0, 0.0], np.array([1e-17, 0.5]), np.array([[1.0, 0.0], [1.0, 0.0]])) < 2 * np.pi)
