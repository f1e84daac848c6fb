"""One torque profile for several payload masses (robust rest-to-rest)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Sequence

import numpy as np

import flexmanip as fm

from .problem import RestToRest

__all__ = ["robust_rest_to_rest"]


def robust_rest_to_rest(model: fm.FlexibleManipulator, start: Any, goal: Any, duration: float,
                        intervals: int = 50, torque_limit: Any = math.inf, *,
                        payload_masses: Sequence[float], stiffening: bool | None = None,
                        **options: Any) -> RestToRest:
    """A :class:`RestToRest` problem whose torque serves every payload mass.

    The optimiser integrates one copy of the arm per payload mass, all driven
    by the same torque.  The copy with the nominal payload (``model``'s) must
    end exactly at ``goal``; the others must end at rest (elastic and
    torsional coordinates static, every velocity zero) at whatever shaft
    angles the common torque brings them to (their rigid motion differs, so
    demanding the same end angle would be over-constrained).

    Parameters
    ----------
    model : FlexibleManipulator
        The nominal arm.
    start, goal, duration, intervals, torque_limit
        As for :class:`RestToRest`.
    payload_masses : sequence of float
        Payload masses [kg] (>= 0); the nominal one is added if missing.
    stiffening : bool, optional
        Geometric stiffening of the optimiser copies (default: as ``model``).
    **options
        Further :class:`RestToRest` options.
    """
    if not isinstance(model, fm.FlexibleManipulator):
        raise TypeError(f"model must be a flexmanip.FlexibleManipulator, got {type(model).__name__}")
    try:
        masses = [float(m) for m in payload_masses]
    except (TypeError, ValueError):
        raise TypeError(f"payload_masses must be a sequence of masses [kg], got {payload_masses!r}") from None
    if not masses or any(not (m >= 0 and math.isfinite(m)) for m in masses):
        raise ValueError(f"payload_masses must be finite masses >= 0 kg, got {payload_masses!r}")
    p = model.params
    if stiffening is not None:
        p = dataclasses.replace(p, stiffening=bool(stiffening))
    nominal = p.payload.mass
    others = [m for m in dict.fromkeys(masses) if not np.isclose(m, nominal)]
    models = [fm.FlexibleManipulator(p)] + [
        fm.FlexibleManipulator(dataclasses.replace(p, payload=dataclasses.replace(p.payload, mass=m)))
        for m in others]
    return RestToRest(model, start, goal, duration, intervals, torque_limit, optimizer_model=models, **options)
