import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from usvlab.kinematics import body_to_ned, relative_bearing, rotation, wrap_angle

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
