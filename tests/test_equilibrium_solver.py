"""The one equilibrium solver (flexmanip._newton.newton): line search, failures, and both users agree."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import flexmanip as fm
from flexmanip._newton import newton


def _atan(z):
    return np.arctan(z), np.array([[1.0 / (1.0 + z[0] ** 2)]])


def test_line_search_converges_where_full_newton_steps_diverge():
    # full Newton steps on arctan(z) from z = 2 overshoot further every step (|z| grows without bound)
    z = np.array([2.0])
    for _ in range(5):
        r, J = _atan(z)
        z = z - np.linalg.solve(J, r)
    assert abs(z[0]) > 1e3
    sol = newton(_atan, np.array([2.0]), tol=1e-12, max_iter=50)
    assert sol.converged and abs(sol.z[0]) < 1e-12 and sol.iterations < 20


def test_no_root_is_reported_not_converged():
    sol = newton(lambda z: (np.array([z[0] ** 2 + 1.0]), np.array([[2.0 * z[0]]])), np.array([0.5]),
                 tol=1e-12, max_iter=30)
    assert not sol.converged and sol.residual >= 1.0 - 1e-12


def test_non_finite_start_is_an_error():
    with pytest.raises(ValueError, match="not finite"):
        newton(lambda z: (np.array([np.inf]), np.array([[1.0]])), np.zeros(1), tol=1e-10, max_iter=5)


def test_static_equilibrium_and_modal_analysis_use_the_same_equilibrium():
    link = fm.LinkParams(0.8, 1.2, 40.0, n_elements=3, hub_radius=0.05, hub_inertia=2e-3)
    p = fm.ManipulatorParams((link, link), (fm.JointParams(3000.0, 5e-3),) * 2, fm.Payload(0.3, 1e-3))
    model = fm.FlexibleManipulator(p, compile=False)
    eq = fm.static_equilibrium(model, np.zeros(2))
    res = fm.modal_analysis(model)                      # default point: the static equilibrium at theta = 0
    np.testing.assert_allclose(res.x, eq.x, atol=1e-12)
    np.testing.assert_allclose(res.u, eq.u, rtol=1e-10, atol=1e-12)
    # and it is an equilibrium: the free rows of the force vanish
    f = np.asarray(model.force(eq.x, eq.u)).ravel()
    assert np.max(np.abs(f)) < 1e-8


def test_static_sag_matches_beam_theory_through_the_solver():
    # rho g L^4 / (8 EI) for a horizontal cantilever under its own weight (fine mesh, weak gravity: linear)
    link = fm.LinkParams(1.0, 2.0, 500.0, n_elements=8)
    p = dataclasses.replace(fm.ManipulatorParams((link,), (fm.JointParams(),), stiffening=False), gravity=0.1)
    model = fm.FlexibleManipulator(p, compile=False)
    eq = fm.static_equilibrium(model, [0.0])
    tip = float(np.asarray(model.tip_deflection(eq.x)).ravel()[0])
    assert tip == pytest.approx(-2.0 * 0.1 * 1.0 / (8 * 500.0), rel=1e-6)
