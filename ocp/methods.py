"""How a rest-to-rest problem is solved: the methods :meth:`ocp.RestToRest.solve` accepts.

A problem (:class:`ocp.RestToRest`) says *what*: the arm, the start and goal,
the move time (fixed or free), the limits and the objective weights.  A method
says *how*, in the spirit of rockit's ``MultipleShooting(...)`` /
``DirectCollocation(...)``:

* :class:`Collocation` (the default): direct multiple shooting with lifted
  Gauss–Legendre collocation on an optimiser model (:mod:`ocp.transcription`),
  then the full-model check and correction of :meth:`ocp.RestToRest.solve`.
  Takes every limit, the tip-deflection bound and free time.
* :class:`SmoothTrajectory`: a torque-limited smooth trajectory of the rigid
  arm (:mod:`ocp.smooth`), then :func:`ocp.refine` on the full model.  Fixed
  time, torque and torque-rate limits only.

The solver (``"ipopt"`` or ``"fatrop"``) is the third choice, an argument of
``solve``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from flexmanip import _validate as _v

__all__ = ["Collocation", "SmoothTrajectory"]


@dataclass(frozen=True)
class Collocation:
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
        if self.intervals is not None:
            _v.integer("intervals", self.intervals, low=2)
        _v.integer("degree", self.degree, low=1, high=9)
        _v.choice("scheme", self.scheme, ("legendre", "radau"))


@dataclass(frozen=True)
class SmoothTrajectory:
    """A smooth rigid-arm trajectory within the limits, corrected on the full model.

    Parameters
    ----------
    order : int
        Derivatives of the joint trajectory that vanish at both ends (2..8;
        2 is minimum jerk).  See :class:`ocp.SmoothRestToRest`.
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
