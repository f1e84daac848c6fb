"""How a rest-to-rest problem is solved: the methods :meth:`ocp.RestToRest.solve` accepts.

A problem (:class:`ocp.RestToRest`) says *what*: the arm, the start and goal,
the move time (fixed or free), the limits and the objective weights.  A method
says *how*, in the spirit of rockit's ``MultipleShooting(...)`` /
``DirectCollocation(...)``; ``problem.solve(method=...)`` hands the problem to
the method's :meth:`Method.solve`:

* :class:`Collocation` (the default): direct multiple shooting with lifted
  Gauss–Legendre collocation on an optimiser model (:mod:`ocp.collocation`,
  :mod:`ocp.transcription`), corrected on the full model by re-solving with a
  moved terminal target.  Takes every limit, the tip-deflection bound and free
  time, and either solver.
* :class:`SmoothTrajectory`: a torque-limited smooth trajectory of the rigid
  arm (:mod:`ocp.smooth`), corrected by :func:`ocp.refine` on the full model.
  Fixed time, torque and torque-rate limits only; IPOPT only (its NLP in the
  trajectory's coefficients has no stages for fatrop).

The solver (:mod:`ocp.solvers`) and the full-model correction
(:mod:`ocp.correction`) are the other two choices, arguments of ``solve``.  A
new method is one class with this ``solve`` (:class:`Method`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import flexmanip as fm
from flexmanip import _validate as _v

if TYPE_CHECKING:
    from .correction import FullModelCorrection
    from .problem import RestToRest
    from .solution import OCPSolution
    from .solvers import _Solver

__all__ = ["Method", "Collocation", "SmoothTrajectory"]


@runtime_checkable
class Method(Protocol):
    """A way to solve a :class:`ocp.RestToRest` problem: anything with this :meth:`solve` (the methods here subclass it)."""

    def solve(self, problem: "RestToRest", solver: "_Solver", correction: "FullModelCorrection", *,
              warm_start: "OCPSolution | None" = None, compile: "bool | str" = "auto") -> "OCPSolution":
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


@dataclass(frozen=True)
class Collocation(Method):
    """Direct multiple shooting with Gauss–Legendre collocation on an optimiser model.

    Parameters
    ----------
    optimizer_model : FlexibleManipulator or sequence of them, optional
        The model(s) the optimiser integrates.  Default: the floating-frame
        reduction on the lowest free-shaft modes at start and goal
        (:func:`ocp.optimizer_model.default_optimizer_model`).
    intervals : int, optional
        Shooting intervals (>= 2).  Default: the fewest that resolve the
        optimiser model's highest mode.
    degree : int
        Gauss points per interval (1..9; even numbers are better, see
        :mod:`ocp.transcription`).
    scheme : {"legendre", "radau"}
        Collocation points.
    """

    optimizer_model: Any = None
    intervals: "int | None" = None
    degree: int = 6
    scheme: str = "legendre"

    def __post_init__(self) -> None:
        om = self.optimizer_model
        if om is not None:
            models = [om] if isinstance(om, fm.FlexibleManipulator) else (
                list(om) if isinstance(om, (list, tuple)) else None)
            if not models or not all(isinstance(m, fm.FlexibleManipulator) for m in models):
                raise TypeError(f"optimizer_model must be None, a FlexibleManipulator or a non-empty sequence of "
                                f"them, got {_v.describe(om)}")
        if self.intervals is not None:
            _v.integer("intervals", self.intervals, low=2)
        _v.integer("degree", self.degree, low=1, high=9)
        _v.choice("scheme", self.scheme, ("legendre", "radau"))

    def solve(self, problem: "RestToRest", solver: "_Solver", correction: "FullModelCorrection", *,
              warm_start: "OCPSolution | None" = None, compile: "bool | str" = "auto") -> "OCPSolution":
        """The NLP on the optimiser model, then the full-model check and correction (:meth:`ocp.collocation.CollocationNLP.solve`).

        Parameters
        ----------
        problem, solver, correction, warm_start, compile
            As in :meth:`Method.solve`.

        Returns
        -------
        OCPSolution
        """
        return problem.transcribe(self).solve(solver, correction, warm_start=warm_start, compile=compile)


@dataclass(frozen=True)
class SmoothTrajectory(Method):
    """A smooth rigid-arm trajectory within the limits, corrected on the full model.

    Parameters
    ----------
    order : int
        Derivatives of the joint trajectory that vanish at both ends (2..8;
        2 is minimum jerk).  See :mod:`ocp.smooth`.
    n_basis : int
        Shape functions per joint (0..40).
    samples : int
        Torque samples over the move (10..100000).
    refine_iterations : int
        Full-model simulations :func:`ocp.refine` may use (>= 1).
    """

    order: int = 6
    n_basis: int = 6
    samples: int = 401
    refine_iterations: int = 10

    def __post_init__(self) -> None:
        _v.integer("order", self.order, low=2, high=8)
        _v.integer("n_basis", self.n_basis, low=0, high=40)
        _v.integer("samples", self.samples, low=10, high=100_000)
        _v.integer("refine_iterations", self.refine_iterations, low=1)

    def solve(self, problem: "RestToRest", solver: "_Solver", correction: "FullModelCorrection", *,
              warm_start: "OCPSolution | None" = None, compile: "bool | str" = "auto") -> "OCPSolution":
        """The smooth rigid-arm move, then the full-model check and :func:`ocp.refine` (:func:`ocp.smooth.solve_smooth`).

        Parameters
        ----------
        problem, solver, correction
            As in :meth:`Method.solve` (``solver`` must be an :class:`ocp.Ipopt`).
        warm_start, compile
            Not used (the smooth NLP is small and starts from the plain
            smoothstep move); a ``warm_start`` is an error.

        Returns
        -------
        OCPSolution
        """
        from .smooth import solve_smooth

        if warm_start is not None:
            raise ValueError("warm_start: SmoothTrajectory starts from the smoothstep move; give no warm_start")
        return solve_smooth(problem, self, solver, correction)
