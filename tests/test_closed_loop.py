"""Closed loop: feedback laws in the simulator (fm.simulate_closed_loop) and the joint servo (ocp.servo).

References that are not the simulator itself:

* a PD law on a rigid one-link arm (``J theta'' = u``) gives the closed-form
  damped oscillator;
* the same law sampled with a zero-order hold gives the exact discrete-time
  recursion ``x_{k+1} = A_d x_k + B_d u_k`` (``A_d = [[1, T], [0, 1]]``,
  ``B_d = [T^2 / 2J, T / J]``);
* a sample-and-hold error shrinks like the period (first order).
"""

import dataclasses
import math

import casadi as ca
import numpy as np
import pytest
import scipy.linalg

import flexmanip as fm
import ocp

KP, KD, R = 20.0, 1.0, 0.3


@pytest.fixture(scope="module")
def rigid_arm():
    """One rigid link with the paper payload, horizontal: J theta'' = u."""
    p = fm.ManipulatorParams.paper(payload=True)
    p = dataclasses.replace(p, links=p.links[:1], joints=p.joints[:1], gravity=0.0)
    return fm.FlexibleManipulator(p.with_joints(stiffness=math.inf).with_links(n_elements=0))


@pytest.fixture(scope="module")
def inertia(rigid_arm):
    return float(np.asarray(rigid_arm.mass_matrix([0.0]))[0, 0])


def pd_law():
    y, t = ca.SX.sym("y", 2), ca.SX.sym("t")
    return ca.Function("k", [y, t], [KP * (R - y[0]) - KD * y[1]])


def pd_python(y, t):
    return [KP * (R - y[0]) - KD * y[1]]


# --------------------------------------------------------------------------
# controllers in the simulator
# --------------------------------------------------------------------------
def test_casadi_pd_law_gives_the_damped_oscillator(rigid_arm, inertia):
    t = np.linspace(0.0, 2.0, 201)
    res = fm.simulate_closed_loop(rigid_arm, t, pd_law(), rtol=1e-10, atol=1e-12)
    assert res.success, res.message
    wn = math.sqrt(KP / inertia)
    z = KD / (2 * math.sqrt(KP * inertia))
    wd = wn * math.sqrt(1 - z * z)
    ref = R * (1 - np.exp(-z * wn * t) * (np.cos(wd * t) + z * wn / wd * np.sin(wd * t)))
    assert np.abs(res["theta1"] - ref).max() < 1e-7
    # res.u is the applied torque k(y, t)
    np.testing.assert_allclose(res.u[:, 0], KP * (R - res["theta1"]) - KD * res["theta1_dot"], atol=1e-12)
    assert res.metadata["mode"] == "continuous" and res.metadata["controller"] == "casadi"


@pytest.mark.parametrize("law", ["python", "casadi"])
def test_sample_and_hold_is_the_exact_zoh_recursion(rigid_arm, inertia, law):
    rate = 25.0
    T = 1.0 / rate
    t = np.linspace(0.0, 1.0, 51)                         # output every second sample... and in between
    res = fm.simulate_closed_loop(rigid_arm, t, pd_python if law == "python" else pd_law(), rate=rate,
                                  rtol=1e-11, atol=1e-13)
    assert res.success, res.message
    Ad = np.array([[1.0, T], [0.0, 1.0]])
    Bd = np.array([T**2 / (2 * inertia), T / inertia])
    x = np.zeros(2)
    ref = [x]
    for _ in range(25):
        u = KP * (R - x[0]) - KD * x[1]
        x = Ad @ x + Bd * u
        ref.append(x)
    ref = np.array(ref)
    np.testing.assert_allclose(res.x[::2], ref, atol=1e-9)
    assert res.stats["n_samples"] == 26
    # between samples the torque is held: the output times in the middle of a period show the sample's torque
    np.testing.assert_allclose(res.u[1::2, 0], res.u[0:-1:2, 0], atol=1e-12)


def test_python_law_at_a_high_rate_converges_to_the_continuous_casadi_law(rigid_arm):
    t = np.linspace(0.0, 1.0, 101)
    cont = fm.simulate_closed_loop(rigid_arm, t, pd_law(), rtol=1e-10, atol=1e-12)
    errs = []
    for rate in (200.0, 2000.0):
        res = fm.simulate_closed_loop(rigid_arm, t, pd_python, rate=rate, rtol=1e-10, atol=1e-12)
        errs.append(np.abs(res["theta1"] - cont["theta1"]).max())
        same = fm.simulate_closed_loop(rigid_arm, t, pd_law(), rate=rate, rtol=1e-10, atol=1e-12)
        np.testing.assert_allclose(same.x, res.x, atol=1e-10)     # the two kinds of law agree at a rate
    # first order in the period: 10x the rate, ~10x smaller error
    assert 7 < errs[0] / errs[1] < 13, errs
    assert errs[1] < 3e-3 * R


def test_noise_is_seeded(rigid_arm):
    t = np.linspace(0.0, 0.5, 51)
    a = fm.simulate_closed_loop(rigid_arm, t, pd_law(), noise=1e-3, seed=3)
    b = fm.simulate_closed_loop(rigid_arm, t, pd_law(), noise=1e-3, seed=3)
    c = fm.simulate_closed_loop(rigid_arm, t, pd_law(), noise=1e-3, seed=4)
    clean = fm.simulate_closed_loop(rigid_arm, t, pd_law())
    np.testing.assert_array_equal(a.x, b.x)
    assert np.abs(a.x - c.x).max() > 1e-6
    assert np.abs(a.x - clean.x).max() > 1e-6
    assert a.metadata["seed"] == 3 and a.metadata["noise"] == [1e-3, 1e-3]
    # per output, with a Python law at a rate
    d = fm.simulate_closed_loop(rigid_arm, t, pd_python, rate=100.0, noise={"theta": 1e-3}, seed=1)
    e = fm.simulate_closed_loop(rigid_arm, t, pd_python, rate=100.0, noise={"theta": 1e-3}, seed=1)
    np.testing.assert_array_equal(d.x, e.x)
    assert d.metadata["noise"] == [1e-3, 0.0]


def test_torque_limit_saturates_and_is_recorded(rigid_arm):
    t = np.linspace(0.0, 1.0, 101)
    res = fm.simulate_closed_loop(rigid_arm, t, pd_law(), torque_limit=2.0)
    assert res.success
    assert np.abs(res.u).max() == pytest.approx(2.0)
    assert res.metadata["torque_limit"] == [2.0]
    assert 0 < res.stats["saturated"][0] < 1
    free = fm.simulate_closed_loop(rigid_arm, t, pd_law())
    assert np.abs(free.u).max() > 5.0


def test_feedforward_alone_is_the_open_loop_simulation(one_link_arm):
    t = np.linspace(0.0, 0.3, 61)
    tau = fm.Sine(amplitude=[0.5], frequency=3.0)
    a = fm.simulate_closed_loop(one_link_arm, t, None, feedforward=tau, rtol=1e-10, atol=1e-12)
    b = fm.simulate(one_link_arm, t, tau, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(a.x, b.x, atol=1e-8)
    np.testing.assert_allclose(a.u, b.u, atol=1e-12)


def test_measured_outputs(one_link_arm):
    m = one_link_arm
    t = np.linspace(0.0, 0.2, 2001)
    res = fm.simulate(m, t, fm.Sine(amplitude=[0.5], frequency=3.0), rtol=1e-10, atol=1e-12)
    meas = fm.measurement(m, ("tip_deflection", "tip_rate", "tip_acceleration", "hub_angle", "theta"))
    Y = np.asarray(meas.map(t.size)(res.x.T, res.u.T)).T
    np.testing.assert_allclose(Y[:, 0], res.tip_deflection[:, 0], atol=1e-15)
    np.testing.assert_allclose(Y[:, 3], res.hub_angles[:, 0], atol=1e-15)
    np.testing.assert_allclose(Y[:, 4], res["theta1"], atol=1e-15)
    dt = t[1] - t[0]
    np.testing.assert_allclose(np.gradient(Y[:, 0], dt)[5:-5], Y[5:-5, 1], atol=1e-3 * np.abs(Y[:, 1]).max())
    np.testing.assert_allclose(np.gradient(Y[:, 1], dt)[5:-5], Y[5:-5, 2], atol=2e-2 * np.abs(Y[:, 2]).max())


def test_tip_feedback_at_a_rate_runs(one_link_arm):
    y = ca.SX.sym("y", 3)
    law = ca.Function("k", [y], [2.0 * (0.2 - y[0]) - 0.3 * y[1] + 0.0 * y[2]])
    res = fm.simulate_closed_loop(one_link_arm, np.linspace(0, 0.2, 21), law,
                                  outputs=("theta", "theta_dot", "tip_acceleration"), rate=500.0)
    assert res.success, res.message
    assert res.metadata["outputs"] == ["theta", "theta_dot", "tip_acceleration"]


# --------------------------------------------------------------------------
# failures keep the prefix
# --------------------------------------------------------------------------
def test_nan_from_the_python_law_stops_with_the_prefix(rigid_arm):
    def law(y, t):
        return [np.nan] if t >= 0.5 else pd_python(y, t)

    res = fm.simulate_closed_loop(rigid_arm, np.linspace(0, 1, 101), law, rate=100.0)
    assert not res.success and res.status == "nan_input"
    assert "not finite" in res.message
    assert res.t[-1] == pytest.approx(0.5)
    assert np.all(np.isfinite(res.x))


def test_blow_up_keeps_the_prefix(rigid_arm):
    y = ca.SX.sym("y", 2)
    unstable = ca.Function("k", [y], [50.0 * y[0] + 0.1])
    t = np.linspace(0.0, 5.0, 101)
    res = fm.simulate_closed_loop(rigid_arm, t, unstable, max_state=10.0)
    assert not res.success and res.status == "blow_up"
    assert 0 < res.t.size < t.size and np.abs(res.x).max() <= 10.0
    sh = fm.simulate_closed_loop(rigid_arm, t, lambda y, t: [50.0 * y[0] + 0.1], rate=100.0, max_state=10.0)
    assert not sh.success and sh.status == "blow_up" and 0 < sh.t.size < t.size


def test_step_failure_keeps_the_prefix(one_link_arm):
    res = fm.simulate_closed_loop(one_link_arm, np.linspace(0.0, 0.5, 11), pd_law(), max_num_steps=20,
                                  feedforward=fm.Sine(amplitude=[2.0], frequency=5.0))
    assert not res.success and res.status == "step_failure"
    assert 1 <= res.t.size < 11 and "kept up to" in res.message


# --------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, exc, words", [
    ({"controller": 3.0}, TypeError, "controller"),
    ({"controller": pd_python}, ValueError, "rate"),
    ({"controller": ca.Function("k", [ca.SX.sym("y", 3)], [0])}, ValueError, "controller"),
    ({"controller": ca.Function("k", [ca.SX.sym("y", 2)], [ca.SX.zeros(2)])}, ValueError, "nu = 1"),
    ({"outputs": ("theta", "torque")}, ValueError, "outputs"),
    ({"outputs": ("theta", "tip_acceleration")}, ValueError, "rate"),
    ({"rate": -1.0}, ValueError, "rate"),
    ({"rate": "fast"}, TypeError, "rate"),
    ({"noise": -1.0}, ValueError, "noise"),
    ({"noise": {"tip_deflection": 1.0}}, ValueError, "noise"),
    ({"seed": 1.5}, TypeError, "seed"),
    ({"torque_limit": 0.0}, ValueError, "torque_limit"),
    ({"torque_limit": [1.0, 2.0]}, ValueError, "torque_limit"),
    ({"feedforward": np.zeros((3, 1))}, ValueError, "feedforward"),
    ({"x0": [0.0]}, ValueError, "x0"),
    ({"rtol": 0.0}, ValueError, "rtol"),
])
def test_bad_input(rigid_arm, kwargs, exc, words):
    args = {"controller": pd_law()}
    args.update(kwargs)
    with pytest.raises(exc, match=words):
        fm.simulate_closed_loop(rigid_arm, np.linspace(0, 1, 11), **args)


def test_unknown_keyword_is_refused(rigid_arm):
    with pytest.raises(TypeError, match="bogus"):
        fm.simulate_closed_loop(rigid_arm, np.linspace(0, 1, 11), pd_law(), bogus=1)


def test_python_law_with_wrong_size(rigid_arm):
    with pytest.raises(ValueError, match="1 torques"):
        fm.simulate_closed_loop(rigid_arm, np.linspace(0, 1, 11), lambda y, t: [0.0, 0.0], rate=10.0)


def test_a_law_with_states_gives_the_pi_loop(rigid_arm, inertia):
    """A law with its own state (PI: ``z' = R - theta``) integrated with the arm: the linear ODE's exact solution."""
    KI = 15.0
    y, t, z = ca.SX.sym("y", 2), ca.SX.sym("t"), ca.SX.sym("z")
    law = ca.Function("pi", [y, t, z], [KP * (R - y[0]) - KD * y[1] + KI * z, R - y[0]])
    tt = np.linspace(0.0, 2.0, 101)
    res = fm.simulate_closed_loop(rigid_arm, tt, law, controller_x0=[0.01], rtol=1e-10, atol=1e-12)
    assert res.success, res.message
    # [theta, theta_dot, z]' = A [theta, theta_dot, z] + b
    A = np.array([[0.0, 1.0, 0.0], [-KP / inertia, -KD / inertia, KI / inertia], [-1.0, 0.0, 0.0]])
    b = np.array([0.0, KP * R / inertia, R])
    xs = np.linalg.solve(A, -b)                               # the equilibrium: theta = R
    ref = np.array([xs + scipy.linalg.expm(A * tk) @ (np.array([0.0, 0.0, 0.01]) - xs) for tk in tt])
    assert np.abs(res["theta1"] - ref[:, 0]).max() < 1e-7
    zs = res.stats["controller_state"]
    assert zs.shape == (tt.size, 1) and np.abs(zs[:, 0] - ref[:, 2]).max() < 1e-7
    np.testing.assert_allclose(res.u[:, 0], KP * (R - res["theta1"]) - KD * res["theta1_dot"] + KI * zs[:, 0],
                               atol=1e-12)


def test_a_law_with_states_bad_input(rigid_arm):
    y, t, z = ca.SX.sym("y", 2), ca.SX.sym("t"), ca.SX.sym("z", 2)
    law = ca.Function("k", [y, t, z], [-y[0], z])
    grid = np.linspace(0.0, 0.1, 3)
    with pytest.raises(ValueError, match="rate"):
        fm.simulate_closed_loop(rigid_arm, grid, law, rate=100.0)
    with pytest.raises(ValueError, match="controller_x0"):
        fm.simulate_closed_loop(rigid_arm, grid, law, controller_x0=[0.0])
    with pytest.raises(ValueError, match="controller_x0"):
        fm.simulate_closed_loop(rigid_arm, grid, pd_law(), controller_x0=[0.0])
    with pytest.raises(ValueError, match="z_dot"):
        fm.simulate_closed_loop(rigid_arm, grid, ca.Function("k", [y, t, z], [-y[0]]))
    with pytest.raises(ValueError, match="z_dot"):
        fm.simulate_closed_loop(rigid_arm, grid, ca.Function("k", [y, t, z], [-y[0], z[0]]))


# --------------------------------------------------------------------------
# the servo
# --------------------------------------------------------------------------
START, GOAL, DURATION = [0.0], [1.0], 0.5


@pytest.fixture(scope="module")
def heavy_arm(one_link_arm):
    p = one_link_arm.params
    return fm.FlexibleManipulator(dataclasses.replace(p, payload=dataclasses.replace(p.payload,
                                                                                      mass=1.3 * p.payload.mass)))


@pytest.fixture(scope="module")
def unshaped_servo(one_link_arm):
    move = ocp.unshaped_move(one_link_arm, START, GOAL, DURATION)
    kp, kd = ocp.servo_gains(one_link_arm, 4.0, 0.8, at=GOAL)
    return move, ocp.servo(one_link_arm, move, kp, kd, start=START, goal=GOAL)


def test_servo_reference_ends_at_the_goal(unshaped_servo):
    _, sv = unshaped_servo
    th, thd = (np.asarray(v).ravel() for v in sv.reference(DURATION))
    assert th == pytest.approx(GOAL, abs=1e-12) and thd == pytest.approx([0.0], abs=1e-12)
    th0, thd0 = (np.asarray(v).ravel() for v in sv.reference(0.0))
    assert th0 == pytest.approx(START, abs=1e-9) and thd0 == pytest.approx([0.0], abs=1e-9)
    th1, _ = (np.asarray(v).ravel() for v in sv.reference(DURATION + 1.0))
    assert th1 == pytest.approx(GOAL)


def test_servo_ends_at_the_goal_on_an_off_nominal_arm(heavy_arm, unshaped_servo):
    move, sv = unshaped_servo
    r = sv.residual(heavy_arm, settle=1.0, rtol=1e-8, atol=1e-10, samples_per_second=500)
    assert r.success, r.simulation.message
    assert r.final_end_effector_error < 1e-5 and r.end_effector_error >= r.final_end_effector_error
    assert abs(r.simulation["theta1"][-1] - GOAL[0]) < 1e-5
    open_ = ocp.residual_vibration(heavy_arm, move, DURATION, settle=1.0, goal=GOAL, rtol=1e-8, atol=1e-10)
    assert abs(open_.final_theta[0] - GOAL[0]) > 100 * abs(r.simulation["theta1"][-1] - GOAL[0])


def test_servo_on_the_nominal_arm_barely_corrects(one_link_arm, unshaped_servo):
    """On the nominal arm the reference is the arm's own response (plus the end correction)."""
    move, sv = unshaped_servo
    res = sv.simulate(one_link_arm, np.linspace(0, DURATION, 101), rtol=1e-9, atol=1e-11)
    ff = np.array([move(tk)[0] for tk in res.t])
    fb = res.u[:, 0] - ff
    assert np.abs(fb).max() < 0.05 * np.abs(ff).max()          # measured: 1.6 %


def test_servo_takes_a_solution_object(one_link_arm, heavy_arm):
    """Anything with .profile and .duration (OCPSolution's interface) is a move."""
    class Solution:
        profile = ocp.shaped_move(one_link_arm, START, GOAL, DURATION, shaper="zv")
        duration = DURATION

    kp, kd = ocp.servo_gains(one_link_arm, 4.0, 0.8, at=GOAL)
    sv = ocp.servo(one_link_arm, Solution(), kp, kd, start=START, goal=GOAL)
    assert sv.duration == DURATION
    res = sv.simulate(heavy_arm, settle=0.5, rate=1000.0, noise={"theta": 1e-6}, seed=0, torque_limit=20.0)
    assert res.success and res.metadata["mode"] == "sample_and_hold"
    assert abs(res["theta1"][-1] - GOAL[0]) < 1e-3


def test_servo_gains_formula(one_link_arm):
    J = float(np.asarray(ocp.baselines.rigid_model(one_link_arm).mass_matrix(GOAL))[0, 0])
    kp, kd = ocp.servo_gains(one_link_arm, 2.0, 0.5, at=GOAL)
    w = 2 * math.pi * 2.0
    assert kp[0] == pytest.approx(J * w**2) and kd[0] == pytest.approx(2 * 0.5 * J * w)


@pytest.mark.parametrize("kwargs, exc, words", [
    ({"kp": -1.0}, ValueError, "kp"),
    ({"kd": [1.0, 2.0]}, ValueError, "kd"),
    ({"move": "fast"}, TypeError, "move"),
    ({"move": fm.Sine(amplitude=[1.0], frequency=1.0)}, ValueError, "duration"),
    ({"goal": [1.0, 2.0]}, ValueError, "goal"),
    ({"samples_per_second": 5}, ValueError, "samples_per_second"),
])
def test_servo_bad_input(one_link_arm, kwargs, exc, words):
    args = {"move": ocp.unshaped_move(one_link_arm, START, GOAL, DURATION), "kp": 10.0, "kd": 1.0,
            "start": START, "goal": GOAL}
    args.update(kwargs)
    with pytest.raises(exc, match=words):
        ocp.servo(one_link_arm, **args)


@pytest.mark.parametrize("kwargs, exc, words", [
    ({"bandwidth_hz": 0.0}, ValueError, "bandwidth_hz"),
    ({"damping": -0.1}, ValueError, "damping"),
    ({"at": [1.0, 2.0]}, ValueError, "at"),
])
def test_servo_gains_bad_input(one_link_arm, kwargs, exc, words):
    args = {"bandwidth_hz": 2.0}
    args.update(kwargs)
    with pytest.raises(exc, match=words):
        ocp.servo_gains(one_link_arm, **args)


def test_servo_unknown_keywords_are_refused(one_link_arm, unshaped_servo):
    _, sv = unshaped_servo
    with pytest.raises(TypeError, match="bogus"):
        sv.simulate(one_link_arm, bogus=1)
    with pytest.raises(TypeError, match="outputs"):
        sv.simulate(one_link_arm, outputs=("theta",))
    with pytest.raises(TypeError, match="bogus"):
        sv.residual(one_link_arm, bogus=1)


def test_closed_loop_result_saves_and_loads(rigid_arm, tmp_path):
    res = fm.simulate_closed_loop(rigid_arm, np.linspace(0, 0.2, 21), pd_python, rate=100.0, noise=1e-4, seed=5,
                                  torque_limit=3.0)
    back = fm.SimulationResult.load(res.save(tmp_path / "loop.npz"))
    np.testing.assert_array_equal(back.x, res.x)
    np.testing.assert_array_equal(back.u, res.u)
    assert back.metadata["rate"] == 100.0 and back.metadata["seed"] == 5
    assert back.metadata["torque_limit"] == [3.0] and back.metadata["mode"] == "sample_and_hold"


def test_servo_retimes_its_reference_while_the_drive_saturates(one_link_arm):
    """A 1.5x payload with the drive limited to the move's own peak torque: the plain PD chases a reference the arm
    cannot follow, overshoots and is still 3 mm off 0.3 s after the move (measured 3.3e-3 m); the retimed servo,
    whose reference waits while the drive saturates, ends 3x closer (1.0e-3 m), saturating less.  Without
    saturation the clock runs at 1 and the two servos are the same."""
    move = ocp.unshaped_move(one_link_arm, START, GOAL, DURATION)
    peak = max(abs(float(np.asarray(move(tk)).ravel()[0])) for tk in np.linspace(0.0, DURATION, 501))
    p = one_link_arm.params
    plant = fm.FlexibleManipulator(dataclasses.replace(p, payload=dataclasses.replace(p.payload,
                                                                                       mass=1.5 * p.payload.mass)))
    kp, kd = ocp.servo_gains(one_link_arm, 4.0, 0.8, at=GOAL)
    runs = {}
    for limit in (peak, 1e3):
        for retime in (None, 0.02):
            sv = ocp.servo(one_link_arm, move, kp, kd, start=START, goal=GOAL, torque_limit=limit, retime=retime)
            r = sv.residual(plant, settle=0.3, rtol=1e-8, atol=1e-10, samples_per_second=500)
            assert r.success, r.simulation.message
            assert np.all(r.peak_torque <= limit + 1e-9)
            runs[limit, retime] = r
    plain, timed = runs[peak, None], runs[peak, 0.02]
    assert timed.final_end_effector_error < 0.5 * plain.final_end_effector_error
    assert timed.simulation.stats["saturated"][0] < plain.simulation.stats["saturated"][0]
    clock = timed.simulation.stats["controller_state"][:, 0]
    assert np.all(np.diff(clock) >= 0)                                      # the clock never runs backwards
    assert -0.1 < clock[-1] - timed.simulation.t[-1] < -1e-3                # it waited while the drive saturated
    free, free_timed = runs[1e3, None], runs[1e3, 0.02]
    # the same loop; two integrations at rtol 1e-8 (one carries the clock) differ by their error
    assert np.abs(free_timed.simulation.x - free.simulation.x).max() < 1e-6
    np.testing.assert_allclose(free_timed.simulation.stats["controller_state"][:, 0], free.simulation.t, atol=1e-9)


def test_servo_retime_bad_input(one_link_arm, unshaped_servo):
    move, _ = unshaped_servo
    args = {"start": START, "goal": GOAL}
    with pytest.raises(ValueError, match="retime"):
        ocp.servo(one_link_arm, move, 1.0, 0.1, torque_limit=20.0, retime=0.0, **args)
    with pytest.raises(ValueError, match="torque_limit"):
        ocp.servo(one_link_arm, move, 1.0, 0.1, torque_limit=0.0, **args)
    sv = ocp.servo(one_link_arm, move, 1.0, 0.1, torque_limit=20.0, **args)
    assert sv.retime == 0.02                                     # on by default when the limits are known
    assert ocp.servo(one_link_arm, move, 1.0, 0.1, **args).retime is None     # unknown limits: a plain PD
    with pytest.raises(ValueError, match="rate"):
        sv.simulate(one_link_arm, rate=1000.0)
    with pytest.raises(TypeError, match="controller_x0"):
        sv.simulate(one_link_arm, controller_x0=[0.0])
