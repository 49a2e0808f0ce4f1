"""Velocity obstacles, eqs. (6)-(9) of the paper, and the COLREG partition of Fig. 5.

The velocity obstacle ``VO_A|B`` is the set of own velocities ``v_A`` whose
relative velocity ``v_A - v_B`` points from ``P_A`` into the disc of radius
``r_A + r_B`` around ``P_B`` (the collision cone of eq. 7 shifted by ``v_B``,
eq. 8).  With a finite ``horizon`` only the part of the ray up to that time
counts (the cone truncated at ``t_max``, matching eq. 5).

Proposition (section 3.2): a velocity outside ``VO_A|B`` has a future
closest approach ``d_CPA >= r_A + r_B``; one inside has ``d_CPA < r_A + r_B``
with ``t_CPA >= 0``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from usvlab.contract.cpa import cpa

Array = NDArray[np.float64]

#: Labels of the partition outside a VO (Step 1 of section 3.3, Fig. 5).
V1_MOVING_AWAY, V2_PASS_B_TO_STARBOARD, V3_PASS_B_TO_PORT = 1, 2, 3


def domain_radius_b(d_min: float, r_a: float) -> float:
    """Smallest obstacle domain radius allowed by eq. (6): ``r_B = d_min - r_A``."""
    return d_min - r_a


def in_velocity_obstacle(
    p_a: ArrayLike, v_a: ArrayLike, p_b: ArrayLike, v_b: ArrayLike, radius: float | ArrayLike, horizon: float = np.inf
) -> NDArray[np.bool_]:
    """Membership of ``v_A`` in ``VO_A|B`` (eq. 8), broadcast over leading dimensions.

    Parameters
    ----------
    radius
        ``r_A + r_B`` (m), the radius of the position obstacle around ``P_B``.
    horizon
        Only collisions within this time (s) count; ``inf`` gives the full cone.

    Notes
    -----
    If A is already inside the disc every velocity is in the VO.  A
    relative velocity tangent to the disc (``d_CPA == radius``) is outside.
    """
    radius = np.asarray(radius, dtype=float)
    t, d = cpa(p_a, v_a, p_b, v_b)
    dp = np.asarray(p_b, dtype=float) - np.asarray(p_a, dtype=float)
    inside_now = np.hypot(dp[..., 0], dp[..., 1]) < radius
    hits = (t > 0.0) & (d < radius)
    if np.isfinite(horizon):
        dv = np.asarray(v_a, dtype=float) - np.asarray(v_b, dtype=float)
        rx = dv[..., 0] * horizon - dp[..., 0]
        ry = dv[..., 1] * horizon - dp[..., 1]
        hits &= (t <= horizon) | (np.hypot(rx, ry) < radius)
    return inside_now | hits


def in_total_velocity_obstacle(
    p_a: ArrayLike, v_a: ArrayLike, p_b: ArrayLike, v_b: ArrayLike, radius: float | ArrayLike, horizon: float = np.inf
) -> NDArray[np.bool_]:
    """Membership in the union ``TVO`` of eq. (9).

    ``v_a`` has shape ``(n, 2)`` (candidates), ``p_b``, ``v_b`` shape ``(m, 2)``
    (obstacles), ``radius`` scalar or ``(m,)``; returns ``(n,)``.
    """
    v_a = np.asarray(v_a, dtype=float)
    p_b = np.asarray(p_b, dtype=float)
    if len(p_b) == 0:
        return np.zeros(len(v_a), dtype=bool)
    inside = in_velocity_obstacle(
        np.asarray(p_a, dtype=float)[None, None, :] if np.ndim(p_a) == 1 else np.asarray(p_a)[:, None, :],
        v_a[:, None, :],
        p_b[None, :, :],
        np.asarray(v_b, dtype=float)[None, :, :],
        radius,
        horizon,
    )
    return np.asarray(inside.any(axis=1))


def partition(p_a: ArrayLike, v_a: ArrayLike, p_b: ArrayLike, v_b: ArrayLike) -> NDArray[np.int8]:
    """COLREG partition of velocities (Fig. 5): ``V1``, ``V2`` or ``V3`` per velocity.

    * ``V1``: moving away, the relative velocity has a negative component
      along the line of sight ``P_B - P_A``;
    * ``V2``: closing and passing with B seen to starboard (the relative
      velocity is turned anticlockwise from the line of sight);
    * ``V3``: closing and passing with B seen to port (turned clockwise):
      the side a give-way vessel must choose (rules 14-15).

    Meaningful for velocities outside the VO; inside it the label tells the
    side of the line of sight only.
    """
    dp = np.asarray(p_b, dtype=float) - np.asarray(p_a, dtype=float)
    w = np.asarray(v_a, dtype=float) - np.asarray(v_b, dtype=float)
    dp, w = np.broadcast_arrays(dp, w)
    along = dp[..., 0] * w[..., 0] + dp[..., 1] * w[..., 1]
    cross = dp[..., 0] * w[..., 1] - dp[..., 1] * w[..., 0]  # > 0: w clockwise of the line of sight (NED)
    out = np.where(cross > 0.0, V3_PASS_B_TO_PORT, V2_PASS_B_TO_STARBOARD).astype(np.int8)
    out[along < 0.0] = V1_MOVING_AWAY
    return out
