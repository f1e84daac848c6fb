"""Rest-to-rest torque shaping of a flexible arm.

:class:`RestToRest` moves the arm from rest at the static equilibrium with
shaft angles ``start`` to rest at the static equilibrium with shaft angles
``goal`` ("at rest": every torsional and elastic coordinate at its static
value, every velocity zero, torque equal to the static holding torque, gravity
included).  The torque is C1 piecewise quadratic on the shooting grid (it
starts and ends at the full model's static torques with zero rate, so holding
it after the move keeps the arm still); the move is checked and corrected on
the full model (:meth:`RestToRest.solve`); limits on torque, torque rate and tip deflection are optional.
See :mod:`ocp.transcription` for the discretisation and why it was chosen.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Sequence

import casadi as ca
import numpy as np

import flexmanip as fm
from flexmanip import _validate as _v

from .baselines import _angles, minimum_jerk, rigid_inverse_dynamics, rigid_model
from .solution import OCPSolution
from . import methods as _methods
from .optimizer_model import default_optimizer_model, highest_frequency, resolving_intervals
from .transcription import Collocation, ModelBlock, NLPFunctions, NLPOracle, build_nlp, compiled_stage_functions
from .verification import FullModelCheck, RestMeasure, check_move

__all__ = ["RestToRest"]

_SOLVERS = ("ipopt", "fatrop")


def _vec(name: str, value: Any, n: int, positive: bool = False) -> np.ndarray:
    """A number or ``n`` numbers (one per joint), > 0 when ``positive``; ``inf`` means no limit."""
    return _v.real_array(name, value, (n,), finite=False, broadcast_scalar=True,
                         low=0.0 if positive else None, low_inclusive=not positive,
                         shape_text=f"a number or ({n},) (one per joint; inf for no limit)")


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
    intervals : int, optional
        Number of shooting intervals (>= 2).  Default: the fewest that
        resolve the optimiser model's highest mode at the start and goal
        (:func:`ocp.optimizer_model.resolving_intervals`).
    torque_limit : float or array_like (N,)
        ``|tau_i| <= torque_limit_i`` [N m] (> 0; ``inf`` for none).
    torque_rate_limit : float or array_like (N,), optional
        ``|dtau_i/dt| <=`` this [N m/s].
    tip_deflection_limit : float or array_like (N,), optional
        ``|w_tip,i| <=`` this at every node [m] (links with no elastic
        coordinates are unaffected).
    free_time : bool
        Minimise the move time instead of fixing it.  On a flexible arm
        :meth:`solve` then starts from a fast rigid-arm move under the
        same limits (the rigid arm's free-time problem on a coarse grid),
        and, unless ``intervals`` is given, on the grid that resolves the
        optimiser model over that move time: from the unshaped move IPOPT
        crawled and stopped at a worse local optimum (reference problem:
        0.610 s after 118-194 iterations, against 0.542 s in 13).  If that
        fails, from the unshaped move.
    min_duration, max_duration : float, optional
        Bounds on the move time with ``free_time`` (default ``duration/10`` and
        ``3 duration``).
    optimizer_model : FlexibleManipulator or sequence of them, optional
        Model(s) the optimiser integrates.  Default: the floating-frame
        reduction of ``model`` on its shaft angles and its lowest free-shaft
        modes at the start and goal, one per link
        (:func:`ocp.optimizer_model.default_optimizer_model`), on a grid that
        resolves them; ``model`` itself if it is rigid.  A coarser
        model (fewer elements, rigid joints, ``stiffening=False``) is cheaper;
        several models share one torque profile (robust problem, see
        :func:`ocp.robust_rest_to_rest`): the first one must end exactly at
        the goal, the others at rest (elastic/torsional coordinates static,
        velocities zero) at whatever shaft angle they reach.
    degree : int
        Collocation points per interval (default 6; use an even number, see
        :mod:`ocp.transcription`).
    scheme : {"legendre", "radau"}
        Collocation points (default Gauss–Legendre: no numerical damping).
    method : ocp.Collocation, optional
        The same four settings (``optimizer_model``, ``intervals``,
        ``degree``, ``scheme``) as one method object; give either it or them.
        A different method can also be handed to :meth:`solve`.
    effort, smoothness, curvature, deflection, vibration, time_weight : float
        Objective weights (dimensionless; ``effort``, ``smoothness`` and
        ``curvature`` default to 1, 0.1 and 1e-3, a thousand times less with
        ``free_time``): mean squared torque / limit,
        mean squared torque rate * duration / limit, mean squared torque
        second derivative * duration^2 / limit, mean squared tip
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
        intervals: "int | None" = None,
        torque_limit: Any = math.inf,
        *,
        torque_rate_limit: Any = None,
        tip_deflection_limit: Any = None,
        free_time: bool = False,
        min_duration: float | None = None,
        max_duration: float | None = None,
        optimizer_model: Any = None,
        degree: int = 6,
        scheme: str = "legendre",
        method: "_methods.Collocation | None" = None,
        effort: "float | None" = None,
        smoothness: "float | None" = None,
        curvature: "float | None" = None,
        deflection: float = 0.0,
        vibration: float = 1e-2,
        time_weight: float = 1.0,
    ) -> None:
        _v.instance("model", model, fm.FlexibleManipulator, what="a flexmanip.FlexibleManipulator")
        if method is not None:
            _v.instance("method", method, _methods.Collocation,
                        what="an ocp.Collocation (other methods go to solve())")
            if (optimizer_model, intervals, degree, scheme) != (None, None, 6, "legendre"):
                raise ValueError("give either method= or optimizer_model/intervals/degree/scheme, not both")
            optimizer_model, intervals, degree, scheme = (method.optimizer_model, method.intervals, method.degree,
                                                          method.scheme)
        self._spec = dict(model=model, start=start, goal=goal, duration=duration, torque_limit=torque_limit,
                          torque_rate_limit=torque_rate_limit, tip_deflection_limit=tip_deflection_limit,
                          free_time=free_time, min_duration=min_duration, max_duration=max_duration,
                          effort=effort, smoothness=smoothness, curvature=curvature, deflection=deflection,
                          vibration=vibration, time_weight=time_weight)
        self.model = model
        nu = model.nu
        self.start = _angles("start", start, nu)
        self.goal = _angles("goal", goal, nu)
        self.duration = _v.positive("duration", duration)
        if intervals is not None:
            intervals = _v.integer("intervals", intervals, low=2)
        self.torque_limit = _vec("torque_limit", torque_limit, nu, positive=True)
        self.torque_rate_limit = (None if torque_rate_limit is None
                                  else _vec("torque_rate_limit", torque_rate_limit, nu, positive=True))
        self.tip_deflection_limit = (None if tip_deflection_limit is None
                                     else _vec("tip_deflection_limit", tip_deflection_limit, nu, positive=True))
        self.free_time = _v.boolean("free_time", free_time)
        self.min_duration = self.duration / 10 if min_duration is None else _v.positive("min_duration", min_duration)
        self.max_duration = 3 * self.duration if max_duration is None else _v.positive("max_duration", max_duration)
        if self.free_time and not (0 < self.min_duration <= self.duration <= self.max_duration):
            raise ValueError(f"need 0 < min_duration <= duration <= max_duration, got {self.min_duration}, "
                             f"{self.duration}, {self.max_duration}")
        degree = _v.integer("degree", degree, low=1, high=9)
        scheme = _v.choice("scheme", scheme, ("legendre", "radau"))
        if optimizer_model is None:
            models = [default_optimizer_model(model, self.start, self.goal, duration=self.duration,
                                              degree=int(degree))]
        elif isinstance(optimizer_model, fm.FlexibleManipulator):
            models = [optimizer_model]
        else:
            try:
                models = list(optimizer_model)
            except TypeError:
                models = []
            if not models or not all(isinstance(m, fm.FlexibleManipulator) for m in models):
                raise TypeError("optimizer_model must be a FlexibleManipulator or a non-empty sequence of them")
        for m in models:
            if m.nu != nu:
                raise ValueError(f"optimizer_model has nu = {m.nu}, the model has nu = {nu}")
        self.models = models
        self.collocation = Collocation.make(int(degree), scheme)
        self._grid_from_duration = intervals is None     # the grid is sized for ``duration``
        if intervals is None:
            omega = highest_frequency(models, [self.start, self.goal])
            intervals = (resolving_intervals(omega, self.duration, int(degree)) if omega > 0
                         else 20)
        self.intervals = int(intervals)
        self.method = _methods.Collocation(optimizer_model, self.intervals, int(degree), scheme)
        # regularisation: with a fixed time it is the objective; with a free time it only
        # regularises the minimum-time objective (1000 times smaller)
        reg = 1e-3 if self.free_time else 1.0
        effort = reg * 1.0 if effort is None else effort
        smoothness = reg * 1e-1 if smoothness is None else smoothness
        curvature = reg * 1e-3 if curvature is None else curvature
        effort, smoothness, curvature, deflection, vibration, time_weight = (
            _v.real(name, w, low=0.0) for name, w in (
                ("effort", effort), ("smoothness", smoothness), ("curvature", curvature),
                ("deflection", deflection), ("vibration", vibration), ("time_weight", time_weight)))
        self.weights = {"effort": float(effort), "smoothness": float(smoothness), "curvature": float(curvature),
                        "deflection": float(deflection), "vibration": float(vibration),
                        "time": float(time_weight)}

        # static end points of every optimiser model
        full0 = fm.static_equilibrium(model, self.start)
        full1 = fm.static_equilibrium(model, self.goal)
        self._ends = []
        for m in models:
            e0 = full0 if m is model else fm.static_equilibrium(m, self.start)
            e1 = full1 if m is model else fm.static_equilibrium(m, self.goal)
            self._ends.append((e0.x, e0.u, e1.x, e1.u))
        # The move starts and ends where the *full* model rests, under its holding torques.  Under gravity
        # an optimiser model's own equilibria differ from the full model's (the sag leaks into the shaft
        # angles of a reduced model): the correction would then converge to the wrong state, and the held
        # torque would leave the full arm drifting (measured by review: 2.9e-4 m, 1.1e-3 m in a second).
        self._full_ends = (full0.x, full0.u, full1.x, full1.u)
        mapping = self._to_optimizer_coordinates
        if mapping is not None and models[0] is not model:
            self._ends[0] = (mapping(full0.x), full0.u, mapping(full1.x), full1.u)
        self.u_start, self.u_goal = full0.u, full1.u
        for name, u in (("start", self.u_start), ("goal", self.u_goal)):
            if np.any(np.abs(u) > self.torque_limit):
                raise ValueError(f"the static holding torque at {name} {u} exceeds torque_limit {self.torque_limit}")
        self._built: dict | None = None
        self.build_time = 0.0
        # full-model correction (see solve): terminal target of the first optimiser model and the
        # scaling of the tip-deflection bound in the optimiser's model
        self._goal_target: np.ndarray | None = None
        self._tip_scale = np.ones(nu)
        self._measure = None
        self._solvers: dict = {}

    # ------------------------------------------------------------------
    # scaling and initial guess
    # ------------------------------------------------------------------
    def _rigid_guess(self, t: np.ndarray, T: float, profile: Any = None) -> tuple[list[np.ndarray], np.ndarray]:
        """States of every model and torques on ``t`` for the unshaped (minimum-jerk) move, or ``profile``.

        The torque is the rigid arm's inverse dynamics (or the given profile); a flexible model's states
        are its response to that torque, simulated from rest at the start, so the guess satisfies the
        dynamics (only the rest at the goal is violated, by the move's residual vibration).  A model that
        cannot be simulated gets the rigid motion with quasi-static deflections.
        """
        th, thd, thdd = minimum_jerk(self.start, self.goal, T, t)
        if profile is None:
            tau = self._unshaped_torque(t, T)
            t_fine = np.linspace(0.0, T, 201)
            torque = fm.PiecewiseLinear(t_fine, self._unshaped_torque(t_fine, T))
        else:
            tau = np.array([profile(tk) for tk in t])
            torque = profile
        xs = []
        for m, (x0, u0, x1, u1) in zip(self.models, self._ends):
            X = None
            if m.nq > m.nu and t.size >= 2 and np.all(np.diff(t) >= 0):
                # simulate on the distinct times (stage points of Gauss collocation never hit a node)
                tu, inv = np.unique(t, return_inverse=True)
                sim = fm.simulate(m, tu, torque, x0=x0, rtol=1e-7, atol=1e-9)
                X = np.asarray(sim.x)[inv] if sim.success else None
            xs.append(X if X is not None else self._quasi_static(m, x0, x1, t, T, th, thd, thdd))
        return xs, tau

    def _unshaped_torque(self, t: np.ndarray, T: float) -> np.ndarray:
        """The rigid arm's minimum-jerk torque on ``t`` within 95 % of the limits, the holding torques at the ends."""
        th, thd, thdd = minimum_jerk(self.start, self.goal, T, t)
        tau = np.clip(rigid_inverse_dynamics(self.model, th, thd, thdd, rigid=self._rigid),
                      -0.95 * self.torque_limit, 0.95 * self.torque_limit)
        tau[0], tau[-1] = self.u_start, self.u_goal     # continuity with the rest before and after
        return tau

    def _guess_on_grid(self, T: float, profile: Any = None) -> tuple[list, list, np.ndarray]:
        """States at the nodes and at the stage points, and node torques, from one simulation per model."""
        N = self.intervals
        tn = np.linspace(0, T, N + 1)
        tc = np.clip((tn[:-1, None] + np.array(self.collocation.tau[1:])[None, :] * (T / N)).ravel(), 0, T)
        grid = np.concatenate([tn, tc])
        order = np.argsort(grid, kind="stable")
        back = np.empty_like(order)
        back[order] = np.arange(order.size)
        xs, tau = self._rigid_guess(grid[order], T, profile)
        return [X[back[: N + 1]] for X in xs], [X[back[N + 1:]] for X in xs], tau[back[: N + 1]]

    def _quasi_static(self, m, x0, x1, t, T, th, thd, thdd) -> np.ndarray:
        """The rigid motion with the deflection that its inertial load causes quasi-statically."""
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
                Mq = np.asarray(m.mass_matrix(x[: m.nq]))
                load = -Mq[np.ix_(free, ti)] @ thdd[k]
                x[free] += np.linalg.solve(K[np.ix_(free, free)], load)
            X[k] = x
        if free and t.size > 1:
            X[:, np.array(free) + m.nq] = np.gradient(X[:, free], t, axis=0)
        return X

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
            if self.torque_rate_limit is not None:
                lbw[o + lay.dtau_slice.start: o + lay.dtau_slice.stop] = -self.torque_rate_limit / rs
                ubw[o + lay.dtau_slice.start: o + lay.dtau_slice.stop] = self.torque_rate_limit / rs
        # start (all models) and goal
        for k, which in ((0, 0), (N, 2)):
            o = k * nv
            for i, (m, blk, xsl) in enumerate(zip(self.models, b["blocks"], lay.x_slices())):
                end = self._ends[i][which]
                if which == 2 and i == 0 and self._goal_target is not None:
                    end = self._goal_target
                xv = end / blk.x_scale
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
            # the torque leaves and joins the holding torque smoothly (zero rate)
            lbw[o + lay.dtau_slice.start: o + lay.dtau_slice.stop] = 0.0
            ubw[o + lay.dtau_slice.start: o + lay.dtau_slice.stop] = 0.0
        ng = len(b["groups"])
        lbg, ubg = np.zeros(ng), np.zeros(ng)
        groups = np.array(b["groups"], dtype=object)
        tip = groups == "tip_deflection"
        scale = np.tile(self._tip_scale, int(tip.sum()) // self.model.nu) if tip.any() else np.ones(0)
        lbg[tip], ubg[tip] = -scale, scale
        mid = groups == "torque_limit"                 # the torque between the nodes
        limit = np.tile(self.torque_limit / us, int(mid.sum()) // self.model.nu)
        lbg[mid], ubg[mid] = -limit, limit
        return lbw, ubw, lbg, ubg

    def initial_guess(self, duration: float | None = None) -> np.ndarray:
        """The default initial guess: the unshaped (minimum-jerk) move (see :meth:`_rigid_guess`).

        Parameters
        ----------
        duration : float, optional
            Move time [s]; the problem's ``duration`` by default.

        Returns
        -------
        numpy.ndarray
            The raw (scaled) NLP variables.
        """
        self._build()
        T = self.duration if duration is None else float(duration)
        xs_n, xs_c, tau_n = self._guess_on_grid(T)
        return self._pack(xs_n, tau_n, xs_c, T)

    def _pack(self, xs_n, tau_n, xs_c, T, rates_n=None) -> np.ndarray:
        b = self._built
        lay = b["layout"]
        N, d = self.intervals, self.collocation.degree
        nv, ns = lay.n_stage, lay.n_state
        w = np.zeros(N * nv + ns)
        h = T / N
        rates = np.gradient(tau_n, h, axis=0) if rates_n is None else np.asarray(rates_n, float)
        rates[0], rates[-1] = 0.0, 0.0
        a_scale = b["a_scale"]
        for k in range(N + 1):
            o = k * nv
            for blk, X, Xc, xsl, zsl in zip(b["blocks"], xs_n, xs_c, lay.x_slices(), lay.z_slices()):
                w[o + xsl.start: o + xsl.stop] = X[k] / blk.x_scale
                if k < N:
                    Z = Xc[k * d:(k + 1) * d] / blk.x_scale      # (d, nx)
                    w[o + zsl.start: o + zsl.stop] = Z.T.ravel(order="F")
            w[o + lay.tau_slice.start: o + lay.tau_slice.stop] = tau_n[k] / b["u_scale"]
            w[o + lay.dtau_slice.start: o + lay.dtau_slice.stop] = rates[k] / b["r_scale"]
            if lay.free_time:
                w[o + lay.time_index] = T / self.duration
            if k < N:
                w[o + lay.ddtau_slice.start: o + lay.ddtau_slice.stop] = (rates[k + 1] - rates[k]) / h / a_scale
        return w

    def _guess_from_solution(self, sol: OCPSolution) -> np.ndarray:
        """Interpolate a previous solution onto this grid (states of the nominal model)."""
        T = sol.duration
        N, d = self.intervals, self.collocation.degree
        tn = np.linspace(0, T, N + 1)
        tc = (tn[:-1, None] + np.array(self.collocation.tau[1:])[None, :] * (T / N)).ravel()
        s = sol.t / sol.duration * T
        prof = sol.profile
        tau_n = np.array([prof(tk * sol.duration / T) for tk in tn])
        rates_n = None
        if sol.torque_rate is not None:
            rates_n = np.column_stack([np.interp(tn, s, sol.torque_rate[:, j]) for j in range(self.model.nu)])
            rates_n = rates_n * sol.duration / T
        xs_n, xs_c = [], []
        # models without states in the solution: their response to its torque (one simulation each)
        guess_n, guess_c, _ = self._guess_on_grid(T, prof)
        for i, m in enumerate(self.models):
            src = sol.x_models[i] if i < len(sol.x_models) else None
            if src is not None and src.shape[1] == m.nx:
                xs_n.append(np.column_stack([np.interp(tn, s, src[:, j]) for j in range(m.nx)]))
                xs_c.append(np.column_stack([np.interp(tc, s, src[:, j]) for j in range(m.nx)]))
            else:
                xs_n.append(guess_n[i])
                xs_c.append(guess_c[i])
        return self._pack(xs_n, tau_n, xs_c, T, rates_n)

    # ------------------------------------------------------------------
    def solve(self, solver: str = "ipopt", *, warm_start: OCPSolution | None = None, max_iter: int = 300,
              tol: float = 1e-6, verbose: bool = False, options: dict | None = None, correct: bool = True,
              rest_tolerance: float = 1e-7, max_corrections: int = 5,
              method: "_methods.Collocation | _methods.SmoothTrajectory | None" = None,
              compile: "bool | str" = "auto") -> OCPSolution:
        """Solve the problem, check the move on the full model and correct it there.

        With the default method (:class:`ocp.Collocation`, as configured by
        the constructor):

        1. The NLP on the optimiser model (IPOPT or fatrop).
        2. The move is simulated on the full model (:mod:`ocp.verification`):
           ``residual`` bounds the residual tip vibration and end-effector
           error that the full model is left with [m].
        3. If that exceeds ``rest_tolerance`` and ``correct`` is on, the NLP is
           solved again, warm-started, with its terminal state moved by the
           full model's terminal error mapped into the optimiser model's
           coordinates (``target -= project(x_full(T)) - x_goal``), and with
           the tip-deflection bound tightened by the full model's overshoot;
           repeated up to ``max_corrections`` times.  This corrects the
           optimiser model's mismatch for any problem (tip bounds and free
           time included); what lies outside the optimiser model's modes is
           left to the smoothness of the move.

        ``success`` means the full model ends at rest within
        ``rest_tolerance`` (and the limits hold); the optimiser's own
        convergence is in ``optimizer_success`` / ``optimizer_status``.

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
            Iteration limit of each NLP solve (>= 1).
        tol : float
            Convergence tolerance of the NLP (> 0).
        verbose : bool
            Print the solver's iteration log.
        options : dict, optional
            Extra solver options (``{"ipopt.xxx": ...}`` / ``{"fatrop": {...}}``).
        correct : bool
            Correct the move on the full model (step 3).  With False the move
            is still checked there (step 2).
        rest_tolerance : float
            Largest residual [m] (tip vibration and end-effector error bound on
            the full model) for ``success`` (> 0).
        max_corrections : int
            Largest number of corrected re-solves (>= 0).
        method : ocp.Collocation or ocp.SmoothTrajectory, optional
            Solve with another method (:mod:`ocp.methods`).
            :class:`~ocp.SmoothTrajectory`: the smooth rigid-arm move within
            the torque (and rate) limits, then, with ``correct``,
            :func:`ocp.refine` on the full model; the same check and
            ``success`` (fixed time and no tip bound only).
        compile : {"auto", True, False}
            Evaluate the NLP's stage functions as compiled C
            (:func:`ocp.transcription.compiled_stage_functions`; 5-8x faster
            per call).  True compiles them (about 10-20 s once per problem,
            cached on disk); "auto" uses them only if they are cached; False
            never.  Without a C compiler (or with ``FLEXMANIP_NO_COMPILE=1``)
            CasADi's VM is used; the iterates are the same either way.

        Returns
        -------
        OCPSolution
            Also when the solver fails: the last iterate, its status and the
            names of the violated constraint groups.
        """
        correct = _v.boolean("correct", correct)
        rest_tolerance = _v.positive("rest_tolerance", rest_tolerance)
        max_corrections = _v.integer("max_corrections", max_corrections, low=0)
        self._check_solve_arguments(solver, warm_start, max_iter, tol, verbose, options, compile)
        if method is not None:
            _v.instance("method", method, (_methods.Collocation, _methods.SmoothTrajectory),
                        what="an ocp.Collocation or ocp.SmoothTrajectory")
            if isinstance(method, _methods.SmoothTrajectory):
                return self._solve_smooth(method, correct, rest_tolerance, max_iter, verbose)
            same = (method.optimizer_model is self.method.optimizer_model
                    and method.intervals in (None, self.method.intervals)
                    and (method.degree, method.scheme) == (self.method.degree, self.method.scheme))
            if not same:
                other = RestToRest(**self._spec, method=method)
                return other.solve(solver, warm_start=warm_start, max_iter=max_iter, tol=tol, verbose=verbose,
                                   options=options, correct=correct, rest_tolerance=rest_tolerance,
                                   max_corrections=max_corrections, compile=compile)
        started = time.perf_counter()
        if self.free_time and warm_start is None and self.model.nq > self.model.nu:
            args = dict(solver=solver, max_iter=max_iter, tol=tol, verbose=verbose, options=options,
                        compile=compile)
            guess = self._rigid_minimum_time(**args)
            if guess is not None:
                sol = self._solve_from_time_guess(guess, started, correct=correct, rest_tolerance=rest_tolerance,
                                                  max_corrections=max_corrections, **args)
                if sol.optimizer_success:
                    return sol
        self._goal_target, self._tip_scale = None, np.ones(self.model.nu)
        sol = self._solve_nlp(solver, warm_start=warm_start, max_iter=max_iter, tol=tol, verbose=verbose,
                              options=options, compile=compile)
        nlp_time, rounds, iterations = sol.wall_time, 0, sol.iterations
        check = self._check(sol)
        history = [check.residual]
        mapping = self._to_optimizer_coordinates
        while (correct and rounds < max_corrections and sol.optimizer_success and mapping is not None
               and math.isfinite(check.residual) and not self._good(check, rest_tolerance)):
            x_goal = self._ends[0][2]
            target = x_goal if self._goal_target is None else self._goal_target
            self._goal_target = target - (mapping(check.x_end) - x_goal)
            if self.tip_deflection_limit is not None:
                over = check.peak_tip_deflection / self.tip_deflection_limit
                self._tip_scale = self._tip_scale / np.maximum(over, 1.0)
            new = self._solve_nlp(solver, warm_start=sol, max_iter=max_iter, tol=tol, verbose=verbose,
                                  options=options, compile=compile)
            nlp_time += new.wall_time
            iterations += new.iterations
            rounds += 1
            if not new.optimizer_success:
                break
            new_check = self._check(new)
            history.append(new_check.residual)
            if new_check.residual >= check.residual and self._good(check, math.inf):
                break                                  # no progress: keep the better move
            sol, check = new, new_check
        sol = dataclasses.replace(sol, iterations=iterations)
        return self._finish(sol, check, rest_tolerance, rounds, history, nlp_time,
                            time.perf_counter() - started)

    #: intervals of the rigid-arm free-time problem that gives a free-time problem its guess (measured on the
    #: reference problem: 40 intervals reach 0.601 s in 14 iterations; 100 stop at 0.932 s)
    RIGID_GUESS_INTERVALS = 40

    def _rigid_minimum_time(self, **solve_args: Any) -> OCPSolution | None:
        """A fast rigid-arm move under the same limits: the guess of a free-time problem.

        The rigid arm's free-time problem on a coarse grid (:attr:`RIGID_GUESS_INTERVALS`), without tip
        bounds.  Its move is a local optimum, not the rigid arm's true minimum time (on the reference
        problem 0.601 s, while the rigid arm driven by the flexible optimum's 0.542 s torque ends within
        6 mrad of the goal), but it is close to the fast moves: from it the flexible problem, on a grid
        sized for its move time, converges in 13 iterations to 0.542 s; from the default guess (the
        unshaped move at ``duration``) IPOPT crawled for 118-194 iterations to a worse local optimum,
        0.610 s.  None if the rigid problem fails.
        """
        rigid = rigid_model(self.model)
        spec = dict(self._spec, model=rigid, tip_deflection_limit=None, min_duration=self.min_duration,
                    max_duration=self.max_duration)
        try:
            sol = RestToRest(**spec, intervals=self.RIGID_GUESS_INTERVALS).solve(correct=False, **solve_args)
        except (RuntimeError, ValueError):
            return None
        return sol if sol.optimizer_success else None

    def _solve_from_time_guess(self, guess: OCPSolution, started: float, **solve_args: Any) -> OCPSolution:
        """Solve warm-started from ``guess``; on a grid sized for its move time if this grid was sized for ours.

        With the default optimiser model (``optimizer_model=None``) the re-gridded problem also picks its
        optimiser model for the guess's move time (:func:`ocp.optimizer_model.default_optimizer_model`).
        """
        prob = self
        T = float(np.clip(guess.duration, self.min_duration, self.max_duration))
        if self._grid_from_duration and abs(T - self.duration) > 0.05 * self.duration:
            prob = RestToRest(**dict(self._spec, duration=T, min_duration=self.min_duration,
                                     max_duration=self.max_duration),
                              optimizer_model=self.method.optimizer_model, degree=self.collocation.degree,
                              scheme=self.collocation.scheme)
        sol = prob.solve(warm_start=guess, **solve_args)
        sol = dataclasses.replace(sol, iterations=sol.iterations + guess.iterations,
                                  optimizer_time=sol.optimizer_time + guess.optimizer_time,
                                  wall_time=time.perf_counter() - started)
        note = (f"; started from a rigid-arm move ({guess.duration:.4f} s, {guess.iterations} of the iterations)"
                + ("" if prob is self else f", on {prob.intervals} intervals"))
        return dataclasses.replace(sol, message=prob._message(sol, sol.check, sol.rest_tolerance, sol.corrections,
                                                              sol.violated) + note)

    def _solve_smooth(self, method: "_methods.SmoothTrajectory", correct: bool, tol: float, max_iter: int,
                      verbose: bool) -> OCPSolution:
        """The :class:`SmoothTrajectory` method: smooth rigid-arm move, refined on the full model."""
        from .refine import refine
        from .smooth import SmoothRestToRest

        if self.free_time or self.tip_deflection_limit is not None:
            raise ValueError("method: SmoothTrajectory solves fixed-time problems without a tip-deflection "
                             "limit; use ocp.Collocation for free_time or tip_deflection_limit")
        started = time.perf_counter()
        smooth = SmoothRestToRest(self.model, self.start, self.goal, self.duration, torque_limit=self.torque_limit,
                                  torque_rate_limit=self.torque_rate_limit, order=method.order,
                                  n_basis=method.n_basis, samples=method.samples)
        sol = smooth.solve(max_iter=max_iter, verbose=verbose)
        sol = dataclasses.replace(sol, optimizer_success=sol.success, optimizer_status=sol.status)
        nlp_time, rounds = sol.wall_time, 0
        check = self._check(sol)
        history = [check.residual]
        if correct and sol.success and not self._good(check, tol):
            # refine's rows are single modal amplitudes; the check sums them: ask a little more of refine
            refined = refine(smooth, sol, n_smooth=3, iterations=method.refine_iterations, tol=0.3 * tol)
            new_check = self._check(refined)
            history.append(new_check.residual)
            rounds = 1
            if new_check.residual < check.residual:
                sol = dataclasses.replace(refined, optimizer_success=sol.optimizer_success,
                                          optimizer_status=sol.optimizer_status)
                check = new_check
        return self._finish(sol, check, tol, rounds, history, nlp_time, time.perf_counter() - started)

    # ------------------------------------------------------------------
    # the full model
    # ------------------------------------------------------------------
    def _check(self, sol: OCPSolution) -> FullModelCheck:
        if self._measure is None:
            self._measure = RestMeasure(self.model, self.goal)
        return check_move(self.model, self._measure, self._full_ends[0], sol.profile, sol.duration)

    def _good(self, check: FullModelCheck, tol: float) -> bool:
        ok = check.residual <= tol
        if self.tip_deflection_limit is not None:
            ok = ok and bool(np.all(check.peak_tip_deflection <= self.tip_deflection_limit * (1 + 1e-3)))
        return ok

    @property
    def _to_optimizer_coordinates(self):
        """Map from full-model states to the first optimiser model's, or None when there is none."""
        m, full = self.models[0], self.model
        if m.is_reduced and m.full_model is full:
            return m.project
        if m.nx == full.nx:
            return lambda x: np.asarray(x, float)
        if m.nq == m.nu:
            idx = list(full.theta_indices) + [full.nq + i for i in full.theta_indices]
            return lambda x: np.asarray(x, float)[idx]
        return None

    def _finish(self, sol: OCPSolution, check: FullModelCheck, tol: float, rounds: int, history: list,
                nlp_time: float, wall: float) -> OCPSolution:
        violated = list(sol.violated)
        if self.tip_deflection_limit is not None and np.any(
                check.peak_tip_deflection > self.tip_deflection_limit * 1.05):
            violated.append("tip_deflection_on_full_model")
        at_rest = check.residual <= tol
        success = bool(sol.optimizer_success and at_rest and not violated)
        msg = self._message(sol, check, tol, rounds, violated)
        return dataclasses.replace(sol, success=success, message=msg, violated=violated, residual=check.residual,
                                   rest_tolerance=float(tol), check=check, corrections=rounds,
                                   residual_history=history, optimizer_time=nlp_time, wall_time=wall)

    @staticmethod
    def _message(sol: OCPSolution, check: FullModelCheck, tol: float, rounds: int, violated: list) -> str:
        how = "at rest" if check.residual <= tol else "NOT at rest"
        return (f"{sol.solver}: {sol.optimizer_status} ({sol.iterations} iterations in all"
                f"{f', {rounds} full-model correction(s)' if rounds else ''}); full model {how} at the goal: "
                f"residual {check.residual:.2e} m (tolerance {tol:.1e} m)"
                + (f"; violated: {', '.join(violated)}" if violated else ""))

    @staticmethod
    def _check_solve_arguments(solver: Any, warm_start: Any, max_iter: Any, tol: Any, verbose: Any,
                               options: Any, compile: Any = "auto") -> None:
        _v.choice("solver", solver, _SOLVERS)
        if warm_start is not None:
            _v.instance("warm_start", warm_start, OCPSolution, what="an OCPSolution or None")
        _v.integer("max_iter", max_iter, low=1)
        _v.positive("tol", tol)
        _v.boolean("verbose", verbose)
        if options is not None:
            _v.instance("options", options, dict, what="a dict of solver options or None")
        if compile not in (True, False, "auto") or (isinstance(compile, (int, float)) and not isinstance(compile, bool)):
            raise ValueError(f"compile must be True, False or 'auto', got {compile!r}")

    def _solve_nlp(self, solver: str = "ipopt", *, warm_start: OCPSolution | None = None, max_iter: int = 300,
                   tol: float = 1e-6, verbose: bool = False, options: dict | None = None,
                   compile: "bool | str" = "auto") -> OCPSolution:
        """One NLP solve on the optimiser model (the parameters as in :meth:`solve`, which checks them)."""
        max_iter, tol = int(max_iter), float(tol)
        b = self._build()
        lbw, ubw, lbg, ubg = self._bounds()
        # the raw variables and multipliers are reused only by the same problem (same scaling and ends)
        key = (id(self), self.intervals, self.collocation.degree, self.collocation.scheme, b["layout"].n_stage,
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

        opts: dict = {"print_time": False}
        if solver == "ipopt":
            opts.update({"ipopt.max_iter": int(max_iter), "ipopt.tol": tol, "ipopt.print_level": 5 if verbose else 0,
                         "ipopt.sb": "yes", "ipopt.mu_strategy": "adaptive",
                         # the dual infeasibility plateaus near 5e-4 (reduced Hessian nearly singular in
                         # directions the objective does not weigh) once the constraints hold to 1e-10:
                         # accept that point instead of iterating on
                         "ipopt.acceptable_tol": 1e-3, "ipopt.acceptable_iter": 5,
                         "ipopt.acceptable_constr_viol_tol": 1e-9,
                         # MUMPS's default pivot tolerance (1e-6) misjudged the KKT inertia on flexible
                         # optimiser models with fine grids (paper arm, 100 x 6: the Hessian was regularised
                         # by 1e4 and IPOPT crawled; with 1e-4 it converges in ~20 iterations)
                         "ipopt.mumps_pivtol": 1e-4})
            if lam_g0 is not None:
                opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-9,
                             "ipopt.warm_start_mult_bound_push": 1e-9, "ipopt.mu_init": 1e-6})
        else:
            # fatrop: stage-wise structure given explicitly ("auto" detection misreads the lifted
            # collocation states as new stages); its manual layout wants per stage the gap-closing
            # rows first, then the stage's other rows, so the constraint vector is permuted
            lay = b["layout"]
            N, nr, ns = self.intervals, b["n_rows"], lay.n_state
            perm = b["fatrop_order"]
            opts.update({"structure_detection": "manual", "N": N, "nx": [ns] * (N + 1),
                         "nu": [lay.n_control] * N + [0], "ng": [nr] * N + [0],
                         "equality": [bool(e) for e in np.asarray(b["equality"])[perm]],
                         "fatrop": {"max_iter": int(max_iter), "tol": tol, "print_level": 5 if verbose else 0}})
            if not self.free_time:
                # a smaller initial barrier parameter than fatrop's 0.1 (measured, fatrop iterations, default
                # -> 1e-2: paper arm reference problem 22 -> 16, the same in 0.8 s 34 -> 20, (0,0) -> (pi/4,
                # -pi/4) 10 -> 8, under gravity 29 -> 32, one-link test arm 5 -> 4; 1e-3 on the reference
                # problem 31, 3e-2 25).  Not for free time: its minimum-time problem took 109 -> 146
                opts["fatrop"]["mu_init"] = 1e-2
        if options:
            for k_, v_ in options.items():
                if isinstance(v_, dict) and isinstance(opts.get(k_), dict):
                    opts[k_].update(v_)
                else:
                    opts[k_] = v_
        # the NLP as an oracle whose factory hands the solver our assembled stage derivatives
        # (transcription.NLPOracle): fatrop's interface takes no user derivative functions, and
        # CasADi's AD of the mapped graph cost it 0.65 s per Hessian (paper arm, 87 x 6)
        perm = b["fatrop_order"] if solver == "fatrop" else None
        try:
            # one solver object per option set: the corrections re-solve with the same options
            oracle = self._oracle(solver, compile)
            key_s = (solver, id(oracle), repr(sorted((k, repr(v)) for k, v in opts.items())))
            S = self._solvers.get(key_s)
            if S is None:
                # nlpsol's own AD (e.g. options={"expand": True}) needs the SX stage functions' expressions
                nlp = self._oracle(solver, False).functions.nlp if opts.get("expand") else oracle
                S = self._solvers[key_s] = ca.nlpsol("rest_to_rest", solver, nlp, opts)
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
        self._last_solver = S                  # its stats() are the last solve's (benchmarks read them)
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

    def _oracle(self, solver: str, compile: "bool | str" = "auto") -> "NLPOracle":
        """The NLP oracle for ``solver`` on compiled or SX stage functions; each built once.

        fatrop wants its rows stage by stage, gap rows first.  A compiled library, once loaded,
        serves every later solve of the problem with ``compile`` True or "auto"; False always
        means the SX functions.
        """
        b = self._built
        tried = b.setdefault("compile_tried", set())
        if compile is not False and b.get("compiled") is None and compile not in tried:
            tried.add(compile)                  # one attempt per switch value (a failure warns once)
            b["compiled_stage"], b["compiled"] = compiled_stage_functions(b["stage_functions"], compile)
        use_c = compile is not False and b.get("compiled") is not None
        name = (solver, use_c)
        oracles = b.setdefault("oracles", {})
        if name == ("ipopt", False) and name not in oracles:
            oracles[name] = b["functions"].oracle()      # the stage-wise VM functions: built already
        if name not in oracles:
            stage = b["compiled_stage"] if use_c else b["stage_functions"]
            lay = b["layout"]
            order = b["fatrop_order"] if solver == "fatrop" else None
            oracles[name] = NLPFunctions(stage, self.intervals, lay.n_stage, lay.n_state, row_order=order,
                                         parallel=b["parallel"]).oracle()
        return oracles[name]

    def _solution(self, out, stats, solver, wall, key, lbw, ubw, lbg, ubg) -> OCPSolution:
        b = self._built
        lay = b["layout"]
        N, nv, ns = self.intervals, lay.n_stage, lay.n_state
        w = np.asarray(out["x"]).ravel()
        g = np.asarray(b["functions"].g(w, [])).ravel()
        nodes = [w[k * nv: k * nv + ns] for k in range(N + 1)]
        T = nodes[0][lay.time_index] * self.duration if lay.free_time else self.duration
        t = np.linspace(0.0, T, N + 1)
        torque = np.array([s[lay.tau_slice] for s in nodes]) * b["u_scale"]
        torque_rate = np.array([s[lay.dtau_slice] for s in nodes]) * b["r_scale"]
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
        maxv["torque_limit"] = max(float(bviol[tau_idx].max()), maxv.get("torque_limit", 0.0))
        if self.torque_rate_limit is not None:
            r_idx = np.concatenate([np.arange(k * nv + lay.dtau_slice.start, k * nv + lay.dtau_slice.stop)
                                    for k in range(N + 1)])
            maxv["torque_rate_limit"] = float(bviol[r_idx].max())
        violated = sorted(k for k, v in maxv.items() if v > viol_tol)
        status = str(stats.get("return_status", "unknown"))
        ok = bool(stats.get("success", False)) and not violated
        iters = int(stats.get("iter_count", 0) or 0)
        msg = stats.get("message") or (
            f"{solver}: {status} after {iters} iterations in {wall:.3g} s"
            + (f"; violated: {', '.join(violated)}" if violated else ""))
        return OCPSolution(
            success=ok, status=status, message=msg, optimizer_success=ok, optimizer_status=status, t=t, torque=torque,
            torque_rate=torque_rate, x=xm[0], iterations=iters,
            wall_time=wall, build_time=self.build_time, solver=solver,
            objective=float(np.asarray(out["f"]).ravel()[0]), duration=float(T), violated=violated,
            max_violation=maxv, x_models=xm, w=w, lam_g=np.asarray(out["lam_g"]).ravel(),
            lam_x=np.asarray(out["lam_x"]).ravel(), layout_key=key)
