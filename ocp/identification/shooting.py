"""The arm with symbolic parameters, integrated over a record with its sensitivities.

Identification needs the measured outputs and their exact derivatives with
respect to the estimated parameters and the shooting nodes' states.  The
model's own Lagrangian is built once with the estimated fields as CasADi
symbols (:meth:`flexmanip.FlexibleManipulator.energies`), so the residual
``M(q) a - f(q, v, u; p)`` and its Jacobians are exact.

It is integrated on the record's sample grid by the 3-stage Radau IIA
collocation (order 5, L-stable; the simulator's own scheme,
:mod:`flexmanip.structural`): the arm's finite-element modes reach ~1e4 rad/s,
far above what a 1 kHz record resolves, and an L-stable step damps them
instead of following them, while the modes that carry the motion keep their
amplitude.  The sensitivities are propagated exactly through each step by the
implicit-function theorem on the converged stage equations (the internal
differentiation of Bock), reusing the stage Jacobian that the next step's
Newton iteration needs anyway.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import casadi as ca
import numpy as np
import scipy.linalg as sla

import flexmanip as fm
from flexmanip.model import lagrange_equations
from flexmanip.integrators.radau import butcher

from . import paths as _paths

__all__ = ["ParametricArm", "Trajectory"]

_RADAU = butcher()
#: Integration steps per sweep from which ``compile="auto"`` compiles the stage functions.
COMPILE_STEPS = 1000
# Lagrange basis through the stage times c_i, evaluated at the next step's stage times 1 + c_j
_EXTRAPOLATE = np.array([[np.prod([(1 + cj - cm) / (ci - cm) for cm in _RADAU["c"] if cm != ci])
                          for ci in _RADAU["c"]] for cj in _RADAU["c"]])


@dataclass
class Trajectory:
    """States, accelerations and sensitivities of one shooting interval on its samples."""

    x: np.ndarray       # (n, nx) states at the interval's samples (the first is the node)
    a: np.ndarray       # (n, nq) accelerations there (NaN at the node)
    dx: np.ndarray      # (n, nx, nz) d x / d (node state, log-parameters)
    da: np.ndarray      # (n, nq, nz)
    ok: bool = True
    message: str = ""


class ParametricArm:
    """The arm of ``params`` with the fields ``paths`` as parameters ``exp(phi)``.

    Parameters
    ----------
    params : flexmanip.ManipulatorParams
        The arm (its layout and the values of every other field).
    paths : sequence of str
        Canonical parameter paths (:func:`ocp.identification.paths.check_paths`).
    outputs : sequence of str
        Measured outputs: state names, ``tip_deflection_i``, ``tip_acceleration_i``,
        ``hub_angle_i``, ``end_effector_x``/``_y``.
    compile : {"auto", True, False}
        Compile the stage functions to C (cached on disk, :mod:`flexmanip.codegen`);
        ``"auto"``: when a compiled library is cached or ``work`` is at least
        :data:`COMPILE_STEPS`; CasADi's VM when False or when no compiler is found.
    work : int
        Integration steps one sweep over the record takes (for ``"auto"``).
    """

    def __init__(self, params: fm.ManipulatorParams, paths: Sequence[str], outputs: Sequence[str],
                 compile: "bool | str" = "auto", work: int = 0) -> None:
        self.params = params
        self.paths = list(paths)
        self.model = fm.FlexibleManipulator(params, compile=False)
        m = self.model
        self.nq, self.nx, self.nu, self.np = m.nq, m.nx, m.nu, len(self.paths)
        q, v = ca.SX.sym("q", m.nq), ca.SX.sym("v", m.nq)
        a, u = ca.SX.sym("a", m.nq), ca.SX.sym("u", m.nu)
        phi = _paths.symbols(self.paths)
        view = _paths.symbolic_view(params, {p: ca.exp(phi[k]) for k, p in enumerate(self.paths)})
        T, V, Q_damp, outs = m.energies(q, v, view)
        M, f = lagrange_equations(q, v, u, T, V, Q_damp, m.input_matrix)
        r = ca.mtimes(M, a) - f
        stage = ca.Function("fmid_stage", [q, v, a, u, phi],
                            [r, ca.jacobian(r, q), ca.jacobian(r, v), M, ca.jacobian(r, phi)])
        res = ca.Function("fmid_res", [q, v, a, u, phi], [r])
        accel = ca.Function("fmid_accel", [q, v, u, phi], [ca.solve(M, f)])
        if compile:
            from flexmanip.codegen import try_compile_functions

            # a compile takes tens of seconds: worth it for long records, or when it is cached already
            lib = try_compile_functions([stage, res, accel], cached_only=compile == "auto" and work < COMPILE_STEPS)
            if lib is not None:
                stage, res, accel = (lib.functions[n] for n in ("fmid_stage", "fmid_res", "fmid_accel"))
        self._stage_res = res.map(3)
        self._stage_jac = stage.map(3)
        self._accel = accel
        x = ca.vertcat(q, v)
        y = ca.vertcat(*[_output_expr(m, name, x, a, outs) for name in outputs])
        self.output_names = list(outputs)
        self._y = ca.Function("y", [x, a, phi], [y, ca.jacobian(y, x), ca.jacobian(y, a), ca.jacobian(y, phi)])
        self.uses_acceleration = any(n.startswith("tip_acceleration_") for n in outputs)

    # ------------------------------------------------------------------
    def outputs(self, x: np.ndarray, a: np.ndarray, phi: np.ndarray, *, jac: bool = False):
        """Outputs on samples ``x`` (n, nx), ``a`` (n, nq) and, with ``jac``, their Jacobians."""
        n = x.shape[0]
        F = self._y.map(n)
        y, yx, ya, yp = F(x.T, np.nan_to_num(a).T, phi)
        ny = len(self.output_names)
        y = np.asarray(y).T
        if not jac:
            return y
        # a mapped Function concatenates the samples' Jacobians horizontally: (ny, n * ncol)
        yx = np.asarray(yx).reshape(ny, self.nx, n, order="F").transpose(2, 0, 1)
        ya = np.asarray(ya).reshape(ny, self.nq, n, order="F").transpose(2, 0, 1)
        yp = np.asarray(yp).reshape(ny, self.np, n, order="F").transpose(2, 0, 1)
        return y, yx, ya, yp

    def rest_state(self, theta0: np.ndarray, u0: np.ndarray, phi: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rest at shaft angles ``theta0`` under torque ``u0``, and its derivatives by ``phi`` and ``theta0``.

        Zero deflection in a horizontal plane; otherwise the static equilibrium
        of the torsional and elastic coordinates (Newton), differentiated by
        the implicit-function theorem.
        """
        m = self.model
        th = m.theta_indices
        x = np.zeros(self.nx)
        x[th] = theta0
        dx = np.zeros((self.nx, self.np))
        dth = np.zeros((self.nx, self.nu))
        dth[th, np.arange(self.nu)] = 1.0
        free = [k for k in range(self.nq) if k not in th]
        if self.params.gravity == 0.0 or not free:
            return x, dx, dth
        z3 = np.zeros((self.nq, 3))
        for _ in range(50):
            r, rq, _, _, rp = self._stage_jac(np.tile(x[:self.nq, None], 3), z3, z3, np.tile(u0[:, None], 3), phi)
            r, rq_all = np.asarray(r)[free, 0], np.asarray(rq)[:, :self.nq]
            rq = rq_all[np.ix_(free, free)]
            step = np.linalg.solve(rq, -r)
            x[free] += step
            if np.abs(step).max() < 1e-13 * (1.0 + np.abs(x).max()):
                break
        rp = np.asarray(rp)[:, :self.np][free]
        dx[free] = -np.linalg.solve(rq, rp)
        dth[free] = -np.linalg.solve(rq, rq_all[np.ix_(free, th)])
        return x, dx, dth

    # ------------------------------------------------------------------
    def integrate(self, t: np.ndarray, u: np.ndarray, x0: np.ndarray, phi: np.ndarray,
                  substeps: int, hold: str = "linear", sensitivities: bool = True) -> Trajectory:
        """Integrate from ``x0`` at ``t[0]`` through the samples ``t`` (torques ``u`` at them).

        ``hold``: ``"linear"`` interpolates the torque between samples,
        ``"constant"`` holds each sample's torque until the next.  Sensitivities
        are with respect to ``(x0, phi)`` (``nx + np`` columns).
        """
        nq, nx, npar = self.nq, self.nx, self.np
        nz = nx + npar
        A, c = _RADAU["a"], _RADAU["c"]
        A2 = A @ A
        n = t.size
        xs = np.empty((n, nx)); acc = np.full((n, nq), np.nan)
        dxs = np.zeros((n, nx, nz)); das = np.zeros((n, nq, nz))
        xs[0] = x0
        S = np.hstack([np.eye(nx), np.zeros((nx, npar))])
        dxs[0] = S
        qn, vn = x0[:nq].copy(), x0[nq:].copy()
        a_guess = np.asarray(self._accel(qn, vn, u[0], phi)).ravel()
        Ast = np.tile(a_guess[:, None], 3)          # stage accelerations (nq, 3)
        lu = None
        for k in range(n - 1):
            h = (t[k + 1] - t[k]) / substeps
            for s in range(substeps):
                t0 = t[k] + s * h
                tc = t0 + c * h
                if hold == "constant":
                    U = np.tile(u[k][:, None], 3)
                else:
                    w = (tc - t[k]) / (t[k + 1] - t[k])
                    U = u[k][:, None] * (1 - w) + u[k + 1][:, None] * w
                Q = lambda Ast: qn[:, None] + h * c[None, :] * vn[:, None] + h * h * Ast @ A2.T
                Vs = lambda Ast: vn[:, None] + h * Ast @ A.T
                converged = False
                for attempt in range(2):
                    if lu is None or attempt == 1:
                        lu, jac = self._newton_matrix(Q(Ast), Vs(Ast), Ast, U, phi, h, A, A2)
                    prev = np.inf
                    for it in range(10):
                        R = np.asarray(self._stage_res(Q(Ast), Vs(Ast), Ast, U, phi))
                        d = sla.lu_solve(lu, -R.ravel(order="F")).reshape(nq, 3, order="F")
                        Ast = Ast + d
                        size = np.abs(d).max()
                        tol = 1e-10 * (1.0 + np.abs(Ast).max())
                        rate = size / prev if it else 0.0
                        # Hairer & Wanner's test: the error left after this update is ~ rate / (1 - rate) * size
                        if size <= tol or (it and rate < 0.5 and rate / (1.0 - rate) * size <= tol):
                            converged = True
                            break
                        if rate > 0.5 and it > 1:
                            break
                        prev = size
                    if converged:
                        break
                if not converged:
                    return Trajectory(xs[:k + 1], acc[:k + 1], dxs[:k + 1], das[:k + 1], False,
                                      f"the stage equations did not converge at t = {t0:.6g} s")
                Qs, Vv = Q(Ast), Vs(Ast)
                if sensitivities:
                    # exact stage Jacobian at the solution: sensitivities, and the next step's Newton matrix
                    lu, jac = self._newton_matrix(Qs, Vv, Ast, U, phi, h, A, A2)
                    rq, rv, rp = jac
                    Sq, Sv = S[:nq], S[nq:]
                    rhs = np.zeros((3 * nq, nz))
                    for i in range(3):
                        rhs[i * nq:(i + 1) * nq] = rq[i] @ (Sq + h * c[i] * Sv) + rv[i] @ Sv
                        rhs[i * nq:(i + 1) * nq, nx:] += rp[i]
                    dA = -sla.lu_solve(lu, rhs)                    # (3 nq, nz), stage-major
                    dA3 = [dA[i * nq:(i + 1) * nq] for i in range(3)]
                    Sq_new = Sq + h * c[2] * Sv + h * h * sum(A2[2, j] * dA3[j] for j in range(3))
                    Sv_new = Sv + h * sum(A[2, j] * dA3[j] for j in range(3))
                    S = np.vstack([Sq_new, Sv_new])
                qn, vn = Qs[:, 2].copy(), Vv[:, 2].copy()
                Ast = Ast @ _EXTRAPOLATE.T            # the stage polynomial continued: next step's guess
            xs[k + 1] = np.concatenate([qn, vn])
            acc[k + 1] = Ast[:, 0]
            if sensitivities:
                dxs[k + 1] = S
                das[k + 1] = dA3[2]
        return Trajectory(xs, acc, dxs, das)

    def _newton_matrix(self, Q, V, Ast, U, phi, h, A, A2):
        """LU of ``dR/dA`` of the three stage equations, and the per-stage Jacobians."""
        nq = self.nq
        _, rq, rv, M, rp = self._stage_jac(Q, V, Ast, U, phi)
        rq = np.asarray(rq).reshape(nq, 3, nq).transpose(1, 0, 2) if False else _split(rq, nq, 3)
        rv, M, rp = _split(rv, nq, 3), _split(M, nq, 3), _split(rp, self.np, 3)
        J = np.zeros((3 * nq, 3 * nq))
        for i in range(3):
            for j in range(3):
                blk = h * h * A2[i, j] * rq[i] + h * A[i, j] * rv[i]
                if i == j:
                    blk = blk + M[i]
                J[i * nq:(i + 1) * nq, j * nq:(j + 1) * nq] = blk
        return sla.lu_factor(J), (rq, rv, rp)


def _split(mat, ncol: int, k: int) -> list[np.ndarray]:
    """The ``k`` horizontally concatenated blocks of a mapped Function's output."""
    arr = np.asarray(mat)
    return [arr[:, i * ncol:(i + 1) * ncol] for i in range(k)]


def _output_expr(model: fm.FlexibleManipulator, name: str, x: ca.SX, a: ca.SX, outs: dict) -> ca.SX:
    """The expression of one measured output."""
    if name in model.state_names:
        return x[model.state_names.index(name)]
    kind, _, idx = name.rpartition("_")
    if kind == "tip_deflection":
        return outs["tip_deflection"][int(idx) - 1]
    if kind == "hub_angle":
        return outs["hub_angles"][int(idx) - 1]
    if kind == "tip_acceleration":
        i = int(idx) - 1
        lay = model.elastic_indices[i]
        return a[lay[-2]] if lay else ca.SX(0.0)
    if name == "end_effector_x":
        return outs["end_effector"][0]
    if name == "end_effector_y":
        return outs["end_effector"][1]
    raise ValueError(f"unknown output {name!r}")
