"""Floating-frame energies of a reduced model, with precomputed inertia integrals.

A Galerkin reduction (:class:`~flexmanip.ReducedManipulator`) evaluates the
full model's energies at ``q = P q_r``: every Gauss point stays in its
expression graph, so it is no cheaper to evaluate than the full model.
:func:`energies` writes each link's kinetic energy the way
floating-frame-of-reference multibody codes do: the integrals over the link
(:func:`link_inertia_integrals`: mass, first and second moments, the
consistent mass matrix, the foreshortening integrals of paper eq. 13) are
projected on the modal basis once, and the energy is exact to second order in
the modal coordinates and their rates.  Kept exactly: the joint chain, the
geometric stiffening (second order), gravity, springs and damping; dropped:
third- and fourth-order terms, of relative size ``(w/L)^2``.  The mass and
stiffness at rest equal the Galerkin model's, so the natural frequencies about
an undeformed configuration are identical.  The derivation is in the docs'
modal-analysis guide; ``reduce_model(..., formulation="floating_frame")``
builds the model (:class:`flexmanip.reduction.FloatingFrameManipulator`).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from . import fem
from .model import _rotate

__all__ = ["energies", "link_inertia_integrals"]


def link_inertia_integrals(link: Any, stiffening: bool) -> dict[str, Any]:
    """Inertia and stiffness integrals of one link, in its free nodal coordinates.

    Parameters
    ----------
    link : LinkParams
        The link (uniform beam of ``n_elements`` Hermite elements; the root
        node is clamped).
    stiffening : bool
        With axial foreshortening (else the ``G`` matrices are zero).

    Returns
    -------
    dict
        ``m, S0, J0`` (floats), ``s, c`` (vectors of length ``2 n``), ``M, K,
        Gbar, G1, GL`` (``2n x 2n``): see the module docstring.
    """
    n = link.n_elements
    rho, L, rh = link.mass_per_length, link.length, link.hub_radius
    out: dict[str, Any] = {"m": rho * L, "S0": rho * (rh * L + 0.5 * L**2),
                           "J0": rho * ((rh + L) ** 3 - rh**3) / 3.0}
    if n == 0:
        return out
    l_el = L / n
    size = 2 * n + 2                       # with the clamped root node, removed at the end
    xg, wg = fem.gauss_points(l_el, 6)     # exact for the degree-6 integrands below
    Ng = fem.shape_functions(xg, l_el)     # (6, 4)
    Gx = [fem.partial_foreshortening_matrix(x, l_el) for x in xg]
    Gl = fem.foreshortening_matrix(l_el)
    s, c = np.zeros(size), np.zeros(size)
    M, K, Gbar, G1, G_root = (np.zeros((size, size)) for _ in range(5))
    for e in range(n):
        sl = slice(2 * e, 2 * e + 4)
        a0 = rh + e * l_el + xg                             # a0 at the Gauss points
        s[sl] += rho * wg @ Ng
        c[sl] += rho * (wg * a0) @ Ng
        M[sl, sl] += fem.mass_matrix(l_el, rho)
        K[sl, sl] += fem.stiffness_matrix(l_el, link.EI)
        if stiffening:
            # delta(x) on element e = 1/2 d^T (G_root + E_e^T G(x) E_e) d
            Gbar += rho * l_el * G_root
            G1 += rho * float(wg @ a0) * G_root
            Gbar[sl, sl] += rho * sum(w * G for w, G in zip(wg, Gx))
            G1[sl, sl] += rho * sum(w * a * G for w, a, G in zip(wg, a0, Gx))
            G_root[sl, sl] += Gl
    keep = slice(2, size)
    out.update({"s": s[keep], "c": c[keep], "M": M[keep, keep], "K": K[keep, keep],
                "Gbar": Gbar[keep, keep], "G1": G1[keep, keep], "GL": G_root[keep, keep]})
    return out


def _clean(A: np.ndarray, rtol: float = 1e-13) -> np.ndarray:
    """``A`` with entries below ``rtol * max|A|`` set to exact zeros (structural sparsity for CasADi)."""
    A = 0.5 * (A + A.T)
    return np.where(np.abs(A) > rtol * np.abs(A).max(initial=0.0), A, 0.0)


def energies(model: Any, q: ca.SX, qd: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX, dict]:
    """Floating-frame ``T``, ``V``, damping force and outputs of a reduced model at ``(q, qd)``.

    ``model`` is a reduced model (:class:`~flexmanip.ReducedManipulator`: its
    ``full_model``, ``basis`` ``P`` and ``nq``); the energies are those derived in
    the module docstring, exact to second order in the modal coordinates.
    """
    full, P = model.full_model, model.basis
    p = full.params
    T, V = ca.SX(0.0), ca.SX(0.0)
    x_full = ca.vertcat(ca.mtimes(ca.DM(P), q), ca.mtimes(ca.DM(P), qd))
    qf, qdf = x_full[: full.nq], x_full[full.nq:]
    origin, v_origin = ca.SX.zeros(2), ca.SX.zeros(2)
    phi, phi_dot, beta_prev = ca.SX(0.0), ca.SX(0.0), ca.SX(0.0)
    tips = []
    s_tip_dot = ca.SX(0.0)
    M_el = np.zeros((model.nq, model.nq))       # sum over links of Phi_i^T M_i Phi_i
    K_el = np.zeros((model.nq, model.nq))       # bending and joint springs, in q_r
    beta_dot = ca.SX(0.0)
    for i, (link, joint, lay) in enumerate(zip(p.links, p.joints, full._layout)):
        # joint: shaft, hub, spring (as in FlexibleManipulator._build)
        psi = qf[lay.psi] if lay.psi is not None else 0.0
        psi_dot = qdf[lay.psi] if lay.psi is not None else 0.0
        alpha, alpha_dot = phi + qf[lay.theta], phi_dot + qdf[lay.theta]
        beta, beta_dot = alpha + psi, alpha_dot + psi_dot
        v_origin = _rotate(v_origin, -(beta - beta_prev))
        T += 0.5 * joint.shaft_inertia * alpha_dot**2 + 0.5 * link.hub_inertia * beta_dot**2
        if i > 0:
            m_joint = joint.motor_mass + link.hub_mass
            T += 0.5 * m_joint * ca.sumsqr(v_origin)
            V += p.gravity * m_joint * origin[1]
        if lay.psi is not None:
            K_el += joint.stiffness * np.outer(P[lay.psi], P[lay.psi])

        # link: precomputed integrals in the modal coordinates (module docstring)
        I = link_inertia_integrals(link, p.stiffening)
        v0, v1 = v_origin[0], v_origin[1]
        T += 0.5 * I["m"] * ca.sumsqr(v_origin) + v1 * beta_dot * I["S0"] + 0.5 * beta_dot**2 * I["J0"]
        V += p.gravity * (I["m"] * origin[1] + ca.sin(beta) * I["S0"])
        a_tip = link.hub_radius + link.length
        w_tip = s_tip = w_tip_dot = s_tip_dot = ca.SX(0.0)
        delta_tip = delta_tip_dot = ca.SX(0.0)
        if link.n_elements:
            Phi = P[list(lay.elastic), :]                      # d = Phi q_r (shaft columns are zero)
            d, dd = ca.mtimes(ca.DM(Phi), q), ca.mtimes(ca.DM(Phi), qd)
            eta_idx = [k for k in range(model.nq) if np.any(Phi[:, k])]
            e, ed = q[eta_idx], qd[eta_idx]
            Ph = Phi[:, eta_idx]

            def proj(A: np.ndarray) -> ca.DM:
                return ca.DM(Ph.T @ A @ Ph)

            s_w, c_w = ca.DM(Ph.T @ I["s"]), ca.DM(Ph.T @ I["c"])
            sw, swd = ca.dot(s_w, e), ca.dot(s_w, ed)
            Ge = ca.mtimes(proj(I["Gbar"]), e)                   # Gbar e, used three times
            T += v0 * (-ca.dot(ed, Ge) - beta_dot * sw) + v1 * (swd - 0.5 * beta_dot * ca.dot(e, Ge))
            T += 0.5 * beta_dot**2 * ca.bilin(proj(I["M"] - I["G1"]), e, e) + beta_dot * ca.dot(c_w, ed)
            # the bending energy and the beams' own 1/2 d_dot^T M d_dot are summed over the links below
            M_el += Phi.T @ I["M"] @ Phi
            K_el += Phi.T @ I["K"] @ Phi
            V += p.gravity * (-0.5 * ca.sin(beta) * ca.dot(e, Ge) + ca.cos(beta) * sw)
            w_tip, s_tip, w_tip_dot, s_tip_dot = d[-2], d[-1], dd[-2], dd[-1]
            if p.stiffening:
                GLe = ca.mtimes(proj(I["GL"]), e)
                delta_tip, delta_tip_dot = 0.5 * ca.dot(e, GLe), ca.dot(ed, GLe)
        a_tip = a_tip - delta_tip
        ex = ca.vertcat(ca.cos(beta), ca.sin(beta))
        ey = ca.vertcat(-ca.sin(beta), ca.cos(beta))
        origin = origin + a_tip * ex + w_tip * ey
        v_origin = v_origin + ca.vertcat(-delta_tip_dot - w_tip * beta_dot, w_tip_dot + a_tip * beta_dot)
        tips.append(w_tip)
        beta_prev = beta
        if p.tip_slope_coupling:
            phi, phi_dot = beta + s_tip, beta_dot + s_tip_dot
        else:
            phi, phi_dot = beta, beta_dot
    T += 0.5 * p.payload.mass * ca.sumsqr(v_origin) + 0.5 * p.payload.inertia * (beta_dot + s_tip_dot) ** 2
    # one quadratic form each for the beams' elastic kinetic energy and the elastic potential
    # (in mass-normalised free-shaft modes K_el is nearly diagonal: cheap)
    T += 0.5 * ca.bilin(ca.DM(_clean(M_el)), qd, qd)
    V += 0.5 * ca.bilin(ca.DM(_clean(K_el)), q, q)
    V += p.gravity * p.payload.mass * origin[1]

    # damping is linear in the rates: project the full model's damping matrix exactly
    s = full.symbols()
    C = -np.asarray(ca.Function("C", [s["x"]], [ca.jacobian(s["Q_damp"], s["qd"])])(np.zeros(full.nx)))
    Q_damp = -ca.mtimes(ca.DM(P.T @ C @ P), qd)
    outputs = {"tip_deflection": ca.vertcat(*tips), "end_effector": origin}
    for name in ("joint_positions", "hub_angles", "centerline"):
        outputs[name] = getattr(full, name)(x_full)
    return T, V, Q_damp, outputs
