"""Closest point of approach and collision risk, eqs. (4)-(5) of the paper.

All functions broadcast over leading dimensions, so one call evaluates every
candidate velocity against every obstacle: positions and velocities are NED
arrays of shape ``(..., 2)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]

#: Relative speeds below this (m/s) count as "equal velocities": t_CPA = 0.
EPS_SPEED = 1e-9


def cpa(p_a: ArrayLike, v_a: ArrayLike, p_b: ArrayLike, v_b: ArrayLike, *, future_only: bool = False) -> tuple[Array, Array]:
    """Time and distance at the closest point of approach, eq. (4).

    ``t_CPA = (P_B - P_A) . (v_A - v_B) / |v_A - v_B|^2`` and
    ``d_CPA = |(P_A + v_A t_CPA) - (P_B + v_B t_CPA)|``.

    Parameters
    ----------
    p_a, v_a, p_b, v_b
        Positions (m) and velocities (m/s) of A and B, shape ``(..., 2)``, broadcastable.
    future_only
        Clip ``t_CPA`` at 0: the closest approach from now on (a pair moving
        apart then has ``t_CPA = 0`` and ``d_CPA`` = the present distance).

    Returns
    -------
    t_cpa, d_cpa
        Shape of the broadcast leading dimensions.  When ``|v_A - v_B|`` is
        (numerically) zero the distance never changes: ``t_CPA = 0`` and
        ``d_CPA`` is the present distance.
    """
    dp = np.asarray(p_b, dtype=float) - np.asarray(p_a, dtype=float)
    dv = np.asarray(v_a, dtype=float) - np.asarray(v_b, dtype=float)
    dp, dv = np.broadcast_arrays(dp, dv)
    dv2 = dv[..., 0] ** 2 + dv[..., 1] ** 2
    num = dp[..., 0] * dv[..., 0] + dp[..., 1] * dv[..., 1]
    moving = dv2 > EPS_SPEED**2
    t = np.where(moving, num / np.where(moving, dv2, 1.0), 0.0)
    if future_only:
        t = np.maximum(t, 0.0)
    rx = dv[..., 0] * t - dp[..., 0]
    ry = dv[..., 1] * t - dp[..., 1]
    return t, np.hypot(rx, ry)


def collision_risk(t_cpa: ArrayLike, d_cpa: ArrayLike, t_max: float, d_min: float) -> NDArray[np.bool_]:
    """Eq. (5): ``0 <= t_CPA <= t_max`` and ``d_CPA <= d_min``."""
    t_cpa = np.asarray(t_cpa)
    return (t_cpa >= 0.0) & (t_cpa <= t_max) & (np.asarray(d_cpa) <= d_min)
