"""The command line: help, option names, angles with units, torque formulas, ``simulate`` and ``optimize``.

Commands run in-process through ``flexmanip.cli.main``; a subprocess only for ``--help``.  The
simulate command is checked against the Python API it stands for (the same arm, torque and start give
the same trajectory), the torque formulas against :class:`flexmanip.Sine`.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import subprocess
import sys
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

import flexmanip as fm
import ocp
from flexmanip import cli
from ocp.verification import check_move
from flexmanip._cli_values import TorqueFormula, parse_angle, torque_formula

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def tiny_arm():
    """One link, one element, rigid joint, payload, horizontal plane: the smallest flexible arm."""
    p = fm.ManipulatorParams.paper(payload=True)
    p = dataclasses.replace(p, links=p.links[:1], joints=p.joints[:1], gravity=0.0)
    return fm.FlexibleManipulator(p.with_joints(stiffness=math.inf).with_links(n_elements=1))


@pytest.fixture(scope="module")
def tiny_toml(tiny_arm, tmp_path_factory):
    path = tmp_path_factory.mktemp("arm") / "arm.toml"
    tiny_arm.params.to_toml(path)
    return str(path)


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    parser = cli.build_parser()
    (sub,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    return dict(sub.choices)


# ----------------------------------------------------------------------------
# help and option names
# ----------------------------------------------------------------------------
def test_help_runs_as_a_program():
    for argv in (["--help"], ["simulate", "--help"]):
        out = subprocess.run([sys.executable, "-m", "flexmanip", *argv], capture_output=True, text=True,
                             cwd=ROOT, timeout=120)
        assert out.returncode == 0, out.stderr
        assert "usage: flexmanip" in out.stdout
    assert "--torque FORMULA" in out.stdout and "(default: 1.0)" in out.stdout     # simulate's --duration


@pytest.mark.parametrize("command", sorted(_subparsers()))
def test_every_option_has_help_that_states_its_default(command):
    parser = _subparsers()[command]
    formatter = parser.formatter_class(prog="flexmanip")
    for action in parser._actions:
        if action.help == argparse.SUPPRESS or isinstance(action, argparse._HelpAction):
            continue
        assert action.help, f"flexmanip {command} {action.option_strings}: no help"
        if action.required or isinstance(action, argparse._StoreTrueAction):
            continue
        text = formatter._get_help_string(action) % {"default": action.default}
        assert "default" in text, f"flexmanip {command} {action.option_strings}: the help hides the default"
    assert parser.formatter_class is cli._HelpFormatter


def test_option_names_match_the_api():
    optimize = _subparsers()["optimize"].format_help()
    for name in ("--rest-tolerance", "--refine-tolerance", "--optimizer-model", "--params", "--solver"):
        assert name in optimize
    for old in ("--rest-tol ", "--refine-tol ", "--full-optimizer-model", "--toml"):
        assert old not in optimize, f"{old.strip()} is a deprecated spelling: not in the help"


@pytest.mark.parametrize("old, new, dest, value", [
    (["--rest-tol", "1e-6"], "--rest-tolerance", "rest_tolerance", 1e-6),
    (["--refine-tol", "1e-9"], "--refine-tolerance", "refine_tolerance", 1e-9),
    (["--full-optimizer-model"], "--optimizer-model full", "optimizer_model", "full"),
    (["--toml", "arm.toml"], "--params", "params", "arm.toml"),
])
def test_old_spellings_work_and_warn(old, new, dest, value):
    with pytest.warns(FutureWarning, match=f"{old[0]} is deprecated; use {new}"):
        args = cli.build_parser().parse_args(["optimize", "--goal", "1rad", *old])
    assert getattr(args, dest) == value


@pytest.mark.parametrize("argv", [
    ["--full-optimizer-model", "--optimizer-model", "rigid"],
    ["--rest-tolerance", "1e-7", "--rest-tol", "1e-6"],
    ["--toml", "a.toml", "--params", "b.toml"],
])
def test_contradicting_spellings_are_an_error(argv, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        with pytest.raises(SystemExit) as info:
            cli.build_parser().parse_args(["optimize", "--goal", "1rad", *argv])
    assert info.value.code == 2
    assert "contradict" in capsys.readouterr().err


def test_agreeing_spellings_are_not_a_contradiction():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", FutureWarning)
        args = cli.build_parser().parse_args(["optimize", "--goal", "1rad", "--full-optimizer-model",
                                              "--optimizer-model", "full"])
    assert args.optimizer_model == "full"


def test_params_file_excludes_the_preset_options(tiny_toml):
    with pytest.raises(SystemExit, match="--payload"):
        cli.main(["info", "--params", tiny_toml, "--payload"])
    with pytest.raises(SystemExit, match="--preset"):
        cli.main(["info", "--params", tiny_toml, "--preset", "paper"])


# ----------------------------------------------------------------------------
# angles
# ----------------------------------------------------------------------------
@pytest.mark.parametrize("text, value", [
    ("1.5708", 1.5708), ("1.5708rad", 1.5708), ("-0.5", -0.5), ("90deg", math.pi / 2), ("90 deg", math.pi / 2),
    ("-45DEG", -math.pi / 4), ("pi", math.pi), ("pi/2", math.pi / 2), ("-pi/4", -math.pi / 4),
    ("2pi/3", 2 * math.pi / 3), ("2*pi/3", 2 * math.pi / 3), ("3 * pi / 4 rad", 0.75 * math.pi),
    ("1e-3rad", 1e-3), ("360deg", 2 * math.pi), ("+0", 0.0), ("180/4deg", math.pi / 4),
])
def test_angles_with_units(text, value):
    with warnings.catch_warnings():
        warnings.simplefilter("error")                              # none of these is ambiguous
        assert parse_angle(text, "--goal") == pytest.approx(value, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("text", ["", "deg", "ninety", "90 degrees", "pi deg", "pi/0", "nan", "inf", "1e400",
                                  "--1", "1.5 rad rad", "2pipi", "pi*pi"])
def test_bad_angles_name_the_option(text):
    with pytest.raises(ValueError, match="--goal"):
        parse_angle(text, "--goal")


@pytest.mark.parametrize("text", ["90", "-7", "6.3"])
def test_a_bare_angle_above_two_pi_warns(text):
    with pytest.warns(UserWarning, match=rf"--goal {text} has no unit and was read as .* rad.*{text}deg"):
        value = parse_angle(text, "--goal")
    assert value == float(text)                                     # still radians, as documented


def test_the_command_prints_the_angle_warning(tiny_toml, tmp_path, capsys):
    rc = cli.main(["simulate", "--params", tiny_toml, "--theta", "90", "--duration", "0.01", "--quiet",
                   "--out", str(tmp_path)])
    assert rc == 0
    err = capsys.readouterr().err
    assert "flexmanip: warning: --theta 90 has no unit and was read as 90 rad" in err and "90deg" in err
    assert fm.SimulationResult.load(tmp_path / "result.npz")["theta1"][0] == pytest.approx(90.0)


def test_negative_angles_are_values_not_options():
    args = cli.build_parser().parse_args(["optimize", "--goal", "-pi/4", "-45deg", "--start", "-0.5", "-1rad"])
    assert args.goal == pytest.approx([-math.pi / 4, -math.pi / 4])
    assert args.start == pytest.approx([-0.5, -1.0])


# ----------------------------------------------------------------------------
# torque formulas
# ----------------------------------------------------------------------------
def test_a_formula_is_the_sine_it_writes():
    formula = torque_formula(["2*sin(4*pi*t)", "0.5 + sin(4*pi*t + pi/3)"], 2)
    sine = fm.Sine(amplitude=[2.0, 1.0], frequency=2.0, phase=[0.0, math.pi / 3], offset=[0.0, 0.5])
    t = np.linspace(0.0, 1.3, 27)
    np.testing.assert_allclose(formula.sample(t), sine.sample(t), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(formula(0.37), sine(0.37), rtol=1e-13, atol=1e-13)
    ts = ca.SX.sym("t")
    f = ca.Function("f", [ts], [formula.casadi_expr(ts)])
    np.testing.assert_allclose(np.asarray(f(0.37)).ravel(), sine(0.37), rtol=1e-13, atol=1e-13)


def test_formula_functions_and_broadcast():
    formula = torque_formula(["step(t - 0.1) * abs(-3) + exp(0) - sqrt(4)/2 + cos(0)*tanh(0) + 2**3 - 8"], 2)
    assert formula.nu == 2
    np.testing.assert_allclose(formula.sample([0.0, 0.1, 0.2]), [[0.0, 0.0], [3.0, 3.0], [3.0, 3.0]], atol=1e-15)
    ts = ca.SX.sym("t")
    f = ca.Function("f", [ts], [formula.casadi_expr(ts)])
    np.testing.assert_allclose(np.asarray(f(0.05)).ravel(), [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(np.asarray(f(0.15)).ravel(), [3.0, 3.0], atol=1e-15)


@pytest.mark.parametrize("text", ["__import__('os').system('true')", "open('x')", "t.real", "x + 1", "lambda: 1",
                                  "'a'", "sin(1, 2)", "sin(x=1)", "t if t else 1", "[1, 2]", "t % 2", "1/0",
                                  "9**9**9", "", "2 +", "True"])
def test_a_formula_runs_no_code(text):
    with pytest.raises(ValueError, match="torque formula"):
        torque_formula([text], 1)


def test_formula_count_and_type():
    with pytest.raises(ValueError, match="1 or 2 formulas"):
        torque_formula(["1", "2", "3"], 2)
    with pytest.raises(TypeError, match="formulas"):
        TorqueFormula("sin(t)")


# ----------------------------------------------------------------------------
# simulate
# ----------------------------------------------------------------------------
def test_simulate_writes_what_the_api_computes(tiny_arm, tiny_toml, tmp_path, capsys):
    out = tmp_path / "run"
    rc = cli.main(["simulate", "--params", tiny_toml, "--torque", "0.5*sin(10*pi*t)", "--theta", "30deg",
                   "--duration", "0.2", "--samples-per-second", "500", "--accuracy", "1e-8", "--out", str(out)])
    assert rc == 0
    text = capsys.readouterr().out
    lines = text.splitlines()
    assert lines[0].startswith("model: arm from") and "1 link" in lines[0]
    assert any(line.strip().startswith("t = 0.2 of 0.2 s") for line in lines)       # progress as it goes
    assert "wrote result.csv, result.npz, overview.png" in lines[-1]
    res = fm.SimulationResult.load(out / "result.npz")
    t = np.linspace(0.0, 0.2, 101)
    ref = fm.simulate(tiny_arm, t, fm.Sine([0.5], 5.0), x0=fm.rest_state(tiny_arm, [math.pi / 6]), accuracy=1e-8)
    np.testing.assert_array_equal(res.t, t)
    scale = np.abs(ref.x).max(axis=0) + 1e-12
    assert np.max(np.abs(res.x - ref.x) / scale) < 1e-5
    assert np.abs(res.tip_deflection).max() > 1e-5                 # the torque bends the link
    csv = fm.SimulationResult.load(out / "result.csv")
    np.testing.assert_allclose(csv.x, res.x, rtol=1e-9, atol=1e-12)
    assert (out / "overview.png").stat().st_size > 10_000


def test_simulate_equilibrium_start_under_gravity(tiny_arm, tmp_path, capsys):
    # hanging at rest in its static equilibrium, holding torque 0 (the link hangs straight down)
    p = dataclasses.replace(tiny_arm.params, gravity=9.81)
    toml = tmp_path / "hanging.toml"
    p.to_toml(toml)
    rc = cli.main(["simulate", "--params", str(toml), "--theta=-pi/2", "--initial", "equilibrium",
                   "--duration", "0.05", "--quiet", "--out", str(tmp_path / "run")])
    assert rc == 0
    res = fm.SimulationResult.load(tmp_path / "run" / "result.npz")
    assert np.abs(res.tip_deflection).max() < 1e-9 and np.ptp(res["theta1"]) < 1e-9


@pytest.mark.parametrize("extra, words", [
    (["--torque", "import os"], "--torque"),
    (["--torque", "1", "2"], "torque needs 1 formula, got 2"),
    (["--theta", "1", "2"], "--theta needs 1 angle (one per joint), got 2"),
])
def test_simulate_bad_input(tiny_toml, tmp_path, extra, words):
    with pytest.raises(SystemExit) as info:
        cli.main(["simulate", "--params", tiny_toml, "--duration", "0.01", "--out", str(tmp_path), *extra])
    assert words in str(info.value.code)


# ----------------------------------------------------------------------------
# optimize
# ----------------------------------------------------------------------------
def test_torque_csv_is_the_move_when_read_linearly(one_link_arm, one_link_move, tmp_path):
    sol = one_link_move
    path = tmp_path / "torque.csv"
    cli._write_torque_csv(str(path), sol, rates=False, samples_per_second=cli.TORQUE_CSV_RATE)
    assert path.read_text().splitlines()[0] == "t [s],tau1 [N m]"
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    assert data[0, 0] == 0.0 and data[-1, 0] == pytest.approx(sol.duration) and np.all(np.diff(data[:, 0]) > 0)
    assert np.abs(sol.t[:, None] - data[None, :, 0]).min(axis=1).max() < 1e-11     # the nodes are rows
    mid = 0.5 * (data[1:, 0] + data[:-1, 0])                           # between the rows: linear = the cubic
    linear = np.interp(mid, data[:, 0], data[:, 1])
    exact = sol.profile.sample(mid)[:, 0]
    assert np.abs(linear - exact).max() < 1e-4 * np.abs(sol.torque).max()
    # on the full model, the table read linearly is a rest-to-rest move too (the problem's own judge)
    prob = ocp.RestToRest(one_link_arm, [0.0], [1.0], sol.duration, torque_limit=20.0)
    table = fm.PiecewiseLinear(data[:, 0], data[:, 1:])
    start = fm.static_equilibrium(one_link_arm, [0.0]).x
    assert check_move(one_link_arm, prob.rest_measure, start, table, sol.duration).residual <= 1e-7

    cli._write_torque_csv(str(path), sol, rates=True, samples_per_second=cli.TORQUE_CSV_RATE)
    assert path.read_text().splitlines()[0] == "t [s],tau1 [N m],dtau1 [N m/s]"
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    cubic = fm.PiecewiseCubic(data[:, 0], data[:, 1:2], data[:, 2:3])
    np.testing.assert_allclose(cubic.sample(mid), sol.profile.sample(mid), rtol=1e-8, atol=1e-9)


def test_optimize_reports_each_stage(one_link_arm, tmp_path, capsys):
    toml = tmp_path / "arm.toml"
    one_link_arm.params.to_toml(toml)
    out = tmp_path / "out"
    rc = cli.main(["optimize", "--params", str(toml), "--goal", "1rad", "--duration", "0.5", "--torque-limit",
                   "20", "--settle", "0.2", "--no-baselines", "--out", str(out)])
    assert rc == 0
    lines = capsys.readouterr().out.splitlines()
    stages = ["arm from", "full model:", "solving: collocation", "optimiser model(s):", "solve: ipopt",
              "full-model check of the first move", "full model: ipopt", "optimised ", "unshaped ", "wrote "]
    found = [next((k for k, line in enumerate(lines) if line.split("] ", 1)[-1].startswith(s)), None)
             for s in stages]
    assert None not in found, dict(zip(stages, found))
    assert found == sorted(found)                                      # in the order they happen
    clock = [float(line[1:].split(" s]")[0]) for line in lines]
    assert clock == sorted(clock)
    assert (out / "torque.csv").read_text().splitlines()[0] == "t [s],tau1 [N m]"
    for name in ("report.txt", "optimize.png", "solution.png"):
        assert (out / name).stat().st_size > 0
    report = (out / "report.txt").read_text()
    assert "at rest at the goal" in report and "unshaped" in report


def test_info_says_which_boundary_condition_its_frequencies_have(tiny_toml, capsys):
    assert cli.main(["info", "--params", tiny_toml]) == 0
    out = capsys.readouterr().out
    assert "lowest natural frequencies, motor shafts free [Hz]" in out and "--lock-motors" in out
