"""The MPC's horizon QP, condensed to the torque corrections, with its data precomputed for every sample.

The linear time-varying MPC (:class:`ocp.MPC`) tracks a plan whose linearisation
is known before the move starts, so everything in its QP except the measured
deviation is known in advance.  :class:`CondensedQP` eliminates the states
(condensing) and stores, for each controller sample ``k``, the dense Hessian
``H_k``, the map ``F_k`` from the sample's known data (deviation, previous and
pending corrections, integral state) to the gradient, and the drive-limit box
on the corrections, and the gain ``K_k = -H_k^{-1} F_k`` of the unconstrained
minimiser.  A controller step is one matrix-vector product ``U = K_k s``; only
when that leaves the box (a drive limit is active) is the dense active-set QP
solver called (DAQP by default; qpOASES and QRQP on the same data) through
:func:`casadi.conic`.  A convex QP's unconstrained minimiser that satisfies the
bounds is its solution, so both paths give the same correction.  The
structured alternatives were measured too (HPIPM with the stage structure,
fatrop as an NLP): ``benchmarks/mpc_realtime.py`` prints the comparison.

The corrections may be held over blocks of samples (move blocking,
``MPCSettings(control_points=...)``) so that a fast rate with a long horizon keeps
a small QP; a computational delay of ``d`` samples enters as ``d`` corrections
that are already committed and are propagated through the prediction.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import casadi as ca
import numpy as np

__all__ = ["CondensedQP", "QP_SOLVERS", "condense", "packed_step", "qp_solver"]

#: the dense QP solvers of :class:`CondensedQP` (all through ``casadi.conic``)
QP_SOLVERS = ("daqp", "qpoases", "qrqp")


def qp_solver(name: str, n: int, max_iter: int, tol: float) -> ca.Function:
    """A ``casadi.conic`` for a dense, box-constrained QP of ``n`` variables.

    Parameters
    ----------
    name : {"daqp", "qpoases", "qrqp"}
        The solver plugin.
    n : int
        Number of variables.
    max_iter : int
        Iteration limit (DAQP ``iter_limit``, qpOASES ``nWSR``, QRQP ``max_iter``).
    tol : float
        Optimality tolerance (DAQP primal/dual tolerances, QRQP ``constr_viol_tol``
        and ``dual_inf_tol``; qpOASES uses its own).

    Returns
    -------
    casadi.Function
        ``conic`` with inputs ``h, g, lbx, ubx, x0, lam_x0``.
    """
    opts: dict[str, Any] = {"print_time": False, "error_on_fail": False}
    if name == "daqp":
        opts["daqp"] = {"iter_limit": int(max_iter), "primal_tol": float(tol), "dual_tol": float(tol)}
    elif name == "qpoases":
        opts.update({"printLevel": "none", "sparse": False, "nWSR": int(max_iter), "hessian_type": "posdef"})
    elif name == "qrqp":
        opts.update({"print_iter": False, "print_header": False, "print_info": False, "max_iter": int(max_iter),
                     "constr_viol_tol": float(tol), "dual_inf_tol": float(tol)})
    else:
        raise ValueError(f"qp_solver must be one of {QP_SOLVERS}, got {name!r}")
    return ca.conic(f"mpc_qp_{name}", name, {"h": ca.Sparsity.dense(n, n), "a": ca.Sparsity(0, n)}, opts)


class CondensedQP:
    """The horizon QP of every controller sample, condensed to the (blocked) torque corrections.

    The QP of sample ``k`` decides the corrections ``u_j`` applied at samples
    ``k + d + j`` (``j < H``; ``d`` the delay) for the prediction, in the
    augmented state ``z = [dx, u_last, xi]``::

        z_{i+1} = Ab_i z_i + Bb_i v_i,  Ab_i = [[A_i, 0, 0], [0, 0, 0], [h C, 0, I]],  Bb_i = [B_i; I; 0]
        cost    = sum_{i=d}^{d+H-1} (dx_i'Q dx_i + v_i'R v_i + (v_i - u_last_i)'R_rate (v_i - u_last_i)
                                     + xi_i'Q_int xi_i) + z_{d+H}' P z_{d+H}

    with ``v_i`` the committed corrections for ``i < d`` and the decisions
    after.  Eliminating ``z`` gives ``1/2 U'H_k U + g'U``, ``g = F_k s`` with
    ``s = [dx_0, u_last_0, xi_0, pending_0 .. pending_{d-1}]``.

    Parameters
    ----------
    A, B : sequence of numpy.ndarray
        Discrete dynamics of the deviation on the samples (the last entry holds after).
    Q, R, R_rate, P, C_int, Q_int : numpy.ndarray
        The cost (``P`` on ``z``) and the integral's output map and weight.
    h : float
        Sample time [s].
    horizon : int
        ``H`` samples.
    delay : int
        ``d`` samples.
    block : int
        Samples per decision block (the corrections are held over a block).
    feedforward : numpy.ndarray (n_ff, nu)
        The feed-forward torque on the samples ``0 .. n_ff - 1`` (held after).
    torque_limit : numpy.ndarray (nu,)
        Drive limits [N m].
    solver : str
        One of :data:`QP_SOLVERS`.
    max_iter : int
    tol : float
    """

    def __init__(self, A: Sequence[np.ndarray], B: Sequence[np.ndarray], Q: np.ndarray, R: np.ndarray,
                 R_rate: np.ndarray, P: np.ndarray, C_int: np.ndarray, Q_int: np.ndarray, h: float, horizon: int,
                 delay: int, block: int, feedforward: np.ndarray, torque_limit: np.ndarray, solver: str,
                 max_iter: int, tol: float) -> None:
        nx, nu = B[0].shape
        ni = C_int.shape[0]
        self.nx, self.nu, self.ni, self.nz = nx, nu, ni, nx + nu + ni
        self.horizon, self.delay, self.block = int(horizon), int(delay), int(block)
        self.n_blocks = int(math.ceil(self.horizon / self.block))
        self.n_var = self.n_blocks * nu
        self.n_data = len(A)
        self.h = float(h)
        self.torque_limit = np.asarray(torque_limit, float)
        # the stage -> block map: stage j of the decisions uses block j // block
        self.stage_block = np.minimum(np.arange(self.horizon) // self.block, self.n_blocks - 1)
        Ab, Bb = [], []
        for Ak, Bk in zip(A, B):
            a = np.zeros((self.nz, self.nz))
            a[:nx, :nx] = Ak
            if ni:
                a[nx + nu:, :nx] = h * C_int
                a[nx + nu:, nx + nu:] = np.eye(ni)
            b = np.zeros((self.nz, nu))
            b[:nx], b[nx:nx + nu] = Bk, np.eye(nu)
            Ab.append(a)
            Bb.append(b)
        Qz = np.zeros((self.nz, self.nz))
        Qz[:nx, :nx], Qz[nx:nx + nu, nx:nx + nu] = Q, R_rate
        if ni:
            Qz[nx + nu:, nx + nu:] = Q_int
        Nz = np.zeros((self.nz, nu))
        Nz[nx:nx + nu] = -R_rate                       # the cross term of (v - u_last)'R_rate(v - u_last)
        Rv = R + R_rate
        self.Ab, self.Bb, self.Qz, self.Nz, self.Rv, self.P = np.array(Ab), np.array(Bb), Qz, Nz, Rv, P
        ff = np.asarray(feedforward, float)
        n_ff = ff.shape[0]
        self.H = np.empty((self.n_data, self.n_var, self.n_var))
        self.F = np.empty((self.n_data, self.n_var, self.nz + self.delay * nu))
        self.lb = np.empty((self.n_data, self.n_var))
        self.ub = np.empty((self.n_data, self.n_var))
        for k in range(self.n_data):
            idx = np.minimum(k + np.arange(self.delay + self.horizon), self.n_data - 1)
            self.H[k], self.F[k], _ = condense([Ab[i] for i in idx], [Bb[i] for i in idx], Qz, Nz, Rv, P,
                                               self.delay, self.stage_block, self.n_var)
            # the box: each block's correction keeps u_ff + u within the limits on every sample it is applied
            s = np.minimum(k + self.delay + np.arange(self.horizon), n_ff - 1)
            lo, hi = -self.torque_limit - ff[s], self.torque_limit - ff[s]
            for b in range(self.n_blocks):
                on = self.stage_block == b
                self.lb[k, b * nu:(b + 1) * nu] = lo[on].max(axis=0)
                self.ub[k, b * nu:(b + 1) * nu] = hi[on].min(axis=0)
        self.solver_name = solver
        self.solver = qp_solver(solver, self.n_var, max_iter, tol)
        self._tol = float(tol)
        # one packed data vector per sample: [H, F, lb, ub], column-major (the step's one CasADi call unpacks it)
        self.data = np.ascontiguousarray(np.hstack([self.H.reshape(self.n_data, -1),
                                                    self.F.transpose(0, 2, 1).reshape(self.n_data, -1),
                                                    self.lb, self.ub]))
        self.step = packed_step(self.solver, self.n_var, self.F.shape[2])
        # the unconstrained minimiser's gain U = K_k s (H_k is positive definite: R + R_rate > 0)
        self.gain = np.ascontiguousarray(-np.linalg.solve(self.H, self.F))

    def index(self, k: int) -> int:
        """The data entry of sample ``k`` (after the move every window is the goal's)."""
        return min(max(int(k), 0), self.n_data - 1)

    def expand(self, U: np.ndarray) -> np.ndarray:
        """The per-sample corrections ``(H, nu)`` of the blocked decisions ``U``."""
        return np.asarray(U, float).reshape(self.n_blocks, self.nu)[self.stage_block]

    def shift(self, U: np.ndarray | None) -> np.ndarray | None:
        """The warm start of the next sample: the decisions shifted by one sample (the last block repeated)."""
        if U is None or self.block > 1:
            return U
        U = np.asarray(U, float)
        out = np.empty_like(U)
        out[:-self.nu], out[-self.nu:] = U[self.nu:], U[-self.nu:]
        return out

    def solve(self, k: int, s: np.ndarray, x0: np.ndarray | None = None,
              lam0: np.ndarray | None = None) -> tuple[np.ndarray | None, np.ndarray | None, bool, str, int]:
        """Solve sample ``k``'s QP for the known data ``s``.

        The unconstrained minimiser ``K_k s`` first: within the drive-limit box it is the
        solution (no active bound; multipliers zero).  Otherwise one CasADi call of the QP
        solver, warm-started from ``x0``, ``lam0``.

        Parameters
        ----------
        k : int
            Sample.
        s : numpy.ndarray
            ``[dx_0, u_last_0, xi_0, pending ...]`` (see the class docstring).
        x0, lam0 : numpy.ndarray, optional
            Warm start: primal and bound multipliers.

        Returns
        -------
        (U, lam, ok, message, iterations)
            ``U`` the decisions (None on an exception); ``ok`` when the solution satisfies the QP's
            optimality conditions (:meth:`optimal`); ``iterations`` 0 for the unconstrained minimiser,
            -1 from the QP solver (DAQP does not report them).
        """
        i = self.index(k)
        U = self.gain[i] @ s
        if np.all(U >= self.lb[i]) and np.all(U <= self.ub[i]):
            return U, np.zeros(self.n_var), True, "", 0
        return self.solve_qp(k, s, x0, lam0)

    def solve_qp(self, k: int, s: np.ndarray, x0: np.ndarray | None = None,
                 lam0: np.ndarray | None = None) -> tuple[np.ndarray | None, np.ndarray | None, bool, str, int]:
        """Sample ``k``'s QP by the QP solver, whatever the bounds (one CasADi call; as :meth:`solve`)."""
        n, i = self.n_var, self.index(k)
        z = np.zeros(n)
        vec = np.concatenate([self.data[i], s, z if x0 is None else x0, z if lam0 is None else lam0])
        try:
            out = np.asarray(self.step(vec)).ravel()
        except RuntimeError as exc:
            return None, None, False, str(exc).splitlines()[-1][:200], 0
        U, lam, msg = out[:n], out[n:2 * n], ""
        ok = self.optimal(out)
        if not ok:
            st = self.step.stats()
            msg = (f"QP not solved ({st.get('return_status', 'no status')}; stationarity {out[2 * n]:.2g}, "
                   f"infeasibility {out[2 * n + 1]:.2g}, complementarity {out[2 * n + 3]:.2g})")
        return U, lam, ok, msg, -1

    def optimal(self, out: np.ndarray) -> bool:
        """Whether a packed step's output is the QP's solution: its optimality conditions hold.

        Stationarity ``H U + g + lam = 0``, the box, and complementarity (a multiplier only on an active
        bound), each to the solver's tolerance relative to the data's scale; checked on the solution
        itself rather than on the solver's word.
        """
        n = self.n_var
        U = out[:n]
        stat, infeas, scale, comp = out[2 * n], out[2 * n + 1], out[2 * n + 2], out[2 * n + 3]
        tol = 1e3 * self._tol * (1.0 + scale)
        return bool(np.isfinite(stat) and np.all(np.isfinite(U)) and stat <= tol and comp <= tol
                    and infeas <= 1e-9 * (1.0 + np.abs(U).max()))


def condense(Ab: Sequence[np.ndarray], Bb: Sequence[np.ndarray], Qz: np.ndarray, Nz: np.ndarray, Rv: np.ndarray,
             P: np.ndarray, delay: int, stage_block: np.ndarray, n_var: int,
             affine: Sequence[np.ndarray] | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Condense one window: ``1/2 U'H U + (F s + g_c)'U`` up to a constant (:class:`CondensedQP`).

    Parameters
    ----------
    Ab, Bb : sequence of numpy.ndarray
        The ``d + H`` stages' augmented dynamics ``z_{i+1} = Ab_i z_i + Bb_i v_i (+ c_i)``.
    Qz, Nz, Rv, P : numpy.ndarray
        Stage cost ``z'Qz z + v'Rv v + 2 z'Nz v`` and terminal cost ``z'P z``.
    delay : int
        The first ``delay`` stages' controls are the known pending corrections (part of ``s``).
    stage_block : numpy.ndarray (H,)
        The decision block of each of the last ``H`` stages.
    n_var : int
        Number of decisions (blocks times ``nu``).
    affine : sequence of numpy.ndarray, optional
        ``c_i`` per stage (a linearisation's residual); None: zero.

    Returns
    -------
    (H, F, g_c)
        Hessian, gradient map of ``s = [z_0, pending]`` and the gradient of the affine terms.
    """
    return _condense(Ab, Bb, Qz, Nz, Rv, P, delay, stage_block, n_var, affine)[:3]


def _condense(Ab: Sequence[np.ndarray], Bb: Sequence[np.ndarray], Qz: np.ndarray, Nz: np.ndarray, Rv: np.ndarray,
              P: np.ndarray, delay: int, stage_block: np.ndarray, n_var: int,
              affine: Sequence[np.ndarray] | None = None) -> tuple[np.ndarray, ...]:
    """:func:`condense`, plus the state maps ``z_i = Sz_i s + Su_i U + e_i``."""
    nz, nu = Bb[0].shape
    d, Hn = int(delay), len(stage_block)
    n_s = nz + d * nu
    N = d + Hn
    # z_i = Sz_i s + Su_i U + e_i: sensitivities to the known data and to the decisions, stage by stage
    Sz = np.zeros((N + 1, nz, n_s))
    Su = np.zeros((N + 1, nz, n_var))
    e = np.zeros((N + 1, nz))
    Sz[0, :, :nz] = np.eye(nz)
    Vs = np.zeros((N, nu, n_s))                   # v_i's dependence on s (the pending corrections)
    Vu = np.zeros((N, nu, n_var))                 # ... and on U (the blocks)
    for i in range(d):
        Vs[i, :, nz + i * nu:nz + (i + 1) * nu] = np.eye(nu)
    for j in range(Hn):
        b = stage_block[j]
        Vu[d + j, :, b * nu:(b + 1) * nu] = np.eye(nu)
    for i in range(N):
        Sz[i + 1] = Ab[i] @ Sz[i] + Bb[i] @ Vs[i]
        Su[i + 1] = Ab[i] @ Su[i] + Bb[i] @ Vu[i]
        e[i + 1] = Ab[i] @ e[i] + (0.0 if affine is None else affine[i])
    st = slice(d, N)                               # the stages that are costed (the earlier are fixed)
    QSu = np.einsum("ab,ibc->iac", Qz, Su[st])
    NVu = np.einsum("ab,ibc->iac", Nz, Vu[st])                      # N v as a function of U
    RVu = np.einsum("ab,ibc->iac", Rv, Vu[st])
    NtSu = np.einsum("ab,ibc->iac", Nz.T, Su[st])
    # J = sum z'Qz z + v'Rv v + 2 z'Nz v (+ terminal): quadratic and linear parts in U
    Hq = (np.einsum("iak,ial->kl", Su[st], QSu) + np.einsum("iak,ial->kl", Vu[st], RVu)
          + np.einsum("iak,ial->kl", Su[st], NVu) + np.einsum("iak,ial->kl", NVu, Su[st]))
    Hq += Su[N].T @ P @ Su[N]
    Fq = (np.einsum("iak,ial->kl", QSu, Sz[st]) + np.einsum("iak,ial->kl", RVu, Vs[st])
          + np.einsum("iak,ial->kl", NtSu, Vs[st]) + np.einsum("iak,ial->kl", NVu, Sz[st]))
    Fq += Su[N].T @ P @ Sz[N]
    gc = np.einsum("iak,ia->k", QSu, e[st]) + np.einsum("iak,ia->k", NVu, e[st]) + Su[N].T @ P @ e[N]
    return 2.0 * 0.5 * (Hq + Hq.T), 2.0 * Fq, 2.0 * gc, Sz, Su, e


def packed_step(solver: ca.Function, n: int, n_s: int) -> ca.Function:
    """One CasADi function of a packed vector ``[H, F, lb, ub, s, x0, lam0]`` around the QP solver.

    Returns ``[U, lam, stationarity, infeasibility, |g|, complementarity]``: the solution, its bound
    multipliers, the largest entry of ``H U + g + lam`` and of the box violation, the scale ``max |g|``,
    and the largest multiplier times the distance to its bound.
    """
    v = ca.MX.sym("v", n * n + n * n_s + 2 * n + n_s + 2 * n)
    parts = ca.vertsplit(v, np.cumsum([0, n * n, n * n_s, n, n, n_s, n, n]).tolist())
    Hf, Ff, lb, ub, s, x0, lam0 = parts
    H = ca.reshape(Hf, n, n)
    g = ca.mtimes(ca.reshape(Ff, n, n_s), s)
    out = solver(h=H, g=g, lbx=lb, ubx=ub, x0=x0, lam_x0=lam0)
    U, lam = out["x"], out["lam_x"]
    stat = ca.mmax(ca.fabs(ca.mtimes(H, U) + g + lam))
    infeas = ca.mmax(ca.vertcat(ca.fmax(lb - U, 0), ca.fmax(U - ub, 0)))
    comp = ca.mmax(ca.fmax(lam, 0) * ca.fmax(ub - U, 0) + ca.fmax(-lam, 0) * ca.fmax(U - lb, 0))
    return ca.Function("mpc_qp_step", [v], [ca.vertcat(U, lam, stat, infeas, ca.mmax(ca.fabs(g)), comp)])
