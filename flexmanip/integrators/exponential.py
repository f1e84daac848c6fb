"""Exponential Rosenbrock–Euler for an arm near rest under held torques (a move's settle window).

Why: in a settle window the arm vibrates about rest with a small amplitude,
so its dynamics are their linearisation about the current state up to a small
remainder.  Radau has to follow every vibration it resolves (the 460 Hz joint
torsion of the paper arm) step by step; a step of length ``h`` here is::

    x(t_n + tau) = x_n + tau phi_1(tau J_n) F(x_n),    J_n = dF/dx (x_n)

(Hochbruck & Ostermann, Acta Numerica 19, 2010: exponential Rosenbrock–Euler),
exact for linear dynamics at any frequency; its error comes from the
nonlinearity alone (the configuration's drift, terms of second order in the
vibration) and is second order in ``h``.  The samples inside a step are the
same affine flow over the output spacing: one matrix exponential per step.
How: ``M``, ``f`` and the Jacobian of ``f - M a`` (``a = M^-1 f``) are compiled
to C and cached on disk; the first compilation for a model runs in a background
thread (:func:`functions`) and the caller integrates otherwise until it is
there.  :func:`settle_window` halves the step until the outputs the caller reads
agree between two steps.
"""

from __future__ import annotations

import hashlib
import math
import os
import shutil
import tempfile
import threading
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import casadi as ca
import numpy as np
import scipy.linalg as sla

from ..model import FlexibleManipulator

__all__ = ["WindowFunctions", "WindowRun", "functions", "near_rest", "settle_window", "STEPS"]

#: step lengths [s] :func:`settle_window` tries, each half the last (the step each window ended at and
#: its accuracy: benchmarks/check_integrators.py)
STEPS = (0.01, 0.005, 0.0025)


class WindowFunctions:
    """The compiled ``M, f`` and Jacobians of one model, evaluated into preallocated buffers.

    Parameters
    ----------
    model : FlexibleManipulator
        The arm.
    compiled : dict of str to casadi.Function
        ``ew_Mf(x, u) -> (M, f)``, ``ew_jq(x, u, a) -> d(f - M a)/dq`` and
        ``ew_jv(x, u) -> df/dqd`` (compiled externals).
    """

    def __init__(self, model: FlexibleManipulator, compiled: dict) -> None:
        nq, nx, nu = model.nq, model.nx, model.nu
        self.nq, self.nx = nq, nx
        self._x, self._u, self._a = np.zeros(nx), np.zeros(nu), np.zeros(nq)
        self._M, self._f = np.zeros(nq * nq), np.zeros(nq)
        self._jq, self._jv = np.zeros(nq * nq), np.zeros(nq * nq)
        self._calls = []
        self._lock = threading.Lock()                # one evaluation at a time: the buffers are shared
        for name, args, outs in (("ew_Mf", (self._x, self._u), (self._M, self._f)),
                                 ("ew_jq", (self._x, self._u, self._a), (self._jq,)),
                                 ("ew_jv", (self._x, self._u), (self._jv,))):
            buf, trigger = compiled[name].buffer()
            for i, a in enumerate(args):
                buf.set_arg(i, memoryview(a))
            for i, o in enumerate(outs):
                buf.set_res(i, memoryview(o))
            self._calls.append((buf, trigger))      # the buffers must outlive the triggers

    def linearise(self, x: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``F(x) = [qd, M^-1 f]`` and its Jacobian ``J`` (the formula of :mod:`flexmanip.linearize`)."""
        nq, nx = self.nq, self.nx
        with self._lock:
            self._x[:] = x
            self._u[:] = u
            self._calls[0][1]()
            M = self._M.reshape(nq, nq).T.copy()         # CasADi stores column-major
            a = np.linalg.solve(M, self._f)
            self._a[:] = a
            self._calls[1][1]()
            self._calls[2][1]()
            rhs = np.hstack([self._jq.reshape(nq, nq).T, self._jv.reshape(nq, nq).T])
        J = np.zeros((nx, nx))
        J[:nq, nq:] = np.eye(nq)
        J[nq:] = np.linalg.solve(M, rhs)
        return np.concatenate([x[nq:], a]), J


def _symbolic(model: FlexibleManipulator) -> list[ca.Function]:
    s = model.symbols()
    q, qd, x, u, M, f = s["q"], s["qd"], s["x"], s["u"], s["M"], s["f"]
    a = ca.SX.sym("a", model.nq)
    # three units: gcc compiles them in parallel (the Jacobians dominate); dense outputs, since the
    # buffers are read as dense column-major matrices
    d = ca.densify
    return [ca.Function(_NAMES[0], [x, u], [d(M), d(f)]),
            ca.Function(_NAMES[1], [x, u, a], [d(ca.jacobian(f - ca.mtimes(M, a), q))]),
            ca.Function(_NAMES[2], [x, u], [d(ca.jacobian(f, qd))])]


#: the compiled functions' names
_NAMES = ("ew_Mf", "ew_jq", "ew_jv")


def _library_path(model: FlexibleManipulator, compiler: str) -> Path:
    """Where the model's window library is kept: named by a SHA-256 of the model's ``M`` and ``f`` (cheap
    to serialise, unlike the Jacobians), this module's version, CasADi's, the compiler and its flags."""
    from .. import codegen

    h = hashlib.sha256()
    for part in ("exponential-1", ca.__version__, compiler, " ".join(codegen.DEFAULT_FLAGS),
                 model.mass_matrix.serialize(), model.force.serialize()):
        h.update(part.encode() + b"\0")
    return codegen.cache_dir() / f"flexmanip_window_{h.hexdigest()[:32]}{codegen._SUFFIX}"


class _Entry:
    """The compiled functions of a model: loaded from the disk cache, or compiled in a thread."""

    def __init__(self, model: FlexibleManipulator) -> None:
        from .. import codegen

        self.value: "WindowFunctions | None" = None
        self.thread: "threading.Thread | None" = None
        compiler = codegen.find_compiler()
        if not getattr(model, "_compile_enabled", True) or not codegen.compile_enabled("auto") or compiler is None:
            return
        path = _library_path(model, compiler)
        if path.is_file():
            self.value = WindowFunctions(model, {name: ca.external(name, str(path)) for name in _NAMES})
            return

        def build() -> None:
            out = codegen.try_compile_functions(_symbolic(model))
            if out is None:
                return
            with tempfile.NamedTemporaryFile(dir=path.parent, prefix=".window_", delete=False) as tmp:
                shutil.copyfile(out.library, tmp.name)
            os.replace(tmp.name, path)                 # atomic: concurrent processes see all or nothing
            self.value = WindowFunctions(model, out.functions)

        self.thread = threading.Thread(target=build, name="flexmanip-window-compile", daemon=True)
        self.thread.start()


def functions(model: FlexibleManipulator, *, wait: bool = False) -> "WindowFunctions | None":
    """The model's compiled window functions, or None while they are compiled (or where they cannot be).

    The first call for a model loads them from the disk cache or starts their
    compilation in a background thread; None without a C compiler or with
    compilation switched off (``compile=False``, ``FLEXMANIP_NO_COMPILE=1``).

    Parameters
    ----------
    model : FlexibleManipulator
        The arm.
    wait : bool
        Wait for a compilation under way.

    Returns
    -------
    WindowFunctions or None
    """
    entry = model.cache.get("exponential.functions", lambda: _Entry(model))
    if wait and entry.thread is not None:
        entry.thread.join()
    return entry.value


def _substeps(dt: float, n: int, step: float) -> tuple[int, int, int]:
    """How :func:`near_rest` covers ``n`` output intervals of ``dt`` with steps of about ``step``:
    sub-intervals per output interval, sub-intervals per step, and the steps taken."""
    r = max(1, math.ceil(dt / step - 1e-9))          # sub-intervals per output interval
    k = max(1, int(round(step * r / dt))) if r == 1 else 1
    return r, k, math.ceil(n * r / k)


def near_rest(fns: WindowFunctions, x0: np.ndarray, u: np.ndarray, dt: float, n: int, step: float) -> np.ndarray:
    """Integrate ``n`` output intervals of ``dt`` from ``x0`` under the constant torque ``u``.

    Parameters
    ----------
    fns : WindowFunctions
        The model's compiled functions (:func:`functions`).
    x0 : numpy.ndarray (nx,)
        Initial state.
    u : numpy.ndarray (nu,)
        Joint torques, held [N m].
    dt : float
        Output spacing [s] (> 0).
    n : int
        Output intervals (>= 1).
    step : float
        Step length [s] (the Jacobian is taken once per step); an output
        interval longer than it is split evenly.

    Returns
    -------
    numpy.ndarray (n + 1, nx)
        The states at ``t0 + k dt``; rows after a non-finite state are NaN.
    """
    nx = fns.nx
    r, k, _ = _substeps(dt, n, step)
    delta = dt / r
    X = np.full((n + 1, nx), np.nan)
    X[0] = x0
    aug = np.zeros((nx + 1, nx + 1))
    x = np.array(x0, dtype=float)
    done = 0                                         # sub-intervals integrated
    total = n * r
    with np.errstate(over="ignore", invalid="ignore"):          # a blow-up ends the run below, quietly
        while done < total:
            m = min(k, total - done)
            F, J = fns.linearise(x, u)
            if not (np.all(np.isfinite(F)) and np.all(np.isfinite(J))):
                X[done // r + 1:] = np.nan
                break
            aug[:nx, :nx] = J * delta
            aug[:nx, nx] = F * delta
            E = sla.expm(aug)
            P, c = E[:nx, :nx], E[:nx, nx]
            z = np.zeros(nx)
            for i in range(1, m + 1):
                z = P @ z + c
                if (done + i) % r == 0:
                    X[(done + i) // r] = x + z
            x = x + z
            done += m
            if not np.all(np.isfinite(x)):
                X[(done - m) // r + 1:] = np.nan
                break
    return X


@dataclass
class WindowRun:
    """A settle window integrated by :func:`settle_window`.

    Attributes
    ----------
    x : numpy.ndarray (n + 1, nx)
        The states of the finest step tried.
    success : bool
        The outputs agreed between the last two step lengths to the tolerance.
    step : float
        Step length of ``x`` [s].
    estimate : float
        Largest difference of the outputs between ``step`` and twice it (inf
        after a single step length).
    steps : int
        Steps taken over all step lengths tried.
    message : str
        What happened.
    """

    x: np.ndarray
    success: bool
    step: float
    estimate: float
    steps: int
    message: str


def settle_window(fns: WindowFunctions, x0: np.ndarray, u: np.ndarray, dt: float, n: int,
                  outputs: Callable[[np.ndarray], np.ndarray], tol: float, *,
                  steps: tuple[float, ...] = STEPS) -> WindowRun:
    """Integrate a settle window, halving the step until the outputs agree to ``tol`` between two steps.

    The error of a step longer than the vibration's period is not second order
    in the step (the Jacobian is taken at one phase of the vibration): two step
    lengths agree only where both are accurate, so their largest difference is
    the estimate (not a third of it).

    Parameters
    ----------
    fns, x0, u, dt, n
        As in :func:`near_rest`.
    outputs : callable
        ``outputs(X) -> numpy.ndarray`` of the window's states: what must be
        accurate (the judge: its residual figure; the trajectory between the
        figure's peaks may be off in phase by more, see ``benchmarks/check_integrators.py``).
    tol : float
        Wanted absolute error of the outputs (> 0).
    steps : tuple of float
        Step lengths to try [s], decreasing.

    Returns
    -------
    WindowRun
        ``success`` False when no two successive step lengths agree (the
        window is too far from rest for this method: the caller integrates it
        otherwise).
    """
    counts = [_substeps(dt, n, h)[2] for h in steps]
    X = near_rest(fns, x0, u, dt, n, steps[0])
    taken = counts[0]
    prev = np.asarray(outputs(X), dtype=float) if np.all(np.isfinite(X)) else None
    estimate = math.inf
    for h, c in zip(steps[1:], counts[1:]):
        if prev is None:
            break
        X = near_rest(fns, x0, u, dt, n, h)
        taken += c
        value = np.asarray(outputs(X), dtype=float) if np.all(np.isfinite(X)) else None
        if value is None:
            break
        estimate = float(np.max(np.abs(value - prev)))
        if estimate <= tol:
            return WindowRun(X, True, h, estimate, taken, f"outputs agree to {estimate:.2e} at steps {2 * h:g} and {h:g} s")
        prev = value
    return WindowRun(X, False, steps[-1], estimate, taken,
                     f"the outputs did not agree to {tol:.2e} down to step {steps[-1]:g} s (difference {estimate:.2e}): "
                     "the window is too far from rest for this method, or not finite")
