"""Model-predictive control (ocp.MPC) on the small one-link arm.

References that are not the controller itself:

* with the torque limits inactive and the reference at rest on the goal, the
  receding-horizon QP with the discrete Riccati solution as terminal cost is
  the infinite-horizon LQR: its first correction is ``-K dx`` with ``K`` from
  ``scipy.linalg.solve_discrete_are`` (both QP solvers);
* on the nominal arm the reference is the arm's own response, so an MPC run
  is the open-loop run of the move;
* on an off-nominal arm it must remove the drift the open-loop move leaves.
"""

from __future__ import annotations

import dataclasses
import shutil

import casadi as ca
import numpy as np
import pytest
import scipy.linalg

import flexmanip as fm
import ocp
from ocp.mpc_qp import QP_SOLVERS

START, GOAL, T, LIMIT = [0.0], [1.0], 0.5, 20.0


@pytest.fixture(scope="module")
def move(one_link_move):
    return one_link_move                      # START -> GOAL in T, |tau| <= LIMIT (tests/conftest.py)


@pytest.fixture(scope="module")
def mpc(one_link_arm, move):
    return ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=LIMIT)


@pytest.fixture(scope="module")
def heavy_arm(heavy_one_link_arm):
    return heavy_one_link_arm


def _perturbed_goal_state(mpc, one_link_arm, seed=0):
    """A full state near rest at the goal, and its deviation in the optimiser model's coordinates."""
    rng = np.random.default_rng(seed)
    x = fm.static_equilibrium(one_link_arm, GOAL).x.copy()
    x += 1e-4 * rng.standard_normal(x.size)
    return x, mpc.optimizer_model.project(x) - mpc.x_goal


def test_unconstrained_step_is_the_lqr_gain(one_link_arm, move):
    m = ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=1e6,
                settings=ocp.MPCSettings(horizon=0.04))
    x, dx = _perturbed_goal_state(m, one_link_arm)
    A, B, Q, R, Rr = m.A_goal, m.B_goal, m.Q, m.R, m.R_rate
    nx, nu = B.shape
    # the regulator of z = [dx, u_prev] with control c = u - u_prev and cost dx'Q dx + u'R u + c'Rr c
    Aa = np.block([[A, B], [np.zeros((nu, nx)), np.eye(nu)]])
    Ba = np.vstack([B, np.eye(nu)])
    Qa, Na, Ra = scipy.linalg.block_diag(Q, R), np.vstack([np.zeros((nx, nu)), R]), R + Rr
    P = scipy.linalg.solve_discrete_are(Aa, Ba, Qa, Ra, s=Na)
    K = np.linalg.solve(Ra + Ba.T @ P @ Ba, Ba.T @ P @ Aa + Na.T)
    z = np.concatenate([dx, np.zeros(nu)])               # the first call of a run: no correction before
    du = m.correction(x, 10 * T)                       # long after the move: the reference is the goal
    np.testing.assert_allclose(du, -K @ z, rtol=1e-5, atol=1e-9 * np.abs(K @ z).max())
    # the next call starts from that correction
    du2 = m.correction(x, 10 * T + m.h)
    z2 = np.concatenate([dx, du])
    np.testing.assert_allclose(du2, du - K @ z2, rtol=1e-5, atol=1e-9 * np.abs(K @ z2).max())


def test_on_the_nominal_arm_the_run_is_the_open_loop_move(one_link_arm, move, mpc):
    run = mpc.simulate(one_link_arm, np.linspace(0, T + 0.2, 351), rtol=1e-10, atol=1e-12)
    assert run.success, run.simulation.message
    ff = np.array([move.profile(tk) for tk in run.simulation.t])
    assert np.abs(run.simulation.u - ff).max() < 1e-3 * np.abs(ff).max()
    # one solve per sample, each timed
    n = int(round((T + 0.2) * mpc.settings.rate)) + 1
    assert run.solve_times.size == n and np.all(run.solve_times > 0) and np.all(run.step_times >= run.solve_times)
    assert run.fallback_steps == []
    tm = run.timing()
    assert tm["n"] == n and 0 < tm["median"] <= tm["p99"] <= tm["max"]


def test_on_an_off_nominal_arm_it_removes_the_drift(heavy_arm, move, mpc):
    r = mpc.residual(heavy_arm, settle=1.0, rtol=1e-8, atol=1e-10, samples_per_second=500)
    assert r.success, r.simulation.message
    open_ = ocp.residual_vibration(heavy_arm, move.profile, T, settle=1.0, goal=GOAL, rtol=1e-8, atol=1e-10)
    drift = abs(open_.final_theta[0] - GOAL[0])
    assert abs(r.simulation["theta1"][-1] - GOAL[0]) < 1e-2 * drift
    assert np.all(r.peak_torque <= LIMIT + 1e-9)
    assert r.run.fallback_steps == []


def test_a_failed_step_falls_back_to_the_last_good_plan(one_link_arm, move):
    m = ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=LIMIT)
    x, _ = _perturbed_goal_state(m, one_link_arm, seed=1)
    good = m.correction(x, T)
    plan = m._plan.copy()

    def failing(*args, **kwargs):
        raise RuntimeError("solver exploded")

    m.qp.step = failing
    m.qp.gain = np.full_like(m.qp.gain, np.nan)       # no closed-form minimiser: the QP solver is called
    du = m.correction(x, T + m.h)                     # one sample later: the plan's second correction
    np.testing.assert_allclose(du, plan[1])
    assert m._log["fallback"] == [int(round((T + m.h) / m.h))] and "exploded" in m._log["msg"][0]
    assert np.all(np.isfinite(good))


def test_a_run_with_failing_steps_completes_and_reports_them(one_link_arm, move):
    m = ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=LIMIT)
    v = ca.MX.sym("v", m.qp.step.size1_in(0))
    out = m.qp.step(v)             # a solver that reports success with a solution that is not optimal
    m.qp.step = ca.Function("lying_step", [v], [ca.vertcat(out[:-4], 1.0, 0.0, 1.0, 0.0)])
    m.qp.gain = np.full_like(m.qp.gain, np.nan)       # every sample goes to the (lying) QP solver
    run = m.simulate(one_link_arm, np.linspace(0, 0.1, 11))
    assert run.success
    assert len(run.fallback_steps) == run.solve_times.size and len(run.messages) == run.solve_times.size


def test_state_output_and_its_noise(one_link_arm):
    meas = fm.measurement(one_link_arm, ("state",))
    x = np.arange(one_link_arm.nx, dtype=float) * 0.01
    np.testing.assert_allclose(np.asarray(meas(x, [0.0])).ravel(), x)
    seen = []
    res = fm.simulate_closed_loop(one_link_arm, np.linspace(0, 0.01, 3), lambda y, t: seen.append(y) or [0.0],
                                  outputs=("state", "theta"), rate=200.0, noise={"theta": 1e-3}, seed=0)
    assert res.success and seen[0].size == one_link_arm.nx + 1
    np.testing.assert_allclose(seen[0][:one_link_arm.nx], res.x[0])          # the state is not noisy
    assert seen[0][-1] != res.x[0][one_link_arm.theta_indices[0]]            # the encoder is


@pytest.mark.parametrize("kwargs, exc, words", [
    ({"rate": 10.0}, ValueError, "rate"),
    ({"rate": "fast"}, TypeError, "rate"),
    ({"horizon": 1e-4}, ValueError, "horizon"),
    ({"horizon": -1.0}, ValueError, "horizon"),
    ({"qp_solver": "fatrop"}, ValueError, "qp_solver"),
    ({"qp_solver": 3}, (TypeError, ValueError), "qp_solver"),
    ({"delay": -1}, ValueError, "delay"),
    ({"delay": 1.5}, TypeError, "delay"),
    ({"kind": "nmpc"}, ValueError, "kind"),
    ({"control_points": 0}, ValueError, "control_points"),
    ({"torque_weight": 0.0}, ValueError, "torque_weight"),
    ({"angle_weight": -1.0}, ValueError, "angle_weight"),
    ({"max_iter": 0}, ValueError, "max_iter"),
    ({"tol": True}, TypeError, "tol"),
    ({"integral_time": 0.0}, ValueError, "integral_time"),
    ({"integral_time": "slow"}, TypeError, "integral_time"),
    ({"integral_time": 0.2, "angle_weight": 0.0}, ValueError, "integral_time"),
])
def test_settings_bad_input(kwargs, exc, words):
    with pytest.raises(exc, match=words):
        ocp.MPCSettings(**kwargs)


@pytest.mark.parametrize("kwargs, exc, words", [
    ({"torque_limit": -1.0}, ValueError, "torque_limit"),
    ({"torque_limit": [1.0, 2.0]}, ValueError, "torque_limit"),
    ({"start": [0.0, 0.0]}, ValueError, "start"),
    ({"goal": "up"}, (TypeError, ValueError), "goal"),
    ({"settings": {"rate": 100}}, TypeError, "settings"),
    ({"optimizer_model": "modal"}, TypeError, "optimizer_model"),
])
def test_mpc_bad_input(one_link_arm, move, kwargs, exc, words):
    args = {"start": START, "goal": GOAL, "torque_limit": LIMIT}
    args.update(kwargs)
    with pytest.raises(exc, match=words):
        ocp.MPC(one_link_arm, move, **args)


def test_mpc_bad_plant_and_keywords(mpc, one_link_arm):
    with pytest.raises(TypeError, match="plant"):
        mpc.simulate("arm")
    two = fm.FlexibleManipulator(fm.ManipulatorParams.paper())
    with pytest.raises(ValueError, match="nx"):
        mpc.simulate(two)
    for key in ("outputs", "rate", "torque_limit"):
        with pytest.raises(TypeError, match=key):
            mpc.simulate(one_link_arm, **{key: None})
    with pytest.raises(TypeError, match="model"):
        ocp.MPC(mpc.optimizer_model, mpc.profile, start=START, goal=GOAL, torque_limit=LIMIT, duration=T)


@pytest.mark.parametrize("t, x_bad, exc, words", [
    (float("nan"), False, ValueError, "t"),
    ("soon", False, TypeError, "t"),
    (True, False, TypeError, "t"),
    (0.1, True, ValueError, "x"),
])
def test_correction_bad_input(mpc, one_link_arm, t, x_bad, exc, words):
    x = fm.static_equilibrium(one_link_arm, GOAL).x
    if x_bad:
        x = np.full_like(x, np.nan)
    with pytest.raises(exc, match=words):
        mpc.correction(x, t)


def test_settings_store_checked_values_and_refuse_extremes():
    s = ocp.MPCSettings(rate=np.float64(300.0), max_iter=np.int64(20))
    assert type(s.rate) is float and type(s.max_iter) is int
    with pytest.raises(ValueError, match="rate"):
        ocp.MPCSettings(rate=1e9)
    with pytest.raises(ValueError, match="horizon"):
        ocp.MPCSettings(horizon=10.0)                      # 2500 samples
    with pytest.raises(ValueError, match="energy_weight and angle_weight"):
        ocp.MPCSettings(energy_weight=0.0, angle_weight=0.0)


@pytest.mark.parametrize("at", [0.5, 0.8])
def test_mid_move_step_agrees_between_the_qp_solvers(one_link_arm, move, at):
    """A time-varying window (the move's own linearisations): DAQP, qpOASES and QRQP on the same data, and
    the closed-form unconstrained minimiser the controller call takes when no drive limit is active."""
    steps = {}
    for solver in QP_SOLVERS:
        m = ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=LIMIT,
                    settings=ocp.MPCSettings(qp_solver=solver))
        k = int(round(at * T * m.settings.rate))
        x = m.x_nominal[k].copy()
        x[one_link_arm.theta_indices[0]] += 2e-3                   # off the plan by 2 mrad
        du = m.correction(x, k * m.h)
        assert m._log["iter"] == [0]                               # within the limits: no solver call
        s = m._log["s"][0]
        U, _, ok, msg, _ = m.qp.solve_qp(k, s)
        assert ok, msg
        steps[solver] = U
        np.testing.assert_allclose(U[:one_link_arm.nu], du, rtol=0, atol=1e-8)
    assert np.abs(steps["daqp"]).max() > 1e-3                      # it acts
    for solver in QP_SOLVERS[1:]:
        np.testing.assert_allclose(steps[solver], steps["daqp"], rtol=0, atol=1e-8)


@pytest.mark.parametrize("solver", QP_SOLVERS)
def test_an_active_torque_limit_holds(one_link_arm, move, solver):
    m = ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=LIMIT,
                settings=ocp.MPCSettings(qp_solver=solver))
    x = fm.static_equilibrium(one_link_arm, GOAL).x.copy()
    x[one_link_arm.theta_indices[0]] -= 0.5                       # half a radian short of the goal, at rest
    t = 10 * T
    uf = np.asarray(move.profile(t), float).ravel()
    m.correction(x, t)
    # the unconstrained regulator would ask for far more than the drive has: the planned torques reach the
    # limit (the rate penalty ramps them up over the first samples) and never pass it
    planned = uf + m._plan[:, 0]
    assert planned.max() == pytest.approx(LIMIT, rel=1e-6)
    assert np.all(np.abs(planned) <= LIMIT + 1e-9)                # an active-set solver: on the bound
    # without the rate penalty the first step is already at the limit
    m0 = ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=LIMIT,
                 settings=ocp.MPCSettings(qp_solver=solver, rate_weight=0.0))
    np.testing.assert_allclose(uf + m0.correction(x, t), [LIMIT], rtol=1e-6)


# ---------------------------------------------------------------------------- a reference blended into the goal
def test_a_move_that_does_not_end_at_rest_is_blended_into_the_goal(one_link_arm):
    """The unshaped move is a rigid-arm design: the flexible arm ends it off the goal and still turning.

    The MPC's reference adds to the nominal response's shaft angle a correction that must be (as the servo's) a
    quintic in ``tau = t / T`` that starts with zero value, slope and curvature and ends with the end error ``delta``,
    the rate ``-v_end`` and zero curvature, so the reference ends at the goal at rest; its rate is the correction's
    derivative.  The closed loop on the nominal arm then ends far closer to the goal than the open-loop move.
    """
    move = ocp.unshaped_move(one_link_arm, START, GOAL, T)
    m = ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=LIMIT)
    om, th = m.optimizer_model, one_link_arm.theta_indices[0]
    tho, thdo = om.theta_indices[0], om.nq + om.theta_indices[0]
    end = m.x_nominal[-1]
    assert abs(end[th] - GOAL[0]) > 1e-4 and abs(end[one_link_arm.nq + th]) > 1e-2       # not at rest on the goal
    k_end = int(round(T / m.h))
    assert m.x_nominal.shape[0] == k_end + 1
    proj = np.array([om.project(x) for x in m.x_nominal])
    np.testing.assert_allclose(m.x_ref[k_end], m.x_goal, atol=1e-12)                      # the goal at rest at T
    delta, v_end = GOAL[0] - proj[-1, tho], proj[-1, thdo]
    tau = np.arange(k_end + 1) * m.h / T
    corr = m.x_ref[:k_end + 1, tho] - proj[:, tho]
    corr_rate = m.x_ref[:k_end + 1, thdo] - proj[:, thdo]
    c = np.polynomial.Polynomial.fit(tau, corr, 5, domain=[0, 1], window=[0, 1])
    assert np.abs(c(tau) - corr).max() < 1e-9 * abs(delta)                                  # a quintic
    d1, d2 = c.deriv(1), c.deriv(2)
    scale = abs(delta) + abs(v_end) * T
    for value, want in [(c(0), 0), (d1(0), 0), (d2(0), 0), (c(1), delta), (d1(1) / T, -v_end), (d2(1), 0)]:
        assert abs(value - want) < 1e-7 * scale
    np.testing.assert_allclose(corr_rate[:-1], d1(tau[:-1]) / T, atol=1e-8 * scale / T)
    assert abs(corr_rate[-1] + v_end) < 1e-12                                              # at rest at T
    r = m.residual(one_link_arm, settle=0.5, rtol=1e-8, atol=1e-10, samples_per_second=500)
    open_ = ocp.residual_vibration(one_link_arm, move, T, settle=0.5, goal=GOAL, rtol=1e-8, atol=1e-10)
    assert r.success and r.run.fallback_steps == []
    assert r.final_end_effector_error < 1e-5 and r.final_end_effector_error < 0.1 * open_.end_effector_error
    assert np.all(r.peak_torque <= LIMIT + 1e-9)


# ---------------------------------------------------------------------------- gravity and integral action
@pytest.fixture(scope="module")
def gravity_arms(one_link_arm):
    """The small arm in a vertical plane (g = 9.81), nominal and with a 1.3x payload."""
    p = dataclasses.replace(one_link_arm.params, gravity=9.81)
    heavy = dataclasses.replace(p, payload=dataclasses.replace(p.payload, mass=1.3 * p.payload.mass))
    return fm.FlexibleManipulator(p), fm.FlexibleManipulator(heavy)


@pytest.mark.slow
@pytest.mark.parametrize("plant_index", [0, 1], ids=["nominal", "1.3x payload"])
def test_under_gravity_integral_action_ends_on_the_goal(gravity_arms, plant_index):
    """Under gravity the arm must hold the goal with its own holding torque (``fm.static_equilibrium``).

    The unshaped move's last torque is the rigid arm's holding torque with the nominal payload, which is neither the
    flexible arm's nor (1.3x payload) the plant's: without integral action the loop settles off the goal (measured
    7e-5 rad nominal, 5e-3 rad at 1.3x); with it, the shaft ends on the goal and the torque is the plant's holding
    torque.
    """
    arm, _ = gravity_arms
    plant = gravity_arms[plant_index]
    move = ocp.unshaped_move(arm, START, GOAL, T)
    hold = fm.static_equilibrium(plant, GOAL)
    ends = {}
    for it in (None, 0.2):
        m = ocp.MPC(arm, move, start=START, goal=GOAL, torque_limit=LIMIT,
                    settings=ocp.MPCSettings(integral_time=it))
        r = m.residual(plant, settle=1.5, rtol=1e-8, atol=1e-10, samples_per_second=200)
        assert r.success and r.run.fallback_steps == []
        assert np.all(r.peak_torque <= LIMIT + 1e-9)
        ends[it] = (r.simulation["theta1"][-1] - GOAL[0], r.final_end_effector_error, r.simulation.u[-1, 0])
    assert abs(ends[None][0]) > 3e-5                                    # the offset without integral action
    theta_err, ee, u_end = ends[0.2]
    assert abs(theta_err) < 1e-5 and ee < 1e-5, ends                 # measured 2e-6 rad at 1.3x (still settling)
    assert u_end == pytest.approx(float(hold.u[0]), abs=1e-3), (u_end, hold.u)


def test_unconstrained_step_with_integral_action_is_the_lqr_gain(one_link_arm, move):
    """With the integral of the shaft-angle error in the QP's state, the unconstrained step is the regulator of
    ``[dx, u_prev, xi]`` from ``scipy.linalg.solve_discrete_are``, and the integral advances by ``h dtheta``."""
    m = ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=1e6,
                settings=ocp.MPCSettings(horizon=0.04, integral_time=0.3))
    x, dx = _perturbed_goal_state(m, one_link_arm)
    A, B, Q, R, Rr = m.A_goal, m.B_goal, m.Q, m.R, m.R_rate
    nx, nu = B.shape
    C = np.zeros((nu, nx))
    C[0, m.optimizer_model.theta_indices[0]] = 1.0
    Qi = m.h * m.settings.angle_weight / 0.3**2 * np.eye(nu)
    Aa = np.block([[A, B, np.zeros((nx, nu))], [np.zeros((nu, nx)), np.eye(nu), np.zeros((nu, nu))],
                   [m.h * C, np.zeros((nu, nu)), np.eye(nu)]])
    Ba = np.vstack([B, np.eye(nu), np.zeros((nu, nu))])
    Qa = scipy.linalg.block_diag(Q, R, Qi)
    Na = np.vstack([np.zeros((nx, nu)), R, np.zeros((nu, nu))])
    Ra = R + Rr
    P = scipy.linalg.solve_discrete_are(Aa, Ba, Qa, Ra, s=Na)
    K = np.linalg.solve(Ra + Ba.T @ P @ Ba, Ba.T @ P @ Aa + Na.T)
    du = m.correction(x, 10 * T)
    z = np.concatenate([dx, np.zeros(nu), np.zeros(nu)])
    np.testing.assert_allclose(du, -K @ z, rtol=1e-5, atol=1e-9 * np.abs(K @ z).max())
    du2 = m.correction(x, 10 * T + m.h)                       # the integral now holds h * dtheta of the first step
    z2 = np.concatenate([dx, du, m.h * (C @ dx)])
    np.testing.assert_allclose(du2, du - K @ z2, rtol=1e-5, atol=1e-9 * np.abs(K @ z2).max())


# ---------------------------------------------------------------------------- computational delay
def _dare_gain(m):
    """The regulator of ``z = [dx, u_prev]`` with control ``c = u - u_prev`` at the goal (scipy's DARE)."""
    A, B, Q, R, Rr = m.A_goal, m.B_goal, m.Q, m.R, m.R_rate
    nx, nu = B.shape
    Aa = np.block([[A, B], [np.zeros((nu, nx)), np.eye(nu)]])
    Ba = np.vstack([B, np.eye(nu)])
    Qa, Na, Ra = scipy.linalg.block_diag(Q, R), np.vstack([np.zeros((nx, nu)), R]), R + Rr
    P = scipy.linalg.solve_discrete_are(Aa, Ba, Qa, Ra, s=Na)
    return np.linalg.solve(Ra + Ba.T @ P @ Ba, Ba.T @ P @ Aa + Na.T)


@pytest.mark.parametrize("delay", [1, 2])
def test_a_delayed_correction_is_the_regulator_of_the_predicted_state(one_link_arm, move, delay):
    """At rest on the goal with the limits inactive, against the exact discrete-time recursion.

    The arm is the optimiser model's own discrete dynamics ``dx_{j+1} = A dx_j + B u_j``.  The correction
    computed at sample ``j`` must be applied at ``j + d`` (zero over the first ``d`` samples of a run), and it
    must be the infinite-horizon regulator's (DARE) for the state predicted ``d`` samples ahead through the
    corrections already committed: ``u = u_{j+d-1} - K [dx_{j+d|j}, u_{j+d-1}]``.
    """
    m = ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=1e6,
                settings=ocp.MPCSettings(horizon=0.04, delay=delay))
    K = _dare_gain(m)
    A, B = m.A_goal, m.B_goal
    om = m.optimizer_model
    rng = np.random.default_rng(3)
    dx = 1e-4 * rng.standard_normal(om.nx)
    u_prev = np.zeros(om.nu)
    pending = [np.zeros(om.nu) for _ in range(delay)]       # the recursion's own book of committed corrections
    k0 = int(round(10 * T / m.h))
    m._reset()
    for j in range(12):
        z = np.concatenate([dx, u_prev])
        for p in pending:                                   # predict d samples ahead with what is committed
            z = np.concatenate([A @ z[:om.nx] + B @ p, p])
        new = z[om.nx:] - K @ z
        want, pending = pending[0], pending[1:] + [new]
        x_full = om.expand(m.x_goal + dx)
        got = m.correction(x_full, (k0 + j) * m.h)
        np.testing.assert_allclose(got, want, rtol=1e-6, atol=1e-10 * (1.0 + np.abs(new).max()))
        if j < delay:
            assert np.all(got == 0.0)
        dx, u_prev = A @ dx + B @ got, got


def test_with_delay_the_nominal_run_is_the_open_loop_move_and_reports_its_timing(one_link_arm, move):
    m = ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=LIMIT, settings=ocp.MPCSettings(delay=1))
    run = m.simulate(one_link_arm, np.linspace(0, T + 0.1, 151), rtol=1e-10, atol=1e-12)
    assert run.success and run.fallback_steps == []
    ff = np.array([move.profile(tk) for tk in run.simulation.t])
    assert np.abs(run.simulation.u - ff).max() < 1e-3 * np.abs(ff).max()
    assert np.all(run.corrections[0] == 0.0)                       # nothing computed before the first sample
    tm = run.timing()
    assert run.period == pytest.approx(1 / 250) and tm["misses"] == run.deadline_misses
    assert run.deadline_misses == int(np.sum(run.step_times > run.period))
    assert tm["step"]["median"] <= tm["step"]["p90"] <= tm["step"]["p99"] <= tm["step"]["max"]
    df = run.to_pandas()
    assert len(df) == run.sample_times.size and {"step_time", "solve_time", "deadline_miss", "du1"} <= set(df.columns)
    axes = run.plot()
    assert len(axes) == 2 and axes[1].get_ylabel() == "time [ms]"


def test_the_deprecated_solver_setting_warns_and_names_its_replacement():
    with pytest.warns(DeprecationWarning, match="qp_solver"):
        s = ocp.MPCSettings(solver="fatrop")
    assert s.qp_solver == "daqp"


# ---------------------------------------------------------------------------- real-time iteration
@pytest.fixture(scope="module")
def rti(one_link_arm, move):
    return ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=LIMIT, settings=ocp.MPCSettings(kind="rti"))


def test_rti_starts_as_the_ltv_step_and_its_prediction_model_is_the_optimizer_model(one_link_arm, move, mpc, rti):
    """From the plan (no previous solution) the RTI's linearisation is the LTV's, so its first step is the LTV's;
    its prediction is the optimiser model's own flow: the nonlinear remainder it adds (the centrifugal stiffening
    of a faster turn here) must be resolved, the same with twice the RK4 steps."""
    k = int(round(0.6 * T / mpc.h))
    x = mpc.x_nominal[k].copy()
    x[one_link_arm.theta_indices[0]] += 5e-3
    mpc._reset(), rti._reset()
    np.testing.assert_allclose(rti.correction(x, k * rti.h), mpc.correction(x, k * mpc.h), rtol=1e-8, atol=1e-12)
    q = rti.qp
    om = rti.optimizer_model
    xr, ur = rti.x_ref[k], rti.feedforward[k]
    dx = np.zeros(om.nx)
    dx[om.nq + om.theta_indices[0]] = 2.0            # a faster turn (the shaft angle itself is cyclic here)
    F = lambda xx: np.asarray(ocp.rti.discrete_flow(om, rti.h, q.substeps)(xx, ur)[0]).ravel()   # noqa: E731
    # the reference: RK4 with 16x the steps (omega dt ~ 0.1 on the fastest mode), its own Jacobian
    flow16 = ocp.rti.discrete_flow(om, rti.h, 16 * q.substeps)
    F16 = lambda xx: np.asarray(flow16(xx, ur)[0]).ravel()                                          # noqa: E731
    J16 = np.asarray(flow16(xr, ur)[1])
    rem, rem16 = F(xr + dx) - F(xr) - q.Jx0[k] @ dx, F16(xr + dx) - F16(xr) - J16 @ dx
    assert np.abs(rem16).max() > 1e-6                                     # there is a nonlinearity to carry
    # the coarse RK4 (omega dt <= 2.5) carries the remainder to 2 % of its largest entry
    np.testing.assert_allclose(rem, rem16, rtol=0, atol=0.02 * np.abs(rem16).max())


def test_rti_equals_ltv_on_the_nominal_run(one_link_arm, mpc, rti):
    """While nothing deviates both controllers leave the planned move alone and agree to rounding."""
    t = np.linspace(0, T + 0.1, 151)
    a = mpc.simulate(one_link_arm, t, rtol=1e-10, atol=1e-12)
    b = rti.simulate(one_link_arm, t, rtol=1e-10, atol=1e-12)
    assert a.success and b.success and a.fallback_steps == [] and b.fallback_steps == []
    np.testing.assert_allclose(b.simulation.u, a.simulation.u, rtol=0, atol=1e-8 * LIMIT)
    np.testing.assert_allclose(b.corrections, a.corrections, rtol=0, atol=1e-8)


@pytest.mark.slow
def test_rti_off_the_plan_ends_on_the_goal_within_the_limits(one_link_arm, rti):
    """A start 0.1 rad off the plan: the RTI must bring the arm to the goal within the drive limits."""
    x0 = fm.static_equilibrium(one_link_arm, [START[0] + 0.1]).x
    r = rti.residual(one_link_arm, settle=0.5, rtol=1e-8, atol=1e-10, samples_per_second=500, x0=x0)
    assert r.success and r.run.fallback_steps == []
    assert r.final_end_effector_error < 1e-4 and np.all(r.peak_torque <= LIMIT + 1e-9)


# ---------------------------------------------------------------------------- C export
@pytest.mark.skipif(shutil.which("gcc") is None, reason="no C compiler")
@pytest.mark.parametrize("solver", ["daqp", "qrqp"])
def test_the_exported_c_step_replays_a_recorded_run(one_link_arm, heavy_arm, move, solver, tmp_path):
    m = ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=LIMIT,
                settings=ocp.MPCSettings(qp_solver=solver, delay=1))
    run = m.simulate(heavy_arm, np.linspace(0, T + 0.1, 61))              # off-nominal: the corrections act
    assert run.success and np.abs(run.corrections).max() > 1e-3
    ex = m.export_c(tmp_path, run)
    assert ex.replay_steps == run.sample_times.size
    ok, out = ex.build_and_replay()
    assert ok, out
    assert "max |U_C - U_Python|" in out
    # the C projection is the Python one
    assert (tmp_path / "mpc_step.h").read_text().count("mpc_project") >= 1


def test_export_refuses_what_cannot_be_generated(one_link_arm, move, rti, tmp_path):
    m = ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=LIMIT,
                settings=ocp.MPCSettings(qp_solver="qpoases"))
    with pytest.raises(ValueError, match="qp_solver"):
        m.export_c(tmp_path)
    with pytest.raises(ValueError, match="kind"):
        rti.export_c(tmp_path)
