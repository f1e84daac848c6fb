"""What a method is: the interface :meth:`ocp.RestToRest.solve` hands a problem to.

A problem (:class:`ocp.RestToRest`) says *what*: the arm, the start and goal,
the move time (fixed or free), the limits and the objective weights.  A method
says *how*, in the manner of rockit's ``MultipleShooting(...)`` /
``DirectCollocation(...)``: it owns its NLP and transcription, solves it, and
checks and corrects the move on the full model.  The methods live above the
problem, each in its own module:

* :class:`ocp.Collocation` (:mod:`ocp.collocation`, the default): multiple
  shooting with Gauss–Legendre collocation on a flexible optimiser model;
* :class:`ocp.SmoothTrajectory` (:mod:`ocp.smooth`): a smooth rigid-arm
  trajectory within the limits, refined on the full model.

This module sits below both and below the problem, so the problem imports no
method: the default method registers itself here (:func:`register_default`)
and the problem asks for it by :func:`default_method`.
"""

from __future__ import annotations

from typing import Any, Callable, Protocol, runtime_checkable

__all__ = ["Method", "default_method", "register_default"]


@runtime_checkable
class Method(Protocol):
    """A way to solve a :class:`ocp.RestToRest` problem: anything with this :meth:`solve`.

    A method may also have ``default_solver(problem, compile="auto")``: the solver
    ``problem.solve()`` uses when given none (IPOPT for a method without it).
    """

    def solve(self, problem: Any, solver: Any, correction: Any, *, warm_start: Any = None,
              compile: "bool | str" = "auto") -> Any:
        """Solve ``problem`` with ``solver``, then check and correct the move on the full model.

        Parameters
        ----------
        problem : ocp.RestToRest
            What is solved.
        solver : ocp.Ipopt or ocp.Fatrop
            The NLP solver and its settings.
        correction : ocp.FullModelCorrection
            The full-model stage's settings.
        warm_start : OCPSolution, optional
            A previous solution to start from, where the method can use it.
        compile : {"auto", True, False}
            Whether the method may evaluate compiled C functions.

        Returns
        -------
        OCPSolution
            Judged on the full model (:func:`ocp.correction.judge`).
        """
        ...


_DEFAULT: list = []


def register_default(factory: Callable[..., Method]) -> None:
    """Make ``factory(**settings)`` the default method of every problem (called by :mod:`ocp.collocation`).

    Parameters
    ----------
    factory : callable
        Takes the problem's method settings as keywords and returns a :class:`Method`.
    """
    _DEFAULT[:] = [factory]


def default_method(**settings: Any) -> Method:
    """The default method with the given settings (:class:`ocp.Collocation` once ``ocp`` is imported).

    Parameters
    ----------
    **settings
        Keywords of the default method (``optimizer_model``, ``intervals``, ``degree``, ``scheme``).

    Returns
    -------
    Method
    """
    if not _DEFAULT:
        raise RuntimeError("no default method is registered: import ocp (ocp.collocation registers it)")
    return _DEFAULT[0](**settings)
