"""Modal reduction of the arm: shaft angles plus a few modal coordinates.

:func:`reduce_model` keeps every shaft angle ``theta_i`` and replaces the
torsional and elastic coordinates by a few modal coordinates ``eta``:
``q = P [theta; eta]`` with ``P = [[I, 0], [0, Phi]]``.  ``Phi`` holds the
lowest modes of the arm with its shafts free (default: the modes that ring
after a move) or locked (fixed-interface modes, as in Craig-Bampton), taken
at one or several configurations (a move's start and goal) and
M-orthonormalised together; under gravity the static sags there are added,
so the reduced equilibria are the full model's.

:class:`ReducedManipulator` is the Galerkin projection: its energies are the
full model's at ``q = P q_r``, so every nonlinear coupling is kept and only
the motion outside the span of ``Phi`` (joint modes, high beam modes, which
make the full model stiff and a smooth torque barely excites) is dropped.
:class:`FloatingFrameManipulator` has the same coordinates with the cheaper
energies of :mod:`flexmanip.floating_frame`.  A :class:`ReductionRecipe`
records the arguments, so a saved result rebuilds its reduced model.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import casadi as ca
import numpy as np
import scipy.linalg

from . import _validate as _v
from . import floating_frame
from .equilibrium import static_equilibrium
from .modal import modal_analysis
from .model import FlexibleManipulator

__all__ = ["ReducedManipulator", "FloatingFrameManipulator", "ReductionRecipe", "reduce_model"]

_SHAFTS = ("free", "locked")
_FORMULATIONS = ("galerkin", "floating_frame")


@dataclass(frozen=True)
class ReductionRecipe:
    """How :func:`reduce_model` made a reduced model: the arguments that rebuild it.

    Every reduced model made by :func:`reduce_model` carries its recipe
    (``reduced.reduction``), and so does a :class:`~flexmanip.SimulationResult`
    simulated on it, in memory and in its saved files: a reloaded result
    rebuilds the reduced model with ``recipe.apply(full)``.  The reduction is
    deterministic, so the rebuilt model has the same basis and equations.

    Attributes
    ----------
    n_modes : int
        Modes kept per configuration (>= 1).
    at : tuple of tuple of float
        The shaft configurations [rad] the modes were taken at, one tuple of
        ``N`` angles each (``reduce_model``'s default ``at=None`` is recorded
        as the one configuration ``theta = 0``).
    shafts : {"free", "locked"}
        Which modes (see :func:`reduce_model`).
    rank_tol : float
        Basis rank tolerance, 0 < rank_tol < 1.
    formulation : {"galerkin", "floating_frame"}
        How the reduced energies are formed.
    """

    n_modes: int
    at: tuple
    shafts: str = "free"
    rank_tol: float = 1e-8
    formulation: str = "galerkin"

    def __post_init__(self) -> None:
        set_ = object.__setattr__                           # frozen: normalise in place
        set_(self, "n_modes", _v.integer("n_modes", self.n_modes, low=1))
        at = _v.real_array("at", self.at, (None, None), shape_text="(k, N) (k >= 1 shaft configurations [rad])")
        if at.shape[0] < 1 or at.shape[1] < 1:
            raise ValueError(f"at must hold at least one shaft configuration, got shape {at.shape}")
        set_(self, "at", tuple(tuple(float(v) for v in row) for row in at))
        set_(self, "shafts", _v.choice("shafts", self.shafts, _SHAFTS))
        set_(self, "rank_tol", _v.real("rank_tol", self.rank_tol, low=0.0, high=1.0, low_inclusive=False,
                                       high_inclusive=False))
        set_(self, "formulation", _v.choice("formulation", self.formulation, _FORMULATIONS))

    def apply(self, model: FlexibleManipulator, compile: "bool | str" = "auto") -> "ReducedManipulator":
        """Reduce ``model`` with this recipe.

        Parameters
        ----------
        model : FlexibleManipulator
            The full arm (with ``N`` joints, ``N`` the length of each
            configuration in :attr:`at`).
        compile : {"auto", True, False}
            As for :class:`FlexibleManipulator` (not part of the recipe: it
            changes how fast the model runs, not its equations).

        Returns
        -------
        ReducedManipulator
            ``reduce_model(model, n_modes, at, shafts=..., rank_tol=..., formulation=...)``.
        """
        return reduce_model(model, self.n_modes, [list(c) for c in self.at], shafts=self.shafts,
                            compile=compile, rank_tol=self.rank_tol, formulation=self.formulation)

    def to_dict(self) -> dict[str, Any]:
        """The recipe as plain JSON types (what result files store).

        Returns
        -------
        dict
            Keys ``n_modes``, ``at`` (list of lists), ``shafts``, ``rank_tol``, ``formulation``.
        """
        return {"n_modes": self.n_modes, "at": [list(c) for c in self.at], "shafts": self.shafts,
                "rank_tol": self.rank_tol, "formulation": self.formulation}

    @classmethod
    def from_dict(cls, data: Any) -> "ReductionRecipe":
        """The recipe written by :meth:`to_dict` (validated).

        Parameters
        ----------
        data : dict
            Keys as in :meth:`to_dict`; ``shafts``, ``rank_tol`` and
            ``formulation`` may be omitted (defaults), other keys are refused.

        Returns
        -------
        ReductionRecipe

        Raises
        ------
        TypeError, ValueError
            Not a dict, unknown or missing keys, or invalid values (naming them).
        """
        _v.instance("data", data, dict, what="a dict (ReductionRecipe.to_dict())")
        known = ("n_modes", "at", "shafts", "rank_tol", "formulation")
        unknown = sorted(set(map(str, data)) - set(known))
        if unknown:
            raise ValueError(f"data: unknown reduction recipe key(s) {unknown}; known: {', '.join(known)}")
        missing = [k for k in ("n_modes", "at") if k not in data]
        if missing:
            raise ValueError(f"data: the reduction recipe has no {', '.join(missing)}")
        return cls(**data)


class ReducedManipulator(FlexibleManipulator):
    """A :class:`FlexibleManipulator` projected on shaft angles and a few modes.

    Build it with :func:`reduce_model`.  It is built by the
    :class:`FlexibleManipulator` constructor (with its own coordinates and
    energies) and offers the same :class:`~flexmanip.ManipulatorModel`
    interface, so it is used like the full model
    (``ode``, ``mass_matrix``, ``force``, ``energy``, ``tip_deflection``,
    ``end_effector``, simulation, modal analysis, static equilibrium, and as an
    optimiser model in :class:`ocp.RestToRest`); its coordinates are
    ``theta1..thetaN, eta1..etaK``.

    Parameters
    ----------
    full : FlexibleManipulator
        The model that is reduced.
    basis : numpy.ndarray
        ``P`` (full ``nq`` x reduced ``nq``): full coordinates ``q = P q_r``.
        Its first ``N`` columns are the unit vectors of the shaft angles.
    compile : {"auto", True, False}
        As for :class:`FlexibleManipulator`.
    frequencies : array_like, optional
        Locked-shaft natural frequencies of the modal coordinates [rad/s]
        (set by :func:`reduce_model`), stored as the attribute.
    reduction : ReductionRecipe, optional
        The :func:`reduce_model` arguments that made ``basis`` (set by
        :func:`reduce_model`); without it a result simulated on this model
        cannot rebuild it after saving.

    Attributes
    ----------
    full_model : FlexibleManipulator
        The model that was reduced (:class:`~flexmanip.ManipulatorModel`).
    is_reduced : bool
        True.
    reduction : ReductionRecipe or None
        As above.
    basis : numpy.ndarray
        ``P``, as above.
    frequencies : numpy.ndarray
        Natural frequencies [rad/s] of the reduced arm with its shafts locked,
        at the first configuration the basis was built at (one per ``eta``).
    """

    def __init__(self, full: FlexibleManipulator, basis: np.ndarray, compile: "bool | str" = "auto",
                 frequencies: "np.ndarray | None" = None, reduction: "ReductionRecipe | None" = None) -> None:
        if not isinstance(full, FlexibleManipulator) or full.is_reduced:
            raise TypeError(f"full must be a (full) FlexibleManipulator, got {type(full).__name__}")
        P = np.asarray(basis, dtype=float)
        N = full.nu
        if P.ndim != 2 or P.shape[0] != full.nq or not N <= P.shape[1] <= full.nq:
            raise ValueError(f"basis must be a ({full.nq}, k) matrix with {N} <= k <= {full.nq}, "
                             f"got shape {P.shape}")
        shaft_cols = np.zeros((full.nq, N))
        shaft_cols[full.theta_indices, range(N)] = 1.0
        if not np.array_equal(P[:, :N], shaft_cols) or np.any(P[full.theta_indices, N:]):
            raise ValueError("basis: the first N columns must be the shaft-angle unit vectors and "
                             "the other columns must not move the shafts")
        if reduction is not None and not isinstance(reduction, ReductionRecipe):
            raise TypeError(f"reduction must be a ReductionRecipe or None, got {type(reduction).__name__}")
        n_modes = P.shape[1] - N
        self._full = full
        self._reduction = reduction
        self.basis = P
        self.frequencies = np.zeros(n_modes) if frequencies is None else np.asarray(frequencies, dtype=float)
        super().__init__(full.params, compile=compile)

    def _define_coordinates(self) -> None:
        """Shaft angles ``theta1..thetaN``, then the modal coordinates ``eta1..etaK``."""
        N = self._full.nu
        self.coordinate_names = ([f"theta{i}" for i in range(1, N + 1)]
                                 + [f"eta{k}" for k in range(1, self.basis.shape[1] - N + 1)])

    def _build(self) -> None:
        q = ca.SX.sym("q", self.nq)
        qd = ca.SX.sym("qd", self.nq)
        u = ca.SX.sym("u", self.nu)
        self.input_matrix = self.basis.T @ self._full.input_matrix
        T, V, Q_damp, outputs = self._energies(q, qd)
        self._make_functions(q, qd, u, T, V, Q_damp, outputs)
        self.centerline_link = self._full.centerline_link

    @property
    def full_model(self) -> FlexibleManipulator:
        """The model that was reduced."""
        return self._full

    @property
    def reduction(self) -> "ReductionRecipe | None":
        """How :func:`reduce_model` made this model (None when built from a hand-written basis)."""
        return self._reduction

    #: how the energies are formed: "galerkin" (the full model's, at ``q = P q_r``)
    formulation = "galerkin"

    def _energies(self, q: ca.SX, qd: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX, dict]:
        """``T``, ``V``, damping forces and outputs of the reduced coordinates: the full model's at ``P q_r``."""
        full = self.full_model
        Pd = ca.DM(self.basis)
        x_full = ca.vertcat(ca.mtimes(Pd, q), ca.mtimes(Pd, qd))
        s = full.symbols()
        T = full.kinetic_energy(x_full)
        V = full.potential_energy(x_full)
        damp = ca.Function("Q_damp", [s["x"]], [s["Q_damp"]])
        Q_damp = ca.mtimes(Pd.T, damp(x_full))
        outputs = {name: getattr(full, name)(x_full) for name in
                   ("tip_deflection", "end_effector", "joint_positions", "hub_angles", "centerline")}
        return T, V, Q_damp, outputs

    @property
    def theta_indices(self) -> list[int]:
        """Indices of the shaft angles ``theta_i`` in ``q``: the first ``N``."""
        return list(range(self.nu))

    @property
    def psi_indices(self) -> list[int]:
        """Empty: the joint torsion is inside the modal coordinates."""
        return []

    @property
    def elastic_indices(self) -> list[list[int]]:
        """Empty per link: the deflections are inside the modal coordinates."""
        return [[] for _ in range(self.nu)]

    @property
    def modal_indices(self) -> list[int]:
        """Indices of the modal coordinates ``eta`` in ``q``."""
        return list(range(self.nu, self.nq))

    def expand(self, x: Any) -> np.ndarray:
        """Full-model state(s) ``[P q_r, P qdot_r]`` of reduced state(s) ``x``.

        Parameters
        ----------
        x : array_like of shape (nx,) or (n, nx)
            Reduced state(s).
        """
        X = np.asarray(x, dtype=float)
        if X.shape[-1] != self.nx:
            raise ValueError(f"x must have {self.nx} entries per state (reduced model), got shape {X.shape}")
        nq = self.nq
        return np.concatenate([X[..., :nq] @ self.basis.T, X[..., nq:] @ self.basis.T], axis=-1)

    def project(self, x: Any) -> np.ndarray:
        """Reduced state(s) closest to full state(s) ``x`` in the mass metric.

        The projection uses the full mass matrix of each state,
        ``q_r = (P^T M P)^-1 P^T M q`` (likewise for the velocities), so
        ``project(expand(x_r)) == x_r``.

        Parameters
        ----------
        x : array_like of shape (nx_full,) or (n, nx_full)
            Full-model state(s).
        """
        X = np.asarray(x, dtype=float)
        full = self.full_model
        if X.shape[-1] != full.nx:
            raise ValueError(f"x must have {full.nx} entries per state (full model), got shape {X.shape}")
        flat = X.reshape(-1, full.nx)
        P = self.basis
        out = np.empty((flat.shape[0], self.nx))
        for k, xk in enumerate(flat):
            M = np.asarray(full.mass_matrix(xk[: full.nq]))
            A = P.T @ M
            G = A @ P
            out[k, : self.nq] = np.linalg.solve(G, A @ xk[: full.nq])
            out[k, self.nq:] = np.linalg.solve(G, A @ xk[full.nq:])
        return out.reshape(X.shape[:-1] + (self.nx,))

    def summary(self) -> str:
        """Human-readable description: sizes, modal frequencies and the full model."""
        f = ", ".join(f"{w / (2 * np.pi):.4g}" for w in self.frequencies)
        return (f"ReducedManipulator: nq = {self.nq} (shaft angles + {self.nq - self.nu} modes), "
                f"nx = {self.nx}, nu = {self.nu}\n"
                f"  locked-shaft frequencies of the modal coordinates [Hz]: {f}\n"
                f"  reduced from: {self.full_model.summary()}")

    def __repr__(self) -> str:
        return f"ReducedManipulator(n_links={self.nu}, nq={self.nq}, full nq={self.full_model.nq})"


class FloatingFrameManipulator(ReducedManipulator):
    """Shaft angles plus modal coordinates, with floating-frame energies (cheap to evaluate).

    Build it with ``flexmanip.reduce_model(model, ..., formulation="floating_frame")``.
    Same coordinates, basis, ``expand`` and ``project`` as
    :class:`~flexmanip.ReducedManipulator`; the energies are second order in
    the modal coordinates (see :mod:`flexmanip.floating_frame` for the
    derivation and what is neglected), written with precomputed inertia
    integrals instead of through the full model's Gauss points.

    Parameters
    ----------
    full : FlexibleManipulator
        The model that is reduced.
    basis : numpy.ndarray
        ``P`` (full ``nq`` x reduced ``nq``), as for :class:`~flexmanip.ReducedManipulator`.
    compile : {"auto", True, False}
        As for :class:`~flexmanip.FlexibleManipulator`.
    frequencies : array_like, optional
        Natural frequencies of the modal coordinates [rad/s] (set by
        :func:`~flexmanip.reduce_model`).
    reduction : ReductionRecipe, optional
        The :func:`~flexmanip.reduce_model` arguments that made ``basis``
        (set by :func:`~flexmanip.reduce_model`).
    """

    formulation = "floating_frame"

    def _energies(self, q: ca.SX, qd: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX, dict]:
        return floating_frame.energies(self, q, qd)


def _check_configurations(at: Any, nu: int) -> list[np.ndarray]:
    if at is None:
        return [np.zeros(nu)]
    arr = _v.real_array("at", at, [(nu,), (None, nu)], low=-_v.MAX_ANGLE, high=_v.MAX_ANGLE,
                        shape_text=f"({nu},) or (k, {nu}) (shaft angles [rad], one or k configurations)")
    arr = arr.reshape(-1, nu)
    if arr.shape[0] < 1:
        raise ValueError(f"at must hold at least one configuration of {nu} shaft angles, got none")
    return list(arr)


def reduce_model(
    model: FlexibleManipulator,
    n_modes: int = 2,
    at: "Sequence[Any] | Any | None" = None,
    *,
    shafts: str = "free",
    compile: "bool | str" = "auto",
    rank_tol: float = 1e-8,
    formulation: str = "galerkin",
) -> ReducedManipulator:
    """Project the arm on its shaft angles and its lowest locked-shaft modes.

    Parameters
    ----------
    model : FlexibleManipulator
        The full arm.
    n_modes : int
        Modes kept per configuration (>= 1, at most the number of torsional
        and elastic coordinates).
    at : array_like (N,) or list of them, optional
        Shaft configuration(s) whose static equilibria the modes are taken
        at (default ``theta = 0``).  For a move, its start and goal: the
        modes of both are then represented exactly.
    shafts : {"free", "locked"}
        Which modes: ``"free"`` (default) the modes of the torque-driven arm
        (shafts free, as after a move), whose torsional and elastic parts
        are kept -- the shaft angles are coordinates of their own, so these
        modes are then represented exactly; ``"locked"`` the fixed-interface
        modes with every shaft held (Craig–Bampton).
    compile : {"auto", True, False}
        As for :class:`FlexibleManipulator`.
    rank_tol : float
        Basis vectors whose M-norm after orthogonalisation falls below this
        fraction (0 < rank_tol < 1) are dropped as repeats (and so are those
        whose squared M-norm is at rounding level, below ``10 k eps`` for
        ``k`` vectors, whatever ``rank_tol``).
    formulation : {"galerkin", "floating_frame"}
        How the reduced energies are formed.  ``"galerkin"`` (default): the
        full model's energies at ``q = P q_r``, exact on the subspace, but as
        costly to evaluate as the full model.  ``"floating_frame"``: the same
        coordinates with each link's kinetic energy written with precomputed
        inertia integrals, exact to second order in the modal coordinates
        (:mod:`flexmanip.floating_frame`); several times cheaper, which is
        what an optimiser or a fast study wants.

    Returns
    -------
    ReducedManipulator

    Examples
    --------
    >>> import dataclasses, numpy as np, flexmanip as fm
    >>> p = dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=0.0)
    >>> full = fm.FlexibleManipulator(p)
    >>> small = fm.reduce_model(full, n_modes=2, at=[(0, 0), (np.pi / 2, np.pi / 4)])
    >>> small.nq                                  # 2 shaft angles + 4 modal coordinates
    6
    """
    _v.instance("model", model, FlexibleManipulator, what="a (full) FlexibleManipulator")
    if model.is_reduced:
        raise TypeError("model must be a full FlexibleManipulator, got a reduced one (reduce its full_model)")
    n_free = model.nq - model.nu
    if n_free == 0:
        raise ValueError("model has no torsional or elastic coordinates to reduce (rigid arm)")
    n_modes = _v.integer("n_modes", n_modes, low=1, high=n_free)
    rank_tol = _v.real("rank_tol", rank_tol, low=0.0, high=1.0, low_inclusive=False, high_inclusive=False)
    shafts = _v.choice("shafts", shafts, _SHAFTS)
    formulation = _v.choice("formulation", formulation, _FORMULATIONS)
    configs = _check_configurations(at, model.nu)
    thetas = model.theta_indices
    free = [i for i in range(model.nq) if i not in thetas]

    vectors, M_ref, K_ref = [], None, None
    for theta in configs:
        eq = static_equilibrium(model, theta)
        res = modal_analysis(model, eq.x, eq.u, lock_motors=shafts == "locked",
                             n_modes=int(n_modes))
        vectors += [res.modes[free, k] for k in range(res.modes.shape[1])]
        static = eq.x[free]
        if np.any(static):
            vectors.append(static)
        if M_ref is None:
            M_ref = np.asarray(model.mass_matrix(eq.x[: model.nq]))[np.ix_(free, free)]
            s = model.symbols()
            hess = ca.Function("hess_V", [s["x"]], [ca.hessian(s["V"], s["q"])[0]])
            K_ref = np.asarray(hess(eq.x))[np.ix_(free, free)]
    # M-orthonormal basis of the span (Gram matrix eigen-decomposition drops repeats), then the
    # modes of the projected arm at the first configuration as coordinates, lowest first
    Phi = np.column_stack(vectors)
    Phi = Phi / np.sqrt(np.einsum("ik,ij,jk->k", Phi, M_ref, Phi))   # unit M-norm: modes and sags alike
    G = Phi.T @ M_ref @ Phi
    g, U = np.linalg.eigh(0.5 * (G + G.T))
    # g: squared M-norms of the independent parts, each known to about len(g) eps g.max(); a repeat's g
    # is rounding (measured 1.03e-16 g.max() for the complete basis under gravity, above rank_tol^2 =
    # 1e-16), so below 10 len(g) eps g.max() a vector is dropped whatever rank_tol says
    keep = g > max(rank_tol**2, 10 * g.size * np.finfo(float).eps) * g.max()
    Phi = Phi @ U[:, keep] / np.sqrt(g[keep])
    lam, Z = scipy.linalg.eigh(Phi.T @ K_ref @ Phi, Phi.T @ M_ref @ Phi)
    Phi = Phi @ Z
    for k in range(Phi.shape[1]):                # sign: largest entry positive
        j = int(np.argmax(np.abs(Phi[:, k])))
        Phi[:, k] *= np.sign(Phi[j, k])
    P = np.zeros((model.nq, model.nu + Phi.shape[1]))
    P[thetas, range(model.nu)] = 1.0
    P[np.ix_(free, range(model.nu, P.shape[1]))] = Phi
    cls = FloatingFrameManipulator if formulation == "floating_frame" else ReducedManipulator
    recipe = ReductionRecipe(int(n_modes), np.asarray(configs), shafts, float(rank_tol), formulation)
    return cls(model, P, compile=compile, frequencies=np.sqrt(np.maximum(lam, 0.0)), reduction=recipe)
