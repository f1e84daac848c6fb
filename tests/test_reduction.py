"""Physics checks of the modal reduction (:func:`flexmanip.reduce_model`).

The references are independent of the reduction's own bookkeeping:

* the Galerkin identities ``M_r = P^T M(P q_r) P``, ``f_r = P^T f(P x_r)``,
  ``E_r(x_r) = E(P x_r)``, evaluated with the *full* model's Functions;
* a complete basis (all free modes) is an invertible change of coordinates,
  so the reduced model must reproduce the full model exactly (accelerations,
  every natural frequency, energy shares);
* the Rayleigh-Ritz (Cauchy interlacing) bound: a Galerkin model is stiffer,
  so each of its frequencies is >= the full model's of the same rank;
* conservation of energy and the power balance ``dE/dt = tau . theta_dot``;
* static equilibria and frequencies of the full model at the configurations
  the basis was built at (their deflection and modes are in its span).

All models use ``compile=False`` (CasADi's VM), so nothing is compiled here.

The gravity checks run with the default ``rank_tol`` and with ``rank_tol=1e-14``
(every vector kept): they once caught ``reduce_model`` dropping the static
deflections (its rank test compared unnormalised Gram eigenvalues).
"""

from __future__ import annotations

import dataclasses
import functools
import math

import casadi as ca
import numpy as np
import pytest

import flexmanip as fm
from flexmanip.modal import PARTS, modal_analysis

START, GOAL = (0.0, 0.0), (math.pi / 2, math.pi / 4)
G = 9.81

# Under gravity the free-shaft linearisation about a held equilibrium (constant holding torques)
# has unstable shaft modes; modal_analysis (also inside reduce_model) warns about them.  Physical,
# not a failure: they are excluded from the frequencies of both models alike.
UNSTABLE_OK = pytest.mark.filterwarnings("ignore:the linearisation point is unstable:RuntimeWarning")

@functools.lru_cache(maxsize=None)
def full_model(gravity: float = 0.0, damped: bool = False) -> fm.FlexibleManipulator:
    """The paper arm with payload (2 links, 2 elements each, flexible joints): nq = 12."""
    p = dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=gravity)
    if damped:
        p = p.with_links(rayleigh_mass=0.5, rayleigh_stiffness=1e-4).with_joints(damping=0.2)
    return fm.FlexibleManipulator(p, compile=False)


@functools.lru_cache(maxsize=None)
def move_model(gravity: float = 0.0, rank_tol: float | None = None, damped: bool = False,
               shafts: str = "free") -> fm.ReducedManipulator:
    """Two modes per configuration at the move's start and goal."""
    kw = {} if rank_tol is None else {"rank_tol": rank_tol}
    return fm.reduce_model(full_model(gravity, damped), n_modes=2, at=[START, GOAL], shafts=shafts,
                           compile=False, **kw)


@functools.lru_cache(maxsize=None)
def complete_model(gravity: float = 0.0) -> fm.ReducedManipulator:
    """All nq - N free modes at one configuration: an invertible change of coordinates."""
    full = full_model(gravity)
    return fm.reduce_model(full, n_modes=full.nq - full.nu, at=(0.3, -0.4), compile=False)


def random_state(model: fm.FlexibleManipulator, rng: np.random.Generator) -> np.ndarray:
    """Large angles and shaft rates, small modal coordinates, moderate modal rates."""
    n, nm = model.nu, model.nq - model.nu
    return np.concatenate([rng.uniform(-math.pi, math.pi, n), 1e-2 * rng.standard_normal(nm),
                           rng.standard_normal(n), 0.5 * rng.standard_normal(nm)])


def relerr(a, b) -> float:
    a, b = np.asarray(a, dtype=float).ravel(), np.asarray(b, dtype=float).ravel()   # DM columns too
    assert a.shape == b.shape, (a.shape, b.shape)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


def free_frequencies(model, theta, gravity, lock_motors=False):
    """Frequencies about the model's own static equilibrium at ``theta`` (held by its torques)."""
    if gravity == 0.0:
        return fm.natural_frequencies(model, model.rest_state(theta), lock_motors=lock_motors)
    eq = fm.static_equilibrium(model, theta)
    return fm.natural_frequencies(model, eq.x, eq.u, lock_motors=lock_motors)


# ----------------------------------------------------------------------
# 1. Galerkin identities; completeness
# ----------------------------------------------------------------------
@UNSTABLE_OK
@pytest.mark.parametrize("gravity", [0.0, G])
@pytest.mark.parametrize("which", ["complete", "move"])
def test_reduced_functions_are_the_projected_full_ones(which, gravity):
    """M_r = P^T M(Pq) P, f_r = P^T f(P x), energies and outputs of expand(x_r), at random states.

    Holds for any basis; measured <= 3e-14 relative (M), <= 6e-16 (f, E).
    """
    red = complete_model(gravity) if which == "complete" else move_model(gravity)
    full, P = red.full_model, red.basis
    rng = np.random.default_rng(1)
    for _ in range(5):
        xr = random_state(red, rng)
        u = rng.standard_normal(red.nu)
        xf = red.expand(xr)
        assert relerr(red.mass_matrix(xr[: red.nq]), P.T @ np.asarray(full.mass_matrix(xf[: full.nq])) @ P) < 1e-10
        assert relerr(red.force(xr, u), P.T @ np.asarray(full.force(xf, u))) < 1e-10
        for name in ("energy", "kinetic_energy", "potential_energy", "tip_deflection", "end_effector",
                     "joint_positions", "hub_angles"):
            assert relerr(getattr(red, name)(xr), getattr(full, name)(xf)) < 1e-10, name
    np.testing.assert_array_equal(red.input_matrix, P.T @ full.input_matrix)


@UNSTABLE_OK
@pytest.mark.parametrize("gravity", [0.0, G])
def test_complete_basis_is_exact(gravity):
    """All free modes: P is square and invertible, so the reduced motion is the full motion."""
    red = complete_model(gravity)
    full = red.full_model
    assert red.basis.shape == (full.nq, full.nq)
    assert np.linalg.cond(red.basis) < 1e3                  # measured 96
    rng = np.random.default_rng(2)
    for _ in range(5):
        xr = random_state(red, rng)
        u = rng.standard_normal(red.nu)
        # accelerations: measured 1.6e-12 relative (one LDL^T solve each)
        assert relerr(red.expand(np.asarray(red.ode(xr, u)).ravel()), full.ode(red.expand(xr), u)) < 1e-10
    # every natural frequency, shafts free and locked, at a configuration off the build point
    # (measured 3e-13 relative)
    for lock in (False, True):
        w_full = free_frequencies(full, (1.1, 0.7), gravity, lock)
        w_red = free_frequencies(red, (1.1, 0.7), gravity, lock)
        assert w_red.shape == w_full.shape == (full.nq - full.nu,)
        np.testing.assert_allclose(w_red, w_full, rtol=1e-10)


# ----------------------------------------------------------------------
# 2. two modes at start and goal: exact there, Rayleigh-Ritz bound everywhere
# ----------------------------------------------------------------------
@pytest.mark.parametrize("theta", [START, GOAL], ids=["start", "goal"])
def test_move_basis_frequencies_exact_at_build_configurations(theta):
    """gravity = 0: the lowest two free-shaft frequencies are the full model's.

    Measured 2.1e-8 (start) and 1.8e-8 (goal) relative while the rank test still dropped one of the
    four modes; 7e-14 with every vector kept.
    """
    w_full = free_frequencies(full_model(0.0), theta, 0.0)
    w_red = free_frequencies(move_model(0.0), theta, 0.0)
    np.testing.assert_allclose(w_red[:2], w_full[:2], rtol=1e-7)


@UNSTABLE_OK
@pytest.mark.parametrize("rank_tol", [pytest.param(None, id="default"),
                                      pytest.param(1e-14, id="keep-all")])
@pytest.mark.parametrize("theta", [START, GOAL], ids=["start", "goal"])
def test_move_basis_frequencies_exact_under_gravity(theta, rank_tol):
    """Under gravity (about each model's static equilibrium): lowest two free-shaft frequencies.

    Measured with the default rank_tol: 6.4e-7 / 8.6e-6 (start), 5.4e-6 / 7.2e-5 (goal) relative;
    with rank_tol=1e-14: < 1e-13.
    """
    w_full = free_frequencies(full_model(G), theta, G)
    w_red = free_frequencies(move_model(G, rank_tol), theta, G)
    np.testing.assert_allclose(w_red[:2], w_full[:2], rtol=1e-7)


@pytest.mark.parametrize("rank_tol", [None, 1e-14], ids=["default", "keep-all"])
@pytest.mark.parametrize("s", [0.25, 0.5, 0.75])
def test_move_basis_frequencies_close_in_between(s, rank_tol):
    """gravity = 0, theta = s * goal: measured worst 5.6e-8 relative (default rank_tol) and 7.9e-9
    (rank_tol=1e-14); tolerance 1e-6 leaves a margin of ~20."""
    theta = s * np.asarray(GOAL)
    w_full = free_frequencies(full_model(0.0), theta, 0.0)
    w_red = free_frequencies(move_model(0.0, rank_tol), theta, 0.0)
    np.testing.assert_allclose(w_red[:2], w_full[:2], rtol=1e-6)


@pytest.mark.parametrize("shafts", ["free", "locked"])
def test_rayleigh_ritz_bound(shafts):
    """gravity = 0 (every rest state is an equilibrium): reduced frequency k >= full frequency k.

    The Galerkin model's K and M are P^T K P and P^T M P (P constant), so by Cauchy interlacing
    each eigenvalue is raised.  Measured min (w_r - w)/w over these 12 configurations: +6.0e-10
    (free basis, shafts free), +1.2e-9 (locked basis, shafts locked), > +0.5 % otherwise.
    """
    full, red = full_model(0.0), move_model(0.0, shafts=shafts)
    rng = np.random.default_rng(3)
    for _ in range(12):
        theta = rng.uniform(-math.pi, math.pi, 2)
        for lock in (False, True):
            w_full = free_frequencies(full, theta, 0.0, lock)
            w_red = free_frequencies(red, theta, 0.0, lock)
            assert w_red.size == red.nq - red.nu            # free: minus the 2 rigid-body modes
            assert np.all(w_red >= w_full[: w_red.size] * (1 - 1e-10)), (theta, lock, w_red, w_full)
    # the attribute: locked-shaft frequencies at the first build configuration
    np.testing.assert_allclose(red.frequencies, free_frequencies(red, START, 0.0, lock_motors=True),
                               rtol=1e-10)
    if shafts == "locked":   # fixed-interface modes at START are in the span: the lowest two are
        # exact (measured 8.8e-9 relative while the rank test dropped a vector)
        np.testing.assert_allclose(red.frequencies[:2], free_frequencies(full, START, 0.0, True)[:2],
                                   rtol=1e-7)


# ----------------------------------------------------------------------
# 3. energy
# ----------------------------------------------------------------------
@UNSTABLE_OK
def test_energy_conserved_without_torque_and_damping():
    """Gravity on: T falls from 1.5 J to 0.015 J while E stays constant.

    Measured drift 1.3e-11 of the initial kinetic energy (rtol 1e-10); tolerance 1e-8.
    """
    red = move_model(G)
    assert red.full_model.params.links[0].rayleigh_mass == 0.0            # undamped preset
    x0 = red.rest_state((0.2, 0.5))
    x0[red.nq: red.nq + 2] = (3.0, -4.0)                                  # shaft rates [rad/s]
    x0[red.nq + 2] = 0.02
    x0[2] = 1e-3
    t = np.linspace(0.0, 0.2, 201)
    res = fm.simulate(red, t, None, x0, rtol=1e-10, atol=1e-12)
    assert res.success, res.message
    E = np.array([float(red.energy(x)) for x in res.x])
    T = np.array([float(red.kinetic_energy(x)) for x in res.x])
    assert T.min() < 0.1 * T[0]                         # a real exchange with the potential energy
    assert np.max(np.abs(E - E[0])) < 1e-8 * T[0]


def _power_functions(model):
    s = model.symbols()
    x, u = s["x"], s["u"]
    E = model.energy(x)
    dE = ca.dot(ca.gradient(E, x), model.ode(x, u))
    return ca.Function("dE", [x, u], [dE]), ca.Function("grad", [x], [ca.gradient(E, x)])


@UNSTABLE_OK
@pytest.mark.parametrize("damped", [False, True], ids=["undamped", "damped"])
def test_power_balance(damped):
    """dE/dt (gradient of the energy Function along the ode) = tau . theta_dot + qdot . Q_damp.

    Undamped: equality (measured < 1e-18 of the power scale |grad E| |xdot|).  Damped (Rayleigh links, joint
    damping): the damping power is <= 0 and equals the full model's at expand(x).
    """
    red = move_model(G, damped=damped)
    full = red.full_model
    dE, grad = _power_functions(red)
    s = full.symbols()
    full_damp = ca.Function("Qd", [s["x"]], [s["Q_damp"]])
    rng = np.random.default_rng(4)
    for _ in range(6):
        x = random_state(red, rng)
        u = 5.0 * rng.standard_normal(red.nu)
        motor = float(u @ x[red.nq: red.nq + red.nu])
        scale = float(np.linalg.norm(np.asarray(grad(x))) * np.linalg.norm(np.asarray(red.ode(x, u))))
        # the reference damping power from the full model: qdot_full . Q_damp_full(P x)
        xf = red.expand(x)
        damping = float(xf[full.nq:] @ np.asarray(full_damp(xf)).ravel())
        assert abs(float(dE(x, u)) - motor - damping) < 1e-10 * scale
        if damped:
            assert damping < 0.0
        else:
            assert damping == 0.0


# ----------------------------------------------------------------------
# 4. coordinate maps, static equilibrium
# ----------------------------------------------------------------------
def test_expand_project_round_trip_and_shapes():
    red = move_model(0.0)
    full = red.full_model
    rng = np.random.default_rng(5)
    X = np.array([random_state(red, rng) for _ in range(6)])
    assert red.expand(X[0]).shape == (full.nx,)
    assert red.expand(X).shape == (6, full.nx)
    assert red.expand(X.reshape(2, 3, -1)).shape == (2, 3, full.nx)
    np.testing.assert_allclose(red.expand(X.reshape(2, 3, -1)).reshape(6, -1), red.expand(X), rtol=0, atol=0)
    np.testing.assert_allclose(red.project(red.expand(X[0])), X[0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(red.project(red.expand(X)), X, rtol=1e-12, atol=1e-12)
    assert red.project(red.expand(X.reshape(2, 3, -1))).shape == (2, 3, red.nx)
    # shaft angles and rates pass through unchanged
    xf = red.expand(X)
    np.testing.assert_array_equal(xf[:, full.theta_indices], X[:, : red.nu])
    np.testing.assert_array_equal(xf[:, [full.nq + i for i in full.theta_indices]], X[:, red.nq: red.nq + red.nu])
    # project is the M-orthogonal projection: the residual of a generic full state is
    # M-orthogonal to the basis (M at that state)
    P, nq = red.basis, full.nq
    for xk in X:
        xg = red.expand(xk) + 1e-3 * rng.standard_normal(full.nx)
        xr = red.project(xg)
        M = np.asarray(full.mass_matrix(xg[:nq]))
        for full_part, red_part in ((xg[:nq], xr[: red.nq]), (xg[nq:], xr[red.nq:])):
            residual = P.T @ M @ (full_part - P @ red_part)
            assert np.max(np.abs(residual)) < 1e-12 * np.max(np.abs(P.T @ M @ full_part))
    with pytest.raises(ValueError, match="x must have"):
        red.expand(np.zeros(full.nx))
    with pytest.raises(ValueError, match="x must have"):
        red.project(np.zeros(red.nx))


@UNSTABLE_OK
@pytest.mark.parametrize("rank_tol", [pytest.param(None, id="default"),
                                      pytest.param(1e-14, id="keep-all")])
@pytest.mark.parametrize("theta", [START, GOAL], ids=["start", "goal"])
def test_static_equilibrium_matches_full_at_build_configurations(theta, rank_tol):
    """Gravity on: the static deflection at each build configuration is in the basis.

    Measured with the default rank_tol (static deflections dropped): tip deflection off by
    1.4 % (start) and 3.8 % (goal), holding torques by 8e-6 and 1.2e-3 relative; with
    rank_tol=1e-14: 2e-14 and 3e-16.
    """
    full, red = full_model(G), move_model(G, rank_tol)
    ef, er = fm.static_equilibrium(full, theta), fm.static_equilibrium(red, theta)
    tip_full = np.asarray(full.tip_deflection(ef.x)).ravel()
    assert np.all(np.abs(tip_full) > 5e-4)                  # a real sag: 0.8 mm to 4.4 mm
    np.testing.assert_allclose(np.asarray(red.tip_deflection(er.x)).ravel(), tip_full, rtol=1e-8)
    np.testing.assert_allclose(er.u, ef.u, rtol=1e-8)
    np.testing.assert_allclose(red.expand(er.x), ef.x, rtol=0, atol=1e-10)


# ----------------------------------------------------------------------
# 5. modal analysis on the reduced model
# ----------------------------------------------------------------------
@UNSTABLE_OK
@pytest.mark.parametrize("lock", [False, True], ids=["free", "locked"])
def test_modal_analysis_on_reduced_model(lock):
    red = move_model(G)
    res = fm.modal_analysis(red, lock_motors=lock)          # about its static equilibrium at theta = 0
    assert res.n_modes >= 1
    assert res.modes.shape == (red.nq, res.n_modes)
    assert np.all(np.isfinite(res.frequencies)) and np.all(np.diff(res.frequencies) >= 0)
    total = sum(res.energy_shares[p] for p in PARTS)
    np.testing.assert_allclose(total, 1.0, atol=1e-10)
    for p in PARTS:
        assert np.all(res.energy_shares[p] >= -1e-12)
    assert "mode" in res.table()
    # complete basis: the shares are the full model's (measured 9e-13)
    comp = complete_model(G)
    a = modal_analysis(comp, lock_motors=lock)
    b = modal_analysis(comp.full_model, lock_motors=lock)
    np.testing.assert_allclose(a.frequencies, b.frequencies, rtol=1e-10)
    for p in PARTS:
        np.testing.assert_allclose(a.energy_shares[p], b.energy_shares[p], atol=1e-9)


# ----------------------------------------------------------------------
# 6. bad input
# ----------------------------------------------------------------------
@pytest.mark.parametrize("kwargs, match", [
    ({"n_modes": 0}, "n_modes"),
    ({"n_modes": 11}, "n_modes"),           # 10 free coordinates
    ({"n_modes": 2.0}, "n_modes"),
    ({"n_modes": True}, "n_modes"),
    ({"at": (0.0, 0.0, 0.0)}, "at"),
    ({"at": [[0.0, 0.0], [1.0]]}, "at"),
    ({"at": np.zeros((0, 2))}, "at"),
    ({"at": (math.nan, 0.0)}, "at"),
    ({"at": "up"}, "at"),
    ({"shafts": "xyz"}, "shafts"),
    ({"rank_tol": 0.0}, "rank_tol"),
    ({"rank_tol": 1.0}, "rank_tol"),
])
def test_bad_arguments(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        fm.reduce_model(full_model(0.0), **kwargs)


def test_bad_models():
    rigid = fm.ManipulatorParams(
        links=(fm.LinkParams(0.5, 1.4, 270.0, n_elements=0),) * 2,
        joints=(fm.JointParams(shaft_inertia=1e-2),) * 2, gravity=0.0)
    with pytest.raises(ValueError, match="model.*rigid"):
        fm.reduce_model(fm.FlexibleManipulator(rigid, compile=False))
    with pytest.raises(TypeError, match="model"):
        fm.reduce_model(move_model(0.0))                     # already reduced
    with pytest.raises(TypeError, match="model"):
        fm.reduce_model("arm")
    red = move_model(0.0)
    with pytest.raises(ValueError, match="basis"):
        fm.ReducedManipulator(red.full_model, red.basis[:, 1:])          # shaft column missing
    bad = red.basis.copy()
    bad[red.full_model.theta_indices[0], -1] = 1.0                        # a mode that moves a shaft
    with pytest.raises(ValueError, match="basis"):
        fm.ReducedManipulator(red.full_model, bad)
