"""Static equilibrium of the arm with its motor shafts held.

With the shaft angles ``theta`` held, the static equations split into the
rows of the free coordinates (torsional and elastic), which must vanish, and
the rows of ``theta``, which give the holding torques.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _validate as _v
from ._newton import NewtonResult, newton
from .derivatives import model_derivatives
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
    model : FlexibleManipulator or None
        The arm (for :meth:`to_pandas` and :meth:`plot`; not compared).
    """

    x: np.ndarray
    u: np.ndarray
    iterations: int
    residual: float
    model: Any = field(default=None, repr=False, compare=False)

    def _model(self) -> FlexibleManipulator:
        if self.model is None:
            raise ValueError("this EquilibriumResult has no model (made by hand): its table and figure need one")
        return self.model

    def to_pandas(self) -> Any:
        """The equilibrium as a one-row pandas DataFrame.

        Columns: the coordinates (``model.coordinate_names``; the velocities
        are zero), the holding torques ``tau1..tauN`` [N m] and the tip
        deflections ``tip_deflection_1..N`` [m].  Needs pandas.

        Returns
        -------
        pandas.DataFrame
        """
        from ._optional import require_pandas

        pd = require_pandas("EquilibriumResult.to_pandas()")
        model = self._model()
        row = dict(zip(model.coordinate_names, self.x[: model.nq]))
        row.update({f"tau{j + 1}": u for j, u in enumerate(self.u)})
        tips = np.asarray(model.tip_deflection(self.x)).ravel()
        row.update({f"tip_deflection_{j + 1}": w for j, w in enumerate(tips)})
        return pd.DataFrame([row])

    def plot(self, *, ax: Any = None, fig: Any = None) -> Any:
        """The deformed arm at the equilibrium in the XY plane [m] (true scale).

        Parameters
        ----------
        ax : matplotlib.axes.Axes, optional
            The Axes to draw into.
        fig : matplotlib.figure.Figure, optional
            A figure to add the Axes to (default: a new figure).

        Returns
        -------
        matplotlib.axes.Axes
        """
        from .plot_axes import panels, returned

        model = self._model()
        _, axes = panels(1, ax=ax, fig=fig, figsize=(5.0, 5.0))
        xy = np.asarray(model.centerline(self.x))
        axes[0].plot(xy[0], xy[1], "-", lw=2, label="arm")
        tip = np.asarray(model.end_effector(self.x)).ravel()
        axes[0].plot([tip[0]], [tip[1]], "o", label="end effector")
        axes[0].set_xlabel("X [m]")
        axes[0].set_ylabel("Y [m]")
        axes[0].set_aspect("equal", adjustable="datalim")
        axes[0].grid(True, alpha=0.3)
        axes[0].legend(loc="best", fontsize="small")
        return returned(axes)


def static_equilibrium(
    model: FlexibleManipulator,
    theta: "np.ndarray | list[float] | None" = None,
    *,
    tol: float = 1e-10,
    max_iter: int = 50,
) -> EquilibriumResult:
    """Equilibrium under gravity with the shaft angles held at ``theta``.

    Newton's method with a line search (:func:`_solve_free`, the solver modal
    analysis uses too) on the residual of the torsional and elastic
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
    ValueError
        For bad arguments, or when the forces overflow (nonsense parameters).
    """
    _v.instance("model", model, FlexibleManipulator, what="a FlexibleManipulator")
    tol = _v.positive("tol", tol)
    max_iter = _v.integer("max_iter", max_iter, low=1)
    x0 = model.rest_state(theta)
    held = set(model.theta_indices)
    free = [i for i in range(model.nq) if i not in held]
    xe, info = _solve_free(model, x0, np.zeros(model.nu), free, tol, max_iter)
    u = -np.asarray(model.force(xe, np.zeros(model.nu))).ravel()[model.theta_indices]
    if not (np.all(np.isfinite(xe)) and np.all(np.isfinite(u))):
        raise ValueError(f"static_equilibrium: the equilibrium is not finite (deflections or holding torques "
                         f"overflow: gravity = {model.params.gravity!r} is out of any physical range?)")
    return EquilibriumResult(xe, u, info.iterations, float(info.residual), model=model)


def _solve_free(
    model: FlexibleManipulator, x: np.ndarray, u: np.ndarray, free: list[int], tol: float, max_iter: int
) -> tuple[np.ndarray, NewtonResult]:
    """Solve ``f[free](x, u) = 0`` for ``q[free]`` (velocities and the other q fixed).

    The one equilibrium solver (:func:`flexmanip._newton.newton`, with a line
    search), shared by :func:`static_equilibrium` and modal analysis.  At rest
    (``qdot = 0``) ``f = B u - dV/dq``, so only the gradient and Hessian of
    ``V`` are needed (cached per model); otherwise the Jacobian of ``f``
    (a steady spin).

    Parameters
    ----------
    model : FlexibleManipulator
        The arm.
    x : numpy.ndarray (nx,)
        Starting state; its velocities and the held coordinates are kept.
    u : numpy.ndarray (nu,)
        Constant joint torques [N m].
    free : list of int
        Coordinates solved for (indices into ``q``).
    tol, max_iter : float, int
        Newton tolerance (relative to the starting residual) and step limit.

    Returns
    -------
    x : numpy.ndarray (nx,)
        The equilibrium state.
    info : NewtonResult
        Residual and iterations.

    Raises
    ------
    RuntimeError
        If Newton's method does not converge.
    ValueError
        If the equations are not finite (forces overflow).
    """
    d = model_derivatives(model)
    nq = model.nq
    Bu = model.input_matrix @ u
    static = not np.any(x[nq:])

    def residual(xk: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if static:
            g, H = (np.asarray(a) for a in d.V(xk))
            return (Bu - g.ravel())[free], -H[np.ix_(free, free)]
        _, f = d.Mf(xk, u)
        fq = np.asarray(d.fx(xk, u))[:, :nq]
        return np.asarray(f).ravel()[free], fq[np.ix_(free, free)]

    if not free:
        return x.copy(), NewtonResult(np.zeros(0), 0.0, 0, True, 0.0)

    def residual_z(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        xk = x.copy()
        xk[free] = z
        return residual(xk)

    sol = newton(residual_z, x[free], tol=tol, max_iter=max_iter)
    xk = x.copy()
    xk[free] = sol.z
    norm = sol.residual
    if sol.converged:
        return xk, sol
    tol_scale = sol.threshold
    what = "static equilibrium" if static else "steady relative equilibrium"
    why = ("the arm may buckle or have no equilibrium at these angles" if static else
           "the spin rate may exceed a buckling or divergence limit, or the constant torques u "
           "may have no relative equilibrium")
    raise RuntimeError(
        f"{what} not found: Newton stopped after {sol.iterations} of {max_iter} iterations with "
        f"residual {norm:.3e} > {tol_scale:.3e}; {why}"
    )


