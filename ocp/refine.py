"""Terminal correction of a rest-to-rest torque on the full model (:func:`refine`).

The optimiser's "rest at the goal" holds for its own model and discretisation; what is left on the full
model is small and, to first order, linear in a torque correction.  :func:`refine` removes it by
Gauss–Newton shooting on the full model:

* the correction moves the torque at the last ``n_basis`` interior knots (hat functions, acting on the
  terminal vibration directly), plus optionally ``n_smooth`` sines over the move for slow corrections of
  the rigid motion; the torque still starts and ends at the static torques;
* the conditions are the full model's terminal state in its free-shaft modes at the goal (modal
  displacement and velocity over frequency of the lowest ``n_modes``, weighted by their largest tip
  deflection, so each row is a tip amplitude in metres) and the rigid-body shaft errors times the reach;
* each iteration simulates the full model once, at a tolerance that tightens as the residual falls; the
  sensitivities are forward differences of a cheap reduced model over the tail of the move, started from
  the full model's state; the step is the minimum-norm one within the torque and rate limits (a small QP,
  relaxed by penalised slacks when needed), halved when it fails.
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import casadi as ca
import numpy as np

import flexmanip as fm

from .solution import OCPSolution

__all__ = ["refine"]

# tolerance of the finite-difference runs of the cheap model: with steps of 1e-3 of the peak torque
# (at least 1e-3 N m) the differences are accurate to ~1e-5, ample for an iteration that the full
# model corrects
_FD_RTOL = 1e-9
# loosest tolerance of the full-model runs while the residual is large
_LOOSE_RTOL = 1e-6


class _TerminalConditions:
    """Residual rows of a terminal full-model state: modal amplitudes [m] and shaft errors."""

    def __init__(self, model: fm.FlexibleManipulator, goal: np.ndarray, n_modes: int, reach: float,
                 rigid: bool = True) -> None:
        self.rigid = rigid
        eq = fm.static_equilibrium(model, goal)
        modal = fm.modal_analysis(model, eq.x, eq.u, n_modes=n_modes)
        self.xg = eq.x
        self.nq = model.nq
        self.theta = list(model.theta_indices)
        M = np.asarray(model.mass_matrix(eq.x[: model.nq]))
        Phi = modal.modes                                  # (nq, K), mass-normalised
        self.frequencies = modal.frequencies
        # tip deflection of every link per unit modal coordinate: the row weights
        s = model.symbols()
        Jtip = np.asarray(ca.Function("jtip", [s["x"]], [ca.jacobian(model.tip_deflection(s["x"]), s["q"])])(eq.x))
        self.weight = np.abs(Jtip @ Phi).max(axis=0)        # (K,) m per unit modal coordinate
        self.project = (Phi.T @ M)                          # modal coordinates of q - q_g and of qdot
        # rigid-body part: the shaft-angle directions (strain free, and at zero frequency M-orthogonal
        # to the flexible modes; measured |project_rigid @ Phi| ~1e-5 on the paper arm); its
        # coordinates are the mass-weighted mean shaft motion, nearly free of the vibration
        R = np.zeros((model.nq, len(self.theta)))
        R[self.theta, range(len(self.theta))] = 1.0
        self.project_rigid = np.linalg.solve(R.T @ M @ R, R.T @ M)
        self.reach = reach
        self.n_modes = Phi.shape[1]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        q, qd = x[: self.nq], x[self.nq:]
        dq = q - self.xg[: self.nq]
        xi = self.project @ dq
        xid = self.project @ qd / self.frequencies
        rows = [self.weight * xi, self.weight * xid]
        if self.rigid:
            rows += [self.reach * (self.project_rigid @ dq), self.reach * (self.project_rigid @ qd)]
        return np.concatenate(rows)

    def size(self, r: np.ndarray) -> float:
        """Largest modal tip amplitude or reach-scaled shaft-angle row [m] of a residual vector."""
        return max(self.amplitude(r), float(np.max(np.abs(r[2 * self.n_modes:]), initial=0.0)))

    def amplitude(self, r: np.ndarray) -> float:
        """Largest modal tip amplitude [m] in a residual vector."""
        K = self.n_modes
        return float(np.max(np.hypot(r[:K], r[K: 2 * K]), initial=0.0))


def _terminal_state(model: fm.FlexibleManipulator, x0: np.ndarray, t_knots: np.ndarray, tau: np.ndarray,
                    rtol: float, atol: float) -> tuple[np.ndarray, Any]:
    sim = fm.simulate(model, t_knots, fm.PiecewiseLinear(t_knots, tau), x0=x0, rtol=rtol, atol=atol,
                      max_num_steps=1_000_000)
    if not sim.success:
        return np.full(model.nx, np.nan), sim
    return np.asarray(sim.x)[-1], sim


class _StepQP:
    """Minimum-norm Gauss–Newton step: ``min |dc|^2`` s.t. ``S dc = -r`` and the torque limits.

    ``S`` is rank deficient (modes the correction basis cannot reach) and its rows
    differ by orders of magnitude, so the equality rows are its well-determined
    singular directions ``U_k^T S dc = -U_k^T r`` and the Hessian is the identity:
    the QP stays well conditioned.  If the limits make the equalities
    infeasible, they are relaxed by slacks with a large penalty (the step then
    meets the limits and the conditions as far as the limits allow).
    """

    # singular directions kept: the finite differences are accurate to ~1e-5
    _RCOND = 1e-6
    # penalty on the slacks of the relaxed step (relative to |dc|^2 in N^2 m^2, conditions normalised)
    _SLACK_WEIGHT = 1e6

    def __init__(self, S: np.ndarray, basis: np.ndarray, t: np.ndarray, tau0: np.ndarray,
                 torque_limit: np.ndarray, rate_limit: "np.ndarray | None") -> None:
        nu = tau0.shape[1]
        m = basis.shape[1]
        D = np.diff(np.eye(t.size), axis=0) / np.diff(t)[:, None]          # knot values -> rates
        blocks, lo, hi = [], [], []
        for j in range(nu):
            Bj = np.kron(np.eye(nu)[j], basis)                              # c -> correction of joint j
            blocks.append(Bj)
            lo.append(-torque_limit[j] - tau0[:, j])
            hi.append(torque_limit[j] - tau0[:, j])
            if rate_limit is not None:
                blocks.append(D @ Bj)
                lo.append(-rate_limit[j] - D @ tau0[:, j])
                hi.append(rate_limit[j] - D @ tau0[:, j])
        self.A = np.vstack(blocks)
        self.lo, self.hi = np.concatenate(lo), np.concatenate(hi)
        U, sv, _ = np.linalg.svd(S, full_matrices=False)
        self.U = U[:, sv > self._RCOND * sv[0]]
        self.E = self.U.T @ S
        self.n, k = nu * m, self.U.shape[1]
        opts = {"print_iter": False, "print_header": False, "print_info": False, "error_on_fail": False}
        self.A_exact = np.vstack([self.E, self.A])
        self.exact = ca.conic("refine_step", "qrqp", {"h": ca.DM.eye(self.n).sparsity(),
                                                      "a": ca.DM(self.A_exact).sparsity()}, opts)
        # relaxed: variables (dc, slack), E dc + slack = target
        self.A_relaxed = np.block([[self.E, np.eye(k)], [self.A, np.zeros((self.A.shape[0], k))]])
        self.H_relaxed = np.diag(np.concatenate([np.ones(self.n), np.full(k, self._SLACK_WEIGHT)]))
        self.relaxed = ca.conic("refine_step_relaxed", "qrqp", {"h": ca.DM(self.H_relaxed).sparsity(),
                                                                "a": ca.DM(self.A_relaxed).sparsity()}, opts)

    def __call__(self, c: np.ndarray, r: np.ndarray) -> np.ndarray:
        Ac = self.A @ c
        lo = np.minimum(self.lo - Ac, 0.0)           # never demand more than the current iterate meets
        hi = np.maximum(self.hi - Ac, 0.0)
        target = -self.U.T @ r
        out = self.exact(h=np.eye(self.n), g=np.zeros(self.n), a=self.A_exact,
                         lba=np.concatenate([target, lo]), uba=np.concatenate([target, hi]),
                         lbx=np.full(self.n, -np.inf), ubx=np.full(self.n, np.inf))
        dc = np.asarray(out["x"]).ravel()
        if self.exact.stats().get("success", False) and np.all(np.isfinite(dc)):
            return c + dc
        scale = max(float(np.max(np.abs(target))), 1e-300)   # conditions normalised for the penalty
        k = target.size
        A = self.A_relaxed.copy()
        A[:k, self.n:] *= scale
        out = self.relaxed(h=self.H_relaxed, g=np.zeros(self.n + k), a=A,
                           lba=np.concatenate([target, lo]), uba=np.concatenate([target, hi]),
                           lbx=np.full(self.n + k, -np.inf), ubx=np.full(self.n + k, np.inf))
        dc = np.asarray(out["x"]).ravel()[: self.n]
        if not (self.relaxed.stats().get("success", False) and np.all(np.isfinite(dc))):
            dc = np.zeros(self.n)                  # no step: the caller stops
        return c + dc


class _Target:
    """One full model whose terminal state must be at rest, with its cheap model for sensitivities."""

    def __init__(self, model: fm.FlexibleManipulator, jacobian_model: fm.FlexibleManipulator,
                 start: np.ndarray, goal: np.ndarray, n_modes: int, rigid: bool) -> None:
        self.model, self.jacobian_model = model, jacobian_model
        reach = sum(l.hub_radius + l.length for l in model.params.links)
        self.cond = _TerminalConditions(model, goal, n_modes, reach, rigid)
        self.x0 = fm.static_equilibrium(model, start).x
        self.x0_cheap = fm.static_equilibrium(jacobian_model, start).x

    def residual(self, t: np.ndarray, tau: np.ndarray, rtol: float, atol: float) -> tuple[np.ndarray, Any]:
        xT, sim = _terminal_state(self.model, self.x0, t, tau, rtol, atol)
        return (self.cond(xT) if np.all(np.isfinite(xT)) else None), sim

    def sensitivities(self, x_first_full: np.ndarray, t: np.ndarray, first: int, torque: Any, c0: np.ndarray,
                      step: float, tail_columns: np.ndarray) -> np.ndarray:
        """Forward differences about ``c0`` on the cheap model.

        Columns in ``tail_columns`` (the knot hats) act from knot ``first`` on: they are simulated
        over the tail only, from the full model's state there; the others (smooth corrections over the
        whole move) from the cheap model's own start.
        """
        jm = self.jacobian_model
        project, expand = getattr(jm, "project", None), getattr(jm, "expand", None)
        x_first = project(x_first_full) if project is not None else x_first_full

        def residual(c: np.ndarray, tail: bool) -> np.ndarray:
            if tail:
                xT, _ = _terminal_state(jm, x_first, t[first:], torque(c)[first:], _FD_RTOL, 1e-2 * _FD_RTOL)
            else:
                xT, _ = _terminal_state(jm, self.x0_cheap, t, torque(c), _FD_RTOL, 1e-2 * _FD_RTOL)
            return self.cond(expand(xT) if expand is not None else xT)

        n_par = c0.size
        r_tail = residual(c0, True)
        r_all = residual(c0, False) if not np.all(tail_columns) else None
        S = np.empty((r_tail.size, n_par))
        for j in range(n_par):
            e = c0.copy()
            e[j] += step
            S[:, j] = ((residual(e, True) - r_tail) if tail_columns[j] else (residual(e, False) - r_all)) / step
        return S


def _cheap_model(model: fm.FlexibleManipulator, n_modes: int, goal: np.ndarray) -> fm.FlexibleManipulator:
    # the modes whose terminal amplitudes are conditions, as the full model has them at the goal
    # (the corrections act near the end of the move, close to the goal configuration)
    return fm.reduce_model(model, n_modes=min(int(n_modes), model.nq - model.nu), at=[goal])


#: what refine reads of a problem (a RestToRest, or the smooth method's design)
_PROBLEM_ATTRIBUTES = ("model", "start", "goal", "duration", "torque_limit", "torque_rate_limit", "free_time")


def refine(problem: Any, solution: OCPSolution, *, n_modes: int = 4, n_basis: int = 12,
           iterations: int = 6, tol: float = 1e-8, jacobian_model: Any = None, rtol: float = 1e-9,
           atol: float = 1e-11, also: Any = None, n_smooth: int = 0) -> OCPSolution:
    """Correct a solution's torque so that the *full* model ends at rest at the goal.

    Parameters
    ----------
    problem : RestToRest
        The problem ``solution`` solves; its ``model`` is the full model.
    solution : OCPSolution
        The starting torque (from :meth:`RestToRest.solve`, any method).
    n_modes : int
        Flexible modes of the full model (free shafts, at the goal) whose
        terminal amplitudes are driven to zero (>= 1; at most the model's
        number of flexible modes are used).  Take the modes that
        carry the residual: each higher mode asks for larger, faster torque
        corrections (measured on a one-link arm, last 6 knots corrected:
        1 mode 0.2 N m, 2 modes 6 N m; all 19 knots: 2 modes 0.8 N m).
    n_basis : int
        Knots per joint, counted back from the end, whose torque is
        corrected (>= 1; at most the interior knots); the conditions can all be met when ``n_basis * N``
        is at least their number (``2 n_modes + 2 N``, plus ``2 n_modes`` per
        model in ``also``).  More knots give smaller corrections.
    iterations : int
        Full-model simulations allowed (>= 1): one per Gauss–Newton step, one
        per halving of a step that made the residual grow, one to measure the
        best point again when it was measured at a looser tolerance than a
        later run, and one to confirm convergence at ``rtol``.
    tol : float
        Stop when every modal tip amplitude is below this [m] (> 0) and the
        shaft-angle rows are below it too (they are scaled by the arm's reach).
    jacobian_model : FlexibleManipulator, optional
        Model whose finite differences give the sensitivities: a
        :class:`flexmanip.ReducedManipulator` of ``model`` or a model with
        the same states.  Default: ``flexmanip.reduce_model(model, n_modes,
        at=[goal])``, whose lowest ``n_modes`` modes are the full model's at
        the goal.
    rtol, atol : float
        Tolerances of the full-model simulations (the early ones, while the
        residual is large, run looser, down to rtol 1e-6).
    also : sequence of FlexibleManipulator, optional
        Further full models (e.g. other payload masses) whose terminal
        *vibration* must vanish too with the same torque (robust
        correction).  Their shaft angles are not constrained: one open-loop
        torque cannot bring arms of different inertia to the same angle.

    n_smooth : int
        Sine functions ``sin(i pi t / T)``, ``i = 1..n_smooth``, per joint
        added to the correction (>= 0): slow corrections of the rigid motion
        (an end-angle error or drift) that hardly excite the vibration, for
        starting torques that miss the goal (e.g. an input-shaped move).

    Returns
    -------
    OCPSolution
        A copy of ``solution`` with the corrected ``torque``, ``x`` the full
        model's states at the knots, ``solver`` ``"<solver>+refine"``, the
        refinement's time added to ``wall_time``, ``status`` ``"Refined"``
        when the tolerance was met (else ``"Refine_Not_Converged"``, the best
        iterate kept; ``"Refine_Failed"`` when the first full-model
        simulation failed: then ``torque`` is the original and ``x`` the
        optimiser model's states), and ``torque_limit`` / ``torque_rate_limit``
        in ``violated`` if the torque exceeds a limit by more than 1e-6
        relative.  ``message`` names a failed simulation's reason.
        ``refine_history`` lists the largest modal tip amplitude (or shaft
        row) per full-model simulation [m], over all models.
    """
    missing = [a for a in _PROBLEM_ATTRIBUTES if not hasattr(problem, a)]
    if missing or not isinstance(getattr(problem, "model", None), fm.FlexibleManipulator):
        raise TypeError(f"problem must be an ocp.RestToRest (or have its attributes {', '.join(_PROBLEM_ATTRIBUTES)}"
                        f" with a FlexibleManipulator model), got {type(problem).__name__}")
    if not isinstance(solution, OCPSolution):
        raise TypeError(f"solution must be an ocp.OCPSolution, got {type(solution).__name__}")
    for name, v, lo in (("n_modes", n_modes, 1), ("n_basis", n_basis, 1), ("iterations", iterations, 1),
                        ("n_smooth", n_smooth, 0)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}")
    for name, v in (("tol", tol), ("rtol", rtol), ("atol", atol)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.floating)) or not (v > 0 and math.isfinite(v)):
            raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    tq = np.asarray(solution.torque, dtype=float)
    if tq.ndim != 2 or tq.shape[1] != problem.model.nu or not np.all(np.isfinite(tq)):
        raise ValueError(f"solution.torque must be finite, one column per joint ({problem.model.nu}), "
                         f"got shape {tq.shape}")
    if problem.free_time:
        raise ValueError("refine needs a fixed-time problem (free_time=False)")
    model = problem.model
    others = [] if also is None else list(also)
    if not all(isinstance(m, fm.FlexibleManipulator) and m.nu == model.nu for m in others):
        raise TypeError("also must be a sequence of FlexibleManipulator with the model's number of joints")
    start_time = time.perf_counter()
    if jacobian_model is None:
        jacobian_model = _cheap_model(model, n_modes, problem.goal)
    elif not isinstance(jacobian_model, fm.FlexibleManipulator) or jacobian_model.nu != model.nu:
        raise TypeError("jacobian_model must be a FlexibleManipulator with the model's number of joints")
    if jacobian_model.full_model.nx != model.nx:
        raise ValueError("jacobian_model must be a reduction of the model (flexmanip.reduce_model) "
                         "or have the model's states")
    for m in others:
        if m.nq == m.nu:
            raise ValueError("also: every extra model needs flexible coordinates (a rigid arm has no vibration)")
    targets = [_Target(model, jacobian_model, problem.start, problem.goal, int(n_modes), rigid=True)]
    targets += [_Target(m, _cheap_model(m, n_modes, problem.goal), problem.start, problem.goal, int(n_modes),
                        rigid=False) for m in others]

    t = np.asarray(solution.t, dtype=float)
    tau0 = tq
    nu = model.nu
    # hat functions at the last n_basis interior knots (see the module docstring), then n_smooth
    # sines over the whole move (slow corrections of the rigid motion that hardly excite vibration)
    n_knots = t.size
    K = min(int(n_basis), n_knots - 2)
    knots = np.arange(n_knots - 1 - K, n_knots - 1)
    hats = np.zeros((n_knots, K))
    hats[knots, range(K)] = 1.0
    T = float(t[-1] - t[0])
    sines = np.column_stack([np.sin(i * math.pi * (t - t[0]) / T) for i in range(1, int(n_smooth) + 1)]) \
        if n_smooth else np.zeros((n_knots, 0))
    basis = np.hstack([hats, sines])
    tail_columns = np.tile(np.r_[np.ones(K, bool), np.zeros(int(n_smooth), bool)], nu)
    n_par = basis.shape[1] * nu
    first = knots[0] - 1                      # the knot hats act from this knot on

    def torque(c: np.ndarray) -> np.ndarray:
        return tau0 + basis @ c.reshape(nu, -1).T

    fd_step = 1e-3 * float(np.max(np.abs(tau0), initial=1.0))     # 1e-3 of the peak torque, >= 1e-3 N m

    def linearise(c0: np.ndarray, runs: list) -> "_StepQP":
        S = np.vstack([tg.sensitivities(np.asarray(run[1].x)[first], t, first, torque, c0, fd_step, tail_columns)
                       for tg, run in zip(targets, runs)])
        return _StepQP(S, basis, t, tau0, problem.torque_limit, problem.torque_rate_limit)

    c = np.zeros(n_par)
    step_qp, fresh = None, False
    history: list[float] = []
    best = (math.inf, c.copy(), None, None)         # (size, c, runs, residual)
    confirmed = False
    failure = ""
    loose = max(float(rtol), _LOOSE_RTOL)
    rtol_k = loose
    best_rtol, remeasure = loose, False        # tolerance the best point was measured at
    for _ in range(int(iterations)):
        runs = [tg.residual(t, torque(c), rtol_k, atol * rtol_k / rtol) for tg in targets]
        failed = [run[1] for run in runs if run[0] is None]
        if failed:
            failure = f"; a full-model simulation failed: {failed[0].message}"
            if best[2] is None:
                break                      # nothing to go back to
            c = best[1] + 0.5 * (c - best[1])
            continue
        r = np.concatenate([ri for ri, _ in runs])
        amp = max(tg.cond.size(ri) for tg, (ri, _) in zip(targets, runs))
        history.append(amp)
        if amp <= tol:
            if amp <= best[0] or rtol_k <= rtol:
                best = (amp, c.copy(), runs, r)
            if rtol_k <= rtol:
                confirmed = True
                break
            rtol_k = float(rtol)           # met on a loose run: confirm at the final tolerance
            continue
        # while the residual is large a loose simulation measures it well enough (measured on the
        # paper arm: rtol 1e-6 errs by 3e-8 m of reach-scaled shaft angle, 3e-10 m in the modes)
        run_rtol, rtol_k = rtol_k, float(np.clip(1e-2 * amp, rtol, loose))
        if remeasure:
            # the best point again, at the tolerance its residual needs: step from that measurement
            best, best_rtol, remeasure = (amp, c.copy(), runs, r), run_rtol, False
            c_new = step_qp(c, r)
        elif amp < best[0]:
            best, best_rtol, fresh = (amp, c.copy(), runs, r), run_rtol, False
            if step_qp is None:
                step_qp, fresh = linearise(c, runs), True
            c_new = step_qp(c, r)
        elif best_rtol > 1.5 * run_rtol:
            # the best point's residual was measured at a looser tolerance than this run: its error
            # may be as large as the residual itself (measured: 1.5e-8 m at rtol 2.8e-9 read 3.5e-8 m
            # at 1e-9 on a 401-knot move), so it is not comparable, and its step aimed at that error
            c_new, remeasure = best[1].copy(), True
            rtol_k = run_rtol
        elif not fresh:
            # the step failed with sensitivities from another point: linearise again at the best one
            step_qp, fresh = linearise(best[1], best[2]), True
            c_new = step_qp(best[1], best[3])
        else:
            # failed with fresh sensitivities too: back off towards the best point
            c_new = best[1] + 0.5 * (c - best[1])
        if not remeasure and np.allclose(c_new, best[1], rtol=0.0, atol=1e-12 * fd_step):
            failure = "; no further step within the torque limits"
            break
        c = c_new
    amp, c, runs, _ = best
    sim = runs[0][1] if runs is not None else None
    tau = torque(c)
    # the limits with the optimiser's own slack (IPOPT relaxes bounds by ~1e-8 relative)
    violated = [v for v in solution.violated if v not in ("torque_limit", "torque_rate_limit")]
    if np.any(np.abs(tau) > problem.torque_limit * (1 + 1e-6)):
        violated.append("torque_limit")
    if problem.torque_rate_limit is not None:
        rate = np.diff(tau, axis=0) / np.diff(t)[:, None]
        if np.any(np.abs(rate) > problem.torque_rate_limit * (1 + 1e-6)):
            violated.append("torque_rate_limit")
    ok = confirmed
    status = "Refined" if ok else ("Refine_Failed" if sim is None else "Refine_Not_Converged")
    wall = time.perf_counter() - start_time
    x_knots = np.asarray(sim.x) if sim is not None else solution.x
    before = f"{history[0]:.3e} m" if history else "not measured"
    message = (f"{solution.solver}+refine: {status}; largest terminal residual row (modal tip amplitude, or "
               f"reach x shaft error) {amp:.3e} m after {len(history)} full-model simulation(s) ({before} "
               f"before), refine {wall:.3g} s" + failure
               + (f"; violated: {', '.join(violated)}" if violated else ""))
    # refine's own test on the full model replaces the solution's check (which was of the old torque)
    base_ok = solution.optimizer_success if solution.optimizer_status else solution.success
    return replace(solution, torque_rate=None, success=bool(ok and base_ok and not violated), status=status,
                   residual=float("nan"), rest_tolerance=float("nan"), check=None, residual_history=[],
                   corrections=0,
                   message=message, torque=tau, x=x_knots, wall_time=solution.wall_time + wall,
                   solver=f"{solution.solver}+refine", violated=violated, w=None, lam_g=None, lam_x=None,
                   refine_history=history, refine_time=wall)
