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


@pytest.mark.parametrize("solver", ["fatrop", "ipopt"])
def test_unconstrained_step_is_the_lqr_gain(one_link_arm, move, solver):
    m = ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=1e6,
                settings=ocp.MPCSettings(solver=solver, horizon=0.04))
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
    solver = m._solver

    def failing(**kwargs):
        raise RuntimeError("solver exploded")

    m._solver = failing
    du = m.correction(x, T + m.h)                     # one sample later: the plan's second correction
    np.testing.assert_allclose(du, plan[1])
    assert m._log["fallback"] == [int(round((T + m.h) / m.h))] and "exploded" in m._log["msg"][0]
    m._solver = solver
    assert np.all(np.isfinite(good))


def test_a_run_with_failing_steps_completes_and_reports_them(one_link_arm, move):
    m = ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=LIMIT,
                settings=ocp.MPCSettings(max_iter=1))           # no QP converges in one iteration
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
    ({"solver": "qpoases"}, ValueError, "solver"),
    ({"torque_weight": 0.0}, ValueError, "torque_weight"),
    ({"angle_weight": -1.0}, ValueError, "angle_weight"),
    ({"max_iter": 0}, ValueError, "max_iter"),
    ({"tol": True}, TypeError, "tol"),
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
def test_mid_move_step_agrees_between_fatrop_and_ipopt(one_link_arm, move, at):
    """A time-varying window (the move's own linearisations): fatrop's stage layout against IPOPT."""
    steps = {}
    for solver in ("fatrop", "ipopt"):
        m = ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=LIMIT,
                    settings=ocp.MPCSettings(solver=solver))
        k = int(round(at * T * m.settings.rate))
        x = m.x_nominal[k].copy()
        x[one_link_arm.theta_indices[0]] += 2e-3                   # off the plan by 2 mrad
        steps[solver] = m.correction(x, k * m.h)
    assert np.abs(steps["fatrop"]).max() > 1e-3                    # it acts
    np.testing.assert_allclose(steps["fatrop"], steps["ipopt"], rtol=1e-5, atol=1e-8)


@pytest.mark.parametrize("solver", ["fatrop", "ipopt"])
def test_an_active_torque_limit_holds(one_link_arm, move, solver):
    m = ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=LIMIT,
                settings=ocp.MPCSettings(solver=solver))
    x = fm.static_equilibrium(one_link_arm, GOAL).x.copy()
    x[one_link_arm.theta_indices[0]] -= 0.5                       # half a radian short of the goal, at rest
    t = 10 * T
    uf = np.asarray(move.profile(t), float).ravel()
    m.correction(x, t)
    # the unconstrained regulator would ask for far more than the drive has: the planned torques reach the
    # limit (the rate penalty ramps them up over the first samples) and never pass it
    planned = uf + m._plan[:, 0]
    assert planned.max() == pytest.approx(LIMIT, rel=1e-6)
    assert np.all(np.abs(planned) <= LIMIT + 1e-6)     # interior-point bound relaxation: 2e-7 N m measured
    # without the rate penalty the first step is already at the limit
    m0 = ocp.MPC(one_link_arm, move, start=START, goal=GOAL, torque_limit=LIMIT,
                 settings=ocp.MPCSettings(solver=solver, rate_weight=0.0))
    np.testing.assert_allclose(uf + m0.correction(x, t), [LIMIT], rtol=1e-6)
