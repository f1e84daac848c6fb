"""The model's validity range (flexmanip.validity): the reference, the measured limit, the warning.

The reference is an inextensible elastica (geometrically exact) checked here on
its own: against Bisshopp & Drucker's large-deflection cantilever (1945), an
independent elliptic-integral quadrature, and the small-load beam formulas.
The limit TIP_SLOPE_LIMIT is then checked to be where the model's static tip
deflection crosses 1 % against it (tip load and own weight), and the warning
and ``res.validity`` to fire at that limit and not below it, on the paper arm
and on one ten times softer.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

import flexmanip as fm
from flexmanip.validity import TIP_SLOPE_LIMIT, ValidityWarning, assess, elastica

G = 9.81


# --------------------------------------------------------------------------
# the reference, checked on its own
# --------------------------------------------------------------------------
def _elliptic_tip_load(alpha: float) -> tuple[float, float]:
    """(y_tip / L, tip slope) for P L^2 / EI = alpha by quadrature of the first integral
    EI phi'^2 / 2 = P (sin phi_L - sin phi) (independent of the shooting in flexmanip.validity)."""
    def arc(phi_l, f):
        # phi = phi_L - u^2 removes the inverse-square-root singularity at the tip
        # (sin(phi_L) - sin(phi_L - u^2) written as a product: no cancellation near the tip)
        g = lambda u: 2 * u * f(phi_l - u * u) / math.sqrt(
            4 * alpha * math.cos(phi_l - u * u / 2) * math.sin(u * u / 2)) \
            if u > 0 else 2 * f(phi_l) / math.sqrt(2 * alpha * math.cos(phi_l))
        return quad(g, 0.0, math.sqrt(phi_l), limit=200, epsabs=1e-13)[0]
    phi_l = brentq(lambda p: arc(p, lambda _: 1.0) - 1.0, 1e-6, math.pi / 2 - 1e-9, xtol=1e-15)
    return arc(phi_l, math.sin), phi_l


def test_elastica_matches_bisshopp_drucker():
    # Bisshopp & Drucker (1945), P L^2 / EI = 1: vertical tip deflection 0.30172 L, tip slope 26.43 deg
    y, x, phi = elastica(1.0, 1.0, tip_load=1.0)
    assert y == pytest.approx(0.30172, abs=1e-5)
    assert phi == pytest.approx(math.radians(26.43), abs=2e-4)
    assert 1.0 - x == pytest.approx(0.05643, abs=1e-4)


@pytest.mark.parametrize("alpha", [0.3, 1.0, 3.0])
def test_elastica_shooting_agrees_with_the_elliptic_integral(alpha):
    y, _, phi = elastica(2.0, 5.0, tip_load=alpha * 5.0 / 4.0)
    y_ref, phi_ref = _elliptic_tip_load(alpha)
    assert y / 2.0 == pytest.approx(y_ref, rel=1e-8)
    assert phi == pytest.approx(phi_ref, rel=1e-8)


def test_elastica_small_load_limits():
    L, EI = 0.5, 270.0
    assert elastica(L, EI, tip_load=1e-3)[0] == pytest.approx(1e-3 * L**3 / (3 * EI), rel=1e-6)
    assert elastica(L, EI, distributed_load=1e-3)[0] == pytest.approx(1e-3 * L**4 / (8 * EI), rel=1e-6)


# --------------------------------------------------------------------------
# the limit is where the model's error crosses 1 %
# --------------------------------------------------------------------------
def _cantilever(kind: str, load: float, EI: float = 270.0, L: float = 0.5):
    """(model tip deflection, model tip slope, elastica tip deflection): static, horizontal, shaft held."""
    P, q = (load, 0.0) if kind == "tip" else (0.0, load)
    link = fm.LinkParams(length=L, mass_per_length=max(q / G, 1e-9), EI=EI, n_elements=2)
    m = fm.FlexibleManipulator(fm.ManipulatorParams.uniform(1, link, fm.JointParams(), fm.Payload(mass=P / G),
                                                             gravity=G), compile=False)
    eq = fm.static_equilibrium(m, [0.0])
    return -float(m.tip_deflection(eq.x)[0]), -float(eq.x[m.coordinate_names.index("s1_2")]), \
        elastica(L, EI, P, q)[0]


@pytest.mark.parametrize("kind, scale", [("tip", 270.0 / 0.5**2), ("distributed", 270.0 / 0.5**3)])
def test_limit_is_where_the_tip_deflection_error_crosses_one_percent(kind, scale):
    def at_slope(slope):
        a = brentq(lambda a: _cantilever(kind, a * scale)[1] - slope, 0.01, 3.0, xtol=1e-10)
        w, _, y = _cantilever(kind, a * scale)
        return (w - y) / y
    below, at, above = at_slope(0.5 * TIP_SLOPE_LIMIT), at_slope(TIP_SLOPE_LIMIT), at_slope(1.03 * TIP_SLOPE_LIMIT)
    assert 0 < below < 0.3e-2
    assert 0.95e-2 < at < 1e-2          # the limit sits just inside the 1 % crossing
    assert above > 1e-2


# --------------------------------------------------------------------------
# the result says so, at the limit and not below, on the paper arm and a 10x softer one
# --------------------------------------------------------------------------
def _arm(soft: bool) -> fm.ManipulatorParams:
    p = fm.ManipulatorParams.paper(payload=True)
    return p.with_links(EI=27.0) if soft else p


def _rest_result(params: fm.ManipulatorParams, payload: float):
    m = fm.FlexibleManipulator(dataclasses.replace(params, payload=fm.Payload(payload, 1.6e-3)), compile=False)
    eq = fm.static_equilibrium(m, [0.0, 0.0])
    return m, eq


def _payload_at_slope(params: fm.ManipulatorParams, slope: float) -> float:
    def s1(mass):
        m, eq = _rest_result(params, mass)
        return abs(float(eq.x[m.coordinate_names.index("s1_2")])) - slope
    return brentq(s1, 0.0, 100.0 * params.links[0].EI / 270.0, xtol=1e-9)       # kg: far beyond the limit


@pytest.mark.parametrize("soft", [False, True], ids=["paper", "ten_times_softer"])
def test_validity_fires_at_the_limit_and_not_below(soft):
    params = _arm(soft)
    for factor, inside in ((0.99, True), (1.01, False)):
        m, eq = _rest_result(params, _payload_at_slope(params, factor * TIP_SLOPE_LIMIT))
        x = np.vstack([eq.x, eq.x])
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            res = fm.SimulationResult(np.array([0.0, 0.01]), x, np.vstack([eq.u, eq.u]), m.state_names,
                                      m.params, model=m)
        fired = [w for w in caught if issubclass(w.category, ValidityWarning)]
        assert res.validity.within_validity is inside
        assert res.validity.max_tip_slope[0] == pytest.approx(factor * TIP_SLOPE_LIMIT, rel=1e-6)
        assert bool(fired) is not inside
        if fired:
            assert "link 1" in str(fired[0].message) and "validity range" in str(fired[0].message)


def test_a_simulation_that_bends_too_far_warns():
    # the softer arm, held at rest under a payload beyond the limit: simulate's own result says so
    params = _arm(True)
    m, eq = _rest_result(params, _payload_at_slope(params, 1.05 * TIP_SLOPE_LIMIT))
    with pytest.warns(ValidityWarning, match="link 1"):
        res = fm.simulate(m, np.linspace(0.0, 0.002, 3), fm.Constant(eq.u), x0=eq.x)
    assert res.success and not res.validity.within_validity


def test_small_motion_is_within_and_silent():
    m = fm.FlexibleManipulator(fm.ManipulatorParams.paper(payload=True), compile=False)
    with warnings.catch_warnings():
        warnings.simplefilter("error", ValidityWarning)
        res = fm.simulate(m, np.linspace(0.0, 0.01, 3))
    assert res.validity.within_validity
    assert res.validity.limit == TIP_SLOPE_LIMIT
    assert np.all(res.validity.max_tip_ratio >= 0)


def test_rigid_links_and_results_without_params():
    p = fm.ManipulatorParams.paper().with_links(n_elements=0)
    m = fm.FlexibleManipulator(p, compile=False)
    res = fm.simulate(m, np.linspace(0.0, 0.01, 3))
    assert res.validity.within_validity and np.all(res.validity.max_tip_slope == 0)
    bare = fm.SimulationResult(res.t, res.x, res.u, res.state_names)
    assert bare.validity is None and assess(bare) is None


def test_elastica_refuses_bad_input():
    with pytest.raises(ValueError, match="length"):
        elastica(-1.0, 1.0, 1.0)
    with pytest.raises(TypeError, match="tip_load"):
        elastica(1.0, 1.0, "1")
    with pytest.raises(ValueError, match="distributed_load"):
        elastica(1.0, 1.0, 0.0, -1.0)
