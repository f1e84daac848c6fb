"""The settle-window integrator (flexmanip.integrators.exponential) against theory and tight references."""

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest

import flexmanip as fm
import ocp
from flexmanip.integrators import exponential


@pytest.fixture(scope="module")
def arm(one_link_arm):
    assert exponential.functions(one_link_arm, wait=True) is not None     # compiled (or from the disk cache)
    return one_link_arm


@pytest.fixture(scope="module")
def hanging_two_link():
    """The paper arm, two links, flexible joints, under gravity (non-zero holding torques)."""
    model = fm.FlexibleManipulator(fm.ManipulatorParams.paper(payload=True))
    assert exponential.functions(model, wait=True) is not None
    return model


def test_the_step_linearisation_is_the_models(hanging_two_link):
    """F and J of a step equal ``ode`` and ``fm.linearize`` at a moving, deflected state under torques
    (checks the compiled buffers' layout: a transposed or sparse block would not match)."""
    model = hanging_two_link
    rng = np.random.default_rng(3)
    x = fm.static_equilibrium(model, [-1.2, 0.4]).x + 1e-3 * rng.standard_normal(model.nx)
    u = np.array([3.0, -1.5])
    F, J = exponential.functions(model).linearise(x, u)
    lin = fm.linearize(model, x, u)
    np.testing.assert_allclose(F, np.asarray(model.ode(x, u)).ravel(), rtol=1e-10, atol=1e-9)
    np.testing.assert_allclose(J, lin.A, rtol=1e-9, atol=1e-9 * np.abs(lin.A).max())


def test_a_small_free_mode_swings_at_its_modal_frequency(arm):
    """Linear limit: 0.1 mm of the first flexible mode about rest is ``a phi cos(omega t)`` (omega, phi from
    the modal analysis, an independent reference), over 20 periods with a step of ~1/4 period."""
    xg = fm.static_equilibrium(arm, [0.0]).x
    modal = fm.modal_analysis(arm, xg, np.zeros(arm.nu), n_modes=1)
    phi, omega = modal.modes[:, 0], float(modal.frequencies[0])
    x = arm.symbols()["x"]
    J_tip = np.asarray(ca.Function("J", [x], [ca.jacobian(arm.tip_deflection(x), x)])(xg))[:, : arm.nq]
    a = 1e-4 / abs(float((J_tip @ phi)[0]))
    x0 = xg.copy()
    x0[: arm.nq] += a * phi
    period = 2 * math.pi / omega
    n, dt = 2000, 20 * period / 2000
    X = exponential.near_rest(exponential.functions(arm), x0, np.zeros(arm.nu), dt, n, period / 4)
    t = np.arange(n + 1) * dt
    tip = np.asarray(arm.tip_deflection(X.T)).ravel() - float(np.asarray(arm.tip_deflection(xg))[0, 0])
    expected = a * float((J_tip @ phi)[0]) * np.cos(omega * t)
    assert np.max(np.abs(tip - expected)) <= 2e-3 * 1e-4         # 0.2 % of the swing, after 20 periods


def test_the_energy_of_a_free_vibration_is_kept_to_second_order_in_the_amplitude(hanging_two_link):
    """No damping, torques held at the static ones, the four lowest modes excited: energy minus the
    torques' work must stay constant.  The method is exact for the linearised dynamics, so its drift
    comes from the nonlinearity alone: below 1e-3 of the vibration energy with 0.1 mm at the tips, and
    ~100 times less with ten times less amplitude (the integrator is not built to conserve energy:
    this tests its accuracy)."""
    model = hanging_two_link
    eq = fm.static_equilibrium(model, [-1.4, 0.3])
    assert ca.SX(model.symbols()["Q_damp"]).is_zero()            # the paper arm is undamped
    modal = fm.modal_analysis(model, eq.x, eq.u, n_modes=4)
    tip_eq = np.asarray(model.tip_deflection(eq.x)).ravel()
    drift = {}
    for amplitude in (2e-5, 2e-6):
        x0 = eq.x.copy()
        x0[: model.nq] += modal.modes @ (np.array([1.0, -0.7, 0.5, 0.3]) * amplitude)
        X = exponential.near_rest(exponential.functions(model), x0, eq.u, 1 / 2000, 2000, 0.005)
        # the held torques do work u . (theta - theta_0): E - u . theta is the conserved quantity
        H = np.asarray(model.energy(X.T)).ravel() - X[:, model.theta_indices] @ eq.u
        E_vib = float(model.energy(x0) - model.energy(eq.x))
        tips = np.abs(np.asarray(model.tip_deflection(X.T)).T - tip_eq).max()
        assert E_vib > 0 and 3 * amplitude < tips < 10 * amplitude          # ~0.1 mm, ~10 um
        drift[amplitude] = np.max(np.abs(H - H[0])) / E_vib
    assert drift[2e-5] <= 1e-3
    assert drift[2e-6] <= drift[2e-5] / 30


def test_a_released_arm_falls_as_cvodes_says():
    """Far from the linear regime: the one-link arm under gravity, its holding torque switched off at
    0.2 s, swings 0.8 rad in the window; the judge (exponential window) agrees with CVODES at rtol 1e-10
    in the peak residual and the final angle."""
    p = fm.ManipulatorParams.paper(payload=True)
    p = dataclasses.replace(p, links=p.links[:1], joints=p.joints[:1]).with_joints(stiffness=math.inf)
    model = fm.FlexibleManipulator(p)
    assert exponential.functions(model, wait=True) is not None
    eq = fm.static_equilibrium(model, [-1.0])
    released = fm.PiecewiseConstant([0.0, 0.2], [eq.u, [0.0]])        # exact jump at a knot, for every integrator
    r = ocp.residual_vibration(model, released, 0.2, 1.0, x0=eq.x)
    ref = ocp.residual_vibration(model, released, 0.2, 1.0, x0=eq.x, integrator="cvodes", rtol=1e-10, atol=1e-12)
    assert r.success and r.simulation.metadata["window_integrator"] == "exponential"
    assert abs(r.final_theta[0] - eq.x[0]) > 0.5
    assert r.peak_tip_deflection[0] == pytest.approx(ref.peak_tip_deflection[0], rel=2e-3)
    assert r.final_theta[0] == pytest.approx(ref.final_theta[0], abs=1e-4)


def test_the_judge_integrates_the_window_exponentially_and_agrees_with_cvodes(arm):
    """An unshaped move of the small arm: the window runs on the exponential integrator, and the peak
    residual, the energy and the end-effector error agree with CVODES at rtol 1e-10 (the judge's target)."""
    move = ocp.unshaped_move(arm, [0.0], [1.0], 0.5)
    r = ocp.residual_vibration(arm, move, 0.5, 0.3, goal=[1.0])
    ref = ocp.residual_vibration(arm, move, 0.5, 0.3, goal=[1.0], integrator="cvodes", rtol=1e-10, atol=1e-12)
    meta = r.simulation.metadata
    assert r.success and meta["window_integrator"] == "exponential", meta
    assert r.peak_tip_deflection[0] == pytest.approx(ref.peak_tip_deflection[0], rel=2e-3)
    assert r.residual_energy == pytest.approx(ref.residual_energy, rel=4e-3)
    assert r.end_effector_error == pytest.approx(ref.end_effector_error, rel=2e-3, abs=1e-9)
    assert r.simulation.t.size == ref.simulation.t.size
    np.testing.assert_allclose(r.simulation.t, ref.simulation.t)


def test_a_window_that_does_not_settle_is_integrated_by_the_moves_integrator(arm, monkeypatch):
    """When the exponential step does not settle, the move's integrator runs through the window, from
    the move's end, and the judge still agrees with CVODES at rtol 1e-10."""
    unsettled = exponential.settle_window

    def refuse(*args, **kwargs):
        run = unsettled(*args, **kwargs)
        return dataclasses.replace(run, success=False, message="refused by the test")

    monkeypatch.setattr(exponential, "settle_window", refuse)
    move = ocp.unshaped_move(arm, [0.0], [1.0], 0.5)
    r = ocp.residual_vibration(arm, move, 0.5, 0.3, goal=[1.0])
    ref = ocp.residual_vibration(arm, move, 0.5, 0.3, goal=[1.0], integrator="cvodes", rtol=1e-10, atol=1e-12)
    meta = r.simulation.metadata
    assert r.success and meta["window_integrator"] == "radau" and meta["window_message"] == "refused by the test"
    np.testing.assert_allclose(r.simulation.t, ref.simulation.t)
    assert r.peak_tip_deflection[0] == pytest.approx(ref.peak_tip_deflection[0], rel=2e-3)
    assert r.residual_energy == pytest.approx(ref.residual_energy, rel=4e-3)


def test_settle_window_reports_a_figure_that_does_not_settle(arm):
    xg = fm.static_equilibrium(arm, [0.0]).x
    calls = iter(range(100))
    run = exponential.settle_window(exponential.functions(arm), xg, np.zeros(1), 1e-3, 100,
                                    lambda X: float(next(calls)), 1e-3)
    assert not run.success and "did not agree" in run.message
    assert run.x.shape == (101, arm.nx) and run.steps > 0


def test_an_uneven_window_grid_is_integrated_in_one_run(arm):
    """The window needs evenly spaced samples; otherwise the move's integrator runs through it."""
    from ocp.evaluation import simulate_move

    move = ocp.unshaped_move(arm, [0.0], [1.0], 0.5)
    t = np.concatenate([np.linspace(0, 0.5, 51), 0.5 + np.sort(np.random.default_rng(1).uniform(0, 0.2, 40))])
    x0 = fm.static_equilibrium(arm, [0.0]).x
    sim = simulate_move(arm, t, move, x0, lambda s: float(np.abs(s.tip_deflection[-1]).max()), window=0.5)
    assert sim.success and sim.metadata["window_integrator"] != "exponential"
    np.testing.assert_allclose(sim.t, t)
