"""Benchmark: how cost grows with the mesh, 1..16 elements per link.

For each number of elements per link of the paper arm (payload, gravity, the
sim_paper.py problem): model build time, ``ode`` instructions, time per RHS
evaluation (VM and compiled), compile time, and the wall time of the 1 s
simulation (CVODES, rtol 1e-6, atol 1e-8, compiled RHS + Newton Jacobian,
else the VM).  Ends with the growth exponents fitted to time ~ nq^p.

Big meshes compile and simulate slowly (the highest beam mode grows like
n_elements^2, and with it the number of steps): options bound the work.
A simulation that would exceed ``--sim-budget`` seconds is run over a shorter
horizon and reported per simulated second, marked "(T = ...)".

Run:  python benchmarks/scaling.py [--elements 1 2 4 8 16] [--max-compile 100000] [--sim-budget 120]
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np

from flexmanip import codegen

from _common import machine, T_END, cvodes, paper_problem


def rhs_time(F, model, batch=200):
    X = np.tile(np.asarray(model.rest_state([-1.0, 0.3])), (batch, 1)).T
    X[model.nq:] = 0.1
    U = np.ones((model.nu, batch))
    Fm = F.map(batch)
    Fm(X, U)
    t0 = time.perf_counter()
    Fm(X, U)
    return (time.perf_counter() - t0) / batch


def fit_exponent(nq, t):
    ok = [(a, b) for a, b in zip(nq, t) if b is not None and np.isfinite(b) and b > 0]
    if len(ok) < 2:
        return float("nan")
    a, b = np.log(np.array(ok)).T
    return float(np.polyfit(a, b, 1)[0])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--elements", type=int, nargs="+", default=[1, 2, 4, 8, 16])
    ap.add_argument("--max-compile", type=int, default=100000,
                    help="compile only models with at most this many ode instructions")
    ap.add_argument("--sim-budget", type=float, default=120.0, help="seconds per simulation (estimated)")
    ap.add_argument("--flags", default="-O1")
    args = ap.parse_args()
    print(machine())
    rows = []
    with tempfile.TemporaryDirectory(prefix="flexmanip_scaling_") as cache:
        print(f"{'el/link':>7s} {'nq':>4s} {'build s':>8s} {'instr':>8s} {'VM rhs us':>10s} {'compile s':>9s} "
              f"{'C rhs us':>9s} {'steps':>8s} {'sim s per 1 s':>14s}")
        for n in args.elements:
            t0 = time.perf_counter()
            model, x0 = paper_problem(n, compile=False)
            t_build = time.perf_counter() - t0
            n_instr = model.ode.n_instructions()
            t_vm = rhs_time(model.ode, model)
            comp, t_comp, t_c = None, None, None
            if n_instr <= args.max_compile and codegen.find_compiler():
                comp = codegen.compile_model(model, directory=cache, flags=tuple(args.flags.split()))
                t_comp, t_c = comp.seconds, rhs_time(comp.ode, model)
                model._compiled, model._compile_tried = comp, True
            ode = codegen.simulation_ode(model)        # compiled if compiled above, else VM + Newton Jacobian
            # probe 2 ms to estimate the cost of the full second
            F = cvodes(ode, model.nx, t_end=0.002)
            t0 = time.perf_counter()
            F(x0=x0)
            est = (time.perf_counter() - t0) * T_END / 0.002
            horizon = T_END if est <= args.sim_budget else max(0.002, T_END * args.sim_budget / est)
            F = cvodes(ode, model.nx, t_end=horizon)
            t0 = time.perf_counter()
            F(x0=x0)
            wall = time.perf_counter() - t0
            steps = F.stats()["nsteps"]
            per_s = wall * T_END / horizon
            mark = "" if horizon == T_END else f" (T = {horizon:.3g} s)"
            tag = "C" if comp is not None else "VM"
            rows.append((n, model.nq, t_build, n_instr, t_vm, t_comp, t_c, per_s))
            print(f"{n:7d} {model.nq:4d} {t_build:8.2f} {n_instr:8d} {t_vm * 1e6:10.1f} "
                  f"{'-' if t_comp is None else f'{t_comp:9.2f}':>9s} "
                  f"{'-' if t_c is None else f'{t_c * 1e6:9.2f}':>9s} {steps:8d} {per_s:11.2f} {tag}{mark}",
                  flush=True)
    nq = [r[1] for r in rows]
    print("\ngrowth exponents p in time ~ nq^p (fitted over the rows above):")
    for i, name in ((2, "build"), (3, "ode instructions"), (4, "VM rhs"), (5, "compile"), (6, "compiled rhs"),
                    (7, "1 s simulation")):
        print(f"  {name:18s} p = {fit_exponent(nq, [r[i] for r in rows]):.2f}")
    for r in rows:
        if r[0] == 8:
            print(f"8 elements/link: 1 s simulated in {r[7]:.1f} s of wall time (target < 1 s)")


if __name__ == "__main__":
    main()
