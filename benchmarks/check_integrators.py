"""The full-model check (:mod:`ocp.verification`) per integrator and tolerance, on the reference problem.

Solves the reference problem's default call once, keeps its first (uncorrected) and its last move, and
times :func:`ocp.verification.check_move` on them with CVODES and Radau at several tolerances (three
interleaved repeats, one run), each against CVODES at rtol 1e-10.  Prints the table of the
``ocp/verification.py`` docstring with the load average.

``--default-call N``: instead, the default call of the reference problem N times with the check on CVODES
(rtol 1e-8, the previous default) and on Radau (rtol 1e-10), interleaved in one run, with the split of its
wall time: problem set-up, NLP build, each NLP solve, each check.  The default call evaluates the NLP's
stage functions as C if they are in the disk cache (``compile="auto"``), else in CasADi's VM; ``--vm``
forces the VM (a first run on a machine).

Run:  python benchmarks/check_integrators.py [--default-call N [--vm]]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time

import numpy as np

import flexmanip as fm
import ocp
import ocp.collocation
import ocp.problem
import ocp.verification
from flexmanip import structural
from ocp.verification import RestMeasure, check_move


def default_call(model: fm.FlexibleManipulator, repeats: int) -> None:
    """The reference problem's default call, check on CVODES and on Radau alternately, with its time split."""
    classes = {"check": ocp.problem.RestToRest, "solve_nlp": ocp.collocation.CollocationNLP,
               "build": ocp.collocation.CollocationNLP}
    originals = {name: getattr(cls, name) for name, cls in classes.items()}
    log: list = []

    def timed(name):
        def wrapper(self, *a, **k):
            t0 = time.perf_counter()
            out = originals[name](self, *a, **k)
            dt = time.perf_counter() - t0
            if name != "build" or dt > 1e-3:          # build returns the cached NLP after the first call
                log.append((name, dt))
            return out
        return wrapper

    for name, cls in classes.items():
        setattr(cls, name, timed(name))
    walls: dict = {"cvodes": [], "radau": []}
    try:
        for rep in range(repeats):
            for kind in ("cvodes", "radau"):
                ocp.verification.CHECK_INTEGRATOR = kind
                log.clear()
                t0 = time.perf_counter()
                prob = ocp.RestToRest(model, (0.0, 0.0), (math.pi / 2, math.pi / 4), 1.0, torque_limit=[20, 10])
                setup = time.perf_counter() - t0
                sol = prob.solve()
                wall = time.perf_counter() - t0
                walls[kind].append(wall)
                build = sum(t for n, t in log if n == "build")
                nlp = [t for n, t in log if n == "solve_nlp"]
                checks = [t for n, t in log if n == "check"]
                compiled = prob.method.transcribe(prob).build().get("compiled") is not None
                print(f"check on {kind:6s}: wall {wall:.2f} s (load {os.getloadavg()[0]:.2f}); set-up {setup:.2f} s, "
                      f"NLP build {build:.2f} s, NLP solves (build included in the first) "
                      f"{' + '.join(f'{t:.2f}' for t in nlp)} = {sum(nlp):.2f} s (IPOPT {sol.optimizer_time:.2f} s), "
                      f"checks "
                      f"{' + '.join(f'{t:.2f}' for t in checks)} = {sum(checks):.2f} s; success {sol.success}, "
                      f"residual {sol.residual:.3e} m, {sol.corrections} corrections, stage functions "
                      f"{'C' if compiled else 'VM'}", flush=True)
    finally:
        for name, f in originals.items():
            setattr(classes[name], name, f)
        ocp.verification.CHECK_INTEGRATOR = "radau"
    ratio = np.median(walls["radau"]) / np.median(walls["cvodes"])
    print(f"median wall: CVODES check {np.median(walls['cvodes']):.2f} s, Radau check "
          f"{np.median(walls['radau']):.2f} s, ratio {ratio:.2f}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--default-call", type=int, default=0, metavar="N",
                    help="time the default call N times with each check integrator instead")
    ap.add_argument("--vm", action="store_true", help="with --default-call: NLP stage functions in the VM")
    args = ap.parse_args()
    if args.vm:                           # as if the stage functions were not in the disk cache
        ocp.collocation.compiled_stage_functions = lambda stage, compile="auto": (stage, None)
    p = dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=0.0)
    model = fm.FlexibleManipulator(p)
    model.compiled                        # compile (or load) both integrators' C before any timing
    structural.library(model)
    if args.default_call:
        default_call(model, args.default_call)
        return
    start, goal, T = (0.0, 0.0), (math.pi / 2, math.pi / 4), 1.0
    moves = []
    original = ocp.problem.RestToRest.check

    def keep(self, sol):                  # every move the default call checks
        moves.append(sol.profile)
        return original(self, sol)

    ocp.problem.RestToRest.check = keep
    try:
        sol = ocp.RestToRest(model, start, goal, T, torque_limit=[20, 10]).solve()
    finally:
        ocp.problem.RestToRest.check = original
    print(f"default call: {sol.corrections} corrections, residual per solve "
          f"{np.array2string(np.array(sol.residual_history), precision=3)} m")
    measure = RestMeasure(model, goal)
    x0 = fm.static_equilibrium(model, start).x
    chosen = {"last": moves[-1], "first": moves[0]}
    # with the solution's nodes as further output times, as RestToRest.check simulates
    ref = {k: check_move(model, measure, x0, prof, T, integrator="cvodes", rtol=1e-10, atol=1e-12,
                         nodes=prof.times).residual
           for k, prof in chosen.items()}
    print(f"reference (CVODES rtol 1e-10): last move {ref['last']:.5e} m, first move {ref['first']:.5e} m")
    configs = [("cvodes", 1e-7), ("cvodes", 1e-8), ("cvodes", 1e-9), ("radau", 1e-8), ("radau", 1e-9),
               ("radau", 1e-10)]
    times: dict = {c: [] for c in configs}
    errors, steps, loads = {}, {}, []
    for _ in range(3):
        for c in configs:
            for k, prof in chosen.items():
                r = check_move(model, measure, x0, prof, T, integrator=c[0], rtol=c[1], atol=c[1] / 100,
                               nodes=prof.times)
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
    default = check_move(model, measure, x0, chosen["last"], T, nodes=chosen["last"].times)
    print(f"check_move default: {default.simulation.metadata['integrator']}, "
          f"error {abs(default.residual - ref['last']):.1e} m (must be <= 1e-10)")


if __name__ == "__main__":
    main()
