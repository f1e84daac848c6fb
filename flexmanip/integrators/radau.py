"""Radau IIA (order 5, L-stable) with step control, its step loop in C (``radau5.c``).

Why: the arm's finite-element modes are undamped and reach ~1e4 rad/s (2
elements per link) to ~2e5 rad/s (8); CVODES's BDF is not stable near the
imaginary axis, so its step follows the highest mode whatever the tolerance.
Radau IIA is fifth order and L-stable: its step follows the accuracy in the
modes that carry the motion, and modes far above ``1/h`` are damped
(:func:`amplification`).  Generalized-alpha (second order) was measured and
dropped (``benchmarks/work_precision.py`` measures all of them).

How: simplified Newton on the three stage accelerations of ``M(q) a = f``
with ``M`` at the step start and the spring stiffness/damping frozen at the
origin, decoupled into one real and one complex LU (Hairer & Wanner's
RADAU5), RADAU5's filtered error estimate on the positions.  The torsion
coordinates ``psi`` are tested with an absolute tolerance of at most
:data:`TORSION_ATOL`: they are ~1e-4 of the other coordinates, and a test
that does not see them damps the joint-torsion vibration (hundreds of Hz) away.
Torques enter as a table (exact for piecewise profiles, cubic Hermite samples
every :data:`SAMPLE_STEP` s otherwise, their jumps located and kept exact).  The
C is compiled once per model with the CasADi-generated residual and mass
matrix, cached on disk.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import casadi as ca
import numpy as np

from ..model import FlexibleManipulator
from ..profiles import TorqueProfile
from ..results import SimulationResult
from ._common import bound_checker

__all__ = ["amplification", "butcher", "library", "integrate", "run", "simulate_torque", "motion_free", "SAMPLE_STEP",
           "TORSION_ATOL"]

#: sampling step [s] of smooth torque profiles / motions for the (cubic Hermite) input table
SAMPLE_STEP = 1e-3
#: largest absolute tolerance of the torsion coordinates [rad] (module docstring): the joint vibration
#: is ~1e-3 of the torsion and ~1e-7 rad on the paper arm; with 1e-10 rad at rtol 1e-6 it lost 11 % of
#: its amplitude in 1 s, with 1e-12 rad 1.2 % (benchmarks/sim_paper.py)
TORSION_ATOL = 1e-12

_STATUS = {
    1: ("step_failure", "too many steps in one output interval (max_num_steps = {mns})"),
    2: ("step_failure", "the step size fell below its minimum (error test or Newton failures)"),
    3: ("step_failure", "the right-hand side could not be evaluated (NaN/Inf) even with tiny steps"),
    4: ("blow_up", "|x| exceeded max_state = {ms:g} (blow-up)"),
    5: ("step_failure", "singular iteration matrix"),
    6: ("step_failure", "out of memory"),
}
#: optimisation per compiled unit: the residual (evaluated ~6 times per step) and the solver at -O2 (1.5x
#: faster steps than -O1 on the paper arm), the dense mass matrix (once per step) at -O1: gcc's -O2 time grows
#: steeply with function size (8 elements per link: 59 s for the mass matrix at -O2, 6 s at -O1).  The
#: three units compile in parallel.
_FLAGS = {"radau5": ("-O2",), "fm_resid": ("-O2",), "fm_mass": ("-O1",)}
_LOCK = threading.Lock()
_LIBS: dict[str, ctypes.CDLL] = {}


def butcher() -> dict[str, np.ndarray]:
    """Radau IIA (3 stages) coefficients and the eigen-decomposition used by the Newton solver."""
    s6 = np.sqrt(6.0)
    a = np.array([[(88 - 7 * s6) / 360, (296 - 169 * s6) / 1800, (-2 + 3 * s6) / 225],
                  [(296 + 169 * s6) / 1800, (88 + 7 * s6) / 360, (-2 - 3 * s6) / 225],
                  [(16 - s6) / 36, (16 + s6) / 36, 1 / 9]])
    c = a.sum(axis=1)
    lam, vec = np.linalg.eig(a)
    real = int(np.argmin(np.abs(lam.imag)))
    cpx = [i for i in range(3) if i != real and lam[i].imag > 0][0]
    T = np.column_stack([vec[:, real].real, vec[:, cpx], np.conj(vec[:, cpx])])
    Ti = np.linalg.inv(T)
    dd = np.array([-(13 + 7 * s6) / 3, (-13 + 7 * s6) / 3, -1 / 3])
    return {"a": a, "c": c, "g0": np.array([lam[real].real]), "dd": dd, "T": T, "Tinv": Ti,
            "lam1": lam[real].real, "lam2": lam[cpx]}


@functools.lru_cache(maxsize=1)
def _butcher_vector() -> np.ndarray:
    b = butcher()
    return np.concatenate([b["a"].ravel(), b["c"], b["g0"], b["dd"], b["T"].real.ravel(), b["T"].imag.ravel(),
                           b["Tinv"].real.ravel(), b["Tinv"].imag.ravel(),
                           [b["lam1"], b["lam2"].real, b["lam2"].imag]])


def amplification(omega_h: Any) -> np.ndarray:
    """``|R(i ω h)|``: amplitude factor per step of Radau IIA(5) on an undamped mode ``y'' = -ω² y``.

    Parameters
    ----------
    omega_h : float or array_like
        ``ω h`` (mode frequency [rad/s] times step [s]), >= 0.

    Returns
    -------
    numpy.ndarray
        ``|R|``: about 1 - 1.3e-4 (ωh)^6 for resolved modes, -> 0 like 3/(ωh) for unresolved ones.
    """
    z = 1j * np.asarray(omega_h, dtype=float)
    return np.abs((1 + 2 * z / 5 + z**2 / 20) / (1 - 3 * z / 5 + 3 * z**2 / 20 - z**3 / 60))


# --------------------------------------------------------------------------
# the compiled library
# --------------------------------------------------------------------------
def _functions(model: Any) -> tuple[ca.Function, ca.Function]:
    """``fm_resid(x, u, a) = M(q) a - f(x, u)`` and ``fm_mass(q) = M(q)`` (dense), for C.

    ``M a`` is formed as the directional derivative of ``dL/dqdot`` along ``a``
    (``jtimes``), not from the dense ``M``: 27k instead of 59k instructions for
    8 elements per link (5.7k vs 8.2k for the paper arm), and the residual is
    what the stages evaluate ~6 times per step; ``M`` is needed once per step.
    """
    s = model.symbols()
    q, qd, x, u = s["q"], s["qd"], s["x"], s["u"]
    a = ca.SX.sym("a", model.nq)
    L = s["T"] - s["V"]
    Ma = ca.jtimes(ca.gradient(L, qd), qd, a)
    resid = ca.Function("fm_resid", [x, u, a], [ca.cse(ca.densify(Ma - s["f"]))], ["x", "u", "a"], ["G"])
    mass = ca.Function("fm_mass", [q], [ca.cse(ca.densify(s["M"]))], ["q"], ["M"])
    return resid, mass


def _key(model: Any, compiler: str) -> str:
    src = (Path(__file__).with_name("radau5.c")).read_bytes()
    h = hashlib.sha256()
    for part in ("radau-3", ca.__version__, compiler, repr(sorted(_FLAGS.items()))):
        h.update(part.encode() + b"\0")
    h.update(src)
    h.update(model.mass_matrix.serialize().encode())
    h.update(model.force.serialize().encode())
    return h.hexdigest()[:32]


@dataclass
class RadauLibrary:
    """The compiled integrator of one model."""

    cdll: ctypes.CDLL
    path: Path
    work: tuple[int, ...]                  # sz_arg, sz_res, sz_iw, sz_w (largest of fm_resid, fm_mass)
    from_cache: bool
    seconds: float


def library(model: Any, *, directory: "str | os.PathLike | None" = None) -> RadauLibrary:
    """The compiled Radau integrator of ``model`` (compiled on first use, cached on disk and in ``model.cache``).

    Raises
    ------
    RuntimeError
        If no C compiler is found or compilation fails.
    """
    return model.cache.get("integrators.radau_library", lambda: _build_library(model, directory))


def _build_library(model: Any, directory: "str | os.PathLike | None") -> RadauLibrary:
    """Compile (or load from the disk cache) the Radau integrator of ``model``."""
    from ..codegen import _SUFFIX, cache_dir, find_compiler, link_shared_library
    start = time.perf_counter()
    compiler = find_compiler()
    if compiler is None:
        raise RuntimeError("integrator='radau' needs a C compiler (set CC, or install gcc/clang)")
    resid, mass = _functions(model)
    d = Path(directory) if directory is not None else cache_dir()
    key = _key(model, compiler)
    path = d / f"flexmanip_radau_{key}{_SUFFIX}"
    from_cache = path.is_file()
    with _LOCK:
        if not from_cache:
            d.mkdir(parents=True, exist_ok=True)
            with tempfile.TemporaryDirectory(dir=d, prefix=".build_") as tmp:
                sources = {"radau5": Path(__file__).with_name("radau5.c")}
                for f in (resid, mass):
                    sources[f.name()] = Path(tmp) / f"{f.name()}.c"
                    cg = ca.CodeGenerator(sources[f.name()].name, {"with_header": False,
                                                                    "casadi_int": "long long int"})
                    cg.add(f)
                    cg.generate(str(tmp) + os.sep)
                link_shared_library(compiler, [(src, _FLAGS[name]) for name, src in sources.items()], path,
                                    Path(tmp))
        key_s = str(path)
        if key_s not in _LIBS:
            cdll = ctypes.CDLL(key_s)
            fn = cdll.fm_radau
            fn.restype = ctypes.c_int
            fn.argtypes = [ctypes.c_void_p] * 16
            _LIBS[key_s] = cdll
    work = tuple(max(getattr(resid, k)(), getattr(mass, k)()) for k in ("sz_arg", "sz_res", "sz_iw", "sz_w"))
    return RadauLibrary(_LIBS[key_s], path, work, from_cache, time.perf_counter() - start)


def _frozen_matrices(model: Any) -> tuple[np.ndarray, np.ndarray]:
    """``K = -df/dq`` and ``C = -df/dqd`` at the origin (kept in ``model.cache``)."""
    def build() -> tuple[np.ndarray, np.ndarray]:
        s = model.symbols()
        jf = ca.Function("jf", [s["x"], s["u"]], [ca.jacobian(s["f"], s["q"]), ca.jacobian(s["f"], s["qd"])])
        Kq, Cq = (np.asarray(v, dtype=float) for v in jf(np.zeros(model.nx), np.zeros(model.nu)))
        return -Kq, -Cq

    return model.cache.get("integrators.frozen_matrices", build)


def _ptr(a: np.ndarray) -> int:
    return a.ctypes.data


def integrate(model: Any, tout: np.ndarray, x0: np.ndarray, table_t: np.ndarray, table_u: np.ndarray,
              breakpoints: np.ndarray, *, rtol: float, atol: float, max_step: float | None,
              max_num_steps: int, max_state: float, free: "list[int] | None" = None,
              prescribed: "list[int] | None" = None, first_step: float | None = None,
              table_d: "np.ndarray | None" = None, velocity_atol: float | None = None,
              fixed_step: float | None = None) -> dict:
    """Integrate ``M(q) qdd = f`` on the output grid ``tout`` with the compiled Radau IIA(5).

    Parameters
    ----------
    model : FlexibleManipulator
    tout : numpy.ndarray (n,)
        Output times, increasing; the run starts at ``tout[0]``.
    x0 : numpy.ndarray (2 nf,)
        Initial positions and velocities of the free coordinates.
    table_t, table_u : numpy.ndarray (m,), (m, nu + 3 np)
        The input as a piecewise-linear table (equal consecutive times = a jump):
        torque columns, then the prescribed angles, rates and accelerations.
    breakpoints : numpy.ndarray
        Times the steps must end on (input jumps and kinks).
    rtol, atol : float
        Local error tolerances on the state.
    max_step, max_num_steps, max_state
        Largest step [s], largest number of steps per output interval (as CVODES's
        ``max_num_steps``), blow-up bound on ``|x_i|``.
    free, prescribed : list of int, optional
        Coordinate indices integrated / prescribed by the table (default: all free).
    first_step : float, optional
        Initial step [s].
    table_d : numpy.ndarray (2, m, nu + 3 np), optional
        Right- and left-hand time derivatives of ``table_u`` at the knots: the table is then
        cubic Hermite (for smooth inputs).
    velocity_atol : float, optional
        Put the velocities into the error test with this absolute tolerance
        (default: positions only, see the module docstring).
    fixed_step : float, optional
        Take equal steps of this size without error test (for convergence-order
        and dissipation checks); Newton still converges to ``rtol``/``atol``.

    Returns
    -------
    dict
        ``x`` (outputs reached, rows), ``code`` (0 = success), ``t_reached`` and the statistics.
    """
    lib = library(model)
    nq, nu = model.nq, model.nu
    free = list(range(nq)) if free is None else list(free)
    prescribed = [] if prescribed is None else list(prescribed)
    nf, npr = len(free), len(prescribed)
    K, C = _frozen_matrices(model)
    Kff = np.ascontiguousarray(K[np.ix_(free, free)])
    Cff = np.ascontiguousarray(C[np.ix_(free, free)])
    tout = np.ascontiguousarray(tout, dtype=float)
    span = float(tout[-1] - tout[0])
    tab_t = np.ascontiguousarray(table_t, dtype=float)
    tab_u = np.ascontiguousarray(table_u, dtype=float).reshape(tab_t.size, -1)
    cubic = table_d is not None
    tab_d = np.ascontiguousarray(table_d if cubic else np.zeros(1), dtype=float)
    assert not cubic or tab_d.shape == (2,) + tab_u.shape
    assert tab_u.shape[1] == nu + 3 * npr
    bp = np.ascontiguousarray(np.unique(breakpoints[(breakpoints > tout[0]) & (breakpoints < tout[-1])])
                              if np.size(breakpoints) else np.zeros(0), dtype=float)
    hmax = float(max_step) if max_step is not None else span
    h0 = float(first_step) if first_step is not None else min(1e-4, span / 10)
    if fixed_step is not None:
        hmax = h0 = float(fixed_step)
    kappa = max(10 * 2.2e-16 / rtol, min(0.03, rtol**0.5))
    w = lib.work
    iopt = np.array([nq, nu, nf, npr, tab_t.size, tab_u.shape[1], bp.size, tout.size, int(max_num_steps),
                     w[0], w[1], w[2], w[3], int(cubic), int(fixed_step is not None)], dtype=np.int64)
    dopt = np.array([rtol, h0, hmax, float(max_state), kappa, float(tout[0])], dtype=float)
    bvec = _butcher_vector()
    fi = np.array(free, dtype=np.int32)
    pi = np.array(prescribed if prescribed else [0], dtype=np.int32)
    x0 = np.ascontiguousarray(x0, dtype=float)
    # the error test is on the positions (what users read); see the module docstring for why
    vat = np.inf if velocity_atol is None else float(velocity_atol)
    at = np.concatenate([np.full(nf, float(atol)), np.full(nf, vat)])
    psi = set(getattr(model, "psi_indices", []))
    at[[k for k, i in enumerate(free) if i in psi]] = min(float(atol), TORSION_ATOL)
    xout = np.full((tout.size, 2 * nf), np.nan)
    info = np.zeros(11)
    code = lib.cdll.fm_radau(_ptr(iopt), _ptr(dopt), _ptr(bvec), _ptr(fi), _ptr(pi), _ptr(Kff), _ptr(Cff),
                             _ptr(tab_t), _ptr(tab_u), _ptr(tab_d), _ptr(bp), _ptr(tout), _ptr(x0), _ptr(at), _ptr(xout),
                             _ptr(info))
    n_out = int(info[0])
    stats = {"nsteps": int(info[2]), "naccepted": int(info[3]), "nrejected": int(info[4]),
             "nfevals": int(info[5]), "nlinsetups": int(info[6]), "nniters": int(info[7]),
             "h_last": float(info[8]), "njacs": int(info[9]), "nmass": int(info[10]), "compile_seconds": lib.seconds if not lib.from_cache else 0.0}
    return {"x": xout[:n_out], "code": int(code), "t_reached": float(info[1]), "stats": stats}


def failure_message(code: int, t_reached: float, t_kept: float, max_num_steps: int,
                    max_state: float) -> tuple[str, str]:
    """Status and message of a failed run (``code`` from :func:`integrate`)."""
    status, why = _STATUS.get(code, ("step_failure", f"unknown failure (code {code})"))
    why = why.format(mns=max_num_steps, ms=max_state)
    if status == "blow_up":
        return status, f"stopped at t = {t_reached:.6g} s: {why}"
    return status, (f"radau failed at t = {t_reached:.6g} s (results kept up to t = {t_kept:.6g} s): {why}")


def input_table(profile: Any, t0: float, t1: float, nu: int
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, "np.ndarray | None"]:
    """``(times, values, breakpoints, slopes)``: the torque profile as a table on ``[t0, t1]``.

    Piecewise-constant profiles become duplicate knots (jumps) and piecewise-linear
    ones their knots, both exact, linear (``slopes`` None) and with breakpoints at
    every knot; :class:`~flexmanip.profiles.PiecewiseCubic` (cubic Hermite, the
    optimiser's torque) is the table itself, exact, breakpoints at its knots; other profiles are
    sampled every :data:`SAMPLE_STEP` with their time derivative (AD of ``casadi_expr``) for cubic
    Hermite interpolation (error ``SAMPLE_STEP**4 max|d4 tau/dt4| / 384``), each jump located and
    inserted as a duplicate knot and a breakpoint (:func:`_with_jumps`).
    """
    from ..profiles import PiecewiseConstant, PiecewiseCubic, PiecewiseLinear
    if isinstance(profile, PiecewiseCubic):           # the table's own form: exact, steps end on the knots
        vals, slopes = (np.asarray(v, dtype=float) for v in (profile.values, profile.slopes))
        if vals.shape[1] != nu:
            vals, slopes = np.repeat(vals, nu, axis=1), np.repeat(slopes, nu, axis=1)
        return profile.times.copy(), vals, profile.times.copy(), np.stack([slopes, slopes])
    if isinstance(profile, (PiecewiseConstant, PiecewiseLinear)):
        tk = profile.times
        vals = np.asarray(profile.values, dtype=float)
        if vals.shape[1] != nu:
            vals = np.repeat(vals, nu, axis=1)
        if isinstance(profile, PiecewiseLinear):
            return tk.copy(), vals, tk.copy(), None
        tt = np.repeat(tk, 2)[1:]                       # t0 t1 t1 t2 t2 ...: a jump at every knot
        vv = np.repeat(vals, 2, axis=0)[:-1]            # v0 v0 v1 v1 ...
        tt = np.concatenate([[min(t0, tk[0])], tt, [max(t1, tk[-1]) + 1.0]])
        vv = np.vstack([vals[:1], vv, vals[-1:]])
        return tt, vv, tk.copy(), None
    return smooth_table(lambda t: profile.casadi_expr(t), t0, t1, nu)


def smooth_table(expr: Any, t0: float, t1: float, ncol: int
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, "np.ndarray | None"]:
    """Values and time derivatives of ``expr(t)`` (a CasADi expression builder) every :data:`SAMPLE_STEP`."""
    n = max(50, int(np.ceil((t1 - t0) / SAMPLE_STEP)) + 1)
    ts = np.linspace(t0, t1, n)
    tsym = ca.SX.sym("t")
    e = ca.densify(ca.vertcat(expr(tsym)))
    fun = ca.Function("u_of_t", [tsym], [e, ca.densify(ca.jacobian(e, tsym))])
    vals = np.asarray(fun.map(n)(ts.reshape(1, -1))[0], dtype=float).T.reshape(n, ncol)
    # one-sided slopes from just inside each interval: profiles switch with if_else, whose AD derivative
    # at the switching time is one side's (QuinticMove: d3theta/dt3 = 0 at its start and end)
    eps = 1e-9 * (ts[1] - ts[0])
    d_right = np.asarray(fun.map(n)((ts + eps).reshape(1, -1))[1], dtype=float).T.reshape(n, ncol)
    d_left = np.asarray(fun.map(n)((ts - eps).reshape(1, -1))[1], dtype=float).T.reshape(n, ncol)
    der = np.stack([d_right, d_left])
    return _with_jumps(fun, ts, vals, der)


#: largest number of sample intervals searched for a jump (a torque with more is left as sampled)
MAX_JUMPS = 1000


def _with_jumps(fun: ca.Function, ts: np.ndarray, vals: np.ndarray, der: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The sampled table with every jump of the input located and inserted as a duplicate knot (the
    steps then end on it).  A jump inside a sample interval would otherwise be a cubic ramp over it
    (tests/test_integrators.py measures the difference).  An interval is searched when its values differ
    from the trapezoid rule on its end slopes by more than a smooth input's O(h^3) allows; the search
    bisects to the largest change and keeps a jump only if one remains at ``1e-13`` s."""
    h = ts[1] - ts[0]
    scale = max(float(np.abs(vals).max()), 1e-300)
    defect = np.abs(vals[1:] - vals[:-1] - 0.5 * h * (der[0][:-1] + der[1][1:])).max(axis=1)
    suspects = np.nonzero(defect > 1e-6 * scale)[0][:MAX_JUMPS]
    if suspects.size == 0:
        return ts, vals, np.zeros(0), der

    def value(t: float) -> tuple[np.ndarray, np.ndarray]:
        v, d = fun(t)
        return np.asarray(v, dtype=float).ravel(), np.asarray(d, dtype=float).ravel()

    knots = []                                   # (t, left value, right value, left slope, right slope)
    for i in suspects:
        a, b = float(ts[i]), float(ts[i + 1])
        va, vb = vals[i], vals[i + 1]
        while b - a > 1e-13 * max(1.0, abs(b)):
            m = 0.5 * (a + b)
            vm = value(m)[0]
            if np.abs(vm - va).max() >= np.abs(vb - vm).max():
                b, vb = m, vm
            else:
                a, va = m, vm
        if np.abs(vb - va).max() > 1e-9 * scale:
            knots.append((b, va, vb, value(a)[1], value(b)[1]))
    if not knots:
        return ts, vals, np.zeros(0), der
    jt = np.array([k[0] for k in knots])
    keep = np.abs(ts[:, None] - jt[None, :]).min(axis=1) > 1e-12 * max(1.0, float(np.abs(ts).max()))
    t_new = np.concatenate([ts[keep], jt, jt])
    v_new = np.vstack([vals[keep], [k[1] for k in knots], [k[2] for k in knots]])
    right = np.vstack([der[0][keep], [k[3] for k in knots], [k[4] for k in knots]])
    left = np.vstack([der[1][keep], [k[3] for k in knots], [k[4] for k in knots]])
    side = np.concatenate([np.zeros(int(keep.sum())), np.zeros(jt.size), np.ones(jt.size)])
    order = np.lexsort((side, t_new))            # by time; at a jump the left value first
    return t_new[order], v_new[order], jt, np.stack([right[order], left[order]])


# --------------------------------------------------------------------------
# drivers of fm.simulate / fm.simulate_motion
# --------------------------------------------------------------------------
def _chunks(n: int, chunks: "int | None", progress: Any) -> list[tuple[int, int]]:
    k = int(chunks) if chunks is not None else (8 if progress is not None else 1)
    k = max(1, min(k, n - 1))
    size = -(-(n - 1) // k)
    return [(i, min(i + size, n - 1)) for i in range(0, n - 1, size)]


def run(model: FlexibleManipulator, tt: np.ndarray, x0: np.ndarray, tab: tuple, *, rtol: float,
               atol: float, max_step: Any, max_num_steps: int, max_state: float, bound: Callable,
               chunks: Any, progress: Any, free: Any = None, prescribed: Any = None
               ) -> tuple[np.ndarray, np.ndarray, str, str, dict]:
    """Run :func:`integrate` chunk by chunk; keep the prefix on failure."""
    tab_t, tab_u, bp, tab_d = tab
    X = np.full((tt.size, x0.size), np.nan)
    X[0] = x0
    stats: dict[str, Any] = {"nsteps": 0, "naccepted": 0, "nrejected": 0, "nfevals": 0, "nlinsetups": 0,
                             "nniters": 0, "n_chunks": 0}
    status, message, reached, h = "success", "", tt.size - 1, None
    for i0, i1 in _chunks(tt.size, chunks, progress):
        out = integrate(model, tt[i0: i1 + 1], X[i0], tab_t, tab_u, bp, rtol=rtol, atol=atol,
                                   max_step=max_step, max_num_steps=max_num_steps, max_state=max_state,
                                   free=free, prescribed=prescribed, first_step=h, table_d=tab_d)
        st = out["stats"]
        for key in ("nsteps", "naccepted", "nrejected", "nfevals", "nlinsetups", "nniters"):
            stats[key] += st[key]
        stats["n_chunks"] += 1
        h = st["h_last"]
        m = out["x"].shape[0]                      # rows of this chunk reached (the first is X[i0])
        X[i0: i0 + m] = out["x"]
        bad = bound(out["x"])
        if bad is not None:
            k, why = bad
            reached = i0 + k - 1 if k > 0 else i0
            status, message = "blow_up", f"stopped at t = {tt[i0 + k]:.6g} s: {why}"
            break
        if out["code"] != 0:
            reached = i0 + m - 1
            status, message = failure_message(out["code"], out["t_reached"], float(tt[reached]),
                                                         int(max_num_steps), max_state)
            break
        if progress is not None:
            progress(float(tt[i1]), float(tt[-1]))
    return X[: reached + 1], tt[: reached + 1], status, message, stats


def simulate_torque(model: FlexibleManipulator, tt: np.ndarray, profile: TorqueProfile, u_samples: np.ndarray,
                    x0: np.ndarray, nan_msg: str, metadata: dict, start: float, *, rtol: float, atol: float,
                    max_step: Any, max_num_steps: int, max_state: float, max_deflection: float, chunks: Any,
                    progress: Any) -> SimulationResult:
    """``fm.simulate`` with Radau (arguments already checked)."""
    tab = input_table(profile, float(tt[0]), float(tt[-1]), model.nu)
    metadata["torque_input"] = "table"
    metadata["restart_each_interval"] = False
    X, t_done, status, message, stats = run(
        model, tt, x0, tab, rtol=rtol, atol=atol, max_step=max_step, max_num_steps=max_num_steps,
        max_state=max_state, bound=bound_checker(model, max_state, max_deflection), chunks=chunks,
        progress=progress)
    if status == "success" and nan_msg:
        status, message = "nan_input", f"stopped at t = {t_done[-1]:.6g} s: {nan_msg}"
    stats["wall_time"] = time.perf_counter() - start
    if status == "success":
        message = f"integrated t = {tt[0]:g}..{tt[-1]:g} s with radau ({stats['nsteps']} steps)"
    return SimulationResult(t_done, X, u_samples[: t_done.size], model.state_names, model.params,
                            status == "success", status, message, stats, metadata, model=model)


def motion_free(model: FlexibleManipulator, tt: np.ndarray, motion_fun: ca.Function, r0: np.ndarray,
                  free: list[int], th_idx: list[int], **kw: Any
                  ) -> tuple[np.ndarray, np.ndarray, str, str, dict]:
    """The free coordinates under a prescribed motion with Radau (the motion tabulated, cubic Hermite)."""
    nu = model.nu
    tab = smooth_table(lambda t: ca.vertcat(ca.DM.zeros(nu), *motion_fun(t)), float(tt[0]),
                                  float(tt[-1]), nu + 3 * len(th_idx))
    w_index, lengths = [], []
    for link, idx in zip(model.params.links, model.elastic_indices):
        for j in idx[0::2]:
            w_index.append(free.index(j))
            lengths.append(link.length)
    max_state, max_deflection = kw.pop("max_state"), kw.pop("max_deflection")
    return run(model, tt, r0, tab, max_state=max_state,
                      bound=bound_checker(model, max_state, max_deflection, w_index, lengths),
                      free=free, prescribed=th_idx, **kw)
