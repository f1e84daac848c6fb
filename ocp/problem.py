"""Rest-to-rest torque shaping of a flexible arm.

:class:`RestToRest` moves the arm from rest at the static equilibrium with
shaft angles ``start`` to rest at the static equilibrium with shaft angles
``goal`` ("at rest": every torsional and elastic coordinate at its static
value, every velocity zero, torque equal to the static holding torque, gravity
included).  The torque is piecewise linear and continuous on the shooting grid
(it starts and ends at the static torques, so holding it after the move keeps
the arm still); limits on torque, torque rate and tip deflection are optional.
See :mod:`ocp.transcription` for the discretisation and why it was chosen.
"""

from __future__ import annotations

import math
import time
from typing import Any, Sequence

import casadi as ca
import numpy as np

import flexmanip as fm

from .baselines import _angles, minimum_jerk, rigid_inverse_dynamics, rigid_model
from .solution import OCPSolution
from .transcription import Collocation, ModelBlock, build_nlp

__all__ = ["RestToRest"]

_SOLVERS = ("ipopt", "fatrop")


def _vec(name: str, value: Any, n: int, positive: bool = False) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a number or {n} numbers, got {value!r}") from None
    if arr.size == 1:
        arr = np.repeat(arr, n)
    if arr.shape != (n,):
        raise ValueError(f"{name} must have {n} entries (one per joint), got {arr.size}")
    if np.any(np.isnan(arr)):
        raise ValueError(f"{name} must not be NaN, got {value!r}")
    if positive and not np.all(arr > 0):
        raise ValueError(f"{name} must be > 0 (use inf for no limit), got {value!r}")
    return arr


class RestToRest:
    """Rest-to-rest move of a flexible arm by direct multiple shooting.

    Parameters
    ----------
    model : FlexibleManipulator
        The arm the move is for (the evaluation model).
    start, goal : array_like (N,)
        Shaft angles at rest [rad].
    duration : float
        Move time [s] (> 0); with ``free_time=True`` the initial guess and
        the upper bound ``max_duration`` default to multiples of it.
    intervals : int
        Number of shooting intervals (>= 2).
    torque_limit : float or array_like (N,)
        ``|tau_i| <= torque_limit_i`` [N m] (> 0; ``inf`` for none).
    torque_rate_limit : float or array_like (N,), optional
        ``|dtau_i/dt| <=`` this [N m/s].
    tip_deflection_limit : float or array_like (N,), optional
        ``|w_tip,i| <=`` this at every node [m] (links with no elastic
        coordinates are unaffected).
    free_time : bool
        Minimise the move time instead of fixing it.
    min_duration, max_duration : float, optional
        Bounds on the move time with ``free_time`` (default ``duration/10`` and
        ``3 duration``).
    optimizer_model : FlexibleManipulator or sequence of them, optional
        Model(s) the optimiser integrates; default ``model``.  A coarser
        model (fewer elements, rigid joints, ``stiffening=False``) is cheaper;
        several models share one torque profile (robust problem, see
        :func:`ocp.robust_rest_to_rest`): the first one must end exactly at
        the goal, the others at rest (elastic/torsional coordinates static,
        velocities zero) at whatever shaft angle they reach.
    degree : int
        Collocation points per interval (default 4; use an even number, see
        :mod:`ocp.transcription`).
    scheme : {"legendre", "radau"}
        Collocation points (default Gauss–Legendre: no numerical damping).
    effort, smoothness, deflection, vibration, time_weight : float
        Objective weights (dimensionless): mean squared torque / limit,
        mean squared torque rate * duration / limit, mean squared tip
        deflection / nominal deflection, mean squared scaled torsional and
        elastic coordinates and their rates (vibration; it also gives the
        NLP's reduced Hessian curvature), move time / duration.
    """

    def __init__(
        self,
        model: fm.FlexibleManipulator,
        start: Any,
        goal: Any,
        duration: float,
        intervals: int = 50,
        torque_limit: Any = math.inf,
        *,
        torque_rate_limit: Any = None,
        tip_deflection_limit: Any = None,
        free_time: bool = False,
        min_duration: float | None = None,
        max_duration: float | None = None,
        optimizer_model: Any = None,
        degree: int = 4,
        scheme: str = "legendre",
        effort: float = 1.0,
        smoothness: float = 1e-3,
        deflection: float = 0.0,
        vibration: float = 1e-2,
        time_weight: float = 1.0,
    ) -> None:
        if not isinstance(model, fm.FlexibleManipulator):
            raise TypeError(f"model must be a flexmanip.FlexibleManipulator, got {type(model).__name__}")
        self.model = model
        nu = model.nu
        self.start = _angles("start", start, nu)
        self.goal = _angles("goal", goal, nu)
        if isinstance(duration, bool) or not isinstance(duration, (int, float, np.floating, np.integer)):
            raise TypeError(f"duration must be a number of seconds > 0, got {duration!r}")
        if not (duration > 0 and math.isfinite(duration)):
            raise ValueError(f"duration must be finite and > 0 s, got {duration!r}")
        self.duration = float(duration)
        if isinstance(intervals, bool) or not isinstance(intervals, (int, np.integer)) or intervals < 2:
            raise ValueError(f"intervals must be an integer >= 2, got {intervals!r}")
        self.intervals = int(intervals)
        self.torque_limit = _vec("torque_limit", torque_limit, nu, positive=True)
        self.torque_rate_limit = (None if torque_rate_limit is None
                                  else _vec("torque_rate_limit", torque_rate_limit, nu, positive=True))
        self.tip_deflection_limit = (None if tip_deflection_limit is None
                                     else _vec("tip_deflection_limit", tip_deflection_limit, nu, positive=True))
        self.free_time = bool(free_time)
        self.min_duration = self.duration / 10 if min_duration is None else float(min_duration)
        self.max_duration = 3 * self.duration if max_duration is None else float(max_duration)
        if self.free_time and not (0 < self.min_duration <= self.duration <= self.max_duration):
            raise ValueError(f"need 0 < min_duration <= duration <= max_duration, got {self.min_duration}, "
                             f"{self.duration}, {self.max_duration}")
        if optimizer_model is None:
            models = [model]
        elif isinstance(optimizer_model, fm.FlexibleManipulator):
            models = [optimizer_model]
        else:
            models = list(optimizer_model)
            if not models or not all(isinstance(m, fm.FlexibleManipulator) for m in models):
                raise TypeError("optimizer_model must be a FlexibleManipulator or a non-empty sequence of them")
        for m in models:
            if m.nu != nu:
                raise ValueError(f"optimizer_model has nu = {m.nu}, the model has nu = {nu}")
        self.models = models
        if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)) or not 1 <= degree <= 9:
            raise ValueError(f"degree must be an integer in 1..9, got {degree!r}")
        if scheme not in ("legendre", "radau"):
            raise ValueError(f"scheme must be 'legendre' or 'radau', got {scheme!r}")
        self.collocation = Collocation.make(int(degree), scheme)
        for name, w in (("effort", effort), ("smoothness", smoothness), ("deflection", deflection),
                        ("vibration", vibration), ("time_weight", time_weight)):
            if not isinstance(w, (int, float)) or not (w >= 0 and math.isfinite(w)):
                raise ValueError(f"{name} must be a finite number >= 0, got {w!r}")
        self.weights = {"effort": float(effort), "smoothness": float(smoothness),
                        "deflection": float(deflection), "vibration": float(vibration),
                        "time": float(time_weight)}

        # static end points of every optimiser model
        self._ends = []
        for m in models:
            e0 = fm.static_equilibrium(m, self.start)
            e1 = fm.static_equilibrium(m, self.goal)
            self._ends.append((e0.x, e0.u, e1.x, e1.u))
        self.u_start = self._ends[0][1]
        self.u_goal = self._ends[0][3]
        for name, u in (("start", self.u_start), ("goal", self.u_goal)):
            if np.any(np.abs(u) > self.torque_limit):
                raise ValueError(f"the static holding torque at {name} {u} exceeds torque_limit {self.torque_limit}")
        self._built: dict | None = None
        self.build_time = 0.0

    # ------------------------------------------------------------------
    # scaling and initial guess
    # ------------------------------------------------------------------
    def _rigid_guess(self, t: np.ndarray, T: float) -> tuple[list[np.ndarray], np.ndarray]:
        """States of every model (rigid min-jerk motion with quasi-static deflection) and torques on ``t``."""
        th, thd, thdd = minimum_jerk(self.start, self.goal, T, t)
        tau = rigid_inverse_dynamics(self.model, th, thd, thdd, rigid=self._rigid)
        tau = np.clip(tau, -0.95 * self.torque_limit, 0.95 * self.torque_limit)
        # static torque at both ends (continuity with the rest before/after)
        tau[0], tau[-1] = self.u_start, self.u_goal
        xs = []
        for m, (x0, u0, x1, u1) in zip(self.models, self._ends):
            X = np.zeros((t.size, m.nx))
            ti = m.theta_indices
            free = [i for i in range(m.nq) if i not in ti]
            K = self._stiffness(m)
            for k in range(t.size):
                lam = np.clip(t[k] / T, 0, 1)
                x = (1 - lam) * x0 + lam * x1
                x[ti] = th[k]
                x[np.array(ti) + m.nq] = thd[k]
                if free:
                    # quasi-static deflection under the inertial load of the rigid motion
                    Mq = np.asarray(m.mass_matrix(x[: m.nq]))
                    load = -Mq[np.ix_(free, ti)] @ thdd[k]
                    x[free] += np.linalg.solve(K[np.ix_(free, free)], load)
                X[k] = x
            if free:
                # velocities of the free coordinates by differences
                X[:, np.array(free) + m.nq] = np.gradient(X[:, free], t, axis=0)
            xs.append(X)
        return xs, tau

    @staticmethod
    def _stiffness(m: fm.FlexibleManipulator) -> np.ndarray:
        s = m.symbols()
        K = ca.Function("K", [s["q"]], [ca.hessian(s["V"], s["q"])[0]])
        return np.asarray(K(np.zeros(m.nq)))

    def _blocks(self, guess_x: list[np.ndarray]) -> list[ModelBlock]:
        blocks = []
        u_ref = np.where(np.isfinite(self.torque_limit), self.torque_limit,
                         np.maximum(np.abs(self._guess_tau).max(0), 1e-3))
        self._u_scale = u_ref
        for m, X in zip(self.models, guess_x):
            s = m.symbols()
            xd = ca.SX.sym("xd", m.nx)
            res = ca.vertcat(xd[: m.nq] - s["qd"], ca.mtimes(s["M"], xd[m.nq:]) - s["f"])
            R = ca.Function("R", [s["x"], xd, s["u"]], [res])
            ti = m.theta_indices
            scale = np.maximum(np.abs(X).max(0), 1e-12)
            pos = scale[: m.nq].copy()
            vel = scale[m.nq:].copy()
            dth = np.maximum(np.abs(self.goal - self.start), 0.1)
            pos[ti] = np.maximum(pos[ti], dth)
            vel[ti] = np.maximum(vel[ti], 2 * dth / self.duration)
            free = [i for i in range(m.nq) if i not in ti]
            K = np.diag(self._stiffness(m))
            for i in free:
                pos[i] = max(pos[i], 1e-3 * u_ref.max() / max(K[i], 1e-12))
                vel[i] = max(vel[i], pos[i] * 20 / self.duration)
            row = np.concatenate([vel, np.full(m.nq, u_ref.max())])
            for i in free:
                row[m.nq + i] = max(K[i] * pos[i], 1e-6 * u_ref.max())
            blocks.append(ModelBlock(m.nx, m.nq, R, m.tip_deflection, np.concatenate([pos, vel]), row, list(ti)))
        return blocks

    # ------------------------------------------------------------------
    def _build(self) -> dict:
        if self._built is not None:
            return self._built
        t0 = time.perf_counter()
        self._rigid = rigid_model(self.model)
        N, d = self.intervals, self.collocation.degree
        tgrid = np.linspace(0, self.duration, N + 1)
        xs, tau = self._rigid_guess(tgrid, self.duration)
        self._guess_tau = tau
        blocks = self._blocks(xs)
        u_scale = self._u_scale
        r_scale = 4 * u_scale / self.duration
        tip_norm = np.array([max(np.abs(np.asarray(m.tip_deflection(xk.T))).max(), 1e-6)
                             for m, X in zip(self.models[:1], xs) for xk in [X]])
        objective = {**self.weights, "torque_norm": u_scale, "tip_norm": tip_norm}
        built = build_nlp(blocks, self.model.nu, N, self.collocation, self.duration, self.free_time,
                          u_scale, r_scale, objective, self.tip_deflection_limit)
        built["blocks"] = blocks
        built["u_scale"], built["r_scale"] = u_scale, r_scale
        self._built = built
        self.build_time = time.perf_counter() - t0
        return built

    def _bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        b = self._built
        lay = b["layout"]
        N, nv, ns = self.intervals, lay.n_stage, lay.n_state
        lbw = np.full(N * nv + ns, -np.inf)
        ubw = np.full(N * nv + ns, np.inf)
        us, rs = b["u_scale"], b["r_scale"]
        for k in range(N + 1):
            o = k * nv
            lbw[o + lay.tau_slice.start: o + lay.tau_slice.stop] = -self.torque_limit / us
            ubw[o + lay.tau_slice.start: o + lay.tau_slice.stop] = self.torque_limit / us
            if lay.free_time:
                lbw[o + lay.time_index] = self.min_duration / self.duration
                ubw[o + lay.time_index] = self.max_duration / self.duration
            if k < N and self.torque_rate_limit is not None:
                lbw[o + lay.rate_slice.start: o + lay.rate_slice.stop] = -self.torque_rate_limit / rs
                ubw[o + lay.rate_slice.start: o + lay.rate_slice.stop] = self.torque_rate_limit / rs
        # start (all models) and goal
        for k, which in ((0, 0), (N, 2)):
            o = k * nv
            for i, (m, blk, xsl) in enumerate(zip(self.models, b["blocks"], lay.x_slices())):
                xv = self._ends[i][which] / blk.x_scale
                sl = slice(o + xsl.start, o + xsl.stop)
                if which == 2 and i > 0:
                    # other models of a robust problem: at rest, shaft angle free
                    free = np.ones(m.nx, bool)
                    free[m.theta_indices] = False
                    lo, hi = lbw[sl].copy(), ubw[sl].copy()
                    lo[free], hi[free] = xv[free], xv[free]
                    lbw[sl], ubw[sl] = lo, hi
                else:
                    lbw[sl], ubw[sl] = xv, xv
            u = (self.u_start if k == 0 else self.u_goal) / us
            lbw[o + lay.tau_slice.start: o + lay.tau_slice.stop] = u
            ubw[o + lay.tau_slice.start: o + lay.tau_slice.stop] = u
        ng = len(b["groups"])
        lbg, ubg = np.zeros(ng), np.zeros(ng)
        tip = ~np.array(b["equality"])
        lbg[tip], ubg[tip] = -1.0, 1.0
        return lbw, ubw, lbg, ubg

    def initial_guess(self, duration: float | None = None) -> np.ndarray:
        """The default initial guess: rigid-model minimum-jerk motion with quasi-static deflections.

        Parameters
        ----------
        duration : float, optional
            Move time [s]; the problem's ``duration`` by default.

        Returns
        -------
        numpy.ndarray
            The raw (scaled) NLP variables.
        """
        b = self._build()
        T = self.duration if duration is None else float(duration)
        lay = b["layout"]
        N, d = self.intervals, self.collocation.degree
        tn = np.linspace(0, T, N + 1)
        tc = np.concatenate([tn[:-1, None] + np.array(self.collocation.tau[1:])[None, :] * (T / N)]).ravel()
        xs_n, tau_n = self._rigid_guess(tn, T)
        xs_c, _ = self._rigid_guess(np.clip(tc, 0, T), T)
        return self._pack(xs_n, tau_n, xs_c, T)

    def _pack(self, xs_n, tau_n, xs_c, T) -> np.ndarray:
        b = self._built
        lay = b["layout"]
        N, d = self.intervals, self.collocation.degree
        nv, ns = lay.n_stage, lay.n_state
        w = np.zeros(N * nv + ns)
        h = T / N
        for k in range(N + 1):
            o = k * nv
            for blk, X, Xc, xsl, zsl in zip(b["blocks"], xs_n, xs_c, lay.x_slices(), lay.z_slices()):
                w[o + xsl.start: o + xsl.stop] = X[k] / blk.x_scale
                if k < N:
                    Z = Xc[k * d:(k + 1) * d] / blk.x_scale      # (d, nx)
                    w[o + zsl.start: o + zsl.stop] = Z.T.ravel(order="F")
            w[o + lay.tau_slice.start: o + lay.tau_slice.stop] = tau_n[k] / b["u_scale"]
            if lay.free_time:
                w[o + lay.time_index] = T / self.duration
            if k < N:
                w[o + lay.rate_slice.start: o + lay.rate_slice.stop] = (tau_n[k + 1] - tau_n[k]) / h / b["r_scale"]
        return w

    def _guess_from_solution(self, sol: OCPSolution) -> np.ndarray:
        """Interpolate a previous solution onto this grid (states of the nominal model)."""
        T = sol.duration
        N, d = self.intervals, self.collocation.degree
        tn = np.linspace(0, T, N + 1)
        tc = (tn[:-1, None] + np.array(self.collocation.tau[1:])[None, :] * (T / N)).ravel()
        s = sol.t / sol.duration * T
        tau_n = np.column_stack([np.interp(tn, s, sol.torque[:, j]) for j in range(self.model.nu)])
        xs_n, xs_c = [], []
        guess_n, _ = self._rigid_guess(tn, T)
        guess_c, _ = self._rigid_guess(np.clip(tc, 0, T), T)
        for i, m in enumerate(self.models):
            src = sol.x_models[i] if i < len(sol.x_models) else None
            if src is not None and src.shape[1] == m.nx:
                xs_n.append(np.column_stack([np.interp(tn, s, src[:, j]) for j in range(m.nx)]))
                xs_c.append(np.column_stack([np.interp(tc, s, src[:, j]) for j in range(m.nx)]))
            else:
                xs_n.append(guess_n[i])
                xs_c.append(guess_c[i])
        return self._pack(xs_n, tau_n, xs_c, T)

    # ------------------------------------------------------------------
    def solve(self, solver: str = "ipopt", *, warm_start: OCPSolution | None = None, max_iter: int = 300,
              tol: float = 1e-6, verbose: bool = False, options: dict | None = None) -> OCPSolution:
        """Solve the NLP.

        Parameters
        ----------
        solver : {"ipopt", "fatrop"}
            IPOPT (sparse MUMPS) or fatrop (structure-exploiting Riccati
            interior point; CasADi's structure detection finds the stages
            because the variables and constraints are ordered stage-wise).
        warm_start : OCPSolution, optional
            Start from this solution (same problem: also its multipliers;
            otherwise interpolated onto this grid).
        max_iter : int
            Iteration limit (>= 1).
        tol : float
            Convergence tolerance (> 0).
        verbose : bool
            Print the solver's iteration log.
        options : dict, optional
            Extra solver options (``{"ipopt.xxx": ...}`` / ``{"fatrop": {...}}``).

        Returns
        -------
        OCPSolution
            Also when the solver fails: the last iterate, its status and the
            names of the violated constraint groups.
        """
        if solver not in _SOLVERS:
            raise ValueError(f"solver must be one of {_SOLVERS}, got {solver!r}")
        if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)) or max_iter < 1:
            raise ValueError(f"max_iter must be an integer >= 1, got {max_iter!r}")
        if not (isinstance(tol, (int, float)) and tol > 0):
            raise ValueError(f"tol must be > 0, got {tol!r}")
        if warm_start is not None and not isinstance(warm_start, OCPSolution):
            raise TypeError(f"warm_start must be an OCPSolution, got {type(warm_start).__name__}")
        b = self._build()
        lbw, ubw, lbg, ubg = self._bounds()
        key = (self.intervals, self.collocation.degree, self.collocation.scheme, b["layout"].n_stage,
               self.free_time)
        lam_x0 = lam_g0 = None
        if warm_start is None:
            w0 = self.initial_guess()
        elif warm_start.layout_key == key and warm_start.w is not None:
            w0 = warm_start.w.copy()
            lam_x0, lam_g0 = warm_start.lam_x, warm_start.lam_g
        else:
            w0 = self._guess_from_solution(warm_start)
        w0 = np.clip(w0, lbw, ubw)

        # fatrop's interface takes no user derivative functions: CasADi differentiates the NLP
        opts: dict = {"print_time": False}
        if solver == "ipopt":
            opts.update({"jac_g": b["jac_g"], "hess_lag": b["hess_lag"]})
        if solver == "ipopt":
            opts.update({"ipopt.max_iter": int(max_iter), "ipopt.tol": tol, "ipopt.print_level": 5 if verbose else 0,
                         "ipopt.sb": "yes", "ipopt.mu_strategy": "adaptive",
                         # the dual infeasibility plateaus near 5e-4 (reduced Hessian nearly singular in
                         # directions the objective does not weigh) once the constraints hold to 1e-10:
                         # accept that point instead of iterating on
                         "ipopt.acceptable_tol": 1e-3, "ipopt.acceptable_iter": 5,
                         "ipopt.acceptable_constr_viol_tol": 1e-9})
            if lam_g0 is not None:
                opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-9,
                             "ipopt.warm_start_mult_bound_push": 1e-9, "ipopt.mu_init": 1e-6})
        else:
            # fatrop: stage-wise structure given explicitly ("auto" detection misreads the lifted
            # collocation states as new stages); its manual layout wants per stage the gap-closing
            # rows first, then the stage's other rows, so the constraint vector is permuted
            lay = b["layout"]
            N, nr, ns = self.intervals, b["n_rows"], lay.n_state
            perm = np.concatenate([np.r_[k * (nr + ns) + nr: (k + 1) * (nr + ns), k * (nr + ns): k * (nr + ns) + nr]
                                   for k in range(N)]).astype(int)
            opts.update({"structure_detection": "manual", "N": N, "nx": [ns] * (N + 1),
                         "nu": [lay.n_control] * N + [0], "ng": [nr] * N + [0],
                         "equality": [bool(e) for e in np.asarray(b["equality"])[perm]],
                         "fatrop": {"max_iter": int(max_iter), "tol": tol, "print_level": 5 if verbose else 0}})
        if options:
            for k_, v_ in options.items():
                if isinstance(v_, dict) and isinstance(opts.get(k_), dict):
                    opts[k_].update(v_)
                else:
                    opts[k_] = v_
        nlp = b["nlp"]
        perm = None
        if solver == "fatrop":
            perm = np.concatenate([np.r_[k * (b["n_rows"] + b["layout"].n_state) + b["n_rows"]:
                                         (k + 1) * (b["n_rows"] + b["layout"].n_state),
                                         k * (b["n_rows"] + b["layout"].n_state):
                                         k * (b["n_rows"] + b["layout"].n_state) + b["n_rows"]]
                                   for k in range(self.intervals)]).astype(int)
            nlp = dict(nlp, g=nlp["g"][perm.tolist()])
        try:
            S = ca.nlpsol("rest_to_rest", solver, nlp, opts)
        except RuntimeError as exc:
            # e.g. fatrop's structure detection rejecting the layout: report, do not raise
            first = [l for l in str(exc).splitlines() if l.strip()][-1][:300]
            stats = {"return_status": f"{solver}_setup_failed", "success": False, "iter_count": 0,
                     "message": f"{solver} could not be set up: {first}"}
            out = {"x": ca.DM(w0), "f": ca.DM(np.nan), "lam_g": ca.DM.zeros(lbg.size), "lam_x": ca.DM.zeros(lbw.size)}
            return self._solution(out, stats, solver, 0.0, key, lbw, ubw, lbg, ubg)
        args = {"x0": w0, "lbx": lbw, "ubx": ubw, "lbg": lbg, "ubg": ubg}
        if lam_g0 is not None:
            args["lam_g0"], args["lam_x0"] = lam_g0, lam_x0
        if perm is not None:
            args["lbg"], args["ubg"] = lbg[perm], ubg[perm]
            if lam_g0 is not None:
                args["lam_g0"] = np.asarray(lam_g0)[perm]
        t0 = time.perf_counter()
        try:
            out = S(**args)
            stats = S.stats()
        except RuntimeError as exc:   # evaluation error inside the solver
            stats = {"return_status": "Error", "success": False, "iter_count": 0}
            out = {"x": ca.DM(w0), "f": ca.DM(np.nan), "lam_g": ca.DM.zeros(lbg.size),
                   "lam_x": ca.DM.zeros(lbw.size), "g": ca.DM.zeros(lbg.size)}
            stats["message"] = str(exc).splitlines()[0]
        wall = time.perf_counter() - t0
        if perm is not None:
            lam = np.asarray(out["lam_g"]).ravel()
            back = np.zeros_like(lam)
            back[perm] = lam
            out = dict(out, lam_g=ca.DM(back))
        return self._solution(out, stats, solver, wall, key, lbw, ubw, lbg, ubg)

    def _solution(self, out, stats, solver, wall, key, lbw, ubw, lbg, ubg) -> OCPSolution:
        b = self._built
        lay = b["layout"]
        N, nv, ns = self.intervals, lay.n_stage, lay.n_state
        w = np.asarray(out["x"]).ravel()
        g = np.asarray(b["jac_g"](w, [])[0]).ravel()
        nodes = [w[k * nv: k * nv + ns] for k in range(N + 1)]
        T = nodes[0][lay.time_index] * self.duration if lay.free_time else self.duration
        t = np.linspace(0.0, T, N + 1)
        torque = np.array([s[lay.tau_slice] for s in nodes]) * b["u_scale"]
        xm = [np.array([s[xsl] for s in nodes]) * blk.x_scale for blk, xsl in zip(b["blocks"], lay.x_slices())]

        # constraint groups: rows ...
        viol_tol = 1e-6
        groups = np.array(b["groups"], dtype=object)
        viol = np.maximum(np.maximum(lbg - g, g - ubg), 0.0)
        # the continuity rows of the last interval connect to the goal: name them so
        last = np.zeros(groups.size, bool)
        last[(N - 1) * (b["n_rows"] + ns) + b["n_rows"]:] = True
        groups = np.where(last & (groups == "continuity"), "goal", groups)
        maxv: dict[str, float] = {}
        for name in np.unique(groups):
            maxv[str(name)] = float(viol[groups == name].max()) if np.any(groups == name) else 0.0
        # ... and simple bounds
        bviol = np.maximum(np.maximum(lbw - w, w - ubw), 0.0)
        tau_idx = np.concatenate([np.arange(k * nv + lay.tau_slice.start, k * nv + lay.tau_slice.stop)
                                  for k in range(N + 1)])
        maxv["torque_limit"] = float(bviol[tau_idx].max())
        if self.torque_rate_limit is not None:
            r_idx = np.concatenate([np.arange(k * nv + lay.rate_slice.start, k * nv + lay.rate_slice.stop)
                                    for k in range(N)])
            maxv["torque_rate_limit"] = float(bviol[r_idx].max())
        violated = sorted(k for k, v in maxv.items() if v > viol_tol)
        status = str(stats.get("return_status", "unknown"))
        ok = bool(stats.get("success", False)) and not violated
        iters = int(stats.get("iter_count", 0) or 0)
        msg = stats.get("message") or (
            f"{solver}: {status} after {iters} iterations in {wall:.3g} s"
            + (f"; violated: {', '.join(violated)}" if violated else ""))
        return OCPSolution(
            success=ok, status=status, message=msg, t=t, torque=torque, x=xm[0], iterations=iters,
            wall_time=wall, build_time=self.build_time, solver=solver,
            objective=float(np.asarray(out["f"]).ravel()[0]), duration=float(T), violated=violated,
            max_violation=maxv, x_models=xm, w=w, lam_g=np.asarray(out["lam_g"]).ravel(),
            lam_x=np.asarray(out["lam_x"]).ravel(), layout_key=key)
