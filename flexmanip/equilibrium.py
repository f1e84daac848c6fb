"""Static equilibrium of the arm with its motor shafts held.

With the shaft angles ``theta`` held, the static equations split into the
rows of the free coordinates (torsional and elastic), which must vanish, and
the rows of ``theta``, which give the holding torques.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .model import FlexibleManipulator

__all__ = ["static_equilibrium", "EquilibriumResult"]


@dataclass(frozen=True)
class EquilibriumResult:
    """A static equilibrium.

    Attributes
    ----------
    x : numpy.ndarray
        Equilibrium state (velocities zero), shape ``(nx,)``.
    u : numpy.ndarray
        Motor torques that hold it, shape ``(nu,)``.
    iterations : int
        Newton iterations used.
    residual : float
        Infinity norm of the free coordinates' force residual [N or N m].
    """

    x: np.ndarray
    u: np.ndarray
    iterations: int
    residual: float


def static_equilibrium(
    model: FlexibleManipulator,
    theta: "np.ndarray | list[float] | None" = None,
    *,
    tol: float = 1e-10,
    max_iter: int = 50,
) -> EquilibriumResult:
    """Equilibrium under gravity with the shaft angles held at ``theta``.

    Newton's method on the CasADi residual of the torsional and elastic
    coordinates, from zero deflection.

    Parameters
    ----------
    model : FlexibleManipulator
        The arm.
    theta : array_like of shape (N,), optional
        Held shaft angles [rad]; zeros by default.
    tol : float
        Convergence tolerance on the residual's infinity norm, scaled by the
        largest generalised force at the start (> 0).
    max_iter : int
        Newton iterations allowed (>= 1).

    Returns
    -------
    EquilibriumResult

    Raises
    ------
    RuntimeError
        If Newton's method does not converge in ``max_iter`` iterations.
    """
    if not isinstance(model, FlexibleManipulator):
        raise TypeError(f"model must be a FlexibleManipulator, got {type(model).__name__}")
    if isinstance(tol, bool) or not isinstance(tol, (int, float, np.integer, np.floating)):
        raise TypeError(f"tol must be a number > 0, got {tol!r}")
    if not (math.isfinite(tol) and tol > 0):
        raise ValueError(f"tol must be a finite number > 0, got {tol!r}")
    if isinstance(max_iter, bool) or not isinstance(max_iter, (int, np.integer)):
        raise TypeError(f"max_iter must be an integer >= 1, got {max_iter!r}")
    if max_iter < 1:
        raise ValueError(f"max_iter must be an integer >= 1, got {max_iter!r}")
    x0 = model.rest_state(theta)
    held = set(model.theta_indices)
    free = [i for i in range(model.nq) if i not in held]
    if not free:
        u = -np.asarray(model.force(x0, np.zeros(model.nu))).ravel()[model.theta_indices]
        return EquilibriumResult(x0, u, 0, 0.0)

    z = ca.SX.sym("z", len(free))
    q = ca.SX(ca.DM(x0[: model.nq]))
    q[free] = z
    x = ca.vertcat(q, ca.SX.zeros(model.nq))
    f = model.force(x, ca.DM.zeros(model.nu))
    res = f[free]
    newton = ca.Function("newton", [z], [res, ca.jacobian(res, z)])

    zk = np.zeros(len(free))
    r, J = (np.asarray(v) for v in newton(zk))
    scale = max(1.0, float(np.max(np.abs(r))))
    for it in range(1, int(max_iter) + 1):
        zk = zk - np.linalg.solve(J, r.ravel())
        r, J = (np.asarray(v) for v in newton(zk))
        if np.max(np.abs(r)) <= tol * scale:
            break
    else:
        raise RuntimeError(
            f"static_equilibrium did not converge in {max_iter} Newton iterations "
            f"(residual {np.max(np.abs(r)):.3e} > tol {tol * scale:.3e}); "
            "the arm may buckle or have no equilibrium at these angles"
        )
    xe = x0.copy()
    xe[free] = zk
    u = -np.asarray(model.force(xe, np.zeros(model.nu))).ravel()[model.theta_indices]
    return EquilibriumResult(xe, u, it, float(np.max(np.abs(r))))
