"""Deprecated: the Radau integrator moved to :mod:`flexmanip.integrators.radau`.

Kept importable for code written against it (``butcher``, ``amplification``,
``library``, ``integrate``, ``SAMPLE_STEP``); ``tolerances(accuracy)`` is the
former per-level table.  Ask ``fm.simulate(..., accuracy=...)`` instead: the
package picks the integrator and its tolerances
(:func:`flexmanip.integrators.tolerances`).
"""

from __future__ import annotations

from . import _validate as _v
from .integrators.radau import SAMPLE_STEP, amplification, butcher, integrate, library

__all__ = ["amplification", "butcher", "library", "integrate", "tolerances", "ACCURACY", "SAMPLE_STEP"]

#: the former levels: relative tip-deflection error -> rtol (atol = rtol / 100) for integrator="radau"
ACCURACY = {1e-2: 1e-5, 1e-3: 3e-6, 1e-4: 1e-7, 1e-5: 1e-8}


def tolerances(accuracy: float) -> dict[str, float]:
    """Deprecated: ``rtol``/``atol`` for ``integrator="radau"`` per former accuracy level.

    Use ``fm.simulate(..., accuracy=accuracy)`` (or
    :func:`flexmanip.integrators.tolerances`).

    Parameters
    ----------
    accuracy : float
        Wanted relative tip-deflection error, in [1e-5, 1e-2]; rounded down to
        the next tabulated level (1e-2, 1e-3, 1e-4, 1e-5).

    Returns
    -------
    dict
        ``{"rtol": ..., "atol": ...}``.

    Raises
    ------
    ValueError
        If ``accuracy`` is not a number in [1e-5, 1e-2].
    """
    accuracy = _v.real("accuracy", accuracy, low=1e-5, high=1e-2)
    level = max(k for k in ACCURACY if k <= accuracy * (1 + 1e-12))
    rtol = ACCURACY[level]
    return {"rtol": rtol, "atol": rtol * 1e-2}
