"""Frames and angle helpers (flat-earth NED, see the documentation's "Conventions" page).

``x`` is north, ``y`` is east, angles are measured clockwise from north and wrapped to
``(-pi, pi]``.  All functions broadcast over leading dimensions.
"""

from __future__ import annotations

import math
from typing import overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

TWO_PI = 2.0 * np.pi


@overload
def wrap_angle(angle: float) -> float: ...
@overload
def wrap_angle(angle: NDArray[np.float64]) -> NDArray[np.float64]: ...
@overload
def wrap_angle(angle: ArrayLike) -> NDArray[np.float64] | float: ...
def wrap_angle(angle: ArrayLike) -> NDArray[np.float64] | float:
    """Wrap an angle (rad) to ``(-pi, pi]``; a float for scalar input, an array otherwise."""
    if isinstance(angle, (float, int)):
        if -math.pi < angle <= math.pi:
            return float(angle)
        return math.pi - math.fmod(math.fmod(math.pi - angle, TWO_PI) + TWO_PI, TWO_PI)
    a = angle if isinstance(angle, np.ndarray) else np.asarray(angle, dtype=float)
    w = np.pi - np.mod(np.pi - a, TWO_PI)
    return float(w) if w.ndim == 0 else w


def rotation(psi: ArrayLike) -> NDArray[np.float64]:
    """The rotation ``J(psi)`` of eq. (1): body velocities to NED rates.

    Parameters
    ----------
    psi
        Heading (rad), any shape ``S``.

    Returns
    -------
    ndarray, shape ``S + (3, 3)``
    """
    psi = np.asarray(psi, dtype=float)
    c, s = np.cos(psi), np.sin(psi)
    J = np.zeros(psi.shape + (3, 3))
    J[..., 0, 0], J[..., 0, 1] = c, -s
    J[..., 1, 0], J[..., 1, 1] = s, c
    J[..., 2, 2] = 1.0
    return J


def body_to_ned(psi: ArrayLike, nu: ArrayLike) -> NDArray[np.float64]:
    """``eta_dot = J(psi) nu`` for headings ``psi`` of shape ``(n,)`` and ``nu`` of shape ``(n, 3)``.

    Returns
    -------
    ndarray, shape ``(n, 3)``
        ``[x_dot, y_dot, psi_dot]`` (m/s, m/s, rad/s).
    """
    psi = np.asarray(psi, dtype=float)
    nu = np.asarray(nu, dtype=float)
    if nu.shape == (1, 3) and psi.shape == (1,):  # one row (the engine's own step): plain floats
        p, (u, v, r) = float(psi[0]), nu[0].tolist()
        c1, s1 = math.cos(p), math.sin(p)
        return np.array([[c1 * u - s1 * v, s1 * u + c1 * v, r]])
    c, s = np.cos(psi), np.sin(psi)
    out = np.empty(nu.shape if nu.shape[:-1] == psi.shape else np.broadcast_shapes(nu.shape, psi.shape + (3,)))
    out[..., 0] = c * nu[..., 0] - s * nu[..., 1]
    out[..., 1] = s * nu[..., 0] + c * nu[..., 1]
    out[..., 2] = nu[..., 2]
    return out


def ned_velocity(eta: ArrayLike, nu: ArrayLike) -> NDArray[np.float64]:
    """A vessel's velocity over ground ``[v_north, v_east]`` (m/s) from its pose and body velocities.

    Parameters
    ----------
    eta, nu
        Shape ``(3,)`` (one vessel) or ``(n, 3)``.

    Returns
    -------
    ndarray, shape ``(2,)`` or ``(n, 2)``
    """
    eta = np.asarray(eta, dtype=float)
    nu = np.asarray(nu, dtype=float)
    if eta.ndim == 1 and nu.ndim == 1:  # one vessel: plain floats, no array dispatch
        psi, u, v = float(eta[2]), float(nu[0]), float(nu[1])
        c, s = math.cos(psi), math.sin(psi)
        return np.array([c * u - s * v, s * u + c * v])
    c, s = np.cos(eta[..., 2]), np.sin(eta[..., 2])
    out = np.empty(np.broadcast_shapes(eta.shape[:-1], nu.shape[:-1]) + (2,))
    out[..., 0] = c * nu[..., 0] - s * nu[..., 1]
    out[..., 1] = s * nu[..., 0] + c * nu[..., 1]
    return out


def course_velocity(speed: ArrayLike, course: ArrayLike) -> NDArray[np.float64]:
    """NED velocity ``[v_north, v_east]`` (m/s) of a given speed (m/s) and course (rad); shape ``(..., 2)``."""
    speed = np.asarray(speed, dtype=float)
    course = np.asarray(course, dtype=float)
    north, east = speed * np.cos(course), speed * np.sin(course)
    if north.shape != east.shape:  # cannot happen for one shape: speed * f(course) has the broadcast shape already
        north, east = np.broadcast_arrays(north, east)
    out = np.empty((*north.shape, 2))
    out[..., 0], out[..., 1] = north, east
    return out


def relative_bearing(own_position: ArrayLike, own_heading: ArrayLike, target_position: ArrayLike) -> NDArray[np.float64] | float:
    """Relative bearing of a target: clockwise angle (rad) from own heading to the line of sight, in ``[0, 2 pi)``.

    Positions ``[north, east]`` of shape ``(..., 2)``; a float for a single target.
    """
    d = np.asarray(target_position, dtype=float) - np.asarray(own_position, dtype=float)
    los = np.arctan2(d[..., 1], d[..., 0])
    b = np.mod(los - np.asarray(own_heading, dtype=float), TWO_PI)
    b = np.where(b >= TWO_PI, 0.0, b)  # np.mod of a hair below 0 rounds to 2 pi itself
    return float(b) if np.ndim(b) == 0 else b
