import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from usvlab.contract.integrators import rk4, semi_implicit_euler
from usvlab_fossen import Fossen3DOF

speeds = st.floats(-8, 8, allow_nan=False)
rates = st.floats(-1, 1, allow_nan=False)
nus = st.tuples(speeds, st.floats(-3, 3), rates)


def matrices(p: Fossen3DOF.Params, nu):
    u, v, r = nu
    M = np.array([[p.m11, 0, 0], [0, p.m22, p.m23], [0, p.m32, p.m33]])
    C = np.array([[0, 0, -p.m22 * v - p.m23 * r], [0, 0, p.m11 * u], [p.m22 * v + p.m23 * r, -p.m11 * u, 0]])
    D = -np.diag(
        [
            p.X_u1 + p.X_u2 * abs(u) + p.X_u3 * u * u,
            p.Y_v1 + p.Y_v2 * abs(v) + p.Y_v3 * v * v,
            p.N_r1 + p.N_r2 * abs(r) + p.N_r3 * r * r,
        ]
    )
    return M, C, D


@given(nus)
def test_forces_match_eq1_matrices(nu):
    plant = Fossen3DOF()
    M, C, D = matrices(plant.params, nu)
    np.testing.assert_allclose(plant.hydrodynamic_forces(np.array([nu]))[0], C @ nu + D @ nu, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(plant.mass_matrix(), M)


@given(nus, st.floats(-50, 50), st.floats(0, 400))
def test_unforced_kinetic_energy_rate_is_not_positive(nu, m23, extra_damping):
    """dE/dt = nu^T M nu_dot = -nu^T D nu <= 0 when tau = 0 (C is skew-symmetric)."""
    plant = Fossen3DOF(m23=m23, m32=m23, Y_v1=-200.0 - extra_damping)
    nu_a = np.array([nu])
    nd = plant.nu_dot(np.zeros((1, 3)), nu_a, np.zeros((1, 3)))
    M = plant.mass_matrix()
    assert float(nu_a[0] @ M @ nd[0]) <= 1e-9 * (1 + float(nu_a[0] @ M @ nu_a[0]))


@settings(max_examples=40)
@given(nus)
def test_unforced_trajectory_never_gains_energy(nu):
    plant = Fossen3DOF()
    M = plant.mass_matrix()
    eta, v = np.zeros((1, 3)), np.array([nu])
    energy = [0.5 * v[0] @ M @ v[0]]
    for _ in range(300):
        eta, v = rk4(plant, eta, v, np.zeros((1, 3)), 0.05)
        energy.append(0.5 * v[0] @ M @ v[0])
    energy = np.array(energy)
    assert np.all(np.diff(energy) <= 1e-9 * (1 + energy[0]))


@given(
    st.lists(nus, min_size=1, max_size=12),
    st.lists(st.tuples(st.floats(-1e4, 1e4), st.floats(-1e4, 1e4)), min_size=12, max_size=12),
)
def test_batch_and_single_evaluation_agree(nu_list, taus):
    plant = Fossen3DOF(tau_u_max=5000.0)
    n = len(nu_list)
    nu = np.array(nu_list)
    eta = np.column_stack([np.arange(n), -np.arange(n), np.linspace(-3, 3, n)])
    tau = np.array([[a, 0.0, b] for a, b in taus[:n]])
    batch = plant.nu_dot(eta, nu, tau)
    for i in range(n):
        np.testing.assert_allclose(plant.nu_dot(eta[i : i + 1], nu[i : i + 1], tau[i : i + 1])[0], batch[i], rtol=1e-13)
    e1, n1 = semi_implicit_euler(plant, eta, nu, tau, 0.1)
    for i in range(n):
        ei, ni = semi_implicit_euler(plant, eta[i : i + 1], nu[i : i + 1], tau[i : i + 1], 0.1)
        np.testing.assert_allclose(ei[0], e1[i], rtol=1e-13)
        np.testing.assert_allclose(ni[0], n1[i], rtol=1e-13)


def test_saturation_limits_applied_forces():
    plant = Fossen3DOF(tau_u_max=100.0, tau_r_max=10.0)
    out = plant.actuate(np.array([[1e5, 3.0, -1e5]]))
    np.testing.assert_allclose(out, [[100.0, 3.0, -10.0]])


def test_semi_implicit_euler_is_eq_12():
    plant = Fossen3DOF()
    eta, nu, tau = np.array([[1.0, 2.0, 0.3]]), np.array([[3.0, 0.2, 0.05]]), np.array([[2000.0, 0.0, 500.0]])
    nu1 = nu + 0.1 * np.linalg.solve(plant.mass_matrix(), (tau - plant.hydrodynamic_forces(nu))[0])
    psi = eta[0, 2]
    J = np.array([[np.cos(psi), -np.sin(psi), 0], [np.sin(psi), np.cos(psi), 0], [0, 0, 1]])
    eta1 = eta[0] + 0.1 * J @ nu1[0]
    e, n = semi_implicit_euler(plant, eta, nu, tau, 0.1)
    np.testing.assert_allclose(n[0], nu1[0], rtol=1e-12)
    np.testing.assert_allclose(e[0], eta1, rtol=1e-12)


def test_rk4_is_fourth_order_against_scipy():
    from scipy.integrate import solve_ivp

    plant = Fossen3DOF()
    tau = np.array([[3000.0, 0.0, 2000.0]])

    def f(_t, s):
        eta, nu = s[None, :3], s[None, 3:]
        return np.concatenate([plant.eta_dot(eta, nu)[0], plant.nu_dot(eta, nu, tau)[0]])

    s0 = np.array([0, 0, 0, 2.0, 0, 0])
    ref = solve_ivp(f, (0, 10), s0, rtol=1e-12, atol=1e-12).y[:, -1]
    errs = []
    for h in (0.4, 0.2):
        eta, nu = s0[None, :3].copy(), s0[None, 3:].copy()
        for _ in range(int(round(10 / h))):
            eta, nu = rk4(plant, eta, nu, tau, h)
        errs.append(np.linalg.norm(np.concatenate([eta[0], nu[0]]) - ref))
    assert errs[1] < errs[0] / 10  # ~16 for a fourth-order method


def test_invalid_inertia_rejected():
    with pytest.raises(ValidationError, match="symmetric"):
        Fossen3DOF(m23=1.0, m32=2.0)
    with pytest.raises(ValidationError, match="X_u1"):
        Fossen3DOF(X_u1=10.0)
    with pytest.raises(ValidationError, match="Extra inputs"):
        Fossen3DOF(mass=1.0)
