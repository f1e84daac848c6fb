"""Radau IIA (order 5) with step control for the undamped structural dynamics of the arm.

``fm.simulate(model, t, torque, integrator="radau")`` and
``fm.simulate_motion(..., integrator="radau")`` use this module.

Why Radau IIA and not BDF or generalized-α
-------------------------------------------
The arm's finite-element modes are undamped and reach 9.7e3 rad/s (paper arm)
and 1.8e5 rad/s (8 elements per link).  CVODES's BDF of order 3-5 is not
stable near the imaginary axis, so its step follows the highest mode, not the
accuracy wanted (issue 12: loosening rtol does not reduce the ~2e4 steps per
second).  Two unconditionally stable candidates were measured with fixed steps
on the paper arm (payload, hanging, tau = (2, 1) sin 4 pi t, 1 s; error = max
|tip - tip_ref| / max |tip_ref| on a 1 kHz grid, reference CVODES rtol 1e-11):

=========================  ========  ==========  ==============
method                     step [s]  tip error   M, f evaluations
=========================  ========  ==========  ==============
generalized-α, ρ∞ = 0.8    2.5e-4    7.8e-3      15 k
generalized-α, ρ∞ = 0.8    6.25e-5   6.7e-4      51 k
Radau IIA (5)              1e-3      1.2e-4      9 k
Radau IIA (5)              5e-4      1.1e-4      24 k (tight Newton)
=========================  ========  ==========  ==============

Generalized-α is second order: 1e-3 needs ~1.6e4 steps per simulated second,
more work than CVODES.  Radau IIA is fifth order and L-stable: at 1e-3 steps of
1-2 ms suffice, ~1/20 of CVODES's steps; the unresolved modes (ω h >> 1) are
damped, the ones carrying the motion (ω h < 1) are not (see "Dissipation").

How
---
The step loop runs in C (``radau5.c``), compiled once per model with the
CasADi-generated C of the residual ``M(q) a - f(x, u)`` and of ``M(q)`` and cached like
:mod:`flexmanip.codegen` (a Python loop over steps costs ~30 µs per CasADi
call, as much as the whole step).  The unknowns are the three stage
accelerations; simplified Newton uses ``M`` at the step start and the spring
stiffness ``K`` and damping ``C`` frozen at the origin (exact for the linear
springs; replaced by a difference Jacobian of the residual when Newton
contracts slowly, e.g. large rigid-body motion with long steps), decoupled by
the eigenvectors of the Butcher matrix into one real and one complex
``nq x nq`` LU (as in Hairer & Wanner's RADAU5).  The local error estimate is
RADAU5's (embedded order 3, filtered so that it stays bounded on the stiff
modes), with the error test on the positions only (what users read: angles,
deflections, end effector; velocity errors show up in the positions of the
following steps).  Measured on the paper arm: with the velocities in the test
too, the step count jumps erratically with the tolerance (rtol 1e-3: 667
steps, 9.8e-4 tip error; 1e-4: 5644 steps, 4.7e-5), as the estimate of the
barely resolved modes' velocities takes over; positions only: 619 steps for
4.4e-4 (rtol 3e-6), 808 for 2.0e-4 (1e-6), 3279 for 9.8e-5 (1e-7).
``structural.integrate(..., velocity_atol=...)`` puts them back.
The torque enters as a table: exact for
:class:`~flexmanip.profiles.PiecewiseConstant` / ``PiecewiseLinear`` /
``PiecewiseCubic`` (steps end on their knots), other profiles sampled every :data:`SAMPLE_STEP` s with their
AD time derivative and interpolated by cubic Hermite polynomials (error ≤
``SAMPLE_STEP**4 max|d4 tau/dt4| / 384``, ~1e-10 of the amplitude for the 2 Hz
sine of the benchmarks).  Prescribed motions are tabulated the same way (angle,
rate, acceleration and their derivatives).

Dissipation
-----------
On an undamped mode ``y'' = -ω² y`` one step multiplies the mode's amplitude by
the spectral radius of Radau IIA's stability function
``R(z) = (1 + 2z/5 + z²/20) / (1 - 3z/5 + 3z²/20 - z³/60)`` at ``z = i ω h``
(:func:`amplification`): ``|R| ≈ 1 - 1.3e-4 (ωh)^6`` for the resolved modes (1 - 1.3e-4 per step at
ωh = 1, 1 - 1.5e-6 at the ωh ≈ 0.5 the 50 Hz modes see at 1e-3 accuracy) and
``|R| ≈ 3/(ωh) -> 0`` for the unresolved ones (L-stability: 0.32 per step at
ωh = 10, 0.003 at ωh = 1000).  Energy in the
modes above ~1/h is removed, which is the point; the tests check ``|R|``
against a single undamped mode and the energy of the free arm.

Accuracy settings (``benchmarks/work_precision.py``; the table in the README)
----------------------------------------------------------------------------
The tolerances are the local-error tolerances of the state; the tip-deflection
error they give was measured on the benchmark problems and is listed in the
README ("Speed").  :data:`ACCURACY` maps a target relative tip error to
tolerances that met it on all three meshes.
"""

from __future__ import annotations

import ctypes
import functools
import hashlib
import os
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from . import _validate as _v

__all__ = ["amplification", "butcher", "library", "integrate", "tolerances", "ACCURACY", "SAMPLE_STEP"]

#: sampling step [s] of smooth torque profiles / motions for the (cubic Hermite) input table
SAMPLE_STEP = 1e-3
#: relative tip-deflection error -> rtol (atol = rtol / 100) that reached it on every mesh of
#: benchmarks/work_precision.py (2, 4, 8 el/link; largest error measured: 1.5e-3 ... see README "Speed")
ACCURACY = {1e-2: 1e-5, 1e-3: 3e-6, 1e-4: 1e-7, 1e-5: 1e-8}

_STATUS = {
    1: ("step_failure", "too many steps in one output interval (max_num_steps = {mns})"),
    2: ("step_failure", "the step size fell below its minimum (error test or Newton failures)"),
    3: ("step_failure", "the right-hand side could not be evaluated (NaN/Inf) even with tiny steps"),
    4: ("blow_up", "|x| exceeded max_state = {ms:g} (blow-up)"),
    5: ("step_failure", "singular iteration matrix"),
    6: ("step_failure", "out of memory"),
}
_FLAGS = ("-O1",)
_LOCK = threading.Lock()
_LIBS: dict[str, ctypes.CDLL] = {}


def tolerances(accuracy: float) -> dict[str, float]:
    """``rtol``/``atol`` for ``integrator="radau"`` that met a relative tip-deflection error.

    ``fm.simulate(model, t, torque, integrator="radau", **tolerances(1e-3))``.  The
    levels were measured on the benchmark problem (paper arm, 2/4/8 elements
    per link, forced sine response over 1 s; :data:`ACCURACY`); the error is
    the largest tip-deflection error over the run relative to the largest tip
    deflection.  Motions that excite the high modes strongly (torque steps)
    or long horizons (phase error grows with time) need a check against a
    tighter run.

    Parameters
    ----------
    accuracy : float
        Wanted relative tip-deflection error, in [1e-5, 1e-2]; rounded down to
        the next tabulated level (1e-2, 1e-3, 1e-4, 1e-5).

    Returns
    -------
    dict
        ``{"rtol": ..., "atol": ...}``.

    Raises
    ------
    ValueError
        If ``accuracy`` is not a number in [1e-5, 1e-2].
    """
    accuracy = _v.real("accuracy", accuracy, low=1e-5, high=1e-2)
    level = max(k for k in ACCURACY if k <= accuracy * (1 + 1e-12))
    rtol = ACCURACY[level]
    return {"rtol": rtol, "atol": rtol * 1e-2}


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
    for part in ("radau-2", ca.__version__, compiler, " ".join(_FLAGS)):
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
    return model.cache.get("structural.radau_library", lambda: _build_library(model, directory))


def _build_library(model: Any, directory: "str | os.PathLike | None") -> RadauLibrary:
    """Compile (or load from the disk cache) the Radau integrator of ``model``."""
    from .codegen import _SUFFIX, cache_dir, find_compiler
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
                gen = Path(tmp) / "fm_model.c"
                cg = ca.CodeGenerator(gen.name, {"with_header": False, "casadi_int": "long long int"})
                cg.add(resid)
                cg.add(mass)
                cg.generate(str(tmp) + os.sep)
                out = Path(tmp) / path.name
                cmd = [compiler, *_FLAGS, "-shared", "-fPIC", str(Path(__file__).with_name("radau5.c")),
                       str(gen), "-o", str(out), "-lm"]
                proc = subprocess.run(cmd, capture_output=True, text=True)
                if proc.returncode != 0 or not out.is_file():
                    raise RuntimeError(f"compilation failed ({' '.join(cmd)}):\n{proc.stderr[-2000:]}")
                os.replace(out, path)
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

    return model.cache.get("structural.frozen_matrices", build)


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
    optimiser's torque) is the table itself, exact, breakpoints at its knots; other profiles are sampled every :data:`SAMPLE_STEP` with their time
    derivative (AD of ``casadi_expr``) for cubic Hermite interpolation (error
    ``SAMPLE_STEP**4 max|d4 tau/dt4| / 384``).
    """
    from .profiles import PiecewiseConstant, PiecewiseCubic, PiecewiseLinear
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
    return ts, vals, np.zeros(0), der
