"""The objective terms of a rest-to-rest problem, in one table.

Each term is a weight (a keyword of :class:`ocp.RestToRest`, with its default
for a fixed and for a free move time) and a dimensionless integrand evaluated
at each shooting node.  The collocation NLP (:mod:`ocp.transcription`) sums
``weight * h / duration * integrand`` over the nodes: the mean of the
integrand over the move, for any grid.  A new objective is one entry of
:data:`TERMS` (and, to reach users, the keyword in ``RestToRest``).

With a free move time the effort-like terms only regularise the
minimum-time objective, so their defaults are a thousand times smaller.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Sequence

import casadi as ca

__all__ = ["NodeQuantities", "ObjectiveTerm", "TERMS", "default_weights"]


@dataclass(frozen=True)
class NodeQuantities:
    """What an integrand may use at one shooting node (CasADi SX expressions and constants)."""

    tau: Any
    """Torque [N m]."""
    rate: Any
    """Torque rate [N m/s]."""
    acc: Any
    """Torque second derivative [N m/s^2]."""
    duration: float
    """The problem's nominal move time [s] (the scale of the rates)."""
    torque_norm: Any
    """Torque scale per joint [N m] (the limit where there is one)."""
    tip_norm: Any
    """Tip-deflection scale per link [m] (the unshaped move's peak)."""
    states: Sequence[tuple]
    """Per optimiser model ``(block, x_scaled)``: its :class:`ocp.transcription.ModelBlock` and node
    state in scaled units (``x = x_scaled * block.x_scale``)."""
    free_time: bool
    """Whether the move time is a variable."""


@dataclass(frozen=True)
class ObjectiveTerm:
    """One term of the objective: a weight and its integrand."""

    weight: str
    """Key in ``RestToRest.weights``."""
    keyword: str
    """The :class:`ocp.RestToRest` keyword that sets the weight."""
    fixed_time_default: float
    """Default weight with a fixed move time."""
    free_time_default: float
    """Default weight with ``free_time=True``."""
    integrand: Callable[[NodeQuantities], Any]
    """Dimensionless value at a node; its mean over the move is the term."""
    meaning: str
    """One line for the docs."""


def _tip(q: NodeQuantities) -> Any:
    return sum((ca.sumsqr(blk.tip(x * ca.DM(blk.x_scale)) / ca.DM(q.tip_norm)) for blk, x in q.states), ca.SX(0))


def _vibration(q: NodeQuantities) -> Any:
    # scaled torsional/elastic coordinates and all velocities of the free coordinates: a convex
    # quadratic that discourages exciting the structure and gives the reduced Hessian curvature
    total = ca.SX(0)
    for blk, x in q.states:
        free = [i for i in range(blk.nq) if i not in blk.theta_indices]
        idx = free + [blk.nq + i for i in free]
        if idx:
            total += ca.sumsqr(x[idx]) / len(idx)
    return total


TERMS: tuple[ObjectiveTerm, ...] = (
    ObjectiveTerm("effort", "effort", 1.0, 1e-3,
                  lambda q: ca.sumsqr(q.tau / ca.DM(q.torque_norm)), "mean squared torque / limit"),
    ObjectiveTerm("smoothness", "smoothness", 1e-1, 1e-4,
                  lambda q: ca.sumsqr(q.rate * q.duration / ca.DM(q.torque_norm)),
                  "mean squared torque rate * duration / limit"),
    ObjectiveTerm("curvature", "curvature", 1e-3, 1e-6,
                  lambda q: ca.sumsqr(q.acc * q.duration**2 / ca.DM(q.torque_norm)),
                  "mean squared torque second derivative * duration^2 / limit"),
    ObjectiveTerm("deflection", "deflection", 0.0, 0.0, _tip, "mean squared tip deflection / nominal deflection"),
    ObjectiveTerm("vibration", "vibration", 1e-2, 1e-2, _vibration,
                  "mean squared scaled torsional and elastic coordinates and their rates"),
    # the mean of 1 over the move, times T / duration: the move time relative to the nominal one
    ObjectiveTerm("time", "time_weight", 1.0, 1.0, lambda q: ca.SX(1.0) if q.free_time else ca.SX(0.0),
                  "move time / duration (free time only)"),
)


def default_weights(free_time: bool) -> dict:
    """The default weight of every term, by weight key."""
    return {t.weight: (t.free_time_default if free_time else t.fixed_time_default) for t in TERMS}
