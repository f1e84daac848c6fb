"""Shared set-up of the benchmark problems (not a public module)."""

from __future__ import annotations

import statistics
import time
from typing import Callable

import casadi as ca
import numpy as np

import flexmanip as fm

T_END = 1.0
RTOL, ATOL = 1e-6, 1e-8


def paper_problem(n_elements: int = 2, compile: "bool | str" = "auto"):
    """Paper arm with payload and gravity, at rest hanging straight down (static equilibrium).

    Returns (model, x0); the torques are :func:`torque_mx` / :func:`torque_np`.
    """
    p = fm.ManipulatorParams.paper(payload=True, n_elements=n_elements)
    model = fm.FlexibleManipulator(p, compile=compile)
    x0 = fm.static_equilibrium(model, theta=[-np.pi / 2, 0.0]).x
    return model, np.asarray(x0, dtype=float)


def torque_mx(t):
    """tau1 = 2 sin(4 pi t), tau2 = sin(4 pi t) [N m] as a CasADi expression."""
    return ca.vertcat(2 * ca.sin(4 * ca.pi * t), ca.sin(4 * ca.pi * t))


def torque_np(t: float) -> np.ndarray:
    s = np.sin(4 * np.pi * t)
    return np.array([2 * s, s])


def scipy_functions(model: fm.FlexibleManipulator) -> tuple[Callable, Callable]:
    """``rhs(t, x)`` and ``jacobian(t, x)`` for scipy's solvers: the compiled right-hand side and its
    Newton Jacobian (:mod:`flexmanip.codegen`) under :func:`torque_np`.  The model must be compiled."""
    comp = model.compiled
    ode = comp.ode
    jac = ca.external("jac_ode_sim", str(comp.library))
    zero = np.zeros(model.nx)

    def rhs(t, x):
        return ode(x, torque_np(t)).full().ravel()

    def jacobian(t, x):
        return jac(x, torque_np(t), zero)[0].full()

    return rhs, jacobian


def cvodes(ode: ca.Function, nx: int, rtol: float = RTOL, atol: float = ATOL, t_end: float = T_END,
           **opts) -> ca.Function:
    """A CVODES integrator over [0, t_end] of ``ode(x, u(t))`` (MX graph, so ``ode`` may be external)."""
    x = ca.MX.sym("x", nx)
    t = ca.MX.sym("t")
    o = {"abstol": atol, "reltol": rtol, "max_num_steps": 10**7}
    o.update(opts)
    return ca.integrator("F", "cvodes", {"x": x, "t": t, "ode": ode(x, torque_mx(t))}, 0.0, [t_end], o)


def timed(fn: Callable[[], object], repeat: int = 3, last: bool = False):
    """Median wall time of ``repeat`` calls and the last result (and the last call's time if ``last``)."""
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return (statistics.median(times), out, times[-1]) if last else (statistics.median(times), out)


def weighted_error(x: np.ndarray, ref: np.ndarray, rtol: float = RTOL, atol: float = ATOL) -> float:
    """max_i |x_i - ref_i| / (atol + rtol |ref_i|): <= 1 means agreement to the tolerance."""
    x, ref = np.ravel(x), np.ravel(ref)
    return float(np.max(np.abs(x - ref) / (atol + rtol * np.abs(ref))))


def machine() -> str:
    """One line about the machine: CPUs, load average, CasADi version (timings depend on them)."""
    import os
    import platform
    load = os.getloadavg() if hasattr(os, "getloadavg") else (float("nan"),) * 3
    return (f"[{platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load average "
            f"{load[0]:.2f} {load[1]:.2f} {load[2]:.2f}, casadi {ca.__version__}]")


def machine() -> str:
    """One line naming the machine a benchmark ran on (cores, CPU model, load), for its CSV header."""
    import os
    import platform

    cpu = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            names = [ln.split(":", 1)[1].strip() for ln in fh if ln.startswith("model name")]
        cpu = names[0] if names else cpu
    except OSError:
        pass
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    return f"{os.cpu_count()} cores, {cpu}, Python {platform.python_version()}, load {load:.1f}"


def write_results(name: str, rows: "list[dict]", *, note: str = "") -> "str":
    """Write a benchmark's table to ``docs/benchmarks/<name>.csv``, the data of the docs' Benchmarks page.

    The first lines are ``#`` comments: the machine (:func:`machine`), the date and ``note`` (what was
    measured, how to rerun it); then a header row of the union of the rows' keys, then one row per dict.
    Returns the path written.
    """
    import csv
    import datetime
    import pathlib

    out = pathlib.Path(__file__).resolve().parent.parent / "docs" / "benchmarks" / f"{name}.csv"
    out.parent.mkdir(parents=True, exist_ok=True)
    keys: list[str] = []
    for row in rows:
        keys += [k for k in row if k not in keys]
    with open(out, "w", newline="", encoding="utf-8") as fh:
        fh.write(f"# machine: {machine()}\n# date: {datetime.date.today().isoformat()}\n")
        for line in note.strip().splitlines():
            fh.write(f"# {line}\n")
        writer = csv.DictWriter(fh, fieldnames=keys)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: (f"{v:.4g}" if isinstance(v, float) else v) for k, v in row.items()})
    return str(out)
