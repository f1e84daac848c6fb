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
    with pytest.raises(ValueError, match="n_modes"):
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
    with pytest.raises(ValueError, match="amplitude"):
        fm.paper_cases(amplitude=True)


def test_sweep_keys_must_be_strings(params):
    with pytest.raises(TypeError, match="keys must be strings"):
        fm.sweep(params, grid={3: [1.0]}, n_workers=1, progress=False)
