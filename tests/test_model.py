"""The CasADi Lagrangian against independent references.

Every expected value here comes from a closed form or a conservation law,
never from the model itself.
"""

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

import flexmanip as fm
from flexmanip import JointParams, LinkParams, ManipulatorParams, Payload
from references import rigid_two_link_dynamics

RNG = np.random.default_rng(20261213)


def random_state(model, angle=1.0, torsion=1e-3, deflection=1e-2, rate=1.0):
    """A random state with physically sized coordinates."""
    x = np.zeros(model.nx)
    x[model.theta_indices] = RNG.uniform(-angle, angle, model.nu)
    x[model.psi_indices] = RNG.normal(size=len(model.psi_indices)) * torsion
    for idx in model.elastic_indices:
        x[idx] = RNG.normal(size=len(idx)) * deflection
    x[model.nq:] = RNG.normal(size=model.nq) * rate
    return x


def three_link_mixed():
    """N = 3: flexible, rigid and flexible links; flexible, rigid, flexible joints."""
    return ManipulatorParams(
        links=(
            LinkParams(0.4, 1.2, 150.0, 3, 0.04, 3e-3, rayleigh_mass=0.5, rayleigh_stiffness=1e-4),
            LinkParams(0.3, 1.0, 100.0, 0, 0.03, 2e-3, hub_mass=0.2),
            LinkParams(0.25, 0.8, 80.0, 2, 0.02, 1e-3, hub_mass=0.1),
        ),
        joints=(
            JointParams(20000.0, 1e-2, damping=0.3),
            JointParams(math.inf, 8e-3, motor_mass=0.4),
            JointParams(15000.0, 5e-3, damping=0.1, motor_mass=0.3),
        ),
        payload=Payload(0.3, 1e-3),
    )


# ---------------------------------------------------------------------------
# contract
# ---------------------------------------------------------------------------
def test_paper_contract_sizes_and_names():
    model = fm.FlexibleManipulator(ManipulatorParams.paper(payload=True))
    assert (model.nq, model.nx, model.nu) == (12, 24, 2)
    assert model.coordinate_names == [
        "theta1", "psi1", "theta2", "psi2",
        "w1_1", "s1_1", "w1_2", "s1_2", "w2_1", "s2_1", "w2_2", "s2_2",
    ]
    assert model.state_names[12:] == [n + "_dot" for n in model.coordinate_names]
    x = random_state(model)
    assert np.asarray(model.ode(x, [0.3, -0.2])).shape == (24, 1)
    assert np.asarray(model.mass_matrix(x[:12])).shape == (12, 12)
    assert np.asarray(model.tip_deflection(x)).ravel().tolist() == [x[6], x[10]]
    assert np.asarray(model.end_effector(x)).shape == (2, 1)
    assert np.isfinite(float(model.energy(x)))


def test_rigid_links_and_joints_drop_coordinates():
    model = fm.FlexibleManipulator(three_link_mixed())
    assert model.coordinate_names == [
        "theta1", "psi1", "theta2", "theta3", "psi3",
        "w1_1", "s1_1", "w1_2", "s1_2", "w1_3", "s1_3", "w3_1", "s3_1", "w3_2", "s3_2",
    ]
    assert model.nu == 3 and model.nx == 30
    one = fm.FlexibleManipulator(ManipulatorParams(links=(LinkParams(1.0, 1.0, 1.0, 0),), joints=(JointParams(),)))
    assert one.coordinate_names == ["theta1"]


@pytest.mark.parametrize("params", [ManipulatorParams.paper(payload=True), three_link_mixed()],
                         ids=["paper", "three-link"])
def test_mass_matrix_symmetric_positive_definite(params):
    model = fm.FlexibleManipulator(params)
    for _ in range(20):
        x = random_state(model, angle=math.pi, deflection=0.05)
        M = np.asarray(model.mass_matrix(x[: model.nq]))
        np.testing.assert_array_equal(M, M.T)
        assert np.linalg.eigvalsh(M).min() > 0.0


# ---------------------------------------------------------------------------
# rigid limit: the textbook two-link arm
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("coupling", [True, False])
def test_rigid_limit_equals_textbook_two_link_arm(coupling):
    p = ManipulatorParams(
        links=(LinkParams(0.5, 1.4, 270.0, 0, 0.05, 4e-3),
               LinkParams(0.4, 1.1, 270.0, 0, 0.03, 3e-3, hub_mass=0.2)),
        joints=(JointParams(math.inf, 11e-3), JointParams(math.inf, 7e-3, motor_mass=0.3)),
        payload=Payload(0.5, 1.6e-3),
        gravity=9.81,
        tip_slope_coupling=coupling,
    )
    model = fm.FlexibleManipulator(p)
    assert model.coordinate_names == ["theta1", "theta2"]
    for _ in range(10):
        q, qd = RNG.uniform(-math.pi, math.pi, 2), RNG.normal(size=2) * 3
        M_ref, c_ref, g_ref = rigid_two_link_dynamics(
            q, qd, rho1=1.4, L1=0.5, r1=0.05, Jh1=4e-3, Js1=11e-3, m_m2=0.5, Js2=7e-3, Jh2=3e-3,
            rho2=1.1, L2=0.4, r2=0.03, mL=0.5, JL=1.6e-3, gravity=9.81,
        )
        x = np.concatenate([q, qd])
        np.testing.assert_allclose(np.asarray(model.mass_matrix(q)), M_ref, rtol=1e-10, atol=1e-12)
        f = np.asarray(model.force(x, [0.0, 0.0])).ravel()
        np.testing.assert_allclose(f, -(c_ref + g_ref), rtol=1e-10, atol=1e-10)
        tau = RNG.normal(size=2)
        f_tau = np.asarray(model.force(x, tau)).ravel()
        np.testing.assert_allclose(f_tau - f, tau, rtol=1e-12, atol=1e-12)


# ---------------------------------------------------------------------------
# statics and the axial-shortening stiffening
# ---------------------------------------------------------------------------
def single_link(n_elements, tip_mass=0.0, tip_inertia=0.0, gravity=9.81, hub_radius=0.05, joint=None, **kw):
    return ManipulatorParams(
        links=(LinkParams(0.5, 1.4, 270.0, n_elements, hub_radius, 4e-3),),
        joints=(joint or JointParams(math.inf, 11e-3),),
        payload=Payload(tip_mass, tip_inertia),
        gravity=gravity,
        **kw,
    )


@pytest.mark.parametrize("n_elements", [1, 2, 5])
@pytest.mark.parametrize("tip_mass", [0.0, 0.5])
def test_static_sag_equals_beam_theory(n_elements, tip_mass):
    """Horizontal cantilever under gravity: w_tip = -(rho g L^4/8EI + m g L^3/3EI)."""
    rho, L, EI, g = 1.4, 0.5, 270.0, 9.81
    model = fm.FlexibleManipulator(single_link(n_elements, tip_mass, 1.6e-3))
    eq = fm.static_equilibrium(model, [0.0])
    w_tip = float(model.tip_deflection(eq.x)[0])
    expected = -(rho * g * L**4 / (8 * EI) + tip_mass * g * L**3 / (3 * EI))
    assert w_tip == pytest.approx(expected, rel=1e-10)
    # holding torque = moment of the weight about the joint axis (r_h = 0.05)
    r = 0.05
    moment = rho * g * ((r + L) ** 2 - r**2) / 2 + tip_mass * g * (r + L)
    assert eq.u[0] == pytest.approx(moment, rel=1e-3)  # the sagged arm is slightly shorter


def _critical_gravity(params):
    """Gravity at which the upright cantilever loses stability (smallest g with det K = 0)."""
    def K_elastic(g):
        model = fm.FlexibleManipulator(dataclasses.replace(params, gravity=g))
        sym = model.symbols()
        K = ca.Function("K", [sym["x"], sym["u"]], [-ca.jacobian(sym["f"], sym["q"])])
        idx = model.elastic_indices[0]
        return np.asarray(K(model.rest_state([math.pi / 2]), [0.0]))[np.ix_(idx, idx)]

    K0, K1 = K_elastic(0.0), K_elastic(1.0)
    Kgeo = K0 - K1               # the stiffness lost per unit g (linear in g)
    lam = np.linalg.eigvals(np.linalg.solve(Kgeo, K0)).real
    return lam[lam > 0].min()


def test_buckling_under_tip_load_equals_euler():
    """Upright cantilever with a tip mass: m g_cr = pi^2 EI / (4 L^2) (Euler, fixed-free)."""
    EI, L, m = 270.0, 0.5, 2.0
    params = dataclasses.replace(single_link(8, tip_mass=m, hub_radius=0.0).with_links(mass_per_length=1e-9))
    g_cr = _critical_gravity(params)
    assert m * g_cr == pytest.approx(math.pi**2 * EI / (4 * L**2), rel=1e-4)


def test_buckling_under_self_weight_equals_greenhill():
    """Upright cantilever under its own weight: (rho g)_cr L^3 / EI = 7.8373 (Greenhill)."""
    EI, L, rho = 270.0, 0.5, 1.4
    g_cr = _critical_gravity(single_link(8, hub_radius=0.0))
    assert rho * g_cr * L**3 / EI == pytest.approx(7.83734, rel=1e-4)


def test_stiffening_off_has_no_gravity_stiffness():
    params = single_link(4, tip_mass=0.5, hub_radius=0.0, stiffening=False)
    model = fm.FlexibleManipulator(params)
    sym = model.symbols()
    K = ca.Function("K", [sym["x"], sym["u"]], [-ca.jacobian(sym["f"], sym["q"])])
    idx = model.elastic_indices[0]
    Kup = np.asarray(K(model.rest_state([math.pi / 2]), [0.0]))[np.ix_(idx, idx)]
    model0 = fm.FlexibleManipulator(dataclasses.replace(params, gravity=0.0))
    sym0 = model0.symbols()
    K0 = ca.Function("K", [sym0["x"], sym0["u"]], [-ca.jacobian(sym0["f"], sym0["q"])])
    np.testing.assert_allclose(Kup, np.asarray(K0(model0.rest_state([math.pi / 2]), [0.0]))[np.ix_(idx, idx)],
                               rtol=1e-12, atol=1e-9)


# ---------------------------------------------------------------------------
# energy
# ---------------------------------------------------------------------------
@pytest.mark.parametrize("params", [ManipulatorParams.paper(payload=True), three_link_mixed()],
                         ids=["paper", "three-link-damped"])
def test_pointwise_power_balance(params):
    """dE/dt along the equations of motion = tau . theta_dot + damping power (<= 0)."""
    model = fm.FlexibleManipulator(params)
    sym = model.symbols()
    x, u = sym["x"], sym["u"]
    # terms of dE/dt = sum_i dE/dx_i xdot_i; their absolute sum sets the rounding scale
    terms = ca.Function("terms", [x, u], [ca.gradient(model.energy(x), x) * model.ode(x, u)])
    p0 = dataclasses.replace(
        params,
        links=tuple(dataclasses.replace(l, rayleigh_mass=0.0, rayleigh_stiffness=0.0) for l in params.links),
        joints=tuple(dataclasses.replace(j, damping=0.0) for j in params.joints),
    )
    undamped = fm.FlexibleManipulator(p0)
    x0, u0 = undamped.symbols()["x"], undamped.symbols()["u"]
    terms0 = ca.Function("terms0", [x0, u0], [ca.gradient(undamped.energy(x0), x0) * undamped.ode(x0, u0)])
    for _ in range(10):
        xv = random_state(model)
        tau = RNG.normal(size=model.nu)
        power_in = float(np.dot(tau, xv[model.nq:][model.theta_indices]))
        t0 = np.asarray(terms0(xv, tau)).ravel()
        assert t0.sum() == pytest.approx(power_in, abs=1e-12 * np.abs(t0).sum())
        t = np.asarray(terms(xv, np.zeros(model.nu))).ravel()
        assert t.sum() <= 1e-12 * np.abs(t).sum()
