"""Tests of ocp.refine: terminal correction of a torque on the full model.

Same small arm as tests/test_ocp.py (one flexible link of two elements, rigid
joint, payload, horizontal plane).  Its 20-interval collocation solution leaves
~3e-5 m of tip vibration on the real (simulated) arm: the collocation error of
the 50 Hz mode.  The check of the correction is independent of it: a separate
CVODES simulation over a settle window after the move (ocp.residual_vibration).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import flexmanip as fm
import ocp

START, GOAL, T = [0.0], [1.0], 0.5


@pytest.fixture(scope="module")
def arm() -> fm.FlexibleManipulator:
    p = fm.ManipulatorParams.paper(payload=True)
    p = dataclasses.replace(p, links=p.links[:1], joints=p.joints[:1], gravity=0.0).with_joints(stiffness=math.inf)
    return fm.FlexibleManipulator(p)


@pytest.fixture(scope="module")
def problem(arm):
    return ocp.RestToRest(arm, START, GOAL, T, intervals=20, torque_limit=20.0, degree=6)


@pytest.fixture(scope="module")
def solved(problem):
    return problem.solve()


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
    # measured 3.2e-5 m -> 1.5e-8 m and 3.6e-6 J -> 5.9e-10 J (modes 1-2 at 50 and 140 Hz corrected
    # at all 19 interior knots; with only the last 6 knots: 7.8e-7 m, 1.3e-6 J, and 6.3 N m corrections)
    assert after.peak_tip_deflection[0] < 0.01 * before.peak_tip_deflection[0]
    assert after.residual_energy < 0.01 * before.residual_energy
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
    with pytest.raises(ValueError, match="tol"):
        ocp.refine(problem, solved, tol=-1.0)
    free = ocp.RestToRest(arm, START, GOAL, T, intervals=10, torque_limit=20.0, degree=4, free_time=True)
    with pytest.raises(ValueError, match="free_time"):
        ocp.refine(free, solved)
