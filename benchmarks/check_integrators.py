"""The full-model check (:mod:`ocp.verification`) per integrator and tolerance, on the reference problem.

Solves the reference problem's default call once, keeps its first (uncorrected) and its last move, and
times :func:`ocp.verification.check_move` on them with CVODES and Radau at several tolerances (three
interleaved repeats, one run), each against CVODES at rtol 1e-10.  Prints the table of the
``ocp/verification.py`` docstring with the load average.

Run:  python benchmarks/check_integrators.py
"""

from __future__ import annotations

import dataclasses
import math
import os

import numpy as np

import flexmanip as fm
import ocp
import ocp.problem
from flexmanip import structural
from ocp.verification import RestMeasure, check_move


def main() -> None:
    p = dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=0.0)
    model = fm.FlexibleManipulator(p)
    model.compiled                        # compile (or load) both integrators' C before any timing
    structural.library(model)
    start, goal, T = (0.0, 0.0), (math.pi / 2, math.pi / 4), 1.0
    moves = []
    original = ocp.problem.RestToRest._check

    def keep(self, sol):                  # every move the default call checks
        moves.append(sol.profile)
        return original(self, sol)

    ocp.problem.RestToRest._check = keep
    try:
        sol = ocp.RestToRest(model, start, goal, T, torque_limit=[20, 10]).solve()
    finally:
        ocp.problem.RestToRest._check = original
    print(f"default call: {sol.corrections} corrections, residual per solve "
          f"{np.array2string(np.array(sol.residual_history), precision=3)} m")
    measure = RestMeasure(model, goal)
    x0 = fm.static_equilibrium(model, start).x
    chosen = {"last": moves[-1], "first": moves[0]}
    ref = {k: check_move(model, measure, x0, prof, T, integrator="cvodes", rtol=1e-10, atol=1e-12).residual
           for k, prof in chosen.items()}
    print(f"reference (CVODES rtol 1e-10): last move {ref['last']:.5e} m, first move {ref['first']:.5e} m")
    configs = [("cvodes", 1e-7), ("cvodes", 1e-8), ("cvodes", 1e-9), ("radau", 1e-8), ("radau", 1e-9),
               ("radau", 1e-10)]
    times: dict = {c: [] for c in configs}
    errors, steps, loads = {}, {}, []
    for _ in range(3):
        for c in configs:
            for k, prof in chosen.items():
                r = check_move(model, measure, x0, prof, T, integrator=c[0], rtol=c[1], atol=c[1] / 100)
                if k == "last":
                    times[c].append(r.wall_time)
                    steps[c] = r.simulation.stats["nsteps"]
                errors[(c, k)] = abs(r.residual - ref[k])
        loads.append(os.getloadavg()[0])
    base = float(np.median(times[("cvodes", 1e-8)]))
    print(f"{'integrator, rtol':18s} {'time [s]':>11s} {'steps':>6s} {'error last (first) [m]':>24s} "
          f"{'/ CVODES 1e-8':>14s}")
    for c in configs:
        print(f"{c[0]:7s} {c[1]:.0e}      {min(times[c]):.2f}-{max(times[c]):.2f} {steps[c]:6d} "
              f"{errors[(c, 'last')]:11.1e} ({errors[(c, 'first')]:.1e}) {np.median(times[c]) / base:14.2f}")
    print(f"load average during the repeats: {', '.join(f'{v:.2f}' for v in loads)}")
    default = check_move(model, measure, x0, chosen["last"], T)
    print(f"check_move default: {default.simulation.metadata['integrator']}, "
          f"error {abs(default.residual - ref['last']):.1e} m (must be <= 1e-10)")


if __name__ == "__main__":
    main()
