"""Hermite-cubic Euler–Bernoulli beam element.

Element of length ``l``, local coordinate ``x`` in ``[0, l]``, nodal
coordinates ``d = [w_a, s_a, w_b, s_b]`` (deflection and slope at the two
nodes).  The transverse deflection is ``w(x) = N(x) @ d`` (paper eq. 15).

All matrices are computed by exact integration of the shape-function
polynomials, so they hold to rounding for any element length; the closed forms
are in the tests.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.polynomial import Polynomial

__all__ = [
    "shape_polynomials",
    "shape_functions",
    "shape_slopes",
    "mass_matrix",
    "stiffness_matrix",
    "foreshortening_matrix",
    "partial_foreshortening_matrix",
    "gauss_points",
]


def shape_polynomials(l: float) -> tuple[Polynomial, ...]:
    """The four Hermite cubics as polynomials in ``x`` on ``[0, l]``.

    ``N1 = 1 - 3 xi^2 + 2 xi^3``, ``N2 = l (xi - 2 xi^2 + xi^3)``,
    ``N3 = 3 xi^2 - 2 xi^3``, ``N4 = l (xi^3 - xi^2)`` with ``xi = x / l``.
    """
    xi = Polynomial([0.0, 1.0 / l])
    return (
        1 - 3 * xi**2 + 2 * xi**3,
        l * (xi - 2 * xi**2 + xi**3),
        3 * xi**2 - 2 * xi**3,
        l * (xi**3 - xi**2),
    )


def shape_functions(x: float | np.ndarray, l: float) -> np.ndarray:
    """Values ``N(x)``, shape ``(..., 4)``."""
    return np.stack([p(np.asarray(x, float)) for p in shape_polynomials(l)], axis=-1)


def shape_slopes(x: float | np.ndarray, l: float) -> np.ndarray:
    """Slopes ``N'(x)``, shape ``(..., 4)``."""
    return np.stack([p.deriv()(np.asarray(x, float)) for p in shape_polynomials(l)], axis=-1)


def _integral_of_products(a: tuple[Polynomial, ...], upper: float) -> np.ndarray:
    """``int_0^upper a_i(x) a_j(x) dx`` as a 4x4 matrix, exactly."""
    out = np.empty((4, 4))
    for i in range(4):
        for j in range(4):
            antideriv = (a[i] * a[j]).integ()
            out[i, j] = antideriv(upper) - antideriv(0.0)
    return out


def mass_matrix(l: float, rho: float = 1.0) -> np.ndarray:
    """Consistent mass matrix ``rho int N^T N dx`` (closed form ``rho l/420 [...]``)."""
    return rho * _integral_of_products(shape_polynomials(l), l)


def stiffness_matrix(l: float, EI: float = 1.0) -> np.ndarray:
    """Bending stiffness matrix ``EI int N''^T N'' dx`` (closed form ``EI/l^3 [...]``)."""
    second = tuple(p.deriv(2) for p in shape_polynomials(l))
    return EI * _integral_of_products(second, l)


def partial_foreshortening_matrix(x: float, l: float) -> np.ndarray:
    """``G(x) = int_0^x N'^T N' dxi``: foreshortening up to ``x`` is ``d^T G(x) d / 2``.

    The axial shortening of an inextensible beam (paper eq. 13) is
    ``delta(x) = 1/2 int_0^x (w')^2``.
    """
    first = tuple(p.deriv() for p in shape_polynomials(l))
    return _integral_of_products(first, x)


def foreshortening_matrix(l: float) -> np.ndarray:
    """``G(l) = int_0^l N'^T N' dx`` (the geometric-stiffness matrix, closed form ``1/(30 l) [...]``)."""
    return partial_foreshortening_matrix(l, l)


@lru_cache(maxsize=None)
def _leggauss(n: int) -> tuple[np.ndarray, np.ndarray]:
    return np.polynomial.legendre.leggauss(n)


def gauss_points(l: float, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss–Legendre points and weights on ``[0, l]``; exact for degree ``2n - 1``."""
    xi, w = _leggauss(n)
    return 0.5 * l * (xi + 1.0), 0.5 * l * w
