"""Checks of the independent reference solutions in ``references.py``.

Every reference is compared with published tabulated values, closed-form
limits, or a second method derived independently (energy/Ritz, power series,
lumped models), so that the FEM tests that rely on them stand on checked ground.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import integrate, linalg

try:  # tests/ as a package or as a plain directory on sys.path
    from . import references as ref
except ImportError:  # pragma: no cover - depends on how pytest imports
    import references as ref

# Paper (Nahvi & Ahmadi) Table 1 values, used as a realistic parameter set.
PAPER = dict(
    EI=270.0, rho=1.4, L=0.5, hub_radius=0.05, hub_inertia=4e-3,
    joint_stiffness=33000.0, shaft_inertia=11e-3, tip_mass=0.5, tip_inertia=1.6e-3,
)


def beta_of(omega: np.ndarray, EI: float, rho: float, L: float) -> np.ndarray:
    """bL from omega = (bL)^2 sqrt(EI/(rho L^4))."""
    return np.sqrt(np.asarray(omega) / math.sqrt(EI / (rho * L**4)))


# ---------------------------------------------------------------------------
# 1. Clamped-free beam
# ---------------------------------------------------------------------------


def test_clamped_free_matches_tabulated_roots() -> None:
    EI, rho, L = 270.0, 1.4, 0.5
    beta = beta_of(ref.clamped_free_frequencies(EI, rho, L, 4), EI, rho, L)
    np.testing.assert_allclose(beta, [1.875104, 4.694091, 7.854757, 10.995541], atol=1e-6)
    np.testing.assert_allclose(beta, ref.CLAMPED_FREE_BETA_L[:4], rtol=1e-10)


def test_clamped_free_high_modes_and_residual() -> None:
    beta = beta_of(ref.clamped_free_frequencies(1.0, 1.0, 1.0, 15), 1.0, 1.0, 1.0)
    # residual of the classical form, relative to its natural scale cosh(bL)
    assert np.all(np.abs(1 + np.cos(beta) * np.cosh(beta)) / np.cosh(beta) < 1e-13)
    # asymptote bL -> (2n - 1) pi / 2, correction ~ 2 exp(-bL)
    n = np.arange(1, 16)
    asym = (2 * n - 1) * np.pi / 2
    assert np.all(np.abs(beta[5:] - asym[5:]) < 3 * np.exp(-asym[5:]) + 1e-12)
    assert np.all((np.diff(beta) > 2.8) & (np.diff(beta) < 3.2))  # none missed


def test_clamped_free_dimensional_scaling() -> None:
    w1 = ref.clamped_free_frequencies(1.0, 1.0, 1.0, 3)
    w2 = ref.clamped_free_frequencies(4.0, 0.25, 2.0, 3)  # sqrt(EI/rho)/L^2 = 1
    np.testing.assert_allclose(w1, w2, rtol=1e-13)
    np.testing.assert_allclose(w1[0], 3.5160152, rtol=1e-7)


def test_invalid_parameters_are_named() -> None:
    with pytest.raises(ValueError, match="EI"):
        ref.clamped_free_frequencies(-1.0, 1.0, 1.0, 2)
    with pytest.raises(ValueError, match="joint_stiffness"):
        ref.hub_joint_beam_frequencies(1, 1, 1, 0, 0, 0.0, 1, n_modes=1)
    with pytest.raises(ValueError, match="n_modes"):
        ref.clamped_free_frequencies(1.0, 1.0, 1.0, 0)


# ---------------------------------------------------------------------------
# 2. Cantilever with tip mass and rotary inertia
# ---------------------------------------------------------------------------


def test_tip_mass_zero_equals_clamped_free() -> None:
    a = ref.clamped_free_tip_mass_frequencies(270.0, 1.4, 0.5, 0.0, 0.0, 6)
    b = ref.clamped_free_frequencies(270.0, 1.4, 0.5, 6)
    np.testing.assert_allclose(a, b, rtol=1e-12)


def test_tip_mass_blevins_table() -> None:
    EI, rho, L = 270.0, 1.4, 0.5
    w = ref.clamped_free_tip_mass_frequencies(EI, rho, L, rho * L, 0.0, 1)
    assert abs(beta_of(w, EI, rho, L)[0] - ref.BLEVINS_TIP_MASS_BETA1) < 5e-5


def test_large_tip_mass_is_a_spring_mass() -> None:
    EI, rho, L, M = 270.0, 1.4, 0.5, 700.0  # M/(rho L) = 1000
    w1 = ref.clamped_free_tip_mass_frequencies(EI, rho, L, M, 0.0, 1)[0]
    assert abs(w1 / math.sqrt(3 * EI / (M * L**3)) - 1) < 2e-4
    # Rayleigh with the static shape: effective beam mass 33/140 rho L
    w_rayleigh = math.sqrt(3 * EI / ((M + 33 / 140 * rho * L) * L**3))
    assert abs(w1 / w_rayleigh - 1) < 1e-6


def test_tip_body_on_massless_beam() -> None:
    # rho -> 0: 2-DOF tip body (w, theta) on the cantilever stiffness matrix;
    # this checks the sign of the rotary-inertia coupling.
    EI, L, M, J = 2.0, 0.7, 1.3, 0.09
    K = EI / L**3 * np.array([[12.0, -6 * L], [-6 * L, 4 * L**2]])
    w_lumped = np.sqrt(linalg.eigh(K, np.diag([M, J]), eigvals_only=True))
    w = ref.clamped_free_tip_mass_frequencies(EI, 1e-7, L, M, J, 2)
    np.testing.assert_allclose(w, w_lumped, rtol=1e-6)


@pytest.mark.parametrize(
    "M, J, expected",
    [
        (0.0, 1e9, [2.365020, 5.497804]),  # slope held: clamped-guided, tan b + tanh b = 0
        (1e9, 0.0, [3.926602, 7.068583]),  # deflection held: clamped-pinned, tan b = tanh b
        (1e9, 1e9, [4.730041, 7.853205]),  # both held: clamped-clamped
    ],
)
def test_huge_tip_body_gives_classical_end_conditions(M: float, J: float, expected: list[float]) -> None:
    n_low = (M > 0) + (J > 0)  # near-zero modes of the heavy tip body
    w = ref.clamped_free_tip_mass_frequencies(1.0, 1.0, 1.0, M, J, n_low + 2)
    np.testing.assert_allclose(np.sqrt(w[n_low:]), expected, atol=2e-6)


@pytest.mark.parametrize("mu, j", [(0.7, 0.3), (0.0, 2.0), (5.0, 0.01)])
def test_tip_body_determinant_matches_spectral_ritz(mu: float, j: float) -> None:
    # independent method: Legendre Ritz with w'(1)^2 rotary inertia term
    lam = ref._rotating_galerkin(0.0, 0.0, mu, False, 5, 40, j=j)
    w = ref.clamped_free_tip_mass_frequencies(1.0, 1.0, 1.0, mu, j, 5)
    np.testing.assert_allclose(w, lam, rtol=1e-10)
    # and the expanded frequency equation quoted in the docstring
    b = np.sqrt(w)
    c, s, ch, sh = np.cos(b), np.sin(b), np.cosh(b), np.sinh(b)
    f = 1 + c * ch + mu * b * (c * sh - s * ch) - j * b**3 * (s * ch + c * sh) + mu * j * b**4 * (1 - c * ch)
    assert np.all(np.abs(f) / (ch * (1 + mu * b + j * b**3 + mu * j * b**4)) < 1e-12)


# ---------------------------------------------------------------------------
# 3. Shaft - torsional spring - hub - beam - tip body
# ---------------------------------------------------------------------------


def test_rigid_joint_locked_motor_is_tip_mass_cantilever() -> None:
    p = dict(PAPER)
    exact = ref.clamped_free_tip_mass_frequencies(p["EI"], p["rho"], p["L"], p["tip_mass"], p["tip_inertia"], 4)
    p["joint_stiffness"] = math.inf
    np.testing.assert_allclose(ref.hub_joint_beam_frequencies(**p, motor_locked=True, n_modes=4), exact, rtol=1e-12)
    p["joint_stiffness"] = 1e13
    np.testing.assert_allclose(ref.hub_joint_beam_frequencies(**p, motor_locked=True, n_modes=4), exact, rtol=1e-8)


def test_stiff_joint_free_motor_tends_to_rigid_joint() -> None:
    p = dict(PAPER, joint_stiffness=math.inf)
    rigid = ref.hub_joint_beam_frequencies(**p, motor_locked=False, n_modes=4)
    p["joint_stiffness"] = 1e12
    stiff = ref.hub_joint_beam_frequencies(**p, motor_locked=False, n_modes=4)
    np.testing.assert_allclose(stiff, rigid, rtol=1e-7)


@pytest.mark.parametrize("locked", [True, False])
def test_rigid_link_limit_is_joint_mode(locked: bool) -> None:
    p = {k: v for k, v in PAPER.items() if k != "EI"}
    w_rigid = ref.rigid_joint_mode_frequency(**p, motor_locked=locked)
    errs = []
    for EI in (270e5, 270e7):
        w = ref.hub_joint_beam_frequencies(EI=EI, **p, motor_locked=locked, n_modes=2)
        errs.append(abs(w[0] / w_rigid - 1))
        assert w[1] > 50 * w[0]  # the elastic modes are far above
    assert errs[1] < 1e-6
    assert 50 < errs[0] / errs[1] < 200  # error ~ 1/EI (omega_joint^2 / omega_beam^2)


def test_joint_mode_closed_form() -> None:
    p = {k: v for k, v in PAPER.items() if k != "EI"}
    jl = 4e-3 + 1.4 * (0.55**3 - 0.05**3) / 3 + 0.5 * 0.55**2 + 1.6e-3
    assert math.isclose(ref.load_inertia(1.4, 0.5, 0.05, 4e-3, 0.5, 1.6e-3), jl, rel_tol=1e-14)
    assert math.isclose(ref.rigid_joint_mode_frequency(**p, motor_locked=True), math.sqrt(33000 / jl), rel_tol=1e-14)
    assert math.isclose(
        ref.rigid_joint_mode_frequency(**p, motor_locked=False), math.sqrt(33000 * (1 / 11e-3 + 1 / jl)), rel_tol=1e-14
    )


def test_free_hub_limits() -> None:
    # massless hub of zero radius, rigid joint, free: pinned-free beam (tan b = tanh b)
    w = ref.hub_joint_beam_frequencies(1.0, 1.0, 1.0, 0.0, 0.0, math.inf, 0.0, n_modes=3)
    np.testing.assert_allclose(np.sqrt(w), [3.926602, 7.068583, 10.210176], atol=2e-6)
    # a massless shaft just follows the hub, whatever the spring
    w_soft = ref.hub_joint_beam_frequencies(1.0, 1.0, 1.0, 0.0, 0.0, 3.0, 0.0, n_modes=3)
    np.testing.assert_allclose(w_soft, w, rtol=1e-12)
    # huge hub inertia: the beam is clamped at the rim
    w = ref.hub_joint_beam_frequencies(1.0, 1.0, 1.0, 0.3, 1e10, math.inf, 0.0, n_modes=3)
    np.testing.assert_allclose(w, ref.clamped_free_frequencies(1.0, 1.0, 1.0, 3), rtol=1e-8)


@pytest.mark.parametrize("locked", [True, False])
def test_hub_system_on_massless_beam(locked: bool) -> None:
    # rho -> 0: lumped model in (phi_s, phi_h, w_e, theta_e), elastic tip
    # deflection/slope relative to the hub frame, derived from energy only:
    # T = J_s phi_s'^2/2 + J_h phi_h'^2/2 + M ((r+L) phi_h' + w_e')^2/2 + J (phi_h' + theta_e')^2/2
    # V = k (phi_h - phi_s)^2/2 + [w_e, theta_e] K_c [w_e, theta_e]^T / 2
    EI, L, r, Jh, k, Js, M, J = 50.0, 0.6, 0.12, 0.02, 400.0, 0.03, 0.8, 0.01
    R = r + L
    Mm = np.zeros((4, 4))
    Mm[0, 0] = Js
    a = np.array([0.0, R, 1.0, 0.0])  # tip translation
    b = np.array([0.0, 1.0, 0.0, 1.0])  # tip rotation
    Mm += M * np.outer(a, a) + J * np.outer(b, b)
    Mm[1, 1] += Jh
    Kk = np.zeros((4, 4))
    Kk[np.ix_([0, 1], [0, 1])] = k * np.array([[1.0, -1.0], [-1.0, 1.0]])
    Kk[np.ix_([2, 3], [2, 3])] = EI / L**3 * np.array([[12.0, -6 * L], [-6 * L, 4 * L**2]])
    keep = [1, 2, 3] if locked else [0, 1, 2, 3]
    ev = linalg.eigh(Kk[np.ix_(keep, keep)], Mm[np.ix_(keep, keep)], eigvals_only=True)
    w_lumped = np.sqrt(ev[ev > 1e-9 * ev.max()])
    w = ref.hub_joint_beam_frequencies(EI, 1e-8, L, r, Jh, k, Js, M, J, locked, n_modes=3)
    np.testing.assert_allclose(w, w_lumped, rtol=1e-6)


def test_free_and_locked_spectra_interlace() -> None:
    # removing one constraint (the motor lock): 0 < l1 <= f1 <= l2 <= f2 ...
    locked = ref.hub_joint_beam_frequencies(**PAPER, motor_locked=True, n_modes=5)
    free = ref.hub_joint_beam_frequencies(**PAPER, motor_locked=False, n_modes=4)
    assert np.all(locked[:4] <= free) and np.all(free <= locked[1:])


# ---------------------------------------------------------------------------
# 4. Rotating cantilever
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("gamma", sorted(ref.ROTATING_CANTILEVER_FLAP_TABLE))
def test_rotating_flap_matches_published_table(gamma: float) -> None:
    lam = ref.rotating_cantilever_flap_frequencies(1.0, 1.0, 1.0, 0.0, gamma, 2)
    table = np.array(ref.ROTATING_CANTILEVER_FLAP_TABLE[gamma])
    np.testing.assert_allclose(lam, table, rtol=1e-4)
    # the table has 4 decimals; we agree to about one unit in the last place
    np.testing.assert_allclose(lam, table, atol=6e-5)


@pytest.mark.parametrize("d, mu, gamma", [(0.0, 0.0, 10.0), (0.1, 0.5, 3.0), (1.0, 0.2, 6.0)])
def test_rotating_galerkin_matches_power_series(d: float, mu: float, gamma: float) -> None:
    g = ref.rotating_cantilever_flap_frequencies(1.0, 1.0, 1.0, d, gamma, 3, tip_mass=mu)
    s = ref.rotating_cantilever_flap_frequencies(1.0, 1.0, 1.0, d, gamma, 3, tip_mass=mu, method="series")
    np.testing.assert_allclose(g, s, rtol=1e-9)
    gi = ref.rotating_cantilever_inplane_frequencies(1.0, 1.0, 1.0, d, gamma, 3, tip_mass=mu)
    si = ref.rotating_cantilever_inplane_frequencies(1.0, 1.0, 1.0, d, gamma, 3, tip_mass=mu, method="series")
    np.testing.assert_allclose(gi, si, rtol=1e-9)


def test_rotating_galerkin_converged() -> None:
    a = ref.rotating_cantilever_flap_frequencies(1.0, 1.0, 1.0, 0.5, 8.0, 4, tip_mass=0.3, degree=30)
    b = ref.rotating_cantilever_flap_frequencies(1.0, 1.0, 1.0, 0.5, 8.0, 4, tip_mass=0.3, degree=50)
    np.testing.assert_allclose(a, b, rtol=1e-12)


@pytest.mark.parametrize("d, mu", [(0.0, 0.0), (0.1, 0.0), (0.1, 0.357)])
def test_inplane_is_flap_minus_spin_squared(d: float, mu: float) -> None:
    EI, rho, L = 270.0, 1.4, 0.5
    Omega = 150.0  # rad/s, above the first non-rotating frequency (~195 rad/s -> gamma 2.7)
    flap = ref.rotating_cantilever_flap_frequencies(EI, rho, L, d * L, Omega, 4, tip_mass=mu * rho * L)
    inpl = ref.rotating_cantilever_inplane_frequencies(EI, rho, L, d * L, Omega, 4, tip_mass=mu * rho * L)
    np.testing.assert_allclose(inpl**2, flap**2 - Omega**2, rtol=1e-11)
    still = ref.clamped_free_tip_mass_frequencies(EI, rho, L, mu * rho * L, 0.0, 4)
    assert np.all(flap > still) and inpl[0] > 0


def test_rotating_zero_spin_equals_beam_determinants() -> None:
    EI, rho, L, M = 270.0, 1.4, 0.5, 0.5
    np.testing.assert_allclose(
        ref.rotating_cantilever_flap_frequencies(EI, rho, L, 0.05, 0.0, 5),
        ref.clamped_free_frequencies(EI, rho, L, 5), rtol=1e-12,
    )
    np.testing.assert_allclose(
        ref.rotating_cantilever_inplane_frequencies(EI, rho, L, 0.05, 0.0, 5, tip_mass=M),
        ref.clamped_free_tip_mass_frequencies(EI, rho, L, M, 0.0, 5), rtol=1e-12,
    )


@pytest.mark.parametrize("d", [0.0, 0.5])
def test_southwell_coefficient_from_perturbation(d: float) -> None:
    # d(lambda^2)/d(gamma^2) at gamma = 0 equals int n^ phi'^2 / int phi^2
    # (first-order perturbation), n^ = ((1+d)^2 - (d+xi)^2)/2, phi = the
    # analytic clamped-free mode. d = 0, mode 1: the classical 1.193.
    gamma = 2e-3
    lam = ref.rotating_cantilever_flap_frequencies(1.0, 1.0, 1.0, d, gamma, 2)
    lam0 = ref.clamped_free_frequencies(1.0, 1.0, 1.0, 2)
    for i, b in enumerate(ref.CLAMPED_FREE_BETA_L[:2]):
        s = (math.cosh(b) + math.cos(b)) / (math.sinh(b) + math.sin(b))
        phi = lambda x: math.cosh(b * x) - math.cos(b * x) - s * (math.sinh(b * x) - math.sin(b * x))  # noqa: E731
        dphi = lambda x: b * (math.sinh(b * x) + math.sin(b * x) - s * (math.cosh(b * x) - math.cos(b * x)))  # noqa: E731
        num = integrate.quad(lambda x: ((1 + d) ** 2 - (d + x) ** 2) / 2 * dphi(x) ** 2, 0, 1, epsrel=1e-12)[0]
        den = integrate.quad(lambda x: phi(x) ** 2, 0, 1, epsrel=1e-12)[0]
        southwell = (lam[i] ** 2 - lam0[i] ** 2) / gamma**2
        assert abs(southwell / (num / den) - 1) < 1e-5
    if d == 0.0:
        assert abs((lam[0] ** 2 - lam0[0] ** 2) / gamma**2 - 1.193) < 1e-3


# ---------------------------------------------------------------------------
# 5. Rigid two-link arm
# ---------------------------------------------------------------------------

ARM = dict(
    rho1=1.4, L1=0.5, r1=0.05, Jh1=4e-3, Js1=11e-3,
    m_m2=0.3, Js2=11e-3, Jh2=4e-3,
    rho2=1.2, L2=0.45, r2=0.04, mL=0.5, JL=1.6e-3, gravity=9.81,
)


def _arm_points(q: np.ndarray, p: dict) -> tuple[list[np.ndarray], list[float]]:
    """Point masses of the arm (rods by exact Gauss-Legendre quadrature)."""
    x, w = np.polynomial.legendre.leggauss(6)
    pts, masses = [], []
    e1 = np.array([np.cos(q[0]), np.sin(q[0])])
    e2 = np.array([np.cos(q[0] + q[1]), np.sin(q[0] + q[1])])
    for xi, wi in zip(x, w):
        s1 = p["r1"] + p["L1"] * (xi + 1) / 2
        pts.append(s1 * e1)
        masses.append(p["rho1"] * p["L1"] * wi / 2)
        s2 = p["r2"] + p["L2"] * (xi + 1) / 2
        pts.append((p["r1"] + p["L1"]) * e1 + s2 * e2)
        masses.append(p["rho2"] * p["L2"] * wi / 2)
    pts += [(p["r1"] + p["L1"]) * e1, (p["r1"] + p["L1"]) * e1 + (p["r2"] + p["L2"]) * e2]
    masses += [p["m_m2"], p["mL"]]
    return pts, masses


def _arm_mass_matrix_numeric(q: np.ndarray, p: dict) -> np.ndarray:
    """M from point velocities by complex-step Jacobians, plus rotary inertias."""
    h = 1e-30
    _, masses = _arm_points(q, p)
    jac = []
    for k in range(2):
        dq = np.zeros(2, dtype=complex)
        dq[k] = 1j * h
        jac.append([pt.imag / h for pt in _arm_points(q + dq, p)[0]])
    M = np.zeros((2, 2))
    for n, m in enumerate(masses):
        Jp = np.column_stack([jac[0][n], jac[1][n]])
        M += m * Jp.T @ Jp
    M[0, 0] += p["Js1"] + p["Jh1"]
    M += (p["Js2"] + p["Jh2"] + p["JL"]) * np.ones((2, 2))
    return M


def _arm_potential(q: np.ndarray, p: dict) -> complex:
    pts, masses = _arm_points(q, p)
    return p["gravity"] * sum(m * pt[1] for pt, m in zip(pts, masses))


@pytest.mark.parametrize("q", [np.array([0.3, -1.1]), np.array([-2.0, 2.5]), np.array([1.0, 0.0])])
def test_rigid_two_link_mass_and_gravity(q: np.ndarray) -> None:
    M, _, g = ref.rigid_two_link_dynamics(q, [0.0, 0.0], **ARM)
    np.testing.assert_allclose(M, _arm_mass_matrix_numeric(q, ARM), rtol=1e-12)
    assert np.all(linalg.eigvalsh(M) > 0)
    h = 1e-30
    g_num = [(_arm_potential(q + 1j * h * np.eye(2)[k], ARM)).imag / h for k in range(2)]
    np.testing.assert_allclose(g, g_num, rtol=1e-12)


def test_rigid_two_link_coriolis_from_christoffel_symbols() -> None:
    q, qd = np.array([0.4, 0.9]), np.array([1.7, -2.3])
    _, c, _ = ref.rigid_two_link_dynamics(q, qd, **ARM)
    eps = 1e-6
    dM = []  # dM[k] = dM/dq_k
    for k in range(2):
        e = eps * np.eye(2)[k]
        dM.append((ref.rigid_two_link_dynamics(q + e, qd, **ARM)[0] - ref.rigid_two_link_dynamics(q - e, qd, **ARM)[0]) / (2 * eps))
    c_num = np.zeros(2)
    for i in range(2):
        for j in range(2):
            for k in range(2):
                gam = 0.5 * (dM[k][i, j] + dM[j][i, k] - dM[i][j, k])
                c_num[i] += gam * qd[j] * qd[k]
    np.testing.assert_allclose(c, c_num, rtol=1e-8, atol=1e-10)


def test_rigid_two_link_conserves_energy() -> None:
    def rhs(_t: float, x: np.ndarray) -> np.ndarray:
        M, c, g = ref.rigid_two_link_dynamics(x[:2], x[2:], **ARM)
        return np.concatenate([x[2:], np.linalg.solve(M, -c - g)])

    def energy(x: np.ndarray) -> float:
        M, _, _ = ref.rigid_two_link_dynamics(x[:2], x[2:], **ARM)
        return 0.5 * x[2:] @ M @ x[2:] + _arm_potential(x[:2], ARM)

    x0 = np.array([0.2, 0.8, 0.0, 3.0])
    sol = integrate.solve_ivp(rhs, (0.0, 2.0), x0, method="DOP853", rtol=1e-11, atol=1e-12)
    e = [energy(x) for x in sol.y.T]
    assert np.ptp(e) < 1e-8 * (abs(e[0]) + 1.0)
    assert np.ptp(sol.y[1]) > 1.0  # the motion is not trivial


def test_rigid_two_link_textbook_point_rods() -> None:
    # Spong's uniform rods (r = 0, no hubs or point masses):
    # M11 = m1 lc1^2 + m2 (l1^2 + lc2^2 + 2 l1 lc2 cos q2) + I1 + I2, ...
    m1, l1, m2, l2 = 2.0, 0.8, 1.5, 0.6
    lc1, lc2, I1, I2 = l1 / 2, l2 / 2, m1 * l1**2 / 12, m2 * l2**2 / 12
    q, qd, g0 = np.array([0.7, -0.4]), np.array([0.5, 1.5]), 9.81
    M, c, g = ref.rigid_two_link_dynamics(q, qd, rho1=m1 / l1, L1=l1, rho2=m2 / l2, L2=l2, gravity=g0)
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    d11 = m1 * lc1**2 + m2 * (l1**2 + lc2**2 + 2 * l1 * lc2 * c2) + I1 + I2
    d12 = m2 * (lc2**2 + l1 * lc2 * c2) + I2
    d22 = m2 * lc2**2 + I2
    hh = -m2 * l1 * lc2 * s2
    np.testing.assert_allclose(M, [[d11, d12], [d12, d22]], rtol=1e-13)
    np.testing.assert_allclose(c, [hh * (2 * qd[0] * qd[1] + qd[1] ** 2), -hh * qd[0] ** 2], rtol=1e-13)
    phi2 = m2 * lc2 * g0 * math.cos(q[0] + q[1])
    phi1 = (m1 * lc1 + m2 * l1) * g0 * math.cos(q[0]) + phi2
    np.testing.assert_allclose(g, [phi1, phi2], rtol=1e-13)
