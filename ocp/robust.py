"""One torque profile for several payload masses (robust rest-to-rest)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Sequence

import numpy as np

import flexmanip as fm
from flexmanip import _validate as _v

from .problem import RestToRest

__all__ = ["robust_rest_to_rest"]


def _check_options(options: dict) -> None:
    """``**options`` must be keywords of :class:`RestToRest`; ``optimizer_model`` is this function's job."""
    import inspect

    params = inspect.signature(RestToRest.__init__).parameters
    allowed = [n for n, q in params.items() if q.kind is inspect.Parameter.KEYWORD_ONLY]
    own = {n: "the positional argument" for n, q in params.items()
           if q.kind is inspect.Parameter.POSITIONAL_OR_KEYWORD and n != "self"}
    own["optimizer_model"] = "payload_masses (one optimiser copy per mass)"
    try:
        _v.check_options("options", options, [a for a in allowed if a not in own], own)
    except ValueError as exc:
        raise TypeError(f"robust_rest_to_rest: {exc}") from None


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
    _v.instance("model", model, fm.FlexibleManipulator, what="a flexmanip.FlexibleManipulator")
    masses = list(_v.real_array("payload_masses", payload_masses, (None,), low=0.0,
                                shape_text="(n,) (payload masses [kg])"))
    if not masses:
        raise ValueError("payload_masses must hold at least one mass [kg], got none")
    if stiffening is not None:
        stiffening = _v.boolean("stiffening", stiffening)
    _check_options(options)
    p = model.params
    if stiffening is not None:
        p = dataclasses.replace(p, stiffening=stiffening)
    nominal = p.payload.mass
    others = [m for m in dict.fromkeys(masses) if not np.isclose(m, nominal)]
    models = [fm.FlexibleManipulator(p)] + [
        fm.FlexibleManipulator(dataclasses.replace(p, payload=dataclasses.replace(p.payload, mass=m)))
        for m in others]
    return RestToRest(model, start, goal, duration, intervals, torque_limit, optimizer_model=models, **options)
