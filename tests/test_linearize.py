"""Linearisation: Jacobians of the nonlinear model and closed-form small-motion results."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

import flexmanip as fm

try:  # tests/ as a package or as a plain directory on sys.path
    from . import references as ref
except ImportError:  # pragma: no cover
    import references as ref

EI, RHO, L, R_H, J_H = 270.0, 1.4, 0.5, 0.05, 4e-3
K_T, J_S, M_L, J_L = 33000.0, 11e-3, 0.5, 1.6e-3


@functools.lru_cache(maxsize=None)
def two_link_small() -> fm.FlexibleManipulator:
    """Paper arm with one element per link (cheap), payload, gravity."""
    p = fm.ManipulatorParams.paper(payload=True, n_elements=1)
    return fm.FlexibleManipulator(p)


def _fd_jacobian(fun, z0, h):
    z0 = np.asarray(z0, dtype=float)
    cols = []
    for k in range(z0.size):
        e = np.zeros_like(z0)
        e[k] = h[k] if np.ndim(h) else h
        cols.append((fun(z0 + e) - fun(z0 - e)) / (2 * e[k]))
    return np.column_stack(cols)


def test_A_B_match_central_differences_of_ode_away_from_equilibrium():
    """A, B are built from M, f and d(M qdd)/dq; check them against differences of model.ode."""
    model = two_link_small()
    rng = np.random.default_rng(1)
    x0 = model.rest_state([0.3, -0.7])
    x0[model.nq:] = rng.normal(size=model.nq) * 0.5                 # moving
    x0[model.psi_indices] = 1e-4
    for ks in model.elastic_indices:
        x0[ks] = rng.normal(size=len(ks)) * 1e-3
    u0 = np.array([1.0, -0.5])
    lin = fm.linearize(model, x0, u0)
    ode = lambda x: np.asarray(model.ode(x, u0)).ravel()          # noqa: E731
    h = 1e-6 * np.maximum(1.0, np.abs(x0))
    A_fd = _fd_jacobian(ode, x0, h)
    scale = np.abs(A_fd).max(axis=0, keepdims=True) + 1.0
    np.testing.assert_allclose(lin.A / scale, A_fd / scale, atol=1e-6)
    B_fd = _fd_jacobian(lambda u: np.asarray(model.ode(x0, u)).ravel(), u0, 1e-3)
    np.testing.assert_allclose(lin.B, B_fd, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(lin.xdot0, ode(x0), rtol=1e-12, atol=1e-9)


def test_rigid_link_outputs_and_input_matrix():
    """One rigid link: C of the end effector is (r+L)(-sin, cos) theta; B = 1/I on theta_dot."""
    p = fm.ManipulatorParams(
        links=(fm.LinkParams(L, RHO, EI, n_elements=0, hub_radius=R_H, hub_inertia=J_H),),
        joints=(fm.JointParams(shaft_inertia=J_S),), payload=fm.Payload(M_L, J_L), gravity=0.0)
    model = fm.FlexibleManipulator(p)
    th = 0.4
    lin = fm.linearize(model, model.rest_state([th]))
    I = J_S + ref.load_inertia(RHO, L, R_H, J_H, M_L, J_L)
    assert lin.B[1, 0] == pytest.approx(1.0 / I, rel=1e-12)
    assert lin.output_names == ["w_tip1", "ee_x", "ee_y"]
    a = R_H + L
    np.testing.assert_allclose(lin.C[1:, 0], [-a * math.sin(th), a * math.cos(th)], rtol=1e-12)
    np.testing.assert_allclose(lin.y0[1:], [a * math.cos(th), a * math.sin(th)], rtol=1e-12)
    np.testing.assert_allclose(lin.A, [[0, 1], [0, 0]], atol=1e-12)


def test_eigenvalues_of_A_are_the_natural_frequencies():
    """Undamped equilibrium: the eigenvalues of A are +- i omega (omega from the reference)."""
    p = fm.ManipulatorParams(
        links=(fm.LinkParams(L, RHO, EI, n_elements=0, hub_radius=R_H, hub_inertia=J_H),),
        joints=(fm.JointParams(stiffness=K_T, shaft_inertia=J_S),), payload=fm.Payload(M_L, J_L),
        gravity=0.0)
    model = fm.FlexibleManipulator(p)
    lam = fm.linearize(model, np.zeros(model.nx)).eigenvalues
    w_ref = ref.rigid_joint_mode_frequency(RHO, L, R_H, J_H, K_T, J_S, M_L, J_L)
    assert np.max(np.abs(lam.real)) < 1e-6 * w_ref
    assert np.max(lam.imag) == pytest.approx(w_ref, rel=1e-10)


def test_tip_deflection_output():
    """C row of w_tip picks the tip nodal deflection."""
    model = fm.FlexibleManipulator(fm.ManipulatorParams.paper(n_elements=2))
    eq = fm.static_equilibrium(model)
    lin = fm.linearize(model)                                           # default: that equilibrium
    np.testing.assert_allclose(lin.x0, eq.x)
    np.testing.assert_allclose(lin.u0, eq.u)
    for i, ks in enumerate(model.elastic_indices):
        expected = np.zeros(model.nx)
        expected[ks[-2]] = 1.0
        np.testing.assert_allclose(lin.C[i], expected, atol=1e-12)
    assert lin.D.shape == (model.nu + 2, model.nu) and not lin.D.any()
    assert np.max(np.abs(lin.xdot0)) < 1e-8                            # at an equilibrium


def test_bad_operating_point():
    model = two_link_small()
    with pytest.raises(ValueError, match="x must be"):
        fm.linearize(model, np.zeros(3))
    with pytest.raises(ValueError, match="u must be"):
        fm.linearize(model, np.zeros(model.nx), [1.0, np.nan])
    with pytest.raises(ValueError, match="u given without x"):
        fm.linearize(model, None, [1.0, 0.0])
    with pytest.raises(TypeError, match="model"):
        fm.linearize(object())


def test_to_control():
    control = pytest.importorskip("control")
    model = two_link_small()
    lin = fm.linearize(model, fm.static_equilibrium(model).x)
    sys = lin.to_control()
    assert isinstance(sys, control.StateSpace)
    np.testing.assert_allclose(np.asarray(sys.A), lin.A)
    np.testing.assert_allclose(np.asarray(sys.B), lin.B)
    np.testing.assert_allclose(np.asarray(sys.C), lin.C)
    assert sys.ninputs == model.nu and sys.noutputs == model.nu + 2
