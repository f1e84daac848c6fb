"""The one Newton solver for equilibria (static and steady relative), with a line search.

Used by :func:`flexmanip.static_equilibrium` and by modal analysis
(:mod:`flexmanip.modal`) for the operating point, so both find the same
equilibrium the same way.  Newton's method on ``r(z) = 0`` with a
backtracking line search on ``max |r|``: a full step is taken when it lowers
the residual, else the step is halved (down to 1e-4 of it) - that keeps the
iteration from jumping to a folded branch of a buckling arm, which the
former full-step solver of ``static_equilibrium`` could do.  A singular
Jacobian falls back to the least-squares step.  Non-finite residuals (forces
that overflow, e.g. ``gravity = 1e300``) are an error, never a "converged"
result.

CasADi's ``rootfinder`` ("newton" / "kinsol") was considered: it would need a
Function per free-coordinate set and reports failure only by exception text;
the loop here is 30 lines, shares the cached derivative functions of
:mod:`flexmanip.linearize`, and returns the residual and iteration count the
results report.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

__all__ = ["NewtonResult", "newton"]


@dataclass(frozen=True)
class NewtonResult:
    """Outcome of :func:`newton`.

    Attributes
    ----------
    z : numpy.ndarray
        Last iterate.
    residual : float
        ``max |r(z)|``.
    iterations : int
        Newton steps taken.
    converged : bool
        ``residual <= tol * scale``.
    threshold : float
        ``tol * scale``, the residual that counts as converged.
    """

    z: np.ndarray
    residual: float
    iterations: int
    converged: bool
    threshold: float


def newton(residual: Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]], z0: np.ndarray, *,
           tol: float, max_iter: int) -> NewtonResult:
    """Solve ``r(z) = 0`` by Newton's method with a backtracking line search.

    Parameters
    ----------
    residual : callable
        ``z -> (r, J)``, the residual ``(n,)`` and its Jacobian ``(n, n)``.
    z0 : numpy.ndarray (n,)
        Starting point.
    tol : float
        Convergence when ``max |r| <= tol * max(1, max |r(z0)|)``.
    max_iter : int
        Newton steps allowed.

    Returns
    -------
    NewtonResult

    Raises
    ------
    ValueError
        If the residual is not finite at the starting point (the forces
        overflow: parameters, state or torques out of any physical range).
    """
    z = np.array(z0, dtype=float)
    r, J = (np.asarray(a, dtype=float) for a in residual(z))
    r = r.ravel()
    norm = float(np.max(np.abs(r), initial=0.0))
    if not np.isfinite(norm) or not np.all(np.isfinite(J)):
        raise ValueError("the equilibrium equations are not finite at the starting point (forces overflow: "
                         "check gravity, the torques and the state for values out of any physical range)")
    threshold = tol * max(1.0, norm)
    it = 0
    while norm > threshold and it < max_iter:
        it += 1
        try:
            step = np.linalg.solve(J, r)
        except np.linalg.LinAlgError:
            step = np.linalg.lstsq(J, r, rcond=None)[0]
        t, accepted = 1.0, None
        while t >= 1e-4:
            trial = z - t * step
            r_t, J_t = (np.asarray(a, dtype=float) for a in residual(trial))
            r_t = r_t.ravel()
            n_t = float(np.max(np.abs(r_t), initial=0.0))
            if np.isfinite(n_t) and (n_t < norm or n_t <= threshold) and np.all(np.isfinite(J_t)):
                accepted = (trial, r_t, J_t, n_t)
                break
            t *= 0.5
        if accepted is None:              # no decrease along the Newton direction: stuck
            break
        z, r, J, norm = accepted
    return NewtonResult(z, norm, it, norm <= threshold, threshold)
