"""Tests of the ocp package: baselines against closed forms, API, failure paths.

The optimisation tests use a small arm (one flexible link, two elements, rigid
joint, payload, horizontal plane: nx = 10) so that the whole file runs in well
under a minute.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import flexmanip as fm
import ocp
from flexmanip import codegen


# ----------------------------------------------------------------------------
# fixtures
# ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small_model(one_link_arm) -> fm.FlexibleManipulator:
    return one_link_arm


START, GOAL, T = [0.0], [1.0], 0.5


@pytest.fixture(scope="module")
def small_problem(small_model):
    """The default call: optimiser model, grid and full-model correction chosen by the package."""
    return ocp.RestToRest(small_model, START, GOAL, T, torque_limit=20.0)


@pytest.fixture(scope="module")
def small_solution(small_problem):
    return small_problem.solve()


# ----------------------------------------------------------------------------
# baselines against closed forms
# ----------------------------------------------------------------------------
def test_minimum_jerk_boundary_conditions():
    start, goal, dur = np.array([0.2, -1.0]), np.array([1.5, 0.5]), 0.8
    th, thd, thdd = ocp.minimum_jerk(start, goal, dur, [0.0, dur / 2, dur])
    np.testing.assert_allclose(th[0], start, atol=1e-15)
    np.testing.assert_allclose(th[-1], goal, atol=1e-14)
    np.testing.assert_allclose(th[1], 0.5 * (start + goal), atol=1e-14)   # symmetric quintic
    np.testing.assert_allclose(thd[[0, -1]], 0.0, atol=1e-14)
    np.testing.assert_allclose(thdd[[0, -1]], 0.0, atol=1e-12)
    # peak rate of the quintic: 15/8 * distance / duration
    np.testing.assert_allclose(thd[1], 15 / 8 * (goal - start) / dur, rtol=1e-12)


@pytest.mark.parametrize("zeta", [0.0, 0.05, 0.2])
def test_zv_zvd_closed_forms(zeta):
    w = 30.0
    wd = w * math.sqrt(1 - zeta**2)
    K = math.exp(-zeta * math.pi / math.sqrt(1 - zeta**2))
    zv = ocp.shaper("zv", w, zeta)
    np.testing.assert_allclose(zv.amplitudes, [1 / (1 + K), K / (1 + K)], rtol=1e-14)
    np.testing.assert_allclose(zv.times, [0.0, math.pi / wd], rtol=1e-14)
    zvd = ocp.shaper("zvd", w, zeta)
    np.testing.assert_allclose(zvd.amplitudes, np.array([1, 2 * K, K**2]) / (1 + K) ** 2, rtol=1e-14)
    np.testing.assert_allclose(zvd.times, [0.0, math.pi / wd, 2 * math.pi / wd], rtol=1e-14)
    for s in (zv, zvd, ocp.shaper("ei", w, zeta)):
        assert abs(s.amplitudes.sum() - 1.0) < 1e-4      # unity gain (EI damped form is a curve fit)


def _residual_amplitude(shaper, w, zeta):
    """Analytic residual vibration amplitude of an oscillator after the shaper's impulses.

    Each impulse A_i at t_i leaves A_i exp(-zeta w (t - t_i)) sin(w_d (t - t_i)); the
    sum is a damped sinusoid of amplitude |sum A_i exp(zeta w t_i) exp(-i w_d t_i)|
    (relative to one unshaped impulse).
    """
    wd = w * math.sqrt(1 - zeta**2)
    return abs(sum(A * math.exp(zeta * w * t) * np.exp(-1j * wd * t) for A, t in zip(shaper.amplitudes, shaper.times)))


@pytest.mark.parametrize("zeta", [0.0, 0.1])
def test_shapers_cancel_the_design_mode(zeta):
    w = 12.0
    assert _residual_amplitude(ocp.shaper("zv", w, zeta), w, zeta) < 1e-12
    assert _residual_amplitude(ocp.shaper("zvd", w, zeta), w, zeta) < 1e-12
    # ZVD is also flat in frequency (derivative zero); ZV is not: at +-10 % error ZVD leaves less
    for err in (0.9, 1.1):
        assert (_residual_amplitude(ocp.shaper("zvd", w, zeta), err * w, zeta)
                < _residual_amplitude(ocp.shaper("zv", w, zeta), err * w, zeta))
    # EI leaves exactly its tolerance at the design frequency (undamped closed form)
    if zeta == 0.0:
        assert abs(_residual_amplitude(ocp.shaper("ei", w, 0.0, tolerance=0.05), w, 0.0) - 0.05) < 1e-12


def test_zv_shaped_step_on_undamped_oscillator_is_still():
    """x'' + w^2 x = w^2 u with the ZV-shaped unit step: x(t) = 1 exactly after t2 (closed form)."""
    w = 7.0
    s = ocp.shaper("zv", w)
    t = np.linspace(s.times[-1], s.times[-1] + 5.0, 400)
    # step response of each impulse-weighted step: A_i (1 - cos(w (t - t_i)))
    x = sum(A * (1 - np.cos(w * (t - ti))) for A, ti in zip(s.amplitudes, s.times))
    v = sum(A * w * np.sin(w * (t - ti)) for A, ti in zip(s.amplitudes, s.times))
    np.testing.assert_allclose(x, 1.0, atol=1e-13)
    np.testing.assert_allclose(v, 0.0, atol=1e-12)
    # unshaped step: amplitude 1 about x = 1
    assert np.abs(1 - np.cos(w * t) - 1).max() > 0.99


def test_shaper_bad_input():
    with pytest.raises(ValueError, match="shaper"):
        ocp.shaper("zz", 1.0)
    with pytest.raises(ValueError, match="omega"):
        ocp.shaper("zv", -1.0)
    with pytest.raises(ValueError, match="zeta"):
        ocp.shaper("zv", 1.0, zeta=1.5)


def test_unshaped_move_reaches_the_goal_on_the_rigid_arm(small_model):
    """Rigid inverse dynamics, simulated on the rigid arm, reproduces the minimum-jerk move."""
    rigid = ocp.baselines.rigid_model(small_model)
    prof = ocp.unshaped_move(small_model, START, GOAL, T, samples=2001)
    sim = fm.simulate(rigid, np.linspace(0, T, 51), prof, rtol=1e-10, atol=1e-12)
    th, _, _ = ocp.minimum_jerk(START, GOAL, T, sim.t)
    # linear interpolation of the torque errs by at most h^2/8 max|tau''| = h^2/8 J max|theta^(4)|
    # (single link: tau = J theta''), so theta errs by at most that times T^2 / 2 (over J)
    h = T / 2000
    bound = h**2 / 8 * 360 / T**4 * T**2 / 2
    np.testing.assert_allclose(sim["theta1"], th[:, 0], atol=bound)
    np.testing.assert_allclose(prof(T), 0.0, atol=1e-12)       # rest: no torque in the horizontal plane


def test_shaped_move_ends_at_duration(small_model):
    prof = ocp.shaped_move(small_model, START, GOAL, T, shaper="zvd")
    assert prof.times[-1] == pytest.approx(T)
    np.testing.assert_allclose(prof(T), 0.0, atol=1e-9)
    with pytest.raises(ValueError, match="duration"):
        ocp.shaped_move(small_model, START, GOAL, 1e-3, shaper="zvd")


# ----------------------------------------------------------------------------
# the optimal control problem
# ----------------------------------------------------------------------------
def test_api_round_trip(small_solution, small_problem, small_model):
    s = small_solution
    n = s.method.intervals + 1
    opt = s.models[0]
    assert s.method == small_problem.method.transcribe(small_problem).method
    assert isinstance(opt, fm.ReducedManipulator) and opt.formulation == "floating_frame"
    assert s.success, s.message
    assert s.optimizer_success and s.status == s.optimizer_status == "Solve_Succeeded"
    assert s.residual <= s.rest_tolerance == 1e-7
    assert s.t.shape == (n,) and s.torque.shape == (n, 1) and s.torque_rate.shape == (n, 1)
    assert s.x.shape == (n, small_model.nx)             # the full model's states at the nodes ...
    assert s.x_models[0].shape == (n, opt.nx)           # ... and the optimiser model's (its plan)
    np.testing.assert_allclose(s.x[0], fm.static_equilibrium(small_model, START).x, atol=1e-12)
    np.testing.assert_allclose(s.x[-1], s.check.x_end, rtol=0, atol=0)
    assert s.iterations > 0 and s.wall_time >= s.optimizer_time > 0
    assert s.violated == []
    np.testing.assert_allclose(s.torque[[0, -1]], 0.0, atol=1e-9)     # static torque at both ends ...
    np.testing.assert_allclose(s.torque_rate[[0, -1]], 0.0, atol=1e-9)  # ... joined smoothly
    assert np.all(np.abs(s.torque) <= 20.0 + 1e-9)
    np.testing.assert_allclose(s.x_models[0][0], opt.rest_state(START), atol=1e-10)
    assert isinstance(s.profile, fm.PiecewiseCubic)
    np.testing.assert_allclose(s.profile(s.t[3]), s.torque[3], atol=1e-12)
    res = fm.simulate(small_model, np.linspace(0, T, 11), s.profile)
    assert res.success


def test_small_problem_stays_on_ipopt_and_the_vm(small_problem, small_solution):
    """A small NLP is not worth compiling: the default call solves it with IPOPT on CasADi's VM."""
    nlp = small_problem.method.transcribe(small_problem)
    assert not nlp.large and nlp.default_solver() == ocp.Ipopt()
    assert small_solution.solver == "ipopt"


def test_default_move_ends_at_rest_on_the_full_model(small_solution, small_model):
    """The full model (CVODES, tight tolerance, over a settle window) confirms the check's bound."""
    r_ocp = ocp.residual_vibration(small_model, small_solution.profile, T, settle=0.3, goal=GOAL)
    r_uns = ocp.residual_vibration(small_model, ocp.unshaped_move(small_model, START, GOAL, T), T, settle=0.3,
                                   goal=GOAL)
    assert r_ocp.success and r_uns.success
    assert r_ocp.peak_tip_deflection[0] <= small_solution.residual * (1 + 1e-2) + 1e-10
    assert r_ocp.end_effector_error <= small_solution.residual * (1 + 1e-2) + 1e-10
    assert r_ocp.peak_tip_deflection[0] < 1e-3 * r_uns.peak_tip_deflection[0]


def test_correction_needs_a_resolved_optimiser_model(small_model):
    """Without correction the optimiser model's mismatch is left; the check reports it, success says so."""
    s = ocp.RestToRest(small_model, START, GOAL, T, torque_limit=20.0).solve(correction=ocp.FullModelCorrection(max_rounds=0))
    assert s.optimizer_success and s.corrections == 0
    assert s.residual == s.residual_history[0]
    assert s.success == (s.residual <= 1e-7)
    tight = ocp.RestToRest(small_model, START, GOAL, T, torque_limit=20.0).solve(
        correction=ocp.FullModelCorrection(rest_tolerance=1e-12, max_rounds=1))
    assert not tight.success and "NOT at rest" in tight.message and tight.corrections == 1


def test_warm_start_converges_at_once(small_problem, small_solution):
    cold = small_problem.solve(correction=ocp.FullModelCorrection(max_rounds=0))
    again = small_problem.solve(warm_start=cold, correction=ocp.FullModelCorrection(max_rounds=0))
    assert again.optimizer_success
    assert again.iterations < cold.iterations
    np.testing.assert_allclose(again.torque, cold.torque, atol=1e-5)


def test_fatrop_agrees_with_ipopt(small_problem, small_solution):
    f = small_problem.solve("fatrop")
    assert f.success, f.message
    np.testing.assert_allclose(f.torque, small_solution.torque, atol=1e-4 * 20)


@pytest.mark.parametrize("solver, extra", [("ipopt", {}), ("fatrop", {}),
                                           ("fatrop", {"free_time": True, "tip_deflection_limit": 1e-3})])
def test_oracle_derivatives_equal_casadi_ad(small_model, solver, extra):
    """What the NLP oracle's factory hands a solver equals CasADi's AD of the same f and g (both row orders)."""
    import casadi as ca

    prob = ocp.RestToRest(small_model, START, GOAL, T, torque_limit=20.0, intervals=6, degree=4, **extra)
    nlp = prob.method.transcribe(prob)
    nlp.build()
    fns = nlp.oracle(solver, False).functions
    ref = ca.Function("ref", [fns.nlp["x"], fns.nlp["p"]], [fns.nlp["f"], fns.nlp["g"]], ["x", "p"], ["f", "g"])
    rng = np.random.default_rng(1)
    w = nlp.initial_guess() + 1e-2 * rng.standard_normal(fns.n_x)
    lam_g = rng.standard_normal(fns.n_g)
    for name, s_in, s_out in [("nlp_grad_f", ["x", "p"], ["f", "grad:f:x"]),
                              ("nlp_jac_g", ["x", "p"], ["g", "jac:g:x"]),
                              ("nlp_hess_l", ["x", "p", "lam:f", "lam:g"], ["grad:gamma:x", "hess:gamma:x:x"]),
                              ("nlp_hess_triu", ["x", "p", "lam:f", "lam:g"], ["triu:hess:gamma:x:x"])]:
        aux = {"gamma": ["f", "g"]} if "lam:f" in s_in else {}
        args = [w, []] + ([0.7, lam_g] if "lam:f" in s_in else [])
        want = ref.factory(name, s_in, s_out, aux).call(args)
        got = fns.function(name, s_in, s_out).call(args)
        for a, b, out in zip(want, got, s_out):
            np.testing.assert_allclose(np.asarray(ca.densify(b)), np.asarray(ca.densify(a)), rtol=1e-10,
                                       atol=1e-10 * max(1.0, float(ca.norm_inf(a))), err_msg=f"{name}: {out}")
            if not out.startswith(("jac", "hess", "triu")):
                assert b.is_dense(), f"{name}: {out} must be dense (solvers copy vectors as dense arrays)"
    with pytest.raises(KeyError, match="available"):
        fns.function("bad", ["x"], ["jac:f:p"])
    with pytest.raises(KeyError, match="gamma"):
        fns.function("bad", ["x", "lam:f"], ["hess:gamma:x:x"], {"gamma": ["f"]})


def test_compile_switch_is_checked(small_problem):
    with pytest.raises(ValueError, match="compile"):
        small_problem.solve(compile="yes")


def test_no_compiler_falls_back_to_the_vm(small_model, monkeypatch, tmp_path):
    """Without a C compiler compile=True warns and solves on CasADi's VM; "auto" says nothing."""
    monkeypatch.setenv("FLEXMANIP_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("FLEXMANIP_NO_COMPILE", raising=False)
    monkeypatch.setattr(codegen, "find_compiler", lambda: None)
    prob = ocp.RestToRest(small_model, START, GOAL, T, torque_limit=20.0, intervals=20, degree=4)
    with pytest.warns(codegen.CompilationWarning, match="no C compiler"):
        s = prob.solve("fatrop", correction=ocp.FullModelCorrection(max_rounds=0), compile=True)
    assert s.optimizer_success, s.message
    assert prob.method.transcribe(prob).build()["compiled"] is None and not list(tmp_path.iterdir())
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        a = ocp.RestToRest(small_model, START, GOAL, T, torque_limit=20.0, intervals=20, degree=4).solve(
            "fatrop", correction=ocp.FullModelCorrection(max_rounds=0))
    assert a.iterations == s.iterations
    np.testing.assert_allclose(a.w, s.w, rtol=0, atol=1e-12)


@pytest.mark.skipif(codegen.find_compiler() is None, reason="no C compiler")
def test_compiled_stage_functions_give_the_same_iterates(small_model, monkeypatch, tmp_path):
    """compile=True: the stage functions run as C (cached on disk, reloaded by "auto"); same iterates."""
    monkeypatch.setenv("FLEXMANIP_CACHE_DIR", str(tmp_path))
    monkeypatch.delenv("FLEXMANIP_NO_COMPILE", raising=False)
    make = lambda: ocp.RestToRest(small_model, START, GOAL, T, torque_limit=20.0, intervals=20, degree=4)  # noqa: E731
    vm = make().solve("ipopt", correction=ocp.FullModelCorrection(max_rounds=0), compile=False)
    prob = make()
    c = prob.solve("ipopt", correction=ocp.FullModelCorrection(max_rounds=0), compile=True)
    lib = prob.method.transcribe(prob).build()["compiled"]
    assert lib is not None and not lib.from_cache and lib.library.parent == tmp_path
    assert c.iterations == vm.iterations
    np.testing.assert_allclose(c.w, vm.w, rtol=0, atol=1e-9)
    again = make()
    f = again.solve("fatrop", correction=ocp.FullModelCorrection(max_rounds=0))           # "auto": the cached library, nothing compiled
    assert again.method.transcribe(again).build()["compiled"].from_cache and f.optimizer_success, f.message
    np.testing.assert_allclose(f.torque, vm.torque, atol=1e-4 * 20)


@pytest.mark.skipif(codegen.find_compiler() is None, reason="no C compiler")
def test_compile_functions_cache(tmp_path):
    """flexmanip.codegen.compile_functions: one library for several functions, found again by its key."""
    import casadi as ca

    x = ca.SX.sym("x", 3)
    fs = [ca.Function("sq", [x], [x * x]), ca.Function("tot", [x], [ca.sum1(ca.sin(x))])]
    assert codegen.compile_functions(fs, directory=tmp_path, cached_only=True) is None   # nothing compiled
    lib = codegen.compile_functions(fs, directory=tmp_path)
    assert not lib.from_cache and set(lib.functions) == {"sq", "tot"}
    again = codegen.compile_functions(fs, directory=tmp_path, cached_only=True)
    assert again.from_cache and again.library == lib.library
    v = np.array([0.1, -2.0, 3.0])
    np.testing.assert_array_equal(np.asarray(again.functions["sq"](v)).ravel(), v * v)
    np.testing.assert_allclose(float(again.functions["tot"](v)), np.sin(v).sum(), rtol=1e-15)
    with pytest.raises(ValueError, match="distinct"):
        codegen.compile_functions([fs[0], fs[0]], directory=tmp_path)


def test_infeasible_torque_limit_is_reported(small_model):
    # 1 rad in 0.5 s needs a peak torque of about 5 N m; 0.3 N m cannot do it
    prob = ocp.RestToRest(small_model, START, GOAL, T, intervals=10, torque_limit=0.3, degree=4)
    s = prob.solve(ocp.Ipopt(max_iter=100))
    assert not s.success
    assert s.status != "Solve_Succeeded"
    assert s.violated, "the violated constraint groups must be named"
    assert set(s.violated) <= {"dynamics", "continuity", "goal", "torque_limit", "torque_rate_limit",
                               "tip_deflection"}
    assert np.all(np.abs(s.torque) <= 0.3 + 1e-6)      # the last iterate respects the bounds


def test_non_convergence_returns_last_iterate(small_problem):
    s = small_problem.solve(ocp.Ipopt(max_iter=2))
    assert not s.success and not s.optimizer_success
    assert s.status == "Maximum_Iterations_Exceeded"
    assert s.iterations == 2 and s.corrections == 0
    assert s.torque.shape == (s.method.intervals + 1, 1) and np.all(np.isfinite(s.torque))
    assert s.w is not None and "dynamics" in s.max_violation
    assert np.isfinite(s.residual)                     # checked on the full model all the same


def test_torque_rate_limit_and_tip_bound(small_model, small_solution):
    free_rate = np.abs(small_solution.torque_rate).max()
    free_tip = small_solution.check.peak_tip_deflection[0]        # on the full model
    rate, tip = 0.9 * free_rate, 0.9 * free_tip           # both active
    prob = ocp.RestToRest(small_model, START, GOAL, T, torque_limit=20.0, torque_rate_limit=rate,
                          tip_deflection_limit=tip)
    s = prob.solve()
    assert s.success, s.message
    assert np.abs(s.torque_rate).max() <= rate * (1 + 1e-6)
    # the rate is linear between the nodes: the node values bound it
    assert s.check.peak_tip_deflection[0] <= tip * 1.05    # on the full model


def test_free_final_time_is_shorter(small_model):
    prob = ocp.RestToRest(small_model, START, GOAL, T, torque_limit=20.0, free_time=True)
    s = prob.solve()
    assert s.success, s.message
    assert s.duration < T
    # bang-bang bound of the rigid arm: T_min = 2 sqrt(J theta / tau_max)
    rigid = ocp.baselines.rigid_model(small_model)
    J = float(np.asarray(rigid.mass_matrix([0.0]))[0, 0])
    assert s.duration >= 2 * math.sqrt(J * 1.0 / 20.0) * (1 - 1e-3)


@pytest.mark.parametrize("kwargs, exc, match", [
    (dict(intervals=1), ValueError, "intervals"),
    (dict(duration=-1.0), ValueError, "duration"),
    (dict(duration="1"), TypeError, "duration"),
    (dict(torque_limit=-2.0), ValueError, "torque_limit"),
    (dict(torque_limit=[1.0, 2.0]), ValueError, "torque_limit"),
    (dict(start=[0.0, 1.0]), ValueError, "start"),
    (dict(goal=[float("nan")]), ValueError, "goal"),
    (dict(degree=0), ValueError, "degree"),
    (dict(scheme="euler"), ValueError, "scheme"),
    (dict(free_time=1), TypeError, "free_time"),
    (dict(torque_limit=True), TypeError, "torque_limit"),
    (dict(torque_rate_limit=True), TypeError, "torque_rate_limit"),
    (dict(torque_limit=[[20.0]]), ValueError, "torque_limit"),
    (dict(tip_deflection_limit=0.0), ValueError, "tip_deflection_limit"),
    (dict(duration=True), TypeError, "duration"),
    (dict(intervals=2.5), TypeError, "intervals"),
    (dict(effort=-1.0), ValueError, "effort"),
    (dict(curvature="big"), TypeError, "curvature"),
    (dict(optimizer_model=3), TypeError, "optimizer_model"),
    (dict(min_duration=-1.0), ValueError, "min_duration"),
])
def test_bad_input(small_model, kwargs, exc, match):
    args = dict(model=small_model, start=START, goal=GOAL, duration=T, intervals=10, torque_limit=20.0)
    args.update(kwargs)
    with pytest.raises(exc, match=match):
        ocp.RestToRest(**args)


def test_bad_solver_and_model(small_problem):
    with pytest.raises(ValueError, match="solver"):
        small_problem.solve("snopt")
    with pytest.raises(TypeError, match="solver"):
        small_problem.solve(3)
    for make, exc, name in ((lambda: ocp.Ipopt(max_iter=0), ValueError, "max_iter"),
                            (lambda: ocp.FullModelCorrection(rest_tolerance=0.0), ValueError, "rest_tolerance"),
                            (lambda: ocp.FullModelCorrection(rest_tolerance=True), TypeError, "rest_tolerance"),
                            (lambda: ocp.FullModelCorrection(max_rounds=-1), ValueError, "max_rounds"),
                            (lambda: ocp.Ipopt(tol=complex(1e-6)), TypeError, "tol"),
                            (lambda: ocp.Fatrop(options=[("a", 1)]), TypeError, "options"),
                            (lambda: small_problem.solve(correction=0.5), TypeError, "correction"),
                            (lambda: small_problem.solve(warm_start="previous"), TypeError, "warm_start")):
        with pytest.raises(exc, match=name):
            make()


@pytest.mark.parametrize("removed, use", [
    (dict(max_iter=50), r"solver=ocp\.Ipopt\(max_iter=50\)"),
    (dict(tol=1e-8, verbose=True), r"ocp\.Ipopt\(tol=1e-08, verbose=True\)"),
    (dict(options={"ipopt.print_level": 0}), r"ocp\.Fatrop\(options="),
    (dict(correct=False), r"correction=ocp\.FullModelCorrection\(max_rounds=0\)"),
    (dict(rest_tolerance=1e-6), r"ocp\.FullModelCorrection\(rest_tolerance=1e-06\)"),
    (dict(max_corrections=3), r"ocp\.FullModelCorrection\(max_rounds=3\)"),
    (dict(correct=False, max_corrections=3), r"FullModelCorrection\(max_rounds=0\).*contradict"),
    (dict(iterations=3), "unexpected keyword.*iterations"),
])
def test_removed_solve_keywords_name_their_replacement(small_problem, removed, use):
    """One way to say each setting: the short forms of solve() are gone, with a TypeError saying what to use."""
    with pytest.raises(TypeError, match=use):
        small_problem.solve(**removed)
    with pytest.raises(TypeError, match=use):
        small_problem.solve("fatrop", method=ocp.Collocation(), **removed)


    with pytest.raises(TypeError, match="model"):
        ocp.RestToRest("arm", START, GOAL, T, intervals=10)
    with pytest.raises(TypeError, match="profile"):
        ocp.residual_vibration(small_problem.model, 3.0, T)


def _optimize(arm, tmp_path, *options):
    """Run ``flexmanip optimize`` on ``arm`` (written to a TOML file): exit code, output directory."""
    from flexmanip.cli import main

    toml = tmp_path / "arm.toml"
    arm.params.to_toml(str(toml))
    out = tmp_path / "out"
    rc = main(["optimize", "--toml", str(toml), "--goal", "1.0", "--duration", "0.5", "--torque-limit", "20",
               "--settle", "0.2", "--no-baselines", "--refine-modes", "2", "--refine-knots", "19",
               "--out", str(out), *options])
    return rc, out


def test_cli_optimize_writes_csv_plot_and_report(small_model, tmp_path):
    rc, out = _optimize(small_model, tmp_path)
    assert rc == 0
    data = np.loadtxt(out / "torque.csv", delimiter=",", skiprows=1)
    assert data.shape[1] == 2 and data.shape[0] > 500            # t, tau1: the C1 torque sampled at 1 kHz
    assert (out / "torque.csv").read_text().splitlines()[0] == "t [s],tau1 [N m]"
    assert (out / "optimize.png").exists()
    text = (out / "report.txt").read_text()
    assert "Solve_Succeeded" in text and "at rest at the goal" in text and "optimised" in text and "unshaped" in text
    rc, out = _optimize(small_model, tmp_path, "--intervals", "20", "--full-optimizer-model", "--rest-tol", "1e-14")
    assert rc == 1 and "NOT at rest" in (out / "report.txt").read_text()


@pytest.mark.slow
def test_cli_optimize_smooth_method(small_model, tmp_path):
    rc, out = _optimize(small_model, tmp_path, "--method", "smooth", "--smooth-order", "4", "--refine-tol", "1e-8")
    assert rc == 0
    data = np.loadtxt(out / "torque.csv", delimiter=",", skiprows=1)
    assert data.shape == (401, 2)                      # the smooth move's 401 samples
    assert np.abs(data[:, 1]).max() <= 20.0 * (1 + 1e-6)
    text = (out / "report.txt").read_text()
    assert "smooth trajectory of order 4" in text and "Refined" in text
    with pytest.raises(SystemExit):                    # argparse: not a positive number
        _optimize(small_model, tmp_path, "--method", "smooth", "--refine-tol", "0")

@pytest.mark.slow
def test_robust_profile_beats_nominal_off_nominal(small_model, small_solution):
    """One torque for payloads 0.4/0.5/0.6 kg: off nominal it leaves less vibration than the nominal OCP."""
    rob = ocp.robust_rest_to_rest(small_model, START, GOAL, T, intervals=40, torque_limit=20.0, degree=6,
                                  payload_masses=[0.4, 0.5, 0.6])
    assert len(rob.method.optimizer_model) == 3
    s = rob.solve()
    # the full models as optimiser models, on 40 intervals: their stiff modes are not resolved, so the
    # nominal arm ends near rest (measured 1.6e-7 m), not within the default 1e-7 m
    assert s.optimizer_success and s.residual < 1e-6, s.message
    assert len(s.x_models) == 3
    p = small_model.params
    worst_rob = worst_nom = 0.0
    for mass in (0.4, 0.6):
        m = fm.FlexibleManipulator(dataclasses.replace(p, payload=dataclasses.replace(p.payload, mass=mass)))
        worst_rob = max(worst_rob, ocp.residual_vibration(m, s.profile, T, settle=0.2).residual_energy)
        worst_nom = max(worst_nom, ocp.residual_vibration(m, small_solution.profile, T, settle=0.2).residual_energy)
    assert worst_rob < worst_nom


def test_robust_bad_input(small_model):
    with pytest.raises(ValueError, match="payload_masses"):
        ocp.robust_rest_to_rest(small_model, START, GOAL, T, payload_masses=[-1.0])


# ----------------------------------------------------------------------------
# methods (ocp.methods): one problem through every method and solver
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("method, solver", [
    (ocp.Collocation(), "ipopt"),
    (ocp.Collocation(), "fatrop"),
    (ocp.Collocation(degree=8), "ipopt"),
    (ocp.SmoothTrajectory(order=4), "ipopt"),
])
def test_one_problem_every_method_and_solver(small_problem, small_model, method, solver):
    s = small_problem.solve(solver, method=method)
    assert s.success, s.message
    assert s.residual <= 1e-7
    # independently, over a settle window on the full model
    r = ocp.residual_vibration(small_model, s.profile, T, settle=0.3, goal=GOAL)
    assert r.peak_tip_deflection[0] <= 1.01 * s.residual + 1e-10
    assert np.all(np.abs(s.torque) <= 20.0 * (1 + 1e-6))


def test_method_object_equals_the_constructor_settings(small_model):
    a = ocp.RestToRest(small_model, START, GOAL, T, torque_limit=20.0, intervals=30, degree=4)
    b = ocp.RestToRest(small_model, START, GOAL, T, torque_limit=20.0, method=ocp.Collocation(intervals=30, degree=4))
    assert a.method == b.method == ocp.Collocation(intervals=30, degree=4)
    with pytest.raises(ValueError, match="method"):
        ocp.RestToRest(small_model, START, GOAL, T, torque_limit=20.0, intervals=30, method=ocp.Collocation())
    with pytest.raises(TypeError, match="method"):
        ocp.RestToRest(small_model, START, GOAL, T, torque_limit=20.0, method="collocation")


def test_method_bad_input(small_model, small_problem):
    with pytest.raises(ValueError, match="degree"):
        ocp.Collocation(degree=0)
    with pytest.raises(ValueError, match="order"):
        ocp.SmoothTrajectory(order=1)
    with pytest.raises(TypeError, match="method"):
        small_problem.solve(method="smooth")
    free = ocp.RestToRest(small_model, START, GOAL, T, torque_limit=20.0, free_time=True)
    with pytest.raises(ValueError, match="SmoothTrajectory"):
        free.solve(method=ocp.SmoothTrajectory())


def test_default_call_under_gravity_ends_at_rest_on_the_full_model(small_model):
    """Hanging start: the optimiser model's own equilibria differ from the full model's (sag); the move
    must still start and end where the *full* model rests, under its holding torques."""
    arm = fm.FlexibleManipulator(dataclasses.replace(small_model.params, gravity=9.81))
    start, goal = [-math.pi / 2], [-math.pi / 2 + 1.0]
    s = ocp.RestToRest(arm, start, goal, T, torque_limit=20.0).solve()
    assert s.success, s.message
    holding = fm.static_equilibrium(arm, goal).u
    np.testing.assert_allclose(s.torque[-1], holding, rtol=0, atol=1e-9)
    r = ocp.residual_vibration(arm, s.profile, T, settle=0.3, goal=goal, x0=fm.static_equilibrium(arm, start).x)
    assert r.peak_tip_deflection[0] <= 1.01 * s.residual + 1e-10
    assert r.end_effector_error <= 1.01 * s.residual + 1e-10
