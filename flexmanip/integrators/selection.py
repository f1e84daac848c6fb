"""Accuracy, not tolerance: which integrator runs, and with which tolerances.

A user asks for a relative tip-deflection error (``accuracy``: the largest
tip-deflection error over the run divided by the largest tip deflection); the
tolerances that deliver it differ per integrator (CVODES's step is held by
stability, Radau's by the error test).  :data:`DELIVERED` holds, per
integrator, the error each ``rtol`` delivered on the benchmark problems (the
worst over the meshes, ``benchmarks/work_precision.py``, which re-measures
it); :func:`tolerances` inverts it, aiming at the middle of
``[accuracy / 3, accuracy]`` (CVODES and IDAS are more accurate than that at
loose accuracies: their step is held by stability).
``"auto"`` is Radau IIA in C wherever a C compiler works (fastest at every
accuracy measured), else CVODES, with one warning per model (none where the
user switched compilation off).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import _validate as _v
from ..model import FlexibleManipulator

__all__ = ["INTEGRATORS", "DEFAULT_ACCURACY", "ACCURACY_RANGE", "DELIVERED", "Choice", "choose", "tolerances",
           "radau_blocker"]

#: the integrators ``fm.simulate`` knows; ``"auto"`` picks one of the others
INTEGRATORS = ("auto", "cvodes", "idas", "radau")

#: the accuracy of a simulation nobody asked a figure of: tip deflections to 3e-5 of their peak and the
#: paper study's 460 Hz joint vibration kept to within 5 % of its amplitude (benchmarks/sim_paper.py)
DEFAULT_ACCURACY = 3e-5

#: accuracies ``tolerances`` accepts (below the measured span of :data:`DELIVERED` extrapolated, to
#: at most :data:`MIN_RTOL`)
ACCURACY_RANGE = (1e-9, 1e-2)

#: tightest tolerance handed to an integrator (double precision)
MIN_RTOL = 1e-13

#: ``atol = ATOL_RATIO * rtol`` for every integrator (the states are O(1e-3..1) in SI units)
ATOL_RATIO = 1e-2

#: integrator -> {elements per link: ((rtol, delivered relative tip error), ...)}, rtol decreasing, on
#: the paper arm (hanging, payload, tau = (2, 1) sin 4 pi t, 1 s, against CVODES at rtol 1e-11;
#: benchmarks/work_precision.py --rtol).  A model uses the row of the largest measured mesh not finer
#: than its own (finer meshes have higher modes that Radau resolves only at tighter tolerances).
#: CVODES and IDAS were measured on 2 elements: their step is held by the highest mode, not by the
#: tolerance, so they deliver no error above ~3e-5 at any rtol (their loosest entry is the cheapest
#: setting measured)
DELIVERED: dict[str, dict[int, tuple[tuple[float, float], ...]]] = {
    "radau": {
        2: ((1e-4, 2.3e-3), (3e-5, 4.5e-4), (1e-5, 1.1e-4), (5e-6, 6.1e-5), (3e-6, 4.1e-5), (2e-6, 2.5e-5),
            (1e-6, 1.0e-5), (3e-7, 2.4e-6), (1e-7, 6.6e-7), (3e-8, 2.5e-7), (1e-8, 1.5e-7), (1e-9, 3.4e-8),
            (1e-10, 2.2e-9)),
        4: ((1e-4, 3.1e-3), (3e-5, 6.9e-4), (1e-5, 1.1e-4), (5e-6, 5.9e-5), (3e-6, 4.2e-5), (2e-6, 3.1e-5),
            (1e-6, 1.7e-5), (3e-7, 6.1e-6), (1e-7, 3.0e-6), (3e-8, 2.1e-6), (1e-8, 1.6e-6), (1e-9, 2.8e-7),
            (1e-10, 2.7e-8), (1e-11, 1.5e-9), (1e-12, 1.9e-10)),
    },
    "cvodes": {2: ((1e-5, 3.8e-5), (1e-6, 1.2e-5), (1e-7, 5.0e-7), (1e-8, 8.9e-8), (1e-9, 1.3e-8),
                   (1e-10, 1.7e-9))},
    "idas": {2: ((1e-4, 2.0e-3), (1e-6, 2.6e-5), (1e-7, 1.1e-6), (1e-8, 1.9e-7))},   # rtol 1e-5: 2.2e-5
}


def _row(integrator: str, n_elements: "int | None") -> np.ndarray:
    rows = DELIVERED[integrator]
    n = min(rows) if n_elements is None else max([k for k in rows if k <= n_elements] or [min(rows)])
    return np.array(rows[n])


#: why Radau does not run on a model built with ``compile=False`` (or ``FLEXMANIP_NO_COMPILE=1``):
#: ``"auto"`` then uses CVODES without a warning
SWITCHED_OFF = "compilation is switched off"

#: aim at the geometric middle of [accuracy / 3, accuracy]
_AIM = 1.0 / math.sqrt(3.0)


@dataclass(frozen=True)
class Choice:
    """The integrator that runs and its settings.

    Attributes
    ----------
    integrator : str
        ``"radau"``, ``"cvodes"`` or ``"idas"``.
    rtol, atol : float
        Its tolerances.
    accuracy : float or None
        The relative tip-deflection error asked for (None: expert tolerances).
    fallback : str or None
        Why another integrator than the one asked for runs (None if it is the one).
    """

    integrator: str
    rtol: float
    atol: float
    accuracy: "float | None"
    fallback: "str | None" = None


def tolerances(integrator: str, accuracy: float, n_elements: "int | None" = None) -> dict[str, float]:
    """``rtol``/``atol`` with which ``integrator`` delivers a relative tip-deflection error of ``accuracy``.

    Parameters
    ----------
    integrator : {"radau", "cvodes", "idas"}
        The integrator.
    accuracy : float
        Wanted relative tip-deflection error, in :data:`ACCURACY_RANGE`.
    n_elements : int, optional
        Largest number of elements per link of the model (selects the
        :data:`DELIVERED` row; default the coarsest measured mesh).

    Returns
    -------
    dict
        ``{"rtol": ..., "atol": ...}``: log-log interpolation in :data:`DELIVERED`
        aiming at ``accuracy / sqrt(3)``; the loosest measured ``rtol`` where the
        integrator is more accurate than asked at any setting.
    """
    kind = _v.choice("integrator", integrator, INTEGRATORS[1:])
    a = _v.positive("accuracy", accuracy)
    lo, hi = ACCURACY_RANGE
    if not lo <= a <= hi:
        raise ValueError(f"accuracy must be a relative tip-deflection error in [{lo:g}, {hi:g}], got {accuracy!r}")
    table = _row(kind, n_elements)
    log_r, log_e = np.log(table[:, 0]), np.log(table[:, 1])      # both decreasing
    aim = math.log(a * _AIM)
    if aim >= log_e[0]:
        rtol = float(table[0, 0])
    elif aim < log_e[-1]:               # beyond the measured span: the slope of its tightest decade
        slope = (log_r[-1] - log_r[-2]) / (log_e[-1] - log_e[-2])
        rtol = max(float(np.exp(log_r[-1] + slope * (aim - log_e[-1]))), MIN_RTOL)
    else:
        rtol = float(np.exp(np.interp(aim, log_e[::-1], log_r[::-1])))
    return {"rtol": rtol, "atol": rtol * ATOL_RATIO}


def accuracy_of(integrator: str, rtol: float, n_elements: "int | None" = None) -> float:
    """The relative tip-deflection error ``rtol`` delivered with ``integrator`` (:data:`DELIVERED`)."""
    table = _row(integrator, n_elements)
    log_r, log_e = np.log(table[:, 0]), np.log(table[:, 1])
    return float(np.exp(np.interp(math.log(rtol), log_r[::-1], log_e[::-1])))


def radau_blocker(model: FlexibleManipulator) -> "str | None":
    """Why Radau cannot run on ``model`` (it needs a working C compiler), or None if it can.

    A failed compilation is remembered on the model, so that it is tried once.
    """
    from ..codegen import find_compiler

    if find_compiler() is None:
        return "no C compiler was found"
    if not getattr(model, "_compile_enabled", True):
        return SWITCHED_OFF
    failed = model.cache.get("integrators.radau_failed", lambda: _try_compile(model))
    return failed or None


def _try_compile(model: FlexibleManipulator) -> str:
    from .radau import library

    try:
        library(model)
    except RuntimeError as exc:
        return f"its compilation failed ({str(exc).splitlines()[0]})"
    return ""


def _warn_once(model: FlexibleManipulator, asked: str, why: str, used: str) -> None:
    """One :class:`~flexmanip.codegen.CompilationWarning` per model and reason."""
    from ..codegen import CompilationWarning

    seen = model.cache.get("integrators.warned", set)
    if why in seen:
        return
    seen.add(why)
    warnings.warn(f"flexmanip: integrator={asked!r} would run Radau IIA compiled to C, but {why}; "
                  f"using {used} for this model (same accuracy, slower)", CompilationWarning, stacklevel=4)


def choose(model: FlexibleManipulator, integrator: Any = "auto", accuracy: Any = None, rtol: Any = None,
           atol: Any = None, *, radau_ok: bool = True) -> Choice:
    """The integrator and tolerances of a run (the one place ``simulate*`` decide them).

    Parameters
    ----------
    model : FlexibleManipulator
        The arm.
    integrator : {"auto", "radau", "cvodes", "idas"}
        ``"auto"``: Radau where it compiles, else CVODES.
    accuracy : float, optional
        Wanted relative tip-deflection error (default :data:`DEFAULT_ACCURACY`).
    rtol, atol : float, optional
        Expert tolerances of a named integrator (not with ``accuracy``).  Given
        with ``integrator="auto"`` they are CVODES's (what they always meant).
    radau_ok : bool
        False where the run cannot use Radau (a feedback law in the loop).

    Returns
    -------
    Choice
    """
    kind = _v.choice("integrator", integrator, INTEGRATORS)
    n_el = max((link.n_elements for link in model.params.links), default=0)
    expert = rtol is not None or atol is not None
    if expert and accuracy is not None:
        raise ValueError("accuracy: give accuracy= (the package picks the tolerances) or rtol=/atol= "
                         "(expert tolerances of a named integrator), not both")
    if expert:
        r = _v.positive("rtol", 1e-6 if rtol is None else rtol)
        a = _v.positive("atol", r * ATOL_RATIO if atol is None else atol)
        if kind == "auto":
            kind = "cvodes"
        if kind == "radau" and not radau_ok:
            return Choice("cvodes", r, a, None, "the run has a feedback law (CVODES integrates it)")
        if kind == "radau":
            why = radau_blocker(model)
            if why is not None:
                _warn_once(model, integrator, why, "cvodes")
                # what this rtol means for Radau, delivered by CVODES
                acc = min(max(accuracy_of("radau", r, n_el), ACCURACY_RANGE[0]), ACCURACY_RANGE[1])
                tol = tolerances("cvodes", acc, n_el)
                return Choice("cvodes", tol["rtol"], tol["atol"], None, why)
        return Choice(kind, r, a, None)
    acc = DEFAULT_ACCURACY if accuracy is None else accuracy
    tolerances("radau", acc)                       # validates accuracy (same range for all)
    acc = float(acc)
    fallback = None
    if kind in ("auto", "radau"):
        if not radau_ok:
            kind, fallback = "cvodes", None if integrator == "auto" else "the run has a feedback law"
        else:
            why = radau_blocker(model)
            if why is None:
                kind = "radau"
            else:
                if integrator == "radau" or why != SWITCHED_OFF:      # a user who switched it off knows
                    _warn_once(model, integrator, why, "cvodes")
                kind, fallback = "cvodes", why
    tol = tolerances(kind, acc, n_el)
    return Choice(kind, tol["rtol"], tol["atol"], acc, fallback)
