"""The paper's findings (design notes §5), checked on simulations of the study.

The cases are those of :mod:`flexmanip.paper` (sine torques at 1 Hz on the
Table 1 arm, hanging in a vertical plane), run for half a torque period: the
first swing, which the sense-of-rotation findings are judged on, and long
enough (0.5 s, 2 Hz resolution) to resolve the joint modes near 460 Hz.

The sense-of-rotation findings rest on two limits of the linearised rigid arm
(inertia-dominated: the first swing follows M^-1 tau; gravity-dominated: it
follows K^-1 tau); both are checked against the textbook two-link M and K.

Only the findings that hold are asserted.  Those that do not (the "pronounced"
effect of joint flexibility on the tip deflections, a lower *dominant* tip
vibration frequency with payload, the reversal of link 2 with payload) are
discussed in ``notebooks/01_paper_reproduction.ipynb``.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import flexmanip as fm
from flexmanip import paper
from flexmanip.plotting import auto_exaggeration, exaggerated_state

DURATION = 0.5   # first swing of the 1 Hz torques


@pytest.fixture(scope="module")
def study():
    cases = paper.paper_cases()
    results = {name: paper.run_case(case, DURATION) for name, case in cases.items()}
    for name, res in results.items():
        assert res.success, f"{name}: {res.message}"
    return cases, results


@pytest.fixture(scope="module")
def findings(study):
    cases, results = study
    return {f.key: f for f in paper.check_findings(results, cases)}


# --------------------------------------------------------------------------
# analytic ingredients
# --------------------------------------------------------------------------
def test_joint_mode_bracket_matches_rigid_arm_inertia():
    """J_arm of the bracket (hand formula) equals the rigid model's M11 - J_s at theta = 0."""
    p = fm.ManipulatorParams.paper(payload=True)
    f_lo, f_hi = paper.joint_mode_bracket(p)
    k, Js, Jh = 33000.0, 11e-3, 4e-3
    assert f_hi == pytest.approx(math.sqrt(k * (1 / Js + 1 / Jh)) / (2 * math.pi), rel=1e-12)
    J_arm = 1.0 / ((2 * math.pi * f_lo) ** 2 / k - 1 / Js)
    rigid = fm.FlexibleManipulator(p.with_links(n_elements=0).with_joints(stiffness=math.inf))
    M = np.asarray(rigid.mass_matrix(np.zeros(rigid.nq)))
    assert J_arm == pytest.approx(M[0, 0] - Js, rel=1e-9)


def test_dominant_frequency_of_a_known_signal():
    t = np.linspace(0.0, 0.5, 1001)
    y = 0.3 * t + 1e-3 * np.sin(2 * np.pi * 461.3 * t) + 1e-2 * np.sin(2 * np.pi * 55.0 * t)
    f, a = paper.dominant_frequency(t, y, (200.0, 900.0))
    assert f == pytest.approx(461.3, abs=0.5)
    assert a == pytest.approx(1e-3, rel=0.2)
    with pytest.raises(ValueError, match="band"):
        paper.dominant_frequency(t, y, (5000.0, 6000.0))


# --------------------------------------------------------------------------
# findings that hold
# --------------------------------------------------------------------------
def test_joint_flexibility_adds_small_high_frequency_vibration(study, findings):
    """theta1_dot gains a peak inside the analytic joint-mode bracket, absent with rigid
    joints, and the added vibration is small against the motion."""
    _, results = study
    f = findings["joint_flexibility_hf"]
    f_lo, f_hi = paper.joint_mode_bracket(results["ratio2"].params)
    assert f_lo <= f.values["peak_hz"] <= f_hi
    assert f.values["peak_hz"] > 100 * paper.TORQUE_FREQUENCY        # high frequency
    assert f.values["amplitude_ratio"] > 10.0                         # absent without joint flexibility
    assert f.values["relative_size"] < 0.05                           # small amplitude
    # the peak is a natural frequency of the flexible-joint arm that the rigid-joint arm lacks
    nat_f = paper.elastic_frequencies(results["ratio2"].get_model(), results["ratio2"].x[0],
                                       results["ratio2"].u[0])
    nat_r = paper.elastic_frequencies(results["ratio2_rigid_joints"].get_model(),
                                       results["ratio2_rigid_joints"].x[0], results["ratio2_rigid_joints"].u[0])
    resolution = 1.0 / DURATION
    assert np.min(np.abs(nat_f - f.values["peak_hz"])) < resolution
    assert np.min(np.abs(nat_r - f.values["peak_hz"])) > 10 * resolution
    assert f.holds


def test_payload_increases_vibration_amplitude(findings):
    f = findings["payload_amplitude"]
    for i in (1, 2):
        assert f.values[f"ptp_mm_payload_link{i}"] > f.values[f"ptp_mm_link{i}"]
    assert f.holds


def test_payload_lowers_natural_frequencies(findings):
    f = findings["payload_frequency_modes"]
    n = sum(1 for k in f.values if k.endswith("_hz"))
    assert n >= 4
    for j in range(1, n + 1):
        assert f.values[f"f{j}_hz_payload"] < f.values[f"f{j}_hz"]
    assert f.holds


def test_equal_amplitudes_turn_link1_clockwise(findings):
    f = findings["equal_link1_clockwise"]
    assert f.values["first_swing_deg_1"] < 0.0          # link 1 clockwise
    assert f.values["first_swing_deg_2"] > 0.0          # link 2 follows its torque
    assert f.holds


def test_double_torque_on_joint1_turns_both_links_counterclockwise(findings):
    f = findings["ratio2_both_counterclockwise"]
    assert f.values["first_swing_deg_1"] > 0.0
    assert f.values["first_swing_deg_2"] > 0.0
    # tau1 = 2 tau2 nearly balances the reaction of link 2 on link 1
    eq = findings["equal_link1_clockwise"]
    assert abs(f.values["first_swing_deg_1"]) < 0.5 * abs(eq.values["first_swing_deg_1"])
    assert f.holds


# --------------------------------------------------------------------------
# the physics behind the sense-of-rotation findings: two limits, against the
# textbook rigid two-link arm (design notes; notebook section 4)
# --------------------------------------------------------------------------
def _textbook_rigid_arm(payload: bool = False, g: float = 9.81) -> tuple[np.ndarray, np.ndarray]:
    """M and the hanging gravity stiffness K of the straight rigid Table 1 arm, relative angles."""
    r, L, rho, Jh, Js = 0.05, 0.5, 1.4, 4e-3, 11e-3
    mL, JL = (0.5, 1.6e-3) if payload else (0.0, 0.0)
    l1 = r + L
    I_beam = rho * ((r + L) ** 3 - r**3) / 3       # beam about its joint axis
    S_beam = rho * ((r + L) ** 2 - r**2) / 2       # its first moment
    I2 = Jh + Js + I_beam + mL * l1**2 + JL        # everything beyond joint 2, about joint 2
    S2 = S_beam + mL * l1
    m2 = rho * L + mL
    M = np.array([[Js + Jh + I_beam + m2 * l1**2 + 2 * l1 * S2 + I2, I2 + l1 * S2], [I2 + l1 * S2, I2]])
    K = g * np.array([[S_beam + m2 * l1 + S2, S2], [S2, S2]])
    return M, K


def _first_swing(case, configuration, duration):
    p = paper.case_params(case, configuration, n_elements=0).with_joints(stiffness=math.inf)
    model = fm.FlexibleManipulator(p, compile=False)
    res = paper.run_case(case, duration, configuration, model=model, dt=duration / 400)
    assert res.success, res.message
    return paper.swing_sense(res, case.frequency)["first_swing"]


@pytest.mark.parametrize("name", ["equal", "ratio2"])
def test_inertia_dominated_first_swing_follows_inverse_mass_matrix(name):
    """Horizontal plane, small torques: theta(t) = M^-1 A (t/w - sin(w t)/w^2), so the first swing
    is M^-1 A times the mean of that over half a period; link 1 goes clockwise for
    tau1/tau2 < M12/M22 = 2.25 (equal amplitudes and tau1 = 2 tau2 alike)."""
    f = 2.0
    case = paper.paper_cases(amplitude=0.02, frequency=f)[name]
    M, _ = _textbook_rigid_arm()
    w = 2 * np.pi * f
    t = np.linspace(0.0, 0.5 / f, 401)
    shape = np.mean(t / w - np.sin(w * t) / w**2)
    expected = shape * np.linalg.solve(M, np.array(case.amplitude))
    got = _first_swing(case, "horizontal-plane", 0.5 / f)
    assert got == pytest.approx(expected, rel=1e-3)
    assert got[0] < 0 < got[1]


def _linear_response(M, K, A, w, t):
    """Exact response of M th'' + K th = A sin(w t) from rest (K positive definite), by modes."""
    import scipy.linalg

    lam, phi = scipy.linalg.eigh(K, M)                     # mass-normalised modes
    wk = np.sqrt(lam)
    q = (phi.T @ A)[:, None] / (wk**2 - w**2)[:, None] * (np.sin(w * t)[None, :]
                                                          - (w / wk)[:, None] * np.sin(np.outer(wk, t)))
    return (phi @ q).T                                     # (len(t), 2)


def test_gravity_dominated_first_swing_follows_inverse_stiffness():
    """Hanging, slow torques (0.1 Hz, far below the 0.56 Hz pendulum mode): quasi-statically
    theta = K^-1 tau, so tau1 = 2 tau2 turns both links counter-clockwise and equal torques
    leave link 1 nearly at rest (K12 = K22).  The simulated first swing equals the exact
    linear response of the textbook arm."""
    f = 0.1
    cases = paper.paper_cases(amplitude=0.05, frequency=f)
    M, K = _textbook_rigid_arm()
    t = np.linspace(0.0, 0.5 / f, 401)
    for name in ("ratio2", "equal"):
        A = np.array(cases[name].amplitude)
        expected = _linear_response(M, K, A, 2 * np.pi * f, t).mean(axis=0)
        got = _first_swing(cases[name], "hanging", 0.5 / f)
        assert got == pytest.approx(expected, rel=2e-3, abs=1e-6)
    quasi_static = np.linalg.solve(K, np.array(cases["ratio2"].amplitude))
    assert np.all(quasi_static > 0)                        # both counter-clockwise
    assert np.all(_first_swing(cases["ratio2"], "hanging", 0.5 / f) > 0)
    eq = _first_swing(cases["equal"], "hanging", 0.5 / f)
    assert abs(eq[0]) < 0.05 * abs(eq[1])


# --------------------------------------------------------------------------
# the study's API, plots, animation, command line
# --------------------------------------------------------------------------
def test_cases_and_configurations_validate():
    with pytest.raises(ValueError, match="amplitude"):
        paper.paper_cases(amplitude=-1.0)
    with pytest.raises(ValueError, match="configuration"):
        paper.case_params(paper.paper_cases()["equal"], "upside-down")
    case = paper.paper_cases()["payload"]
    assert case.payload and case.amplitude == (2.0, 1.0)
    assert np.allclose(case.torque()(0.25), [2.0, 1.0])
    with pytest.raises(ValueError, match="duration"):
        paper.run_case(case, duration=0.0)


def test_hanging_release_is_an_equilibrium():
    """Released hanging with zero torque, the arm stays put (the 'initial releasing condition')."""
    model = fm.FlexibleManipulator(paper.case_params(paper.paper_cases()["ratio2"]))
    x0 = paper.initial_state(model)
    assert np.allclose(x0[model.theta_indices], [-math.pi / 2, 0.0])
    xdot = np.asarray(model.ode(x0, np.zeros(model.nu))).ravel()
    assert np.max(np.abs(xdot)) < 1e-9


def test_exaggeration_scales_only_deflections(study):
    _, results = study
    res = results["ratio2"]
    model = res.get_model()
    x = res.x[-1]
    xe = exaggerated_state(model, x, 10.0)
    defl = list(model.psi_indices) + [k for link in model.elastic_indices for k in link]
    others = [k for k in range(model.nx) if k not in defl]
    assert np.allclose(xe[defl], 10.0 * x[defl])
    assert np.array_equal(xe[others], x[others])
    assert np.allclose(np.asarray(model.tip_deflection(xe)).ravel(), 10 * np.asarray(model.tip_deflection(x)).ravel())
    f = auto_exaggeration(model, res)
    assert f >= 1 and float(f"{f:.0e}") == f            # a round number
    with pytest.raises(ValueError, match="exaggeration"):
        exaggerated_state(model, x, 0.0)


def test_plots_and_animation(study, tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    from flexmanip import plotting as pl
    from flexmanip.animation import animate

    _, results = study
    res = results["payload"]
    model = res.get_model()
    path = pl.save_figure(pl.plot_overview(res, title="test"), tmp_path / "overview.png")
    assert path.stat().st_size > 10_000
    with pytest.raises(ValueError, match="torsional"):
        pl.plot_torsion(results["ratio2_rigid_joints"], 1)
    gif = animate(model, res, tmp_path / "arm.gif", max_frames=4, dpi=40)
    assert gif.read_bytes()[:6] in (b"GIF89a", b"GIF87a")
    with pytest.raises(ValueError, match="gif"):
        animate(model, res, tmp_path / "arm.avi")


def test_cli_paper_writes_figures_and_data(tmp_path):
    from flexmanip.cli import main

    out = tmp_path / "paper"
    assert main(["paper", "--out", str(out), "--duration", "0.2", "--quiet"]) == 0
    for case in ("equal", "ratio2", "payload"):
        for name in ("torques", "angles", "velocities", "tip_deflections", "torsion", "configuration", "overview"):
            assert (out / case / f"{name}.png").stat().st_size > 5_000
        header = (out / case / "figures.csv").read_text().splitlines()[1].split(",")
        assert header[:3] == ["t", "tau1", "tau2"] and "tip_deflection2" in header and "psi1_dot" in header
    assert (out / "findings_joint_flexibility.png").exists() and (out / "findings_payload.png").exists()
    text = (out / "findings.md").read_text()
    assert "sin(2 pi 1 t)" in text and "| finding (paper) | holds |" in text


def test_payload_figure_compares_the_arms_per_unit_torque(study):
    """findings_payload.png divides each run's tip deflection by its own torque amplitude (as findings.md)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    _, results = study
    r0, r1 = results["ratio2"], results["payload"]
    fig = paper.plot_payload_effect(r0, r1)
    for i, ax in enumerate(fig.axes):
        assert "/(N m)" in ax.get_ylabel()
        for line, r in zip(ax.lines, (r0, r1)):
            expected = 1e3 * r.tip_deflection[:, i] / np.max(np.abs(r.u[:, 0]))
            np.testing.assert_allclose(line.get_ydata(), expected)
    plt.close(fig)


def test_titles_are_mathtext():
    for case in paper.paper_cases().values():
        assert "tau_1 = 2 tau2" not in case.title and "$" in case.title
        label = case.label()
        assert r"\tau_1" in label and r"\sin(2\pi" in label and "N m" in label
        assert "sin(2 pi" in case.describe()           # findings.md and the CSV keep the plain text


def test_worker_processes_reproduce_the_single_process_study(tmp_path):
    """The cases run in worker processes give the same results and findings as in one process."""
    cases = {k: v for k, v in paper.paper_cases().items() if k in ("ratio2", "ratio2_rigid_joints")}
    one = paper.run_paper(tmp_path / "one", 0.05, cases=cases, figures=False, workers=1, log=None)
    two = paper.run_paper(tmp_path / "two", 0.05, cases=cases, figures=False, workers=2, log=None)
    assert list(two.results) == list(cases)
    for name in cases:
        np.testing.assert_array_equal(one.results[name].x, two.results[name].x)
        assert set(two.timings[name]) == {"build", "simulate", "write"}
    assert [(f.key, f.holds, f.values) for f in one.findings] == [(f.key, f.holds, f.values) for f in two.findings]
    with pytest.raises(ValueError, match="workers"):
        paper.run_paper(tmp_path / "bad", 0.05, cases=cases, workers=0, log=None)
