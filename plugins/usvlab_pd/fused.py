"""The compiled own-ship step of ``los`` + ``pd`` + ``fossen3dof`` with eq. (12)'s integrator.

Two compiled calls per sample in place of the components' Python methods: :func:`_los` is the
LOS law's waypoint test (eq. 18) and command (eq. 17) for the active leg; :func:`_advance` is the
PD controller (eq. 19), the plant (eq. 1, with the actuator saturation and the environmental
loads) and the semi-implicit Euler step (eq. 12).  The arithmetic is the components' own, in
their order (the engine's tests compare whole runs with the Python step); a waypoint switch, which
is rare, is left to the law's own ``update``, so the law object always knows its leg.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numba
import numpy as np

from usvlab import Array, GuidanceCommand

if TYPE_CHECKING:  # pragma: no cover
    from usvlab_fossen import Fossen3DOF
    from usvlab_los import LOS

    from . import PD

_TWO_PI = 2.0 * math.pi


@numba.njit(cache=True, nogil=True, inline="always")
def _wrap(a: float) -> float:  # pragma: no cover - compiled
    # usvlab.wrap_angle's scalar arithmetic, to (-pi, pi]
    if -math.pi < a <= math.pi:
        return a
    return math.pi - np.fmod(np.fmod(math.pi - a, _TWO_PI) + _TWO_PI, _TWO_PI)  # C fmod, as math.fmod


@numba.njit(cache=True, nogil=True)
def _los(
    route: Array, k: int, finished: bool, x: float, y: float, radius2: float, passing: bool, lookahead: float, out: Array
) -> bool:  # pragma: no cover - compiled
    """Whether the update at ``(x, y)`` switches the waypoint (eq. 18); else the command of leg ``k`` into ``out``
    (heading, cross-track error, path angle)."""
    if not finished:
        wx, wy = route[k, 0], route[k, 1]
        dx, dy = wx - x, wy - y
        reached = dx * dx + dy * dy <= radius2
        if not reached and passing:
            ax, ay = route[k - 1, 0], route[k - 1, 1]
            lx, ly = wx - ax, wy - ay
            reached = (x - ax) * lx + (y - ay) * ly >= lx * lx + ly * ly
        if reached:
            return True
    ax, ay, bx, by = route[k - 1, 0], route[k - 1, 1], route[k, 0], route[k, 1]
    psi_p = math.atan2(by - ay, bx - ax)
    e = -(x - ax) * math.sin(psi_p) + (y - ay) * math.cos(psi_p)
    out[0] = _wrap(psi_p + math.atan(-e / lookahead))
    out[1] = e
    out[2] = psi_p
    return False


@numba.njit(cache=True, nogil=True)
def _advance(
    c: Array, minv: Array, eta: Array, nu: Array, ud: float, psid: float, rd: float, dt: float, env: Array, out: Array
) -> None:  # pragma: no cover - compiled
    """Eq. (19), eq. (1) and eq. (12) from ``eta``, ``nu``; ``out`` rows: tau, eta, nu at ``t + dt``."""
    u, v, r = nu[0], nu[1], nu[2]
    psi = eta[2]
    c13 = c[1] * v + c[2] * r  # m22 v + m23 r
    h_u = (c[3] + c[4] * abs(u) + c[5] * u * u) * u - c13 * r
    h_v = (c[6] + c[7] * abs(v) + c[8] * v * v) * v + c[0] * u * r
    h_r = (c[9] + c[10] * abs(r) + c[11] * r * r) * r + (c13 - c[0] * v) * u
    tau_u = h_u + c[14] * (ud - u)
    tau_r = c[15] * (_wrap(_wrap(psid) - psi) + c[16] * (rd - r))
    out[0, 0], out[0, 1], out[0, 2] = tau_u, 0.0, tau_r
    f_u, f_r = tau_u, tau_r
    if c[12] < np.inf:
        f_u = min(max(f_u, -c[12]), c[12])
    if c[13] < np.inf:
        f_r = min(max(f_r, -c[13]), c[13])
    f_u, f_v, f_r = f_u + env[0] - h_u, 0.0 + env[1] - h_v, f_r + env[2] - h_r
    u1 = u + dt * (f_u * minv[0, 0] + f_v * minv[0, 1] + f_r * minv[0, 2])
    v1 = v + dt * (f_u * minv[1, 0] + f_v * minv[1, 1] + f_r * minv[1, 2])
    r1 = r + dt * (f_u * minv[2, 0] + f_v * minv[2, 1] + f_r * minv[2, 2])
    cp, sp = math.cos(psi), math.sin(psi)
    out[1, 0] = eta[0] + dt * (cp * u1 - sp * v1)
    out[1, 1] = eta[1] + dt * (sp * u1 + cp * v1)
    out[1, 2] = psi + dt * r1
    out[2, 0], out[2, 1], out[2, 2] = u1, v1, r1


_CALM = np.zeros(3)


class FossenPDLOSStep:
    """:class:`usvlab.contract.components.FusedStep` of ``los`` + ``pd`` + ``fossen3dof`` (module docstring)."""

    def __init__(self, plant: Fossen3DOF, guidance: LOS, controller: PD) -> None:
        p = plant.params
        M = plant.mass_matrix()
        self.guidance = guidance
        self.minv = np.asarray(np.linalg.inv(M), dtype=np.float64)  # the plant's own inverse
        inf = np.inf
        self.coefficients = np.array(
            [
                p.m11,
                p.m22,
                p.m23,
                -p.X_u1,
                -p.X_u2,
                -p.X_u3,
                -p.Y_v1,
                -p.Y_v2,
                -p.Y_v3,
                -p.N_r1,
                -p.N_r2,
                -p.N_r3,
                inf if p.tau_u_max is None else p.tau_u_max,
                inf if p.tau_r_max is None else p.tau_r_max,
                float(M[0, 0]) * controller.params.K_pu,
                float(M[2, 2]) * controller.params.K_ppsi,
                controller.params.K_dpsi,
            ]
        )
        self._command = np.zeros(3)
        self._out = np.zeros((3, 3))
        g = guidance.params  # a component's parameters do not change
        self._los = (g.acceptance_radius**2, g.switch_on_passing, g.lookahead, g.after_last == "stop")

    def guide(self, t: float, eta: Array, nu: Array, dt: float) -> GuidanceCommand:
        """The LOS law's update and command at ``t`` (a waypoint switch by the law's own update)."""
        law, out = self.guidance, self._command
        x, y = float(eta[0]), float(eta[1])
        radius2, passing, lookahead, stops = self._los
        if _los(law.route, law.active_leg, law.finished, x, y, radius2, passing, lookahead, out):
            law.update(t, eta, nu, dt)
            _los(law.route, law.active_leg, True, x, y, radius2, passing, lookahead, out)
        stop = stops and law.finished
        return GuidanceCommand(
            np.array([0.0 if stop else law.speed]), np.array([out[0]]), np.zeros(1), np.array([out[1]]), np.array([out[2]])
        )

    def advance(
        self, eta: Array, nu: Array, speed: float, heading: float, yaw_rate: float, dt: float, tau_env: Array | None
    ) -> tuple[Array, Array, Array]:
        """PD, Fossen and eq. (12) in one compiled call."""
        out = self._out
        env = _CALM if tau_env is None else np.ascontiguousarray(tau_env[0], dtype=np.float64)
        _advance(self.coefficients, self.minv, eta[0], nu[0], speed, heading, yaw_rate, dt, env, out)
        return out[0:1].copy(), out[1:2].copy(), out[2:3].copy()
