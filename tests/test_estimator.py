"""The MPC's Kalman filter about the plan (ocp.PlanKalmanFilter) on the small one-link arm.

References that are not the filter itself:

* at the goal the linearised model is time-invariant: the filter's gain,
  iterated from an arbitrary covariance, converges to the steady-state
  Kalman gain from ``scipy.linalg.solve_discrete_are``;
* the true state is the full-model simulation, projected on the optimiser
  model: the estimate must converge to it from a wrong initial estimate;
* on an off-nominal arm the MPC fed by the filter must remove the drift the
  open-loop move leaves (as the state-feedback MPC does, tests/test_mpc.py).
"""

from __future__ import annotations


import numpy as np
import pytest
import scipy.linalg

import flexmanip as fm
import ocp

START, GOAL, T, LIMIT = [0.0], [1.0], 0.5, 20.0


@pytest.fixture(scope="module")
def move(one_link_move):
    return one_link_move                      # START -> GOAL in T, |tau| <= LIMIT (tests/conftest.py)


@pytest.fixture(scope="module")
def mpc(one_link_arm, move):
    return ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=LIMIT,
                   estimator=ocp.EstimatorSettings())


@pytest.fixture(scope="module")
def mpc_optimizer(one_link_arm, move):
    return ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=LIMIT,
                   estimator=ocp.EstimatorSettings(model="optimizer"))


@pytest.fixture(scope="module")
def heavy_arm(heavy_one_link_arm):
    return heavy_one_link_arm


@pytest.mark.parametrize("which", ["full", "optimizer"])
def test_steady_state_gain_is_the_dare_kalman_gain(mpc, mpc_optimizer, which):
    m = mpc if which == "full" else mpc_optimizer
    kf = m.estimator
    assert kf.filter_model is (m.model if which == "full" else m.optimizer_model)
    k_goal = len(m.x_ref) + 10                                # after the move: A, C at the goal
    nx = kf.filter_model.nx
    kf.reset(k_goal, covariance=1e-2 * np.eye(nx))
    y = kf.y_ref[-1]
    for _ in range(20000):
        kf.update(y)
        kf.predict(np.zeros(m.model.nu))
    kf.update(y)
    A, C, Q, R = kf.A[-1], kf.C[-1], kf.Qw[-1], kf.R
    if which == "optimizer":
        np.testing.assert_array_equal(A, m.A_goal)            # the MPC's own model
    P = scipy.linalg.solve_discrete_are(A.T, C.T, Q, R)     # prior covariance of the steady filter
    K = P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
    np.testing.assert_allclose(kf.gain, K, rtol=1e-5, atol=1e-8 * np.abs(K).max())
    assert kf.k == k_goal + 20000


def test_the_stored_gains_of_a_run_are_the_textbook_recursion(mpc):
    """A run from sample 0 takes its gains from the path computed when the filter was built: they are the
    covariance recursion P+ = A P A' + Q, K = P C'(C P C' + R)^-1 written out here, update by update, also
    past the move (where the stored path has become stationary) and after a second reset."""
    kf = mpc.estimator
    n = len(kf.A) + 40
    P = scipy.linalg.solve_discrete_are(kf.A[0].T, kf.C[0].T, kf.Qw[0], kf.R)
    for _ in range(2):                                       # the second run reads the same stored path
        kf.reset(0)
        Pk = P.copy()
        for j in range(n):
            i = min(j, len(kf.A) - 1)
            C = kf.C[i]
            kf.update(kf.y_ref[i])
            K = Pk @ C.T @ np.linalg.inv(C @ Pk @ C.T + kf.R)
            np.testing.assert_allclose(kf.gain, K, rtol=1e-6, atol=1e-9 * np.abs(K).max())
            Pk = (np.eye(K.shape[0]) - K @ C) @ Pk
            Pk = kf.A[i] @ Pk @ kf.A[i].T + kf.Qw[i]
            kf.predict(np.zeros(mpc.model.nu))
    assert 0 in kf._stationary or len(kf._paths[0]) >= n      # the path was stored, not recomputed


def _track(kf, mpc, plant, x0, dx_prior, cov, noise=None, seed=None):
    """Run the move open loop on ``plant`` from ``x0``, filtering the outputs; (estimates, true deviations)."""
    om = mpc.optimizer_model
    est = []

    def law(y, t):
        k = int(round(t / mpc.h))
        if k == 0:
            kf.reset(0, dx=dx_prior, covariance=cov)
        else:
            kf.predict(np.zeros(om.nu))
        kf.update(y)
        est.append(kf.deviation())
        return np.zeros(om.nu)

    grid = np.arange(int(round((T + 0.2) * mpc.settings.rate)) + 1) * mpc.h
    sim = fm.simulate_closed_loop(plant, grid, law, x0, feedforward=mpc.profile, outputs=kf.settings.outputs,
                                  rate=mpc.settings.rate, noise=noise, seed=seed, rtol=1e-10, atol=1e-12)
    assert sim.success, sim.message
    ref = mpc.x_ref[np.minimum(np.arange(grid.size), len(mpc.x_ref) - 1)]
    return np.array(est), om.project(sim.x) - ref


@pytest.mark.parametrize("which, noisy", [("full", False), ("full", True), ("optimizer", False)])
def test_the_estimate_converges_to_the_projected_state(one_link_arm, mpc, mpc_optimizer, which, noisy):
    if which == "optimizer":
        mpc = mpc_optimizer
    kf, om = mpc.estimator, mpc.optimizer_model
    # the plant starts off the reference (shaft 2 mrad ahead, a vibration of the first mode),
    # the filter believes it is on it, with a prior covariance that allows for that error
    d0 = np.zeros(om.nx)
    d0[0], d0[om.nq + 1] = 2e-3, 0.5
    x0 = fm.static_equilibrium(one_link_arm, START).x + om.expand(d0)
    e0 = om.expand(d0) if which == "full" else d0
    cov = kf.initial_covariance(0) + np.diag(np.square(e0))
    noise, seed = (kf.settings.simulation_noise(), 3) if noisy else (None, None)
    est, true = _track(kf, mpc, one_link_arm, x0, np.zeros(kf.filter_model.nx), cov, noise, seed)
    err = np.abs(est - true)
    late = err[-50:].max(axis=0)                               # the last 0.2 s (after the move)
    scale = np.abs(true).max(axis=0)
    assert np.max(err[0] / scale) > 0.3                        # it starts wrong (the first mode's rate)
    if noisy:
        # within the noise: the shaft angle (measured, 1e-5 rad) to a few encoder steps
        assert late[0] < 5 * kf.settings.std("theta")
        assert np.all(late < 0.1 * scale)
    else:
        assert np.all(late < 1e-3 * scale)


def test_on_the_nominal_arm_the_filtered_mpc_leaves_the_move_alone(one_link_arm, move, mpc):
    grid = np.arange(int(round((T + 0.2) * mpc.settings.rate)) + 1) * mpc.h       # the samples
    run = mpc.simulate(one_link_arm, grid, rtol=1e-10, atol=1e-12)
    assert run.success, run.simulation.message
    ff = np.array([move.profile(tk) for tk in run.simulation.t])
    assert np.abs(run.simulation.u - ff).max() < 1e-3 * np.abs(ff).max()
    assert run.estimates.shape == (run.solve_times.size, mpc.optimizer_model.nx)
    # what it estimates is what state feedback sees, during the move and after it
    ref = mpc.x_ref[np.minimum(np.arange(grid.size), len(mpc.x_ref) - 1)]
    true = mpc.optimizer_model.project(run.simulation.x) - ref
    err = np.abs(run.estimates - true).max(axis=0)
    # 5 % of each component, or rounding level for a component that hardly moves (one is ~5e-11)
    assert np.all(err <= 0.05 * np.abs(true).max(axis=0) + 1e-10), err
    assert run.simulation.metadata["outputs"] == list(mpc.estimator.settings.outputs)


def test_on_an_off_nominal_arm_the_filtered_mpc_removes_the_drift(heavy_arm, move, mpc):
    noise = mpc.estimator.settings.simulation_noise()
    r = mpc.residual(heavy_arm, settle=1.0, rtol=1e-8, atol=1e-10, samples_per_second=500, noise=noise, seed=0)
    assert r.success, r.simulation.message
    open_ = ocp.residual_vibration(heavy_arm, move.profile, T, settle=1.0, goal=GOAL, rtol=1e-8, atol=1e-10)
    drift = abs(open_.final_theta[0] - GOAL[0])
    assert abs(r.simulation["theta1"][-1] - GOAL[0]) < 1e-2 * drift
    assert r.final_end_effector_error < 1e-2 * open_.end_effector_error
    assert np.all(r.peak_torque <= LIMIT + 1e-9)
    assert r.run.fallback_steps == []


def test_state_feedback_is_unchanged_without_an_estimator(one_link_arm, move):
    m = ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=LIMIT)
    assert m.estimator is None and "feedback=state" in repr(m)
    run = m.simulate(one_link_arm, np.linspace(0, 0.02, 3))
    assert run.estimates is None and run.simulation.metadata["outputs"] == ["state"]
    with pytest.raises(RuntimeError, match="estimator"):
        m.output_feedback(np.zeros(3), 0.0)


def test_noise_helpers(mpc):
    s = ocp.EstimatorSettings(noise={"theta": 2e-5})
    assert s.simulation_noise() == {"theta": 2e-5, "theta_dot": 3e-3, "tip_deflection": 1e-6}
    np.testing.assert_allclose(np.diag(mpc.estimator.R), [1e-10, 9e-6, 1e-12])


@pytest.mark.parametrize("kwargs, exc, words", [
    ({"outputs": ("theta", "state")}, ValueError, "outputs"),
    ({"outputs": ("tip_acceleration",)}, ValueError, "outputs"),
    ({"outputs": ()}, ValueError, "outputs"),
    ({"outputs": ("theta", "theta")}, ValueError, "outputs"),
    ({"outputs": 3}, TypeError, "outputs"),
    ({"noise": 1e-5}, TypeError, "noise"),
    ({"noise": {"theta": -1.0}}, ValueError, "noise"),
    ({"noise": {"hub_angle": 1e-5}}, ValueError, "noise"),
    ({"tip_links": 2}, TypeError, "tip_links"),
    ({"tip_links": [0]}, ValueError, "tip_links"),
    ({"tip_links": []}, ValueError, "tip_links"),
    ({"payload_uncertainty": -0.1}, ValueError, "payload_uncertainty"),
    ({"torque_noise": 0.0}, ValueError, "torque_noise"),
])
def test_settings_bad_input(kwargs, exc, words):
    with pytest.raises(exc, match=words):
        ocp.EstimatorSettings(**kwargs)


def test_mpc_estimator_bad_input(one_link_arm, move, mpc):
    args = {"start": START, "goal": GOAL, "torque_limit": LIMIT}
    with pytest.raises(TypeError, match="estimator"):
        ocp.MPC(one_link_arm, move, estimator={"outputs": ("theta",)}, **args)
    with pytest.raises(ValueError, match="tip_links"):
        ocp.MPC(one_link_arm, move, estimator=ocp.EstimatorSettings(tip_links=[2]), **args)
    # a tip gauge alone does not see the shaft angle (the rigid-body motion)
    with pytest.raises(ValueError, match="observe"):
        ocp.MPC(one_link_arm, move, estimator=ocp.EstimatorSettings(outputs=("tip_deflection",)), **args)
    kf = mpc.estimator
    kf.reset(0)
    with pytest.raises(ValueError, match="y"):
        kf.update(np.zeros(2))
    with pytest.raises(ValueError, match="du"):
        kf.predict([np.nan])
    with pytest.raises(ValueError, match="k"):
        kf.reset(-1)
