"""Independent reference solutions for checking the flexmanip finite-element model.

Everything here is analytic or semi-analytic (characteristic determinants of the
Euler-Bernoulli beam, a Legendre spectral Ritz method, power series) and uses only
numpy/scipy: nothing is imported from ``flexmanip``, so these results are an
independent yardstick for the Hermite-cubic FEM.

Conventions
-----------
SI units; ``rho`` is mass per unit length; frequencies are returned in rad/s,
ascending. ``beta`` denotes the nondimensional wavenumber ``b*L`` with
``omega = b**2 * sqrt(EI/rho)``, i.e. ``omega = beta**2 * sqrt(EI/(rho L**4))``.

Beam modal functions
--------------------
The harmonic beam equation ``EI w'''' = rho omega**2 w`` in the nondimensional
coordinate ``xi = x/L`` reads ``w'''' = beta**4 w``. Two bases of its solution
space are used, so that every determinant stays well conditioned:

* ``beta < _BASIS_SWITCH``: the scaled Krylov-Duncan functions
  ``b_m(xi) = sum_k beta**(4k) xi**(4k+m) / (4k+m)!``, m = 0..3
  (= S, T/beta, U/beta**2, V/beta**3). At xi = 0 their derivatives form the
  identity, they tend to 1, xi, xi**2/2, xi**3/6 as beta -> 0 (no degeneracy at
  small beta), and the series has positive terms only (no cancellation).
* ``beta >= _BASIS_SWITCH``: ``cos z, sin z, exp(-z), exp(z - beta)`` with
  ``z = beta*xi``; every entry is O(1) even where cosh(beta) would overflow or
  swamp the trigonometric part.

Both bases are positive multiples of {cos, sin, cosh, sinh} (the change-of-basis
determinants are 1/(4 beta**6) and 2 exp(-beta)), and every row of a boundary
matrix is scaled by a positive number; hence the sign of every characteristic
function below is basis independent and sign-change bracketing is sound across
the switch.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy import linalg, optimize

__all__ = [
    "CLAMPED_FREE_BETA_L",
    "BLEVINS_TIP_MASS_BETA1",
    "ROTATING_CANTILEVER_FLAP_TABLE",
    "clamped_free_frequencies",
    "clamped_free_tip_mass_frequencies",
    "hub_joint_beam_frequencies",
    "rigid_joint_mode_frequency",
    "load_inertia",
    "rotating_cantilever_flap_frequencies",
    "rotating_cantilever_inplane_frequencies",
    "rigid_two_link_dynamics",
]

# ---------------------------------------------------------------------------
# Published values
# ---------------------------------------------------------------------------

#: Roots of 1 + cos(bL) cosh(bL) = 0 (Blevins, *Formulas for Natural Frequency
#: and Mode Shape*, 1979, Table 8-1, clamped-free).
CLAMPED_FREE_BETA_L: tuple[float, ...] = (
    1.8751040687,
    4.6940911330,
    7.8547574382,
    10.9955407349,
    14.1371683910,
)

#: First bL of a clamped-free beam with tip mass M = rho*L (no rotary inertia)
#: (Blevins 1979, Table 8-2, mass ratio M/(rho L) = 1).
BLEVINS_TIP_MASS_BETA1: float = 1.2479

#: Rotating uniform cantilever, hub radius 0, flapwise (out-of-plane) bending:
#: lambda = omega*sqrt(rho L^4/EI) of the first two modes versus the spin-rate
#: parameter gamma = Omega*sqrt(rho L^4/EI).
#: Wright, Smith, Thresher & Wang, "Vibration modes of centrifugally stiffened
#: beams", J. Appl. Mech. 49 (1982) 197-202; reproduced in Yoo & Shin,
#: "Vibration analysis of rotating cantilever beams", J. Sound Vib. 212 (1998)
#: 807-828. Values as given in the project brief.
ROTATING_CANTILEVER_FLAP_TABLE: dict[float, tuple[float, float]] = {
    0.0: (3.5160, 22.0345),
    1.0: (3.6816, 22.1810),
    2.0: (4.1373, 22.6149),
    3.0: (4.7973, 23.3203),
    4.0: (5.5850, 24.2734),
    5.0: (6.4495, 25.4461),
    10.0: (11.2023, 33.6404),
}

# ---------------------------------------------------------------------------
# Root bracketing
# ---------------------------------------------------------------------------

_BASIS_SWITCH = 6.0  # beta at which the beam basis switches from series to exponentials
_SCAN_STEP = 2.5e-3  # linear scan step in beta (roots closer than this may be missed)
_SCAN_LOG_POINTS_PER_DECADE = 400


def _first_roots(
    func: Callable[[NDArray[np.float64]], NDArray[np.float64]],
    n_roots: int,
    x_min: float,
    x_max: float = 400.0,
    step: float = _SCAN_STEP,
) -> NDArray[np.float64]:
    """First ``n_roots`` sign changes of a vectorised function on ``(x_min, x_max)``.

    The function is sampled on a grid (logarithmic below 1, then uniform with
    ``step``) and every sign change is refined with Brent's method.

    Parameters
    ----------
    func
        Vectorised characteristic function: array of x -> array of values.
    n_roots
        Number of roots wanted.
    x_min
        Start of the scan (> 0); roots below it are not searched for.
    x_max
        Give up (RuntimeError) beyond this.
    step
        Uniform grid step used above x = 1.

    Returns
    -------
    numpy.ndarray
        The roots, ascending.
    """
    if n_roots < 1:
        raise ValueError(f"n_modes must be >= 1, got {n_roots}")
    roots: list[float] = []
    scalar = lambda x: float(func(np.array([x]))[0])  # noqa: E731

    def scan(grid: NDArray[np.float64]) -> None:
        vals = func(grid)
        for i in range(len(grid) - 1):
            if len(roots) >= n_roots:
                return
            a, b, fa, fb = grid[i], grid[i + 1], vals[i], vals[i + 1]
            if fb == 0.0:  # (chunks share end points: count a grid root once)
                roots.append(float(b))
            elif fa * fb < 0.0:
                roots.append(optimize.brentq(scalar, a, b, xtol=1e-14, rtol=1e-15, maxiter=200))

    lo = x_min
    if lo < 1.0:
        n_log = max(2, int(math.ceil(_SCAN_LOG_POINTS_PER_DECADE * math.log10(1.0 / lo))))
        scan(np.geomspace(lo, 1.0, n_log))
        lo = 1.0
    while len(roots) < n_roots:
        if lo >= x_max:
            raise RuntimeError(f"found only {len(roots)} of {n_roots} roots below {x_max}")
        hi = min(lo + 20.0, x_max)
        scan(np.linspace(lo, hi, int(round((hi - lo) / step)) + 1))
        lo = hi
    return np.array(roots[:n_roots])


# ---------------------------------------------------------------------------
# Beam modal basis and boundary rows
# ---------------------------------------------------------------------------


@functools.lru_cache(maxsize=8)
def _series_coefficients(xi: float) -> NDArray[np.float64]:
    """xi^(4k+m)/(4k+m)! for k = 0..29 (rows) and m = 0..3 (columns)."""
    n = 4 * np.arange(30)[:, None] + np.arange(4)[None, :]
    return np.array([[xi**e / math.factorial(e) for e in row] for row in n])


def _beam_basis(beta: NDArray[np.float64], xi: float) -> NDArray[np.float64]:
    """Derivatives 0..3 (w.r.t. xi) of the 4 beam basis functions at ``xi``.

    Parameters
    ----------
    beta
        Array (m,) of nondimensional wavenumbers.
    xi
        Position in [0, 1].

    Returns
    -------
    numpy.ndarray
        Shape (m, 4, 4): ``out[k, p, j]`` is the p-th derivative of basis
        function j at ``xi`` for ``beta[k]`` (see the module docstring).
    """
    beta = np.asarray(beta, dtype=float)
    out = np.empty(beta.shape + (4, 4))
    small = beta < _BASIS_SWITCH
    if np.any(small):
        b = beta[small]
        # b_m(xi) = sum_k beta^(4k) xi^(4k+m)/(4k+m)!, m = 0..3 (positive series,
        # 30 terms are ample for beta < 6) and d/dxi b_m = b_{m-1} (m >= 1),
        # d/dxi b_0 = beta^4 b_3.
        b4 = b**4
        vals = np.power.outer(b4, np.arange(30)) @ _series_coefficients(xi)  # (m, 4)
        blk = np.empty(b.shape + (4, 4))
        for p in range(4):
            for m in range(4):
                blk[:, p, m] = vals[:, m - p] if m >= p else b4 * vals[:, m - p + 4]
        out[small] = blk
    if np.any(~small):
        b = beta[~small]
        z = b * xi
        c, s, em, ep = np.cos(z), np.sin(z), np.exp(-z), np.exp(z - b)
        # p-th xi-derivative: beta^p * [cos^(p), sin^(p), (-1)^p e^-z, e^(z-beta)]
        trig = [(c, s), (-s, c), (-c, -s), (s, -c)]
        blk = np.empty(b.shape + (4, 4))
        for p in range(4):
            bp = b**p
            blk[:, p, 0] = bp * trig[p][0]
            blk[:, p, 1] = bp * trig[p][1]
            blk[:, p, 2] = bp * (-1) ** p * em
            blk[:, p, 3] = bp * ep
        out[~small] = blk
    return out


def _scaled_det(mat: NDArray[np.float64]) -> NDArray[np.float64]:
    """Determinant of a stack of matrices after scaling each row to unit max-norm.

    Row scaling by positive numbers keeps the sign (and the roots) of the
    determinant while removing the growth of the frequency-dependent rows.
    """
    scale = np.max(np.abs(mat), axis=-1, keepdims=True)
    return np.linalg.det(mat / scale)


def _tip_rows(
    d1: NDArray[np.float64], beta: NDArray[np.float64], mu: float, j: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Beam-coefficient rows of the tip-body boundary conditions at xi = 1.

    Derivation (variational, so the signs follow from T and V alone). With
    T = 1/2 int rho w_t^2 + 1/2 M w_t(L)^2 + 1/2 J w_xt(L)^2 and
    V = 1/2 int EI w_xx^2, the boundary terms of delta int (T - V) dt at x = L are

        [-M w_tt(L) + EI w_xxx(L)] delta w(L) + [-J w_xtt(L) - EI w_xx(L)] delta w_x(L),

    so, for w ~ exp(i omega t):

        EI w''(L)  = + J omega^2 w'(L)      (moment: the tip body's inertia couple)
        EI w'''(L) = - M omega^2 w(L)       (shear: the tip body's inertia force).

    Free-body check: a static upward tip force P gives EI w''' = -P, and the
    inertia force of the tip mass is P = +M omega^2 w; a tip couple C gives
    EI w''(L) = C, and the inertia couple is C = +J omega^2 w'(L).
    With xi = x/L, mu = M/(rho L), j = J/(rho L^3) and omega^2 = beta^4 EI/(rho L^4):

        w''(1) - j beta^4 w'(1) = 0,    w'''(1) + mu beta^4 w(1) = 0.
    """
    b4 = beta[:, None] ** 4
    moment = d1[:, 2, :] - j * b4 * d1[:, 1, :]
    shear = d1[:, 3, :] + mu * b4 * d1[:, 0, :]
    return moment, shear


def _omega(beta: NDArray[np.float64], EI: float, rho: float, L: float) -> NDArray[np.float64]:
    return beta**2 * math.sqrt(EI / (rho * L**4))


def _check_positive(**kw: float) -> None:
    for name, val in kw.items():
        if not (val > 0.0 and math.isfinite(val)):
            raise ValueError(f"{name} must be finite and > 0, got {val!r}")


def _check_nonnegative(**kw: float) -> None:
    for name, val in kw.items():
        if not (val >= 0.0 and math.isfinite(val)):
            raise ValueError(f"{name} must be finite and >= 0, got {val!r}")


# ---------------------------------------------------------------------------
# 1. Clamped-free beam
# ---------------------------------------------------------------------------


def clamped_free_frequencies(EI: float, rho: float, L: float, n_modes: int = 4) -> NDArray[np.float64]:
    """Natural frequencies of a uniform clamped-free Euler-Bernoulli beam.

    w = A(cos bx - cosh bx) + B(sin bx - sinh bx) meets w(0) = w'(0) = 0;
    w''(L) = w'''(L) = 0 gives a 2x2 system whose determinant is
    2 (1 + cos(bL) cosh(bL)). It is solved in the bounded, well-conditioned form
    cos(bL) + 1/cosh(bL) = 0 (the same equation divided by cosh).

    Parameters
    ----------
    EI
        Flexural rigidity [N m^2].
    rho
        Mass per length [kg/m].
    L
        Length [m].
    n_modes
        Number of frequencies returned.

    Returns
    -------
    numpy.ndarray
        ``omega_i = (b_i L)^2 sqrt(EI/(rho L^4))`` [rad/s], ascending.
    """
    _check_positive(EI=EI, rho=rho, L=L)
    f = lambda b: np.cos(b) + 1.0 / np.cosh(b)  # noqa: E731
    return _omega(_first_roots(f, n_modes, 1.0), EI, rho, L)


# ---------------------------------------------------------------------------
# 2. Clamped beam with tip mass and tip rotary inertia
# ---------------------------------------------------------------------------


def _tip_mass_beta_lower_bound(mu: float, j: float, compliance: float = 0.0, jh: float = 0.0, dr: float = 0.0) -> float:
    """Dunkerley lower bound of the first bL of the clamped (or spring-held) system.

    Dunkerley: 1/omega_1^2 <= trace(flexibility * mass). For a cantilever the
    beam contributes int rho x^3/(3EI) dx = rho L^4/(12 EI), the tip mass
    M L^3/(3EI), the tip inertia J L/EI; a root torsional compliance c (radius
    r) adds c*(int rho (r+x)^2 dx + M (r+L)^2 + J + J_h). Nondimensionally
    (compliance in units L/EI, dr = r/L).
    """
    tr = 1.0 / 12.0 + mu / 3.0 + j
    tr += compliance * (((1 + dr) ** 3 - dr**3) / 3.0 + mu * (1 + dr) ** 2 + j + jh)
    return tr**-0.25


def clamped_free_tip_mass_frequencies(
    EI: float,
    rho: float,
    L: float,
    tip_mass: float = 0.0,
    tip_inertia: float = 0.0,
    n_modes: int = 4,
) -> NDArray[np.float64]:
    """Natural frequencies of a cantilever carrying a tip body.

    The tip body has mass ``tip_mass`` (M) with its centroid at the tip and
    rotary inertia ``tip_inertia`` (J) about the tip; it translates with w(L)
    and turns with the slope w'(L). Boundary conditions (see ``_tip_rows`` for
    the derivation):

        w(0) = 0, w'(0) = 0, EI w''(L) = J omega^2 w'(L), EI w'''(L) = -M omega^2 w(L).

    With w = sum_j a_j phi_j(x/L) over four independent beam solutions, these
    four conditions give the 4x4 characteristic determinant that is root-found.
    In the classical basis it expands to (mu = M/(rho L), j = J/(rho L^3)):

        1 + cos cosh + mu b (cos sinh - sin cosh) - j b^3 (sin cosh + cos sinh)
          + mu j b^4 (1 - cos cosh) = 0,      b = bL

    Parameters
    ----------
    EI, rho, L
        Beam flexural rigidity [N m^2], mass per length [kg/m], length [m].
    tip_mass
        Tip mass M [kg].
    tip_inertia
        Rotary inertia J of the tip body about the tip [kg m^2].
    n_modes
        Number of frequencies returned.

    Returns
    -------
    numpy.ndarray
        Frequencies [rad/s], ascending.
    """
    _check_positive(EI=EI, rho=rho, L=L)
    _check_nonnegative(tip_mass=tip_mass, tip_inertia=tip_inertia)
    mu = tip_mass / (rho * L)
    j = tip_inertia / (rho * L**3)

    def f(beta: NDArray[np.float64]) -> NDArray[np.float64]:
        d0, d1 = _beam_basis(beta, 0.0), _beam_basis(beta, 1.0)
        moment, shear = _tip_rows(d1, beta, mu, j)
        mat = np.stack([d0[:, 0, :], d0[:, 1, :], moment, shear], axis=1)
        return _scaled_det(mat)

    beta = _first_roots(f, n_modes, 0.5 * _tip_mass_beta_lower_bound(mu, j))
    return _omega(beta, EI, rho, L)


# ---------------------------------------------------------------------------
# 3. Motor shaft - torsional spring - hub - beam (- tip body)
# ---------------------------------------------------------------------------


def hub_joint_beam_frequencies(
    EI: float,
    rho: float,
    L: float,
    hub_radius: float,
    hub_inertia: float,
    joint_stiffness: float,
    shaft_inertia: float,
    tip_mass: float = 0.0,
    tip_inertia: float = 0.0,
    motor_locked: bool = False,
    n_modes: int = 4,
) -> NDArray[np.float64]:
    """Planar natural frequencies of shaft + torsional spring + hub + beam + tip body.

    Model (linear, no gravity, no rotation): shaft angle phi_s (inertia J_s; held
    at 0 when ``motor_locked``), spring k_t, rigid hub angle phi_h (inertia J_h
    about its centre), beam of inertial transverse displacement v(x), x in [0, L]
    from the hub rim, clamped radially at radius r: v(0) = r phi_h, v'(0) = phi_h;
    tip body (M, J) as in :func:`clamped_free_tip_mass_frequencies`.

    Derivation of the hub equation (variational): V = 1/2 k_t (phi_h - phi_s)^2
    + 1/2 int EI v''^2, and at x = 0 integration by parts leaves
    +EI v''(0) delta v'(0) - EI v'''(0) delta v(0) = [EI v''(0) - r EI v'''(0)] delta phi_h, so

        J_h phi_h'' = -k_t (phi_h - phi_s) + EI v''(0) - r EI v'''(0),
        J_s phi_s'' = -k_t (phi_s - phi_h)            (free motor),

    i.e. the beam acts on the hub with its root bending moment EI v''(0) plus r
    times its root shear force -EI v'''(0). (Check: a static upward tip force P
    gives EI v''(0) = P L, EI v''' = -P, so the beam loads the hub with P (r+L).)

    Nondimensional rows (xi = x/L, v~ = v/L, d = r/L, c = EI/(k_t L) the joint
    compliance, j_h = J_h/(rho L^3), j_s = J_s/(rho L^3), omega^2 = beta^4 EI/(rho L^4);
    unknowns: 4 beam constants, phi_h, and psi = phi_h - phi_s if the motor is free):

        v~(0) - d phi_h = 0,  v~'(0) - phi_h = 0,  two tip rows (``_tip_rows``),
        locked:  c (-v~''(0) + d v~'''(0)) + (1 - c j_h beta^4) phi_h = 0
                 (hub equation with phi_s = 0, times c),
        free:    -(j_h + j_s) beta^4 phi_h + j_s beta^4 psi - v~''(0) + d v~'''(0) = 0
                 (hub + shaft equations: total angular momentum balance),
                 psi + c j_s beta^4 (phi_h - psi) = 0   (shaft equation times -c).

    Writing the joint through its compliance c makes ``joint_stiffness = inf``
    (c = 0) the same formula: locked -> phi_h = 0, the beam is clamped at the hub
    rim (= :func:`clamped_free_tip_mass_frequencies`, the hub radius drops out);
    free -> psi = 0, the whole assembly J_s + J_h turns freely.

    Parameters
    ----------
    EI, rho, L
        Beam flexural rigidity [N m^2], mass per length [kg/m], length [m].
    hub_radius
        Radius r of the hub where the beam is clamped [m].
    hub_inertia
        Hub inertia J_h about its centre [kg m^2].
    joint_stiffness
        Torsional stiffness k_t [N m/rad], > 0; ``math.inf`` for a rigid joint.
    shaft_inertia
        Motor shaft (rotor) inertia J_s [kg m^2] (unused when ``motor_locked``).
    tip_mass, tip_inertia
        Tip body mass [kg] and rotary inertia about the tip [kg m^2].
    motor_locked
        Hold the shaft at phi_s = 0 (True) or leave it free (False).
    n_modes
        Number of frequencies returned.

    Returns
    -------
    numpy.ndarray
        Frequencies [rad/s], ascending; the rigid-body (zero) mode of the free
        system is excluded.
    """
    _check_positive(EI=EI, rho=rho, L=L)
    _check_nonnegative(
        hub_radius=hub_radius, hub_inertia=hub_inertia, shaft_inertia=shaft_inertia,
        tip_mass=tip_mass, tip_inertia=tip_inertia,
    )
    if not joint_stiffness > 0.0:
        raise ValueError(f"joint_stiffness must be > 0 (math.inf for a rigid joint), got {joint_stiffness!r}")
    d = hub_radius / L
    mu = tip_mass / (rho * L)
    j = tip_inertia / (rho * L**3)
    jh = hub_inertia / (rho * L**3)
    js = shaft_inertia / (rho * L**3)
    c = 0.0 if math.isinf(joint_stiffness) else EI / (joint_stiffness * L)

    def f(beta: NDArray[np.float64]) -> NDArray[np.float64]:
        m = beta.shape[0]
        b4 = beta**4
        d0, d1 = _beam_basis(beta, 0.0), _beam_basis(beta, 1.0)
        moment, shear = _tip_rows(d1, beta, mu, j)
        n = 5 if motor_locked else 6
        mat = np.zeros((m, n, n))
        mat[:, 0, :4] = d0[:, 0, :]
        mat[:, 0, 4] = -d
        mat[:, 1, :4] = d0[:, 1, :]
        mat[:, 1, 4] = -1.0
        mat[:, 2, :4] = moment
        mat[:, 3, :4] = shear
        root_load = -d0[:, 2, :] + d * d0[:, 3, :]  # -(v''(0) - d v'''(0))
        if motor_locked:
            mat[:, 4, :4] = c * root_load
            mat[:, 4, 4] = 1.0 - c * jh * b4
        else:
            mat[:, 4, :4] = root_load
            mat[:, 4, 4] = -(jh + js) * b4
            mat[:, 4, 5] = js * b4
            mat[:, 5, 4] = c * js * b4
            mat[:, 5, 5] = 1.0 - c * js * b4
        return _scaled_det(mat)

    # The free system's first nonzero frequency is >= the locked system's first
    # (interlacing), so the locked Dunkerley bound is a safe scan start for both.
    beta_lb = _tip_mass_beta_lower_bound(mu, j, compliance=c, jh=jh, dr=d)
    beta = _first_roots(f, n_modes, min(0.5 * beta_lb, 0.5))
    return _omega(beta, EI, rho, L)


def load_inertia(
    rho: float, L: float, hub_radius: float, hub_inertia: float, tip_mass: float = 0.0, tip_inertia: float = 0.0
) -> float:
    """Inertia of hub + rigid beam + tip body about the hub centre [kg m^2].

    J_load = J_h + rho ((r+L)^3 - r^3)/3 + M (r+L)^2 + J.
    """
    r = hub_radius
    return hub_inertia + rho * ((r + L) ** 3 - r**3) / 3.0 + tip_mass * (r + L) ** 2 + tip_inertia


def rigid_joint_mode_frequency(
    rho: float,
    L: float,
    hub_radius: float,
    hub_inertia: float,
    joint_stiffness: float,
    shaft_inertia: float,
    tip_mass: float = 0.0,
    tip_inertia: float = 0.0,
    motor_locked: bool = False,
) -> float:
    """Joint-mode frequency of the shaft-spring-hub system with a rigid link.

    Two inertias on a spring: omega = sqrt(k_t (1/J_s + 1/J_load)) with the motor
    free, omega = sqrt(k_t / J_load) with the motor locked, J_load from
    :func:`load_inertia`. This is the EI -> inf limit of
    :func:`hub_joint_beam_frequencies`.

    Returns
    -------
    float
        Frequency [rad/s].
    """
    jl = load_inertia(rho, L, hub_radius, hub_inertia, tip_mass, tip_inertia)
    if motor_locked:
        return math.sqrt(joint_stiffness / jl)
    return math.sqrt(joint_stiffness * (1.0 / shaft_inertia + 1.0 / jl))


# ---------------------------------------------------------------------------
# 4. Rotating cantilever (centrifugal stiffening)
# ---------------------------------------------------------------------------
#
# Flapwise: EI w'''' - (N w')' + rho w_tt = 0,
#   N(x) = rho Omega^2 [(r+L)^2 - (r+x)^2]/2 + M Omega^2 (r+L)
#   (the centrifugal pull of everything outboard of x).
# In-plane (chordwise, inextensible): the centrifugal field also has a
# component along w, giving the extra softening -rho Omega^2 w (and -M Omega^2 w
# at the tip mass). Tip boundary conditions (variational, as in _tip_rows):
#   w''(L) = 0,  EI w'''(L) - N(L) w'(L) = -M omega^2 w(L)           (flap)
#                EI w'''(L) - N(L) w'(L) = -M (omega^2 + Omega^2) w(L) (in-plane)
# so the in-plane problem is the flap problem with omega^2 -> omega^2 + Omega^2:
# omega_inplane^2 = omega_flap^2 - Omega^2.
# Nondimensional (xi = x/L, gamma^2 = Omega^2 rho L^4/EI, d = r/L, mu = M/(rho L)):
#   w'''' - (n w')' - s gamma^2 w = lambda^2 w,  s = 1 (in-plane) or 0 (flap),
#   n(xi) = gamma^2 [(1+d)^2 - (d+xi)^2]/2 + mu gamma^2 (1+d).


def _rotating_galerkin(
    gamma: float, d: float, mu: float, inplane: bool, n_modes: int, degree: int = 30, j: float = 0.0
) -> NDArray[np.float64]:
    """Nondimensional lambda of the rotating cantilever by a Legendre spectral Ritz method.

    Global polynomial Rayleigh-Ritz (not finite elements): trial functions
    phi_k(xi) = int_0^xi int_0^t P_k(s) ds dt, with P_k the shifted Legendre
    polynomials on [0, 1], k = 0..degree. They satisfy the geometric boundary
    conditions phi(0) = phi'(0) = 0; the tip conditions are natural (they follow
    from the variational form). The quadratic forms of the nondimensional energy

        stiffness: int w''^2 + int n(xi) w'^2 [- s gamma^2 (int w^2 + mu w(1)^2)]
        mass:      int w^2 + mu w(1)^2 [+ j w'(1)^2]

    are integrated exactly by Gauss-Legendre quadrature. int phi_i'' phi_j'' =
    delta_ij/(2k+1), so the stiffness matrix is well conditioned and the
    symmetric-definite problem is solved for 1/lambda^2 (largest first).
    Convergence is exponential (degree 30 gives ~1e-14 for the lowest modes).

    ``j`` = J/(rho L^3), a tip rotary inertia, is supported for the
    non-rotating beam only (used by the tests as an independent check of the
    tip-body determinant); rotating tip bodies would add gyroscopic terms.
    """
    if j > 0.0 and gamma > 0.0:
        raise ValueError("tip rotary inertia is only supported for a non-rotating beam")
    nq = degree + 6
    xg, wg = np.polynomial.legendre.leggauss(nq)
    xi, wq = (xg + 1.0) / 2.0, wg / 2.0
    phi0, phi1, phi2, tip0, tip1 = [], [], [], [], []
    for k in range(degree + 1):
        p = np.polynomial.Legendre.basis(k, domain=[0.0, 1.0])
        p1, p0 = p.integ(1, lbnd=0.0), p.integ(2, lbnd=0.0)
        phi2.append(p(xi))
        phi1.append(p1(xi))
        phi0.append(p0(xi))
        tip0.append(p0(1.0))
        tip1.append(p1(1.0))
    phi0, phi1, phi2 = np.array(phi0), np.array(phi1), np.array(phi2)
    tip0, tip1 = np.array(tip0), np.array(tip1)
    g2 = gamma**2
    n = g2 * ((1 + d) ** 2 - (d + xi) ** 2) / 2.0 + mu * g2 * (1 + d)
    stiff = (phi2 * wq) @ phi2.T + (phi1 * (wq * n)) @ phi1.T
    mass = (phi0 * wq) @ phi0.T + mu * np.outer(tip0, tip0) + j * np.outer(tip1, tip1)
    if inplane:
        stiff = stiff - g2 * mass  # centrifugal softening of beam and tip mass
    if n_modes > degree // 2:
        raise ValueError(f"n_modes must be <= {degree // 2} for degree {degree}, got {n_modes}")
    try:
        ev = linalg.eigh(mass, stiff, eigvals_only=True)
    except linalg.LinAlgError as exc:  # stiffness not positive definite
        raise RuntimeError("rotating-beam stiffness is not positive definite") from exc
    ev = np.sort(ev)[::-1]
    return 1.0 / np.sqrt(ev[:n_modes])


def _rotating_series(
    gamma: float, d: float, mu: float, inplane: bool, n_modes: int, n_terms: int = 2000
) -> NDArray[np.float64]:
    """Nondimensional lambda of the rotating cantilever by power-series shooting.

    n(xi) = a0 + a1 xi + a2 xi^2 is a polynomial, so w = sum_k c_k xi^k
    converges on all of [0, 1]. Inserting it into
    w'''' - n w'' - n' w' - (lambda^2 + s gamma^2) w = 0 gives the recurrence

        (k+1)(k+2)(k+3)(k+4) c_{k+4} = (lambda^2 + s gamma^2 + a2 k (k+1)) c_k
                                       + a1 (k+1)^2 c_{k+1} + a0 (k+1)(k+2) c_{k+2}.

    The clamped root fixes c_0 = c_1 = 0; the two solutions c_2 = 1 and c_3 = 1
    are shot to the tip, where w''(1) = 0 and w'''(1) - n(1) w'(1) +
    mu (lambda^2 + s gamma^2) w(1) = 0 give a 2x2 determinant in lambda.
    Accurate while exp(sqrt(a0)) is moderate (about gamma (1 + 2d)^(1/2) < 20).
    """
    g2 = gamma**2
    a0 = g2 * ((1 + d) ** 2 - d**2) / 2.0 + mu * g2 * (1 + d)
    a1 = -g2 * d
    a2 = -g2 / 2.0
    s = g2 if inplane else 0.0
    n1 = a0 + a1 + a2  # n(1)

    def det(lam: NDArray[np.float64]) -> NDArray[np.float64]:
        lam2 = lam**2 + s
        cols = []
        for start in (2, 3):
            # window of coefficients c_i .. c_{i+3}; sums[p] = sum_k c_k k!/(k-p)!
            # = p-th derivative at xi = 1
            win = [np.zeros_like(lam) for _ in range(4)]
            win[start] = np.ones_like(lam)
            sums = np.zeros((4,) + lam.shape)
            biggest = np.ones_like(lam)
            for i in range(n_terms):
                ci = win[0]
                sums += ci * np.array([1.0, i, i * (i - 1.0), i * (i - 1.0) * (i - 2.0)])[:, None]
                nxt = (
                    (lam2 + a2 * i * (i + 1)) * ci + a1 * (i + 1) ** 2 * win[1]
                    + a0 * (i + 1) * (i + 2) * win[2]
                ) / ((i + 1) * (i + 2) * (i + 3) * (i + 4))
                win = win[1:] + [nxt]
                if i % 8 == 7:  # converged when the next terms are negligible
                    biggest = np.maximum(biggest, np.abs(sums[3]))
                    tail = max(float(np.max(np.abs(w) * (i + 4.0) ** 3 / biggest)) for w in win)
                    if tail < 1e-18:
                        break
            else:
                raise RuntimeError("power series did not converge; use method='galerkin'")
            w0, w1, w2, w3 = sums
            cols.append(np.stack([w2, w3 - n1 * w1 + mu * lam2 * w0], axis=1))
        m = np.stack(cols, axis=2)  # (n_lam, 2 rows, 2 solutions)
        return _scaled_det(m)

    # scan start: half the non-rotating Dunkerley bound (spin only stiffens the
    # flap modes, and the in-plane softening is outweighed by the tension)
    return _first_roots(det, n_modes, 0.5 * _tip_mass_beta_lower_bound(mu, 0.0) ** 2, step=5e-2)


def rotating_cantilever_flap_frequencies(
    EI: float,
    rho: float,
    L: float,
    hub_radius: float,
    spin_rate: float,
    n_modes: int = 4,
    tip_mass: float = 0.0,
    method: str = "galerkin",
    degree: int | None = None,
) -> NDArray[np.float64]:
    """Flapwise (out-of-plane) frequencies of a cantilever on a spinning hub.

    Solves EI w'''' - (N(x) w')' + rho w_tt = 0 with
    N(x) = rho Omega^2 [(r+L)^2 - (r+x)^2]/2 + M Omega^2 (r+L), clamped at the
    hub radius r, free at the tip (a point tip mass M, if any).

    Parameters
    ----------
    EI, rho, L
        Beam flexural rigidity [N m^2], mass per length [kg/m], length [m].
    hub_radius
        Radius r of the clamp [m].
    spin_rate
        Constant hub spin rate Omega [rad/s].
    n_modes
        Number of frequencies returned.
    tip_mass
        Point tip mass M [kg] (no rotary inertia).
    method
        ``"galerkin"`` (Legendre spectral Ritz, default) or ``"series"``
        (power-series shooting; independent cross-check, accurate while
        gamma*sqrt(1 + 2 r/L) stays below about 20).
    degree
        Polynomial degree of the Ritz method (default max(30, 3 n_modes)).

    Returns
    -------
    numpy.ndarray
        Frequencies [rad/s], ascending.
    """
    return _rotating(EI, rho, L, hub_radius, spin_rate, n_modes, tip_mass, False, method, degree)


def rotating_cantilever_inplane_frequencies(
    EI: float,
    rho: float,
    L: float,
    hub_radius: float,
    spin_rate: float,
    n_modes: int = 4,
    tip_mass: float = 0.0,
    method: str = "galerkin",
    degree: int | None = None,
) -> NDArray[np.float64]:
    """In-plane (chordwise) frequencies of an inextensible cantilever on a spinning hub.

    Solves EI w'''' - (N(x) w')' - rho Omega^2 w + rho w_tt = 0 directly (the
    tip mass also gets its -M Omega^2 w). Equivalent to
    omega_inplane^2 = omega_flap^2 - Omega^2, which the tests verify.
    Parameters as :func:`rotating_cantilever_flap_frequencies`.

    Returns
    -------
    numpy.ndarray
        Frequencies [rad/s], ascending.
    """
    return _rotating(EI, rho, L, hub_radius, spin_rate, n_modes, tip_mass, True, method, degree)


def _rotating(
    EI: float, rho: float, L: float, hub_radius: float, spin_rate: float, n_modes: int,
    tip_mass: float, inplane: bool, method: str, degree: int | None,
) -> NDArray[np.float64]:
    _check_positive(EI=EI, rho=rho, L=L)
    _check_nonnegative(hub_radius=hub_radius, tip_mass=tip_mass)
    if not math.isfinite(spin_rate):
        raise ValueError(f"spin_rate must be finite, got {spin_rate!r}")
    scale = math.sqrt(EI / (rho * L**4))
    gamma = abs(spin_rate) / scale
    d, mu = hub_radius / L, tip_mass / (rho * L)
    if method == "galerkin":
        lam = _rotating_galerkin(gamma, d, mu, inplane, n_modes, degree or max(30, 3 * n_modes))
    elif method == "series":
        lam = _rotating_series(gamma, d, mu, inplane, n_modes)
    else:
        raise ValueError(f"method must be 'galerkin' or 'series', got {method!r}")
    return lam * scale


# ---------------------------------------------------------------------------
# 5. Rigid planar two-link arm
# ---------------------------------------------------------------------------


def rigid_two_link_dynamics(
    q: ArrayLike,
    qd: ArrayLike,
    *,
    rho1: float,
    L1: float,
    r1: float = 0.0,
    Jh1: float = 0.0,
    Js1: float = 0.0,
    m_m2: float = 0.0,
    Js2: float = 0.0,
    Jh2: float = 0.0,
    rho2: float,
    L2: float,
    r2: float = 0.0,
    mL: float = 0.0,
    JL: float = 0.0,
    gravity: float = 9.81,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """Textbook rigid planar two-link arm: M(q) qdd + c(q, qd) + g(q) = tau.

    Convention: gravity along -Y, angles from +X counter-clockwise; q1 absolute
    angle of link 1, q2 angle of link 2 relative to link 1; tau_i is the
    generalised force on q_i.

    Derivation. e(a) = (cos a, sin a). Joint 2 is at P2 = a1 e(q1), a1 = r1 + L1.
    Bodies turning with q1: shaft 1, hub 1 and rod 1 (mass per length rho1 on
    radii [r1, r1+L1]): inertia about joint 1
        I1 = Js1 + Jh1 + rho1 ((r1+L1)^3 - r1^3)/3.
    Point masses at P2: motor 2 (m_m2). Bodies turning with q1 + q2: shaft 2,
    hub 2 (Js2, Jh2, about joint 2), rod 2 (rho2 on radii [r2, r2+L2] from
    joint 2), payload (mL at a2 = r2 + L2, rotary JL). A point of link 2 at
    radius s moves with v = a1 q1d e'(q1) + s (q1d + q2d) e'(q1+q2), so
        |v|^2 = a1^2 q1d^2 + s^2 (q1d+q2d)^2 + 2 a1 s cos(q2) q1d (q1d+q2d).
    Integrating over link 2 and payload with their zeroth, first and second
    moments about joint 2,
        m_d = rho2 L2 + mL,
        S2  = rho2 ((r2+L2)^2 - r2^2)/2 + mL a2,
        I2  = Js2 + Jh2 + JL + rho2 ((r2+L2)^3 - r2^3)/3 + mL a2^2,
    gives T = 1/2 [A q1d^2 + I2 (q1d+q2d)^2 + 2 C cos(q2) q1d (q1d+q2d)] with
        A = I1 + (m_m2 + m_d) a1^2,   C = a1 S2.
    Hence M = [[A + I2 + 2C cos q2, I2 + C cos q2], [I2 + C cos q2, I2]].
    Lagrange: d/dt dT/dq1d - dT/dq1 gives c1 = -C sin(q2) (2 q1d q2d + q2d^2);
    for q2, dT/dq2 = -C sin(q2) q1d (q1d + q2d) gives c2 = C sin(q2) q1d^2.
    Potential V = g [ (S1 + (m_m2 + m_d) a1) sin q1 + S2 sin(q1+q2) ] with
    S1 = rho1 ((r1+L1)^2 - r1^2)/2, so
        g1 = g [(S1 + (m_m2 + m_d) a1) cos q1 + S2 cos(q1+q2)],
        g2 = g S2 cos(q1+q2).

    Parameters
    ----------
    q, qd
        Joint angles (q1, q2) [rad] and rates [rad/s].
    rho1, L1, r1, Jh1, Js1
        Link 1 mass per length, length, hub radius; hub 1 and shaft 1 inertias.
    m_m2, Js2, Jh2
        Motor-2 point mass at joint 2; shaft 2 and hub 2 inertias.
    rho2, L2, r2
        Link 2 mass per length, length, hub radius.
    mL, JL
        Payload mass at the tip of link 2 and its rotary inertia.
    gravity
        Gravitational acceleration along -Y [m/s^2].

    Returns
    -------
    M : numpy.ndarray
        (2, 2) mass matrix.
    c : numpy.ndarray
        (2,) Coriolis/centrifugal vector.
    g : numpy.ndarray
        (2,) gravity vector.
    """
    q1, q2 = np.asarray(q, dtype=float)
    q1d, q2d = np.asarray(qd, dtype=float)
    a1, a2 = r1 + L1, r2 + L2
    I1 = Js1 + Jh1 + rho1 * ((r1 + L1) ** 3 - r1**3) / 3.0
    S1 = rho1 * ((r1 + L1) ** 2 - r1**2) / 2.0
    m_d = rho2 * L2 + mL
    S2 = rho2 * ((r2 + L2) ** 2 - r2**2) / 2.0 + mL * a2
    I2 = Js2 + Jh2 + JL + rho2 * ((r2 + L2) ** 3 - r2**3) / 3.0 + mL * a2**2
    A = I1 + (m_m2 + m_d) * a1**2
    C = a1 * S2
    c2, s2 = math.cos(q2), math.sin(q2)
    M = np.array([[A + I2 + 2 * C * c2, I2 + C * c2], [I2 + C * c2, I2]])
    cvec = np.array([-C * s2 * (2 * q1d * q2d + q2d**2), C * s2 * q1d**2])
    gvec = gravity * np.array(
        [(S1 + (m_m2 + m_d) * a1) * math.cos(q1) + S2 * math.cos(q1 + q2), S2 * math.cos(q1 + q2)]
    )
    return M, cvec, gvec
