"""The default optimiser model and the shooting grid that resolves it.

Gauss–Legendre collocation (:mod:`ocp.transcription`) keeps every undamped mode's amplitude but gets its
*phase* right only where the grid resolves it: a mode ``omega`` drifts by about ``c_d (omega h)^(2d+1)``
per interval of length ``h`` with ``d`` Gauss points (``c_d = (d!)^2 / ((2d)! (2d+1)!)``, the error of the
diagonal Padé approximant of ``exp``).  An unresolved mode is worse than a missing one (the rest
constraints would make the optimiser cancel a vibration the real arm does not have), so:

* the model is ``flexmanip.reduce_model(model, n_modes, at=[start, goal], formulation="floating_frame")``:
  the shaft angles plus the lowest free-shaft modes at both ends of the move;
* the grid has the fewest intervals for which its highest mode drifts less than ``PHASE_TOLERANCE``;
* ``n_modes`` is the largest number of modes per end whose grid keeps the NLP within
  ``STATE_INTERVAL_BUDGET`` (intervals times optimiser states), at least one: the lowest bending modes,
  which carry almost all of an unshaped move's residual.  What the model leaves out is left to the
  smoothness of the torque (:mod:`ocp.transcription`).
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
    # a reduction on k modes per end has at least k elastic coordinates, and (Rayleigh-Ritz) its highest
    # frequency is at least the full model's k-th: the k whose grid cannot fit even so are not built
    full = _free_frequencies(model, at)
    k = 1
    while k < n_free and k < full.size and resolving_intervals(
            full[k], duration, degree, maximum=10_000) * 2 * (model.nu + k + 1) <= STATE_INTERVAL_BUDGET:
        k += 1
    for k in range(k, 1, -1):                 # the most modes whose own grid fits, else one
        candidate = reduced(k)
        n = resolving_intervals(highest_frequency([candidate], at), duration, degree, maximum=10_000)
        if n * candidate.nx <= STATE_INTERVAL_BUDGET:
            return candidate
    return reduced(1)


def _free_frequencies(model: fm.FlexibleManipulator, configurations: Sequence[np.ndarray]) -> np.ndarray:
    """The full model's free-shaft natural frequencies [rad/s], lowest over the configurations, ascending."""
    out = None
    for theta in configurations:
        eq = fm.static_equilibrium(model, theta)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            w = np.sort(fm.natural_frequencies(model, eq.x, eq.u))
        out = w if out is None else np.minimum(out[: w.size], w[: out.size])
    return np.zeros(0) if out is None else out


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
