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

``solve(correct=False)`` is ``correction=FullModelCorrection(max_rounds=0)``:
the move is still checked and judged.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from flexmanip import _validate as _v

from .solution import OCPSolution
from .verification import FullModelCheck

__all__ = ["FullModelCorrection", "as_correction", "judge"]

#: a tip-deflection bound holds on the full model when its peak is within this factor of the bound
#: (issue 13: "the bound holds there within 5 %")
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


def as_correction(correction: Any = None, correct: "bool | None" = None, rest_tolerance: "float | None" = None,
                  max_corrections: "int | None" = None) -> FullModelCorrection:
    """The correction settings from ``correction`` or the short-form keywords of ``solve``."""
    short = {k: v for k, v in (("correct", correct), ("rest_tolerance", rest_tolerance),
                               ("max_corrections", max_corrections)) if v is not None}
    if correction is not None:
        _v.instance("correction", correction, FullModelCorrection, what="an ocp.FullModelCorrection or None")
        if short:
            raise ValueError(f"give {', '.join(short)} either in correction= or as solve() keywords, not both")
        return correction
    if correct is not None:
        _v.boolean("correct", correct)
    rounds = 5 if max_corrections is None else _v.integer("max_corrections", max_corrections, low=0)
    return FullModelCorrection(rest_tolerance=1e-7 if rest_tolerance is None else rest_tolerance,
                               max_rounds=rounds if correct in (None, True) else 0)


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
