"""Hermite-cubic element against its textbook closed forms."""

import numpy as np
import pytest

from flexmanip import fem


@pytest.mark.parametrize("l", [0.25, 1.0, 3.7])
def test_mass_matrix_closed_form(l):
    rho = 1.4
    expected = rho * l / 420.0 * np.array([
        [156, 22 * l, 54, -13 * l],
        [22 * l, 4 * l**2, 13 * l, -3 * l**2],
        [54, 13 * l, 156, -22 * l],
        [-13 * l, -3 * l**2, -22 * l, 4 * l**2],
    ])
    np.testing.assert_allclose(fem.mass_matrix(l, rho), expected, rtol=1e-13, atol=1e-15)


@pytest.mark.parametrize("l", [0.25, 1.0, 3.7])
def test_stiffness_matrix_closed_form(l):
    EI = 270.0
    expected = EI / l**3 * np.array([
        [12, 6 * l, -12, 6 * l],
        [6 * l, 4 * l**2, -6 * l, 2 * l**2],
        [-12, -6 * l, 12, -6 * l],
        [6 * l, 2 * l**2, -6 * l, 4 * l**2],
    ])
    np.testing.assert_allclose(fem.stiffness_matrix(l, EI), expected, rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("l", [0.25, 1.0, 3.7])
def test_geometric_stiffness_closed_form(l):
    expected = 1.0 / (30.0 * l) * np.array([
        [36, 3 * l, -36, 3 * l],
        [3 * l, 4 * l**2, -3 * l, -l**2],
        [-36, -3 * l, 36, -3 * l],
        [3 * l, -l**2, -3 * l, 4 * l**2],
    ])
    np.testing.assert_allclose(fem.foreshortening_matrix(l), expected, rtol=1e-12, atol=1e-14)


def test_shape_functions_interpolate_nodes():
    l = 0.7
    N0, N1 = fem.shape_functions(0.0, l), fem.shape_functions(l, l)
    S0, S1 = fem.shape_slopes(0.0, l), fem.shape_slopes(l, l)
    np.testing.assert_allclose(N0, [1, 0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(N1, [0, 0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(S0, [0, 1, 0, 0], atol=1e-14)
    np.testing.assert_allclose(S1, [0, 0, 0, 1], atol=1e-14)
    # rigid-body motions are reproduced exactly: w = a + b x
    x = np.linspace(0, l, 7)
    a, b = 0.3, -1.2
    np.testing.assert_allclose(fem.shape_functions(x, l) @ [a, b, a + b * l, b], a + b * x, atol=1e-14)


def test_partial_foreshortening_matches_quadrature():
    """G(x) = int_0^x N'^T N' against a fine independent trapezoid rule."""
    l, xe = 0.4, 0.29
    xs = np.linspace(0.0, xe, 20001)
    S = fem.shape_slopes(xs, l)
    G = np.trapezoid(S[:, :, None] * S[:, None, :], xs, axis=0)
    np.testing.assert_allclose(fem.partial_foreshortening_matrix(xe, l), G, rtol=1e-7, atol=1e-9)


def test_gauss_points_exact_degree():
    x, w = fem.gauss_points(2.0, 6)
    for deg in range(12):
        assert np.isclose(np.sum(w * x**deg), 2.0 ** (deg + 1) / (deg + 1), rtol=1e-12)
