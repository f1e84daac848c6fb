"""The full-model stage of every solve: check the move on the full model, correct it there, judge it.

Every method's move is simulated on the full model (:mod:`ocp.verification`);
``success`` of a solution means that the *full model* ends at rest at the goal
within :attr:`FullModelCorrection.rest_tolerance` and every limit holds there.
When it does not, the method corrects its move on the full model's terminal
error, at most :attr:`FullModelCorrection.max_rounds` times:

* :class:`ocp.Collocation` re-solves its NLP with the terminal target moved by
  the full model's terminal error mapped into the optimiser model
  (:meth:`ocp.collocation.CollocationNLP.solve`);
* :class:`ocp.SmoothTrajectory` runs :func:`ocp.refine` (terminal Gauss-Newton
  shooting on the full model).

``solve(correction=FullModelCorrection(max_rounds=0))`` checks and judges the
move without correcting it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from flexmanip import _validate as _v

from .solution import OCPSolution
from .verification import FullModelCheck

__all__ = ["FullModelCorrection", "judge", "rest_metric", "anderson_target"]

#: a tip-deflection bound holds on the full model when its peak is within this factor of the bound (5 %)
TIP_BOUND_SLACK = 1.05


@dataclass(frozen=True)
class FullModelCorrection:
    """How a solve checks and corrects its move on the full model.

    Parameters
    ----------
    rest_tolerance : float
        Largest residual [m] (the full model's residual tip vibration and
        end-effector error bound, :mod:`ocp.verification`) for ``success``
        (> 0).
    max_rounds : int
        Largest number of corrections (>= 0; 0 checks the move only).
    """

    rest_tolerance: float = 1e-7
    """Largest full-model residual [m] for ``success`` (> 0)."""
    max_rounds: int = 5
    """Largest number of corrections on the full model (>= 0; 0: check only)."""

    def __post_init__(self) -> None:
        _v.positive("rest_tolerance", self.rest_tolerance)
        _v.integer("max_rounds", self.max_rounds, low=0)


def rest_metric(measure: Any, optimizer_model: Any) -> np.ndarray:
    """Linear map from an optimiser-model state error to the full model's rest-measure amplitudes [m].

    The linearisation of :class:`ocp.verification.RestMeasure` at the goal: per
    full-model mode ``k`` its displacement and velocity / ``omega_k``
    amplitudes times its largest tip / end-effector weight, then the shaft
    error and one second of shaft drift through ``J_ee``; applied to the
    reduced optimiser model's basis.  The identity for a model that is not a
    reduction.  It weighs a target error by what the full model shows of it:
    a reduced model's raw coordinates are nearly redundant, and its raw error
    is dominated by velocity combinations the full model hardly shows
    (8e-5 rad/s at a residual of 1e-7 m on the reference problem).

    Parameters
    ----------
    measure : ocp.verification.RestMeasure
        The full model's rest measure at the goal.
    optimizer_model : FlexibleManipulator
        The first optimiser model.

    Returns
    -------
    numpy.ndarray (n_features, optimizer_model.nx)
    """
    if not getattr(optimizer_model, "is_reduced", False):
        return np.eye(optimizer_model.nx)
    P = optimizer_model.basis
    w = np.maximum(measure.tip_weight.max(axis=0, initial=0.0), measure.ee_weight)
    A = (w[:, None] * measure.project) @ P
    B = (w[:, None] * measure.project / np.maximum(measure.omega, 1e-300)[:, None]) @ P
    R = measure.J_ee_theta @ measure.project_rigid @ P
    Z = np.zeros_like
    return np.block([[A, Z(A)], [Z(B), B], [R, Z(R)], [Z(R), R]])


def anderson_target(history: list, W: "np.ndarray | None" = None, memory: int = 2) -> np.ndarray:
    """The next terminal target of the correction: Anderson mixing of the fixed-point update, in the metric ``W``.

    ``history`` holds ``(target, F)`` of every solve so far, ``F`` the full
    model's terminal error mapped into the optimiser model (``project(x_full(T))
    - x_goal``).  With one pair it is the fixed-point step ``target - F``.  With
    more, the last ``memory`` differences ``dT``, ``dF`` give ``gamma = argmin
    |W (F - dF gamma)|`` and the target ``target - dT gamma - (F - dF gamma)``
    (a multi-secant estimate of ``dF/dtarget``); a step more than ten times the
    fixed-point step (in ``W``) falls back to it.

    Measured (``benchmarks/correction_acceleration.py``, corrections to reach 1e-7 m, fixed point /
    this): reference problem 3 / 3, the same in 0.8 s 3 / 3, (0,0) -> (pi/4, -pi/4) 1 / 1, a binding tip
    bound 3 / 3, the paper arm under gravity from hanging to horizontal not reached (8.3e-6 m after 5) / 4.
    Without the metric, Anderson mixing was worse on two of these problems.

    Parameters
    ----------
    history : list of (numpy.ndarray, numpy.ndarray)
        ``(target, F)`` of every solve so far (at least one).
    W : numpy.ndarray, optional
        Metric (:func:`rest_metric`); default the identity.
    memory : int
        Number of past differences used (>= 1).

    Returns
    -------
    numpy.ndarray
        The next terminal target.
    """
    target, F = history[-1]
    if len(history) < 2:
        return target - F
    W = np.eye(F.size) if W is None else W
    past = history[-(memory + 1):]
    dT = np.column_stack([b[0] - a[0] for a, b in zip(past[:-1], past[1:])])
    dF = np.column_stack([b[1] - a[1] for a, b in zip(past[:-1], past[1:])])
    gamma, *_ = np.linalg.lstsq(W @ dF, W @ F, rcond=1e-10)
    step = dT @ gamma + (F - dF @ gamma)
    if np.linalg.norm(W @ step) > 10.0 * np.linalg.norm(W @ F):
        return target - F
    return target - step


def at_rest(problem: Any, check: FullModelCheck, tol: float) -> bool:
    """The full model is at rest within ``tol`` and the tip bound (if any) holds (to 0.1 %)."""
    ok = check.residual <= tol
    if problem.tip_deflection_limit is not None:
        ok = ok and bool(np.all(check.peak_tip_deflection <= problem.tip_deflection_limit * (1 + 1e-3)))
    return ok


def judge(problem: Any, sol: OCPSolution, check: FullModelCheck, correction: FullModelCorrection, rounds: int,
          history: list, optimizer_time: float, wall: float) -> OCPSolution:
    """The solution with the full model's verdict: ``success``, ``residual``, ``x``, ``message``, times."""
    tol = float(correction.rest_tolerance)
    violated = list(sol.violated)
    if problem.tip_deflection_limit is not None and np.any(
            check.peak_tip_deflection > problem.tip_deflection_limit * TIP_BOUND_SLACK):
        violated.append("tip_deflection_on_full_model")
    success = bool(sol.optimizer_success and check.residual <= tol and not violated)
    x = check.x_nodes if check.x_nodes is not None and len(check.x_nodes) == len(sol.t) else None
    msg = message(sol, check, tol, rounds, violated)
    return dataclasses.replace(sol, success=success, message=msg, violated=violated, residual=check.residual,
                               rest_tolerance=tol, check=check, corrections=rounds, residual_history=list(history),
                               optimizer_time=optimizer_time, wall_time=wall, x=x)


def message(sol: OCPSolution, check: FullModelCheck, tol: float, rounds: int, violated: list) -> str:
    """One line: the optimiser's status and the full model's verdict."""
    how = "at rest" if check.residual <= tol else "NOT at rest"
    return (f"{sol.solver}: {sol.optimizer_status} ({sol.iterations} iterations in all"
            f"{f', {rounds} full-model correction(s)' if rounds else ''}); full model {how} at the goal: "
            f"residual {check.residual:.2e} m (tolerance {tol:.1e} m)"
            + (f"; violated: {', '.join(violated)}" if violated else ""))
