"""Natural frequencies and mode shapes of the arm.

About an equilibrium ``q_e`` (velocities zero, constant torques ``u_e``) the
free vibration obeys ``M dqdd + K dq = 0`` with ``M = M(q_e)`` and
``K = -(df/dq)(q_e, 0, u_e)``, where ``f`` is the right-hand side of
``M qdd = f``: ``K`` holds, besides the beam and joint stiffness, the
geometric stiffness of the preload (gravity, the centrifugal pull of a spin),
which the foreshortening in the model's kinematics produces.  The frequencies
solve ``K phi = omega^2 M phi`` (``scipy.linalg.eigh``; mass-normalised
modes).  Every frequency belongs to a boundary condition of the motors:
shafts free (loaded by constant torques) or locked (``lock_motors=True``);
results, tables and figures name it.  A steady spin of joint 1 is
linearised in the rotating frame (gyroscopic terms, first-order
eigenproblem).  Each mode's kinetic energy is split exactly into motor, hub,
link and payload shares.  :func:`modal_analysis` details the method.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any, Iterable

import casadi as ca
import numpy as np
import scipy.linalg

from . import fem
from .equilibrium import _solve_free
from . import _validate as _v
from .derivatives import check_point as _check_point
from .derivatives import model_derivatives as _functions
from .derivatives import require_finite as _require_finite
from .model import FlexibleManipulator, _assemble
from .plotting_modes import _draw as _draw_modes

__all__ = ["ModalResult", "modal_analysis", "natural_frequencies", "PARTS"]

#: Names of the parts whose kinetic-energy shares are reported.
PARTS: tuple[str, ...] = ("motor", "hub", "link", "payload")

@dataclass(frozen=True)
class ModalResult:
    """Natural frequencies, mode shapes and kinetic-energy shares.

    Attributes
    ----------
    frequencies : numpy.ndarray
        Natural frequencies [rad/s], ascending, rigid-body modes excluded.
    modes : numpy.ndarray
        Mode vectors, shape ``(nq, n_modes)``, one column per frequency, in the
        model's full coordinates (zeros at held or prescribed coordinates),
        mass-normalised (``phi^H M phi = 1``); real unless gyroscopic coupling
        makes them complex.
    energy_shares : dict of str to numpy.ndarray
        For each part in :data:`PARTS`, the share (0..1) of each mode's kinetic
        energy in it; the shares of a mode sum to 1.
    x, u : numpy.ndarray
        Linearisation point: state (for a spin, ``theta_1_dot = spin_rate``) and
        torques.
    free_indices : list of int
        Coordinates that vibrate (indices into ``q``).
    lock_motors : bool
    spin_rate : float or None
    n_rigid : int
        Number of rigid-body modes: numerically zero ones plus those in
        ``rigid_frequencies``.
    rigid_frequencies : numpy.ndarray
        Frequencies [rad/s] of the rigid-body modes that gravity or a spin
        restores (nonzero but with strain-energy share < ``rigid_tol``).
    strain_shares : numpy.ndarray
        Each mode's share of potential energy stored in the beams and joint
        springs (the rest is the geometric stiffness of the preload).
    unstable_rates : numpy.ndarray
        Growth rates [1/s] of unstable modes (``omega^2 < 0``); empty if stable.
    residual : float
        Force residual of the free coordinates at ``x`` [N or N m] (zero at an
        equilibrium).
    coordinate_names : list of str
    model : FlexibleManipulator or None
        The analysed model (not compared; :func:`plot_mode_shapes` draws with it).
    """

    frequencies: np.ndarray
    modes: np.ndarray
    energy_shares: dict[str, np.ndarray]
    x: np.ndarray
    u: np.ndarray
    free_indices: list[int]
    lock_motors: bool
    spin_rate: float | None
    n_rigid: int
    rigid_frequencies: np.ndarray
    strain_shares: np.ndarray
    unstable_rates: np.ndarray
    residual: float
    coordinate_names: list[str]
    model: FlexibleManipulator | None = field(default=None, repr=False, compare=False)

    @property
    def frequencies_hz(self) -> np.ndarray:
        """Natural frequencies [Hz]."""
        return self.frequencies / (2.0 * math.pi)

    @property
    def n_modes(self) -> int:
        """Number of (non-rigid) modes."""
        return int(self.frequencies.size)

    def table(self, n_modes: int | None = 10) -> str:
        """Text table: mode, frequency [Hz] and kinetic-energy shares [%].

        The header names the boundary condition (motors locked or motor
        shafts free) the frequencies belong to.

        Parameters
        ----------
        n_modes : int or None
            Number of modes listed (all when None).
        """
        if n_modes is not None:
            n_modes = _v.integer("n_modes", n_modes, low=1)
        n = self.n_modes if n_modes is None else min(int(n_modes), self.n_modes)
        head = f"{'mode':>4}  {'f [Hz]':>11}  " + "  ".join(f"{p:>8}" for p in PARTS)
        bc = "motors locked" if self.lock_motors else "motor shafts free"
        lines = [head + f"   ({bc}; shares of kinetic energy)", "-" * len(head)]
        for k in range(n):
            shares = "  ".join(f"{100 * self.energy_shares[p][k]:7.1f}%" for p in PARTS)
            lines.append(f"{k + 1:>4}  {self.frequencies_hz[k]:11.3f}  {shares}")
        return "\n".join(lines)

    def plot(self, modes: Iterable[int] | int = 4, *, ax: Any = None, fig: Any = None, scale: float = 0.15,
             ncols: int | None = None, show_shares: bool = True) -> Any:
        """The deformed arm per mode, one panel each (:func:`flexmanip.plot_mode_shapes`).

        Parameters
        ----------
        modes : int or iterable of int
            Number of lowest modes, or the 0-based mode numbers to draw.
        ax : sequence of matplotlib Axes, optional
            Draw into these, one per mode (:mod:`flexmanip.plot_axes`).
        fig : matplotlib.figure.Figure, optional
            Add the panels to this figure.
        scale : float
            Largest displacement drawn, as a fraction of the arm's reach.
        ncols : int, optional
            Panels per row of a new grid (default: up to 4).
        show_shares : bool
            Kinetic-energy shares in the panel titles (explained in the caption).

        Returns
        -------
        matplotlib.axes.Axes or numpy.ndarray of Axes
            The Axes drawn on (one Axes for one mode).
        """
        from .plot_axes import returned

        return returned(_draw_modes(self, modes, scale=scale, ncols=ncols, ax=ax, fig=fig,
                                    show_shares=show_shares)[1])

    def to_pandas(self) -> Any:
        """The modes as a pandas DataFrame, one row per mode.

        Columns: ``frequency_hz``, ``frequency_rad_s``, the kinetic-energy
        shares (0..1) ``share_motor``, ``share_hub``, ``share_link``,
        ``share_payload`` and ``strain_share``; index ``mode`` (1 = lowest).
        ``attrs`` records the boundary condition (``lock_motors``,
        ``spin_rate``).  Needs pandas.

        Returns
        -------
        pandas.DataFrame
        """
        from ._optional import require_pandas

        pd = require_pandas("ModalResult.to_pandas()")
        data = {"frequency_hz": self.frequencies_hz, "frequency_rad_s": self.frequencies}
        data.update({f"share_{p}": np.asarray(self.energy_shares[p]) for p in PARTS})
        data["strain_share"] = np.asarray(self.strain_shares)
        df = pd.DataFrame(data, index=pd.Index(np.arange(1, self.n_modes + 1), name="mode"))
        df.attrs.update(lock_motors=bool(self.lock_motors), spin_rate=self.spin_rate,
                        boundary_condition="motors locked" if self.lock_motors else "motor shafts free")
        return df


# ----------------------------------------------------------------------
# operating point
# ----------------------------------------------------------------------
def _operating_point(
    model: FlexibleManipulator, x: Any, u: Any, lock_motors: bool, spin_rate: float | None,
    tol: float, max_iter: int,
) -> tuple[np.ndarray, np.ndarray, list[int]]:
    thetas = list(model.theta_indices)
    nq = model.nq
    if spin_rate is None:
        held = thetas if lock_motors else []
        free = [i for i in range(nq) if i not in held]
        if x is None:
            if u is not None:
                raise ValueError("u given without x: give the state x to linearise about "
                                 "(the default is the static equilibrium at theta = 0 with its holding torques)")
            # static equilibrium with the shafts held at 0 (as flexmanip.static_equilibrium,
            # with the cached Hessian of V); u = the holding torques
            others = [i for i in range(nq) if i not in thetas]
            xe = np.zeros(model.nx)
            if others:
                xe, _ = _solve_free(model, xe, np.zeros(model.nu), others, tol, max_iter)
            g, _ = _functions(model).V(xe)
            return xe, np.asarray(g).ravel()[thetas], free
        xe, ue = _check_point(model, x, u)
        if u is None:  # holding torques: balance the shaft rows at x
            _, f = _functions(model).Mf(xe, np.zeros(model.nu))
            ue = -np.asarray(f).ravel()[thetas]
        return xe, ue, free

    spin = float(spin_rate)
    if not math.isfinite(spin):
        raise ValueError(f"spin_rate must be a finite number [rad/s], got {spin_rate!r}")
    if model.params.gravity != 0.0:
        raise ValueError(
            f"spin_rate needs gravity = 0 (got gravity = {model.params.gravity}): in a vertical plane "
            "a spinning arm has no steady relative equilibrium; use dataclasses.replace(params, gravity=0.0)"
        )
    held = thetas if lock_motors else thetas[:1]
    free = [i for i in range(nq) if i not in held]
    xe, ue = _check_point(model, x, u)
    xe = xe.copy()
    xe[nq:] = 0.0
    xe[nq + thetas[0]] = spin
    if free:
        xe, _ = _solve_free(model, xe, ue, free, tol, max_iter)
    return xe, ue, free


# ----------------------------------------------------------------------
# kinetic-energy split
# ----------------------------------------------------------------------
def _kinematic_jacobians(model: FlexibleManipulator) -> ca.Function:
    """``x -> (d beta/dq, d vec(joint_positions)/dq, d end_effector/dq)`` (kept in ``model.cache``)."""
    def build() -> ca.Function:
        s = model.symbols()
        x, q = s["x"], s["q"]
        beta = model.hub_angles(x)
        xy = model.joint_positions(x)
        ee = model.end_effector(x)
        return ca.Function("kin_jac", [x], [ca.jacobian(beta, q), ca.jacobian(ca.vec(xy), q), ca.jacobian(ee, q)])

    return model.cache.get("modal.kinematic_jacobians", build)


def part_mass_matrices(model: FlexibleManipulator, x: np.ndarray) -> dict[str, np.ndarray]:
    """The mass matrix at ``x`` split into the parts in :data:`PARTS`.

    Parameters
    ----------
    model : FlexibleManipulator
    x : array_like of shape (nx,)
        State (only ``q`` matters).

    Returns
    -------
    dict of str to numpy.ndarray
        ``nq x nq`` matrices, summing to ``model.mass_matrix(q)``; see the
        module docstring for their construction.
    """
    x, _ = _check_point(model, x, None)
    if model.is_reduced:            # project the full model's parts on the reduction's basis
        P = model.basis
        return {name: P.T @ part @ P for name, part in part_mass_matrices(model.full_model, model.expand(x)).items()}
    p = model.params
    nq = model.nq
    Jb, Jp, Je = (np.asarray(a) for a in _kinematic_jacobians(model)(x))
    parts = {name: np.zeros((nq, nq)) for name in PARTS}
    for i, (link, joint, lay) in enumerate(zip(p.links, p.joints, model._layout)):
        b = Jb[i]
        a = b.copy()
        if lay.psi is not None:
            a[lay.psi] -= 1.0
        parts["motor"] += joint.shaft_inertia * np.outer(a, a)
        parts["hub"] += link.hub_inertia * np.outer(b, b)
        if i > 0:
            P = Jp[2 * i: 2 * i + 2]           # d(x_i, y_i)/dq: vec(2xN) column-major
            parts["motor"] += joint.motor_mass * P.T @ P
            parts["hub"] += link.hub_mass * P.T @ P
    c = Jb[-1].copy()
    last = model._layout[-1]
    if last.elastic:
        c[last.elastic[-1]] += 1.0             # tip slope of the last link
    parts["payload"] = p.payload.mass * Je.T @ Je + p.payload.inertia * np.outer(c, c)
    M = np.asarray(model.mass_matrix(x[:nq]))
    parts["link"] = M - parts["motor"] - parts["hub"] - parts["payload"]
    return parts


# ----------------------------------------------------------------------
# eigenproblem
# ----------------------------------------------------------------------
def _normalise(phi: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Mass-normalise the columns, phase so that the largest entry is real positive."""
    out = np.array(phi, dtype=complex)
    for k in range(out.shape[1]):
        v = out[:, k]
        v = v / math.sqrt(max(float(np.real(v.conj() @ M @ v)), 1e-300))
        j = int(np.argmax(np.abs(v)))
        v = v * (abs(v[j]) / v[j])
        out[:, k] = v
    if np.max(np.abs(out.imag), initial=0.0) <= 1e-9 * max(np.max(np.abs(out.real), initial=0.0), 1e-300):
        return out.real.copy()
    return out


def modal_analysis(
    model: FlexibleManipulator,
    x: Any = None,
    u: Any = None,
    lock_motors: bool = False,
    spin_rate: float | None = None,
    *,
    n_modes: int | None = None,
    zero_tol: float = 1e-12,
    rigid_tol: float = 1e-3,
    tol: float = 1e-10,
    max_iter: int = 50,
) -> ModalResult:
    """Natural frequencies, mass-normalised mode shapes and kinetic-energy shares.

    Parameters
    ----------
    model : FlexibleManipulator
        The arm.
    x : array_like of shape (nx,), optional
        State to linearise about. Default: the static equilibrium under
        gravity with the shafts at ``theta = 0`` (:func:`flexmanip.static_equilibrium`).
        With ``spin_rate`` it is the starting guess (its ``theta`` and the held
        angles are kept; velocities are replaced by the steady spin).
    u : array_like of shape (nu,), optional
        Constant joint torques [N m]. Default: the holding torques of ``x``
        (static case), zeros (spin case). Only allowed together with ``x``.
    lock_motors : bool
        Hold every shaft angle ``theta_i`` (True) or leave the shafts free,
        loaded by constant torques (False).
    spin_rate : float, optional
        Joint 1 turning at this constant rate [rad/s]; linearised in the
        rotating frame about the steady relative equilibrium (needs
        ``gravity = 0``).
    n_modes : int, optional
        Keep only the lowest ``n_modes`` modes (>= 1); all by default.
    zero_tol : float
        Relative threshold for rigid-body modes: ``|omega^2| <= zero_tol *
        max|omega^2|`` is dropped (0 <= zero_tol < 1).
    rigid_tol : float
        Modes whose strain-energy share of potential energy is below this
        (0 <= rigid_tol < 1) are rigid-body modes restored only by gravity or
        the spin; they go to ``rigid_frequencies``.
    tol, max_iter : float, int
        Newton tolerance and iteration limit for the equilibrium.

    Returns
    -------
    ModalResult

    Raises
    ------
    RuntimeError
        If the (relative) equilibrium cannot be found.

    Notes
    -----
    About an equilibrium ``q_e`` (velocities zero, constant torques ``u_e``) the
    free vibration obeys ``M dqdd + K dq = 0`` with

        M = M(q_e),   K = -(df/dq)(q_e, 0, u_e),

    where ``f`` is the right-hand side of ``M qdd = f``.  ``K`` therefore contains,
    besides the beam and joint stiffness, the geometric stiffness of the preload
    (gravity; the centrifugal pull when spinning) - the foreshortening in the
    model's kinematics produces it.  The natural frequencies solve the generalised
    symmetric eigenproblem ``K phi = omega^2 M phi`` (``scipy.linalg.eigh``), and
    the mode vectors are mass-normalised, ``phi^T M phi = 1``.

    Motor shafts.  With ``lock_motors=False`` every ``theta_i`` is a free
    coordinate loaded by a constant torque (the holding torque of the
    equilibrium); in zero gravity each free shaft then adds a rigid-body
    (zero-frequency) mode, which is excluded.  With ``lock_motors=True`` the rows
    and columns of every ``theta_i`` are removed (shafts held by stiff position
    loops).

    Steady spin.  With ``spin_rate = Omega``, ``theta_1 = Omega t`` is prescribed
    (``theta_1`` removed, ``theta_1_dot = Omega``) and the other coordinates sit at
    their steady relative equilibrium ``f_free(q, Omega e_1, u) = 0`` (Newton on the
    CasADi residual).  In the rotating frame the perturbations obey
    ``M dqdd + G dqd + K dq = 0`` with the gyroscopic ``G = -df/dqd`` (its skew part;
    the symmetric part is damping and is dropped, as everywhere here: the
    frequencies are undamped).  With ``G != 0`` the quadratic eigenproblem is solved
    in first-order form, ``omega = Im(lambda)`` of the eigenvalues
    ``lambda = +- i omega``.  In the vertical plane the spinning arm has no steady
    relative equilibrium, so ``spin_rate`` needs ``gravity = 0``.

    Rigid-body modes.  An eigenvalue ``omega^2`` with
    ``|omega^2| <= zero_tol * max|omega^2|`` is numerically zero (the eigensolver's
    rounding error is about ``eps * max|omega^2|``; the default ``zero_tol = 1e-12``
    keeps a four-decade margin above it) and is dropped.  With free shafts and
    gravity (or a spin) the shafts' rigid-body motions are not exactly free: the
    horizontal arm's static sag puts its centre of mass a little below the joint
    axis, so it swings as a very slow pendulum (about 0.04 Hz for the paper arm).
    Such modes store almost no strain energy: a mode whose share of potential
    energy in the beams and joint springs, ``phi^T K_el phi / omega^2``, is below
    ``rigid_tol`` (default 1e-3) is classed as a rigid-body mode too; it is kept
    apart in :attr:`ModalResult.rigid_frequencies` and not counted among the
    natural frequencies (the elastic modes).  ``rigid_tol = 0`` keeps them all.  Eigenvalues below
    ``-zero_tol * max|omega^2|`` mean the equilibrium is unstable (e.g. an arm
    balanced upright with free motors); they are excluded from the frequencies, a
    ``RuntimeWarning`` is issued and their growth rates are kept in
    :attr:`ModalResult.unstable_rates`.

    Kinetic-energy shares.  For a mode with modal velocity ``qd = phi`` the kinetic
    energy is ``1/2 phi^H M phi``.  ``M`` splits exactly into the parts of the arm
    because ``T`` is a sum over bodies, each a quadratic form in the body's own
    velocities, whose Jacobians the model exposes::

        motor   sum_i J_s,i a_i a_i^T + m_motor,i P_i^T P_i
        hub     sum_i J_h,i b_i b_i^T + m_hub,i P_i^T P_i
        payload m_L E^T E + J_L c c^T
        link    M - (motor + hub + payload)

    with ``b_i = d beta_i/dq`` (hub angle), ``a_i = b_i - e_psi_i`` (shaft angle
    ``alpha_i = beta_i - psi_i``), ``P_i = d O_i/dq`` (joint axis ``i >= 2``, where
    the lumped motor and hub masses sit), ``E = d(end effector)/dq`` and ``c =
    b_N + e_s`` (the payload turns with the last tip slope ``s``).  The link
    share is the remainder, which is the beams' kinetic energy (their integral is
    the only other term of ``T``).
    """
    _v.instance("model", model, FlexibleManipulator, what="a FlexibleManipulator")
    lock_motors = _v.boolean("lock_motors", lock_motors)
    zero_tol = _v.real("zero_tol", zero_tol, low=0.0, high=1.0, high_inclusive=False)
    rigid_tol = _v.real("rigid_tol", rigid_tol, low=0.0, high=1.0, high_inclusive=False)
    tol = _v.positive("tol", tol)
    max_iter = _v.integer("max_iter", max_iter, low=1)
    if n_modes is not None:
        n_modes = _v.integer("n_modes", n_modes, low=1)
    if spin_rate is not None:
        spin_rate = _v.real("spin_rate", spin_rate)

    xe, ue, free = _operating_point(model, x, u, bool(lock_motors), spin_rate, tol, max_iter)
    nq = model.nq
    d = _functions(model)
    M, f = (np.asarray(a) for a in d.Mf(xe, ue))
    _require_finite("modal_analysis", {"M(q)": M, "f(x, u)": f})
    f = f.ravel()
    Mr = M[np.ix_(free, free)]
    # acceleration of the free coordinates with the others held (zero at an equilibrium)
    qdd = np.zeros(nq)
    if free:
        qdd[free] = np.linalg.solve(Mr, f[free])
    residual = float(np.max(np.abs(f[free]), initial=0.0))
    # away from an equilibrium M(q) qdd also varies with q; at an equilibrium (Newton leaves
    # |qdd| ~ 1e-9) the term is negligible and its costly Jacobian is skipped
    dMv = np.asarray(d.dMv(xe, qdd)) if np.max(np.abs(qdd), initial=0.0) > 1e-6 else 0.0
    if not np.any(xe[nq:]):
        # at rest: -df/dq = d2V/dq2 (T is quadratic in qdot), df/dqd is damping only
        _, H = d.V(xe)
        K = (np.asarray(H) + dMv)[np.ix_(free, free)]
        G = np.zeros_like(K)
    else:
        fx = np.asarray(d.fx(xe, ue))
        K = -(fx[:, :nq] - dMv)[np.ix_(free, free)]
        G = -fx[:, nq:][np.ix_(free, free)]
        G = 0.5 * (G - G.T)                 # gyroscopic part; the symmetric part is damping
    _require_finite("modal_analysis", {"K": K, "G": G})
    n = len(free)

    empty = np.zeros(0)
    if n == 0:
        return ModalResult(empty, np.zeros((nq, 0)), {p: empty for p in PARTS}, xe, ue, free,
                           bool(lock_motors), spin_rate, 0, empty, empty, empty, residual,
                           list(model.coordinate_names), model)

    k_norm = np.linalg.norm(K)
    m_norm = np.linalg.norm(Mr)
    asym = np.linalg.norm(K - K.T) / max(k_norm, 1e-300)
    gyro = np.linalg.norm(G) / max(math.sqrt(k_norm * m_norm), 1e-300)
    if asym <= 1e-8 and gyro <= 1e-12:
        lam, vec = scipy.linalg.eigh(0.5 * (K + K.T), Mr)
        lam_max = float(np.max(np.abs(lam)))
        rigid = np.abs(lam) <= zero_tol * lam_max
        unstable = lam < -zero_tol * lam_max
        keep = ~rigid & ~unstable
        freqs = np.sqrt(lam[keep])
        phi = vec[:, keep]
        rates = np.sqrt(-lam[unstable])
    else:
        # first-order form of M qdd + G qd + K q = 0
        Minv = np.linalg.inv(Mr)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ G]])
        lam, vec = np.linalg.eig(A)
        lam_max = float(np.max(np.abs(lam)))
        rigid = np.abs(lam) ** 2 <= zero_tol * lam_max**2
        unstable = (lam.real > math.sqrt(zero_tol) * lam_max) & ~rigid
        keep = ~rigid & ~unstable & (lam.imag > 0.0)
        freqs = lam.imag[keep]
        phi = vec[:n, keep]
        rates = np.sort(lam.real[unstable])
        order = np.argsort(freqs)
        freqs, phi = freqs[order], phi[:, order]
    n_zero = int(np.count_nonzero(rigid) if asym <= 1e-8 and gyro <= 1e-12 else np.count_nonzero(rigid) // 2)
    if rates.size:
        warnings.warn(
            f"the linearisation point is unstable: {rates.size} mode(s) with omega^2 < 0 "
            f"(growth rates {np.array2string(rates, precision=3)} 1/s) are excluded from the frequencies",
            RuntimeWarning, stacklevel=2,
        )
    phi = _normalise(phi, Mr)
    # strain-energy share of each mode's potential energy: rigid-body modes restored by the preload only
    K_el = _elastic_stiffness(model)[np.ix_(free, free)]
    strain = np.real(np.einsum("ik,ij,jk->k", phi.conj(), K_el, phi))
    total = np.real(np.einsum("ik,ij,jk->k", phi.conj(), K, phi))
    strain = strain / np.where(np.abs(total) > 0, total, 1.0)
    pendulum = strain < float(rigid_tol)
    rigid_freqs = np.asarray(freqs[pendulum], dtype=float)
    freqs, phi, strain = freqs[~pendulum], phi[:, ~pendulum], strain[~pendulum]
    if n_modes is not None:
        freqs, phi, strain = freqs[: int(n_modes)], phi[:, : int(n_modes)], strain[: int(n_modes)]
    full = np.zeros((nq, phi.shape[1]), dtype=phi.dtype)
    full[free] = phi

    parts = part_mass_matrices(model, xe)
    denom = np.real(np.einsum("ik,ij,jk->k", full.conj(), M, full))
    shares = {}
    for name in PARTS:
        e = np.real(np.einsum("ik,ij,jk->k", full.conj(), parts[name], full))
        shares[name] = e / np.where(denom > 0, denom, 1.0)
    return ModalResult(
        frequencies=np.asarray(freqs, dtype=float), modes=full, energy_shares=shares, x=xe, u=ue,
        free_indices=free, lock_motors=bool(lock_motors),
        spin_rate=None if spin_rate is None else float(spin_rate), n_rigid=n_zero + int(rigid_freqs.size),
        rigid_frequencies=rigid_freqs, strain_shares=np.asarray(strain, dtype=float),
        unstable_rates=np.asarray(rates, dtype=float), residual=residual,
        coordinate_names=list(model.coordinate_names), model=model,
    )


def _elastic_stiffness(model: FlexibleManipulator) -> np.ndarray:
    """Hessian of the strain energy (beams and joint springs) in the model's coordinates."""
    if model.is_reduced:
        return model.basis.T @ _elastic_stiffness(model.full_model) @ model.basis
    p = model.params
    K = np.zeros((model.nq, model.nq))
    for link, joint, lay in zip(p.links, p.joints, model._layout):
        if lay.psi is not None:
            K[lay.psi, lay.psi] += joint.stiffness
        if lay.elastic:
            n_el = link.n_elements
            idx = list(lay.elastic)
            K[np.ix_(idx, idx)] += _assemble(fem.stiffness_matrix(link.length / n_el, link.EI), n_el)
    return K


def natural_frequencies(
    model: FlexibleManipulator,
    x: Any = None,
    u: Any = None,
    lock_motors: bool = False,
    spin_rate: float | None = None,
    **kwargs: Any,
) -> np.ndarray:
    """Natural frequencies [rad/s] of the arm, ascending, rigid-body modes excluded.

    The frequencies of :func:`modal_analysis` (same parameters).

    Parameters
    ----------
    model : FlexibleManipulator
        The arm.
    x, u : array_like, optional
        Linearisation point (state, torques); by default the static
        equilibrium under gravity at ``theta = 0`` with its holding torques.
    lock_motors : bool
        Hold every motor shaft ``theta_i`` (remove them from the free
        coordinates).
    spin_rate : float, optional
        Joint 1 turning at this constant rate [rad/s]; linearised in the
        rotating frame about the steady relative equilibrium (needs
        ``gravity = 0``).
    **kwargs
        Further options of :func:`modal_analysis` (tolerances).

    Returns
    -------
    numpy.ndarray
        Natural frequencies [rad/s].

    Examples
    --------
    >>> import flexmanip as fm
    >>> model = fm.FlexibleManipulator(fm.ManipulatorParams.paper(payload=True))
    >>> w = fm.natural_frequencies(model)            # about the static equilibrium at theta = 0
    >>> w_locked = fm.natural_frequencies(model, lock_motors=True)
    """
    return modal_analysis(model, x, u, lock_motors, spin_rate, **kwargs).frequencies
