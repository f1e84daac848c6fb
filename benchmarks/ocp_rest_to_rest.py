"""The optimiser on the reference problem, every figure measured on the full model in one run.

Reference problem (design notes §6): the paper arm with payload, horizontal
plane, theta (0, 0) -> (pi/2, pi/4) at rest in 1 s, |tau| <= (20, 10) N m,
settle window 1 s.  Printed:

* the models: ``ode`` instructions of the full model and of the optimiser
  models, and the optimiser models' lowest frequencies against the full
  model's at start and goal;
* the baselines: unshaped (minimum jerk + rigid inverse dynamics) and ZVD;
* the default call ``ocp.RestToRest(model, start, goal, 1.0, torque_limit=...).solve()``
  as the first call of a fresh process (on-disk caches warm), with its time
  split (models, reduction, guess, NLP build, solver set-up, solves, checks),
  against the alternatives (IPOPT / fatrop, stage functions in CasADi's VM or
  compiled) each in its own fresh process; and its residual vibration on the
  full model against unshaped and ZVD (written to docs/benchmarks/ocp_rest_to_rest.csv);
* every method x solver, checked and corrected on the full model
  (``solve(solver, method=...)``: Collocation with IPOPT and fatrop,
  SmoothTrajectory with IPOPT; SmoothTrajectory has no stages for fatrop);
* the flexible optimiser model alone (no correction): IPOPT and fatrop, with
  the NLP's stage functions in CasADi's VM and compiled to C (the compile
  time, or the cache load, printed apart), iterations, per-call evaluation
  times and the VM / C ratio measured in the same run;
* the tip-deflection bound (80 % of the unshaped move's peak on both links)
  and the minimum-time problem, each verified on the full model; the minimum
  time against the rigid-model OCP's;
* ``--robust``: the smooth move, the default move and ZVD on arms whose payload
  is off by up to +-20 % (9-point grid).

Run:  python benchmarks/ocp_rest_to_rest.py [--robust] [--no-fatrop] [--quick] [--default-call]
      python benchmarks/ocp_rest_to_rest.py --first-call [SOLVER COMPILE]   (one fresh-process call)
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import json
import math
import os
import subprocess
import sys
import time

import numpy as np

import flexmanip as fm
import ocp
from ocp.verification import RestMeasure, check_move

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import write_results  # noqa: E402

#: the first-call configurations measured, each in a fresh process: (label, solver, compile)
FIRST_CALLS = (("default", None, None), ("ipopt, VM", "ipopt", False), ("ipopt, C", "ipopt", True),
               ("fatrop, VM", "fatrop", False), ("fatrop, C", "fatrop", True))


def first_call(solver: "str | None", compile: "bool | str | None") -> dict:
    """The reference problem's call as the first of this process, timed piece by piece.

    The pieces are measured by wrapping the functions that do them (each piece's time includes what it
    calls): the full model, the problem's set-up (static equilibria), the optimiser model's reduction,
    the guess's simulations, the NLP build (guess included), loading compiled stage functions, the
    solver objects' set-up, the NLP solves (set-up included) and the full-model checks.
    """
    import casadi as ca
    import ocp.collocation as oc
    import ocp.problem as op

    log: dict = collections.defaultdict(float)

    def wrap(owner, name, key):
        f = getattr(owner, name)

        def timed(*a, **k):
            t = time.perf_counter()
            try:
                return f(*a, **k)
            finally:
                log[key] += time.perf_counter() - t
        setattr(owner, name, timed)

    wrap(oc, "default_optimizer_model", "reduction")
    wrap(oc.CollocationNLP, "_rigid_guess", "guess simulations")
    wrap(oc.CollocationNLP, "build", "NLP build")
    wrap(oc, "compiled_stage_functions", "compiled load")
    wrap(oc.ca, "nlpsol", "solver set-up")
    wrap(oc.CollocationNLP, "solve_nlp", "NLP solves")
    wrap(op.RestToRest, "check", "full-model checks")
    p = dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=0.0)
    t0 = time.perf_counter()
    model = fm.FlexibleManipulator(p)
    t1 = time.perf_counter()
    prob = ocp.RestToRest(model, (0.0, 0.0), (math.pi / 2, math.pi / 4), 1.0, torque_limit=[20.0, 10.0])
    t2 = time.perf_counter()
    kw = {} if compile is None else {"compile": compile}
    sol = prob.solve(*(() if solver is None else (solver,)), **kw)
    t3 = time.perf_counter()
    return {"wall [s]": round(t3 - t0, 3), "model [s]": round(t1 - t0, 3), "problem set-up [s]": round(t2 - t1, 3),
            **{f"{k} [s]": round(v, 3) for k, v in log.items()}, "optimizer [s]": round(sol.optimizer_time, 3),
            "solver": sol.solver, "iterations": sol.iterations, "corrections": sol.corrections,
            "success": sol.success, "residual [m]": float(f"{sol.residual:.3e}"), "load": round(os.getloadavg()[0], 2)}


def first_calls(no_fatrop: bool) -> list:
    """Every configuration of :data:`FIRST_CALLS` in its own fresh process, in one run: each twice, the first
    to fill the on-disk caches (a compilation), the second measured."""
    rows = []
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([os.path.dirname(os.path.dirname(os.path.abspath(__file__))),
                                                        os.environ.get("PYTHONPATH", "")]))
    for label, solver, compile in FIRST_CALLS:
        if no_fatrop and solver == "fatrop":
            continue
        cmd = [sys.executable, os.path.abspath(__file__), "--first-call", str(solver), str(compile)]
        for _ in range(2):
            out = subprocess.run(cmd, capture_output=True, text=True, env=env, check=False)
        if out.returncode != 0:
            print(f"  {label}: failed: {out.stderr.strip().splitlines()[-1:]}")
            continue
        row = {"call": label, **json.loads(out.stdout.strip().splitlines()[-1])}
        rows.append(row)
        split = ", ".join(f"{k[:-4]} {v:.2f}" for k, v in row.items() if k.endswith("[s]") and k != "wall [s]")
        print(f"  {label:11s} wall {row['wall [s]']:.2f} s ({row['solver']}, {row['iterations']} iterations, "
              f"{row['corrections']} corrections, success {row['success']}, residual {row['residual [m]']:.2e} m, "
              f"load {row['load']:.2f}): {split}", flush=True)
    return rows


def line(name: str, r: "ocp.ResidualVibration", extra: str = "") -> str:
    tau = np.abs(np.asarray(r.simulation.u)).max(axis=0)
    return (f"{name:26s} {r.peak_tip_deflection[0]:11.3e} {r.peak_tip_deflection[1]:11.3e} "
            f"{r.end_effector_error:11.3e} {tau[0]:7.2f} {tau[1]:6.2f}  {extra}")


def _load() -> str:
    """The 1-minute load average (the machine is shared: timings inflate under load)."""
    return f"{os.getloadavg()[0]:.2f}"


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--robust", action="store_true", help="also the +-20 %% payload study")
    ap.add_argument("--no-fatrop", action="store_true", help="skip fatrop")
    ap.add_argument("--quick", action="store_true", help="skip the tip-bound and minimum-time problems")
    ap.add_argument("--default-call", action="store_true",
                    help="stop after the default call's section (first-call timings, residuals, CSV)")
    ap.add_argument("--first-call", nargs="*", metavar="ARG",
                    help="run only the reference problem's call in this process: [SOLVER COMPILE], print JSON")
    args = ap.parse_args()
    if args.first_call is not None:
        solver, compile = (list(args.first_call) + ["None", "None"])[:2]
        parse = {"None": None, "True": True, "False": False, "auto": "auto"}
        print(json.dumps(first_call(None if solver == "None" else solver, parse[compile])))
        return

    p = dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=0.0)
    model = fm.FlexibleManipulator(p)
    model.compiled                       # compile (or load from the cache) before any timing
    start, goal, T, limits = (0.0, 0.0), (math.pi / 2, math.pi / 4), 1.0, [20.0, 10.0]

    # ------------------------------------------------------------------ models
    print("== models")
    default_model = ocp.optimizer_model.default_optimizer_model(model, start, goal, duration=T)
    four = fm.reduce_model(model, n_modes=4, at=[start, goal], rank_tol=1e-3, formulation="floating_frame")
    n_full = model.ode.n_instructions()
    for name, m in (("default optimiser model", default_model), ("4 modes per end", four)):
        n = m.ode.n_instructions()
        print(f"{name}: nq = {m.nq}, ode {n} instructions = {n / n_full:.2f} of the full model's {n_full}")
        for theta in (start, goal):
            w_full = fm.natural_frequencies(model, model.rest_state(theta)) / (2 * math.pi)
            w = fm.natural_frequencies(m, m.rest_state(theta)) / (2 * math.pi)
            k = min(4, w.size)
            err = 100 * (w[:k] / w_full[:k] - 1)
            print(f"  at {np.round(theta, 4)}: lowest frequencies {np.round(w[:k], 2)} Hz, full "
                  f"{np.round(w_full[:k], 2)} Hz, error {np.array2string(err, precision=3)} %")

    # --------------------------------------------------------------- baselines
    print("== moves on the full model (CVODES rtol 1e-9, settle window 1 s)")
    print(f"{'move':26s} {'tip1 [m]':>11s} {'tip2 [m]':>11s} {'EE err [m]':>11s} {'|tau| max [N m]':>14s}")
    unshaped = ocp.unshaped_move(model, start, goal, T)
    r_uns = ocp.residual_vibration(model, unshaped, T, goal=goal)
    r_zvd = ocp.residual_vibration(model, ocp.shaped_move(model, start, goal, T, shaper="zvd"), T, goal=goal)
    print(line("unshaped (minimum jerk)", r_uns))
    print(line("ZVD", r_zvd))
    u2, z2 = r_uns.peak_tip_deflection[1], r_zvd.peak_tip_deflection[1]

    # ------------------------------------------------------------ default call
    print("== the default call as the first call of a fresh process (caches warm), and its alternatives")
    calls = first_calls(args.no_fatrop)
    default = next((r for r in calls if r["call"] == "default"), None)
    t0 = time.perf_counter()
    prob = ocp.RestToRest(model, start, goal, T, torque_limit=limits)
    sol = prob.solve()
    wall = time.perf_counter() - t0
    r = ocp.residual_vibration(model, sol.profile, T, goal=goal)
    print(line("default call", r, f"success={sol.success}"))
    o2 = r.peak_tip_deflection[1]
    print(f"default call: {sol.message}")
    print(f"  {sol.method.intervals} intervals x {sol.method.degree} Gauss points, optimiser model nq = "
          f"{sol.models[0].nq}; residual bound per solve {np.array2string(np.array(sol.residual_history), precision=2)} m")
    first_wall = default["wall [s]"] if default else float("nan")
    print(f"  TARGET tip-2 residual <= 1 % of unshaped: {o2 / u2:.4f} {'MET' if o2 <= 0.01 * u2 else 'NOT MET'}; "
          f"<= 10 % of ZVD: {o2 / z2:.3f} {'MET' if o2 <= 0.1 * z2 else 'NOT MET'}; "
          f"first call <= 5 s: {first_wall:.2f} s at load {default['load'] if default else float('nan'):.2f} "
          f"{'MET' if first_wall <= 5 else 'NOT MET'}; a second call in this process {wall:.2f} s")
    rows = [{"call": f"residual: {name}", "tip1 [m]": float(f"{rr.peak_tip_deflection[0]:.3e}"),
             "tip2 [m]": float(f"{rr.peak_tip_deflection[1]:.3e}"),
             "end-effector error [m]": float(f"{rr.end_effector_error:.3e}"),
             "tip2 / unshaped": float(f"{rr.peak_tip_deflection[1] / u2:.4g}"),
             "tip2 / ZVD": float(f"{rr.peak_tip_deflection[1] / z2:.4g}")}
            for name, rr in (("unshaped", r_uns), ("ZVD", r_zvd), ("default call", r))]
    path = write_results("ocp_rest_to_rest", calls + rows,
                         note="reference problem (design notes 6); first calls each in a fresh process with the "
                              "on-disk caches warm, pieces timed by wrapping the functions that do them; "
                              "residuals on the full model over a 1 s settle window. "
                              "Rerun: python benchmarks/ocp_rest_to_rest.py --default-call")
    print(f"  written: {path}")
    if args.default_call:
        return

    # ------------------------------------------------ every method x solver, corrected
    for name, method, solver in (("Collocation", ocp.Collocation(), "ipopt"),
                                 ("Collocation", ocp.Collocation(), "fatrop"),
                                 ("SmoothTrajectory", ocp.SmoothTrajectory(), "ipopt")):
        if solver == "fatrop" and args.no_fatrop:
            continue
        t0 = time.perf_counter()
        ms = ocp.RestToRest(model, start, goal, T, torque_limit=limits).solve(solver, method=method)
        wall_ms = time.perf_counter() - t0
        rm = ocp.residual_vibration(model, ms.profile, T, goal=goal)
        print(line(f"{name} x {solver}", rm, f"success={ms.success}"))
        print(f"  {name} x {solver}: residual bound {ms.residual:.2e} m, {ms.corrections} correction(s), "
              f"{ms.iterations} iterations, {wall_ms:.2f} s in all (load {_load()}); tip-2 residual "
              f"{rm.peak_tip_deflection[1] / u2:.4f} of unshaped, {rm.peak_tip_deflection[1] / z2:.3f} of ZVD")

    # ------------------------------------------------ the optimiser model alone
    # every solver on the same problem object: the NLP is built once; first with the stage functions in
    # CasADi's VM, then compiled to C (compile time printed separately: once per problem, cached on disk)
    solvers = ("ipopt",) + (() if args.no_fatrop else ("fatrop",))
    nlp = prob.method.transcribe(prob)      # the default Collocation's NLP (built by the default call)
    lib = nlp.build().get("compiled")
    print(f"  default call's stage functions: {'compiled C (cached)' if lib is not None else 'CasADi VM'}")
    results = {}
    for compiled in (False, True):
        if compiled:
            stage_sx = nlp.build()["stage_functions"]
            t0 = time.perf_counter()
            _, lib = ocp.transcription.compiled_stage_functions(stage_sx, True)
            if lib is None:
                print("stage functions: no C compiler, VM only")
                break
            first = time.perf_counter() - t0
            t0 = time.perf_counter()
            ocp.transcription.compiled_stage_functions(stage_sx, "auto")      # what a later process pays
            print(f"stage functions to C: {'loaded from the cache' if lib.from_cache else 'compiled'} in {first:.2f} s, "
                  f"a cached load {time.perf_counter() - t0:.2f} s (load {_load()})")
        for solver in solvers:
            raw = prob.solve(solver, correction=ocp.FullModelCorrection(max_rounds=0), compile=compiled)
            st = nlp.last_solver.stats()
            evals = {k[7:]: (st[k], st.get("n_call_" + k[7:], 0)) for k in st if k.startswith("t_wall_nlp")}
            ev = ", ".join(f"{k} {1e3 * t / n:.1f} ms x {n}" for k, (t, n) in evals.items() if n)
            where = "C" if compiled else "VM"
            results[(solver, compiled)] = raw
            rr = ocp.residual_vibration(model, raw.profile, T, goal=goal)
            limit = 3 if solver == "ipopt" else 1
            print(line(f"{solver} ({where}), no correction", rr, f"{raw.optimizer_status}"))
            print(f"  {solver} ({where}): {raw.iterations} iterations, solve {raw.optimizer_time:.2f} s (load {_load()}), "
                  f"converged {raw.optimizer_success}, objective {raw.objective:.10f}; tip-2 residual "
                  f"{rr.peak_tip_deflection[1] / z2:.3f} of ZVD's (target < 1: "
                  f"{'MET' if rr.peak_tip_deflection[1] < z2 else 'NOT MET'}); solve target {limit} s: "
                  f"{'MET' if raw.optimizer_success and raw.optimizer_time <= limit else 'NOT MET'}")
            print(f"    evaluations: {ev}"
                  + (f"; fatrop's own step computation {st['fatrop']['compute_sd_time']:.2f} s" if 'fatrop' in st else ""))
    for solver in solvers:
        a, b = results.get((solver, False)), results.get((solver, True))
        if a is not None and b is not None:
            print(f"  {solver}: VM / C solve time {a.optimizer_time / b.optimizer_time:.2f}, same iterates: "
                  f"{a.iterations == b.iterations and np.allclose(a.w, b.w, rtol=0, atol=1e-8)}")

    if not args.quick:
        # --------------------------------------------------- tip-deflection bound
        measure = RestMeasure(model, goal)
        x0 = fm.static_equilibrium(model, start).x
        peak_uns = check_move(model, measure, x0, unshaped, T).peak_tip_deflection
        bound = 0.8 * peak_uns
        t0 = time.perf_counter()
        tip = ocp.RestToRest(model, start, goal, T, torque_limit=limits, tip_deflection_limit=bound).solve()
        wall_tip = time.perf_counter() - t0
        peak = tip.check.peak_tip_deflection
        ok = tip.success and np.all(peak <= 1.05 * bound) and tip.residual <= 1e-6
        print(f"tip bound {np.array2string(bound, precision=3)} m (80 % of the unshaped move's peak "
              f"{np.array2string(peak_uns, precision=3)} m): full-model peak {np.array2string(peak, precision=3)} m "
              f"= {np.array2string(peak / bound, precision=3)} of the bound, residual {tip.residual:.2e} m, "
              f"{wall_tip:.2f} s, {tip.message}")
        print(f"  TARGET bound within 5 %, residual <= 1e-6 m, <= 10 s: {'MET' if ok and wall_tip <= 10 else 'NOT MET'}")
        # the 80 % bound does not bind the default (effort-optimal) move; 90 % of its own peak does
        own = 0.9 * sol.check.peak_tip_deflection
        t0 = time.perf_counter()
        act = ocp.RestToRest(model, start, goal, T, torque_limit=limits, tip_deflection_limit=own).solve()
        wall_act = time.perf_counter() - t0
        pk = act.check.peak_tip_deflection
        print(f"active tip bound {np.array2string(own, precision=3)} m (90 % of the default move's peak): "
              f"full-model peak = {np.array2string(pk / own, precision=3)} of the bound, residual {act.residual:.2e} m, "
              f"{wall_act:.2f} s, success={act.success}")

        # ------------------------------------------------------------ minimum time
        t0 = time.perf_counter()
        fast = ocp.RestToRest(model, start, goal, T, torque_limit=limits, free_time=True).solve()
        wall_fast = time.perf_counter() - t0
        rigid = ocp.baselines.rigid_model(model)
        # the rigid OCP on its own (a correction would re-solve it); on 100 intervals IPOPT stops at a local
        # optimum of 0.932 s (measured), on 40 at 0.601 s
        rigid_fast = ocp.RestToRest(rigid, start, goal, T, torque_limit=limits, free_time=True,
                                    intervals=40).solve(correction=ocp.FullModelCorrection(max_rounds=0))
        rf = ocp.residual_vibration(model, fast.profile, fast.duration, goal=goal)
        print(line("minimum time", rf, f"T = {fast.duration:.4f} s"))
        print(f"minimum time: T = {fast.duration:.4f} s (rigid-model OCP's minimum: {rigid_fast.duration:.4f} s, "
              f"{rigid_fast.optimizer_status}); {fast.message}; {wall_fast:.2f} s")
        print(f"  at rest at the default tolerance: {fast.success} (residual {fast.residual:.2e} m, tolerance "
              f"{fast.rest_tolerance:.0e} m); judged independently: peak tip residual "
              f"{np.array2string(rf.peak_tip_deflection, precision=3)} m")

    if args.robust:
        smooth = ocp.RestToRest(model, start, goal, T, torque_limit=limits).solve(
            method=ocp.SmoothTrajectory(), correction=ocp.FullModelCorrection(max_rounds=0))
        moves = {"smooth": smooth.profile, "default call": sol.profile,
                 "zvd": ocp.shaped_move(model, start, goal, T, shaper="zvd")}
        worst = dict.fromkeys(moves, 0.0)
        print(f"{'payload':>8s} " + " ".join(f"{k + ' tip2 [m]':>20s}" for k in moves))
        for f in np.linspace(0.8, 1.2, 9):
            mp = fm.FlexibleManipulator(dataclasses.replace(p, payload=dataclasses.replace(p.payload,
                                                                                           mass=f * p.payload.mass)))
            res = [ocp.residual_vibration(mp, prof, T, rtol=1e-8, atol=1e-10) for prof in moves.values()]
            for k, rv in zip(moves, res):
                worst[k] = max(worst[k], rv.peak_tip_deflection[1])
            print(f"{f * p.payload.mass:8.3f} " + " ".join(f"{rv.peak_tip_deflection[1]:20.3e}" for rv in res))
        print("worst over +-20 %: " + ", ".join(f"{k} {v:.3e} m ({v / worst['zvd']:.3f} of ZVD's)"
                                                for k, v in worst.items()))


if __name__ == "__main__":
    main()
