"""The NLP solver choice of :meth:`ocp.RestToRest.solve`: :class:`Ipopt` or :class:`Fatrop`.

A problem (:class:`ocp.RestToRest`) says *what*, a method (:mod:`ocp.methods`)
says *how* it becomes an NLP, and a solver says what solves that NLP.  Either
solver takes any method's NLP; ``solve(solver="ipopt")`` names the solver with
its default settings, ``solve(solver=ocp.Ipopt(max_iter=...))`` sets them.

* :class:`Ipopt`: IPOPT with MUMPS, CasADi's general interior-point solver.
* :class:`Fatrop`: fatrop, a structure-exploiting interior-point solver (Riccati
  recursion over the shooting stages).  The collocation NLP gives it the stage
  structure explicitly (:class:`ocp.collocation.CollocationNLP`).

The options each solver gets by default, and why, are in the methods that
build the solver (:meth:`ocp.collocation.CollocationNLP.solver_options`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, ClassVar

from flexmanip import _validate as _v

__all__ = ["Ipopt", "Fatrop", "SOLVER_NAMES", "as_solver"]


@dataclass(frozen=True)
class _Solver:
    max_iter: int = 300
    """Iteration limit of each NLP solve (>= 1)."""
    tol: float = 1e-6
    """Convergence tolerance of the NLP (> 0)."""
    verbose: bool = False
    """Print the solver's iteration log."""
    options: dict = field(default_factory=dict, hash=False, compare=False)
    """Extra CasADi ``nlpsol`` options, merged over the defaults (``{"ipopt.xxx": ...}`` or
    ``{"fatrop": {...}}``); a nested dict updates the default nested dict."""

    name: ClassVar[str] = ""

    def __post_init__(self) -> None:
        _v.integer("max_iter", self.max_iter, low=1)
        _v.positive("tol", self.tol)
        _v.boolean("verbose", self.verbose)
        if self.options is None:
            object.__setattr__(self, "options", {})
        _v.instance("options", self.options, dict, what="a dict of solver options or None")


@dataclass(frozen=True)
class Ipopt(_Solver):
    """IPOPT (sparse MUMPS).

    Parameters
    ----------
    max_iter : int
        Iteration limit of each NLP solve (>= 1).
    tol : float
        Convergence tolerance (> 0).
    verbose : bool
        Print IPOPT's iteration log.
    options : dict, optional
        Extra ``nlpsol`` options (``{"ipopt.max_cpu_time": 10}``), merged over
        the defaults.
    """

    name: ClassVar[str] = "ipopt"


@dataclass(frozen=True)
class Fatrop(_Solver):
    """fatrop (structure-exploiting Riccati interior point).

    Parameters
    ----------
    max_iter : int
        Iteration limit of each NLP solve (>= 1).
    tol : float
        Convergence tolerance (> 0).
    verbose : bool
        Print fatrop's iteration log.
    options : dict, optional
        Extra ``nlpsol`` options (``{"fatrop": {"mu_init": 0.1}}``), merged
        over the defaults.
    """

    name: ClassVar[str] = "fatrop"


SOLVER_NAMES = {"ipopt": Ipopt, "fatrop": Fatrop}


def as_solver(solver: Any) -> _Solver:
    """A solver object from ``solver``: a name (``"ipopt"``, ``"fatrop"``: the defaults) or an :class:`Ipopt`/:class:`Fatrop`.

    Parameters
    ----------
    solver : str or ocp.Ipopt or ocp.Fatrop

    Returns
    -------
    ocp.Ipopt or ocp.Fatrop
    """
    if isinstance(solver, _Solver):
        return solver
    if isinstance(solver, type) and issubclass(solver, _Solver):
        return solver()
    if not isinstance(solver, str):
        raise TypeError(f"solver must be 'ipopt', 'fatrop', an ocp.Ipopt or an ocp.Fatrop, "
                        f"got {type(solver).__name__}")
    name = _v.choice("solver", solver, tuple(SOLVER_NAMES))
    return SOLVER_NAMES[name]()
