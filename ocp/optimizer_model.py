"""The default optimiser model and the shooting grid that resolves it.

The optimiser integrates its model by Gauss–Legendre collocation
(:mod:`ocp.transcription`), which is A-stable and keeps every undamped mode's
amplitude, but gets a mode's *phase* right only if the grid resolves it.  A
mode of frequency ``omega`` on intervals of length ``h`` with ``d`` Gauss
points drifts in phase by about ``c_d (omega h)^(2d+1)`` per interval, with
``c_d = (d!)^2 / ((2d)! (2d+1)!)`` (the error of the diagonal Padé
approximant of ``exp``).  An unresolved mode is worse than a missing one: the
rest constraints then make the optimiser cancel a vibration the real arm does
not have.  So the default optimiser model keeps only the modes the grid can
resolve, and the default grid is the one that resolves them:

* the model is ``flexmanip.reduce_model(model, n_modes, at=[start, goal],
  formulation="floating_frame")``: the shaft angles plus the lowest free-shaft
  modes at both ends of the move, with floating-frame energies (cheap to
  evaluate, exact to second order in the deflections);
* the grid has the fewest intervals for which the model's highest mode drifts
  by less than ``PHASE_TOLERANCE`` over the move;
* ``n_modes`` is the largest number of modes per end whose grid keeps the NLP
  within ``STATE_INTERVAL_BUDGET`` (intervals times optimiser states), at
  least one.  For the paper arm (1 s move) that is two: the two ~50 Hz bending
  modes, which carry almost all of an unshaped move's residual (measured on
  the full model, minimum-jerk move, terminal modal amplitudes at the tip of
  link 2: 5.4e-5 and 1.2e-5 m for the two, 2.1e-7 and 1.6e-7 m for the next
  two, below 3.5e-8 m each above), on 87 intervals; a third mode per end
  (~190 Hz) would need ~300.  For the one-link test arm (0.5 s move) it is
  two, 50 and 140 Hz: with the first alone the second is left with ~1e-7 m.
"""

from __future__ import annotations

import math
import warnings
from typing import Sequence

import numpy as np

import flexmanip as fm

__all__ = ["PHASE_TOLERANCE", "STATE_INTERVAL_BUDGET", "default_optimizer_model", "highest_frequency",
           "phase_error", "resolving_intervals"]

#: largest phase drift [rad] of the optimiser model's highest mode over the move
PHASE_TOLERANCE = 1e-3
#: largest intervals x optimiser states of the default choice (the paper arm's 87 x 8 = 696 solves in ~2 s)
STATE_INTERVAL_BUDGET = 1000
# rank tolerance of the mode basis: start and goal modes closer than ~0.6 degree share one coordinate
_RANK_TOL = 1e-2


def phase_error(omega: float, h: float, degree: int) -> float:
    """Phase drift [rad] per interval of a free undamped mode under Gauss–Legendre collocation.

    Parameters
    ----------
    omega : float
        Natural frequency [rad/s].
    h : float
        Interval length [s].
    degree : int
        Gauss points per interval.

    Returns
    -------
    float
        ``c_d (omega h)^(2d+1)``, the leading term of ``arg R(i omega h) - omega h``.
    """
    d = int(degree)
    c = math.factorial(d) ** 2 / (math.factorial(2 * d) * math.factorial(2 * d + 1))
    return c * (omega * h) ** (2 * d + 1)


def resolving_intervals(omega_max: float, duration: float, degree: int, tolerance: float = PHASE_TOLERANCE,
                        minimum: int = 20, maximum: int = 400) -> int:
    """Fewest intervals over ``duration`` for which a mode of ``omega_max`` drifts less than ``tolerance``.

    Parameters
    ----------
    omega_max : float
        Highest natural frequency of the optimiser model [rad/s].
    duration : float
        Move time [s].
    degree : int
        Gauss points per interval.
    tolerance : float
        Phase drift allowed over the move [rad].
    minimum, maximum : int
        Bounds on the result.
    """
    for n in range(int(minimum), int(maximum) + 1):
        if n * phase_error(omega_max, duration / n, degree) <= tolerance:
            return n
    return int(maximum)


def default_optimizer_model(model: fm.FlexibleManipulator, start: Sequence[float], goal: Sequence[float],
                            n_modes: "int | None" = None, *, duration: float = 1.0,
                            degree: int = 6) -> fm.FlexibleManipulator:
    """The default optimiser model of a rest-to-rest move.

    Parameters
    ----------
    model : FlexibleManipulator
        The full model.
    start, goal : array_like (N,)
        Shaft angles at the ends of the move [rad].
    n_modes : int, optional
        Free-shaft modes kept per end configuration.  Default: the most whose
        resolving grid stays within :data:`STATE_INTERVAL_BUDGET` (at least 1).
    duration : float
        Move time [s] (for the grid).
    degree : int
        Gauss points per interval (for the grid).

    Returns
    -------
    FlexibleManipulator
        The model itself if it is rigid or already reduced, else its
        floating-frame reduction.
    """
    n_free = model.nq - model.nu
    if n_free == 0 or model.is_reduced:
        return model
    at = [np.asarray(start, float), np.asarray(goal, float)]

    def reduced(k: int) -> fm.FlexibleManipulator:
        with warnings.catch_warnings():
            # a free-shaft arm held under gravity may be unstable in its rigid motion: not a mode to keep
            warnings.simplefilter("ignore", RuntimeWarning)
            return fm.reduce_model(model, n_modes=k, at=at, formulation="floating_frame", rank_tol=_RANK_TOL,
                                   compile=False)

    if n_modes is not None:
        return reduced(min(int(n_modes), n_free))
    best = reduced(1)
    for k in range(2, n_free + 1):
        candidate = reduced(k)
        n = resolving_intervals(highest_frequency([candidate], at), duration, degree, maximum=10_000)
        if n * candidate.nx > STATE_INTERVAL_BUDGET:
            break
        best = candidate
    return best


def highest_frequency(models: Sequence[fm.FlexibleManipulator], configurations: Sequence[np.ndarray]) -> float:
    """Largest natural frequency [rad/s] of the models at rest at the configurations (0 if all are rigid)."""
    top = 0.0
    for m in models:
        if m.nq == m.nu:
            continue
        for theta in configurations:
            eq = fm.static_equilibrium(m, theta)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                w = fm.natural_frequencies(m, eq.x, eq.u)
            if w.size:
                top = max(top, float(w[-1]))
    return top
