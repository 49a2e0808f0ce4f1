"""Compiled closed-loop rollout of the PD controller (eq. 19) on the Fossen plant (eq. 1).

The hot path of the PVO search: one candidate after the other, each
integrated with the semi-implicit Euler of eq. (12) until its heading error
falls below the tolerance.  It computes exactly what
:func:`usvlab.contract.rollout.reference_rollout` computes through the component
interfaces, with the arithmetic fused and compiled by numba (the
compilation is cached on disk).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numba
import numpy as np

from usvlab import Array, RolloutResult
from usvlab.contract.environment import DisturbanceEstimate
from usvlab.contract.rollout import GuidedResult

if TYPE_CHECKING:  # pragma: no cover
    from usvlab_fossen import Fossen3DOF

    from . import PD

# coefficient vector layout
(M11, M22, M23, M32, M33, XU1, XU2, XU3, YV1, YV2, YV3, NR1, NR2, NR3, TAU_U_MAX, TAU_R_MAX, KPU, KPPSI, KDPSI) = range(19)


@numba.njit(cache=True, nogil=True, inline="always")
def _wrap(a: float) -> float:
    # to (-pi, pi]; a modulo, not a loop of shifts, so that huge or non-finite angles end (NaN stays NaN)
    if -math.pi < a <= math.pi:
        return a
    r = (a + math.pi) % (2.0 * math.pi)  # in [0, 2 pi); NaN for NaN and infinities
    return math.pi if r == 0.0 else r - math.pi


# Taylor coefficients of sin and cos
_S3, _S5, _S7, _S9, _S11 = (-1.0) / 6, 1.0 / 120, -1.0 / 5040, 1.0 / 362880, -1.0 / 39916800
_C2, _C4, _C6, _C8, _C10, _C12 = -0.5, 1.0 / 24, -1.0 / 720, 1.0 / 40320, -1.0 / 3628800, 1.0 / 479001600


@numba.njit(cache=True, nogil=True, inline="always")
def _rotate(c: float, s: float, d: float, psi: float) -> tuple[float, float]:
    """cos and sin of ``psi = psi_old + d`` from those of ``psi_old``.

    For ``|d| <= 0.2`` rad the Taylor series below are exact to double
    precision (truncation below 1e-15), which saves two transcendental calls
    per step; larger increments fall back to ``cos``/``sin``.
    """
    if abs(d) > 0.2:
        return math.cos(psi), math.sin(psi)
    d2 = d * d
    sd = d * (1.0 + d2 * (_S3 + d2 * (_S5 + d2 * (_S7 + d2 * (_S9 + d2 * _S11)))))
    cd = 1.0 + d2 * (_C2 + d2 * (_C4 + d2 * (_C6 + d2 * (_C8 + d2 * (_C10 + d2 * _C12)))))
    return c * cd - s * sd, s * cd + c * sd


@numba.njit(cache=True, nogil=True, fastmath={"contract", "nsz", "arcp"})
def _rollout(
    eta0: Array,
    nu0: Array,
    speeds: Array,
    courses: Array,
    dt: float,
    tol: float,
    max_steps: int,
    c: Array,
    t_out: Array,
    eta_out: Array,
    nu_out: Array,
    env: Array,
    speed_tol: float,
) -> int:
    """Every candidate's closed loop to its accomplished heading change; the states into the ``_out`` arrays."""
    # long: the fused closed loop of one candidate after the other; split, numba would no longer keep it in registers
    # env: [current north, current east, force north, force east, moment]; all zero: calm water, whose
    # arithmetic is kept apart (the branches below) so that it is exactly the calm-water kernel's
    calm = env[0] == 0.0 and env[1] == 0.0 and env[2] == 0.0 and env[3] == 0.0 and env[4] == 0.0
    m11, m22, m23, m32, m33 = c[M11], c[M22], c[M23], c[M32], c[M33]
    det = m22 * m33 - m23 * m32
    inv_m11 = 1.0 / m11
    i22, i23, i32, i33 = m33 / det, -m23 / det, -m32 / det, m22 / det
    kp_u, kp_psi, kd_psi = c[KPU], c[KPPSI], c[KDPSI]
    tu_max, tr_max = c[TAU_U_MAX], c[TAU_R_MAX]
    total = 0
    for i in range(speeds.shape[0]):
        x, y, psi = eta0[0], eta0[1], eta0[2]
        u, v, r = nu0[0], nu0[1], nu0[2]
        ud, psid = speeds[i], courses[i]
        k = 0
        e = _wrap(psid - psi)
        cp, sp = math.cos(psi), math.sin(psi)
        while k < max_steps and (abs(e) >= tol or abs(ud - u) >= speed_tol):
            au, av, ar = abs(u), abs(v), abs(r)
            d11 = -(c[XU1] + c[XU2] * au + c[XU3] * u * u)
            d22 = -(c[YV1] + c[YV2] * av + c[YV3] * v * v)
            d33 = -(c[NR1] + c[NR2] * ar + c[NR3] * r * r)
            c13 = m22 * v + m23 * r
            h_u = d11 * u - c13 * r
            h_v = d22 * v + m11 * u * r
            h_r = d33 * r + c13 * u - m11 * u * v
            # controller, eq. (19)
            tau_u = h_u + m11 * kp_u * (ud - u)
            tau_r = m33 * kp_psi * (e + kd_psi * (0.0 - r))
            tau_u = min(max(tau_u, -tu_max), tu_max)
            tau_r = min(max(tau_r, -tr_max), tr_max)
            # plant, eq. (11); semi-implicit Euler, eq. (12)
            f_v = 0.0 - h_v
            f_r = tau_r - h_r
            if not calm:  # the environmental force, held in NED, in the body frame; the moment
                tau_u = tau_u + (cp * env[2] + sp * env[3])
                f_v = f_v + (cp * env[3] - sp * env[2])
                f_r = f_r + env[4]
            u = u + dt * (tau_u - h_u) * inv_m11
            v = v + dt * (i22 * f_v + i23 * f_r)
            r = r + dt * (i32 * f_v + i33 * f_r)
            x = x + dt * (cp * u - sp * v)
            y = y + dt * (sp * u + cp * v)
            if not calm:  # the current carries the ship over ground
                x = x + dt * env[0]
                y = y + dt * env[1]
            dpsi = dt * r
            psi = psi + dpsi
            cp, sp = _rotate(cp, sp, dpsi, psi)
            k += 1
            e = _wrap(psid - psi)
        total += k
        t_out[i] = k * dt
        eta_out[i, 0], eta_out[i, 1], eta_out[i, 2] = x, y, psi
        nu_out[i, 0], nu_out[i, 1], nu_out[i, 2] = u, v, r
    return total


@numba.njit(cache=True, nogil=True, inline="always")
def _los_at(route: Array, leg: int, lookahead: float, x: float, y: float) -> tuple[float, float, float]:
    a0, a1, b0, b1 = route[leg - 1, 0], route[leg - 1, 1], route[leg, 0], route[leg, 1]
    psi_p = math.atan2(b1 - a1, b0 - a0)
    e = -(x - a0) * math.sin(psi_p) + (y - a1) * math.cos(psi_p)
    return psi_p, e, psi_p + math.atan(-e / lookahead)


@numba.njit(cache=True, nogil=True)
def _guided(
    eta0: Array,
    nu0: Array,
    speed: float,
    route: Array,
    leg: int,
    lookahead: float,
    times: Array,
    dt: float,
    c: Array,
    env: Array,
    eta_out: Array,
    nu_out: Array,
) -> int:
    """:func:`usvlab.contract.rollout.reference_guided` with :func:`_rollout` carrying the ship between samples."""
    # long: the sample loop of the reference, its settled run along the line and the rollout of each interval
    calm = env[0] == 0.0 and env[1] == 0.0 and env[2] == 0.0 and env[3] == 0.0 and env[4] == 0.0
    n = times.shape[0]
    last = route.shape[0] - 1
    e_k, n_k = eta0.copy(), nu0.copy()
    speeds, ref = np.array([speed]), np.empty(1)
    t1, e1, n1 = np.empty(1), np.empty((1, 3)), np.empty((1, 3))
    settled = False
    for k in range(n):
        eta_out[k, 0], eta_out[k, 1], eta_out[k, 2] = e_k[0], e_k[1], e_k[2]
        nu_out[k, 0], nu_out[k, 1], nu_out[k, 2] = n_k[0], n_k[1], n_k[2]
        if k == n - 1:
            break
        x, y, psi = e_k[0], e_k[1], e_k[2]
        h = times[k + 1] - times[k]
        dx, dy = route[leg, 0] - route[leg - 1, 0], route[leg, 1] - route[leg - 1, 1]
        if (x - route[leg - 1, 0]) * dx + (y - route[leg - 1, 1]) * dy >= dx * dx + dy * dy:
            if leg == last:  # the goal: the path ends there
                return k + 1
            leg, settled = leg + 1, False
        psi_p, e, _ = _los_at(route, leg, lookahead, x, y)
        u, v = n_k[0], n_k[1]
        cs, sn = math.cos(psi), math.sin(psi)
        vx, vy = cs * u - sn * v, sn * u + cs * v
        psi_ref = _los_at(route, leg, lookahead, x + 0.5 * h * vx, y + 0.5 * h * vy)[2]
        if not settled and calm:
            settled = (
                abs(e) < 0.5
                and abs(_wrap(psi - psi_p)) < math.radians(0.5)
                and abs(u - speed) < 0.05
                and abs(v) < 0.05
                and abs(n_k[2]) < math.radians(0.2)
            )
        if settled:  # on the line: along the route at the commanded speed
            cp, sp = math.cos(psi_p), math.sin(psi_p)
            e_k[0], e_k[1], e_k[2] = x + speed * h * cp + e * sp, y + speed * h * sp - e * cp, psi_p
            n_k[0], n_k[1], n_k[2] = speed, 0.0, 0.0
            continue
        ref[0] = psi_ref
        steps = max(1, int(round(h / dt)))
        _rollout(e_k, n_k, speeds, ref, dt, 0.0, steps, c, t1, e1, n1, env, math.inf)
        e_k[0], e_k[1], e_k[2] = e1[0, 0], e1[0, 1], e1[0, 2]
        n_k[0], n_k[1], n_k[2] = n1[0, 0], n1[0, 1], n1[0, 2]
    return n


class FossenPDRollout:
    """:class:`usvlab.ClosedLoopRollout` for ``fossen3dof`` + ``pd`` + semi-implicit Euler."""

    def __init__(self, plant: Fossen3DOF, controller: PD) -> None:
        p, g = plant.params, controller.params
        inf = np.inf
        self.coefficients = np.array(
            [
                p.m11,
                p.m22,
                p.m23,
                p.m32,
                p.m33,
                p.X_u1,
                p.X_u2,
                p.X_u3,
                p.Y_v1,
                p.Y_v2,
                p.Y_v3,
                p.N_r1,
                p.N_r2,
                p.N_r3,
                inf if p.tau_u_max is None else p.tau_u_max,
                inf if p.tau_r_max is None else p.tau_r_max,
                g.K_pu,
                g.K_ppsi,
                g.K_dpsi,
            ]
        )

    def __call__(
        self,
        eta0: Array,
        nu0: Array,
        speeds: Array,
        headings: Array,
        dt: float,
        tolerance: float,
        max_steps: int,
        *,
        disturbance: DisturbanceEstimate | None = None,
        speed_tolerance: float = math.inf,
    ) -> RolloutResult:
        """The compiled rollout (see :class:`usvlab.ClosedLoopRollout`), in the ``disturbance`` if one is given."""
        env = _CALM if disturbance is None or disturbance.is_calm else disturbance.vector
        n = len(speeds)
        t, eta, nu = np.empty(n), np.empty((n, 3)), np.empty((n, 3))
        steps = _rollout(
            np.ascontiguousarray(eta0, dtype=float),
            np.ascontiguousarray(nu0, dtype=float),
            np.ascontiguousarray(speeds, dtype=float),
            np.ascontiguousarray(headings, dtype=float),
            float(dt),
            float(tolerance),
            int(max_steps),
            self.coefficients,
            t,
            eta,
            nu,
            env,
            float(speed_tolerance),
        )
        return RolloutResult(t, eta, nu, int(steps))

    def guided(
        self,
        eta0: Array,
        nu0: Array,
        speed: float,
        route: Array,
        leg: int,
        lookahead: float,
        times: Array,
        dt: float,
        *,
        disturbance: DisturbanceEstimate | None = None,
    ) -> GuidedResult:
        """The compiled prediction under LOS guidance (see :func:`usvlab.contract.rollout.reference_guided`)."""
        env = _CALM if disturbance is None or disturbance.is_calm else disturbance.vector
        n = len(times)
        eta, nu = np.empty((n, 3)), np.empty((n, 3))
        count = _guided(
            np.array(eta0, dtype=float),
            np.array(nu0, dtype=float),
            float(speed),
            np.ascontiguousarray(route, dtype=float),
            int(leg),
            float(lookahead),
            np.ascontiguousarray(times, dtype=float),
            float(dt),
            self.coefficients,
            env,
            eta,
            nu,
        )
        return GuidedResult(eta[:count], nu[:count], int(count))


_CALM = np.zeros(5)
