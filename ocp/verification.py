"""Is the full model at rest at the goal?  The check behind a solution's ``success``.

A move is judged on the full model (design notes §6).  :func:`check_move`
simulates the full model under the move's torque, from rest at the start, to
the end of the move, and measures its terminal state at the goal in the full
model's own free-shaft modes there:

* each flexible mode ``k`` vibrates on with amplitude
  ``a_k = sqrt(xi_k^2 + (xi_dot_k / omega_k)^2)`` (``xi = Phi^T M dq`` with
  mass-normalised modes), so the tip deflection of link ``i`` in the settle
  window stays within ``sum_k |J_tip,i phi_k| a_k`` of its static value (the
  linearised free vibration; exact for small residuals);
* the end effector stays within ``sum_k |J_ee phi_k| a_k`` plus the
  shaft-angle error's and one second of the shaft-rate drift's effect, and of
  the drift that a held torque other than the goal's holding torque starts
  (``1/2 |J_ee theta_dd| (1 s)^2``).

``residual`` is the larger of the two bounds [m].  This needs one simulation of
the move only, not of a settle window, and it bounds what
:func:`ocp.residual_vibration` measures in a settle window of up to a second.

The simulation: Radau IIA(5) compiled to C (``integrator="radau"``,
:mod:`flexmanip.structural`) at rtol 1e-10, CVODES at rtol 1e-8 where Radau
cannot run.  Measured on the reference problem's default move (its last
correction, residual 5.1776e-8 m by CVODES at rtol 1e-10; in brackets the
first, uncorrected move, 1.9294e-4 m), ``atol = rtol / 100``, 401 output
points and the solution's nodes (as :meth:`ocp.RestToRest.check`), one run of
three interleaved repeats at load 1.95 on 2 cores
(``benchmarks/check_integrators.py``; in an earlier run at load 0.4 the
times were about a third less: CVODES 1e-8 0.38 s, Radau 1e-10 0.12 s):

================  =========  =====  ===================  ===============
integrator, rtol  time [s]   steps  residual error [m]   time / CVODES
================  =========  =====  ===================  ===============
CVODES 1e-7       0.26-0.28  13711  4.1e-10 (8.1e-11)    0.63
CVODES 1e-8       0.40-0.47  21842  1.3e-10 (8.3e-13)    1
CVODES 1e-9       0.71-0.77  38582  1.4e-11 (7.0e-13)    1.82
Radau 1e-8        0.04       1387   1.9e-9 (1.7e-9)      0.10
Radau 1e-9        0.08       3722   7.2e-10 (1.4e-10)    0.19
Radau 1e-10       0.15-0.16  8858   4.3e-11 (4.2e-12)    0.37
================  =========  =====  ===================  ===============

On 14 moves of seven problems (the reference problem, the same in 0.8 s,
``(0, 0) -> (pi/4, -pi/4)``, hanging to horizontal under gravity, a binding
tip bound, the one-link test arm level and hanging; the first and the
third-corrected move of each; with their nodes as output times) Radau at
1e-10 was within 5.1e-11 m of CVODES at 1e-10 (peak tip deflections within
2.7e-11 m), CVODES at 1e-8 within 2.9e-10 m (3.0e-9 m without the nodes).
On the one-link arm's refined smooth move (``SmoothTrajectory``, 0 -> 1 rad
in 0.5 s; residual 1.0808e-8 m, mostly the shaft-drift term; 401 points only)
Radau at 1e-10 agrees with CVODES at 1e-12 to 4e-12 m, while CVODES at 1e-10
is 4.3e-10 m off and at 1e-8 1.0e-8 m.  CVODES's BDF step is bounded by the highest
(undamped) finite-element mode, Radau's by the accuracy asked for; at 1e-10
its steps (~1e-4 s) still resolve the paper arm's highest mode (9.7e3 rad/s),
whose numerical damping (:func:`flexmanip.structural.amplification`) then
stays small, and that mode carries no measurable tip motion anyway.  The
first use of Radau on a model compiles it (2.1 s on the paper arm at load
0.6, once; cached on disk like :mod:`flexmanip.codegen`).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

import flexmanip as fm

__all__ = ["FullModelCheck", "RestMeasure", "check_move"]

#: integrator of the check and its tolerances: Radau IIA(5) in C at rtol 1e-10 reads the paper arm's default
#: move (residual 5.18e-8 m, CVODES reference at rtol 1e-10) to 4e-11 m in 0.37 of CVODES-1e-8's time
#: (0.12 s at load 0.4), and the uncorrected move (1.93e-4 m) to 4e-12 m; at 1e-9 it is 7e-10 m off
#: (module docstring)
CHECK_INTEGRATOR = "radau"
CHECK_RTOL = 1e-10
CHECK_ATOL = 1e-12

#: CVODES tolerances where Radau cannot run (no C compiler, compilation switched off) or fails.  Measured
#: (an earlier run) on the paper arm's default move (residual 5.18e-8 m at rtol 1e-10): rtol 1e-7 reads it
#: to 3e-10 m in 0.38 s, 1e-8 to 1e-10 m in 0.58 s, 1e-9 to 1e-11 m in 1.07 s; rtol 1e-6 is both slower
#: (stability-limited steps) and wrong (2.1e-7 m).  The shaft-drift term needs 1e-8: on the one-link arm's
#: smooth move rtol 1e-7 read a drift of 6.7e-7 rad/s (3.7e-7 m in a second) that a settle-window
#: simulation at 1e-9 does not show (3e-9 m)
CVODES_RTOL = 1e-8
CVODES_ATOL = 1e-10


class RestMeasure:
    """Residual bounds of full-model states at rest at ``goal`` (see the module docstring).

    Parameters
    ----------
    model : FlexibleManipulator
        The full model.
    goal : array_like (N,)
        Goal shaft angles [rad].
    """

    def __init__(self, model: fm.FlexibleManipulator, goal: Any) -> None:
        eq = fm.static_equilibrium(model, goal)
        self.model, self.x_goal, self.u_goal, self.nq = model, eq.x, eq.u, model.nq
        s = model.symbols()
        J = ca.Function("J", [s["x"]], [ca.jacobian(model.tip_deflection(s["x"]), s["q"]),
                                        ca.jacobian(model.end_effector(s["x"]), s["q"])])
        J_tip, J_ee = (np.asarray(v) for v in J(eq.x))
        M = np.asarray(model.mass_matrix(eq.x[: model.nq]))
        self.theta = list(model.theta_indices)
        if model.nq > model.nu:
            with warnings.catch_warnings():
                # under gravity the held, free-shaft arm can be neutrally or weakly unstable in its rigid
                # motion; those modes are excluded here and measured by the rigid part below
                warnings.simplefilter("ignore", RuntimeWarning)
                modal = fm.modal_analysis(model, eq.x, eq.u, n_modes=model.nq - model.nu)
            Phi, self.omega = modal.modes, modal.frequencies
        else:
            Phi, self.omega = np.zeros((model.nq, 0)), np.zeros(0)
        self.project = Phi.T @ M
        self.tip_weight = np.abs(J_tip @ Phi)                    # (N, K) m per unit modal amplitude
        self.ee_weight = np.linalg.norm(J_ee @ Phi, axis=0)      # (K,)
        # rigid part: mass-weighted mean shaft motion (strain free, M-orthogonal to the modes at the goal)
        R = np.zeros((model.nq, len(self.theta)))
        R[self.theta, range(len(self.theta))] = 1.0
        self.project_rigid = np.linalg.solve(R.T @ M @ R, R.T @ M)
        self.J_ee_theta = J_ee[:, self.theta]
        # shaft accelerations per unit torque imbalance (rigid-body part of M^-1 B)
        self.accel_rigid = self.project_rigid @ np.linalg.solve(M, model.input_matrix)

    def __call__(self, x: np.ndarray, u_held: "np.ndarray | None" = None) -> dict:
        """Bounds for one full-model state ``x`` (nx,) with torque ``u_held`` held afterwards.

        Returns ``tip`` (N,), ``end_effector`` and ``residual`` [m] (module docstring);
        ``u_held`` defaults to the goal's holding torque.
        """
        dq = x[: self.nq] - self.x_goal[: self.nq]
        qd = x[self.nq:]
        amp = np.hypot(self.project @ dq, (self.project @ qd) / np.maximum(self.omega, 1e-300))
        tip = self.tip_weight @ amp
        shaft, drift = self.project_rigid @ dq, self.project_rigid @ qd
        du = np.zeros(self.u_goal.size) if u_held is None else np.asarray(u_held, float) - self.u_goal
        accel = self.accel_rigid @ du
        ee = float(self.ee_weight @ amp + np.linalg.norm(self.J_ee_theta @ shaft)
                   + np.linalg.norm(self.J_ee_theta @ drift) * 1.0
                   + 0.5 * np.linalg.norm(self.J_ee_theta @ accel) * 1.0**2)
        return {"tip": tip, "end_effector": ee, "residual": float(max(tip.max(initial=0.0), ee)),
                "modal_amplitudes": amp, "shaft_error": shaft, "shaft_drift": drift, "torque_imbalance": du}


@dataclass
class FullModelCheck:
    """The full model at the end of a move.

    Attributes
    ----------
    residual : float
        Larger of the tip-deflection and end-effector bounds [m] (module
        docstring); ``inf`` if the simulation failed.
    tip : numpy.ndarray (N,)
        Bound on each link's residual tip vibration [m].
    end_effector : float
        Bound on the end effector's distance from the goal over the next
        second [m].
    peak_tip_deflection : numpy.ndarray (N,)
        Largest ``|w_tip|`` of each link during the move, on the full model [m].
    x_end : numpy.ndarray (nx,)
        Full-model state at the end of the move.
    simulation : flexmanip.SimulationResult
        The simulation of the move.
    wall_time : float
        Seconds the check took.
    x_nodes : numpy.ndarray (len(nodes), nx) or None
        Full-model states at the ``nodes`` given to :func:`check_move`.
    """

    residual: float
    tip: np.ndarray
    end_effector: float
    peak_tip_deflection: np.ndarray
    x_end: np.ndarray
    simulation: Any = field(repr=False)
    wall_time: float = 0.0
    details: dict = field(default_factory=dict, repr=False)
    x_nodes: "np.ndarray | None" = field(default=None, repr=False)


def _radau_usable(model: fm.FlexibleManipulator) -> bool:
    """Whether the compiled Radau integrator can run on ``model`` (the same conditions as ``fm.simulate``).

    The library is compiled once (kept in ``model.cache`` by :func:`flexmanip.structural.library`); a
    failed compilation is remembered, so that it is not retried at every check.
    """
    from flexmanip import structural
    from flexmanip.simulate import _radau_blocker

    if _radau_blocker(model) is not None:
        return False
    if "verification.radau_failed" in model.cache:
        return False
    try:
        structural.library(model)
    except RuntimeError:                     # compilation failed: CVODES, as without a compiler
        model.cache.set("verification.radau_failed", True)
        return False
    return True


def check_move(model: fm.FlexibleManipulator, measure: RestMeasure, x0: np.ndarray, profile: Any,
               duration: float, *, integrator: "str | None" = None, rtol: "float | None" = None,
               atol: "float | None" = None, samples: int = 401, nodes: "np.ndarray | None" = None
               ) -> FullModelCheck:
    """Simulate the full model under a move's torque and measure its rest at the goal.

    Parameters
    ----------
    model : FlexibleManipulator
        The full model.
    measure : RestMeasure
        Its rest measure at the goal.
    x0 : numpy.ndarray (nx,)
        Initial state (rest at the start).
    profile : TorqueProfile
        The move's torque (e.g. ``OCPSolution.profile``).
    duration : float
        Length of the move [s].
    integrator : {"radau", "cvodes", "idas"}, optional
        Default :data:`CHECK_INTEGRATOR` (Radau), or CVODES where Radau
        cannot run; a failed Radau run is repeated with CVODES.
    rtol, atol : float, optional
        Integrator tolerances; default :data:`CHECK_RTOL` / :data:`CHECK_ATOL`
        for Radau, :data:`CVODES_RTOL` / :data:`CVODES_ATOL` otherwise.
    samples : int
        Output points of the move (for the peak tip deflection).
    nodes : numpy.ndarray, optional
        Further output times in ``[0, duration]`` whose states are kept
        (``x_nodes``: a solution's states on its own grid).
    """
    start = time.perf_counter()
    kind = CHECK_INTEGRATOR if integrator is None else integrator
    if kind == "radau" and integrator is None and not _radau_usable(model):
        kind = "cvodes"
    tt = np.linspace(0.0, float(duration), int(samples))
    if nodes is not None:
        tt, where = np.unique(np.concatenate([tt, np.clip(np.asarray(nodes, float), 0.0, float(duration))]),
                              return_inverse=True)
        where = where[int(samples):]

    def run(kind: str) -> Any:
        r = (rtol if rtol is not None else CHECK_RTOL if kind == "radau" else CVODES_RTOL)
        a = (atol if atol is not None else CHECK_ATOL if kind == "radau" else CVODES_ATOL)
        return fm.simulate(model, tt, profile, x0=x0, integrator=kind, rtol=r, atol=a, max_num_steps=1_000_000)

    sim = run(kind)
    if not sim.success and kind == "radau" and integrator is None:
        sim = run("cvodes")                  # a failure of the fast integrator does not judge the move
    X = np.asarray(sim.x)
    x_nodes = X[where].copy() if nodes is not None and X.shape[0] == tt.size else None
    peak = (np.abs(np.asarray(model.tip_deflection(X.T))).max(axis=1) if X.shape[0]
            else np.full(model.nu, np.nan))
    if not sim.success:
        nan = np.full(model.nu, np.inf)
        return FullModelCheck(float("inf"), nan, float("inf"), peak, np.full(model.nx, np.nan), sim,
                              time.perf_counter() - start, {"message": sim.message}, x_nodes)
    m = measure(X[-1], np.asarray(profile(float(duration)), float).reshape(-1))
    return FullModelCheck(m["residual"], m["tip"], m["end_effector"], peak, X[-1].copy(), sim,
                          time.perf_counter() - start, m, x_nodes)
