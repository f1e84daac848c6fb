"""Torque profiles, prescribed motions and SimulationResult (columns, files)."""

from __future__ import annotations

import json
import math

import casadi as ca
import numpy as np
import pytest

import flexmanip as fm
from flexmanip.profiles import as_profile


def _expr(profile, times):
    ts = ca.SX.sym("t")
    f = ca.Function("f", [ts], [profile.casadi_expr(ts)])
    return np.array([np.asarray(f(tk)).ravel() for tk in times])


TIMES = [-0.3, 0.0, 0.1, 0.25, 0.5, 0.999, 1.0, 1.7, 2.0, 3.5]


def test_sine_matches_formula_in_both_forms():
    p = fm.Sine([2.0, 1.0], 2.0, phase=[0.0, 0.5], offset=[0.0, -0.2])
    ref = np.array([[2 * math.sin(4 * math.pi * t), -0.2 + math.sin(4 * math.pi * t + 0.5)] for t in TIMES])
    assert np.allclose([p(t) for t in TIMES], ref, atol=1e-14)
    assert np.allclose(_expr(p, TIMES), ref, atol=1e-14)


def test_step_constant_and_tables():
    step = fm.Step([1.0, 3.0], time=[0.5, 1.0], initial=-1.0)
    ref = np.array([[1.0 if t >= 0.5 else -1.0, 3.0 if t >= 1.0 else -1.0] for t in TIMES])
    assert np.array_equal(np.array([step(t) for t in TIMES]), ref)
    assert np.array_equal(_expr(step, TIMES), ref)
    c = fm.Constant([1.5, -2.0])
    assert np.array_equal(_expr(c, TIMES), np.tile([1.5, -2.0], (len(TIMES), 1)))

    times, vals = [0.0, 1.0, 2.0], [[1.0, 10.0], [2.0, 20.0], [4.0, 40.0]]
    pc = fm.PiecewiseConstant(times, vals)
    ref_pc = np.array([vals[max(0, int(np.searchsorted(times, t, side="right")) - 1)] for t in TIMES])
    assert np.array_equal(np.array([pc(t) for t in TIMES]), ref_pc)
    assert np.array_equal(_expr(pc, TIMES), ref_pc)
    pl = fm.PiecewiseLinear(times, vals)
    ref_pl = np.column_stack([np.interp(TIMES, times, np.array(vals)[:, j]) for j in range(2)])
    assert np.allclose(np.array([pl(t) for t in TIMES]), ref_pl, atol=1e-14)
    assert np.allclose(_expr(pl, TIMES), ref_pl, atol=1e-14)   # held outside [0, 2], no extrapolation


def test_as_profile_forms():
    t = np.linspace(0.0, 1.0, 5)
    arr = np.column_stack([t, -t])
    p = as_profile(arr, t, 2)
    assert isinstance(p, fm.PiecewiseConstant) and np.array_equal(p(0.3), [0.25, -0.25])
    p = as_profile(arr, t, 2, hold="linear")
    assert isinstance(p, fm.PiecewiseLinear) and np.allclose(p(0.3), [0.3, -0.3])
    p = as_profile(lambda s: [s**2, 1.0], t, 2)
    assert np.allclose(p(0.3), [0.0625, 1.0])      # sample-and-hold of the callable on the grid
    assert np.array_equal(as_profile(None, t, 2)(0.4), [0.0, 0.0])
    assert np.array_equal(as_profile(fm.Sine(1.0, 1.0), t, 3)(0.25), [1.0, 1.0, 1.0])
    assert np.array_equal(as_profile(2.0, t, 2)(0.4), [2.0, 2.0])


@pytest.mark.parametrize(
    "make, match",
    [
        (lambda: fm.Sine([1.0, 2.0], [1.0, 2.0, 3.0]), "same length"),
        (lambda: fm.Sine(1.0, -1.0), "frequency"),
        (lambda: fm.Sine(float("nan"), 1.0), "amplitude"),
        (lambda: fm.Step([[1.0]]), "value"),
        (lambda: fm.PiecewiseConstant([0.0, 0.0], [1.0, 2.0]), "times"),
        (lambda: fm.PiecewiseLinear([0.0, 1.0], [[1.0, 2.0]]), "values"),
        (lambda: as_profile(np.zeros((3, 2)), np.linspace(0, 1, 4), 2), r"\(len\(t\), nu\)"),
        (lambda: as_profile(lambda s: [1.0, 2.0, 3.0], [0.0, 1.0], 2), "shape"),
        (lambda: as_profile(fm.Sine([1.0, 2.0], 1.0), [0.0, 1.0], 3), "nu"),
        (lambda: as_profile(np.zeros((2, 2)), [0.0, 1.0], 2, hold="cubic"), "hold"),
        (lambda: fm.SmoothSpinUp(6.0, 0.0), "T_s"),
        (lambda: fm.QuinticMove([0.0, 1.0], [1.0, 2.0, 3.0], 1.0), "same length"),
        (lambda: fm.QuinticMove(0.0, 1.0, -1.0), "duration"),
    ],
)
def test_profile_validation(make, match):
    with pytest.raises(ValueError, match=match):
        make()


def test_smooth_spin_up_is_the_krb_profile():
    m = fm.SmoothSpinUp(6.0, 15.0)
    for t in [0.0, 3.0, 7.5, 14.0, 15.0, 20.0]:
        th, thd, thdd = m(t)
        if t < 15.0:
            rate = 6.0 / 15.0 * (t - 15.0 / (2 * math.pi) * math.sin(2 * math.pi * t / 15.0))
            acc = 6.0 / 15.0 * (1 - math.cos(2 * math.pi * t / 15.0))
        else:
            rate, acc = 6.0, 0.0
        assert thd[0] == pytest.approx(rate, abs=1e-12)
        assert thdd[0] == pytest.approx(acc, abs=1e-12)
    # the angle is the integral of the rate (trapezoid on a fine grid)
    ts = np.linspace(0.0, 20.0, 20001)
    angles, rates, _ = (np.asarray(v).ravel() for v in m.function().map(ts.size)(ts.reshape(1, -1)))
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (rates[1:] + rates[:-1]) * np.diff(ts))])
    assert np.allclose(angles, integral, atol=1e-5)
    assert angles[-1] == pytest.approx(6.0 * 15.0 / 2 + 6.0 * 5.0)     # Omega_s T_s / 2 + Omega_s (t - T_s)
    # before the spin-up starts the joint rests at theta0 (the KRB formulas are odd in t)
    th, thd, thdd = fm.SmoothSpinUp(6.0, 15.0, theta0=0.3)(-2.0)
    assert th[0] == 0.3 and thd[0] == 0.0 and thdd[0] == 0.0


def test_quintic_move_rest_to_rest():
    m = fm.QuinticMove([0.0, 1.0], [1.0, -1.0], 2.0, t0=0.5)
    th, thd, thdd = m(0.5)
    assert np.allclose(th, [0.0, 1.0]) and np.allclose(thd, 0) and np.allclose(thdd, 0)
    th, thd, thdd = m(2.5)
    assert np.allclose(th, [1.0, -1.0]) and np.allclose(thd, 0) and np.allclose(thdd, 0, atol=1e-12)
    th, thd, _ = m(1.5)                       # midpoint: half way, peak rate 15/8 * delta / T
    assert np.allclose(th, [0.5, 0.0]) and np.allclose(thd, [15 / 16, -15 / 8])
    # finite differences of the angle give the rate and acceleration
    h = 1e-5
    for t in [0.8, 1.3, 2.1]:
        assert np.allclose((m(t + h)[0] - m(t - h)[0]) / (2 * h), m(t)[1], atol=1e-8)
        assert np.allclose((m(t + h)[1] - m(t - h)[1]) / (2 * h), m(t)[2], atol=1e-6)


# --------------------------------------------------------------------------
# SimulationResult
# --------------------------------------------------------------------------
@pytest.fixture(scope="module")
def small_result():
    link = fm.LinkParams(0.6, 1.0, 50.0, n_elements=2, hub_radius=0.02, hub_inertia=1e-3)
    p = fm.ManipulatorParams((link,), (fm.JointParams(stiffness=500.0, shaft_inertia=2e-3),), gravity=9.81)
    model = fm.FlexibleManipulator(p)
    t = np.linspace(0.0, 0.05, 11)
    return fm.simulate(model, t, fm.Sine(0.5, 5.0), x0=model.rest_state([0.3]), rtol=1e-6)


def test_result_columns_and_derived(small_result):
    r = small_result
    model = r.model
    assert r.success and r.status == "success"
    assert r.x.shape == (11, model.nx) and r.u.shape == (11, 1)
    assert np.array_equal(r["theta1"], r.x[:, model.index("theta1")])
    assert np.array_equal(r["w1_2_dot"], r.x[:, model.index("w1_2_dot")])
    assert np.array_equal(r["tau1"], r.u[:, 0]) and np.array_equal(r["t"], r.t)
    assert np.array_equal(r.q, r.x[:, : model.nq]) and np.array_equal(r.qdot, r.x[:, model.nq:])
    with pytest.raises(KeyError, match="theta9"):
        r["theta9"]
    k = 7
    assert np.allclose(r.tip_deflection[k], np.asarray(model.tip_deflection(r.x[k])).ravel())
    assert np.allclose(r.end_effector[k], np.asarray(model.end_effector(r.x[k])).ravel())
    assert np.allclose(r.hub_angles[k], np.asarray(model.hub_angles(r.x[k])).ravel())
    assert r.energy[k] == pytest.approx(float(model.energy(r.x[k])))
    assert r.tip_deflection.shape == (11, 1) and r.end_effector.shape == (11, 2) and r.energy.shape == (11,)
    assert np.allclose(r.u[:, 0], 0.5 * np.sin(10 * np.pi * r.t))


def test_npz_round_trip_is_exact(small_result, tmp_path):
    r = small_result
    r.metadata["note"] = "round trip ∂"
    r.stats["custom"] = [1, 2.5, None]
    path = r.save(tmp_path / "run.npz")
    s = fm.SimulationResult.load(path)
    for name in ("t", "x", "u"):
        assert np.array_equal(getattr(s, name), getattr(r, name))
    assert s.state_names == r.state_names
    assert s.params == r.params
    assert (s.success, s.status, s.message) == (r.success, r.status, r.message)
    assert s.metadata == json.loads(json.dumps(r.metadata))
    assert s.stats == json.loads(json.dumps(r.stats))
    assert s == r and not (s != r)
    # the loaded result rebuilds its model from the stored parameters
    assert np.array_equal(s.tip_deflection, r.tip_deflection)


def test_npz_round_trip_rigid_joint_params(tmp_path):
    p = fm.ManipulatorParams.paper(payload=True).with_joints(stiffness=math.inf)
    r = fm.SimulationResult(np.array([0.0, 1.0]), np.zeros((2, 2)), np.zeros((2, 2)), ["a", "b"], params=p,
                            success=False, status="blow_up", message="x")
    s = fm.SimulationResult.load(r.save(tmp_path / "r.npz"))
    assert s.params == p and s.status == "blow_up" and not s.success


def test_csv_header_and_values(small_result, tmp_path):
    r = small_result
    path = r.save(tmp_path / "run.csv")
    lines = path.read_text().splitlines()
    assert lines[0].startswith("#")
    assert lines[1].split(",") == ["t"] + r.state_names + ["tau1"]
    data = np.loadtxt(path, delimiter=",", skiprows=2)
    assert data.shape == (11, 1 + r.x.shape[1] + 1)
    assert np.array_equal(data[:, 0], r.t) and np.array_equal(data[:, 1:-1], r.x)
    s = fm.SimulationResult.load(path)
    assert s.state_names == r.state_names and np.array_equal(s.x, r.x) and np.array_equal(s.u, r.u)


def test_save_rejects_unknown_suffix(small_result, tmp_path):
    with pytest.raises(ValueError, match="path"):
        small_result.save(tmp_path / "run.mat")


def test_profiles_compare_and_hash_by_value():
    a, b, c = fm.Sine([1.0, 2.0], 1.0), fm.Sine([1.0, 2.0], 1.0), fm.Sine([1.0, 2.5], 1.0)
    assert a == b and a != c and hash(a) == hash(b) and len({a, b, c}) == 2
    assert fm.PiecewiseConstant([0, 1], [1, 2]) == fm.PiecewiseConstant([0.0, 1.0], [[1.0], [2.0]])
    assert fm.PiecewiseConstant([0, 1], [1, 2]) != fm.PiecewiseLinear([0, 1], [1, 2])
    assert fm.Step(1.0, 0.5) != fm.Step(1.0, 0.6)


def test_plot_panels_labels_and_units(small_result):
    plt = pytest.importorskip("matplotlib.pyplot")
    r = small_result
    try:
        axes = r.plot()
        assert [a.get_ylabel() for a in axes] == ["torque [N m]", "shaft angle [deg]", "tip deflection [mm]"]
        assert axes[-1].get_xlabel() == "t [s]"
        torque, angle, tip = (a.lines[0] for a in axes)
        np.testing.assert_array_equal(torque.get_ydata(), r.u[:, 0])
        np.testing.assert_allclose(angle.get_ydata(), np.degrees(r["theta1"]))      # the unit on the label
        np.testing.assert_allclose(tip.get_ydata(), 1e3 * r.tip_deflection[:, 0])
        ax = r.plot("angle", ax=plt.figure().subplots())
        assert ax.get_ylabel() == "shaft angle [deg]"
        with pytest.raises(ValueError, match="quantities"):
            r.plot(["torque", "speed"])
        with pytest.raises(TypeError, match="quantities"):
            r.plot(3)
        bare = fm.SimulationResult(r.t, r.x, r.u, r.state_names)          # no model: no tip deflections
        assert bare.plot(["torque", "angle"]).size == 2
        with pytest.raises(ValueError, match="model"):
            bare.plot()
    finally:
        plt.close("all")


class _OnlyCall(fm.profiles.TorqueProfile):
    """A user's profile class with ``__call__`` only (no ``casadi_expr``)."""

    nu = 1

    def __call__(self, t: float) -> np.ndarray:
        return np.array([np.sin(3.0 * t)])


def test_a_profile_class_without_an_expression_is_sampled_like_a_callable():
    """Documented: a profile class without casadi_expr is a callable, evaluated on t and held; the default
    integrator runs it (it raised NotImplementedError from inside Radau's input table)."""
    t = np.linspace(0.0, 1.0, 11)
    prof = fm.as_profile(_OnlyCall(), t, 1)
    same = fm.as_profile(lambda tk: np.sin(3.0 * tk), t, 1)
    assert type(prof) is type(same)
    for tk in np.linspace(0.0, 1.0, 37):
        np.testing.assert_allclose(prof(tk), same(tk))
    model = fm.FlexibleManipulator(fm.ManipulatorParams.paper())
    res = fm.simulate(model, np.linspace(0.0, 0.05, 6), _TwoJoints())
    assert res.success, res.message


class _TwoJoints(_OnlyCall):
    nu = 2

    def __call__(self, t: float) -> np.ndarray:
        return np.array([np.sin(3.0 * t), 0.0])


@pytest.mark.parametrize("make, name", [(_TwoJoints, "_TwoJoints"), (lambda: (lambda t: np.zeros(2)), "function")],
                         ids=["class without casadi_expr", "plain callable"])
def test_the_judge_refuses_a_profile_it_cannot_integrate_exactly(make, name):
    """The judge needs the torque exactly (it holds it after the move and tabulates it): a class without
    casadi_expr, or a plain callable, gets a TypeError naming the argument and the two ways out."""
    import ocp

    model = fm.FlexibleManipulator(fm.ManipulatorParams.paper())
    with pytest.raises(TypeError, match=rf"profile: {name} has no casadi_expr.*PiecewiseLinear"):
        ocp.residual_vibration(model, make(), 0.1, 0.1)


def test_has_expression():
    assert all(fm.profiles.has_expression(p) for p in (fm.Sine(1.0, 1.0), fm.Step(1.0), fm.Constant(0.0)))
    assert not fm.profiles.has_expression(_TwoJoints()) and not fm.profiles.has_expression(np.sin)
