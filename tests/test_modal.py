"""Natural frequencies of the FEM model against independent beam-theory references.

Every reference value is computed here by root-finding on an analytic
frequency equation (``references.py``, which imports nothing from flexmanip)
or taken from a published table; none comes from the finite-element model.
Tolerance: with 8 elements per link the first three frequencies are within
0.1 % of the reference (the issue's acceptance criterion).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import numpy as np
import pytest

import flexmanip as fm
from flexmanip.modal import PARTS, modal_analysis, part_mass_matrices

try:  # tests/ as a package or as a plain directory on sys.path
    from . import references as ref
except ImportError:  # pragma: no cover - depends on how pytest imports
    import references as ref

# Table 1 of the paper (Nahvi & Ahmadi)
EI, RHO, L, R_H, J_H = 270.0, 1.4, 0.5, 0.05, 4e-3
K_T, J_S, M_L, J_L = 33000.0, 11e-3, 0.5, 1.6e-3
SCALE = math.sqrt(EI / (RHO * L**4))  # omega = lambda * SCALE
RTOL = 1e-3


@functools.lru_cache(maxsize=None)
def single_link(n_elements: int = 8, stiffness: float = math.inf, tip_mass: float = 0.0,
                tip_inertia: float = 0.0, hub_radius: float = R_H, stiffening: bool = True
                ) -> fm.FlexibleManipulator:
    """One link on a hub, horizontal plane (no gravity)."""
    p = fm.ManipulatorParams(
        links=(fm.LinkParams(L, RHO, EI, n_elements=n_elements, hub_radius=hub_radius, hub_inertia=J_H),),
        joints=(fm.JointParams(stiffness=stiffness, shaft_inertia=J_S),),
        payload=fm.Payload(tip_mass, tip_inertia),
        gravity=0.0,
        stiffening=stiffening,
    )
    return fm.FlexibleManipulator(p)


# ----------------------------------------------------------------------
# clamped-free beam
# ----------------------------------------------------------------------
def test_clamped_free_first_four_modes():
    w_ref = ref.clamped_free_frequencies(EI, RHO, L, n_modes=4)
    w = fm.natural_frequencies(single_link(8), lock_motors=True)
    assert w.size == 16                                    # 8 elements x 2 dofs, hub held
    np.testing.assert_allclose(w[:3], w_ref[:3], rtol=RTOL)
    # fourth mode: converging from above, within 0.3 % at 8 elements (error ~ h^4)
    assert 0.0 < w[3] / w_ref[3] - 1.0 < 3e-3


def test_clamped_free_convergence_rate_is_fourth_order():
    """Hermite cubics with consistent mass: eigenvalue error ~ h^4, from above (Rayleigh-Ritz)."""
    w_ref = ref.clamped_free_frequencies(EI, RHO, L, n_modes=3)
    errs = np.array([fm.natural_frequencies(single_link(n), lock_motors=True)[:3] / w_ref - 1.0
                     for n in (2, 4, 8, 16)])
    assert np.all(errs > 0.0)                              # upper bounds
    rates = np.log2(errs[:-1] / errs[1:])                  # observed order per halving of h
    # asymptotic range: 8 -> 16 elements for all three modes, mode 1 already from 4 -> 8
    np.testing.assert_allclose(rates[-1], 4.0, atol=0.1)
    np.testing.assert_allclose(rates[1:, 0], 4.0, atol=0.1)
    # once resolved (n >= 4) every mode approaches the rate from below
    assert np.all(rates[2] > rates[1])


def test_clamped_free_hub_radius_and_stiffening_do_not_matter_at_rest():
    """Clamped at the rim of a held hub: r_h and the (unloaded) stiffening drop out."""
    w_ref = ref.clamped_free_frequencies(EI, RHO, L, n_modes=3)
    for model in (single_link(8, hub_radius=0.0), single_link(8, stiffening=False)):
        np.testing.assert_allclose(fm.natural_frequencies(model, lock_motors=True)[:3], w_ref, rtol=RTOL)


def test_tip_mass_and_rotary_inertia():
    w_ref = ref.clamped_free_tip_mass_frequencies(EI, RHO, L, M_L, J_L, n_modes=3)
    w = fm.natural_frequencies(single_link(8, tip_mass=M_L, tip_inertia=J_L), lock_motors=True)
    np.testing.assert_allclose(w[:3], w_ref, rtol=RTOL)


def test_tip_mass_blevins_table():
    """Blevins Table 8-2: M = rho L, no rotary inertia -> first bL = 1.2479 (4 digits)."""
    w = fm.natural_frequencies(single_link(8, tip_mass=RHO * L), lock_motors=True)
    beta1 = math.sqrt(w[0] / SCALE)
    assert beta1 == pytest.approx(ref.BLEVINS_TIP_MASS_BETA1, abs=1e-4)


# ----------------------------------------------------------------------
# hub + flexible joint + beam (Table 1 values)
# ----------------------------------------------------------------------
@pytest.mark.parametrize("locked", [True, False], ids=["motor-locked", "motor-free"])
@pytest.mark.parametrize("payload", [False, True], ids=["no-payload", "payload"])
def test_hub_joint_beam(locked, payload):
    mL, JL = (M_L, J_L) if payload else (0.0, 0.0)
    w_ref = ref.hub_joint_beam_frequencies(EI, RHO, L, R_H, J_H, K_T, J_S, mL, JL,
                                           motor_locked=locked, n_modes=3)
    res = modal_analysis(single_link(8, K_T, mL, JL), lock_motors=locked)
    np.testing.assert_allclose(res.frequencies[:3], w_ref, rtol=RTOL)
    assert res.n_rigid == (0 if locked else 1)             # the free shaft's rigid-body mode


def test_joint_flexibility_adds_a_mode():
    """A flexible joint adds one mode: the locked flexible-joint arm has one more than the rigid-joint one."""
    rigid = fm.natural_frequencies(single_link(8), lock_motors=True)
    flex = fm.natural_frequencies(single_link(8, K_T), lock_motors=True)
    assert flex.size == rigid.size + 1
    # interlacing: adding the spring-hub dof lowers every frequency below the clamped ones
    assert np.all(flex[:-1] < rigid)


# ----------------------------------------------------------------------
# rigid-link limit of the joint mode
# ----------------------------------------------------------------------
@pytest.mark.parametrize("locked", [False, True], ids=["motor-free", "motor-locked"])
def test_rigid_link_joint_mode(locked):
    model = single_link(0, K_T, M_L, J_L)                  # rigid link, flexible joint
    res = modal_analysis(model, lock_motors=locked)
    w_ref = ref.rigid_joint_mode_frequency(RHO, L, R_H, J_H, K_T, J_S, M_L, J_L, motor_locked=locked)
    assert res.frequencies.size == 1
    assert res.frequencies[0] == pytest.approx(w_ref, rel=1e-10)
    if not locked:
        # two inertias on a spring counter-rotate with J_s w_s = -J_load w_h: the shaft holds
        # J_load / (J_s + J_load) of the kinetic energy, each load part its inertia's fraction of the rest
        j_load = ref.load_inertia(RHO, L, R_H, J_H, M_L, J_L)
        load = J_S / (J_S + j_load)
        sh = {k: v[0] for k, v in res.energy_shares.items()}
        assert sh["motor"] == pytest.approx(j_load / (J_S + j_load), rel=1e-9)
        assert sh["hub"] == pytest.approx(load * J_H / j_load, rel=1e-9)
        assert sh["payload"] == pytest.approx(load * (M_L * (R_H + L) ** 2 + J_L) / j_load, rel=1e-9)
        j_rod = RHO * ((R_H + L) ** 3 - R_H**3) / 3.0
        assert sh["link"] == pytest.approx(load * j_rod / j_load, rel=1e-9)


def test_joint_mode_tends_to_rigid_limit_as_EI_grows():
    """EI -> inf: the flexible-link model's joint mode tends to sqrt(k_t (1/J_s + 1/J_load))."""
    w_ref = ref.rigid_joint_mode_frequency(RHO, L, R_H, J_H, K_T, J_S, M_L, J_L)
    p = single_link(4, K_T, M_L, J_L).params.with_links(EI=EI * 1e5)
    w = fm.natural_frequencies(fm.FlexibleManipulator(p))
    assert w[0] == pytest.approx(w_ref, rel=2e-4)          # beam compliance ~ 1e-5 of the joint's


# ----------------------------------------------------------------------
# rotating cantilever, in-plane
# ----------------------------------------------------------------------
@pytest.mark.parametrize("gamma", [1.0, 3.0, 5.0, 10.0])
@pytest.mark.parametrize("hub_radius", [0.0, R_H])
def test_rotating_cantilever_inplane(gamma, hub_radius):
    spin = gamma * SCALE
    w_ref = ref.rotating_cantilever_inplane_frequencies(EI, RHO, L, hub_radius, spin, n_modes=3)
    res = modal_analysis(single_link(8, hub_radius=hub_radius), spin_rate=spin)
    np.testing.assert_allclose(res.frequencies[:3], w_ref, rtol=RTOL)
    assert res.x[single_link(8).nq] == spin                 # theta1_dot of the steady spin


def test_rotating_cantilever_published_table():
    """Wright et al. (1982) / Yoo & Shin (1998) flapwise table, in-plane via lambda^2 = lambda_flap^2 - gamma^2."""
    model = single_link(8, hub_radius=0.0)
    for gamma, lam_flap in ref.ROTATING_CANTILEVER_FLAP_TABLE.items():
        lam_ref = np.sqrt(np.asarray(lam_flap) ** 2 - gamma**2)
        lam = fm.natural_frequencies(model, spin_rate=gamma * SCALE)[:2] / SCALE
        np.testing.assert_allclose(lam, lam_ref, rtol=RTOL, err_msg=f"gamma = {gamma}")


def test_spin_without_stiffening_softens():
    """Without the foreshortening only the -Omega^2 softening remains: omega^2 = omega_0^2 - Omega^2."""
    model = single_link(8, hub_radius=0.0, stiffening=False)
    w0 = fm.natural_frequencies(model, lock_motors=True)[:3]
    spin = 1.5 * SCALE
    w = fm.natural_frequencies(model, spin_rate=spin)[:3]
    np.testing.assert_allclose(w**2, w0**2 - spin**2, rtol=1e-9)


def test_spin_steady_deflection_of_flexible_joint_hub():
    """Spinning, the free coordinates sit at a relative equilibrium (Newton converged)."""
    model = single_link(4, K_T, M_L, J_L)
    res = modal_analysis(model, spin_rate=30.0)
    assert res.residual < 1e-8
    assert res.frequencies.size == model.nq - 1            # theta1 prescribed, nothing rigid


# ----------------------------------------------------------------------
# two-link arm, gravity, energy shares, API
# ----------------------------------------------------------------------
@functools.lru_cache(maxsize=None)
def paper_model(payload: bool) -> fm.FlexibleManipulator:
    return fm.FlexibleManipulator(fm.ManipulatorParams.paper(payload=payload))


def test_paper_defaults_with_gravity():
    """Default: the static equilibrium under gravity at theta = 0, shafts free under their holding torques."""
    model = paper_model(True)
    res = modal_analysis(model)
    eq = fm.static_equilibrium(model)
    np.testing.assert_allclose(res.x, eq.x, atol=1e-12)
    np.testing.assert_allclose(res.u, eq.u, rtol=1e-9)
    # two shafts -> two rigid-body modes; gravity makes them very slow pendulums (sag below the axes)
    assert res.n_rigid == 2 and res.rigid_frequencies.size == 2
    assert np.all(res.rigid_frequencies < 2 * np.pi * 1.0)
    assert res.frequencies.size == model.nq - 2
    assert np.all(np.diff(res.frequencies) > 0)
    assert np.all(res.strain_shares > 0.9)
    np.testing.assert_allclose(fm.natural_frequencies(model), res.frequencies)


def test_gravity_pendulum_is_a_rigid_body_mode():
    """A rigid link hanging under gravity: compound pendulum omega^2 = g S / I (about the shaft)."""
    p = fm.ManipulatorParams(
        links=(fm.LinkParams(L, RHO, EI, n_elements=0, hub_radius=R_H, hub_inertia=J_H),),
        joints=(fm.JointParams(shaft_inertia=J_S),), payload=fm.Payload(M_L, J_L), gravity=9.81)
    model = fm.FlexibleManipulator(p)
    res = modal_analysis(model, x=model.rest_state([-math.pi / 2]))
    S = RHO * ((R_H + L) ** 2 - R_H**2) / 2 + M_L * (R_H + L)
    I = J_S + ref.load_inertia(RHO, L, R_H, J_H, M_L, J_L)
    assert res.frequencies.size == 0
    assert res.rigid_frequencies[0] == pytest.approx(math.sqrt(9.81 * S / I), rel=1e-10)
    # upright the pendulum is unstable: a warning and its growth rate
    with pytest.warns(RuntimeWarning, match="unstable"):
        up = modal_analysis(model, x=model.rest_state([math.pi / 2]))
    assert up.unstable_rates[0] == pytest.approx(math.sqrt(9.81 * S / I), rel=1e-10)


def test_payload_lowers_frequencies_of_paper_arm():
    w0 = fm.natural_frequencies(paper_model(False), lock_motors=True)
    w1 = fm.natural_frequencies(paper_model(True), lock_motors=True)
    assert np.all(w1[:6] < w0[:6])


def test_energy_shares_sum_to_one_and_mass_matrix_split():
    model = paper_model(True)
    res = modal_analysis(model, lock_motors=False)
    total = sum(res.energy_shares[p] for p in PARTS)
    np.testing.assert_allclose(total, 1.0, atol=1e-12)
    for p in PARTS:
        assert np.all(res.energy_shares[p] > -1e-12)
    parts = part_mass_matrices(model, res.x)
    # each part is a kinetic energy: positive semi-definite (link part is the remainder)
    for p in PARTS:
        assert np.linalg.eigvalsh(parts[p]).min() > -1e-12
    # modes are mass-normalised and M-orthogonal
    M = np.asarray(model.mass_matrix(res.x[: model.nq]))
    np.testing.assert_allclose(res.modes.T @ M @ res.modes, np.eye(res.n_modes), atol=1e-9)


def test_link_share_matches_beam_kinetic_energy_from_parameter_variant():
    """Independent check of the remainder: doubling rho changes M by exactly the beams' part."""
    model = paper_model(True)
    x = fm.static_equilibrium(model).x
    p2 = model.params.with_links(mass_per_length=2 * RHO)
    M1 = np.asarray(model.mass_matrix(x[: model.nq]))
    M2 = np.asarray(fm.FlexibleManipulator(p2).mass_matrix(x[: model.nq]))
    np.testing.assert_allclose(part_mass_matrices(model, x)["link"], M2 - M1, atol=1e-12)


def test_bad_input():
    model = single_link(2)
    with pytest.raises(ValueError, match="gravity"):
        fm.natural_frequencies(paper_model(False), spin_rate=3.0)
    with pytest.raises(ValueError, match="u given without x"):
        fm.natural_frequencies(model, u=[0.0])
    with pytest.raises(ValueError, match="x must be"):
        fm.natural_frequencies(model, x=[0.0, 1.0])
    with pytest.raises(ValueError, match="zero_tol"):
        modal_analysis(model, zero_tol=2.0)
    with pytest.raises(ValueError, match="n_modes"):
        modal_analysis(model, n_modes=0)
    with pytest.raises(TypeError, match="spin_rate"):
        modal_analysis(model, spin_rate="fast")
    with pytest.raises(TypeError, match="model"):
        fm.natural_frequencies("arm")


def test_table_and_n_modes():
    res = modal_analysis(single_link(4, K_T), n_modes=3)
    assert res.frequencies.size == 3 and res.modes.shape == (single_link(4, K_T).nq, 3)
    text = res.table()
    assert "f [Hz]" in text and len(text.splitlines()) == 2 + 3


@pytest.mark.parametrize("argv", [["modes", "--n", "3"], ["modes", "--payload", "--lock-motors", "--n", "3"]])
def test_cli_modes(argv, capsys):
    from flexmanip.cli import main

    assert main(argv) == 0
    out = capsys.readouterr().out
    assert "f [Hz]" in out and "payload" in out
    rows = [line.split() for line in out.splitlines() if line.strip()[:1].isdigit()]
    assert len(rows) == 3
    freqs = [float(r[1]) for r in rows]
    params = fm.ManipulatorParams.paper(payload="--payload" in argv)
    expected = fm.natural_frequencies(paper_model("--payload" in argv), lock_motors="--lock-motors" in argv)
    assert params == paper_model("--payload" in argv).params
    np.testing.assert_allclose(freqs, expected[:3] / (2 * np.pi), atol=1e-3)


def test_cli_modes_spin_needs_no_gravity():
    from flexmanip.cli import main

    with pytest.raises(SystemExit, match="no-gravity"):
        main(["modes", "--spin", "10"])


def test_gyroscopic_mode_follows_the_nonlinear_motion():
    """Bent arm spinning (elbow held at 90 deg): the in-plane motions couple through Coriolis forces,
    the modes are complex. Started on a mode with a small amplitude, the nonlinear rotating-frame
    equations (integrated from M and f, no linearisation) follow Re(phi exp(i omega t)) for two periods.
    Dropping the gyroscopic matrix would shift this mode's frequency by 3 % (phase error ~0.4 rad)."""
    from scipy.integrate import solve_ivp

    p = dataclasses.replace(fm.ManipulatorParams.paper(payload=True, n_elements=1), gravity=0.0)
    model = fm.FlexibleManipulator(p.with_joints(stiffness=math.inf))
    spin = 20.0
    res = modal_analysis(model, x=model.rest_state([0.0, math.pi / 2]), lock_motors=True, spin_rate=spin)
    assert np.iscomplexobj(res.modes) and res.residual < 1e-9
    nq, free = model.nq, res.free_indices
    k = 1
    w, phi = res.frequencies[k], res.modes[:, k]
    amp = 1e-4 / np.max(np.abs(phi))
    x0 = res.x.copy()
    x0[:nq] += amp * np.real(phi)
    x0[nq:] += amp * np.real(1j * w * phi)

    def rhs(t, x):  # theta1 = spin * t prescribed, theta2 held: the free rows of M qdd = f
        M = np.asarray(model.mass_matrix(x[:nq]))
        f = np.asarray(model.force(x, res.u)).ravel()
        qdd = np.zeros(nq)
        qdd[free] = np.linalg.solve(M[np.ix_(free, free)], f[free])
        return np.concatenate([x[nq:], qdd])

    period = 2 * np.pi / w
    sol = solve_ivp(rhs, (0.0, 2 * period), x0, method="DOP853", rtol=1e-9, atol=1e-12, dense_output=True)
    assert sol.success
    t = np.linspace(0.0, 2 * period, 40)
    predicted = res.x[:nq, None] + amp * np.real(phi[:, None] * np.exp(1j * w * t))
    err = np.abs(sol.sol(t)[:nq][free] - predicted[free]).max() / (amp * np.abs(phi).max())
    assert err < 1e-3


def test_mode_shapes_match_clamped_free_eigenfunctions():
    """Drawn mode shapes (linear image on the centerline) vs the analytic cantilever eigenfunctions."""
    from flexmanip.plotting_modes import mode_displacement

    res = modal_analysis(single_link(8), lock_motors=True, n_modes=3)
    for k, bl in enumerate(ref.CLAMPED_FREE_BETA_L[:3]):
        base, delta = mode_displacement(res, k)
        s = base[0] - R_H                                   # arc length from the clamp (arm along +X)
        b = bl / L
        sigma = (math.cosh(bl) + math.cos(bl)) / (math.sinh(bl) + math.sin(bl))
        shape = np.cosh(b * s) - np.cos(b * s) - sigma * (np.sinh(b * s) - np.sin(b * s))
        dy = delta[1] * np.sign(delta[1, -1] * shape[-1])
        np.testing.assert_allclose(dy / np.abs(dy).max(), shape / np.abs(shape).max(), atol=2e-3)
        np.testing.assert_allclose(delta[0], 0.0, atol=1e-12)   # no axial motion to first order


def test_plot_mode_shapes_figure():
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    res = modal_analysis(single_link(4, K_T), n_modes=3)
    fig = fm.plot_mode_shapes(res, modes=3)
    assert sum(ax.get_visible() for ax in fig.axes) == 3
    assert "Hz" in fig.axes[0].get_title()
    plt.close(fig)
    with pytest.raises(ValueError, match="mode must be"):
        from flexmanip.plotting_modes import mode_displacement

        mode_displacement(res, 5)


# --------------------------------------------------------------------------
# the result's table and figure
# --------------------------------------------------------------------------
def test_to_pandas_lists_each_mode_with_its_shares():
    pytest.importorskip("pandas")
    res = modal_analysis(single_link(4, K_T, M_L, J_L), lock_motors=True)
    df = res.to_pandas()
    assert list(df.index) == list(range(1, res.n_modes + 1)) and df.index.name == "mode"
    np.testing.assert_allclose(df["frequency_hz"], res.frequencies / (2 * math.pi))
    np.testing.assert_allclose(df[[f"share_{p}" for p in PARTS]].sum(axis=1), 1.0, atol=1e-9)
    assert df["share_payload"].iloc[0] > 0.3         # the tip mass carries much of the first mode's energy
    assert df.attrs["boundary_condition"] == "motors locked" and df.attrs["lock_motors"] is True
    assert modal_analysis(single_link(4, K_T), lock_motors=False).to_pandas().attrs["boundary_condition"] \
        == "motor shafts free"


def test_plot_follows_the_ax_fig_convention_and_explains_the_shares():
    matplotlib = pytest.importorskip("matplotlib")
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from flexmanip.plotting_modes import SHARE_LETTERS

    res = modal_analysis(single_link(4, K_T, M_L, J_L), lock_motors=True)
    axs = res.plot(3)
    assert len(axs) == 3 and all(a.lines for a in axs)
    fig = axs[0].figure
    caption = fig._supxlabel.get_text()
    assert "motors locked" in caption
    for letter, part in SHARE_LETTERS.items():                 # every letter of the titles is explained
        assert f"{letter} {part}" in caption
        assert letter in axs[0].get_title().splitlines()[1]
    free = modal_analysis(single_link(4, K_T), lock_motors=False).plot(1)
    assert "motor shafts free" in free.figure._supxlabel.get_text()
    fig2, given = plt.subplots(1, 2)
    assert list(res.plot(2, ax=given)) == list(given)
    fig3 = plt.figure()
    assert res.plot(2, fig=fig3)[0].figure is fig3
    with pytest.raises(ValueError, match="ax"):
        res.plot(3, ax=given)                                  # two Axes for three modes
    # every link inside its axes (drawn with a margin)
    fig.canvas.draw()
    for a in axs:
        x0, x1 = a.get_xlim()
        y0, y1 = a.get_ylim()
        for line in a.lines:
            x, y = np.asarray(line.get_xdata()), np.asarray(line.get_ydata())
            assert x.min() >= x0 and x.max() <= x1 and y.min() >= y0 and y.max() <= y1
    plt.close("all")


def test_plotting_modes_does_not_import_modal():
    """modal draws with plotting_modes, which reads a result's attributes: no import circle."""
    import ast
    import pathlib

    src = pathlib.Path(fm.__file__).parent / "plotting_modes.py"
    imported = set()
    for node in ast.walk(ast.parse(src.read_text())):
        if isinstance(node, ast.ImportFrom):
            imported.add((node.module or "") + ":" + ",".join(a.name for a in node.names))
        elif isinstance(node, ast.Import):
            imported.update(a.name for a in node.names)
    assert not any("modal" in name for name in imported), imported


def test_table_names_the_boundary_condition():
    locked = modal_analysis(single_link(4, K_T), lock_motors=True, n_modes=2).table()
    free = modal_analysis(single_link(4, K_T), lock_motors=False, n_modes=2).table()
    assert "motors locked" in locked.splitlines()[0] and "motor shafts free" in free.splitlines()[0]
    assert len(locked.splitlines()) == 2 + 2
