"""Bad input gives a clear ValueError/TypeError naming the parameter (or a clean CLI message).

Cheap: one-link, one-element arm on CasADi's VM; nothing is integrated
except a 4-interval run for the result-indexing checks.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import flexmanip as fm


@pytest.fixture(scope="module")
def params():
    link = fm.LinkParams(length=0.5, mass_per_length=1.4, EI=270.0, n_elements=1)
    return fm.ManipulatorParams.uniform(1, link, fm.JointParams(), fm.Payload())


@pytest.fixture(scope="module")
def model(params):
    return fm.FlexibleManipulator(params, compile=False)


@pytest.mark.parametrize("kwargs, exc, words", [
    ({"tol": -1.0}, ValueError, "tol"),
    ({"tol": math.nan}, ValueError, "tol"),
    ({"tol": "small"}, TypeError, "tol"),
    ({"max_iter": 0}, ValueError, "max_iter"),
    ({"max_iter": 2.5}, TypeError, "max_iter"),
    ({"max_iter": "ten"}, TypeError, "max_iter"),
    ({"theta": "ab"}, TypeError, "theta"),
])
def test_static_equilibrium_bad_arguments(model, kwargs, exc, words):
    with pytest.raises(exc, match=words):
        fm.static_equilibrium(model, **kwargs)


def test_rest_state_non_numeric_theta(model):
    with pytest.raises(TypeError, match="theta"):
        model.rest_state("ab")


def test_simulate_progress_must_be_callable(model):
    t = np.linspace(0.0, 0.01, 5)
    with pytest.raises(TypeError, match="progress"):
        fm.simulate(model, t, progress=3)
    with pytest.raises(TypeError, match="progress"):
        fm.simulate_motion(model, t, fm.SmoothSpinUp(1.0, 1.0), progress="yes")


def test_result_column_and_sample_index(model):
    res = fm.simulate(model, np.linspace(0.0, 0.01, 5))
    assert res.success
    with pytest.raises(TypeError, match="string"):
        res[3]
    with pytest.raises(KeyError, match="unknown column"):
        res["theta7"]
    with pytest.raises(ValueError, match=r"k must be a sample index in -5\.\.4"):
        res.centerline(5)
    with pytest.raises(TypeError, match="k must be an integer"):
        res.centerline(1.5)
    assert res.centerline(-1).shape[0] == 2


def test_modal_table_n_modes(model):
    res = fm.modal_analysis(model, lock_motors=True)
    with pytest.raises(ValueError, match="n_modes"):
        res.table(0)
    with pytest.raises(TypeError, match="n_modes"):
        res.table("a")
    assert len(res.table(1).splitlines()) == 3        # header, rule, one mode


def test_sweep_misspelt_key_and_bad_grid(params):
    # "joint.stiffness" (singular) is not a parameter path and nothing reads free variables
    with pytest.raises(ValueError, match="joint.stiffness"):
        fm.sweep(params, grid={"joint.stiffness": [1e4]}, n_workers=1, progress=False)
    with pytest.raises(ValueError, match="strictly increasing"):
        fm.sweep(params, grid={"payload.mass": [0.0]}, t=[0.0, 0.2, 0.1], n_workers=1, progress=False)


@pytest.mark.parametrize("argv, words", [
    (["info", "--toml", "/nonexistent/arm.toml"], "cannot read --toml"),
    (["modes", "--theta", "nan", "nan"], "--theta"),
])
def test_cli_clean_errors(argv, words, capsys):
    from flexmanip.cli import main

    with pytest.raises(SystemExit) as info:
        main(argv)
    # a command's own check exits with the message; an argparse type check prints it (exit code 2)
    assert words in str(info.value.code) or words in capsys.readouterr().err


def test_cli_bad_toml_and_out_is_a_file(tmp_path):
    from flexmanip.cli import main

    bad = tmp_path / "bad.toml"
    bad.write_text("gravity = [\n")
    with pytest.raises(SystemExit) as info:
        main(["info", "--toml", str(bad)])
    assert "--toml" in str(info.value.code)
    afile = tmp_path / "afile"
    afile.write_text("")
    with pytest.raises(SystemExit) as info:
        main(["paper", "--out", str(afile), "--duration", "0.05", "--quiet"])
    assert "cannot write to --out" in str(info.value.code)


def test_profiles_reject_non_integer_joint_counts_and_string_torque(model):
    with pytest.raises(TypeError, match="n_joints"):
        fm.SmoothSpinUp(6.0, 15.0, n_joints=2.5)
    with pytest.raises(TypeError, match="joint"):
        fm.SmoothSpinUp(6.0, 15.0, n_joints=2, joint=1.0)
    with pytest.raises(TypeError, match="torque must be"):
        fm.simulate(model, np.linspace(0.0, 0.01, 5), torque="sine")


def test_modal_and_linearize_arguments(model):
    with pytest.raises(ValueError, match="tol"):
        fm.modal_analysis(model, tol=-1.0)
    with pytest.raises(ValueError, match="max_iter"):
        fm.natural_frequencies(model, max_iter=0)
    with pytest.raises(TypeError, match="zero_tol"):
        fm.modal_analysis(model, zero_tol="a")
    with pytest.raises(TypeError, match="n_modes"):
        fm.modal_analysis(model, n_modes="a")
    with pytest.raises(TypeError, match="x must be"):
        fm.linearize(model, x="abc")
    with pytest.raises(TypeError, match="u must be"):
        fm.linearize(model, x=model.rest_state(), u="abc")


def test_mode_plot_and_drawing_arguments(model, params, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from flexmanip.plotting import plot_configuration

    modal = fm.modal_analysis(model, lock_motors=True)
    with pytest.raises(ValueError, match=">= 1"):
        fm.plot_mode_shapes(modal, modes=0)
    with pytest.raises(TypeError, match="modes"):
        fm.plot_mode_shapes(modal, modes="a")
    with pytest.raises(TypeError, match="integers"):
        fm.plot_mode_shapes(modal, modes=[0.5])
    res = fm.simulate(model, np.linspace(0.0, 0.01, 5))
    with pytest.raises(ValueError, match="within the run"):
        plot_configuration(model, res, times=[5.0])
    other = fm.FlexibleManipulator(params.with_links(n_elements=2), compile=False)
    with pytest.raises(ValueError, match="does not belong to this model"):
        fm.animate(other, res, tmp_path / "a.gif")
    with pytest.raises(TypeError, match="res must be a SimulationResult"):
        fm.animate(model, 3, tmp_path / "a.gif")


def test_sweep_samples_and_x0_checked_up_front(params):
    with pytest.raises(ValueError, match="samples must be"):
        fm.sweep(params, samples=[3], n_workers=1, progress=False)
    with pytest.raises(ValueError, match="samples must be"):
        fm.sweep(params, samples={"payload.mass": 0.1}, n_workers=1, progress=False)
    with pytest.raises(ValueError, match="x0 must be"):
        fm.sweep(params, grid={"payload.mass": [0.0]}, x0="hanging", n_workers=1, progress=False)


def test_cli_info_without_equilibrium_prints_the_summary(tmp_path, capsys):
    from flexmanip.cli import main

    # a soft beam under a heavy tip mass, held horizontal: no static equilibrium near the straight shape
    link = fm.LinkParams(length=0.5, mass_per_length=1.4, EI=0.5, n_elements=2)
    p = fm.ManipulatorParams.uniform(1, link, fm.JointParams(stiffness=33000.0, shaft_inertia=0.011),
                                     fm.Payload(mass=50.0))
    path = tmp_path / "soft.toml"
    p.to_toml(path)
    assert main(["info", "--toml", str(path)]) == 0
    out = capsys.readouterr().out
    assert "FlexibleManipulator: 1 link(s)" in out and "natural frequencies not available" in out


def test_result_load_of_foreign_files(tmp_path):
    junk = tmp_path / "junk.npz"
    junk.write_text("not a zip archive")
    other = tmp_path / "other.npz"
    np.savez(other, a=1.0)
    bad_csv = tmp_path / "bad.csv"
    bad_csv.write_text("a,b\n1,x\n")
    for path in (junk, other):
        with pytest.raises(ValueError, match="not a flexmanip SimulationResult file"):
            fm.SimulationResult.load(path)
    with pytest.raises(ValueError, match="not a CSV written by SimulationResult.save"):
        fm.SimulationResult.load(bad_csv)
    with pytest.raises(FileNotFoundError):
        fm.SimulationResult.load(tmp_path / "missing.npz")


def test_motion_and_torque_are_not_mixed_up(model):
    t = np.linspace(0.0, 0.01, 5)
    with pytest.raises(TypeError, match="simulate_motion"):
        fm.simulate(model, t, fm.SmoothSpinUp(1.0, 1.0))
    with pytest.raises(TypeError, match="flexmanip.simulate"):
        fm.simulate_motion(model, t, fm.Sine(1.0, 1.0))


def test_state_helpers_and_paper_cases_check_their_arguments():
    with pytest.raises(TypeError, match="model must be a FlexibleManipulator"):
        fm.rest_state("arm")
    with pytest.raises(TypeError, match="amplitude"):
        fm.paper_cases(amplitude=True)


def test_sweep_keys_must_be_strings(params):
    with pytest.raises(TypeError, match="keys must be strings"):
        fm.sweep(params, grid={3: [1.0]}, n_workers=1, progress=False)


# --------------------------------------------------------------------------
# the kinds of bad input of the newer entry points (closed loop, servo, MPC, estimator, tables, files)
# --------------------------------------------------------------------------
import dataclasses  # noqa: E402
import types  # noqa: E402

import casadi as ca  # noqa: E402

import ocp  # noqa: E402
from flexmanip.structural import tolerances  # noqa: E402

T = np.linspace(0.0, 0.004, 3)


@pytest.fixture(scope="module")
def two(params):
    return fm.FlexibleManipulator(fm.ManipulatorParams.uniform(2, params.links[0], fm.JointParams(), fm.Payload()),
                                  compile=False)


@pytest.fixture(scope="module")
def move(model):
    return ocp.unshaped_move(model, [0.0], [0.1], 0.05)


def test_numpy_scalars_and_0d_arrays_are_numbers(model, move):
    assert tolerances(np.array(1e-3)) == tolerances(1e-3)
    kp, kd = ocp.servo_gains(model, np.array(2.0), np.float32(0.7))
    assert np.all(kp > 0) and np.all(kd > 0)
    red = fm.reduce_model(model, 1, rank_tol=np.float32(1e-6))
    assert red.is_reduced and red.reduction.rank_tol == pytest.approx(1e-6)
    res = fm.simulate_closed_loop(model, T, lambda y, t: [0.0], rate=np.array(1000.0))
    assert res.success


@pytest.mark.parametrize("value", [True, "50", 1 + 2j, [[50.0]], np.ones((1, 1)), math.nan, -1.0])
@pytest.mark.parametrize("arg", ["kp", "kd", "torque_limit"])
def test_servo_gains_and_limits_refuse_impostors(model, move, arg, value):
    kw = {"kp": 1.0, "kd": 0.1, arg: value}
    with pytest.raises((TypeError, ValueError), match=arg):
        ocp.servo(model, move, start=[0.0], goal=[0.1], **kw)


@pytest.mark.parametrize("kwargs, word", [
    ({"bandwidth_hz": 1e160}, "bandwidth_hz"), ({"bandwidth_hz": True}, "bandwidth_hz"),
    ({"damping": 1j}, "damping"), ({"at": [[0.0]]}, "at"),
])
def test_servo_gains_bounds(model, kwargs, word):
    with pytest.raises((TypeError, ValueError), match=word):
        ocp.servo_gains(model, **{"bandwidth_hz": 2.0, **kwargs})


@pytest.mark.parametrize("kwargs, word", [
    ({"rate": 1e15}, "rate"), ({"rate": True}, "rate"), ({"rate": 1e6, "t": [0.0, 1e3]}, "rate"),
    ({"noise": np.full((2, 2), 1e-3)}, "noise"), ({"noise": 1e300}, "noise"), ({"seed": 1.5}, "seed"),
    ({"torque_limit": [[1.0]]}, "torque_limit"),
])
def test_closed_loop_numbers_and_shapes(two, kwargs, word):
    kw = {"t": T, "controller": lambda y, t: [0.0, 0.0], "rate": 1000.0, **kwargs}
    with pytest.raises((TypeError, ValueError), match=word):
        fm.simulate_closed_loop(two, **kw)


@pytest.mark.parametrize("returned", [["1", "2"], [1j, 2j], [True, False], [[1.0, 2.0]], [1.0]])
def test_a_python_law_returning_impostors_is_refused(two, returned):
    with pytest.raises((TypeError, ValueError), match="controller"):
        fm.simulate_closed_loop(two, T, lambda y, t: returned, rate=1000.0)


def test_casadi_laws_are_checked_by_shape(two):
    y, t = ca.MX.sym("y", 4), ca.MX.sym("t")
    row = ca.Function("k", [y, t], [ca.horzcat(y[0], y[1])])
    with pytest.raises(ValueError, match=r"controller: its output u .*must be 2x1, got 1x2"):
        fm.simulate_closed_loop(two, T, row)
    y22 = ca.MX.sym("y", 2, 2)
    square = ca.Function("k", [y22, t], [y22[:, 0]])
    with pytest.raises(ValueError, match=r"controller: its input y .*must be 4x1, got 2x2"):
        fm.simulate_closed_loop(two, T, square)
    with pytest.raises(TypeError, match="controller.*class"):
        fm.simulate_closed_loop(two, T, ocp.Collocation, rate=1000.0)


@pytest.mark.parametrize("duration", [math.nan, -1.0, 0.0, math.inf, "1"])
def test_moves_handed_in_are_checked(model, move, duration):
    bad = types.SimpleNamespace(profile=move, duration=duration)
    with pytest.raises((TypeError, ValueError), match=r"move\.duration"):
        ocp.servo(model, bad, 1.0, 0.1, start=[0.0], goal=[0.1])
    with pytest.raises((TypeError, ValueError), match=r"move\.duration"):
        ocp.MPC(model, bad, start=[0.0], goal=[0.1], torque_limit=100.0)
    prob = ocp.RestToRest(model, [0.0], [0.1], 0.05, intervals=4, degree=2)
    broken = type("BrokenSolution", (ocp.OCPSolution,), {"profile": move, "duration": duration, "t": T})
    sol = broken.__new__(broken)
    with pytest.raises((TypeError, ValueError), match=r"solution\.duration"):
        prob.check(sol)


def test_objects_of_the_wrong_kind(model, move):
    prob = ocp.RestToRest(model, [0.0], [0.1], 0.05, intervals=4, degree=2)
    with pytest.raises(TypeError, match=r"method .*the class Collocation itself; create one"):
        prob.solve(method=ocp.Collocation)
    with pytest.raises(TypeError, match="mpc must be an ocp.MPC"):
        ocp.PlanKalmanFilter("not an MPC")
    from ocp.collocation import CollocationNLP
    with pytest.raises(TypeError, match="duration"):
        CollocationNLP(prob, ocp.Collocation(intervals=4, degree=2)).initial_guess(duration=True)


def test_optimizer_model_of_another_arm(model, move, params):
    other = fm.FlexibleManipulator(params.with_links(EI=100.0), compile=False)
    red = fm.reduce_model(other, 1)
    assert red.full_model.nx == model.nx
    with pytest.raises(ValueError, match="optimizer_model.*another arm"):
        ocp.MPC(model, move, start=[0.0], goal=[0.1], torque_limit=100.0, optimizer_model=red)


def test_contradictory_correction_keywords(model):
    prob = ocp.RestToRest(model, [0.0], [0.1], 0.05, intervals=4, degree=2)
    with pytest.raises(TypeError, match="contradict"):
        prob.solve(correct=False, max_corrections=3)
    with pytest.raises(TypeError, match="rest_tolerance"):
        prob.solve(correct=False, rest_tolerance=1e-6)


@pytest.mark.parametrize("kwargs, word", [
    ({"max_num_steps": 2**70, "integrator": "radau"}, "max_num_steps"),
    ({"t": [0.0, 1e300], "integrator": "radau"}, "t"),
    ({"chunks": 2**70}, "chunks"),
])
def test_overflow_never_surfaces(model, kwargs, word):
    with pytest.raises(ValueError, match=word):
        fm.simulate(model, **{"t": T, **kwargs})


def test_estimator_bounds():
    for kw, word in (({"torque_noise": 1e300}, "torque_noise"), ({"noise": {"theta": 1e300}}, "noise"),
                     ({"payload_uncertainty": 1e300}, "payload_uncertainty")):
        with pytest.raises(ValueError, match=word):
            ocp.EstimatorSettings(**kw)


@pytest.mark.parametrize("field, value", [("length", 1e300), ("EI", 1e300), ("mass_per_length", 1e300),
                                          ("hub_radius", 1e300), ("n_elements", 10**6)])
def test_huge_link_parameters_name_the_field(field, value):
    base = {"length": 0.5, "mass_per_length": 1.4, "EI": 270.0}
    with pytest.raises(ValueError, match=rf"LinkParams\.{field} must be .* <= "):
        fm.LinkParams(**{**base, field: value})


@pytest.mark.parametrize("cls, field", [(fm.JointParams, "stiffness"), (fm.JointParams, "shaft_inertia"),
                                        (fm.Payload, "mass"), (fm.Payload, "inertia")])
def test_huge_joint_and_payload_parameters_name_the_field(cls, field):
    with pytest.raises(ValueError, match=rf"{cls.__name__}\.{field} must be"):
        cls(**{field: 1e300})


def test_every_physical_field_has_a_documented_range():
    from flexmanip.params import RANGES
    for cls in (fm.LinkParams, fm.JointParams, fm.Payload):
        for f in dataclasses.fields(cls):
            assert f"{cls.__name__}.{f.name}" in RANGES
            low, high, _ = RANGES[f"{cls.__name__}.{f.name}"]
            spelled = {f"{high:g}", f"{high:.0e}".replace("e+0", "e").replace("e+", "e")}
            assert any(s in cls.__doc__ for s in spelled), (cls.__name__, f.name, high)
    assert "ManipulatorParams.gravity" in RANGES


def test_sweep_tables_refuse_clashing_columns(params):
    with pytest.raises(ValueError, match="keys must be distinct"):
        fm.SweepTable([], keys=["case"])
    with pytest.raises(ValueError, match="keys must be distinct"):
        fm.SweepTable([], keys=["gravity", "gravity"])
    for name in ("gravity", "case", "status"):
        with pytest.raises(ValueError, match="metric names"):
            fm.sweep(params, grid={"gravity": [0.0, 1.0]}, evaluate=lambda c, n=name: {n: 1.0}, n_workers=1)


@pytest.mark.parametrize("text, word", [
    ("t,theta1,theta1_dot,tau1\n0,0,0,0\n0.1,nan,0,0\n", "'theta1'"),
    ("t,theta1,theta1_dot,tau1\n0,0,0,0\n0.1,0,inf,0\n", "'theta1_dot'"),
    ("t\n0\n0.1\n", "only"),
    ("t,tau1\n0,0\n0.1,0\n", "only"),
    ("t,theta1,theta1_dot,tau1\n0,0,0,0\nnan,0,0,0\n", "'t'"),
    ("t,theta1,theta1_dot,tau1\n0.1,0,0,0\n0,0,0,0\n", "'t'"),
])
def test_csv_results_that_are_not_results(tmp_path, text, word):
    path = tmp_path / "r.csv"
    path.write_text(text)
    with pytest.raises(fm.ResultFileError, match=word):
        fm.SimulationResult.load(path)
