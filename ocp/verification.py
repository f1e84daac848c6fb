"""Is the full model at rest at the goal?  The check behind a solution's ``success``.

A move is judged on the full model (design notes §6).  :func:`check_move`
simulates the full model under the move's torque, from rest at the start, to
the end of the move, with the judge's simulation
(:func:`ocp.evaluation.simulate_move`: the fast accurate integrator, as accurate
as the residual it finds needs), and measures its terminal state at the
goal in the full model's own free-shaft modes there: each flexible mode ``k``
vibrates on with amplitude ``a_k = sqrt(xi_k^2 + (xi_dot_k / omega_k)^2)``
(``xi = Phi^T M dq``, mass-normalised modes), so the tip deflection of link
``i`` stays within ``sum_k |J_tip,i phi_k| a_k`` of its static value (the
linearised free vibration; exact for small residuals); the end effector
within ``sum_k |J_ee phi_k| a_k`` plus the shaft-angle error's, one second of
the shaft-rate drift's and a held torque imbalance's effect.  ``residual`` is
the larger of the two bounds [m]: one simulation of the move bounds what
:func:`ocp.residual_vibration` measures in a settle window of up to a second
(``benchmarks/check_integrators.py`` compares them).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

import flexmanip as fm

from .evaluation import simulate_move

__all__ = ["FullModelCheck", "RestMeasure", "check_move"]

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


def check_move(model: fm.FlexibleManipulator, measure: RestMeasure, x0: np.ndarray, profile: Any,
               duration: float, *, accuracy: "float | None" = None, integrator: str = "auto",
               rtol: "float | None" = None, atol: "float | None" = None, samples: int = 401,
               nodes: "np.ndarray | None" = None) -> FullModelCheck:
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
    accuracy : float, optional
        Wanted relative error of ``residual``; default
        :data:`ocp.evaluation.JUDGE_ACCURACY` (:func:`ocp.evaluation.simulate_move`).
    integrator : str
        ``"auto"`` (the package's choice; a failed run is repeated with CVODES)
        or a named one (``flexmanip.integrators.INTEGRATORS``).
    rtol, atol : float, optional
        Expert tolerances of a named integrator instead of ``accuracy``.
    samples : int
        Output points of the move (for the peak tip deflection).
    nodes : numpy.ndarray, optional
        Further output times in ``[0, duration]`` whose states are kept
        (``x_nodes``: a solution's states on its own grid).
    """
    start = time.perf_counter()
    tt = np.linspace(0.0, float(duration), int(samples))
    if nodes is not None:
        node_t = np.clip(np.asarray(nodes, float).ravel(), 0.0, float(duration))
        # a grid point within round-off of a node is that node (no two output times closer than 1e-9 T)
        gap = np.abs(tt[:, None] - node_t[None, :]).min(axis=1) if node_t.size else np.full(tt.size, np.inf)
        tt = np.unique(np.concatenate([tt[gap > 1e-9 * max(float(duration), 1.0)], node_t]))
        where = np.clip(np.searchsorted(tt, node_t), 0, tt.size - 1)
    u_end = np.asarray(profile(float(duration)), float).reshape(-1)

    def residual_of(sim: Any) -> float:
        return measure(np.asarray(sim.x)[-1], u_end)["residual"]

    sim = simulate_move(model, tt, profile, x0, residual_of, accuracy=accuracy, integrator=integrator,
                        rtol=rtol, atol=atol)
    X = np.asarray(sim.x)
    x_nodes = X[where].copy() if nodes is not None and X.shape[0] == tt.size else None
    peak = (np.abs(np.asarray(model.tip_deflection(X.T))).max(axis=1) if X.shape[0]
            else np.full(model.nu, np.nan))
    if not sim.success:
        nan = np.full(model.nu, np.inf)
        return FullModelCheck(float("inf"), nan, float("inf"), peak, np.full(model.nx, np.nan), sim,
                              time.perf_counter() - start, {"message": sim.message}, x_nodes)
    m = measure(X[-1], u_end)
    return FullModelCheck(m["residual"], m["tip"], m["end_effector"], peak, X[-1].copy(), sim,
                          time.perf_counter() - start, m, x_nodes)
