"""Derivatives of the equations of motion shared by linearisation, equilibrium and modal analysis.

:func:`model_derivatives` builds (on first use, kept in ``model.cache``) the CasADi
functions of ``M(q)``, ``f(x, u)`` and their Jacobians that :mod:`flexmanip.linearize`,
:mod:`flexmanip.equilibrium` and :mod:`flexmanip.modal` evaluate; :func:`check_point`
validates an operating point.  It sits below those modules so that none of them
imports another for these pieces.
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from . import _validate as _v
from .model import FlexibleManipulator

__all__ = ["model_derivatives", "check_point", "require_finite"]


class _Derivatives:
    """CasADi functions of the model's derivatives, each built on first use and cached.

    ``Mf(x, u) -> (M, f)``, ``fx(x, u) -> df/dx``, ``fu(x, u) -> df/du``,
    ``dMv(x, v) -> d(M v)/dq``, ``V(x) -> (dV/dq, d2V/dq2)`` and
    ``out(x) -> (y, dy/dx)``.  Building a Jacobian of ``f`` is the expensive
    step for fine meshes, so static modal analysis uses only the Hessian of
    ``V`` (at ``qdot = 0``, ``-df/dq = d2V/dq2``: ``T`` is quadratic in ``qdot``).
    """

    def __init__(self, model: FlexibleManipulator) -> None:
        self._model = model

    def __getattr__(self, name: str) -> ca.Function:
        if name.startswith("_") or name not in _DERIVATIVES:
            raise AttributeError(name)
        return self._model.cache.get(f"linearize.{name}", lambda: self._build(name))

    def _build(self, name: str) -> ca.Function:
        model = self._model
        s = model.symbols()
        q, u, x, M, f, V = s["q"], s["u"], s["x"], s["M"], s["f"], s["V"]
        if name == "Mf":
            return ca.Function("lin_Mf", [x, u], [M, f])
        if name == "fx":
            return ca.Function("lin_fx", [x, u], [ca.jacobian(f, x)])
        if name == "fu":
            return ca.Function("lin_fu", [x, u], [ca.jacobian(f, u)])
        if name == "dMv":
            v = ca.SX.sym("v", model.nq)      # a frozen acceleration
            return ca.Function("lin_dMv", [x, v], [ca.jacobian(ca.mtimes(M, v), q)])
        if name == "V":
            g = ca.gradient(V, q)
            return ca.Function("lin_V", [x], [g, ca.jacobian(g, q)])
        if name == "out":
            y = ca.vertcat(model.tip_deflection(x), model.end_effector(x))
            return ca.Function("lin_out", [x], [y, ca.jacobian(y, x)])
        raise AttributeError(name)


_DERIVATIVES = ("Mf", "fx", "fu", "dMv", "V", "out")


def model_derivatives(model: FlexibleManipulator) -> _Derivatives:
    """The model's derivative functions (kept in ``model.cache`` as ``"linearize.<name>"``)."""
    return _Derivatives(model)


def _vector(name: str, value: Any, n: int, what: str) -> np.ndarray:
    """``value`` as ``n`` finite floats (zeros for None), else a TypeError/ValueError naming ``name``."""
    if value is None:
        return np.zeros(n)
    return _v.real_array(name, value, (n,), shape_text=f"({n},) ({what})")


def require_finite(where: str, arrays: dict[str, np.ndarray]) -> None:
    """ValueError when a linearisation is not finite (the state or torques overflow the model)."""
    bad = [name for name, a in arrays.items() if not np.all(np.isfinite(a))]
    if bad:
        raise ValueError(f"{where}: {', '.join(bad)} not finite at this operating point: the state x or "
                         "the torques u are out of the range the model can evaluate (overflow)")


def check_point(model: FlexibleManipulator, x: Any, u: Any) -> tuple[np.ndarray, np.ndarray]:
    """Validate an operating point; returns float arrays of shapes (nx,), (nu,)."""
    _v.instance("model", model, FlexibleManipulator, what="a FlexibleManipulator")
    return (_vector("x", x, model.nx, "numbers (model.state_names)"),
            _vector("u", u, model.nu, "joint torques [N m]"))
