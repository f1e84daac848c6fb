"""simulate(): integrators, conservation laws, failure paths, input validation.

Small models (one link, two elements) and short horizons keep this file cheap.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import flexmanip as fm


def _model(gravity=9.81, **link_kw):
    link = fm.LinkParams(0.8, 1.2, 40.0, n_elements=2, hub_radius=0.05, hub_inertia=2e-3, **link_kw)
    joint = fm.JointParams(shaft_inertia=5e-3)
    return fm.FlexibleManipulator(fm.ManipulatorParams((link,), (joint,), gravity=gravity))


@pytest.fixture(scope="module")
def model():
    return _model()


@pytest.fixture(scope="module")
def x0(model):
    x = model.rest_state([0.4])
    x[model.nq + model.index("theta1")] = 2.0          # spinning at 2 rad/s
    return x


TORQUE = fm.Sine(0.3, 3.0, offset=0.1)


@pytest.fixture(scope="module")
def reference(model, x0):
    """A tight-tolerance run on a fine grid (the convergence reference)."""
    t = np.linspace(0.0, 0.2, 2001)
    return fm.simulate(model, t, TORQUE, x0=x0, rtol=1e-10, atol=1e-12)


def test_energy_conserved_without_torque_and_damping(model, x0):
    t = np.linspace(0.0, 0.5, 101)
    r = fm.simulate(model, t, None, x0=x0, rtol=1e-9, atol=1e-11)
    assert r.success, r.message
    E = r.energy
    assert abs(E[0]) > 1.0
    assert np.max(np.abs(E - E[0])) < 1e-7 * abs(E[0])
    # it did move: the link turned and bent
    assert abs(r["theta1"][-1] - r["theta1"][0]) > 0.5
    assert np.max(np.abs(r.tip_deflection)) > 1e-4


def test_energy_change_equals_work_of_the_torque(reference):
    r = reference
    assert r.success, r.message
    power = r.u[:, 0] * r["theta1_dot"]                # tau acts on theta1
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(r.t))])
    assert np.max(np.abs(work)) > 0.02
    # trapezoid error on the 1e-4 s grid and the rtol 1e-10 integration error are both far below this
    assert np.max(np.abs(r.energy - r.energy[0] - work)) < 1e-6 * np.max(np.abs(work))


def test_damping_dissipates_the_energy_at_the_rate_of_the_damping_forces(x0):
    damped = _model(rayleigh_mass=2.0, rayleigh_stiffness=1e-3)
    free = _model()
    t = np.linspace(0.0, 0.2, 2001)
    r = fm.simulate(damped, t, None, x0=x0, rtol=1e-10, atol=1e-12)
    assert r.success, r.message
    # power of the damping forces: force of the damped model minus that of the undamped one
    zero = np.zeros(1)
    p_damp = np.array([np.dot(np.asarray(damped.force(x, zero)).ravel() - np.asarray(free.force(x, zero)).ravel(),
                              x[damped.nq:]) for x in r.x])
    assert np.all(p_damp <= 1e-12)
    dissipated = np.concatenate([[0.0], np.cumsum(0.5 * (p_damp[1:] + p_damp[:-1]) * np.diff(t))])
    E = r.energy
    assert E[-1] < E[0] - 1e-4                            # it does lose energy
    assert np.all(np.diff(E) < 1e-9)                     # monotonically (up to integration error)
    assert np.max(np.abs(E - E[0] - dissipated)) < 1e-3 * abs(dissipated[-1])


@pytest.mark.parametrize("integrator", ["cvodes", "idas"])
def test_converges_as_the_tolerance_tightens(model, x0, reference, integrator):
    t = reference.t[::20]
    ref = reference.x[::20]
    errors = []
    for rtol in (1e-5, 1e-7, 1e-9):
        r = fm.simulate(model, t, TORQUE, x0=x0, integrator=integrator, rtol=rtol, atol=rtol * 1e-2)
        assert r.success, r.message
        errors.append(np.max(np.abs(r.x - ref)))
    # each factor 100 in tolerance buys at least a factor 10 in accuracy
    assert errors[1] < errors[0] / 10 and errors[2] < errors[1] / 10, errors
    assert errors[2] < 1e-5, errors


def test_cvodes_and_idas_agree_to_the_tolerance(model, x0, reference):
    t = reference.t[::20]
    rc = fm.simulate(model, t, TORQUE, x0=x0, integrator="cvodes", rtol=1e-8, atol=1e-10)
    ri = fm.simulate(model, t, TORQUE, x0=x0, integrator="idas", rtol=1e-8, atol=1e-10)
    assert rc.success and ri.success
    err_c = np.max(np.abs(rc.x - reference.x[::20]))
    diff = np.max(np.abs(rc.x - ri.x))
    assert diff < 1e-4
    assert np.max(np.abs(rc["theta1"] - ri["theta1"])) < 1e-6
    # IDAS differs from CVODES by no more than both differ from the reference (same order)
    assert diff < 100 * max(err_c, 1e-9)


def test_torque_array_piecewise_constant_and_linear_match_the_profile(model, x0):
    """A torque array on a fine grid approaches the exact profile (hold error O(h) / O(h^2))."""
    t = np.linspace(0.0, 0.1, 201)
    exact = fm.simulate(model, t, TORQUE, x0=x0, rtol=1e-9, atol=1e-11)
    samples = TORQUE.sample(t)
    const = fm.simulate(model, t, samples, x0=x0, rtol=1e-9, atol=1e-11)
    lin = fm.simulate(model, t, samples, x0=x0, rtol=1e-9, atol=1e-11, hold="linear")
    assert const.metadata["torque_input"] == "control" and lin.metadata["torque_input"] == "control"
    assert const.metadata["restart_each_interval"] and lin.metadata["restart_each_interval"]
    e_const = np.max(np.abs(const["theta1"] - exact["theta1"]))
    e_lin = np.max(np.abs(lin["theta1"] - exact["theta1"]))
    # zero-order hold lags by half a sample: theta error ~ (h/2) * int |dtau/dt| / J
    assert 1e-7 < e_const < 1e-3
    assert e_lin < e_const / 10
    assert np.array_equal(const.u, samples)


def test_equilibrium_initial_state_stays_at_rest_with_holding_torque(model):
    theta = [0.3]
    eq = fm.static_equilibrium(model, theta)
    x_eq = fm.equilibrium_state(model, theta)
    assert np.allclose(x_eq, eq.x)
    t = np.linspace(0.0, 0.2, 21)
    r = fm.simulate(model, t, fm.Constant(eq.u), x0=x_eq, rtol=1e-9, atol=1e-11)
    assert r.success
    assert np.max(np.abs(r.x - eq.x)) < 1e-8
    # and from rest with zero deflection it sags and swings instead
    r2 = fm.simulate(model, t, fm.Constant(eq.u), x0=fm.rest_state(model, theta))
    assert np.max(np.abs(r2.x - eq.x)) > 1e-4


# --------------------------------------------------------------------------
# failure paths: the prefix is kept
# --------------------------------------------------------------------------
def test_nan_in_the_torque_array_returns_the_prefix(model):
    t = np.linspace(0.0, 0.2, 101)
    torque = np.full((101, 1), 0.2)
    torque[60:] = np.nan
    r = fm.simulate(model, t, torque)
    full = fm.simulate(model, t[:61], np.full((61, 1), 0.2))
    assert not r.success and r.status == "nan_input"
    assert "t = 0.12" in r.message and "not finite" in r.message
    assert np.array_equal(r.t, t[:61])                   # the state at t[60] is reached with finite torque
    assert np.allclose(r.x, full.x, atol=1e-9)


def test_nan_from_a_callable_returns_the_prefix(model):
    t = np.linspace(0.0, 0.2, 101)
    r = fm.simulate(model, t, lambda s: [math.nan if s > 0.1 else 0.3], integrator="idas")
    assert r.status == "nan_input" and not r.success
    assert r.t[-1] == pytest.approx(0.102) and np.all(np.isfinite(r.x))


def test_too_many_steps_returns_the_prefix_with_the_time():
    model = _model(gravity=0.0)
    t = np.linspace(0.0, 0.2, 101)
    r = fm.simulate(model, t, fm.Step(0.2, 0.1), integrator="cvodes", max_num_steps=20)   # quiet until 0.1 s
    assert not r.success and r.status == "step_failure"
    assert "max_num_steps = 20" in r.message
    assert r.t[-1] == pytest.approx(0.1)
    t_fail = float(r.message.split("failed at t = ")[1].split(" s")[0])
    assert 0.1 <= t_fail <= 0.102
    assert np.allclose(r.x, model.rest_state(), atol=1e-12)      # nothing moved before the step


def test_blow_up_detection_keeps_the_part_below_the_bound():
    model = _model(gravity=0.0)
    t = np.linspace(0.0, 0.1, 51)
    torque = fm.Constant(0.5)
    free = fm.simulate(model, t, torque, rtol=1e-8, atol=1e-10)
    w_idx = [model.index("w1_1"), model.index("w1_2")]
    w = np.max(np.abs(free.x[:, w_idx]), axis=1)
    limit = 0.5 * np.max(w)                               # deflection ratio bound in link lengths
    r = fm.simulate(model, t, torque, rtol=1e-8, atol=1e-10, max_deflection=limit / 0.8)
    first_bad = int(np.argmax(w > limit))
    assert r.status == "blow_up" and not r.success
    assert r.t.size == first_bad and np.allclose(r.x, free.x[:first_bad], atol=1e-9)
    assert f"t = {t[first_bad]:.6g}" in r.message
    r = fm.simulate(model, t, torque, max_state=1e-3)     # bound on every state (here the rates)
    assert r.status == "blow_up" and "max_state" in r.message


def test_integration_is_chunked_with_progress(model, x0):
    t = np.linspace(0.0, 0.2, 201)
    seen = []
    r = fm.simulate(model, t, TORQUE, x0=x0, chunks=4, progress=lambda a, b: seen.append((a, b)))
    one = fm.simulate(model, t, TORQUE, x0=x0, chunks=1)
    assert r.stats["n_chunks"] == 4 and len(seen) == 4 and seen[-1] == (0.2, 0.2)
    assert np.max(np.abs(r.x - one.x)) < 1e-4             # restarts do not change the answer beyond tolerance


# --------------------------------------------------------------------------
# input validation
# --------------------------------------------------------------------------
@pytest.mark.parametrize(
    "kwargs, error, match",
    [
        ({"t": [0.0]}, ValueError, "t must"),
        ({"t": [0.0, 0.1, 0.1]}, ValueError, "strictly increasing"),
        ({"t": [[0.0, 0.1]]}, ValueError, "1-D"),
        ({"t": [0.0, math.nan]}, ValueError, "finite"),
        ({"x0": np.zeros(3)}, ValueError, "x0"),
        ({"x0": np.full(10, math.nan)}, ValueError, "x0"),
        ({"torque": np.zeros((5, 1))}, ValueError, "torque"),
        ({"torque": fm.Sine([1.0, 1.0], 1.0)}, ValueError, "torque"),
        ({"rtol": 0.0}, ValueError, "rtol"),
        ({"atol": -1.0}, ValueError, "atol"),
        ({"max_step": 0.0}, ValueError, "max_step"),
        ({"max_num_steps": 0}, ValueError, "max_num_steps"),
        ({"integrator": "rk45"}, ValueError, "integrator"),
        ({"hold": "cubic"}, ValueError, "hold"),
        ({"chunks": 0}, ValueError, "chunks"),
        ({"max_deflection": -1.0}, ValueError, "max_deflection"),
    ],
)
def test_bad_input(model, kwargs, error, match):
    args = {"t": np.linspace(0.0, 0.01, 3), "torque": None}
    args.update(kwargs)
    with pytest.raises(error, match=match):
        fm.simulate(model, **args)


def test_bad_model_and_motion():
    with pytest.raises(TypeError, match="model"):
        fm.simulate("arm", [0.0, 1.0])
    model = _model()
    with pytest.raises(ValueError, match="nu"):
        fm.simulate_motion(model, [0.0, 1.0], fm.QuinticMove([0.0, 0.0], [1.0, 1.0], 1.0))
    with pytest.raises(TypeError, match="motion"):
        fm.simulate_motion(model, [0.0, 1.0], 3.0)
    with pytest.raises(ValueError, match="theta_dot"):
        fm.simulate_motion(model, [0.0, 1.0], lambda t: ([0.0], [0.0, 1.0], [0.0]))


def test_time_origin_of_the_torque(model, x0):
    """Starting at t = 1 s with sin(2 pi f t) equals starting at 0 with the phase 2 pi f."""
    t = np.linspace(0.0, 0.05, 26)
    late = fm.simulate(model, 1.0 + t, fm.Sine(0.3, 3.0), x0=x0, rtol=1e-9, atol=1e-11)
    early = fm.simulate(model, t, fm.Sine(0.3, 3.0, phase=2 * np.pi * 3.0), x0=x0, rtol=1e-9, atol=1e-11)
    assert np.allclose(late.t, 1.0 + t) and np.allclose(late.u, early.u)
    assert np.max(np.abs(late.x - early.x)) < 1e-7


def test_non_uniform_grid_and_unknown_option(model, x0):
    t = np.concatenate([np.linspace(0.0, 0.02, 5), np.linspace(0.03, 0.05, 3)])
    r = fm.simulate(model, t, TORQUE.sample(t), x0=x0, rtol=1e-9, atol=1e-11)
    assert r.success and not r.metadata["restart_each_interval"]
    ref = fm.simulate(model, t, fm.PiecewiseConstant(t, TORQUE.sample(t)), x0=x0, rtol=1e-9, atol=1e-11,
                      chunks=1)
    assert np.max(np.abs(r.x - ref.x)) < 1e-5
    with pytest.raises(ValueError, match="options"):
        fm.simulate(model, t, None, x0=x0, not_an_option=3)


def test_simulate_motion_idas_agrees_and_nan_motion_keeps_prefix():
    model = _model(gravity=9.81)
    motion = fm.QuinticMove(0.0, 0.8, 0.2)
    t = np.linspace(0.0, 0.25, 51)
    rc = fm.simulate_motion(model, t, motion, rtol=1e-8, atol=1e-10)
    ri = fm.simulate_motion(model, t, motion, integrator="idas", rtol=1e-8, atol=1e-10)
    assert rc.success and ri.success
    # global errors at rtol 1e-8 (vs an rtol 1e-12 run): cvodes 4e-4, idas 1.5e-4 in elastic rates of ~20
    assert np.max(np.abs(rc.x - ri.x)) < 5e-5 * np.max(np.abs(rc.x))
    assert np.max(np.abs(rc["theta1"] - ri["theta1"])) == 0.0          # prescribed
    assert np.max(np.abs(rc.u - ri.u)) < 1e-4 * np.max(np.abs(rc.u))

    def broken(s):
        th, thd, thdd = (v.copy() for v in motion(s))
        if s > 0.1:
            thdd[0] = math.nan
        return th, thd, thdd

    r = fm.simulate_motion(model, t, broken, rtol=1e-8, atol=1e-10)
    assert r.status == "nan_input" and not r.success and "t = 0.105" in r.message
    # the sampled motion (quintic Hermite between samples) reproduces the quintic move exactly
    # (to well within the global error of both runs, 4e-4 in the elastic rates against rtol 1e-12)
    assert r.t[-1] == pytest.approx(0.1) and np.allclose(r.x, rc.x[: r.t.size], atol=1e-4, rtol=0)


@pytest.mark.parametrize("hold", ["constant", "linear"])
def test_linear_and_constant_hold_on_a_non_uniform_grid_match_the_expression_form(model, x0, hold):
    """The control-input path (one call, non-uniform grid) equals the profile as a CasADi expression."""
    t = np.concatenate([np.linspace(0.0, 0.02, 5), np.linspace(0.03, 0.06, 4)])
    vals = TORQUE.sample(t)
    ctrl = fm.simulate(model, t, vals, x0=x0, rtol=1e-10, atol=1e-12, hold=hold)
    cls = fm.PiecewiseLinear if hold == "linear" else fm.PiecewiseConstant
    fine = np.linspace(0.0, 0.06, 601)       # the same profile, evaluated as an expression on a finer grid
    expr = fm.simulate(model, fine, cls(t, vals), x0=x0, rtol=1e-10, atol=1e-12)
    assert ctrl.metadata["torque_input"] == "control" and expr.metadata["torque_input"] == "expression"
    idx = np.searchsorted(fine, t - 1e-12)
    assert np.max(np.abs(ctrl["theta1"] - expr["theta1"][idx])) < 1e-7


def test_nan_knot_of_a_linear_torque_keeps_the_prefix(model):
    t = np.linspace(0.0, 0.1, 51)
    vals = np.full((51, 1), 0.2)
    vals[30] = np.nan
    r = fm.simulate(model, t, vals, hold="linear")
    assert r.status == "nan_input" and r.t[-1] == pytest.approx(t[29])
    ref = fm.simulate(model, t[:30], np.full((30, 1), 0.2))
    assert np.allclose(r.x, ref.x, atol=1e-6)


def test_failure_on_a_non_uniform_grid_keeps_the_prefix():
    model = _model(gravity=0.0)
    t = np.unique(np.concatenate([np.linspace(0.0, 0.1, 11), np.geomspace(0.1001, 0.2, 17)]))
    r = fm.simulate(model, t, fm.Step(0.2, 0.1), integrator="cvodes", max_num_steps=20)
    assert r.status == "step_failure" and "max_num_steps = 20" in r.message
    # the failing interval is found by bisection (restarts near the step may also run out of steps)
    assert 0.05 < r.t[-1] <= 0.1 + 1e-12 and np.allclose(r.x, 0.0, atol=1e-12)
    t_fail = float(r.message.split("failed at t = ")[1].split(" s")[0])
    nxt = t[np.searchsorted(t, r.t[-1]) + 1]
    assert r.t[-1] <= t_fail <= nxt


def test_unknown_option_on_the_restart_path(model):
    t = np.linspace(0.0, 0.01, 6)
    with pytest.raises(ValueError, match="options"):
        fm.simulate(model, t, np.zeros((6, 1)), bogus_option=1)


def test_power_balance_of_the_two_link_paper_arm_with_relative_joint_angles():
    """E(t) - E(0) = int sum_i tau_i theta_i_dot: tau_2 works on the relative angle theta_2.

    Paper arm with payload, flexible joints, one element per link, gravity, both torques active.
    """
    p = fm.ManipulatorParams.paper(payload=True, n_elements=1)
    model = fm.FlexibleManipulator(p, compile=False)
    x0 = fm.static_equilibrium(model, [-math.pi / 2, 0.3]).x
    t = np.linspace(0.0, 0.05, 2001)
    torque = fm.Sine([2.0, -1.5], [2.0, 3.0], phase=[0.3, 0.0], offset=[0.5, 0.2])
    r = fm.simulate(model, t, torque, x0=x0, rtol=1e-10, atol=1e-12)
    assert r.success, r.message
    rates = np.column_stack([r["theta1_dot"], r["theta2_dot"]])
    power = np.sum(r.u * rates, axis=1)
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(t))])
    assert np.max(np.abs(work)) > 0.05
    # the trapezoid rule limits this (error / 4 when the grid is halved): 1e-7 J here
    assert np.max(np.abs(r.energy - r.energy[0] - work)) < 5e-6 * np.max(np.abs(work))
    # tau_2 acting on the absolute angle of link 2 would be off by 0.016 J
    wrong = power + r.u[:, 1] * r["theta1_dot"]
    w2 = np.concatenate([[0.0], np.cumsum(0.5 * (wrong[1:] + wrong[:-1]) * np.diff(t))])
    assert np.max(np.abs(r.energy - r.energy[0] - w2)) > 1e-3


@pytest.mark.parametrize("integrator", ["cvodes", "idas"])
def test_rigid_pendulum_period_matches_the_elliptic_integral(integrator):
    """A rigid link swinging under gravity: T = 4 sqrt(I / (m g l_c)) K(sin(theta0 / 2))."""
    from scipy.special import ellipk

    L, rho, J_h = 0.7, 2.0, 3e-3
    link = fm.LinkParams(L, rho, 1.0, n_elements=0, hub_inertia=J_h)
    model = fm.FlexibleManipulator(fm.ManipulatorParams((link,), (fm.JointParams(),), gravity=9.81))
    amp = 1.0                                              # rad from the hanging position
    x0 = model.rest_state([-math.pi / 2 + amp])
    m, l_c, inertia = rho * L, L / 2, rho * L**3 / 3 + J_h
    period = 4 * math.sqrt(inertia / (m * 9.81 * l_c)) * ellipk(math.sin(amp / 2) ** 2)
    t = np.linspace(0.0, 2.2 * period, 2201)
    r = fm.simulate(model, t, None, x0=x0, integrator=integrator, rtol=1e-10, atol=1e-12)
    assert r.success
    s = r["theta1"] + math.pi / 2
    up = np.where((s[:-1] < 0) & (s[1:] >= 0))[0]          # upward zero crossings, linearly interpolated
    crossings = t[up] - s[up] * (t[up + 1] - t[up]) / (s[up + 1] - s[up])
    assert crossings.size == 2
    assert crossings[1] - crossings[0] == pytest.approx(period, rel=1e-5)
    assert np.max(np.abs(s)) == pytest.approx(amp, abs=1e-6)


def test_step_size_collapse_returns_the_prefix():
    """With a minimum step the error test cannot follow the torque jump at 0.1 s: CV_ERR_FAILURE."""
    model = _model(gravity=0.0)
    t = np.linspace(0.0, 0.2, 101)
    r = fm.simulate(model, t, fm.Step(0.5, 0.1), integrator="cvodes", min_step_size=1e-3)
    assert r.status == "step_failure" and not r.success
    assert "step-size collapse" in r.message and "t = 0.1" in r.message
    assert r.t[-1] == pytest.approx(0.1) and np.allclose(r.x, 0.0, atol=1e-12)
