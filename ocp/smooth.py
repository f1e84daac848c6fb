"""Smooth rest-to-rest moves: the torque-limited minimum-derivative joint trajectory (:class:`SmoothTrajectory`).

A flexible mode keeps, after a move, the part of its forcing's spectrum at its frequency.  A joint
trajectory that is polynomial inside the move and whose first ``k`` derivatives vanish at both ends has an
acceleration spectrum that falls off fast above the move's own bandwidth, small at *every* such frequency:
unlike an input shaper, it needs no model of the modes, so it is far less sensitive to the payload
(``benchmarks/ocp_rest_to_rest.py --robust``).  The joint trajectory is the decision variable::

    theta(s) = theta_0 + (theta_1 - theta_0) S_k(s) + sum_j c_j b_j(s),   s = t / T,

with ``S_k`` the degree ``2k + 1`` smoothstep (the minimiser of ``int |theta^(k+1)|^2`` with these end
conditions; ``k = 2`` is minimum jerk) and ``b_j = s^(k+1) (1 - s)^(k+1) P_j(2 s - 1)`` bumps whose first
``k`` derivatives vanish at both ends.  The torque follows exactly from the *rigid* arm's inverse dynamics
(differential flatness, gravity included), so the torque and rate limits are smooth constraints on the
coefficients (:class:`SmoothDesign`, solved by IPOPT).  The price is torque: a smoother move needs larger
peaks.  The design ignores the flexibility, so on the full model it ends near, not exactly at, the goal;
:func:`solve_smooth` checks it there and :func:`ocp.refine` removes the error.
"""

from __future__ import annotations

import dataclasses
import math
import time
from math import comb
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

import flexmanip as fm
from flexmanip import _validate as _v

from flexmanip._validate import angles as _angles
from .baselines import rigid_model
from .correction import FullModelCorrection, at_rest, judge
from .methods import Method
from .refine import refine
from .solution import OCPSolution
from .solvers import Ipopt, _Solver

__all__ = ["SmoothDesign", "SmoothTrajectory", "smoothstep", "solve_smooth"]

# relative slack of the limit check on the returned torque (IPOPT meets bounds to ~1e-8 relative)
_LIMIT_SLACK = 1e-6


def _limit(name: str, value: Any, n: int) -> np.ndarray:
    """A limit > 0: a number or ``n`` numbers (one per joint); ``inf`` means none."""
    return _v.real_array(name, value, (n,), finite=False, broadcast_scalar=True, low=0.0, low_inclusive=False,
                         shape_text=f"a number or ({n},) (one per joint; inf for no limit)")


def smoothstep(order: int) -> np.polynomial.Polynomial:
    """The smoothstep polynomial of a given order.

    Parameters
    ----------
    order : int
        ``k``: the number of derivatives that vanish at both ends.

    Returns
    -------
    numpy.polynomial.Polynomial
        ``S(s)`` of degree ``2 k + 1`` with ``S(0) = 0``, ``S(1) = 1`` and
        ``S^(r)(0) = S^(r)(1) = 0`` for ``r = 1..k`` (``k = 2``: the minimum-jerk
        ``10 s^3 - 15 s^4 + 6 s^5``).
    """
    k = _v.integer("order", order, low=0, high=1000)
    c = np.zeros(2 * k + 2)
    for j in range(k + 1):
        c[k + 1 + j] = comb(k + j, j) * comb(2 * k + 1, k - j) * (-1) ** j
    return np.polynomial.Polynomial(c)


def _bumps(order: int, n_basis: int, s: np.ndarray, r: int) -> np.ndarray:
    """``d^r/ds^r`` of the bumps ``s^(k+1) (1-s)^(k+1) P_j(2s-1)`` at ``s``, (len(s), n_basis).

    Each bump is scaled to a peak of 1 on [0, 1].  The product is differentiated
    by Leibniz's rule with the Legendre factor evaluated as a Legendre series
    (in plain powers of ``s`` its coefficients reach ~1e16 for 16 bumps and the
    values near ``s = 1`` lose every digit).
    """
    k = int(order)
    window = np.polynomial.Polynomial([0.0, 1.0]) ** (k + 1) * np.polynomial.Polynomial([1.0, -1.0]) ** (k + 1)
    fine = np.linspace(0.0, 1.0, 2001)

    def raw(x: np.ndarray, r: int) -> np.ndarray:
        out = np.zeros((x.size, int(n_basis)))
        for i in range(r + 1):
            w = window.deriv(i)(x) if i else window(x)
            for j in range(int(n_basis)):
                e = np.eye(j + 1)[j]
                leg = np.polynomial.legendre.legder(e, r - i) if r > i else e
                out[:, j] += comb(r, i) * w * 2.0 ** (r - i) * np.polynomial.legendre.legval(2 * x - 1, leg)
        return out

    return raw(np.asarray(s, dtype=float), int(r)) / np.abs(raw(fine, 0)).max(axis=0)


class SmoothDesign:
    """The smooth joint trajectory within torque limits, designed on the rigid arm (no full-model check).

    See the module docstring for the method; :class:`ocp.SmoothTrajectory` is
    its public face.  The design has the attributes of :class:`ocp.RestToRest`
    that :func:`ocp.refine` uses (``model``, ``start``, ``goal``,
    ``duration``, ``torque_limit``, ``torque_rate_limit``, ``free_time``), so
    ``refine`` accepts it.

    Parameters
    ----------
    model : FlexibleManipulator
        The arm the move is for.  The design uses its rigid counterpart
        (rigid links and joints, same masses and inertias).
    start, goal : array_like (N,)
        Shaft angles at rest [rad].
    duration : float
        Move time [s] (> 0).
    torque_limit : float or array_like (N,)
        ``|tau_i| <= torque_limit_i`` [N m] at every sample (> 0; default
        ``inf``, no limit).
    torque_rate_limit : float or array_like (N,), optional
        ``|dtau_i/dt| <=`` this [N m/s] between samples.
    order : int
        ``k``: the number of joint-trajectory derivatives that vanish at both
        ends (2..8; 2 is minimum jerk).  Higher orders leave less vibration
        but need larger peak torques.  The default 6 was the best of 3..6 on
        the paper arm under its torque limits.
    n_basis : int
        Bump functions per joint that shape the trajectory (0..40; 0 gives
        the plain smoothstep move, which may break the limits).
    samples : int
        Samples of the torque on ``[0, duration]`` (10..100000).  The torque
        is piecewise linear between samples, and the limits are imposed at
        the samples.

    Attributes
    ----------
    model, start, goal, duration, torque_limit, torque_rate_limit, order, n_basis, samples
        The arguments, validated (angles and limits as arrays).
    rigid : FlexibleManipulator
        The rigid counterpart of ``model`` the design uses.
    free_time : bool
        Always False: the move time is fixed.
    u_start, u_goal : numpy.ndarray (N,)
        Holding torques at the start and goal (rigid arm).
    build_time : float
        Seconds spent forming the NLP (once; a solution's ``build_time`` adds
        IPOPT's set-up).

    Raises
    ------
    TypeError
        ``model`` is not a FlexibleManipulator, or an argument is not a number.
    ValueError
        An argument is out of range, or a holding torque exceeds
        ``torque_limit``.
    """

    free_time = False

    def __init__(self, model: fm.FlexibleManipulator, start: Any, goal: Any, duration: float, *,
                 torque_limit: Any = math.inf, torque_rate_limit: Any = None, order: int = 6,
                 n_basis: int = 6, samples: int = 401) -> None:
        _v.instance("model", model, fm.FlexibleManipulator, what="a flexmanip.FlexibleManipulator")
        nu = model.nu
        self.model = model
        self.start = _angles("start", start, nu)
        self.goal = _angles("goal", goal, nu)
        self.duration = _v.duration("duration", duration)
        self.torque_limit = _limit("torque_limit", torque_limit, nu)
        self.torque_rate_limit = None if torque_rate_limit is None else _limit("torque_rate_limit",
                                                                                torque_rate_limit, nu)
        for name, v, lo, hi in (("order", order, 2, 8), ("n_basis", n_basis, 0, 40), ("samples", samples, 10, 100_000)):
            _v.integer(name, v, low=lo, high=hi)
        self.order, self.n_basis, self.samples = int(order), int(n_basis), int(samples)
        self.rigid = rigid_model(model)
        self.u_start = self._holding_torque(self.start)
        self.u_goal = self._holding_torque(self.goal)
        for name, u in (("start", self.u_start), ("goal", self.u_goal)):
            if np.any(np.abs(u) > self.torque_limit):
                raise ValueError(f"the holding torque at {name} {u} exceeds torque_limit {self.torque_limit}")
        self._built: dict | None = None
        self.build_time = 0.0

    def _holding_torque(self, theta: np.ndarray) -> np.ndarray:
        x = np.concatenate([theta, np.zeros_like(theta)])
        return -np.asarray(self.rigid.force(x, np.zeros(self.model.nu))).ravel()

    # ------------------------------------------------------------------
    def _build(self) -> dict:
        """The NLP in the coefficients ``c`` (n_basis, N): objective, torque samples and constraints."""
        if self._built is not None:
            return self._built
        t0 = time.perf_counter()
        k, nb, n, nu, T = self.order, self.n_basis, self.samples, self.model.nu, self.duration
        s = np.linspace(0.0, 1.0, n)
        S = smoothstep(k)
        d = self.goal - self.start
        c = ca.MX.sym("c", nb, nu)

        def derivative(r: int, at: np.ndarray = s) -> ca.MX:
            """``d^r theta / dt^r`` at ``at`` (fractions of the move), (len(at), N), linear in ``c``."""
            base = np.outer(S.deriv(r)(at) if r else S(at), d) + (self.start if r == 0 else 0.0)
            if nb == 0:
                return ca.MX(ca.DM(base / T**r))
            return (ca.DM(base) + ca.mtimes(ca.DM(_bumps(k, nb, at, r)), c)) / T**r

        th, thd, thdd = derivative(0), derivative(1), derivative(2)
        q, v, a = ca.SX.sym("q", nu), ca.SX.sym("v", nu), ca.SX.sym("a", nu)
        rig = self.rigid
        inverse = ca.Function("inverse_dynamics", [q, v, a],
                              [ca.mtimes(rig.mass_matrix(q), a) - rig.force(ca.vertcat(q, v), ca.DM.zeros(nu))])
        tau = inverse.map(n)(th.T, thd.T, thdd.T).T                  # (n, N)
        # objective: int_0^T |D theta^(k+1)|^2 dt, D = 1 / (joint displacement), relative to S_k alone;
        # the integrand is a polynomial of degree 2 (k + n_basis): Gauss-Legendre with k + n_basis + 1 points
        # is exact
        ref = np.maximum(np.abs(d), max(0.1 * float(np.abs(d).max()), 1e-3))
        nodes, weights = np.polynomial.legendre.leggauss(k + nb + 1)
        high = derivative(k + 1, 0.5 * (nodes + 1))
        wq = ca.DM(np.sqrt(0.5 * weights * T))
        J = sum(ca.sumsqr(wq * high[:, i]) / ref[i] ** 2 for i in range(nu))
        J0 = float(ca.Function("J0", [c], [J])(np.zeros((nb, nu))))
        J = J / J0 if J0 > 0 else J
        rows, lo, hi = [], [], []
        if np.any(np.isfinite(self.torque_limit)):
            rows.append(ca.vec(tau))
            lo.append(np.repeat(-self.torque_limit, n))
            hi.append(np.repeat(self.torque_limit, n))
        if self.torque_rate_limit is not None:
            h = T / (n - 1)
            rows.append(ca.vec((tau[1:, :] - tau[:-1, :]) / h))
            lo.append(np.repeat(-self.torque_rate_limit, n - 1))
            hi.append(np.repeat(self.torque_rate_limit, n - 1))
        g = ca.vertcat(*rows) if rows else ca.MX(0, 1)
        self._built = {
            "nlp": {"x": ca.vec(c), "f": J, "g": g},
            "lbg": np.concatenate(lo) if lo else np.zeros(0),
            "ubg": np.concatenate(hi) if hi else np.zeros(0),
            "trajectory": ca.Function("trajectory", [ca.vec(c)], [tau, th, thd]),
            "t": s * T,
        }
        self.build_time = time.perf_counter() - t0
        return self._built

    def solve(self, *, max_iter: int = 200, tol: float = 1e-8, verbose: bool = False,
              options: "dict | None" = None) -> OCPSolution:
        """Find the trajectory coefficients with IPOPT (exact Hessian).

        Parameters
        ----------
        max_iter : int
            Iteration limit (>= 1).
        tol : float
            IPOPT's convergence tolerance (> 0).
        verbose : bool
            Print IPOPT's iteration log.
        options : dict, optional
            Extra IPOPT options for ``casadi.nlpsol``.

        Returns
        -------
        OCPSolution
            ``t`` the samples, ``torque`` the torque there, ``x_models[0]``
            the *rigid* arm's states ``[theta, theta_dot]`` there (``x``,
            the full model's, is None: the design is not checked on the full
            model), ``w`` the coefficients (``(n_basis, N)`` column-major).
            ``wall_time`` is IPOPT's run, ``build_time`` the NLP's forming
            and the solver's set-up.  ``violated`` names ``torque_limit`` /
            ``torque_rate_limit`` when the returned torque breaks them by
            more than 1e-6 relative (for example when the limits leave no
            rest-to-rest move of this duration); ``max_violation`` gives the
            largest excess in N m and N m/s.  On failure it is IPOPT's last
            iterate with its status; after an evaluation error inside IPOPT
            (status ``"Error"``) the plain smoothstep move.
        """
        _v.integer("max_iter", max_iter, low=1)
        _v.positive("tol", tol)
        b = self._build()
        n_par = self.n_basis * self.model.nu
        opts = {"print_time": False, "ipopt.max_iter": int(max_iter), "ipopt.tol": float(tol),
                "ipopt.print_level": 5 if verbose else 0, "ipopt.sb": "yes", **(options or {})}
        t_setup = time.perf_counter()
        solver = ca.nlpsol("smooth_rest_to_rest", "ipopt", b["nlp"], opts)
        build_time = self.build_time + time.perf_counter() - t_setup
        t0 = time.perf_counter()
        try:
            out = solver(x0=np.zeros(n_par), lbg=b["lbg"], ubg=b["ubg"])
            stats = solver.stats()
            w = np.asarray(out["x"]).ravel()
            objective = float(out["f"])
        except RuntimeError as exc:                 # an evaluation error inside IPOPT
            stats = {"return_status": "Error", "success": False, "iter_count": 0,
                     "message": str(exc).splitlines()[0]}
            w, objective = np.zeros(n_par), math.nan
        wall = time.perf_counter() - t0
        tau, th, thd = (np.asarray(m) for m in b["trajectory"](w))
        maxv = {"torque_limit": float(np.max(np.abs(tau) - self.torque_limit, initial=0.0))}
        violated = []
        if np.any(np.abs(tau) > self.torque_limit * (1 + _LIMIT_SLACK)):
            violated.append("torque_limit")
        if self.torque_rate_limit is not None:
            rate = np.diff(tau, axis=0) / np.diff(b["t"])[:, None]
            maxv["torque_rate_limit"] = float(np.max(np.abs(rate) - self.torque_rate_limit, initial=0.0))
            if np.any(np.abs(rate) > self.torque_rate_limit * (1 + _LIMIT_SLACK)):
                violated.append("torque_rate_limit")
        status = str(stats.get("return_status", "unknown"))
        iters = int(stats.get("iter_count", 0) or 0)
        ok = bool(stats.get("success", False)) and not violated
        message = stats.get("message") or (f"smooth move (order {self.order}, {self.n_basis} bumps per joint): "
                                           f"{status} after {iters} iterations in {wall:.3g} s"
                                           + (f"; violated: {', '.join(violated)}" if violated else ""))
        x = np.hstack([th, thd])
        return OCPSolution(success=ok, status=status, message=message, optimizer_success=ok, optimizer_status=status,
                           t=b["t"].copy(), torque=tau, x=None,
                           iterations=iters, wall_time=wall, build_time=build_time, solver="ipopt",
                           objective=objective, duration=self.duration, violated=violated, max_violation=maxv,
                           x_models=[x], w=w, layout_key=("smooth", self.order, self.n_basis, self.samples))


def solve_smooth(problem: Any, method: "SmoothTrajectory", solver: _Solver,
                 correction: FullModelCorrection) -> OCPSolution:
    """The :class:`ocp.SmoothTrajectory` method: the smooth rigid-arm move, checked and refined on the full model.

    Parameters
    ----------
    problem : ocp.RestToRest
        A fixed-time problem without a tip-deflection limit.
    method : ocp.SmoothTrajectory
        The design's settings.
    solver : ocp.Ipopt
        Its ``max_iter``, ``verbose`` and ``options`` (the design's tolerance
        is 1e-8: it is a small NLP, solved to the bounds' accuracy).
    correction : ocp.FullModelCorrection
        With ``max_rounds >= 1``, one :func:`ocp.refine` (of at most
        ``method.refine_iterations`` full-model simulations) when the check
        fails.

    Returns
    -------
    OCPSolution
    """
    if problem.free_time or problem.tip_deflection_limit is not None:
        raise ValueError("method: SmoothTrajectory solves fixed-time problems without a tip-deflection "
                         "limit; use ocp.Collocation for free_time or tip_deflection_limit")
    if not isinstance(solver, Ipopt):
        raise ValueError(f"solver: SmoothTrajectory's NLP (trajectory coefficients) has no shooting stages for "
                         f"{solver.name}; use ocp.Ipopt / 'ipopt'")
    started = time.perf_counter()
    design = SmoothDesign(problem.model, problem.start, problem.goal, problem.duration,
                          torque_limit=problem.torque_limit, torque_rate_limit=problem.torque_rate_limit,
                          order=method.order, n_basis=method.n_basis, samples=method.samples)
    sol = design.solve(max_iter=int(solver.max_iter), verbose=solver.verbose, options=solver.options)
    sol = dataclasses.replace(sol, method=method, models=[design.rigid])
    nlp_time, rounds = sol.wall_time, 0
    check = problem.check(sol)
    history = [check.residual]
    if correction.max_rounds >= 1 and sol.optimizer_success and not at_rest(problem, check,
                                                                             correction.rest_tolerance):
        # refine's rows are single modal amplitudes; the check sums them: ask a little more of refine
        refined = refine(design, sol, n_smooth=3, iterations=method.refine_iterations,
                         tol=0.3 * correction.rest_tolerance)
        new_check = problem.check(refined)
        history.append(new_check.residual)
        rounds = 1
        if new_check.residual < check.residual:
            sol = dataclasses.replace(refined, optimizer_success=sol.optimizer_success,
                                      optimizer_status=sol.optimizer_status)
            check = new_check
    return judge(problem, sol, check, correction, rounds, history, nlp_time, time.perf_counter() - started)


@dataclass(frozen=True)
class SmoothTrajectory(Method):
    """A smooth rigid-arm trajectory within the limits, corrected on the full model.

    Parameters
    ----------
    order : int
        Derivatives of the joint trajectory that vanish at both ends (2..8;
        2 is minimum jerk).  See :mod:`ocp.smooth`.
    n_basis : int
        Shape functions per joint (0..40).
    samples : int
        Torque samples over the move (10..100000).
    refine_iterations : int
        Full-model simulations :func:`ocp.refine` may use (>= 1).
    """

    order: int = 6
    n_basis: int = 6
    samples: int = 401
    refine_iterations: int = 10

    def __post_init__(self) -> None:
        _v.integer("order", self.order, low=2, high=8)
        _v.integer("n_basis", self.n_basis, low=0, high=40)
        _v.integer("samples", self.samples, low=10, high=100_000)
        _v.integer("refine_iterations", self.refine_iterations, low=1)

    def default_solver(self, problem: Any, compile: "bool | str" = "auto") -> _Solver:
        """IPOPT: the smooth design's NLP has no shooting stages for fatrop."""
        return Ipopt()

    def solve(self, problem: Any, solver: _Solver, correction: FullModelCorrection, *,
              warm_start: "OCPSolution | None" = None, compile: "bool | str" = "auto") -> OCPSolution:
        """The smooth rigid-arm move, then the full-model check and :func:`ocp.refine` (:func:`solve_smooth`).

        Parameters
        ----------
        problem, solver, correction
            As in :meth:`ocp.methods.Method.solve` (``solver`` must be an :class:`ocp.Ipopt`).
        warm_start, compile
            Not used (the smooth NLP is small and starts from the plain
            smoothstep move); a ``warm_start`` is an error.

        Returns
        -------
        OCPSolution
        """
        if warm_start is not None:
            raise ValueError("warm_start: SmoothTrajectory starts from the smoothstep move; give no warm_start")
        return solve_smooth(problem, self, solver, correction)
