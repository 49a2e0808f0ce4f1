"""Many ``los`` laws stepped as one batch: the guidance fleet of the native vector environment.

Row ``i`` gives what law ``i``'s own ``update`` and ``guide`` give (eqs. (17)-(18)); routes of
different lengths are padded.  A waypoint switch is written back to the law, so the law objects
stay in step with their rows.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from usvlab import Array, GuidanceCommand, GuidanceLaw

from . import LOS

#: The methods of ``los`` a subclass must not override for the fleet to compute it.
_COMPUTED = ("reset", "update", "guide", "cross_track", "_leg_error")


def takes(law: GuidanceLaw) -> bool:
    """The fleet computes ``law``: a ``los``, or a subclass that changes only its parameters' defaults."""
    return isinstance(law, LOS) and all(getattr(type(law), m) is getattr(LOS, m) for m in _COMPUTED)


class LOSFleet:
    """``n`` ``los`` laws (each reset with its route) as one batch (:class:`usvlab.contract.components.GuidanceFleet`)."""

    def __init__(self, laws: Sequence[LOS]) -> None:
        n = len(laws)
        self.laws: list[LOS] = list(laws)
        self.routes = np.zeros((n, max(len(law.route) for law in laws), 2))
        self.count = np.zeros(n, dtype=np.int64)
        self.k = np.ones(n, dtype=np.int64)
        self._finished = np.zeros(n, dtype=bool)
        self.lookahead, self.radius2, self.speed = np.ones(n), np.ones(n), np.zeros(n)
        self.stop, self.passing = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        self.rows = np.arange(n)
        for i, law in enumerate(laws):
            self._load(i, law)

    def _load(self, i: int, law: LOS) -> None:
        route = law.route
        if len(route) > self.routes.shape[1]:
            grow = len(route) - self.routes.shape[1]
            self.routes = np.concatenate([self.routes, np.zeros((len(self.laws), grow, 2))], axis=1)
        self.laws[i] = law
        self.routes[i] = 0.0
        self.routes[i, : len(route)] = route
        self.count[i] = len(route)
        self.k[i], self._finished[i] = law.active_leg, law.finished
        p = law.params
        self.lookahead[i], self.radius2[i], self.speed[i] = p.lookahead, p.acceptance_radius**2, law.speed
        self.stop[i], self.passing[i] = p.after_last == "stop", p.switch_on_passing

    def replace(self, row: int, law: GuidanceLaw) -> bool:
        """Row ``row`` starts again with ``law``; ``False`` unless the fleet computes it."""
        if not takes(law):
            return False
        assert isinstance(law, LOS)
        self._load(row, law)
        return True

    @property
    def finished(self) -> NDArray[np.bool_]:
        """Every law's last waypoint reached."""
        return self._finished.copy()

    def update(self, t: Array, eta: Array, nu: Array, dt: float, rows: NDArray[np.bool_]) -> None:
        """Eq. (18) (or passing) for the laws of ``rows``; a switch is written back to its law."""
        active = rows & ~self._finished
        wp = self.routes[self.rows, self.k]
        a = self.routes[self.rows, self.k - 1]
        dx, dy = wp[:, 0] - eta[:, 0], wp[:, 1] - eta[:, 1]
        reached = dx * dx + dy * dy <= self.radius2
        if self.passing.any():
            leg = wp - a
            along = (eta[:, 0] - a[:, 0]) * leg[:, 0] + (eta[:, 1] - a[:, 1]) * leg[:, 1]
            reached |= self.passing & (along >= leg[:, 0] * leg[:, 0] + leg[:, 1] * leg[:, 1])
        reached &= active
        if not reached.any():
            return
        for i in np.flatnonzero(reached):  # a switch is rare: each law told of its own
            law = self.laws[i]
            if self.k[i] < self.count[i] - 1:
                self.k[i] += 1
                law._k = int(self.k[i])
            else:
                self._finished[i] = True
                law._finished = True

    def guide(self, t: Array, eta: Array, nu: Array) -> GuidanceCommand:
        """Eq. (17) for every row at its own law's active leg."""
        a = self.routes[self.rows, self.k - 1]
        b = self.routes[self.rows, self.k]
        psi_p = np.arctan2(b[:, 1] - a[:, 1], b[:, 0] - a[:, 0])
        e = -(eta[:, 0] - a[:, 0]) * np.sin(psi_p) + (eta[:, 1] - a[:, 1]) * np.cos(psi_p)
        course = psi_p + np.arctan(-e / self.lookahead)
        two_pi = 2.0 * math.pi  # usvlab.wrap_angle's scalar arithmetic (C fmod), so that each row is its law's to the bit
        wrapped = math.pi - np.fmod(np.fmod(math.pi - course, two_pi) + two_pi, two_pi)
        heading = np.where((course > -math.pi) & (course <= math.pi), course, wrapped)
        speed = np.where(self._finished & self.stop, 0.0, self.speed)
        return GuidanceCommand(speed, heading, np.zeros(len(eta)), e, psi_p)
