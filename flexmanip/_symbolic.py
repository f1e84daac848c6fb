"""Small symbolic linear-algebra helpers for the model's SX expressions.

``casadi.solve(M, f)`` on a dense symbolic ``M`` expands a QR factorisation
into the expression graph.  The mass matrix is symmetric positive definite, so
an unpivoted LDL^T factorisation (no square roots, about n^3/6 multiply-adds)
is both stable and cheaper; :func:`spd_solve` writes it out in SX.
"""

from __future__ import annotations

import casadi as ca

__all__ = ["ldl_apply", "ldl_factor", "spd_solve"]


def ldl_factor(M: ca.SX) -> tuple[ca.SX, ca.SX]:
    """Unpivoted LDL^T factorisation of a symmetric positive definite ``M``.

    Returns ``(L, D)``: ``L`` unit lower triangular (n x n, only the strict
    lower triangle is stored, the rest is structurally zero), ``D`` (n x 1).
    Only the lower triangle of ``M`` is read.
    """
    M = ca.SX(M)
    n = M.shape[0]
    if M.shape != (n, n):
        raise ValueError(f"ldl_factor: M must be square, got {M.shape}")
    L = [[None] * n for _ in range(n)]
    D = [None] * n
    for j in range(n):
        d = M[j, j]
        for k in range(j):
            d = d - L[j][k] * L[j][k] * D[k]
        D[j] = d
        for i in range(j + 1, n):
            lij = M[i, j]
            for k in range(j):
                lij = lij - L[i][k] * L[j][k] * D[k]
            L[i][j] = lij / d
    Lm = ca.SX(n, n)
    for i in range(n):
        for j in range(i):
            Lm[i, j] = L[i][j]
    return Lm, ca.vertcat(*D)


def ldl_apply(L: ca.SX, D: ca.SX, B: ca.SX) -> ca.SX:
    """Solve ``L diag(D) L^T X = B`` given the factors of :func:`ldl_factor`."""
    L, D, B = ca.SX(L), ca.SX(D), ca.SX(B)
    n = L.shape[0]
    if B.shape[0] != n:
        raise ValueError(f"ldl_apply: B must have {n} rows, got {B.shape}")
    y = [None] * n                      # forward substitution L y = B
    for i in range(n):
        yi = B[i, :]
        for k in range(i):
            yi = yi - L[i, k] * y[k]
        y[i] = yi
    X = [None] * n                      # D z = y, L^T X = z
    for i in reversed(range(n)):
        xi = y[i] / D[i]
        for k in range(i + 1, n):
            xi = xi - L[k, i] * X[k]
        X[i] = xi
    return ca.vertcat(*X)


def spd_solve(M: ca.SX, B: ca.SX) -> ca.SX:
    """Solve ``M X = B`` for symmetric positive definite ``M`` by LDL^T.

    Parameters
    ----------
    M : casadi.SX
        Square (n x n), symmetric positive definite; only the lower triangle is read.
    B : casadi.SX or casadi.DM
        Right-hand side(s), n x k.

    Returns
    -------
    casadi.SX
        ``X`` (n x k). Structural zeros of ``M`` are exploited: products with
        exact zeros are dropped when the graph is formed.
    """
    M = ca.SX(M)
    if ca.SX(B).shape[0] != M.shape[0]:
        raise ValueError(f"spd_solve: B must have {M.shape[0]} rows, got {ca.SX(B).shape}")
    L, D = ldl_factor(M)
    return ldl_apply(L, D, B)
