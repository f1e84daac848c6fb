"""Tests of ocp.refine: terminal correction of a torque on the full model.

Same small arm as tests/test_ocp.py (one flexible link of two elements, rigid
joint, payload, horizontal plane).  Its 20-interval collocation solution leaves
~3e-5 m of tip vibration on the real (simulated) arm: the collocation error of
the 50 Hz mode.  The check of the correction is independent of it: a separate
CVODES simulation over a settle window after the move (ocp.residual_vibration).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import flexmanip as fm
import ocp

START, GOAL, T = [0.0], [1.0], 0.5


@pytest.fixture(scope="module")
def arm(one_link_arm) -> fm.FlexibleManipulator:
    return one_link_arm


@pytest.fixture(scope="module")
def problem(arm):
    # the full model as optimiser model on a coarse grid, uncorrected: a move with a residual to remove
    return ocp.RestToRest(arm, START, GOAL, T, intervals=20, torque_limit=20.0, degree=6, optimizer_model=arm)


@pytest.fixture(scope="module")
def solved(problem):
    # refine corrects piecewise-linear torques: the collocation's C1 torque read as linear between its
    # knots (which leaves ~3e-5 m of tip vibration on the arm; the C1 torque itself leaves 3.4e-7 m)
    return dataclasses.replace(problem.solve(correction=ocp.FullModelCorrection(max_rounds=0)), torque_rate=None)


@pytest.fixture(scope="module")
def refined(problem, solved):
    return ocp.refine(problem, solved, n_modes=2, n_basis=19)


def test_refine_removes_the_residual_vibration(arm, solved, refined):
    before = ocp.residual_vibration(arm, solved.profile, T, settle=0.3, goal=GOAL)
    after = ocp.residual_vibration(arm, refined.profile, T, settle=0.3, goal=GOAL)
    assert before.success and after.success
    assert refined.status == "Refined", refined.message
    # the terminal modal amplitudes fall below the tolerance (1e-8 m) ...
    assert refined.refine_history[-1] <= 1e-8 < refined.refine_history[0]
    # ... and, measured independently over the settle window, the vibration falls with them:
    # measured 8.4e-7 m -> 6.4e-9 m and 2.4e-9 J -> 7.9e-11 J (modes 1-2 at 50 and 140 Hz corrected
    # at all 19 interior knots; from the piecewise-linear torque of the earlier transcription, 3.2e-5 m
    # -> 1.5e-8 m)
    assert after.peak_tip_deflection[0] < 0.02 * before.peak_tip_deflection[0]
    assert after.residual_energy < 0.1 * before.residual_energy
    assert after.end_effector_error < 1e-5


def test_refine_keeps_the_ends_and_the_limits(problem, solved, refined):
    np.testing.assert_array_equal(refined.torque[0], solved.torque[0])
    np.testing.assert_array_equal(refined.torque[-1], solved.torque[-1])
    assert np.all(np.abs(refined.torque) <= problem.torque_limit)
    assert refined.violated == []
    assert refined.solver == "ipopt+refine"
    assert refined.wall_time == pytest.approx(solved.wall_time + refined.refine_time)
    # the correction is modest against the move's torque (measured 0.79 N m of 5.5 N m)
    assert np.abs(refined.torque - solved.torque).max() < 0.25 * np.abs(solved.torque).max()


def test_refine_bad_input(arm, problem, solved):
    with pytest.raises(TypeError, match="problem"):
        ocp.refine("problem", solved)
    with pytest.raises(TypeError, match="solution"):
        ocp.refine(problem, "solution")
    for name in ("n_modes", "n_basis", "iterations"):
        with pytest.raises(ValueError, match=name):
            ocp.refine(problem, solved, **{name: 0})
    for name, v in (("tol", -1.0), ("tol", True), ("rtol", 0.0), ("atol", -1.0)):
        with pytest.raises(ValueError, match=name):
            ocp.refine(problem, solved, **{name: v})
    free = ocp.RestToRest(arm, START, GOAL, T, intervals=10, torque_limit=20.0, degree=4, free_time=True)
    with pytest.raises(ValueError, match="free_time"):
        ocp.refine(free, solved)


@pytest.mark.slow
def test_refine_with_a_second_payload(arm, problem, solved):
    """``also``: one torque, two payloads; both arms' terminal vibration is removed."""
    heavy = fm.FlexibleManipulator(dataclasses.replace(
        arm.params, payload=dataclasses.replace(arm.params.payload, mass=0.6)))
    both = ocp.refine(problem, solved, n_modes=1, n_basis=19, also=[heavy])
    assert both.status == "Refined", both.message
    for m in (arm, heavy):
        before = ocp.residual_vibration(m, solved.profile, T, settle=0.3)
        after = ocp.residual_vibration(m, both.profile, T, settle=0.3)
        # measured: nominal 3.2e-5 -> 3.0e-6 m, heavy 4.6e-5 -> 3.2e-6 m (one mode corrected)
        assert after.peak_tip_deflection[0] < 0.2 * before.peak_tip_deflection[0]


def test_refine_failure_paths(arm, problem, solved, refined, monkeypatch):
    import sys
    with pytest.raises(ValueError, match="solution.torque"):
        ocp.refine(problem, dataclasses.replace(solved, torque=np.full_like(solved.torque, np.nan)))
    # out of budget right after a loose run met the tolerance: that iterate is kept
    again = ocp.refine(problem, refined, n_modes=2, n_basis=19, iterations=1, tol=5e-8)
    assert again.status == "Refine_Not_Converged"
    assert again.refine_history[0] <= 5e-8
    np.testing.assert_allclose(again.torque, refined.torque, rtol=0, atol=1e-12)
    # a full-model simulation that fails (injected): nothing is lost, the status and reason say so
    module = sys.modules["ocp.refine"]

    class Failed:
        success, message, x = False, "CVODES: too much work (injected)", np.zeros((1, arm.nx))

    monkeypatch.setattr(module, "_terminal_state", lambda *a: (np.full(arm.nx, np.nan), Failed()))
    out = ocp.refine(problem, solved, n_modes=1)
    assert out.status == "Refine_Failed" and not out.success
    assert "too much work (injected)" in out.message
    np.testing.assert_array_equal(out.torque, solved.torque)


def test_refine_corrects_an_input_shaped_move(arm, problem, solved):
    """``n_smooth``: a ZVD move (rigid inverse dynamics, so it misses the goal on the flexible arm)
    sampled on fine knots; slow sines fix its end angle and drift, the knot hats its vibration."""
    zvd = ocp.shaped_move(arm, START, GOAL, T, shaper="zvd")
    knots = np.linspace(0.0, T, 201)
    start = dataclasses.replace(solved, t=knots, torque=np.array([zvd(tk) for tk in knots]))
    out = ocp.refine(problem, start, n_modes=2, n_basis=20, n_smooth=3)
    assert out.status == "Refined", out.message
    before = ocp.residual_vibration(arm, zvd, T, settle=0.3, goal=GOAL)
    after = ocp.residual_vibration(arm, out.profile, T, settle=0.3, goal=GOAL)
    # measured: end-effector error 1.1e-5 -> 1.0e-8 m, tip 2.7e-7 -> 4.1e-8 m, corrections 1.4e-3 N m
    assert after.end_effector_error < 1e-3 * before.end_effector_error
    assert after.peak_tip_deflection[0] < 0.5 * before.peak_tip_deflection[0]
    assert np.abs(out.torque - start.torque).max() < 0.05 * np.abs(start.torque).max()
