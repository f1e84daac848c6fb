"""The floating-frame reduced model (``reduce_model(..., formulation="floating_frame")``).

References: the exact Galerkin projection of the full model on the same basis
(identical mass matrix and stiffness at an undeformed configuration, hence
identical frequencies, also when spinning), the full model itself with a
complete basis (the neglected energy terms are third order in the
deflection, so the error of the equations of motion falls like its square),
and its own energy conservation.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import flexmanip as fm

START, GOAL = (0.0, 0.0), (math.pi / 2, math.pi / 4)


@pytest.fixture(scope="module")
def horizontal() -> fm.FlexibleManipulator:
    p = dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=0.0)
    return fm.FlexibleManipulator(p, compile=False)


@pytest.fixture(scope="module")
def pair(horizontal):
    kw = dict(n_modes=4, at=[START, GOAL], rank_tol=1e-3, compile=False)
    return (fm.reduce_model(horizontal, **kw),
            fm.reduce_model(horizontal, formulation="floating_frame", **kw))


def test_same_coordinates_and_basis(pair):
    galerkin, ffr = pair
    assert isinstance(ffr, fm.ReducedManipulator)
    assert ffr.formulation == "floating_frame" and galerkin.formulation == "galerkin"
    assert ffr.coordinate_names == galerkin.coordinate_names
    np.testing.assert_array_equal(ffr.basis, galerkin.basis)


@pytest.mark.parametrize("theta", [START, GOAL, (0.3, -1.2)])
def test_mass_and_stiffness_at_rest_equal_galerkin(pair, theta):
    galerkin, ffr = pair
    x = ffr.rest_state(theta)
    Mg, Mf = (np.asarray(m.mass_matrix(x[: m.nq])) for m in pair)
    np.testing.assert_allclose(Mf, Mg, rtol=0, atol=1e-12 * np.abs(Mg).max())
    wg = fm.natural_frequencies(galerkin, x)
    wf = fm.natural_frequencies(ffr, x)
    np.testing.assert_allclose(wf, wg, rtol=1e-9)


def test_first_four_frequencies_of_the_full_model_at_start_and_goal(horizontal, pair):
    _, ffr = pair
    for theta in (START, GOAL):
        w_full = fm.natural_frequencies(horizontal, horizontal.rest_state(theta))[:4]
        w = fm.natural_frequencies(ffr, ffr.rest_state(theta))[:4]
        np.testing.assert_allclose(w, w_full, rtol=5e-3)


@pytest.mark.parametrize("spin", [5.0, 30.0])
def test_rotating_frequencies_equal_galerkin(pair, spin):
    """Centrifugal stiffening is second order: kept exactly."""
    galerkin, ffr = pair
    np.testing.assert_allclose(fm.natural_frequencies(ffr, spin_rate=spin),
                               fm.natural_frequencies(galerkin, spin_rate=spin), rtol=1e-7)


def test_neglected_terms_are_third_order(horizontal):
    """With every mode kept, the accelerations differ from the full model's by O(deflection^2)."""
    ffr = fm.reduce_model(horizontal, n_modes=horizontal.nq - horizontal.nu, formulation="floating_frame",
                          compile=False)
    rng = np.random.default_rng(1)
    nq = ffr.nq
    direction = np.concatenate([np.zeros(2), rng.normal(size=nq - 2), np.zeros(2), rng.normal(size=nq - 2)])
    base = np.concatenate([[0.4, -0.7], np.zeros(nq - 2), [2.0, -1.5], np.zeros(nq - 2)])
    u = np.array([3.0, -1.0])
    errors = []
    for eps in (4e-3, 2e-3, 1e-3):
        xr = base + eps * direction
        xf = ffr.expand(xr)
        # full-model accelerations in reduced coordinates (the basis is square: exact)
        a_full = np.linalg.solve(ffr.basis, np.asarray(horizontal.ode(xf, u)).ravel()[horizontal.nq:])
        a_ffr = np.asarray(ffr.ode(xr, u)).ravel()[nq:]
        errors.append(np.abs(a_ffr - a_full).max())
    ratios = np.array(errors[:-1]) / np.array(errors[1:])
    assert np.all(ratios > 3.5), (errors, ratios)       # 2^2 = 4 for third-order terms in T (O(eps^2) forces)


def test_energy_conserved_by_its_own_dynamics(pair):
    _, ffr = pair
    x0 = ffr.rest_state([0.2, 0.5])
    x0[ffr.nq:ffr.nq + 2] = [3.0, -2.0]          # spinning shafts excite the modes
    res = fm.simulate(ffr, np.linspace(0, 0.5, 51), None, x0=x0, rtol=1e-10, atol=1e-12)
    assert res.success
    E = np.asarray(ffr.energy(res.x.T)).ravel()
    assert np.ptp(E) < 1e-8 * abs(E[0])


def test_gravity_sag_matches_galerkin():
    p = fm.ManipulatorParams.paper(payload=True)
    full = fm.FlexibleManipulator(p, compile=False)
    kw = dict(n_modes=2, at=[(-math.pi / 2, 0.0), (0.0, 0.0)], compile=False)
    galerkin = fm.reduce_model(full, **kw)
    ffr = fm.reduce_model(full, formulation="floating_frame", **kw)
    for theta in kw["at"]:
        eg = fm.static_equilibrium(galerkin, theta)
        ef = fm.static_equilibrium(ffr, theta)
        tip_g = np.asarray(galerkin.tip_deflection(eg.x)).ravel()
        tip_f = np.asarray(ffr.tip_deflection(ef.x)).ravel()
        np.testing.assert_allclose(tip_f, tip_g, rtol=1e-4, atol=1e-9)
        np.testing.assert_allclose(ef.u, eg.u, rtol=1e-6)


def test_cheaper_than_the_galerkin_projection_and_the_full_model(horizontal, pair):
    galerkin, ffr = pair
    n = ffr.ode.n_instructions()
    assert n < 0.5 * galerkin.ode.n_instructions()
    assert n < 0.5 * horizontal.ode.n_instructions()


def test_bad_formulation_is_refused(horizontal):
    with pytest.raises(ValueError, match="formulation"):
        fm.reduce_model(horizontal, formulation="modal")
