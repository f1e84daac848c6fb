"""Work-precision benchmark: what ``accuracy=`` delivers per integrator, and at what cost.

Problem: the paper arm with payload and gravity, hanging at rest (static
equilibrium at theta = (-pi/2, 0)), tau = (2, 1) sin(4 pi t) N m, 1 s, with 2
(the paper), 4 and 8 elements per link.  Error: max over a 1 kHz grid and both
links of |tip - tip_ref|, divided by max |tip_ref|, on a 10 kHz grid, against
CVODES at rtol 1e-11 (``sim_paper.reference``, cached in the flexmanip cache
directory).

Every integrator of ``fm.simulate`` ("radau", "cvodes", and "idas" on the
paper case: it runs in CasADi's VM) at several ``accuracy=`` levels, reporting
the tolerances it chose, the delivered error and its ratio to the asked one
(the target: within a factor 3, at most the asked), and scipy's Radau
(``solve_ivp``, paper case) on the same compiled right-hand side and Newton Jacobian, timed
in the same run (median of ``--repeat`` runs for runs under 1 s); compiling is
done before and not timed.  ``--rtol`` instead sweeps the tolerances (the
measurement behind ``flexmanip.integrators.DELIVERED``).  Writes
docs/benchmarks/work_precision_<meshes>el.csv and docs/work_precision.png.

Run:  python benchmarks/work_precision.py                 # 2 and 4 elements
      python benchmarks/work_precision.py --mesh 2 4 8    # + 8 elements (reference: minutes, once)
      python benchmarks/work_precision.py --quick         # paper case, fewer levels
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

import flexmanip as fm

from _common import machine, paper_problem, scipy_functions, write_results
from sim_paper import TT, reference      # the same grid and tight reference (cached on disk)

DOCS = Path(__file__).resolve().parent.parent / "docs"
T_END = 1.0
TARGET = 1e-3
TORQUE = fm.Sine([2.0, 1.0], 2.0)


def timed(fn, repeat: int):
    """Median wall time (``repeat`` runs if under 1 s, twice as many under 0.2 s: the machine is shared)."""
    t0 = time.perf_counter()
    out = fn()
    times = [time.perf_counter() - t0]
    n = 2 * repeat + 1 if times[0] < 0.2 else repeat
    while len(times) < n and times[0] < 1.0:
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


LEVELS = (1e-2, 1e-3, 1e-4, 3e-5, 1e-5, 1e-6, 1e-7, 1e-8)
RTOLS = (1e-5, 3e-6, 1e-6, 3e-7, 1e-7, 1e-8, 1e-9, 1e-10)


def plan(n_el: int, quick: bool, by_rtol: bool) -> list[tuple[str, str, float]]:
    """(integrator, "accuracy" or "rtol", value) to run."""
    key, values = ("rtol", RTOLS) if by_rtol else ("accuracy", LEVELS)
    if quick:
        values = values[1:6:2]
    kinds = ["radau", "cvodes"] + (["idas"] if n_el <= 2 and not quick else [])
    if n_el >= 8:
        kinds = ["radau"]                           # CVODES takes minutes per run on 8 elements
    # IDAS and CVODES on 4 elements: their tight levels take minutes; --rtol measures them
    runs = [(k, key, v) for k in kinds for v in values
            if k == "radau" or v >= 1e-6 or (k == "cvodes" and n_el <= 2)]
    # scipy's Radau (its BDF is stability-bound like CVODES: minutes per run); sim_paper.py times it at equal
    # accuracy
    scipy = [("scipy Radau", "rtol", r) for r in (1e-3, 1e-4)]
    return runs + (scipy if n_el <= 2 else [])


def run_case(n_el: int, args) -> list[dict]:
    model, x0 = paper_problem(n_el, compile=True)
    tt = TT
    print(f"\n{n_el} elements per link: nq = {model.nq}")
    fm.simulate(model, tt[:3], TORQUE, x0=x0, integrator="radau")       # compile the Radau library
    xref = reference(model, x0, n_el)
    tipf = model.tip_deflection.map(tt.size)
    tip_ref = np.asarray(tipf(xref.T)).T
    scale = np.max(np.abs(tip_ref))

    def error(X: np.ndarray) -> float:
        if X.shape[0] != tt.size or not np.all(np.isfinite(X)):
            return float("nan")
        return float(np.max(np.abs(np.asarray(tipf(X.T)).T - tip_ref)) / scale)

    rhs, jacobian = scipy_functions(model)

    rows = []
    for name, key, value in plan(n_el, args.quick, args.rtol):
        if name.startswith("scipy"):
            method, rtol = name.split()[1], value
            atol = rtol * 1e-2

            def go():
                return solve_ivp(rhs, (0.0, T_END), x0, method=method, jac=jacobian, rtol=rtol, atol=atol,
                                 t_eval=tt, first_step=1e-6)
            wall, sol = timed(go, args.repeat)
            X = sol.y.T if sol.success else np.zeros((0, model.nx))
            steps_label = f"{sol.nfev} f"
            asked = None
        else:
            kw = {"accuracy": value} if key == "accuracy" else {"rtol": value, "atol": value * 1e-2}
            wall, res = timed(lambda: fm.simulate(model, tt, TORQUE, x0=x0, integrator=name,
                                                  max_num_steps=10**7, **kw), args.repeat)
            X = res.x if res.success else np.zeros((0, model.nx))
            rtol, atol = res.metadata["rtol"], res.metadata["atol"]
            steps_label = f"{int(res.stats.get('nsteps', -1))}"
            asked = value if key == "accuracy" else None
        err = error(X)
        row = {"n_elements": n_el, "nq": model.nq, "integrator": name, "accuracy": asked, "rtol": rtol,
               "atol": atol, "wall_s": wall, "x_real_time": T_END / wall, "steps_or_fevals": steps_label,
               "tip_error": err, "delivered_over_asked": err / asked if asked else None}
        rows.append(row)
        ask = f"accuracy {asked:7.0e} " if asked else " " * 17
        ratio = f"  delivered/asked {err / asked:6.2f}" if asked else ""
        print(f"  {name:12s} {ask}rtol {rtol:8.2e}  {wall:8.4f} s  {T_END / wall:8.1f}x real time  "
              f"{steps_label:>10s} steps  tip error {err:9.2e}{ratio}", flush=True)
    return rows


def best(rows: list[dict], pred) -> "dict | None":
    ok = [r for r in rows if pred(r) and np.isfinite(r["tip_error"]) and r["tip_error"] <= TARGET]
    return min(ok, key=lambda r: r["wall_s"]) if ok else None


def summary(rows: list[dict]) -> None:
    asked = [r for r in rows if r.get("accuracy")]
    if asked:
        print("\naccuracy= delivered (target: asked / 3 <= delivered <= asked):")
        for kind in sorted({r["integrator"] for r in asked}):
            rr = [r for r in asked if r["integrator"] == kind]
            inside = [r for r in rr if r["accuracy"] / 3 <= r["tip_error"] <= r["accuracy"]]
            over = [r for r in rr if r["tip_error"] > r["accuracy"]]
            print(f"  {kind:7s}: {len(inside)}/{len(rr)} runs within the factor 3, {len(over)} above the asked "
                  f"error; delivered/asked {min(r['delivered_over_asked'] for r in rr):.2g}.."
                  f"{max(r['delivered_over_asked'] for r in rr):.2g}")
    print(f"\nAt <= {TARGET:g} relative tip-deflection error (fastest run of each kind):")
    cost = []
    for n_el in sorted({r["n_elements"] for r in rows}):
        rr = [r for r in rows if r["n_elements"] == n_el]
        b_r = best(rr, lambda r: r["integrator"] == "radau")
        b_s = best(rr, lambda r: r["integrator"].startswith("scipy"))
        b_c = best(rr, lambda r: r["integrator"] in ("cvodes", "idas"))
        line = f"  {n_el} el/link:"
        if b_r:
            line += (f" radau {b_r['wall_s']:.4f} s ({b_r['x_real_time']:.1f}x real time, rtol {b_r['rtol']:g},"
                     f" error {b_r['tip_error']:.1e})")
            cost.append((n_el, rr[0]["nq"], b_r["wall_s"], b_r["steps_or_fevals"]))
        for label, b in (("SUNDIALS", b_c), ("scipy", b_s)):
            if b:
                line += f"; best {label} {b['integrator']} {b['wall_s']:.3f} s"
                if b_r:
                    line += f" = {b['wall_s'] / b_r['wall_s']:.1f}x radau"
            else:
                line += f"; no {label} run reached {TARGET:g}"
        print(line)
    if len(cost) > 1:
        n0, q0, w0, _ = cost[0]
        print("  radau cost growth with the mesh (fixed accuracy): " + ", ".join(
            f"{n} el/link (nq {q}): {w / w0:.2f}x, {s} steps" for n, q, w, s in cost))


def plot(rows: list[dict], path: Path) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    cases = sorted({r["n_elements"] for r in rows})
    fig, axes = plt.subplots(1, len(cases), figsize=(4.2 * len(cases), 3.6), sharey=True, squeeze=False)
    styles = {"radau": "o-", "cvodes": "s-", "idas": "^-", "scipy BDF": "v--", "scipy LSODA": "d--",
              "scipy Radau": "x--"}
    for ax, n_el in zip(axes[0], cases):
        rr = [r for r in rows if r["n_elements"] == n_el and np.isfinite(r["tip_error"])]
        for name, st in styles.items():
            pts = sorted((r["tip_error"], r["wall_s"]) for r in rr if r["integrator"] == name)
            if pts:
                ax.loglog([p[0] for p in pts], [p[1] for p in pts], st, label=name, ms=4)
        ax.axvline(TARGET, color="0.6", lw=0.8)
        ax.axhline(T_END, color="0.6", lw=0.8, ls=":")
        ax.set_title(f"{n_el} elements per link (nq = {rr[0]['nq']})" if rr else f"{n_el} el/link")
        ax.set_xlabel("max relative tip-deflection error")
        ax.grid(True, which="both", lw=0.3)
    axes[0][0].set_ylabel("wall time for 1 s simulated [s]")
    axes[0][0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mesh", type=int, nargs="+", default=None, help="elements per link (default 2 4)")
    ap.add_argument("--quick", action="store_true", help="paper case only, few tolerances")
    ap.add_argument("--repeat", type=int, default=3, help="runs per fast variant (median)")
    ap.add_argument("--rtol", action="store_true", help="sweep rtol instead of accuracy (the DELIVERED table)")
    ap.add_argument("--out", type=Path, default=DOCS / "work_precision", help="PNG path stem")
    args = ap.parse_args()
    mesh = args.mesh or ([2] if args.quick else [2, 4])
    print(machine())
    rows = []
    for n_el in mesh:
        rows += run_case(n_el, args)
    summary(rows)
    name = "work_precision_" + "_".join(map(str, mesh)) + "el"
    print(write_results(name, rows, note=("relative tip-deflection error vs CVODES rtol 1e-11, "
                                                      "paper arm hanging, tau = (2, 1) sin 4 pi t, 1 s; "
                                                      "python benchmarks/work_precision.py" +
                                                      (" --rtol" if args.rtol else ""))))
    plot(rows, args.out.with_suffix(".png"))
    print(f"wrote {args.out.with_suffix('.png')}")


if __name__ == "__main__":
    main()
