"""Benchmark: 1 s simulation of the paper arm (issue 6).

Paper arm (2 elements per link) with payload and gravity, at rest hanging
straight down (static equilibrium at theta = (-pi/2, 0)), tau1 = 2 sin(4 pi t),
tau2 = sin(4 pi t) N m, 1 s, rtol = 1e-6, atol = 1e-8.  Prints wall time,
real-time factor, steps and RHS evaluations for

* CasADi CVODES on the VM right-hand side (``model.ode``: the uncompiled baseline),
* CasADi CVODES on the compiled right-hand side (``flexmanip.codegen``),
* ``flexmanip.simulate`` (whatever it uses by default),
* ``scipy.integrate.solve_ivp`` BDF and LSODA given the same compiled
  right-hand side and the same Jacobian,

with every final state compared to a tight reference (CVODES, rtol 1e-10,
atol 1e-12) in the weighted norm max |x - x_ref| / (atol + rtol |x_ref|).

Run:  python benchmarks/sim_paper.py [--no-scipy] [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.integrate import solve_ivp

import flexmanip as fm
from flexmanip import codegen

from _common import machine, ATOL, RTOL, T_END, cvodes, paper_problem, scipy_functions, timed, weighted_error


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--no-scipy", action="store_true", help="skip the (slow) scipy baselines")
    ap.add_argument("--repeat", type=int, default=3, help="CasADi runs per variant (median)")
    args = ap.parse_args()

    model, x0 = paper_problem()
    comp = model.compiled
    print(f"paper arm, payload, gravity, nq = {model.nq}, 1 s, rtol {RTOL:g}, atol {ATOL:g}")
    print(machine())
    print(f"compiled: {comp is not None}" + (f" ({'cache' if comp.from_cache else 'compiled'} in "
                                             f"{comp.seconds:.2f} s)" if comp else ""))
    rows = []

    def cas(name, ode):
        F = cvodes(ode, model.nx)
        rep = 1 if name.startswith("CVODES, VM (") else args.repeat     # the slow baseline: once
        wall, r, t_last = timed(lambda: F(x0=x0), rep, last=True)
        st = F.stats()
        xf = np.asarray(r["xf"]).ravel()
        rows.append((name, wall, st["nsteps"], st["nfevals"], xf))
        print(f"  [{name}] rhs {st['t_wall_daeF']:.3f} s ({st['nfevals']} calls), jacobian "
              f"{st['t_wall_jacF']:.3f} s ({st['nlinsetups']} calls), rest (CVODES, linear algebra) "
              f"{t_last - st['t_wall_daeF'] - st['t_wall_jacF']:.3f} s  (last of {rep} runs: {t_last:.3f} s)")

    cas("CVODES, VM (model.ode)", model.ode)          # CVODES differentiates model.ode exactly (before issue 6)
    vm_model, _ = paper_problem(compile=False)
    cas("CVODES, VM + Newton jac", codegen.simulation_ode(vm_model))
    if comp is not None:
        cas("CVODES, compiled", comp.ode)

    # flexmanip.simulate, if present
    if hasattr(fm, "simulate"):
        tt = np.linspace(0.0, T_END, 101)
        prof = None
        try:
            from flexmanip.profiles import Sine
            prof = Sine(amplitude=[2.0, 1.0], frequency=2.0)
        except Exception as exc:  # profile API differs: sample the callable instead
            print(f"  (Sine profile unavailable: {exc}; skipping fm.simulate)")
        if prof is not None:
            for name, mdl in (("fm.simulate", model), ("fm.simulate compile=False", vm_model)):
                wall, res = timed(lambda: fm.simulate(mdl, tt, prof, x0=x0, rtol=RTOL, atol=ATOL),
                                  args.repeat if mdl is model else 1)
                rows.append((name, wall, res.stats.get("nsteps", -1), res.stats.get("nfevals", -1),
                             np.asarray(res.x)[-1]))

    if not args.no_scipy:
        if comp is None:
            print("  scipy baselines need the compiled RHS; skipped")
        else:
            rhs, jacobian = scipy_functions(model)

            for method in ("BDF", "LSODA"):
                t0 = time.perf_counter()
                # first_step: from rest at equilibrium f(x0, u(0)) = 0 and scipy's initial-step heuristic
                # picks h = 1 s (BDF then "succeeds" in one step); CVODES chooses ~3e-7 s itself
                sol = solve_ivp(rhs, (0.0, T_END), x0, method=method, jac=jacobian, rtol=RTOL, atol=ATOL,
                                first_step=1e-6)
                wall = time.perf_counter() - t0
                steps = sol.t.size - 1
                rows.append((f"scipy {method}", wall, steps, sol.nfev, sol.y[:, -1]))
                if not sol.success:
                    print(f"  scipy {method} failed: {sol.message}")

    ref_ode = comp.ode if comp is not None else model.ode
    t0 = time.perf_counter()
    xref = np.asarray(cvodes(ref_ode, model.nx, rtol=1e-10, atol=1e-12)(x0=x0)["xf"]).ravel()
    print(f"  reference (CVODES rtol 1e-10, atol 1e-12): {time.perf_counter() - t0:.2f} s")

    nq = model.nq
    tip = model.tip_deflection
    print(f"\n{'variant':24s} {'wall [s]':>9s} {'x real time':>11s} {'steps':>7s} {'rhs evals':>9s} "
          f"{'|dtheta| rad':>12s} {'|dw_tip| m':>10s} {'err q':>7s} {'err x':>8s}")
    for name, wall, steps, nfev, xf in rows:
        dth = np.max(np.abs(xf[model.theta_indices] - xref[model.theta_indices]))
        dw = np.max(np.abs(np.asarray(tip(xf)).ravel() - np.asarray(tip(xref)).ravel()))
        print(f"{name:24s} {wall:9.3f} {T_END / wall:11.2f} {steps:7d} {nfev:9d} {dth:12.2e} {dw:10.2e} "
              f"{weighted_error(xf[:nq], xref[:nq]):7.1f} {weighted_error(xf, xref):8.0f}")
    print("(differences at t = 1 s from the reference; err = max_i |x_i - x_ref,i| / (atol + rtol |x_ref,i|)"
          " over q, and over x = [q, qdot]: the global error of any rtol-1e-6 solver after ~2000 periods"
          " of the fastest mode is far above the local tolerance)")
    by = {r[0]: r[1] for r in rows}
    fast = min((w for n, w in by.items() if n.startswith("CVODES, compiled") or n == "fm.simulate"), default=None)
    if fast is not None:
        print(f"\nfastest flexmanip run: {fast:.3f} s = {T_END / fast:.1f}x real time (target >= 20x)")
        print(f"speed-up over the VM baseline: {by['CVODES, VM (model.ode)'] / fast:.1f}x")
        sc = [w for n, w in by.items() if n.startswith("scipy")]
        if sc:
            print(f"speed-up over the faster scipy baseline ({min(sc):.2f} s): {min(sc) / fast:.1f}x (target >= 20x)")


if __name__ == "__main__":
    main()
