"""Linearisation of the arm about a state and input.

The model is ``M(q) qdd = f(x, u)`` with ``x = [q, qd]``.  About an operating
point ``(x0, u0)`` with acceleration ``qdd0 = M^{-1} f`` the perturbations obey::

    M dqdd = (df/dq - d(M qdd0)/dq) dq + df/dqd dqd + df/du du

so ``A = [[0, I], [M^{-1}(df/dq - d(M qdd0)/dq), M^{-1} df/dqd]]`` and
``B = [[0], [M^{-1} df/du]]``.  Forming ``A`` this way (CasADi AD on ``M`` and
``f``, one numeric solve with ``M``) avoids differentiating the symbolic
``ca.solve`` inside :attr:`FlexibleManipulator.ode`, which would be slow for
fine meshes; the result is the same Jacobian of ``ode``.

Outputs ``y = [w_tip_1 .. w_tip_N, x_ee, y_ee]``: the tip deflections of every
link (in its hub frame) and the end-effector XY position; ``D = 0``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import _validate as _v
from .derivatives import check_point as _check_point
from .derivatives import model_derivatives as _functions
from .derivatives import require_finite as _require_finite
from .equilibrium import static_equilibrium
from .model import FlexibleManipulator

__all__ = ["LinearModel", "linearize"]

@dataclass(frozen=True)
class LinearModel:
    """Linear state-space model ``dx' = A dx + B du``, ``dy = C dx + D du``.

    All signals are perturbations about the operating point ``(x0, u0, y0)``.

    Attributes
    ----------
    A, B, C, D : numpy.ndarray
        State-space matrices, shapes ``(nx, nx)``, ``(nx, nu)``, ``(ny, nx)``,
        ``(ny, nu)``.
    x0, u0, y0 : numpy.ndarray
        Operating point: state, input (joint torques) and output.
    xdot0 : numpy.ndarray
        ``ode(x0, u0)``; zero at an equilibrium (then the model is exact to
        first order; otherwise it is a local linearisation of a moving point).
    state_names, input_names, output_names : list of str
        Signal names: ``model.state_names``; ``tau1..tauN``;
        ``w_tip1..w_tipN, ee_x, ee_y``.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    x0: np.ndarray
    u0: np.ndarray
    y0: np.ndarray
    xdot0: np.ndarray
    state_names: list[str] = field(default_factory=list)
    input_names: list[str] = field(default_factory=list)
    output_names: list[str] = field(default_factory=list)

    @property
    def eigenvalues(self) -> np.ndarray:
        """Eigenvalues of ``A`` [1/s] (``±i omega`` for undamped vibration)."""
        return np.linalg.eigvals(self.A)

    def to_control(self) -> Any:
        """The model as a :class:`control.StateSpace` (needs ``python-control``).

        Raises
        ------
        ImportError
            If the ``control`` package is not installed.
        """
        try:
            import control
        except ImportError as exc:  # optional dependency
            raise ImportError(
                "LinearModel.to_control() needs the optional 'control' package (pip install control)"
            ) from exc
        try:
            return control.ss(self.A, self.B, self.C, self.D, inputs=self.input_names,
                              outputs=self.output_names, states=self.state_names)
        except TypeError:  # old python-control without signal names
            return control.ss(self.A, self.B, self.C, self.D)


def linearize(model: FlexibleManipulator, x: Any = None, u: Any = None) -> LinearModel:
    """Linearise the arm about the state ``x`` and input ``u``.

    Parameters
    ----------
    model : FlexibleManipulator
        The arm.
    x : array_like of shape (nx,), optional
        Operating state ``[q, qdot]``; any state is allowed. Default: the
        static equilibrium under gravity with the shafts at ``theta = 0``
        (:func:`flexmanip.static_equilibrium`), with its holding torques as ``u``.
    u : array_like of shape (nu,), optional
        Operating joint torques [N m]; zeros by default when ``x`` is given
        (only allowed together with ``x``).

    Returns
    -------
    LinearModel
        ``A, B, C, D`` with outputs tip deflections and end-effector XY.

    Examples
    --------
    >>> import flexmanip as fm
    >>> model = fm.FlexibleManipulator(fm.ManipulatorParams.paper())
    >>> lin = fm.linearize(model)                 # about the static equilibrium at theta = 0
    >>> lin.A.shape == (model.nx, model.nx)
    True
    >>> eq = fm.static_equilibrium(model, theta=[0.3, 0.5])
    >>> lin = fm.linearize(model, eq.x, eq.u)
    """
    if x is None:
        if u is not None:
            raise ValueError("u given without x: give the state x to linearise about "
                             "(the default is the static equilibrium at theta = 0 with its holding torques)")
        _v.instance("model", model, FlexibleManipulator, what="a FlexibleManipulator")
        eq = static_equilibrium(model)
        x, u = eq.x, eq.u
    x, u = _check_point(model, x, u)
    nq = model.nq
    d = _functions(model)
    M, f = (np.asarray(a) for a in d.Mf(x, u))
    _require_finite("linearize", {"M(q)": M, "f(x, u)": f})
    qdd0 = np.linalg.solve(M, f.ravel())
    fx = np.asarray(d.fx(x, u))
    fq, fqd = fx[:, :nq], fx[:, nq:]
    dMv = np.asarray(d.dMv(x, qdd0)) if np.any(qdd0) else 0.0
    lower_q = np.linalg.solve(M, fq - dMv)
    lower_qd = np.linalg.solve(M, fqd)
    A = np.block([[np.zeros((nq, nq)), np.eye(nq)], [lower_q, lower_qd]])
    B = np.vstack([np.zeros((nq, model.nu)), np.linalg.solve(M, np.asarray(d.fu(x, u)))])
    y0, C = (np.asarray(a) for a in d.out(x))
    _require_finite("linearize", {"A": A, "B": B, "C": C, "y0": y0})
    n_links = model.nu
    return LinearModel(
        A=A, B=B, C=C, D=np.zeros((C.shape[0], model.nu)),
        x0=x, u0=u, y0=y0.ravel(), xdot0=np.concatenate([x[nq:], qdd0]),
        state_names=list(model.state_names),
        input_names=[f"tau{i}" for i in range(1, n_links + 1)],
        output_names=[f"w_tip{i}" for i in range(1, n_links + 1)] + ["ee_x", "ee_y"],
    )
