"""Direct multiple shooting with Gauss–Legendre collocation on each interval: the NLP's pieces.

The horizon ``[0, T]`` is split into ``N`` shooting intervals.  Node ``k`` carries the (scaled) states of
every model, the torques ``tau_k`` and their rates ``rho_k``; the torque's second derivative is constant on
an interval, so the torque is piecewise quadratic with a continuous rate (C1): a C1 torque with zero rate
at both ends hardly excites the modes the optimiser model leaves out, and the rate limit is a bound on the
``rho_k``.  Each interval is one step of ``d``-stage collocation in the implicit, mass-matrix form
``qdot_poly(t_j) = v_j, M(q_j) vdot_poly(t_j) = f(q_j, v_j, tau(t_j))``, with the stage states lifted as
decision variables, so the NLP stays block-banded (IPOPT's sparse solver and fatrop's Riccati recursion
exploit it) and no ``M^{-1}`` is formed.

Why Gauss–Legendre: the arm's flexible modes are lightly damped, and Radau IIA (L-stable) damps them
numerically, so the optimiser would see decay the real arm lacks; Gauss–Legendre is A-stable with
``|R(i w h)| = 1`` for every undamped mode (order ``2d``).  Use an even ``d``: for odd ``d`` the stability
function tends to -1 on unresolved stiff modes and the solvers stall.  Derivatives are formed
symbolically once per interval type and mapped over the intervals (:class:`NLPFunctions`), handed to
every solver through the oracle's ``factory`` (:class:`NLPOracle`): CasADi's AD of the mapped graph costs
several times more per evaluation.  The stage functions can run as compiled C, cached on disk
(:func:`compiled_stage_functions`).  ``benchmarks/ocp_rest_to_rest.py`` measures these choices.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import casadi as ca
import numpy as np

from .objectives import TERMS, NodeQuantities

__all__ = ["CollocationPoints", "ModelBlock", "NLPFunctions", "NLPOracle", "StageLayout", "build_nlp"]


@dataclass(frozen=True)
class CollocationPoints:
    """Collocation points and polynomial coefficients on the unit interval.

    Attributes
    ----------
    degree : int
        Number of stage points ``d``.
    scheme : str
        ``"legendre"`` (Gauss) or ``"radau"``.
    tau : list of float
        ``[0, tau_1, ..., tau_d]``.
    C : numpy.ndarray
        ``C[r, j]``: derivative at ``tau_j`` of the Lagrange basis polynomial ``r``.
    D : numpy.ndarray
        ``D[r]``: value at ``1`` of the basis polynomial ``r`` (continuity).
    """

    degree: int
    scheme: str
    tau: list = field(default_factory=list)
    C: np.ndarray = None  # type: ignore[assignment]
    D: np.ndarray = None  # type: ignore[assignment]

    @classmethod
    def make(cls, degree: int, scheme: str) -> "CollocationPoints":
        tau = [0.0] + list(ca.collocation_points(degree, scheme))
        n = degree + 1
        C = np.zeros((n, n))
        D = np.zeros(n)
        for j in range(n):
            poly = np.poly1d([1.0])
            for r in range(n):
                if r != j:
                    poly *= np.poly1d([1.0, -tau[r]]) / (tau[j] - tau[r])
            D[j] = poly(1.0)
            dpoly = np.polyder(poly)
            for r in range(n):
                C[j, r] = dpoly(tau[r])
        return cls(degree, scheme, tau, C, D)


@dataclass
class ModelBlock:
    """One model inside the OCP (several for the robust problem).

    ``residual(x, xdot, u)`` is the implicit dynamics ``[qdot - v; M a - f]``;
    ``x_scale`` and ``row_scale`` are the nominal magnitudes used to scale the
    decision variables and the residual rows.
    """

    nx: int
    nq: int
    residual: ca.Function
    tip: ca.Function
    x_scale: np.ndarray
    row_scale: np.ndarray
    theta_indices: list = field(default_factory=list)


@dataclass
class StageLayout:
    """Offsets of the blocks inside one stage vector ``v_k`` (scaled)."""

    nx: list[int]
    nu: int
    free_time: bool
    degree: int

    @property
    def n_state(self) -> int:
        """States carried from node to node: all models' x, the torques and their rates, (T)."""
        return sum(self.nx) + 2 * self.nu + (1 if self.free_time else 0)

    @property
    def n_control(self) -> int:
        """Torques' second derivatives and every model's stage states."""
        return self.nu + self.degree * sum(self.nx)

    @property
    def n_stage(self) -> int:
        return self.n_state + self.n_control

    def x_slices(self) -> list[slice]:
        out, o = [], 0
        for n in self.nx:
            out.append(slice(o, o + n))
            o += n
        return out

    @property
    def tau_slice(self) -> slice:
        o = sum(self.nx)
        return slice(o, o + self.nu)

    @property
    def dtau_slice(self) -> slice:
        """Torque rates (states)."""
        o = sum(self.nx) + self.nu
        return slice(o, o + self.nu)

    @property
    def time_index(self) -> int | None:
        return sum(self.nx) + 2 * self.nu if self.free_time else None

    @property
    def ddtau_slice(self) -> slice:
        """Torques' second derivatives (controls)."""
        return slice(self.n_state, self.n_state + self.nu)

    def z_slices(self) -> list[slice]:
        out, o = [], self.n_state + self.nu
        for n in self.nx:
            out.append(slice(o, o + n * self.degree))
            o += n * self.degree
        return out


def acceleration_scale(r_scale: np.ndarray, duration: float) -> np.ndarray:
    """Scale of the torques' second derivatives (the controls) from that of their rates [N m/s^2]."""
    return 4.0 * np.asarray(r_scale) / duration


def _stage_functions(blocks: Sequence[ModelBlock], lay: StageLayout, coll: CollocationPoints, n_intervals: int,
                     duration: float, u_scale: np.ndarray, r_scale: np.ndarray, t_scale: float,
                     objective: dict, tip_bound: np.ndarray | None) -> dict:
    """SX functions of one interval: rows, end state, objective and derivatives."""
    v = ca.SX.sym("v", lay.n_stage)
    d = coll.degree
    a_scale = acceleration_scale(r_scale, duration)
    tau = v[lay.tau_slice] * ca.DM(u_scale)
    rate = v[lay.dtau_slice] * ca.DM(r_scale)
    acc = v[lay.ddtau_slice] * ca.DM(a_scale)
    T = v[lay.time_index] * t_scale if lay.free_time else ca.SX(duration)
    h = T / n_intervals
    rows, ends = [], []
    tip_rows = []
    for blk, xs, zs in zip(blocks, lay.x_slices(), lay.z_slices()):
        S = ca.DM(blk.x_scale)
        X0 = v[xs] * S
        Z = ca.reshape(v[zs], blk.nx, d)
        P = ca.horzcat(X0, *[Z[:, j] * S for j in range(d)])
        for j in range(1, d + 1):
            xdot = ca.mtimes(P, ca.DM(coll.C[:, j])) / h
            s_j = coll.tau[j] * h
            u_j = tau + rate * s_j + 0.5 * acc * s_j**2
            res = blk.residual(P[:, j], xdot, u_j)
            rows.append(res / ca.DM(blk.row_scale))
        x_end = ca.mtimes(P, ca.DM(coll.D))
        ends.append(x_end / S)
        if tip_bound is not None:
            tip_rows.append(blk.tip(X0) / ca.DM(tip_bound))
    # the quadratic torque on the interval lies in the hull of its Bernstein control points tau_k,
    # tau_k + rho_k h / 2 and tau_k+1: bounding the middle one too bounds the torque between the nodes
    mid_rows = (tau + 0.5 * rate * h) / ca.DM(u_scale)
    ends.append((tau + rate * h + 0.5 * acc * h**2) / ca.DM(u_scale))
    ends.append((rate + acc * h) / ca.DM(r_scale))
    if lay.free_time:
        ends.append(v[lay.time_index])
    g_rows = ca.vertcat(*rows, *tip_rows, mid_rows)
    end = ca.vertcat(*ends)

    # objective: the mean over the move of every weighted term of ocp.objectives.TERMS (dimensionless)
    q = NodeQuantities(tau=tau, rate=rate, acc=acc, duration=duration, torque_norm=objective["torque_norm"],
                       tip_norm=objective["tip_norm"], free_time=lay.free_time,
                       states=[(blk, v[xs]) for blk, xs in zip(blocks, lay.x_slices())])
    J = ca.SX(0)
    for term in TERMS:
        weight = objective.get(term.weight, 0.0)
        if weight > 0:
            J += weight * h / duration * term.integrand(q)

    n_rows, n_end = g_rows.shape[0], end.shape[0]
    lam_f = ca.SX.sym("lam_f")
    lam_r = ca.SX.sym("lam_r", n_rows)
    lam_e = ca.SX.sym("lam_e", n_end)
    # the gap row of interval k is s_{k+1} - end_k(v_k): its curvature is -end's
    lag = lam_f * J + ca.dot(lam_r, g_rows) - ca.dot(lam_e, end)
    H, grad_lag = ca.hessian(lag, v)
    return {
        "F": ca.Function("stage", [v], [g_rows, end], ["v"], ["rows", "end"]),
        "JAC": ca.Function("stage_jac", [v], [ca.jacobian(g_rows, v), ca.jacobian(end, v)],
                           ["v"], ["jac_rows", "jac_end"]),
        # the objective alone: IPOPT asks for its gradient twice per iteration, and through the
        # Jacobian that cost 34 ms a call (paper arm, 87 x 6)
        "GRAD": ca.Function("stage_grad", [v], [J, ca.gradient(J, v)], ["v"], ["J", "grad_J"]),
        "HESS": ca.Function("stage_hess", [v, lam_f, lam_r, lam_e], [H, grad_lag],
                            ["v", "lam_f", "lam_rows", "lam_end"], ["hess", "grad"]),
        "n_rows": n_rows,
        "n_col_rows": sum(r.shape[0] for r in rows),
        "n_mid_rows": int(mid_rows.shape[0]),
        "n_end": n_end,
    }


#: the stage functions that are compiled (build_nlp's "stage_functions" keeps the SX originals)
STAGE_FUNCTIONS = ("F", "JAC", "GRAD", "HESS")


def compiled_stage_functions(stage: dict, compile: "bool | str" = "auto") -> tuple[dict, object]:
    """The stage functions as compiled C (:func:`flexmanip.codegen.compile_functions`), when allowed.

    Measured (paper arm, 87 x 6, gcc -O1, load 3.2): mapped over the
    intervals the C functions take Hessian 6.7 ms (VM 36.6), Jacobian 2.9
    ms (24.7), residuals 0.75 ms (5.4); compiling them takes ~16 s of CPU
    (7.4 s each for the Hessian and the Jacobian; -O0 compiles in half the
    time and runs 1.7-2.4x slower), once per problem: the library is cached
    on disk under a hash of the functions.

    Parameters
    ----------
    stage : dict
        :func:`_stage_functions`' output.
    compile : {True, False, "auto"}
        True: compile (or load from the cache); "auto": load from the cache
        only (compiling costs more than one default solve saves); False: the
        SX functions.  ``FLEXMANIP_NO_COMPILE=1`` means False; no compiler or
        a failed compilation falls back to the SX functions (with a warning
        for True).

    Returns
    -------
    (dict, CompiledFunctions or None)
        The stage dict with ``F``, ``JAC``, ``GRAD`` and ``HESS`` replaced by
        the compiled functions (the same dict if none), and the library.
    """
    from flexmanip import codegen

    if not codegen.compile_enabled(compile) or codegen.find_compiler() is None and compile == "auto":
        return stage, None
    fns = [stage[k] for k in STAGE_FUNCTIONS]
    lib = codegen.try_compile_functions(fns, cached_only=compile == "auto")
    if lib is None:
        return stage, None
    out = dict(stage)
    for k, f in zip(STAGE_FUNCTIONS, fns):
        out[k] = lib.functions[f.name()]
    return out, lib


def _mapped(fn: ca.Function, n: int, parallel: str) -> ca.Function:
    return fn.map(n, parallel, 2) if parallel != "serial" else fn.map(n)


class NLPFunctions:
    """The NLP's functions and derivatives, assembled from the mapped stage functions.

    One object per order of the constraint rows (IPOPT: stage-wise ``[rows_k;
    gaps_k]``; fatrop: ``[gaps_k; rows_k]``).  Every derivative a solver asks
    for is one call of a mapped stage function (``F``, ``JAC``, ``HESS``)
    plus sparse bookkeeping, never CasADi's AD of the mapped graph.

    Parameters
    ----------
    stage : dict
        ``F``, ``JAC``, ``HESS`` (SX or compiled) and the row counts of
        :func:`_stage_functions`.
    n_intervals, n_stage, n_state : int
        Intervals and the sizes of a stage vector and of its state part.
    row_order : array_like of int, optional
        ``g = g_stagewise[row_order]``.
    parallel : str
        ``"serial"`` or a :meth:`casadi.Function.map` parallelisation.
    """

    def __init__(self, stage: dict, n_intervals: int, n_stage: int, n_state: int,
                 row_order: "Sequence[int] | None" = None, parallel: str = "serial") -> None:
        N, nv, ns = n_intervals, n_stage, n_state
        nr = stage["n_rows"]
        ng = N * (nr + ns)
        self.n_x, self.n_g = N * nv + ns, ng
        order = np.arange(ng) if row_order is None else np.asarray(row_order, int)
        if sorted(order.tolist()) != list(range(ng)):
            raise ValueError("row_order must be a permutation of the constraint rows")
        inverse = np.empty(ng, int)
        inverse[order] = np.arange(ng)
        W = ca.MX.sym("x", self.n_x)
        P = ca.MX.sym("p", 0, 1)
        lam_f = ca.MX.sym("lam_f")
        lam_g = ca.MX.sym("lam_g", ng)
        V = ca.reshape(W[: N * nv], nv, N)
        S_last = W[N * nv:]
        rows, ends = _mapped(stage["F"], N, parallel)(V)
        S_next = ca.horzcat(V[:ns, 1:], S_last) if N > 1 else S_last
        g = ca.vec(ca.vertcat(rows, S_next - ends))[order.tolist()]

        # Jacobian: block k = [d rows_k / d v_k ; -d end_k / d v_k], plus +I for s_{k+1}
        Jr, Je = _mapped(stage["JAC"], N, parallel)(V)
        Jf, gJ = _mapped(stage["GRAD"], N, parallel)(V)
        f = ca.sum2(Jf)
        blocks = [ca.vertcat(Jr[:, k * nv:(k + 1) * nv], -Je[:, k * nv:(k + 1) * nv]) for k in range(N)]
        Jg = ca.horzcat(ca.diagcat(*blocks), ca.MX(ng, ns))
        rows_i = [k * (nr + ns) + nr + i for k in range(N) for i in range(ns)]
        cols_i = [(k + 1) * nv + i for k in range(N) for i in range(ns)]
        E = ca.DM(ca.Sparsity.triplet(ng, self.n_x, rows_i, cols_i), 1.0)
        Jg = (Jg + E)[order.tolist(), :]
        # vectors dense: solvers copy them as dense arrays (fatrop read a structurally sparse
        # gradient's missing tail as stale memory: 301 iterations instead of 22)
        grad_f = ca.densify(ca.vertcat(ca.vec(gJ), ca.MX(ns, 1)))

        # Lagrangian: the stage Hessians are block-diagonal (a gap row is linear in s_{k+1})
        LG = ca.reshape(lam_g[inverse.tolist()], nr + ns, N)
        Hs, gl = _mapped(stage["HESS"], N, parallel)(V, lam_f, LG[:nr, :], LG[nr:, :])
        H = ca.diagcat(*[Hs[:, k * nv:(k + 1) * nv] for k in range(N)], ca.MX(ns, ns))
        grad_lag = ca.densify(ca.vertcat(ca.vec(gl), ca.MX(ns, 1)) + ca.mtimes(E.T, lam_g[inverse.tolist()]))
        self._sym = {"x": W, "p": P, "lam:f": lam_f, "lam:g": lam_g}
        self._expr = {"f": f, "g": g, "grad:f:x": grad_f, "jac:f:x": grad_f.T, "jac:g:x": Jg,
                      "grad:gamma:x": grad_lag, "grad:gamma:p": ca.MX(0, 1), "hess:gamma:x:x": H,
                      "triu:hess:gamma:x:x": ca.triu(H)}
        #: the same NLP as MX expressions (for nlpsol's own AD, e.g. with ``expand``)
        self.nlp = {"x": W, "p": P, "f": f, "g": g}
        self.f = self.function("nlp_f", ["x", "p"], ["f"])
        self.g = self.function("nlp_g", ["x", "p"], ["g"])

    def function(self, name: str, s_in: Sequence[str], s_out: Sequence[str], aux: "dict | None" = None) -> ca.Function:
        """A Function of the inputs ``s_in`` (``x``, ``p``, ``lam:f``, ``lam:g``) to the outputs ``s_out``.

        The names follow :meth:`casadi.Function.factory` (``"jac:g:x"``,
        ``"hess:gamma:x:x"`` with ``gamma = lam_f f + lam_g' g``, ...).

        Raises
        ------
        KeyError
            For an input or output this NLP does not provide, or a ``gamma``
            (in ``aux``) other than ``[f, g]``.
        """
        missing = [s for s in s_in if s not in self._sym] + [s for s in s_out if s not in self._expr]
        if any("gamma" in s for s in s_out) and list((aux or {}).get("gamma", ["f", "g"])) != ["f", "g"]:
            missing.append(f"gamma = {list(aux['gamma'])}")
        if missing:
            raise KeyError(f"NLPFunctions: {name} asks for {missing}; available inputs {list(self._sym)}, "
                           f"outputs {list(self._expr)}")
        return ca.Function(name, [self._sym[s] for s in s_in], [self._expr[s] for s in s_out],
                           [s.replace(":", "_") for s in s_in], [s.replace(":", "_") for s in s_out])

    def oracle(self) -> "NLPOracle":
        """The NLP as a Function whose :meth:`~casadi.Function.factory` serves these derivatives."""
        return NLPOracle(self)


class NLPOracle(ca.Callback):
    """An NLP ``(x, p) -> (f, g)`` for :func:`casadi.nlpsol` whose derivatives are :class:`NLPFunctions`'.

    :func:`casadi.nlpsol` builds every function a solver needs with the
    oracle's ``factory``: for an MX problem that is CasADi's AD of the mapped
    graph (measured, paper arm, 87 x 6 intervals: fatrop's Hessian 0.65 s
    per call), and fatrop's interface takes no user derivatives.  This
    callback's ``get_factory`` returns the assembled stage derivatives
    instead.  Keep a reference to it while a solver built on it lives.
    """

    def __init__(self, functions: NLPFunctions) -> None:
        ca.Callback.__init__(self)
        self.functions = self._fns = functions
        self._made: dict = {}
        self.construct("nlp_oracle", {})

    def get_n_in(self) -> int:
        return 2

    def get_n_out(self) -> int:
        return 2

    def get_name_in(self, i: int) -> str:
        return ("x", "p")[i]

    def get_name_out(self, i: int) -> str:
        return ("f", "g")[i]

    def get_sparsity_in(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(self._fns.n_x, 1) if i == 0 else ca.Sparsity(0, 1)

    def get_sparsity_out(self, i: int) -> ca.Sparsity:
        return ca.Sparsity.dense(1, 1) if i == 0 else ca.Sparsity.dense(self._fns.n_g, 1)

    def eval(self, arg):
        return [self._fns.f(arg[0], arg[1]), self._fns.g(arg[0], arg[1])]

    def get_factory(self, name: str, s_in: list, s_out: list, aux: dict, opts: dict) -> ca.Function:
        fn = self._fns.function(name, list(s_in), list(s_out), dict(aux) if aux else None)
        self._made[name] = fn           # the solver holds C++ references; keep the Python ones too
        return fn


def build_nlp(blocks: Sequence[ModelBlock], nu: int, n_intervals: int, coll: CollocationPoints, duration: float,
              free_time: bool, u_scale: np.ndarray, r_scale: np.ndarray, objective: dict,
              tip_bound: np.ndarray | None, parallel: str = "serial") -> dict:
    """The NLP in the variables ``w = [v_0, ..., v_{N-1}, s_N]`` (scaled).

    Returns a dict with the stage functions (``stage_functions``: ``F``,
    ``JAC``, ``HESS``), the NLP's functions with stage-wise rows
    (``functions``, :class:`NLPFunctions`), the layout, the row permutation
    fatrop's stage layout wants (``fatrop_order``) and the row bookkeeping
    (equality flags, names of the constraint groups by row).
    """
    lay = StageLayout([b.nx for b in blocks], nu, free_time, coll.degree)
    fns = _stage_functions(blocks, lay, coll, n_intervals, duration, u_scale, r_scale, duration, objective,
                           tip_bound)
    N, ns = n_intervals, lay.n_state
    nr, ne = fns["n_rows"], fns["n_end"]
    assert ne == ns
    n_col, n_mid = fns["n_col_rows"], fns["n_mid_rows"]
    n_tip = nr - n_col - n_mid
    groups = (["dynamics"] * n_col + ["tip_deflection"] * n_tip + ["torque_limit"] * n_mid
              + ["continuity"] * ns) * N
    equality = ([True] * n_col + [False] * (n_tip + n_mid) + [True] * ns) * N
    # fatrop's manual stage layout: per stage the gap-closing rows first, then the stage's other rows
    fatrop_order = np.concatenate([np.r_[k * (nr + ns) + nr:(k + 1) * (nr + ns), k * (nr + ns):k * (nr + ns) + nr]
                                   for k in range(N)]).astype(int)
    return {"stage_functions": fns, "functions": NLPFunctions(fns, N, lay.n_stage, ns, parallel=parallel),
            "layout": lay, "a_scale": acceleration_scale(r_scale, duration), "n_rows": nr, "n_tip": n_tip,
            "groups": groups, "equality": equality, "fatrop_order": fatrop_order, "parallel": parallel,
            "stage": fns["F"], "tip_rows": n_tip}
