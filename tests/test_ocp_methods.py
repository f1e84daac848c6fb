"""One problem through every method and solver (the rockit split of ``ocp``), and the split's API.

Small arm (``one_link_arm``: one flexible link, payload, horizontal plane).
Every combination's move is judged on the full model twice: by the solve's own
check (``success``, ``residual``) and independently by a settle-window
simulation of the full model (``ocp.residual_vibration``), against the
unshaped move's residual.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import flexmanip as fm
import ocp
from ocp.correction import judge

START, GOAL, T, LIMIT = [0.0], [1.0], 0.5, 20.0
METHODS = {"collocation": ocp.Collocation(), "smooth": ocp.SmoothTrajectory()}


@pytest.fixture(scope="module")
def problem(one_link_arm):
    return ocp.RestToRest(one_link_arm, START, GOAL, T, torque_limit=LIMIT)


@pytest.fixture(scope="module")
def unshaped_residual(one_link_arm):
    move = ocp.unshaped_move(one_link_arm, START, GOAL, T)
    return ocp.residual_vibration(one_link_arm, move, T, settle=0.3, goal=GOAL).peak_tip_deflection.max()


@pytest.mark.parametrize("solver", ["ipopt", "fatrop"])
@pytest.mark.parametrize("method", list(METHODS))
def test_every_method_and_solver(problem, one_link_arm, unshaped_residual, method, solver):
    """Each method x solver ends at rest on the full model, or (smooth x fatrop) refuses clearly."""
    if method == "smooth" and solver == "fatrop":
        with pytest.raises(ValueError, match="solver.*ipopt"):
            problem.solve(solver, method=METHODS[method])
        return
    sol = problem.solve(solver, method=METHODS[method])
    assert sol.success and sol.optimizer_success, sol.message
    assert sol.residual <= sol.rest_tolerance == 1e-7
    assert np.all(np.abs(sol.torque) <= LIMIT * (1 + 1e-6))
    # one meaning per field: x is the full model's states at the nodes, from rest at the start
    assert sol.x.shape == (sol.t.size, one_link_arm.nx)
    np.testing.assert_allclose(sol.x[0], fm.static_equilibrium(one_link_arm, START).x, atol=1e-12)
    np.testing.assert_allclose(sol.x[-1], sol.check.x_end, rtol=0, atol=0)
    assert len(sol.x_models) == 1 and sol.x_models[0].shape[0] == sol.t.size
    # independent reference: a settle-window simulation of the full model
    r = ocp.residual_vibration(one_link_arm, sol.profile, sol.duration, settle=0.3, goal=GOAL)
    assert r.peak_tip_deflection.max() <= 0.01 * unshaped_residual
    assert r.end_effector_error <= 1e-6


def test_a_solver_name_is_its_default_object(problem):
    """solve("fatrop") and solve(ocp.Fatrop()) run the same solver with the same settings."""
    a = problem.solve("fatrop", correction=ocp.FullModelCorrection(max_rounds=0))
    b = problem.solve(ocp.Fatrop(), correction=ocp.FullModelCorrection(max_rounds=0))
    assert a.iterations == b.iterations and a.solver == b.solver == "fatrop"
    np.testing.assert_allclose(a.torque, b.torque, rtol=0, atol=1e-12)
    assert a.corrections == b.corrections == 0 and len(a.residual_history) == 1


def test_failed_solve_keeps_its_iterate(problem):
    """An iteration limit: the solution reports it, keeps the last iterate and is still judged on the full model."""
    sol = problem.solve(ocp.Ipopt(max_iter=2))
    assert not sol.success and not sol.optimizer_success
    assert sol.optimizer_status == "Maximum_Iterations_Exceeded"
    assert np.all(np.isfinite(sol.torque)) and sol.check is not None and sol.corrections == 0
    assert sol.violated and "Maximum_Iterations_Exceeded" in sol.message     # what failed, by name


def test_a_new_method_is_one_class(problem, one_link_arm):
    """Anything with Method.solve is a method: here the unshaped move, judged by the shared full-model stage."""

    class Unshaped:
        def solve(self, problem, solver, correction, *, warm_start=None, compile="auto"):
            t = np.linspace(0.0, problem.duration, 51)
            move = ocp.unshaped_move(problem.model, problem.start, problem.goal, problem.duration)
            tau = np.array([move(tk) for tk in t])
            sol = ocp.OCPSolution(success=True, status="done", message="", t=t, torque=tau, iterations=0,
                                  wall_time=0.0, build_time=0.0, solver=solver.name, objective=0.0,
                                  duration=problem.duration, optimizer_success=True, optimizer_status="done")
            return judge(problem, sol, problem.check(sol), correction, 0, [], 0.0, 0.0)

    assert isinstance(Unshaped(), ocp.Method)
    sol = problem.solve(method=Unshaped())
    assert sol.optimizer_success and not sol.success        # the unshaped move rings on the full model
    assert sol.residual > 1e-5 and "NOT at rest" in sol.message
    assert sol.x.shape == (51, one_link_arm.nx)


def test_replace_and_check(problem, one_link_arm):
    """replace() changes problem data only; check() judges any move of the problem on the full model."""
    slower = problem.replace(duration=0.6)
    assert slower.duration == 0.6 and slower.method == problem.method
    np.testing.assert_array_equal(slower.torque_limit, problem.torque_limit)
    with pytest.raises(TypeError, match="unknown problem argument.*degree"):
        problem.replace(degree=4)
    sol = problem.solve(correction=ocp.FullModelCorrection(max_rounds=0))
    chk = problem.check(sol)
    assert chk.residual == pytest.approx(sol.residual, rel=1e-9, abs=1e-14)
    with pytest.raises(TypeError, match="solution"):
        problem.check(sol.profile)


@pytest.mark.parametrize("call, match", [
    (lambda p: p.solve("snopt"), "solver"),
    (lambda p: p.solve(ocp.Ipopt(), max_iter=3), r"ocp\.Ipopt\(max_iter=3\)"),
    (lambda p: p.solve(correction=ocp.FullModelCorrection(), rest_tolerance=1e-6),
     r"ocp\.FullModelCorrection\(rest_tolerance=1e-06\)"),
    (lambda p: p.solve(correction=1e-7), "correction"),
    (lambda p: p.solve(method="collocation"), "method"),
    (lambda p: p.solve(method=ocp.SmoothTrajectory(), warm_start=p.solve(correction=ocp.FullModelCorrection(max_rounds=0))), "warm_start"),
    (lambda p: ocp.FullModelCorrection(rest_tolerance=0.0), "rest_tolerance"),
    (lambda p: ocp.FullModelCorrection(max_rounds=-1), "max_rounds"),
    (lambda p: ocp.Ipopt(max_iter=0), "max_iter"),
    (lambda p: ocp.Fatrop(tol=-1.0), "tol"),
    (lambda p: ocp.Ipopt(options=[1]), "options"),
    (lambda p: ocp.refine(object(), p.solve(correction=ocp.FullModelCorrection(max_rounds=0))), "problem"),
])
def test_bad_input_names_the_argument(problem, call, match):
    with pytest.raises((TypeError, ValueError), match=match):
        call(problem)


def test_smooth_method_refuses_what_it_cannot_do(one_link_arm):
    for extra in ({"free_time": True}, {"tip_deflection_limit": 1e-3}):
        prob = ocp.RestToRest(one_link_arm, START, GOAL, T, torque_limit=LIMIT, **extra)
        with pytest.raises(ValueError, match="SmoothTrajectory"):
            prob.solve(method=ocp.SmoothTrajectory())


def test_the_problem_default_method_can_be_smooth(one_link_arm):
    """method= in the constructor is the default of solve(); the smooth plan is the rigid arm's states."""
    prob = ocp.RestToRest(one_link_arm, START, GOAL, T, torque_limit=LIMIT, method=ocp.SmoothTrajectory(order=4))
    sol = prob.solve(correction=ocp.FullModelCorrection(max_rounds=0))
    assert sol.torque_rate is None and sol.x_models[0].shape == (401, 2 * one_link_arm.nu)
    np.testing.assert_allclose(sol.x_models[0][-1], [GOAL[0], 0.0], atol=1e-6)   # the rigid plan ends at the goal
    assert sol.x.shape == (401, one_link_arm.nx)                                 # the full model near it
    assert abs(sol.x[-1, one_link_arm.theta_indices[0]] - GOAL[0]) < 1e-2
    assert dataclasses.replace(prob.method, order=4) == prob.method


def test_objective_terms_table(one_link_arm):
    """Every term of ocp.objectives.TERMS is a documented RestToRest keyword; the effort term is the mean
    squared torque / limit over the nodes (computed here from the returned torque)."""
    import inspect

    from ocp.objectives import TERMS, default_weights

    params = inspect.signature(ocp.RestToRest.__init__).parameters
    assert all(t.keyword in params and params[t.keyword].default is None for t in TERMS)
    assert set(default_weights(False)) == {t.weight for t in TERMS}
    assert default_weights(True)["effort"] == 1e-3 * default_weights(False)["effort"]
    prob = ocp.RestToRest(one_link_arm, START, GOAL, T, torque_limit=LIMIT, smoothness=0.0, curvature=0.0,
                          vibration=0.0, effort=2.0, intervals=20, degree=4)
    assert prob.weights["effort"] == 2.0 and prob.weights["time"] == 1.0
    sol = prob.solve(correction=ocp.FullModelCorrection(max_rounds=0))
    assert sol.optimizer_success, sol.message
    mean_sq = np.mean((sol.torque[:-1] / LIMIT) ** 2)          # the nodes k = 0..N-1, each weighted h / T
    assert sol.objective == pytest.approx(2.0 * mean_sq, rel=1e-9)
    with pytest.raises(ValueError, match="vibration"):
        ocp.RestToRest(one_link_arm, START, GOAL, T, vibration=-1.0)


def test_anderson_target_solves_an_affine_correction_exactly():
    """On an affine error map F(target) = A (target - t*) (the correction loop, linearised), Anderson mixing
    with memory n is GMRES in disguise: the n+1-th update lands on t* (the fixed point only contracts)."""
    from ocp.correction import anderson_target

    rng = np.random.default_rng(3)
    A = np.array([[0.3, 0.2], [-0.1, 0.6]])                  # a contraction, slow in one direction
    t_star = rng.standard_normal(2)
    F = lambda t: A @ (t - t_star)                           # noqa: E731
    history = [(np.zeros(2), F(np.zeros(2)))]
    for _ in range(3):
        t = anderson_target(history, memory=2)
        history.append((t, F(t)))
    np.testing.assert_allclose(history[-1][0], t_star, atol=1e-12)
    plain = np.zeros(2)
    for _ in range(3):
        plain = plain - F(plain)
    assert np.linalg.norm(plain - t_star) > 1e-3            # three fixed-point steps are still far off
