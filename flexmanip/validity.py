"""The model's validity range: how far a link may bend before its second-order kinematics drift.

The links keep the axial foreshortening to second order (``-1/2 int w'^2``,
paper eqs. 11-13), and their transverse deflection ``w`` is a small-slope
coordinate.  At large deflection the model drifts from a geometrically exact
(inextensible elastica) beam.  Against the elastica of :func:`elastica`
(static cantilever under a tip load or its own weight) the tip deflection
error crosses 1 % at the same *tip slope* for both loads, so the range is a
bound on the tip slope of each link in its hub frame: :data:`TIP_SLOPE_LIMIT`
(measured by ``benchmarks/validity_range.py``; see the guide's *Modelling*
page).  Every :class:`~flexmanip.SimulationResult` carries a
:class:`Validity` (``res.validity``), and a run that leaves the range warns
with a :class:`ValidityWarning`.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np

from . import _validate as _v

__all__ = ["TIP_SLOPE_LIMIT", "Validity", "ValidityWarning", "assess", "elastica"]

#: Largest tip slope [rad] of a link (in its hub frame, the ``s{i}_{n}`` coordinate) at which the model's
#: tip deflection stays within 1 % of the elastica's: the smaller of the tip-load and own-weight crossings
#: measured by ``benchmarks/validity_range.py``, rounded down (about 10 % of the link length in deflection).
TIP_SLOPE_LIMIT = 0.148


class ValidityWarning(UserWarning):
    """A result leaves the range where the model's tip deflection is within 1 % of a geometrically exact beam."""


@dataclass(frozen=True)
class Validity:
    """Whether a result stays in the model's validity range (:data:`TIP_SLOPE_LIMIT`).

    Attributes
    ----------
    max_tip_slope : numpy.ndarray (N,)
        Largest ``|tip slope|`` of each link over the run [rad] (0 for a rigid
        link); NaN where it is not known (a reduced model without its model).
    max_tip_ratio : numpy.ndarray (N,)
        Largest ``|tip deflection| / L`` of each link over the run.
    limit : float
        The tip-slope limit [rad] (:data:`TIP_SLOPE_LIMIT`).
    within_validity : bool
        True when every link's ``max_tip_slope <= limit`` (and known).
    """

    max_tip_slope: np.ndarray
    max_tip_ratio: np.ndarray
    limit: float = TIP_SLOPE_LIMIT

    @property
    def within_validity(self) -> bool:
        """True when every link stays within the limit (False when a slope is unknown)."""
        s = np.asarray(self.max_tip_slope)
        return bool(np.all(np.isfinite(s)) and np.all(s <= self.limit))

    def message(self) -> str:
        """A sentence saying which links leave the range (empty when none does)."""
        s = np.asarray(self.max_tip_slope)
        bad = [i for i in range(s.size) if np.isfinite(s[i]) and s[i] > self.limit]
        if not bad:
            return ""
        parts = ", ".join(f"link {i + 1}: tip slope {s[i]:.3g} rad, tip deflection "
                          f"{100 * self.max_tip_ratio[i]:.3g} % of L" for i in bad)
        return (f"the run leaves the model's validity range ({parts}; limit {self.limit} rad): beyond it the "
                f"second-order kinematics put the tip deflection more than 1 % off a geometrically exact beam")


def _slope_columns(names: list[str], n_links: int) -> list[tuple[int | None, int | None]]:
    """(index of the tip deflection w{i}_{n}, index of the tip slope s{i}_{n}) of each link, None if rigid."""
    out = []
    for i in range(1, n_links + 1):
        ks = [int(n.split("_")[1]) for n in names if n.startswith(f"w{i}_") and n.count("_") == 1]
        if not ks:
            out.append((None, None))
            continue
        k = max(ks)
        out.append((names.index(f"w{i}_{k}"), names.index(f"s{i}_{k}")))
    return out


def assess(result: Any, *, warn: bool = True) -> Validity | None:
    """The validity of a result's run, warning with :class:`ValidityWarning` when it leaves the range.

    Parameters
    ----------
    result : SimulationResult
        The run (its ``x``, ``state_names``, ``params`` and, for a reduced
        model, ``model``).
    warn : bool, optional
        Emit the warning when the run leaves the range.

    Returns
    -------
    Validity or None
        None when the result has no parameters (the link lengths are unknown).
    """
    params = getattr(result, "params", None)
    if params is None or result.x.shape[0] == 0:
        return None
    n = params.n_links
    lengths = np.array([link.length for link in params.links])
    x, names = result.x, list(result.state_names)
    model = getattr(result, "model", None)
    if model is not None and getattr(model, "is_reduced", False):
        x, names = model.expand(x), list(model.full_model.state_names)
    slope, ratio = np.zeros(n), np.zeros(n)
    cols = _slope_columns(names, n)
    if getattr(result, "model_kind", "full") == "reduced" and names == list(result.state_names):
        slope[:], ratio[:] = math.nan, math.nan                  # a reduced run without its model
    else:
        with np.errstate(invalid="ignore"):
            for i, (iw, is_) in enumerate(cols):
                if iw is None:
                    continue
                w, s = x[:, iw], x[:, is_]
                ok = np.isfinite(w) & np.isfinite(s)
                slope[i] = float(np.max(np.abs(s[ok]))) if ok.any() else math.nan
                ratio[i] = float(np.max(np.abs(w[ok]))) / lengths[i] if ok.any() else math.nan
    v = Validity(slope, ratio)
    if warn and not v.within_validity and v.message():
        warnings.warn(v.message(), ValidityWarning, stacklevel=3)
    return v


def elastica(length: float, EI: float, tip_load: float = 0.0, distributed_load: float = 0.0
             ) -> tuple[float, float, float]:
    """Static inextensible elastica of a horizontal cantilever under vertical loads (the reference).

    Solves ``EI phi'' = -(P + q (L - s)) cos(phi)``, ``phi(0) = 0``,
    ``phi'(L) = 0`` for the slope angle ``phi(s)`` along the arc length
    ``s`` by shooting on ``phi'(0)`` (geometrically exact: no small-slope
    or foreshortening approximation), then ``y_tip = int sin(phi) ds``.

    Parameters
    ----------
    length : float
        Beam length L [m] (> 0).
    EI : float
        Flexural rigidity [N m^2] (> 0).
    tip_load : float
        Vertical tip force P [N] (>= 0).
    distributed_load : float
        Weight per length q [N/m] (>= 0).

    Returns
    -------
    y_tip, x_tip, tip_slope : float
        Transverse deflection [m], axial position of the tip [m] and the tip's slope angle [rad].
    """
    from scipy.integrate import solve_ivp
    from scipy.optimize import brentq

    L = _v.positive("length", length)
    EI = _v.positive("EI", EI)
    P = _v.real("tip_load", tip_load, low=0.0, high=1e12)
    q = _v.real("distributed_load", distributed_load, low=0.0, high=1e12)
    if P == 0.0 and q == 0.0:
        return 0.0, L, 0.0

    def rhs(s: float, z: np.ndarray) -> list[float]:          # z = (phi, phi', x, y)
        return [z[1], -(P + q * (L - s)) * math.cos(z[0]) / EI, math.cos(z[0]), math.sin(z[0])]

    def end(k0: float) -> np.ndarray:
        return solve_ivp(rhs, (0.0, L), [0.0, k0, 0.0, 0.0], rtol=1e-12, atol=1e-14 * max(L, 1.0)).y[:, -1]

    # phi'(0) = M(0)/EI lies between 0 and the small-slope root moment (cos(phi) <= 1 shortens the arms)
    k_max = (P * L + q * L * L / 2) / EI
    k0 = brentq(lambda k: end(k)[1], 0.0, k_max * (1 + 1e-9), xtol=1e-15 * max(k_max, 1.0))
    z = end(k0)
    return float(z[3]), float(z[2]), float(z[0])
