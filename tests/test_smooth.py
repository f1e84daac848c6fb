"""Tests of the smooth method (ocp.SmoothTrajectory, its design ocp.smooth.SmoothDesign): smooth, torque-limited moves.

The arms are the ones of tests/test_refine.py: the paper arm cut to one
flexible link (two elements, rigid joint, payload, horizontal plane), and for
multi-joint checks the paper two-link arm made rigid (rigid joints, no
elements).  Every check is against something the class does not compute
itself: closed forms of the smoothstep, the minimum-jerk baseline through
``ocp.rigid_inverse_dynamics`` (a separate code path), CVODES simulations of
the rigid arm (flatness) and of the flexible arm (``ocp.residual_vibration``),
the static equilibrium, and the bang-bang bound on the torque of any move.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import flexmanip as fm
import ocp
from ocp.baselines import rigid_model
from ocp.smooth import SmoothDesign, smoothstep

START, GOAL, T = [0.0], [1.0], 0.5
START2, GOAL2 = [0.0, 0.0], [1.0, -0.5]
SETTLE = 0.3
# below the order-6 unconstrained peak torque (measured 12.94 N m; asserted in the test)
LIMIT = 11.0
# below the order-6 unconstrained peak torque rate (measured 276 N m/s; asserted in the test)
RATE_LIMIT = 200.0
PAYLOADS = (0.8, 1.0, 1.2)


@pytest.fixture(scope="module")
def arm(one_link_arm) -> fm.FlexibleManipulator:
    return one_link_arm


@pytest.fixture(scope="module")
def rigid(arm) -> fm.FlexibleManipulator:
    return rigid_model(arm)


@pytest.fixture(scope="module")
def arm2() -> fm.FlexibleManipulator:
    """The paper two-link arm, rigid (gravity 9.81 in the plane of motion)."""
    p = fm.ManipulatorParams.paper(payload=True).with_joints(stiffness=math.inf).with_links(n_elements=0)
    return fm.FlexibleManipulator(p)


@pytest.fixture(scope="module")
def plain(arm) -> dict:
    """Torque-unlimited plain smoothstep moves (no bumps) of order 2, 4, 6."""
    return {k: SmoothDesign(arm, START, GOAL, T, order=k, n_basis=0).solve() for k in (2, 4, 6)}


@pytest.fixture(scope="module")
def residual(arm, plain) -> dict:
    return {k: ocp.residual_vibration(arm, s.profile, T, settle=SETTLE, goal=GOAL) for k, s in plain.items()}


@pytest.fixture(scope="module")
def limited_problem(arm) -> SmoothDesign:
    return SmoothDesign(arm, START, GOAL, T, torque_limit=LIMIT, order=6)


@pytest.fixture(scope="module")
def limited(limited_problem):
    return limited_problem.solve()


def _payload_arm(arm: fm.FlexibleManipulator, factor: float) -> fm.FlexibleManipulator:
    p = arm.params
    return fm.FlexibleManipulator(dataclasses.replace(
        p, payload=dataclasses.replace(p.payload, mass=factor * p.payload.mass)))


# ----------------------------------------------------------------------------------------------
# 1. the smoothstep polynomial
@pytest.mark.parametrize("k", range(2, 9))
def test_smoothstep_closed_form(k):
    S = smoothstep(k)
    assert S.degree() == 2 * k + 1
    s = np.linspace(0.0, 1.0, 2001)
    assert S(0.0) == pytest.approx(0.0, abs=1e-12)
    assert S(1.0) == pytest.approx(1.0, abs=1e-12)
    for r in range(1, k + 1):
        D = S.deriv(r)
        scale = float(np.abs(D(s)).max())          # the derivative's size inside the move
        assert abs(D(0.0)) <= 1e-9 * scale and abs(D(1.0)) <= 1e-9 * scale, r
    # exactly k derivatives vanish: S^(k+1)(0) = (2k+1)!/k! != 0
    assert S.deriv(k + 1)(0.0) == pytest.approx(math.factorial(2 * k + 1) / math.factorial(k), rel=1e-12)
    # S' is the Beta(k+1, k+1) density (2k+1)!/(k!)^2 s^k (1-s)^k: >= 0, so S is monotone on [0, 1]
    beta = math.factorial(2 * k + 1) / math.factorial(k) ** 2 * s**k * (1 - s) ** k
    np.testing.assert_allclose(S.deriv()(s), beta, rtol=0, atol=1e-9 * beta.max())
    assert np.all(S.deriv()(s) >= -1e-9 * beta.max())
    # (the monotonicity is checked on S' because S itself is flat to round-off near the ends:
    # measured min diff(S) on 10001 points -2.3e-10 at k = 8, from cancellation in the power basis)


def test_smoothstep_order_two_is_minimum_jerk():
    np.testing.assert_allclose(smoothstep(2).coef, [0, 0, 0, 10, -15, 6], rtol=0, atol=1e-12)


# ----------------------------------------------------------------------------------------------
# 2. order 2 = minimum jerk, and the plain smoothstep is the unconstrained optimum
@pytest.mark.parametrize("two_links", [False, True])
def test_order_two_torque_is_minimum_jerk_inverse_dynamics(arm, arm2, two_links):
    model, a, b = (arm2, START2, GOAL2) if two_links else (arm, START, GOAL)
    sol = SmoothDesign(model, a, b, T, order=2, n_basis=0, samples=101).solve()
    assert sol.success, sol.message
    th, thd, thdd = ocp.minimum_jerk(a, b, T, sol.t)
    ref = ocp.rigid_inverse_dynamics(model, th, thd, thdd)
    # the two-link case has configuration-dependent M, Coriolis and gravity terms
    np.testing.assert_allclose(sol.torque, ref, rtol=1e-12, atol=1e-12 * np.abs(ref).max())
    np.testing.assert_allclose(sol.x_models[0], np.hstack([th, thd]), rtol=0, atol=1e-12)


@pytest.mark.parametrize("k", [2, 6])
def test_bumps_do_not_improve_the_unconstrained_smoothstep(arm, k):
    """S_k uniquely minimises int |theta^(k+1)|^2: with no limit the bumps stay 0 and the objective 1.

    The objective is integrated exactly (Gauss-Legendre on a polynomial), so this holds to
    rounding at any number of samples (with the earlier trapezoid sum it was off by O(h^2)).
    """
    for samples in (51, 401):
        sol = SmoothDesign(arm, START, GOAL, T, order=k, n_basis=4, samples=samples).solve()
        assert sol.success, sol.message
        assert sol.objective == pytest.approx(1.0, abs=1e-10)
        assert np.abs(sol.w).max() < 1e-8


# ----------------------------------------------------------------------------------------------
# 3. flatness: the rigid arm driven by the torque follows the design trajectory
def test_flatness_one_link(arm, rigid):
    """The rigid one-link arm (I theta'' = tau, gravity 0) driven by the piecewise-linear torque.

    Its interpolation error ``e = tau_pl - tau`` integrates over each interval to
    ``h^3 tau''/12``, so (Euler-Maclaurin, tau(0) = tau'(0) = 0 for order >= 3) the simulated
    state differs from the design by ``(h^2 / 12 I) [tau(t), tau'(t)] + O(h^4)``.  Measured at
    1001 samples: the prediction is 9.3e-7 rad / 1.65e-5 rad/s at its largest, the simulation
    matches it to 1.7e-8 rad / 9e-8 rad/s (the O(h^4) and integrator remainder); at the end
    tau = tau' = 0, so the leading error vanishes there and the arm stops at the goal to
    1.2e-8 rad / 2.0e-8 rad/s.  (A torque 0.1 % off leaves 1e-3 rad.)
    """
    n = 1001
    problem = SmoothDesign(arm, START, GOAL, T, torque_limit=LIMIT, order=6, samples=n)
    sol = problem.solve()
    assert sol.success, sol.message
    assert sol.objective > 1.0 + 0.1                     # the bumps are active
    I = float(np.asarray(rigid.mass_matrix(np.zeros(1))).ravel()[0])
    h = T / (n - 1)
    tau = sol.torque[:, 0]
    pred = h**2 / (12 * I) * np.column_stack([tau, np.gradient(tau, sol.t, edge_order=2)])
    idx = np.arange(0, n, 10)
    sim = fm.simulate(rigid, sol.t[idx], sol.profile, x0=np.zeros(2), rtol=1e-10, atol=1e-12)
    assert sim.success
    err = np.asarray(sim.x) - sol.x_models[0][idx]
    # the error is the interpolation error: without the prediction it is of its size ...
    assert np.abs(err).max(axis=0) == pytest.approx(np.abs(pred[idx]).max(axis=0), rel=0.1)
    # ... and with it removed, a small remainder is left
    left = np.abs(err - pred[idx]).max(axis=0)
    assert np.all(left < 0.05 * np.abs(pred).max(axis=0)), left
    # at rest at the goal
    x_end = np.asarray(sim.x)[-1]
    assert abs(x_end[0] - GOAL[0]) < 0.05 * np.abs(pred[:, 0]).max()
    assert abs(x_end[1]) < 0.05 * np.abs(pred[:, 1]).max()


def test_flatness_two_links(arm2):
    """The rigid two-link arm (with gravity) tracks the design; the error is the O(h^2)
    interpolation error: measured 4.0x smaller (each state) when the samples double."""
    x0 = fm.static_equilibrium(arm2, np.array(START2)).x
    errs = []
    for n in (251, 501):
        sol = SmoothDesign(arm2, START2, GOAL2, T, order=4, n_basis=2, samples=n).solve()
        assert sol.success, sol.message
        idx = np.linspace(0, n - 1, 51).astype(int)
        sim = fm.simulate(arm2, sol.t[idx], sol.profile, x0=x0, rtol=1e-10, atol=1e-12)
        assert sim.success
        errs.append(np.abs(np.asarray(sim.x) - sol.x_models[0][idx]).max(axis=0))
        x_end = np.asarray(sim.x)[-1]
        np.testing.assert_allclose(x_end, np.r_[GOAL2, 0.0, 0.0], rtol=0, atol=errs[-1].max())
    ratio = errs[0] / errs[1]
    assert np.all((3.5 < ratio) & (ratio < 4.5)), ratio
    assert errs[1].max() < 1e-4                 # rad, rad/s (measured 4.1e-5)


# ----------------------------------------------------------------------------------------------
# 4-6. limits
def test_active_torque_limit(plain, limited_problem, limited):
    assert np.abs(plain[6].torque).max() > 1.1 * LIMIT             # the limit binds
    assert limited.success, limited.message
    assert limited.status == "Solve_Succeeded" and limited.violated == []
    peak = np.abs(limited.torque).max()
    assert LIMIT * (1 - 1e-6) <= peak <= LIMIT * (1 + 1e-6)       # active and met
    assert limited.objective > 1.5                                 # measured 2.26
    # rest to rest: the design ends at the goal at rest, the torque at the holding torque (0, gravity 0)
    np.testing.assert_allclose(limited.x_models[0][0], [0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(limited.x_models[0][-1], [GOAL[0], 0.0], atol=1e-7)
    np.testing.assert_array_equal(limited_problem.u_start, [0.0])
    np.testing.assert_array_equal(limited_problem.u_goal, [0.0])
    # exact zeros analytically; with the bumps as Legendre series the round-off is below 1e-12 N m
    # (the former power basis left 1.9e-7 N m at the goal)
    np.testing.assert_allclose(limited.torque[[0, -1]], 0.0, atol=1e-12)


def test_infeasible_torque_limit(arm, rigid):
    """No rest-to-rest move of 1 rad in 0.5 s fits under 3.5 N m: the bang-bang move needs
    4 I dtheta / T^2 (= 3.93 N m here) and every other move more."""
    I = float(np.asarray(rigid.mass_matrix(np.zeros(1))).ravel()[0])
    bound = 4 * I * (GOAL[0] - START[0]) / T**2
    limit = 0.9 * bound
    sol = SmoothDesign(arm, START, GOAL, T, torque_limit=limit, order=6).solve()
    assert not sol.success
    assert sol.status != "Solve_Succeeded"
    assert "torque_limit" in sol.violated
    assert sol.max_violation["torque_limit"] > 0
    assert sol.torque.shape == (401, 1) and np.all(np.isfinite(sol.torque))
    assert isinstance(sol.message, str) and sol.message
    assert np.abs(sol.torque).max() > limit * (1 + 1e-6)


def test_torque_rate_limit(arm, plain):
    rate = lambda s: np.abs(np.diff(s.torque, axis=0)) / np.diff(s.t)[:, None]   # noqa: E731
    assert rate(plain[6]).max() > 1.2 * RATE_LIMIT                # the rate limit binds
    sol = SmoothDesign(arm, START, GOAL, T, torque_rate_limit=RATE_LIMIT, order=6).solve()
    assert sol.success, sol.message
    assert sol.violated == [] and sol.max_violation["torque_rate_limit"] <= 1e-6 * RATE_LIMIT
    assert RATE_LIMIT * (1 - 1e-6) <= rate(sol).max() <= RATE_LIMIT * (1 + 1e-6)
    assert sol.objective > 1.2                                     # measured 1.79
    np.testing.assert_allclose(sol.x_models[0][-1], [GOAL[0], 0.0], atol=1e-7)


# ----------------------------------------------------------------------------------------------
# 7. the vibration physics on the flexible arm
def test_residual_vibration_falls_with_order(residual):
    tip = {k: r.peak_tip_deflection[0] for k, r in residual.items()}
    assert all(r.success for r in residual.values())
    # measured 1.24e-4 (k = 2), 1.32e-6 (k = 4), 3.33e-8 m (k = 6): factors 94 and 40
    assert tip[4] < tip[2] / 30
    assert tip[6] < tip[4] / 10
    assert residual[6].residual_energy < 1e-4 * residual[2].residual_energy   # measured 7.4e-8


@pytest.mark.slow
def test_payload_robustness_against_zvd(arm, plain, residual):
    """One torque, payloads 0.8-1.2x: the order-6 move's worst residual is below a fifth of ZVD's.

    Measured peak tip deflection [m] at 0.8 / 1.0 / 1.2 x payload: order 6 3.1e-8 / 3.3e-8 /
    2.4e-9, ZVD 4.2e-7 / 2.7e-7 / 1.0e-7: worst ratio 0.080.  Note the torques are not equal:
    the unlimited order-6 move peaks at 12.9 N m, the ZVD move at 6.1 N m.  Within 11 N m the
    order-6 worst is 7.5e-8 (ratio 0.18), within 8 N m 2.6e-7 (0.63); within ZVD's 6.2 N m no
    order-6 move of this length exists.
    """
    zvd = ocp.shaped_move(arm, START, GOAL, T, shaper="zvd")
    worst_smooth, worst_zvd = residual[6].peak_tip_deflection[0], 0.0
    for f in PAYLOADS:
        m = arm if f == 1.0 else _payload_arm(arm, f)
        z = ocp.residual_vibration(m, zvd, T, settle=SETTLE, goal=GOAL)
        assert z.success
        worst_zvd = max(worst_zvd, z.peak_tip_deflection[0])
        if f != 1.0:
            r = ocp.residual_vibration(m, plain[6].profile, T, settle=SETTLE, goal=GOAL)
            assert r.success
            worst_smooth = max(worst_smooth, r.peak_tip_deflection[0])
    assert worst_smooth < 0.2 * worst_zvd, (worst_smooth, worst_zvd)


# ----------------------------------------------------------------------------------------------
# 8. refine on the full model
@pytest.mark.parametrize("samples", [101, pytest.param(401, marks=pytest.mark.slow)])
def test_refine_a_smooth_move(arm, samples):
    """ocp.refine removes the rigid/flexible mismatch (shaft drift) and the vibration left.

    Measured with 101 samples: tip 2.7e-8 -> 6.5e-11 m, end-effector error 2.5e-6 -> 1.3e-9 m,
    corrections 3.2e-5 N m.  With the default 401 samples the loose (rtol 1e-6) full-model runs
    misjudge the shaft error on the fine grid (-1.4e-5 rad instead of 4.6e-6 rad): refine used to
    end Refine_Not_Converged, stepping from a best point measured that loosely; it now measures
    that point again at the tighter tolerance (measured: Refined in 8 runs).
    """
    problem = SmoothDesign(arm, START, GOAL, T, order=6, n_basis=0, samples=samples)
    sol = problem.solve()
    out = ocp.refine(problem, sol, n_modes=2, n_basis=40, n_smooth=3, iterations=10)
    assert out.status == "Refined", out.message
    before = ocp.residual_vibration(arm, sol.profile, T, settle=SETTLE, goal=GOAL)
    after = ocp.residual_vibration(arm, out.profile, T, settle=SETTLE, goal=GOAL)
    assert before.success and after.success
    assert after.peak_tip_deflection[0] < 0.05 * before.peak_tip_deflection[0]
    assert after.end_effector_error < 0.01 * before.end_effector_error
    assert after.residual_energy < 0.1 * before.residual_energy
    # the ends are kept (the sines sin(i pi t / T) leave ~1e-16 x their amplitude at t = T)
    np.testing.assert_allclose(out.torque[[0, -1]], sol.torque[[0, -1]], rtol=0, atol=1e-12)
    assert np.abs(out.torque - sol.torque).max() < 1e-3 * np.abs(sol.torque).max()


# ----------------------------------------------------------------------------------------------
# 9. gravity: holding torques
def test_gravity_holding_torques(arm):
    vertical = fm.FlexibleManipulator(dataclasses.replace(arm.params, gravity=9.81))
    problem = SmoothDesign(vertical, START, GOAL, T, torque_limit=30.0, order=6)
    rig = rigid_model(vertical)
    for u, angle in ((problem.u_start, START), (problem.u_goal, GOAL)):
        static = fm.static_equilibrium(rig, np.array(angle)).u
        np.testing.assert_allclose(u, static, rtol=1e-9)
    # the two differ (measured 4.76 and 2.57 N m), so the ends below test something
    assert abs(problem.u_start[0] - problem.u_goal[0]) > 1.0
    sol = problem.solve()
    assert sol.success, sol.message
    np.testing.assert_allclose(sol.torque[0], problem.u_start, rtol=0, atol=1e-6)
    np.testing.assert_allclose(sol.torque[-1], problem.u_goal, rtol=0, atol=1e-6)
    # the holding torque is too large for a 2 N m limit
    with pytest.raises(ValueError, match="holding torque.*torque_limit"):
        SmoothDesign(vertical, START, GOAL, T, torque_limit=2.0)


# ----------------------------------------------------------------------------------------------
# 10. bad input
def test_bad_input(arm, limited_problem):
    with pytest.raises(TypeError, match="model"):
        SmoothDesign("arm", START, GOAL, T)
    for order, exc in ((1, ValueError), (9, ValueError), (True, TypeError), (2.0, TypeError)):
        with pytest.raises(exc, match="order"):
            SmoothDesign(arm, START, GOAL, T, order=order)
    with pytest.raises(ValueError, match="n_basis"):
        SmoothDesign(arm, START, GOAL, T, n_basis=-1)
    with pytest.raises(ValueError, match="samples"):
        SmoothDesign(arm, START, GOAL, T, samples=5)
    with pytest.raises(ValueError, match="duration"):
        SmoothDesign(arm, START, GOAL, 0.0)
    for limit in (0.0, -1.0):
        with pytest.raises(ValueError, match="torque_limit"):
            SmoothDesign(arm, START, GOAL, T, torque_limit=limit)
    with pytest.raises(ValueError, match="torque_rate_limit"):
        SmoothDesign(arm, START, GOAL, T, torque_rate_limit=0.0)
    with pytest.raises(ValueError, match="max_iter"):
        limited_problem.solve(max_iter=0)
    with pytest.raises(ValueError, match="tol"):
        limited_problem.solve(tol=0)


# ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("n_basis", [16, 40])
def test_many_bumps_keep_the_end_conditions(arm, n_basis):
    """n_basis is accepted up to 40; with many bumps the move must still end at the goal at rest.

    Regression: the bumps used to be evaluated in plain powers of s (coefficients ~1e16 at 16
    bumps), which lost the end conditions at s = 1 while reporting success: measured n_basis 16:
    theta(T) - goal 3.9e-6 rad, theta_dot(T) 2.4e-3 rad/s, tau(T) -0.037 N m; n_basis 20: 3.4e-3
    rad, 0.15 rad/s, 2.0 N m.  They are now a window times a Legendre series."""
    sol = SmoothDesign(arm, START, GOAL, T, torque_limit=LIMIT, order=6, n_basis=n_basis).solve()
    assert sol.success, sol.message
    np.testing.assert_allclose(sol.x_models[0][-1], [GOAL[0], 0.0], atol=1e-6)
    np.testing.assert_allclose(sol.torque[-1], [0.0], atol=1e-6)


def test_smooth_rest_to_rest_is_removed():
    """One way to say it: the smooth design is a method of RestToRest (ocp.SmoothTrajectory)."""
    assert not hasattr(ocp, "SmoothRestToRest")
