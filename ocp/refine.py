"""Terminal correction of a rest-to-rest torque on the full model.

The optimiser integrates a reduced model on a finite collocation grid, so its
"rest at the goal" holds for that model and that discretisation only.  What
is left on the full model is small and, to first order, linear in a torque
correction.  :func:`refine` removes it by Gauss–Newton shooting on the full
model:

* the correction moves the torque at the last ``n_basis`` interior knots (hat
  functions), so the torque stays piecewise linear on the same grid and still
  starts and ends at the static torques.  A correction near the end of the
  move acts on the terminal vibration directly; a slow correction spread over
  the move (sines were tried first) needs torques whose effect on the rigid
  motion is ~1e4 times larger than on the vibration and cancels only to first
  order, so the Gauss–Newton iteration diverged;
* the conditions are the full model's terminal state measured in its own
  free-shaft modes at the goal: modal displacement and velocity (over the
  frequency) of the lowest ``n_modes`` flexible modes, weighted by their
  largest tip deflection, so every row is a tip amplitude in metres; plus
  the rigid-body part of the shaft angles and rates, times the arm's reach
  (end-effector error and drift);
* each iteration simulates the full model once (CVODES, tight tolerances) for
  the residual; the sensitivities come once from forward differences of a
  cheap model over the tail of the move (by default
  ``reduce_model(model, n_modes, at=[goal])``, whose lowest modes are the
  full model's at the goal), started from the full model's state; the step is
  the minimum-norm one that meets the linearised conditions within the torque
  and torque-rate limits (a small QP, CasADi's qrqp).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace
from typing import Any

import numpy as np

import flexmanip as fm

from .problem import RestToRest
from .solution import OCPSolution

__all__ = ["refine"]

# tolerance of the finite-difference runs of the cheap model: with steps of 1e-3 of the peak torque
# the differences are accurate to ~1e-5, ample for an iteration that the full model corrects
_FD_RTOL = 1e-9
# loosest tolerance of the full-model runs while the residual is large
_LOOSE_RTOL = 1e-6


class _TerminalConditions:
    """Residual rows of a terminal full-model state: modal amplitudes [m] and shaft errors."""

    def __init__(self, model: fm.FlexibleManipulator, goal: np.ndarray, n_modes: int, reach: float) -> None:
        eq = fm.static_equilibrium(model, goal)
        modal = fm.modal_analysis(model, eq.x, eq.u, n_modes=n_modes)
        self.xg = eq.x
        self.nq = model.nq
        self.theta = list(model.theta_indices)
        self.goal = np.asarray(goal, dtype=float)
        M = np.asarray(model.mass_matrix(eq.x[: model.nq]))
        Phi = modal.modes                                  # (nq, K), mass-normalised
        self.frequencies = modal.frequencies
        # tip deflection of every link per unit modal coordinate: the row weights
        import casadi as ca
        s = model.symbols()
        Jtip = np.asarray(ca.Function("jtip", [s["x"]], [ca.jacobian(model.tip_deflection(s["x"]), s["q"])])(eq.x))
        self.weight = np.abs(Jtip @ Phi).max(axis=0)        # (K,) m per unit modal coordinate
        self.project = (Phi.T @ M)                          # modal coordinates of q - q_g and of qdot
        # rigid-body part: the shaft-angle directions (strain free, M-orthogonal to the flexible
        # modes); its coordinates are the mass-weighted mean shaft motion, free of the vibration
        R = np.zeros((model.nq, len(self.theta)))
        R[self.theta, range(len(self.theta))] = 1.0
        self.project_rigid = np.linalg.solve(R.T @ M @ R, R.T @ M)
        self.reach = reach
        self.n_modes = Phi.shape[1]

    def __call__(self, x: np.ndarray) -> np.ndarray:
        q, qd = x[: self.nq], x[self.nq:]
        xi = self.project @ (q - self.xg[: self.nq])  # noqa: E501
        xid = self.project @ qd / self.frequencies
        dq = q - self.xg[: self.nq]
        return np.concatenate([self.weight * xi, self.weight * xid,
                               self.reach * (self.project_rigid @ dq), self.reach * (self.project_rigid @ qd)])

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
    the QP stays well conditioned.  If the limits make it infeasible, the
    unconstrained minimum-norm step is taken (the limits are then reported).
    """

    def __init__(self, S: np.ndarray, basis: np.ndarray, t: np.ndarray, tau0: np.ndarray,
                 torque_limit: np.ndarray, rate_limit: "np.ndarray | None") -> None:
        import casadi as ca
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
        self.U = U[:, sv > 1e-9 * sv[0]]
        self.E = self.U.T @ S
        self.S = S
        self.n = nu * m
        A_all = np.vstack([self.E, self.A])
        self.solver = ca.conic("refine_step", "qrqp", {"h": ca.DM.eye(self.n).sparsity(),
                                                      "a": ca.DM(A_all).sparsity()},
                               {"print_iter": False, "print_header": False, "print_info": False,
                                "error_on_fail": False})
        self.A_all = A_all

    def __call__(self, c: np.ndarray, r: np.ndarray) -> np.ndarray:
        Ac = self.A @ c
        lo = np.minimum(self.lo - Ac, 0.0)           # never demand more than the current iterate meets
        hi = np.maximum(self.hi - Ac, 0.0)
        target = -self.U.T @ r
        out = self.solver(h=np.eye(self.n), g=np.zeros(self.n), a=self.A_all,
                          lba=np.concatenate([target, lo]), uba=np.concatenate([target, hi]),
                          lbx=np.full(self.n, -np.inf), ubx=np.full(self.n, np.inf))
        dc = np.asarray(out["x"]).ravel()
        if not (self.solver.stats().get("success", False) and np.all(np.isfinite(dc))):
            # the limits leave no exact step: the least-squares one, shortened to stay within them
            dc = np.linalg.lstsq(self.E, target, rcond=None)[0]
            Ad = self.A @ dc
            with np.errstate(divide="ignore", invalid="ignore"):
                room = np.where(Ad > 0, hi / Ad, np.where(Ad < 0, lo / Ad, np.inf))
            dc = dc * float(np.clip(np.min(room, initial=1.0), 0.0, 1.0))
        return c + dc


def refine(problem: RestToRest, solution: OCPSolution, *, n_modes: int = 4, n_basis: int = 12,
           iterations: int = 6, tol: float = 1e-8, jacobian_model: Any = None, rtol: float = 1e-9,
           atol: float = 1e-11) -> OCPSolution:
    """Correct a solution's torque so that the *full* model ends at rest at the goal.

    Parameters
    ----------
    problem : RestToRest
        The problem ``solution`` solves; its ``model`` is the full model.
    solution : OCPSolution
        The starting torque (from :meth:`RestToRest.solve`).
    n_modes : int
        Flexible modes of the full model (free shafts, at the goal) whose
        terminal amplitudes are driven to zero (>= 1).  Take the modes that
        carry the residual: each higher mode asks for larger, faster torque
        corrections (measured on a one-link arm: 1 mode 0.3 N m, 2 modes
        6 N m).
    n_basis : int
        Knots per joint, counted back from the end, whose torque is
        corrected (>= 1); with ``n_basis * N >= 2 * n_modes + 2 N`` all the
        conditions can be met.
    iterations : int
        Full-model simulations allowed (>= 1): one per Gauss–Newton step, and
        one per halving of a step that made the residual grow.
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
        Tolerances of the full-model simulations.

    Returns
    -------
    OCPSolution
        A copy of ``solution`` with the corrected ``torque``, ``x`` the full
        model's states at the knots, ``solver`` ``"<solver>+refine"``, the
        refinement's time added to ``wall_time``, ``status`` ``"Refined"``
        when the tolerance was met (else ``"Refine_Not_Converged"``, the best
        iterate kept), and ``torque_limit`` / ``torque_rate_limit`` in
        ``violated`` if the correction pushed the torque past a limit.
        ``refine_history`` lists the largest modal tip amplitude per
        full-model simulation [m].
    """
    if not isinstance(problem, RestToRest):
        raise TypeError(f"problem must be an ocp.RestToRest, got {type(problem).__name__}")
    if not isinstance(solution, OCPSolution):
        raise TypeError(f"solution must be an ocp.OCPSolution, got {type(solution).__name__}")
    for name, v, lo in (("n_modes", n_modes, 1), ("n_basis", n_basis, 1), ("iterations", iterations, 1)):
        if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
            raise ValueError(f"{name} must be an integer >= {lo}, got {v!r}")
    if not (isinstance(tol, (int, float)) and tol > 0 and math.isfinite(tol)):
        raise ValueError(f"tol must be a finite number > 0 [m], got {tol!r}")
    if problem.free_time:
        raise ValueError("refine needs a fixed-time problem (free_time=False)")
    model = problem.model
    start_time = time.perf_counter()
    if jacobian_model is None:
        # the modes whose terminal amplitudes are conditions, as the full model has them at the goal
        # (the corrections act near the end of the move, close to the goal configuration)
        jacobian_model = fm.reduce_model(model, n_modes=min(int(n_modes), model.nq - model.nu),
                                         at=[problem.goal])
    elif not isinstance(jacobian_model, fm.FlexibleManipulator) or jacobian_model.nu != model.nu:
        raise TypeError("jacobian_model must be a FlexibleManipulator with the model's number of joints")
    if not hasattr(jacobian_model, "project") and jacobian_model.nx != model.nx:
        raise ValueError("jacobian_model must be a reduction of the model (flexmanip.reduce_model) "
                         "or have the model's states")

    t = np.asarray(solution.t, dtype=float)
    tau0 = np.asarray(solution.torque, dtype=float)
    nu = model.nu
    reach = sum(l.hub_radius + l.length for l in model.params.links)
    cond = _TerminalConditions(model, problem.goal, int(n_modes), reach)
    # hat functions at the last n_basis interior knots: a correction near the end of the move acts
    # on the terminal vibration directly and hardly moves the rigid body (a slow, global correction
    # needs torques whose rigid-body effect is ~1e4 times larger and cancels only to first order)
    n_knots = t.size
    K = min(int(n_basis), n_knots - 2)
    knots = np.arange(n_knots - 1 - K, n_knots - 1)
    basis = np.zeros((n_knots, K))
    basis[knots, range(K)] = 1.0
    n_par = K * nu
    first = knots[0] - 1                      # the corrections act from this knot on
    t_tail = t[first:]

    def torque(c: np.ndarray) -> np.ndarray:
        return tau0 + basis @ c.reshape(nu, -1).T

    def sensitivities(x_first_full: np.ndarray) -> "_StepQP":
        """Forward differences on the cheap model over the tail of the move, from the full state."""
        project = getattr(jacobian_model, "project", None)
        expand = getattr(jacobian_model, "expand", None)
        x_first = project(x_first_full) if project is not None else x_first_full

        def residual(c: np.ndarray) -> np.ndarray:
            xT, _ = _terminal_state(jacobian_model, x_first, t_tail, torque(c)[first:], _FD_RTOL, 1e-2 * _FD_RTOL)
            return cond(expand(xT) if expand is not None else xT)

        step = 1e-3 * float(np.max(np.abs(tau0), initial=1.0))
        r_base = residual(np.zeros(n_par))
        S = np.empty((r_base.size, n_par))
        for j in range(n_par):
            e = np.zeros(n_par)
            e[j] = step
            S[:, j] = (residual(e) - r_base) / step
        return _StepQP(S, basis, t, tau0, problem.torque_limit, problem.torque_rate_limit)

    x0_full = fm.static_equilibrium(model, problem.start).x
    c = np.zeros(n_par)
    step_qp = None
    history: list[float] = []
    best = (math.inf, c.copy(), None, None)
    rtol_k = max(float(rtol), _LOOSE_RTOL)
    for _ in range(int(iterations)):
        xT, sim = _terminal_state(model, x0_full, t, torque(c), rtol_k, atol * rtol_k / rtol)
        if not np.all(np.isfinite(xT)):
            break
        r = cond(xT)
        amp = max(cond.amplitude(r), float(np.max(np.abs(r[2 * cond.n_modes:]), initial=0.0)))
        history.append(amp)
        if amp <= tol and rtol_k <= rtol:
            best = (amp, c.copy(), sim, r)
            break
        # while the residual is large a loose simulation measures it well enough (measured on the
        # paper arm: rtol 1e-6 errs by 3e-8 m of reach-scaled shaft angle, 3e-10 m in the modes)
        rtol_next = float(np.clip(1e-2 * amp, rtol, _LOOSE_RTOL))
        if amp <= tol:                     # converged on a loose run: confirm at the final tolerance
            rtol_k = float(rtol)
            continue
        rtol_k = rtol_next
        if amp >= best[0]:
            # the full model disagrees with the cheap model's prediction: back off towards the best
            c = best[1] + 0.5 * (c - best[1])
            continue
        best = (amp, c.copy(), sim, r)
        if step_qp is None:
            step_qp = sensitivities(np.asarray(sim.x)[first])
        c = step_qp(c, r)
    amp, c, sim, _ = best
    tau = torque(c)
    violated = [v for v in solution.violated if v not in ("torque_limit", "torque_rate_limit")]
    if np.any(np.abs(tau) > problem.torque_limit * (1 + 1e-9)):
        violated.append("torque_limit")
    if problem.torque_rate_limit is not None:
        rate = np.diff(tau, axis=0) / np.diff(t)[:, None]
        if np.any(np.abs(rate) > problem.torque_rate_limit * (1 + 1e-9)):
            violated.append("torque_rate_limit")
    ok = amp <= tol
    status = "Refined" if ok else "Refine_Not_Converged"
    wall = time.perf_counter() - start_time
    x_knots = np.asarray(sim.x) if sim is not None else solution.x
    message = (f"{solution.solver}+refine: largest terminal modal tip amplitude {amp:.3e} m after "
               f"{len(history)} full-model simulation(s) ({history[0] if history else math.nan:.3e} m before), "
               f"refine {wall:.3g} s" + (f"; violated: {', '.join(violated)}" if violated else ""))
    out = replace(solution, success=bool(ok and solution.success and not violated), status=status,
                  message=message, torque=tau, x=x_knots, wall_time=solution.wall_time + wall,
                  solver=f"{solution.solver}+refine", violated=violated, w=None, lam_g=None, lam_x=None,
                  refine_history=history, refine_time=wall)
    return out
