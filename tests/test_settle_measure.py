"""The one judge of a move (ocp.settle_measure / ocp.residual_vibration) against analytic free vibration."""

import math

import numpy as np
import pytest

import flexmanip as fm
import ocp


@pytest.fixture(scope="module")
def mode_run(one_link_arm):
    """The small arm (no gravity) vibrating in its first free-shaft flexible mode about rest at theta = 0.

    Linear free vibration: ``x(t) = x_g + a phi cos(omega t)`` with ``phi`` mass-normalised, so the
    tip deflection swings by ``a |J_tip phi|``, the end effector by ``a |J_ee phi|``, and the energy is
    ``a^2 omega^2 / 2`` (independent references: the modal analysis, not the simulation).
    """
    arm = one_link_arm
    xg = fm.static_equilibrium(arm, [0.0]).x
    modal = fm.modal_analysis(arm, xg, np.zeros(arm.nu), n_modes=1)
    phi, omega = modal.modes[:, 0], float(modal.frequencies[0])
    x = arm.symbols()["x"]
    import casadi as ca

    J = ca.Function("J", [x], [ca.jacobian(arm.tip_deflection(x), x), ca.jacobian(arm.end_effector(x), x)])
    J_tip, J_ee = (np.asarray(v)[:, : arm.nq] for v in J(xg))
    a = 1e-4 / abs(float((J_tip @ phi)[0]))               # 0.1 mm of tip vibration: linear to ~1e-4
    x0 = xg.copy()
    x0[: arm.nq] += a * phi
    duration, settle = 0.2, 0.1
    t = np.linspace(0.0, duration + settle, 3001)          # ~200 samples per period of the ~50 Hz mode
    sim = fm.simulate(arm, t, None, x0=x0, accuracy=1e-7)
    assert sim.success, sim.message
    return arm, sim, duration, settle, {"tip": a * abs(float((J_tip @ phi)[0])), "ee": a * np.linalg.norm(J_ee @ phi),
                                        "energy": 0.5 * a**2 * omega**2, "omega": omega, "a": a}


def test_settle_measure_reads_a_free_mode_as_theory_says(mode_run):
    arm, sim, duration, settle, ref = mode_run
    r = ocp.settle_measure(arm, sim, [0.0], duration, settle)
    assert r.success and r.duration == duration and r.settle == pytest.approx(settle)
    assert r.peak_tip_deflection[0] == pytest.approx(ref["tip"], rel=2e-3)
    assert r.end_effector_error == pytest.approx(ref["ee"], rel=2e-3)
    assert r.residual_energy == pytest.approx(ref["energy"], rel=2e-3)
    # the end of the window: the end effector's distance there, not the maximum
    t_end = duration + settle
    assert r.final_end_effector_error == pytest.approx(ref["ee"] * abs(math.cos(ref["omega"] * t_end)),
                                                       abs=2e-3 * ref["ee"])
    assert r.final_end_effector_error <= r.end_effector_error
    assert np.all(r.peak_torque == 0.0)                   # no torque in this run
    assert r.final_theta.shape == (1,)


def test_settle_measure_window_and_goal_default(mode_run):
    arm, sim, duration, settle, ref = mode_run
    # goal=None: about the equilibrium at the final shaft angle (here the same rest)
    r = ocp.settle_measure(arm, sim, None, duration)
    assert r.settle == pytest.approx(settle)              # default window: to the end of the run
    assert r.peak_tip_deflection[0] == pytest.approx(ref["tip"], rel=2e-3)
    # a window the run does not reach: not a success
    short = ocp.settle_measure(arm, sim, [0.0], duration, 2 * settle)
    assert not short.success
    # a window after the run: nothing measured
    none = ocp.settle_measure(arm, sim, [0.0], duration + 1.0)
    assert not none.success and math.isnan(none.residual_energy)


def test_residual_vibration_table_and_plot(mode_run):
    arm, sim, duration, settle, ref = mode_run
    r = ocp.settle_measure(arm, sim, [0.0], duration, settle)
    df = r.to_pandas()
    assert list(df.columns) == ["tip_deflection_error_1", "end_effector_error", "residual_energy"]
    assert df.index.name == "t" and df.index[0] >= duration - 1e-12
    assert df["end_effector_error"].max() == pytest.approx(r.end_effector_error)
    assert df["end_effector_error"].iloc[-1] == pytest.approx(r.final_end_effector_error)
    import matplotlib.pyplot as plt

    axes = r.plot()
    assert len(axes) == 3
    fig, ax = plt.subplots(3)
    assert list(r.plot(ax=ax)) == list(ax)
    plt.close("all")


def test_settle_measure_refuses_bad_input(mode_run):
    arm, sim, duration, settle, _ = mode_run
    with pytest.raises(TypeError, match="sim"):
        ocp.settle_measure(arm, sim.x, [0.0], duration)
    with pytest.raises(ValueError, match="duration"):
        ocp.settle_measure(arm, sim, [0.0], -1.0)
    with pytest.raises(ValueError, match="goal"):
        ocp.settle_measure(arm, sim, [0.0, 1.0], duration)
    with pytest.raises(ValueError, match="settle"):
        ocp.settle_measure(arm, sim, [0.0], duration, 0.0)


def test_residual_vibration_uses_the_fast_integrator_and_agrees_with_a_tight_cvodes_run(one_link_arm):
    """An unshaped move of the small arm: the judge's peak residual within 0.2 % of CVODES at rtol 1e-10."""
    arm = one_link_arm
    move = ocp.unshaped_move(arm, [0.0], [1.0], 0.5)
    r = ocp.residual_vibration(arm, move, 0.5, 0.3, goal=[1.0])
    ref = ocp.residual_vibration(arm, move, 0.5, 0.3, goal=[1.0], integrator="cvodes", rtol=1e-10, atol=1e-12)
    assert r.success and ref.success
    assert r.simulation.metadata["integrator"] == "radau"
    assert r.peak_tip_deflection[0] == pytest.approx(ref.peak_tip_deflection[0], rel=2e-3)
    assert r.residual_energy == pytest.approx(ref.residual_energy, rel=4e-3)
    assert r.end_effector_error == pytest.approx(ref.end_effector_error, rel=2e-3, abs=1e-9)


@pytest.mark.parametrize("kind", ["constant", "linear", "cubic"])
def test_a_piecewise_move_is_held_exactly_after_its_end(kind):
    from ocp.evaluation import _held

    t = np.linspace(0.0, 1.0, 7)
    v = np.column_stack([np.sin(3 * t), np.cos(2 * t)])
    prof = {"constant": fm.PiecewiseConstant(t, v), "linear": fm.PiecewiseLinear(t, v),
            "cubic": fm.profiles.PiecewiseCubic(t, v, np.column_stack([3 * np.cos(3 * t), -2 * np.sin(2 * t)]))}[kind]
    T = 0.6                                                   # between two knots
    held = _held(prof, T, prof(T))
    assert type(held) is type(prof)                           # still piecewise: every integrator sees the knots
    for tk in np.linspace(0.0, T, 23):
        np.testing.assert_allclose(held(tk), prof(tk), atol=1e-12)
    for tk in (T + 1e-9, 0.8, 2.0):
        np.testing.assert_allclose(held(tk), prof(T), atol=1e-7)
