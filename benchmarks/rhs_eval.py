"""Benchmark: cost of one evaluation of the right-hand side and its Jacobian.

Paper arm with payload (2 elements per link).  Each function is evaluated on a
batch of random states through ``Function.map`` (one call from Python, so the
time is CasADi's, not the interpreter's) and the time per evaluation is
printed next to CasADi's instruction count.

Variants:
* ``ode (ca.solve)``: M qdd = f solved by ``casadi.solve`` on the symbolic M
  (the earlier model: a symbolic QR expanded into the graph);
* ``ode (LDL^T)``: the current ``model.ode`` (common subexpressions of M and f
  shared, unpivoted LDL^T written out in SX);
* ``d ode/dx exact``: CasADi's Jacobian of ``model.ode`` (what CVODES used before);
* ``Newton Jacobian``: the frozen-stiffness Jacobian of flexmanip.codegen;
* the compiled (C) versions of ``ode_sim`` and the Newton Jacobian.

Run:  python benchmarks/rhs_eval.py [--batch 2000]
"""

from __future__ import annotations

import argparse
import time

import casadi as ca
import numpy as np

import flexmanip as fm
from flexmanip import codegen

from _common import machine


def per_eval(F: ca.Function, args: list, batch: int, repeat: int = 3) -> float:
    Fm = F.map(batch)
    Fm(*args)                                   # warm-up (allocations)
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        Fm(*args)
        best = min(best, time.perf_counter() - t0)
    return best / batch


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=2000)
    ap.add_argument("--n-elements", type=int, default=2)
    args = ap.parse_args()

    t0 = time.perf_counter()
    model = fm.FlexibleManipulator(fm.ManipulatorParams.paper(payload=True, n_elements=args.n_elements),
                                   compile=True)
    print(f"paper arm, payload, {args.n_elements} elements/link, nq = {model.nq}; built + compiled/loaded in "
          f"{time.perf_counter() - t0:.2f} s")
    print(machine())
    s = model.symbols()
    x, u = s["x"], s["u"]
    ode_qr = ca.Function("ode_qr", [x, u], [ca.vertcat(s["qd"], ca.solve(s["M"], s["f"]))])
    jac_exact = ca.Function("jac_exact", [x, u], [ca.jacobian(model.ode(x, u), x)])
    ode_sim, jac_sim = codegen.simulation_functions(model)
    ode_sim_sx, jac_sim_sx = ode_sim.expand(), jac_sim.expand()

    rng = np.random.default_rng(1)
    B = args.batch
    X = rng.normal(scale=0.02, size=(model.nx, B))
    X[model.theta_indices] = rng.uniform(-np.pi, np.pi, size=(model.nu, B))
    U = rng.normal(size=(model.nu, B))
    O = np.zeros((model.nx, B))

    rows = [
        ("ode (ca.solve), VM", ode_qr, [X, U], ode_qr.n_instructions()),
        ("ode (LDL^T) = model.ode, VM", model.ode, [X, U], model.ode.n_instructions()),
        ("d ode/dx exact, VM", jac_exact, [X, U], jac_exact.n_instructions()),
        ("Newton Jacobian, VM", jac_sim_sx, [X, U, O], jac_sim_sx.n_instructions()),
    ]
    comp = model.compiled
    if comp is not None:
        jac_c = ca.external("jac_ode_sim", str(comp.library))
        rows += [("ode_sim, compiled C", comp.ode, [X, U], ode_sim_sx.n_instructions()),
                 ("Newton Jacobian, compiled C", jac_c, [X, U, O], jac_sim_sx.n_instructions())]
    else:
        print("no compiled functions (no C compiler?)")
    print(f"\n{'function':32s} {'instructions':>12s} {'us / eval':>10s} {'ns / instr':>10s}")
    res = {}
    for name, F, a, n_instr in rows:
        t = per_eval(F, a, B)
        res[name] = t
        print(f"{name:32s} {n_instr:12d} {t * 1e6:10.2f} {t / n_instr * 1e9:10.2f}")
    print(f"\nLDL^T vs ca.solve (VM): {res['ode (ca.solve), VM'] / res['ode (LDL^T) = model.ode, VM']:.2f}x faster")
    if comp is not None:
        print(f"compiled ode vs VM ode: {res['ode (LDL^T) = model.ode, VM'] / res['ode_sim, compiled C']:.1f}x faster")
        print(f"compiled Newton Jacobian vs exact VM Jacobian: "
              f"{res['d ode/dx exact, VM'] / res['Newton Jacobian, compiled C']:.0f}x faster")
    print("(instructions of the compiled functions: their SX expansion)")


if __name__ == "__main__":
    main()
