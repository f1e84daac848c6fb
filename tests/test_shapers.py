"""Every input shaper meets its defining property on its residual-vibration curve.

Residual vibration (Singer & Seering 1990) of a mode (w, zeta) after impulses A_i at t_i:

    V(w) = exp(-zeta w t_n) |sum_i A_i exp(zeta w t_i) exp(i w_d t_i)|,   w_d = w sqrt(1 - zeta^2)

(1 for a single unit impulse).  It is evaluated here independently of
``Shaper.residual_vibration`` and checked against the definitions:

* ZV: V(omega) = 0;  ZVD: V(omega) = 0 and dV/dw(omega) = 0;
* EI (tolerance V_tol): V(omega) = V_tol, dV/dw(omega) = 0 (the hump sits on
  the design frequency), V = 0 at one frequency below and one above, and
  V <= V_tol between them; undamped, its 5 % insensitivity is the published
  0.40 omega (Singhose, Seering & Singer), with zeros at cos(pi w/omega) = -(1 - V)/(1 + V).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

import ocp

ZETAS = [0.0, 0.05, 0.1, 0.2]
W0 = 9.0


def residual(sh, w, zeta):
    wd = w * math.sqrt(1 - zeta**2)
    total = sum(A * math.exp(zeta * w * t) * complex(math.cos(wd * t), math.sin(wd * t))
                for A, t in zip(sh.amplitudes, sh.times))
    return math.exp(-zeta * w * sh.times[-1]) * abs(total)


def slope(sh, w, zeta, h=1e-6):
    return (residual(sh, w * (1 + h), zeta) - residual(sh, w * (1 - h), zeta)) / (2 * h * w)


@pytest.mark.parametrize("zeta", ZETAS)
def test_zv_and_zvd(zeta):
    zv, zvd = ocp.shaper("zv", W0, zeta), ocp.shaper("zvd", W0, zeta)
    for sh in (zv, zvd):
        assert sh.amplitudes.sum() == pytest.approx(1.0, abs=1e-14)
        assert np.all(sh.amplitudes > 0) and sh.times[0] == 0.0 and np.all(np.diff(sh.times) > 0)
    assert residual(zv, W0, zeta) < 1e-13
    assert residual(zvd, W0, zeta) < 1e-13
    # V = |.| has a kink at a simple zero: ZV grows linearly off it, ZVD (a double zero) quadratically
    for h in (1e-3, -1e-3):
        assert residual(zv, W0 * (1 + h), zeta) > 1e-3
        assert residual(zvd, W0 * (1 + h), zeta) < 1e-5


@pytest.mark.parametrize("tolerance", [0.05, 0.02])
@pytest.mark.parametrize("zeta", ZETAS)
def test_ei_defining_conditions(zeta, tolerance):
    sh = ocp.shaper("ei", W0, zeta, tolerance=tolerance)
    assert sh.amplitudes.sum() == pytest.approx(1.0, abs=1e-12)
    assert np.all(sh.amplitudes > 0) and sh.times[0] == 0.0 and np.all(np.diff(sh.times) > 0)
    assert residual(sh, W0, zeta) == pytest.approx(tolerance, abs=1e-10)
    assert abs(slope(sh, W0, zeta)) * W0 < 1e-6
    # the two zeros either side: minima of V, found independently on a grid and refined
    ws = np.linspace(0.5 * W0, 1.5 * W0, 4001)
    V = np.array([residual(sh, w, zeta) for w in ws])
    lo = ws[np.argmin(np.where(ws < W0, V, np.inf))]
    hi = ws[np.argmin(np.where(ws > W0, V, np.inf))]
    from scipy.optimize import minimize_scalar
    for guess in (lo, hi):
        m = minimize_scalar(lambda w: residual(sh, w, zeta), bracket=(guess - 0.01, guess, guess + 0.01))
        assert m.fun < 1e-7
    # between the zeros V stays under the tolerance (its maximum there is the design hump)
    inner = (ws >= lo) & (ws <= hi)
    assert V[inner].max() <= tolerance * (1 + 1e-6)
    # and the method agrees with this independent evaluation
    np.testing.assert_allclose(sh.residual_vibration(ws, zeta), V, atol=1e-12)


def test_ei_undamped_published_width_and_zeros():
    V = 0.05
    sh = ocp.shaper("ei", W0, 0.0, tolerance=V)
    np.testing.assert_allclose(sh.amplitudes, [(1 + V) / 4, (1 - V) / 2, (1 + V) / 4], rtol=1e-14)
    f = lambda w: residual(sh, w, 0.0) - V
    width = (brentq(f, 1.05 * W0, 1.3 * W0) - brentq(f, 0.7 * W0, 0.95 * W0)) / W0
    assert width == pytest.approx(0.40, abs=0.002)           # the published 5 % insensitivity of EI
    phi = math.acos(-(1 - V) / (1 + V))
    assert residual(sh, phi / math.pi * W0, 0.0) < 1e-12
    assert residual(sh, (2 - phi / math.pi) * W0, 0.0) < 1e-12


def test_ei_damped_is_continuous_at_zero_and_uses_tolerance():
    a = ocp.shaper("ei", W0, 0.0)
    b = ocp.shaper("ei", W0, 1e-6)
    np.testing.assert_allclose(b.amplitudes, a.amplitudes, atol=1e-5)
    np.testing.assert_allclose(b.times, a.times, rtol=1e-5)
    assert not np.allclose(ocp.shaper("ei", W0, 0.1, 0.02).amplitudes, ocp.shaper("ei", W0, 0.1, 0.05).amplitudes)
    # the middle impulse moves with zeta (it is not kept at the damped half period)
    sh = ocp.shaper("ei", W0, 0.1)
    Td = math.pi / (W0 * math.sqrt(1 - 0.01))
    assert abs(sh.times[1] - Td) > 1e-3 * Td


def test_ei_that_does_not_exist_is_refused():
    with pytest.raises(ValueError, match="no three-impulse EI shaper"):
        ocp.shaper("ei", W0, 0.9, tolerance=0.5)


@pytest.mark.parametrize("kind", ["zv", "zvd", "ei"])
def test_residual_vibration_method(kind):
    sh = ocp.shaper(kind, W0, 0.05)
    assert sh.residual_vibration(W0) == pytest.approx(residual(sh, W0, 0.05), abs=1e-14)
    assert sh.residual_vibration(2 * W0, 0.0) == pytest.approx(residual(sh, 2 * W0, 0.0), abs=1e-14)
    with pytest.raises(ValueError, match="omega"):
        sh.residual_vibration(-1.0)
    with pytest.raises(TypeError, match="zeta"):
        sh.residual_vibration(W0, "0.1")


def _published_ei_fit(zeta, V):
    """Singhose's published curve fit of the damped EI shaper (omega = 1), as printed in the literature:
    A1, A3 and t2 / T are polynomials in V and zeta; t3 = T, one damped period."""
    T = 2 * math.pi / math.sqrt(1 - zeta**2)
    a1 = 0.24968 + 0.24961 * V + (0.80008 + 1.23328 * V) * zeta + (0.49599 + 3.17316 * V) * zeta**2
    a3 = 0.25149 + 0.21474 * V + (-0.83249 + 1.41498 * V) * zeta + (0.85181 - 4.90094 * V) * zeta**2
    t2 = (0.4999 + (0.46159 + 8.57843 * V) * V * zeta + (4.26169 - 108.644 * V) * V * zeta**2
          + (1.75601 + 336.989 * V) * V * zeta**3)
    return np.array([a1, 1 - a1 - a3, a3]), np.array([0.0, t2 * T, T])


@pytest.mark.parametrize("zeta", ZETAS)
def test_ei_agrees_with_the_published_fit_and_beats_it(zeta):
    """The solved shaper is the one the published fit approximates (same conditions, same normalisation):
    amplitudes within 1e-3, times within 1.2 %.  The fit itself leaves 4.9..5.1 % at the design frequency,
    a hump off it (dV/dw up to 0.03 at zeta = 0.2) and 'zeros' of a few 1e-4; the solved one is exact."""
    A_fit, t_fit = _published_ei_fit(zeta, 0.05)
    sh = ocp.shaper("ei", 1.0, zeta, 0.05)
    np.testing.assert_allclose(sh.amplitudes, A_fit, atol=1e-3)
    np.testing.assert_allclose(sh.times, t_fit, rtol=0.012)
    fit = ocp.Shaper("ei", A_fit / A_fit.sum(), t_fit, 1.0, zeta)
    assert abs(residual(fit, 1.0, zeta) - 0.05) < 2e-3
    assert abs(residual(sh, 1.0, zeta) - 0.05) < 1e-10
