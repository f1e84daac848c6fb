"""integrator="radau" (flexmanip.integrators.radau): agreement with CVODES, order, energy, dissipation, failures.

Small models and short horizons; no timing assertions (benchmarks/work_precision.py times it).
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest
import scipy.linalg

import flexmanip as fm
from flexmanip.integrators import radau


def _arm(gravity=9.81, n_elements=2, joint_stiffness=math.inf):
    link = fm.LinkParams(0.8, 1.2, 40.0, n_elements=n_elements, hub_radius=0.05, hub_inertia=2e-3)
    joint = fm.JointParams(stiffness=joint_stiffness, shaft_inertia=5e-3)
    return fm.FlexibleManipulator(fm.ManipulatorParams((link,), (joint,), gravity=gravity))


@pytest.fixture(scope="module")
def model():
    return _arm(joint_stiffness=2000.0)


@pytest.fixture(scope="module")
def x0(model):
    x = model.rest_state([0.4])
    x[model.nq + model.index("theta1")] = 2.0
    return x


TORQUE = fm.Sine(0.3, 3.0, offset=0.1)


def _rel_tip_error(a, b):
    return np.max(np.abs(a.tip_deflection - b.tip_deflection)) / np.max(np.abs(b.tip_deflection))


def test_agrees_with_cvodes_at_tight_tolerance(model, x0):
    t = np.linspace(0.0, 0.3, 301)
    ref = fm.simulate(model, t, TORQUE, x0=x0, rtol=1e-10, atol=1e-12)
    r = fm.simulate(model, t, TORQUE, x0=x0, integrator="radau", rtol=1e-9, atol=1e-11)
    assert r.success and r.status == "success", r.message
    assert r.metadata["integrator"] == "radau" and "radau" in r.message
    assert _rel_tip_error(r, ref) < 1e-6
    assert np.max(np.abs(r["theta1"] - ref["theta1"])) < 1e-8
    assert np.array_equal(r.t, t) and np.allclose(r.u, ref.u)


def test_error_falls_as_the_tolerance_tightens(model, x0):
    t = np.linspace(0.0, 0.3, 301)
    ref = fm.simulate(model, t, TORQUE, x0=x0, rtol=1e-11, atol=1e-13)
    errs = [_rel_tip_error(fm.simulate(model, t, TORQUE, x0=x0, integrator="radau", rtol=r, atol=r * 1e-2), ref)
            for r in (1e-4, 1e-6, 1e-8)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-5


def test_piecewise_constant_torque_jumps_are_exact(model, x0):
    t = np.linspace(0.0, 0.2, 41)
    u = 0.2 * np.sin(30 * t)[:, None]
    ref = fm.simulate(model, t, u, x0=x0, rtol=1e-10, atol=1e-12)
    r = fm.simulate(model, t, u, x0=x0, integrator="radau", rtol=1e-9, atol=1e-11)
    assert r.success, r.message
    assert _rel_tip_error(r, ref) < 1e-6
    lin = fm.simulate(model, t, u, x0=x0, hold="linear", integrator="radau", rtol=1e-9, atol=1e-11)
    ref_lin = fm.simulate(model, t, u, x0=x0, hold="linear", rtol=1e-10, atol=1e-12)
    assert _rel_tip_error(lin, ref_lin) < 1e-6


def test_convergence_order_five_on_a_rigid_double_pendulum():
    """Fixed steps on a nonlinear arm (gravity, Coriolis) without stiff modes: the end-point error
    falls like h^5 (Radau IIA's classical order)."""
    p = fm.ManipulatorParams.paper(payload=True, n_elements=0).with_joints(stiffness=math.inf)
    arm = fm.FlexibleManipulator(p)
    x0 = arm.rest_state([0.3, 0.5])
    x0[arm.nq:] = [3.0, -4.0]
    torque = fm.Sine([0.5, 0.2], 1.0)
    t = np.array([0.0, 0.4])
    tab = radau.input_table(torque, 0.0, 0.4, arm.nu)
    ref = fm.simulate(arm, t, torque, x0=x0, rtol=1e-13, atol=1e-15).x[-1]
    errs = []
    for h in (0.04, 0.02, 0.01):
        out = radau.integrate(arm, t, x0, *tab[:3], table_d=tab[3], rtol=1e-12, atol=1e-14, max_step=None,
                                   max_num_steps=10**5, max_state=1e6, fixed_step=h)
        assert out["code"] == 0 and out["stats"]["naccepted"] == round(0.4 / h)
        errs.append(np.max(np.abs(out["x"][-1] - ref)))
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    assert np.all(orders > 4.7), (errs, orders)


def _modes(model):
    K, _ = radau._frozen_matrices(model)
    M = np.asarray(model.mass_matrix(np.zeros(model.nq)))
    w2, phi = scipy.linalg.eigh(K, M)
    return np.sqrt(np.clip(w2, 0.0, None)), phi, M, K


@pytest.mark.parametrize("omega_h", [0.05, 2.0, 20.0])
def test_free_mode_decays_by_the_stability_function(omega_h):
    """One undamped mode (linear regime) loses amplitude |R(i omega h)| per step, as Radau IIA's
    stability function says: nothing for resolved modes, almost all for unresolved ones."""
    arm = _arm(gravity=0.0, joint_stiffness=2000.0)
    omega, phi, M, K = _modes(arm)
    k = int(np.argmax(omega))                                    # the highest mode
    h = omega_h / omega[k]
    n = 6
    x0 = np.concatenate([1e-7 * phi[:, k], np.zeros(arm.nq)])
    t = np.array([0.0, n * h])
    tab = radau.input_table(fm.Constant([0.0]), 0.0, n * h, arm.nu)
    out = radau.integrate(arm, t, x0, *tab[:3], table_d=tab[3], rtol=1e-10, atol=1e-18, max_step=None,
                               max_num_steps=100, max_state=1e6, fixed_step=h)
    assert out["code"] == 0
    q, v = out["x"][-1][: arm.nq], out["x"][-1][arm.nq:]
    eta, eta_d = phi[:, k] @ M @ q, phi[:, k] @ M @ v           # modal coordinate (phi is M-orthonormal)
    amp = math.sqrt(eta**2 + (eta_d / omega[k]) ** 2) / 1e-7
    expected = float(radau.amplification(omega_h)) ** n
    assert amp == pytest.approx(expected, rel=1e-3, abs=1e-9)


def test_amplification_is_l_stable():
    r = radau.amplification([0.0, 0.3, 1.0, 10.0, 1e3])
    assert r[0] == 1.0 and 1 - 1e-6 < r[1] < 1.0 and np.all(np.diff(r) < 0)
    assert r[2] == pytest.approx(1 - 1.3e-4, abs=1e-5)
    assert r[-1] == pytest.approx(3e-3, rel=1e-2)                  # ~3 / (omega h): L-stable


def test_energy_of_the_free_arm_drifts_little_and_only_down():
    """No torque, no damping: the energy stays put up to the tolerance; what the method removes is
    the share of the unresolved modes, so it can only fall."""
    arm = _arm(gravity=9.81, joint_stiffness=2000.0)
    x0 = arm.rest_state([0.4])
    x0[arm.nq + arm.index("theta1")] = 2.0
    t = np.linspace(0.0, 1.0, 201)
    r = fm.simulate(arm, t, None, x0=x0, integrator="radau", rtol=1e-7, atol=1e-9)
    assert r.success, r.message
    E = r.energy
    drift = (E - E[0]) / abs(E[0])
    assert np.max(np.abs(drift)) < 1e-4
    assert np.max(drift) < 1e-6                                  # never gains energy beyond the tolerance
    assert abs(r["theta1"][-1] - r["theta1"][0]) > 0.5           # and it did move


def test_simulate_motion_agrees_with_cvodes():
    arm = fm.FlexibleManipulator(fm.ManipulatorParams.paper(payload=True))
    move = fm.QuinticMove([0.0, 0.0], [1.0, 0.5], 0.5)
    t = np.linspace(0.0, 0.6, 61)
    ref = fm.simulate_motion(arm, t, move, rtol=1e-10, atol=1e-12)
    r = fm.simulate_motion(arm, t, move, integrator="radau", rtol=1e-9, atol=1e-11)
    assert r.success, r.message
    assert "radau" in r.message and r.metadata["integrator"] == "radau"
    assert _rel_tip_error(r, ref) < 1e-6
    assert np.max(np.abs(r.u - ref.u)) < 1e-4 * np.max(np.abs(ref.u))
    assert np.array_equal(r["theta1"], ref["theta1"])          # the prescribed angles exactly


def test_too_many_steps_returns_the_prefix(model, x0):
    t = np.linspace(0.0, 0.2, 101)
    full = fm.simulate(model, t, TORQUE, x0=x0, integrator="radau")
    r = fm.simulate(model, t, TORQUE, x0=x0, integrator="radau", max_num_steps=2)   # per output interval
    assert not r.success and r.status == "step_failure"
    assert "max_num_steps = 2" in r.message and "radau failed at t = " in r.message
    assert 1 <= r.t.size < t.size and np.allclose(r.x, full.x[: r.t.size], atol=1e-12)


def test_blow_up_and_nan_torque_keep_the_prefix(model, x0):
    t = np.linspace(0.0, 0.2, 101)
    arm = _arm(gravity=0.0)
    r = fm.simulate(arm, t, fm.Constant(0.5), integrator="radau", max_state=0.5)   # the rate grows ~20 rad/s^2
    free = fm.simulate(arm, t, fm.Constant(0.5), integrator="radau")
    assert r.status == "blow_up" and not r.success and "max_state" in r.message
    assert 1 < r.t.size < t.size and np.all(np.abs(r.x) <= 0.5)
    assert np.max(np.abs(free.x[r.t.size])) > 0.5 and np.allclose(r.x, free.x[: r.t.size], atol=1e-12)
    u = np.full((101, 1), 0.2)
    u[60:] = np.nan
    r = fm.simulate(model, t, u, integrator="radau")
    full = fm.simulate(model, t[:61], np.full((61, 1), 0.2), integrator="radau")
    assert r.status == "nan_input" and not r.success and "not finite" in r.message
    assert np.array_equal(r.t, t[:61]) and np.allclose(r.x, full.x, atol=1e-12)


def test_chunks_and_progress(model, x0):
    t = np.linspace(0.0, 0.2, 201)
    seen = []
    r = fm.simulate(model, t, TORQUE, x0=x0, integrator="radau", chunks=4,
                    progress=lambda a, b: seen.append((a, b)))
    one = fm.simulate(model, t, TORQUE, x0=x0, integrator="radau")
    assert r.success and r.stats["n_chunks"] == 4 and len(seen) == 4 and seen[-1] == (0.2, 0.2)
    assert np.max(np.abs(r.tip_deflection - one.tip_deflection)) < 1e-3 * np.max(np.abs(one.tip_deflection))


@pytest.mark.filterwarnings("ignore:flexmanip. compiled model functions unavailable")
def test_options_are_refused_and_no_compiler_falls_back_to_cvodes(model, x0, monkeypatch):
    t = np.linspace(0.0, 0.05, 11)
    with pytest.raises(ValueError, match="options"):
        fm.simulate(model, t, TORQUE, x0=x0, integrator="radau", max_order=2)
    arm = _arm()
    from flexmanip import codegen
    monkeypatch.setattr(codegen, "find_compiler", lambda: None)
    with pytest.warns(codegen.CompilationWarning, match="radau"):
        r = fm.simulate(arm, t, TORQUE, integrator="radau")
    assert r.success and r.metadata["integrator"] == "cvodes"


def test_the_library_is_built_once_per_model(model, x0):
    t = np.linspace(0.0, 0.05, 11)
    fm.simulate(model, t, TORQUE, x0=x0, integrator="radau")
    lib = model.cache["integrators.radau_library"]
    fm.simulate(model, t, TORQUE, x0=x0, integrator="radau")
    assert model.cache["integrators.radau_library"] is lib
    twin = _arm(joint_stiffness=2000.0)                          # same model: loaded from the disk cache
    assert radau.library(twin).from_cache


def test_cvodes_integrators_are_reused_across_calls(model, x0):
    t = np.linspace(0.0, 0.05, 11)
    a = fm.simulate(model, t, np.full((11, 1), 0.1), integrator="cvodes")
    n = len(model.cache["simulate.integrators"])
    b = fm.simulate(model, t, np.full((11, 1), -0.2), integrator="cvodes")   # same grid shape, other values
    assert len(model.cache["simulate.integrators"]) == n and a.success and b.success
    assert not np.allclose(a.x[-1], b.x[-1])                     # and they did use the new values
    fm.simulate(model, t, TORQUE, x0=x0, rtol=1e-7)              # other tolerance: one more
    assert len(model.cache["simulate.integrators"]) == n + 1


def test_piecewise_cubic_torque_is_exact(model, x0):
    """The optimiser's C1 torque (ocp.RestToRest) is the input table's own form."""
    knots = np.linspace(0.0, 0.2, 9)
    prof = fm.PiecewiseCubic(knots, 0.3 * np.sin(20 * knots), 6.0 * np.cos(20 * knots))
    tab = radau.input_table(prof, 0.0, 0.25, 1)
    assert np.array_equal(tab[0], knots) and np.array_equal(tab[2], knots)
    t = np.linspace(0.0, 0.25, 51)
    ref = fm.simulate(model, t, prof, x0=x0, rtol=1e-10, atol=1e-12)
    r = fm.simulate(model, t, prof, x0=x0, integrator="radau", rtol=1e-9, atol=1e-11)
    assert r.success, r.message
    assert _rel_tip_error(r, ref) < 1e-6
