"""Accuracy, not tolerance (flexmanip.integrators): what accuracy= delivers, the auto choice, the fall-back."""

import dataclasses
import math
import warnings

import numpy as np
import pytest

import flexmanip as fm
from flexmanip import codegen
from flexmanip.integrators import DEFAULT_ACCURACY, choose, selection, tolerances

TORQUE = fm.Sine([2.0, 1.0], 2.0)          # the benchmark problem's torque, tau = (2, 1) sin 4 pi t
T_END = 0.3


@pytest.fixture(scope="module")
def paper():
    """The paper arm with payload hanging under gravity (the benchmark problem), its tight reference."""
    model = fm.FlexibleManipulator(fm.ManipulatorParams.paper(payload=True))
    x0 = fm.static_equilibrium(model, [-math.pi / 2, 0.0]).x
    t = np.linspace(0.0, T_END, 301)
    ref = fm.simulate(model, t, TORQUE, x0=x0, integrator="cvodes", rtol=1e-11, atol=1e-13, max_num_steps=10**7)
    assert ref.success
    return model, x0, t, ref


def _tip_error(res, ref) -> float:
    assert res.success and res.t.size == ref.t.size, res.message
    return float(np.max(np.abs(res.tip_deflection - ref.tip_deflection)) / np.max(np.abs(ref.tip_deflection)))


@pytest.mark.parametrize("integrator, accuracy", [("radau", 1e-3), ("radau", 1e-5), ("radau", 1e-7),
                                                  ("cvodes", 1e-4), ("cvodes", 1e-6), ("idas", 1e-3)])
def test_accuracy_is_delivered_by_every_integrator(paper, integrator, accuracy):
    model, x0, t, ref = paper
    res = fm.simulate(model, t, TORQUE, x0=x0, integrator=integrator, accuracy=accuracy)
    assert res.metadata["integrator"] == integrator and res.metadata["accuracy"] == accuracy
    err = _tip_error(res, ref)
    assert err <= accuracy
    if integrator == "radau":               # and not by a wasteful setting: Radau's step follows the accuracy
        assert err >= accuracy / 30


def test_the_default_is_radau_at_the_default_accuracy_and_keeps_the_joint_vibration(paper):
    """Default fm.simulate: Radau, tip error <= DEFAULT_ACCURACY, the joint-torsion vibration not damped away."""
    model, x0, t, ref = paper
    tt = np.linspace(0.0, T_END, 3001)          # resolves the ~460 Hz joint mode
    tight = fm.simulate(model, tt, TORQUE, x0=x0, integrator="cvodes", rtol=1e-11, atol=1e-13,
                        max_num_steps=10**7)
    res = fm.simulate(model, tt, TORQUE, x0=x0)
    assert res.metadata["integrator"] == "radau" and res.metadata["accuracy"] == DEFAULT_ACCURACY
    err = float(np.max(np.abs(res.tip_deflection - tight.tip_deflection)) / np.max(np.abs(tight.tip_deflection)))
    assert err <= DEFAULT_ACCURACY
    from flexmanip.paper import dominant_frequency, joint_mode_bracket

    band = joint_mode_bracket(model.params)
    f_ref, a_ref = dominant_frequency(tt, tight["theta1_dot"], band)
    f, a = dominant_frequency(tt, res["theta1_dot"], band)
    assert f == pytest.approx(f_ref, rel=1e-2) and a == pytest.approx(a_ref, rel=0.05)


def test_energy_is_conserved_with_the_default(one_link_arm):
    """Free vibration without torque or damping: the default run keeps the energy (Radau only removes what
    it does not resolve, which is far below the asked accuracy here)."""
    arm = one_link_arm
    x0 = arm.rest_state([0.0])
    x0[arm.elastic_indices[0][-2]] = 2e-3                       # tip deflected 2 mm, released
    t = np.linspace(0.0, 1.0, 501)
    res = fm.simulate(arm, t, None, x0=x0)
    assert res.success and res.metadata["integrator"] == "radau"
    E = np.asarray(arm.energy(res.x.T)).ravel()
    assert np.max(np.abs(E - E[0])) <= 1e-3 * E[0]
    assert E.max() <= E[0] * (1 + 1e-5)                         # L-stable: no energy is gained
    # what is lost is the unresolved high modes' share: it shrinks as the accuracy asked tightens
    tight = fm.simulate(arm, t, None, x0=x0, accuracy=1e-6)
    E_t = np.asarray(arm.energy(tight.x.T)).ravel()
    assert np.max(np.abs(E_t - E_t[0])) <= 0.1 * np.max(np.abs(E - E[0]))


def test_expert_tolerances_and_their_rules(paper):
    model, x0, t, _ = paper
    short = t[:11]
    r = fm.simulate(model, short, TORQUE, x0=x0, rtol=1e-7)      # tolerances without integrator: CVODES's
    assert r.metadata["integrator"] == "cvodes" and r.metadata["rtol"] == 1e-7 and r.metadata["atol"] == 1e-9
    assert r.metadata["accuracy"] is None
    with pytest.raises(ValueError, match="accuracy"):
        fm.simulate(model, short, TORQUE, x0=x0, accuracy=1e-4, rtol=1e-6)
    with pytest.raises(ValueError, match="accuracy"):
        fm.simulate(model, short, TORQUE, x0=x0, accuracy=0.5)
    with pytest.raises(ValueError, match="accuracy"):
        fm.simulate(model, short, TORQUE, x0=x0, accuracy=-1e-3)
    with pytest.raises(ValueError, match="integrator"):
        fm.simulate(model, short, TORQUE, x0=x0, integrator="rk4")
    with pytest.raises(ValueError, match="options"):            # SUNDIALS options need a SUNDIALS integrator
        fm.simulate(model, short, TORQUE, x0=x0, max_order=2)
    assert fm.simulate(model, short, TORQUE, x0=x0, integrator="cvodes", max_order=3).success


def test_tolerances_follow_the_measured_table():
    for kind, rows in selection.DELIVERED.items():
        for n_el, table in rows.items():
            rt = [tolerances(kind, a, n_el)["rtol"] for a in (1e-2, 1e-4, 1e-6, 1e-8)]
            assert all(b <= a for a, b in zip(rt, rt[1:]))       # tighter accuracy, tighter tolerance
            for rtol, delivered in table:
                if delivered < table[0][1] and delivered * math.sqrt(3) >= selection.ACCURACY_RANGE[0]:
                    got = tolerances(kind, delivered * math.sqrt(3), n_el)["rtol"]   # aims at accuracy / sqrt(3)
                    assert got == pytest.approx(rtol, rel=1e-9)
    # a finer mesh than any measured uses the finest row; a coarser one the coarsest
    assert tolerances("radau", 1e-6, 8) == tolerances("radau", 1e-6, 4)
    assert tolerances("radau", 1e-6, 1) == tolerances("radau", 1e-6, 2)
    assert tolerances("radau", 1e-4)["atol"] == pytest.approx(tolerances("radau", 1e-4)["rtol"] * 1e-2)
    for bad in (0.1, 1e-12, "1e-3", True, math.nan):
        with pytest.raises((ValueError, TypeError), match="accuracy"):
            tolerances("radau", bad)


def _fresh_arm(stiffness=1500.0):
    p = fm.ManipulatorParams.paper(payload=True)
    p = dataclasses.replace(p, links=p.links[:1], joints=p.joints[:1], gravity=0.0).with_joints(stiffness=stiffness)
    return fm.FlexibleManipulator(p)


def test_without_a_compiler_auto_falls_back_to_cvodes_with_one_warning(monkeypatch):
    arm = _fresh_arm()
    monkeypatch.setattr(codegen, "find_compiler", lambda: None)
    t = np.linspace(0.0, 0.2, 101)
    ref = fm.simulate(arm, t, fm.Sine([0.5], 3.0), integrator="cvodes", rtol=1e-11, atol=1e-13)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        runs = [fm.simulate(arm, t, fm.Sine([0.5], 3.0), accuracy=1e-4) for _ in range(3)]
        named = fm.simulate(arm, t[:5], fm.Sine([0.5], 3.0), integrator="radau")
    mine = [w for w in caught if issubclass(w.category, codegen.CompilationWarning) and "Radau" in str(w.message)]
    assert len(mine) == 1, [str(w.message) for w in caught]
    assert "no C compiler" in str(mine[0].message)
    for r in runs + [named]:
        assert r.success and r.metadata["integrator"] == "cvodes" and r.metadata["fallback"]
    assert _tip_error(runs[0], ref) <= 1e-4                      # the same accuracy, from CVODES
    other = _fresh_arm(1700.0)                                   # another model: its own warning
    with pytest.warns(codegen.CompilationWarning, match="Radau"):
        fm.simulate(other, t[:5], fm.Sine([0.5], 3.0))


def test_a_failed_compilation_is_tried_once_and_falls_back(monkeypatch):
    arm = _fresh_arm(1900.0)
    from flexmanip.integrators import radau

    calls = []

    def broken(model, directory=None):
        calls.append(1)
        raise RuntimeError("compilation failed (cc: error)")

    monkeypatch.setattr(radau, "library", broken)
    with pytest.warns(codegen.CompilationWarning, match="compilation failed"):
        c1 = choose(arm)
    c2 = choose(arm)
    assert c1.integrator == c2.integrator == "cvodes" and len(calls) == 1


def test_closed_loop_and_motion_take_accuracy(one_link_arm):
    arm = one_link_arm
    t = np.linspace(0.0, 0.3, 151)
    move = fm.QuinticMove([0.0], [0.5], 0.3)
    ref = fm.simulate_motion(arm, t, move, integrator="cvodes", rtol=1e-11, atol=1e-13)
    res = fm.simulate_motion(arm, t, move, accuracy=1e-5)
    assert res.metadata["integrator"] == "radau"
    assert _tip_error(res, ref) <= 1e-5
    import casadi as ca

    y = ca.SX.sym("y", 2)
    law = ca.Function("pd", [y], [-20.0 * (y[0] - 0.2) - 2.0 * y[1]])
    cl = fm.simulate_closed_loop(arm, t, law, accuracy=1e-5)
    cl_ref = fm.simulate_closed_loop(arm, t, law, rtol=1e-11, atol=1e-13)
    assert cl.metadata["accuracy"] == 1e-5 and cl.metadata["rtol"] == tolerances("cvodes", 1e-5, 2)["rtol"]
    assert _tip_error(cl, cl_ref) <= 1e-5


def test_compile_switched_off_runs_cvodes_quietly_unless_radau_is_named():
    p = _fresh_arm(2100.0).params
    arm = fm.FlexibleManipulator(p, compile=False)
    t = np.linspace(0.0, 0.05, 11)
    with warnings.catch_warnings():
        warnings.simplefilter("error")                       # the user chose it: no warning
        r = fm.simulate(arm, t, fm.Sine([0.5], 3.0))
    assert r.success and r.metadata["integrator"] == "cvodes" and "switched off" in r.metadata["fallback"]
    with pytest.warns(codegen.CompilationWarning, match="switched off"):
        fm.simulate(arm, t, fm.Sine([0.5], 3.0), integrator="radau")


class _Released(fm.profiles.TorqueProfile):
    """A user's profile with a jump written as a branch (not a piecewise class): 2 N m, then 0 at 0.1234 s."""

    nu = 2

    def __call__(self, t: float) -> np.ndarray:
        return np.full(2, 2.0 if t < 0.1234 else 0.0)

    def casadi_expr(self, t):
        import casadi as ca

        return ca.vertcat(*[ca.if_else(t < 0.1234, 2.0, 0.0)] * 2)


@pytest.mark.parametrize("profile", [fm.Step([1.0, 0.5], 0.1003), fm.Step([1.0, 0.5], [0.1, 0.2]), _Released()],
                         ids=["step between samples", "steps on samples", "branch in a user profile"])
def test_a_jump_in_a_smooth_torque_is_found_and_integrated_exactly(paper, profile):
    """Radau tabulates non-piecewise torques (cubic Hermite every SAMPLE_STEP); a jump inside a sample
    interval was a ramp over it (4 % tip error for the step at 0.1003 s).  Now the jump is located to
    1e-13 s, the steps end on it, and the default run meets its accuracy against CVODES at rtol 1e-11."""
    from flexmanip.integrators.radau import input_table

    model, x0 = paper[0], paper[1]
    t = np.linspace(0.0, 0.4, 401)
    run = fm.simulate(model, t, profile, x0=x0)
    ref = fm.simulate(model, t, profile, x0=x0, integrator="cvodes", rtol=1e-11, atol=1e-13)
    assert run.metadata["integrator"] == "radau"
    err = np.abs(run.tip_deflection - ref.tip_deflection).max() / np.abs(ref.tip_deflection).max()
    assert err <= 3 * DEFAULT_ACCURACY
    jumps = np.unique(np.atleast_1d(getattr(profile, "time", 0.1234)))
    tt, _, breakpoints, _ = input_table(profile, 0.0, 0.4, 2)
    np.testing.assert_allclose(np.sort(breakpoints), jumps, atol=1e-12)
    for tj in jumps:                                   # a duplicate knot: left and right values at the jump
        assert np.sum(np.abs(tt - tj) < 1e-12) == 2


def test_a_smooth_torque_table_has_no_jumps():
    from flexmanip.integrators.radau import input_table

    tt, _, breakpoints, _ = input_table(fm.Sine([2.0, 1.0], 25.0), 0.0, 1.0, 2)      # 25 Hz, fast but smooth
    assert breakpoints.size == 0 and np.all(np.diff(tt) > 0)
