"""The closed-loop controller interface (ocp.controller) and the pieces servo and MPC share.

References that are not the code itself: the end blend's boundary conditions (a quintic with prescribed
value, slope and curvature at both ends), and counts of deadline misses made by hand.
"""

from __future__ import annotations

import numpy as np
import pytest

import flexmanip as fm
import ocp
from ocp.controller import ClosedLoopResidual, Controller, check_plant, end_blend, move_profile, run_times, \
    step_time_summary


def test_servo_and_mpc_are_controllers_with_one_residual_type():
    assert Controller in ocp.Servo.__mro__ and Controller in ocp.MPC.__mro__          # they say so
    assert issubclass(ocp.Servo, Controller) and issubclass(ocp.MPC, Controller)
    assert ocp.ServoResidual is ClosedLoopResidual and ocp.MPCResidual is ClosedLoopResidual
    for cls in (ocp.Servo, ocp.MPC):
        assert callable(cls.simulate) and callable(cls.residual)
    with pytest.raises(TypeError):
        Controller()                                           # the interface itself is abstract


def test_end_blend_meets_its_boundary_conditions():
    T = 0.7
    tau = np.linspace(0.0, 1.0, 2001)
    S, Sd, G, Gd = end_blend(tau, T)
    h = tau[1] - tau[0]
    # value and derivatives at both ends, the derivatives by finite differences of the polynomials themselves
    assert S[0] == 0.0 and S[-1] == pytest.approx(1.0) and G[0] == 0.0 and abs(G[-1]) < 1e-15
    np.testing.assert_allclose(Sd[1:-1], np.gradient(S, h * T)[1:-1], atol=1e-5)
    np.testing.assert_allclose(Gd[1:-1], np.gradient(G, h)[1:-1], atol=1e-5)
    assert Sd[0] == 0.0 and abs(Sd[-1]) < 1e-12 and Gd[0] == 0.0 and Gd[-1] == pytest.approx(1.0)
    # curvature: a quintic fitted to the samples, differentiated at the ends
    for y, want in ((S, [0, 0, 0, 1, 0, 0]), (G, [0, 0, 0, 0, 1, 0])):
        c = np.polynomial.Polynomial.fit(tau, y, 5, domain=[0, 1], window=[0, 1])
        got = [c(0), c.deriv(1)(0), c.deriv(2)(0), c(1), c.deriv(1)(1), c.deriv(2)(1)]
        np.testing.assert_allclose(got, want, atol=1e-9)


def test_move_profile_reads_profiles_and_solutions_and_names_bad_input():
    prof = fm.profiles.PiecewiseLinear([0.0, 0.5], [[0.0], [1.0]])
    p, T = move_profile(prof)
    assert p is prof and T == 0.5                            # its last knot
    assert move_profile(prof, 0.3)[1] == 0.3
    with pytest.raises(TypeError, match="move"):
        move_profile("a move")
    sine = fm.profiles.Sine(amplitude=1.0, frequency=1.0)
    with pytest.raises(ValueError, match="duration"):
        move_profile(sine)                                   # a sine has no end
    assert move_profile(sine, 2.0)[1] == 2.0


def test_step_time_summary_counts_the_deadline_misses():
    times = np.array([1e-4, 2e-4, 5e-3, 3e-4, 4.1e-3])
    s = step_time_summary(times, 4e-3)
    assert s["misses"] == 2 and s["n"] == 5 and s["max"] == 5e-3 and s["median"] == 3e-4
    assert step_time_summary([], 4e-3)["n"] == 0


def test_run_times_and_check_plant(one_link_arm):
    t = run_times(0.5, 0.25)
    assert t[0] == 0.0 and t[-1] == pytest.approx(0.75) and t.size == 751
    with pytest.raises(ValueError, match="settle"):
        run_times(0.5, -1.0)
    assert check_plant(one_link_arm, one_link_arm.nx, one_link_arm.nu) is one_link_arm
    with pytest.raises(TypeError, match="plant"):
        check_plant("arm", 1, 1)
    with pytest.raises(ValueError, match="nx"):
        check_plant(one_link_arm, one_link_arm.nx + 2, one_link_arm.nu)


def test_a_closed_loop_residual_is_the_judges_measure_with_the_run(one_link_arm):
    """One definition of each figure: a closed-loop residual is a ResidualVibration (window maximum and
    end-of-window end-effector error, residual energy) plus the controller's record."""
    t = np.linspace(0.0, 0.3, 301)
    goal = [0.0]
    sim = fm.simulate(one_link_arm, t, lambda tt: [1.0 if tt < 0.1 else 0.0],
                      x0=fm.static_equilibrium(one_link_arm, goal).x)
    r = ClosedLoopResidual.measured(one_link_arm, sim, goal, 0.1, 0.3, run="the run")
    judge = ocp.settle_measure(one_link_arm, sim, goal, 0.1, 0.2)
    assert isinstance(r, ocp.ResidualVibration) and r.run == "the run"
    for name in ("peak_tip_deflection", "residual_energy", "end_effector_error", "final_end_effector_error",
                 "final_theta", "peak_torque"):
        np.testing.assert_array_equal(getattr(r, name), getattr(judge, name))
    assert r.end_effector_error >= r.final_end_effector_error > 0 and r.residual_energy > 0
    df = r.to_pandas()
    assert len(df) == np.count_nonzero(t >= 0.1 - 1e-12)              # the window's samples
    import matplotlib.pyplot as plt

    assert len(r.plot()) == 3
    plt.close("all")
