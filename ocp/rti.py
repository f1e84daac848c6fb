"""Nonlinear MPC by real-time iteration: one Gauss-Newton step per sample on the optimiser model.

The linear time-varying MPC predicts the deviation from the plan with the plan's
own linearisation.  A start off the plan, a payload error or a push moves the
arm to where that linearisation no longer holds.  :class:`RealTimeIteration`
predicts with the optimiser model itself: its prediction model is the LTV model
plus the nonlinear remainder of the model's discrete flow about the plan,

    ``dx_{i+1} = A_i dx_i + B_i u_i + [F(x_i, u_i) - F(xr_i, uf_i) - dF(xr_i, uf_i) (dx_i, u_i)]``

(``F`` the optimiser model's flow over one sample, Runge-Kutta 4), so that
at zero deviation it is the LTV model exactly and the two controllers agree
while nothing deviates.  At every sample the model is linearised about the
previous solution shifted by one sample (the states predicted by its QP, the
first replaced by the measurement: the initial-value embedding of
Diehl's real-time iteration), condensed with the same cost as the LTV QP and
solved by the same dense QP solver: one Gauss-Newton SQP step.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca
import numpy as np

from .mpc_qp import CondensedQP, _condense, packed_step

__all__ = ["RealTimeIteration", "discrete_flow"]


def discrete_flow(model: Any, h: float, substeps: int) -> ca.Function:
    """``(x, u) -> (F, dF/dx, dF/du)``: the model's flow over ``h`` (RK4, ``substeps`` steps, ``u`` held)."""
    x, u = ca.SX.sym("x", model.nx), ca.SX.sym("u", model.nu)
    dt, xe = h / substeps, x
    for _ in range(substeps):
        k1 = model.ode(xe, u)
        k2 = model.ode(xe + 0.5 * dt * k1, u)
        k3 = model.ode(xe + 0.5 * dt * k2, u)
        k4 = model.ode(xe + dt * k3, u)
        xe = xe + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("rti_flow", [x, u], [xe, ca.jacobian(xe, x), ca.jacobian(xe, u)])


class RealTimeIteration:
    """The QP of one real-time iteration per sample, about the shifted previous solution.

    Same interface as :class:`ocp.mpc_qp.CondensedQP` (``solve``, ``expand``, ``shift``), whose LTV data
    (dynamics, cost, drive-limit boxes) it is built on.

    Parameters
    ----------
    ltv : CondensedQP
        The LTV QP of the same MPC.
    model : FlexibleManipulator
        The prediction model (the optimiser model).
    x_ref : numpy.ndarray (n, nx)
        Reference states on the samples (the last holds after).
    feedforward : numpy.ndarray (n_ff, nu)
        The feed-forward torque on the samples (the last holds after).
    """

    def __init__(self, ltv: CondensedQP, model: Any, x_ref: np.ndarray, feedforward: np.ndarray) -> None:
        self.ltv = ltv
        self.n_var, self.nu, self.nx, self.nz = ltv.n_var, ltv.nu, ltv.nx, ltv.nz
        self.delay, self.horizon, self.block, self.n_blocks = ltv.delay, ltv.horizon, ltv.block, ltv.n_blocks
        self.stage_block = ltv.stage_block
        self.x_ref = np.asarray(x_ref, float)
        self.feedforward = np.asarray(feedforward, float)
        h = ltv.h
        # RK4 steps within its stability bound for the model's fastest mode (omega dt <= 2.5): the flow only
        # carries the nonlinear remainder, the LTV model's exact discretisation carries the linear part
        freqs = np.asarray(getattr(model, "frequencies", np.zeros(0)), float)
        w_max = float(freqs.max()) if freqs.size else 0.0
        self.substeps = max(int(math.ceil(w_max * h / 2.5)), 1)
        N = self.delay + self.horizon
        self.flow = discrete_flow(model, h, self.substeps).map(N)
        # the flow and its Jacobians at the reference of every sample: the LTV model's anchor
        n = len(ltv.Ab)
        xr = self.x_ref[np.minimum(np.arange(n), len(self.x_ref) - 1)]
        ur = self.feedforward[np.minimum(np.arange(n), len(self.feedforward) - 1)]
        F0, Jx0, Ju0 = discrete_flow(model, h, self.substeps).map(n)(xr.T, ur.T)
        self.F0 = np.asarray(F0).T
        self.Jx0 = np.asarray(Jx0).reshape(self.nx, n, self.nx).transpose(1, 0, 2)
        self.Ju0 = np.asarray(Ju0).reshape(self.nx, n, self.nu).transpose(1, 0, 2)
        self.solver = ltv.solver
        self.step = packed_step(self.solver, self.n_var, self.nz + self.delay * self.nu + 1)
        self.reset()

    def reset(self) -> None:
        """Forget the previous solution (a new run starts from the plan)."""
        self._X: np.ndarray | None = None          # predicted deviations of the last solution, (N + 1, nx)
        self._V: np.ndarray | None = None          # its controls (pending and planned), (N, nu)
        self._k: int | None = None

    def expand(self, U: np.ndarray) -> np.ndarray:
        """The per-sample corrections ``(H, nu)`` of the blocked decisions ``U``."""
        return self.ltv.expand(U)

    def shift(self, U: np.ndarray | None) -> np.ndarray | None:
        """The warm start of the next sample (:meth:`CondensedQP.shift`)."""
        return self.ltv.shift(U)

    def _guess(self, k: int, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The linearisation point: the last solution shifted by one sample, the measured state first."""
        N, nx, nu, d = self.delay + self.horizon, self.nx, self.nu, self.delay
        if self._X is not None and self._k == k - 1:
            X = np.vstack([self._X[1:], self._X[-1:]])
            V = np.vstack([self._V[1:], self._V[-1:]])
        else:
            X, V = np.zeros((N + 1, nx)), np.zeros((N, nu))
        X[0] = s[:nx]
        if d:
            V[:d] = s[self.nz:self.nz + d * nu].reshape(d, nu)           # the committed corrections, exactly
        return X, V

    def solve(self, k: int, s: np.ndarray, x0: np.ndarray | None = None,
              lam0: np.ndarray | None = None) -> tuple[np.ndarray | None, np.ndarray | None, bool, str, int]:
        """One Gauss-Newton step at sample ``k`` for the known data ``s`` (as :meth:`CondensedQP.solve`)."""
        ltv, N, nx, nu, nz = self.ltv, self.delay + self.horizon, self.nx, self.nu, self.nz
        i = ltv.index(k)
        idx = np.minimum(k + np.arange(N), len(ltv.Ab) - 1)
        Xg, Vg = self._guess(k, s)
        xr = self.x_ref[np.minimum(idx, len(self.x_ref) - 1)]
        ur = self.feedforward[np.minimum(k + np.arange(N), len(self.feedforward) - 1)]
        Fv, Jx, Ju = self.flow((xr + Xg[:N]).T, (ur + Vg).T)
        Fv = np.asarray(Fv).T
        Jx = np.asarray(Jx).reshape(nx, N, nx).transpose(1, 0, 2)
        Ju = np.asarray(Ju).reshape(nx, N, nu).transpose(1, 0, 2)
        # the prediction model linearised at the guess (the LTV model plus the remainder's Jacobians), and the
        # residual of that linearisation at the guess
        Ab, Bb = ltv.Ab[idx].copy(), ltv.Bb[idx].copy()
        A, B = Ab[:, :nx, :nx], Bb[:, :nx]
        At, Bt = A + Jx - self.Jx0[idx], B + Ju - self.Ju0[idx]
        mv = lambda M, v: np.einsum("iab,ib->ia", M, v)                   # noqa: E731 (stage-wise M_i v_i)
        phi = mv(A, Xg[:N]) + mv(B, Vg) + Fv - self.F0[idx] - mv(self.Jx0[idx], Xg[:N]) - mv(self.Ju0[idx], Vg)
        aff = np.zeros((N, nz))
        aff[:, :nx] = phi - mv(At, Xg[:N]) - mv(Bt, Vg)
        Ab[:, :nx, :nx], Bb[:, :nx] = At, Bt
        H, F, gc, Sz, Su, e = _condense(Ab, Bb, ltv.Qz, ltv.Nz, ltv.Rv, ltv.P, self.delay, self.stage_block,
                                        self.n_var, aff)
        z = np.zeros(self.n_var)
        vec = np.concatenate([H.ravel(order="F"), np.hstack([F, gc[:, None]]).ravel(order="F"), ltv.lb[i], ltv.ub[i],
                              s, [1.0], z if x0 is None else x0, z if lam0 is None else lam0])
        try:
            out = np.asarray(self.step(vec)).ravel()
        except RuntimeError as exc:
            self.reset()
            return None, None, False, str(exc).splitlines()[-1][:200], 0
        n = self.n_var
        U, lam = out[:n], out[n:2 * n]
        if not ltv.optimal(out):
            self.reset()
            st = self.step.stats()
            msg = f"QP not solved ({st.get('return_status', 'no status')}; stationarity {out[2 * n]:.2g})"
            return U, lam, False, msg, -1
        # the predicted trajectory of this solution: the next sample's linearisation point
        Z = np.einsum("iab,b->ia", Sz, s) + np.einsum("iab,b->ia", Su, U) + e
        V = np.vstack([Vg[:self.delay], self.expand(U)])
        self._X, self._V, self._k = Z[:, :nx], V, k
        return U, lam, True, "", -1
