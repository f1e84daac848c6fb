"""The reference problem of the design notes (§6) on the paper arm, judged on the full model.

Paper arm with payload, horizontal plane, (0, 0) -> (pi/2, pi/4) at rest in 1 s,
|tau| <= (20, 10) N m.  The residuals are measured independently of the
optimiser's own check: CVODES at rtol 1e-9 over a 1 s settle window
(``ocp.residual_vibration``).  About a minute on two cores: marked slow
(``python -m pytest -m slow tests/test_ocp_paper.py``).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import flexmanip as fm
import ocp

pytestmark = pytest.mark.slow

START, GOAL, T, LIMITS = (0.0, 0.0), (math.pi / 2, math.pi / 4), 1.0, [20.0, 10.0]


@pytest.fixture(scope="module")
def arm() -> fm.FlexibleManipulator:
    return fm.FlexibleManipulator(dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=0.0))


@pytest.fixture(scope="module")
def default(arm):
    return ocp.RestToRest(arm, START, GOAL, T, torque_limit=LIMITS).solve()


def test_default_call_beats_zvd_tenfold_on_the_full_model(arm, default):
    assert default.success, default.message
    r = ocp.residual_vibration(arm, default.profile, T, goal=GOAL)
    zvd = ocp.residual_vibration(arm, ocp.shaped_move(arm, START, GOAL, T, shaper="zvd"), T, goal=GOAL)
    uns = ocp.residual_vibration(arm, ocp.unshaped_move(arm, START, GOAL, T), T, goal=GOAL)
    assert r.peak_tip_deflection[1] <= 0.1 * zvd.peak_tip_deflection[1]
    assert r.peak_tip_deflection[1] <= 0.01 * uns.peak_tip_deflection[1]
    # the check's bound holds over the settle window
    assert np.all(r.peak_tip_deflection <= default.residual * 1.01)
    assert np.all(np.abs(default.torque) <= np.array(LIMITS) * (1 + 1e-6))


def test_default_call_takes_the_fast_path(arm, default):
    """The reference problem is large: its stage functions are compiled by default and fatrop solves it
    (IPOPT without a C compiler)."""
    from flexmanip import codegen

    nlp = default.method.transcribe(ocp.RestToRest(arm, START, GOAL, T, torque_limit=LIMITS))
    assert nlp.large and default.method.intervals == nlp.intervals
    compiled = codegen.find_compiler() is not None and codegen.compile_enabled("auto")
    assert default.solver == ("fatrop" if compiled else "ipopt"), default.message


def test_uncorrected_optimiser_model_already_beats_zvd(arm, default):
    raw = ocp.RestToRest(arm, START, GOAL, T, torque_limit=LIMITS).solve(correction=ocp.FullModelCorrection(max_rounds=0))
    assert raw.optimizer_success
    r = ocp.residual_vibration(arm, raw.profile, T, goal=GOAL)
    zvd = ocp.residual_vibration(arm, ocp.shaped_move(arm, START, GOAL, T, shaper="zvd"), T, goal=GOAL)
    assert r.peak_tip_deflection[1] < zvd.peak_tip_deflection[1]


def test_active_tip_bound_holds_on_the_full_model(arm, default):
    bound = 0.9 * default.check.peak_tip_deflection
    s = ocp.RestToRest(arm, START, GOAL, T, torque_limit=LIMITS, tip_deflection_limit=bound).solve()
    assert s.success, s.message
    assert np.all(s.check.peak_tip_deflection <= 1.05 * bound)
    assert s.residual <= 1e-6


def test_minimum_time_move_is_at_rest_on_the_full_model(arm):
    """The free-time problem starts from a fast rigid-arm move (ocp.collocation.CollocationNLP._rigid_minimum_time).

    Measured: 0.542 s; the rigid arm's free-time problem on 40 intervals stops at 0.601 s, a local optimum
    (the rigid arm driven by the 0.542 s torque ends within 6 mrad of the goal), and from the unshaped guess
    the flexible problem stopped at 0.610 s.  At 0.542 s the optimiser model's move leaves 7.8e-7 m in the
    full model's modes 3 and 4; the fixed-time solve of that time on one mode more per end brings it to rest
    (CollocationNLP._at_rest_in_time).  The duration check is a check of the optimiser's quality,
    not of physics; the reference is an independent run of the full model after the move.
    """
    s = ocp.RestToRest(arm, START, GOAL, T, torque_limit=LIMITS, free_time=True).solve()
    assert s.success and s.residual <= s.rest_tolerance, s.message        # at rest at the default tolerance
    rigid = ocp.RestToRest(ocp.baselines.rigid_model(arm), START, GOAL, T, torque_limit=LIMITS, free_time=True,
                           intervals=40).solve(correction=ocp.FullModelCorrection(max_rounds=0))
    assert s.duration <= 1.05 * rigid.duration
    rv = ocp.residual_vibration(arm, s.profile, s.duration, goal=GOAL, rtol=1e-9, atol=1e-11)
    assert np.all(rv.peak_tip_deflection <= s.rest_tolerance) and rv.end_effector_error <= 1e-6
    assert np.allclose(rv.final_theta, GOAL, atol=1e-5)
    assert np.all(np.abs(rv.simulation.u).max(axis=0) <= np.asarray(LIMITS) * (1 + 1e-9))

@pytest.mark.parametrize("method, solver", [(ocp.Collocation(), "ipopt"), (ocp.Collocation(), "fatrop"),
                                            (ocp.SmoothTrajectory(), "ipopt")],
                         ids=["collocation-ipopt", "collocation-fatrop", "smooth-ipopt"])
def test_reference_problem_through_the_other_methods_and_solvers(arm, default, method, solver):
    """The same problem through each method and solver named (the default call picks its own): at rest on
    the full model, measured independently over the settle window, and ten times better than ZVD."""
    s = ocp.RestToRest(arm, START, GOAL, T, torque_limit=LIMITS).solve(solver, method=method)
    assert s.success, s.message
    r = ocp.residual_vibration(arm, s.profile, T, goal=GOAL)
    zvd = ocp.residual_vibration(arm, ocp.shaped_move(arm, START, GOAL, T, shaper="zvd"), T, goal=GOAL)
    assert r.peak_tip_deflection[1] <= 0.1 * zvd.peak_tip_deflection[1]
    assert np.all(r.peak_tip_deflection <= s.residual * 1.01) and r.end_effector_error <= 1e-6
    assert np.all(np.abs(s.torque) <= np.array(LIMITS) * (1 + 1e-6))


def test_default_call_under_gravity_hanging_to_horizontal():
    """Under gravity the fixed-point correction contracted by only ~0.7 per round (8.3e-6 m after 5); with
    Anderson mixing the default call ends at rest: checked over the settle window on the full model."""
    arm = fm.FlexibleManipulator(fm.ManipulatorParams.paper(payload=True))
    start, goal = (-math.pi / 2, 0.0), (0.0, 0.0)
    s = ocp.RestToRest(arm, start, goal, T, torque_limit=LIMITS).solve()
    assert s.success, s.message
    r = ocp.residual_vibration(arm, s.profile, T, goal=goal, x0=fm.static_equilibrium(arm, start).x)
    assert np.all(r.peak_tip_deflection <= s.residual * 1.01) and r.end_effector_error <= 1e-6
