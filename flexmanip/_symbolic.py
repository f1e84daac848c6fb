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
    Only the lower triangle of ``M`` is read.  Column-oriented, with SX
    matrix products for the inner loops (fast to form in Python).
    """
    M = ca.SX(M)
    n = M.shape[0]
    if M.shape != (n, n):
        raise ValueError(f"ldl_factor: M must be square, got {M.shape}")
    L = ca.SX(n, n)
    D = ca.SX(n, 1)
    for j in range(n):
        if j == 0:
            D[0] = M[0, 0]
            if n > 1:
                L[1:, 0] = M[1:, 0] / D[0]
            continue
        w = L[j, :j].T * D[:j]                          # L[j, k] D[k], k < j
        D[j] = M[j, j] - ca.mtimes(L[j, :j], w)
        if j + 1 < n:
            L[j + 1:, j] = (M[j + 1:, j] - ca.mtimes(L[j + 1:, :j], w)) / D[j]
    return L, D


def ldl_apply(L: ca.SX, D: ca.SX, B: ca.SX) -> ca.SX:
    """Solve ``L diag(D) L^T X = B`` given the factors of :func:`ldl_factor`."""
    L, D, B = ca.SX(L), ca.SX(D), ca.SX(B)
    n = L.shape[0]
    if B.shape[0] != n:
        raise ValueError(f"ldl_apply: B must have {n} rows, got {B.shape}")
    Y = ca.SX(B.shape[0], B.shape[1])                  # forward substitution L Y = B
    for i in range(n):
        Y[i, :] = B[i, :] - ca.mtimes(L[i, :i], Y[:i, :]) if i else B[i, :]
    X = ca.SX(B.shape[0], B.shape[1])                  # D Z = Y, L^T X = Z
    for i in reversed(range(n)):
        X[i, :] = Y[i, :] / D[i] - (ca.mtimes(L[i + 1:, i].T, X[i + 1:, :]) if i + 1 < n else 0)
    return X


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
