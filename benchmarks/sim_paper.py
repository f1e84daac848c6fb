"""Benchmark: the default ``fm.simulate`` on the paper case, against a tight reference and the baselines.

Paper arm with payload and gravity, at rest hanging straight down (static equilibrium at theta =
(-pi/2, 0)), tau = (2, 1) sin(4 pi t) N m, 1 s, output every 0.1 ms; 2 elements per link (the paper) and
``--mesh`` more.  In one run, per mesh:

* ``fm.simulate(model, t, torque, x0=x0)``: the default (``integrator="auto"``, ``DEFAULT_ACCURACY``);
* ``fm.simulate(..., accuracy=1e-5)``;
* the former default, CVODES at rtol 1e-6 (``integrator="cvodes", rtol=1e-6``);
* scipy's ``solve_ivp`` Radau (BDF is stability-bound like CVODES: minutes) with the compiled right-hand side and Jacobian
  (``_common.scipy_functions``), at the loosest of rtol 1e-4, 1e-5, 1e-6 that reaches the default's error.

Each against CVODES at rtol 1e-11 (cached on disk): the relative tip-deflection error (max over the
grid and links of |tip - tip_ref| / max |tip_ref|) and, for the joint-torsion vibration the paper study
reads, the amplitude of the ~460 Hz peak of theta1_dot relative to the reference's.  Times are medians
of ``--repeat`` runs (scipy: one), with the mean CPU time of the process (on a loaded shared machine
the wall time includes waiting for a core); the first call's compilation of the Radau library is measured
separately (into an empty directory) and is not in the times.  Writes docs/benchmarks/sim_paper.csv.

Run:  python benchmarks/sim_paper.py [--mesh 2 4 8] [--no-scipy | --scipy-mesh 2 4] [--repeat 3]
"""

from __future__ import annotations

import argparse
import hashlib
import os
import tempfile
import time

import numpy as np
from scipy.integrate import solve_ivp

import flexmanip as fm
from flexmanip import codegen
from flexmanip.integrators import DEFAULT_ACCURACY, radau
from flexmanip.paper import dominant_frequency, joint_mode_bracket

from _common import paper_problem, scipy_functions, timed, write_results

T_END = 1.0
TORQUE = fm.Sine([2.0, 1.0], 2.0)
TT = np.linspace(0.0, T_END, 10001)


def reference(model, x0, n_el: int) -> np.ndarray:
    """CVODES at rtol 1e-11 on TT (cached on disk)."""
    key = hashlib.sha256(model.force.serialize().encode() + x0.tobytes() + TT.tobytes()).hexdigest()[:16]
    path = codegen.cache_dir() / f"sim_paper_ref_{n_el}_{key}.npy"
    if path.is_file():
        return np.load(path)
    t0 = time.perf_counter()
    res = fm.simulate(model, TT, TORQUE, x0=x0, integrator="cvodes", rtol=1e-11, atol=1e-13, max_num_steps=10**7)
    assert res.success, res.message
    print(f"  reference ({n_el} el/link, CVODES rtol 1e-11): {time.perf_counter() - t0:.1f} s", flush=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.save(path, res.x)
    return res.x


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--mesh", type=int, nargs="+", default=[2, 4], help="elements per link")
    ap.add_argument("--no-scipy", action="store_true", help="skip the scipy baselines")
    ap.add_argument("--scipy-mesh", type=int, nargs="+", default=[2],
                    help="meshes with the scipy baselines (minutes per run on a loaded machine)")
    ap.add_argument("--repeat", type=int, default=3, help="runs per flexmanip variant (median)")
    args = ap.parse_args()
    rows = []
    print(f"default fm.simulate, paper case, 1 s; DEFAULT_ACCURACY = {DEFAULT_ACCURACY:g}; "
          f"load {os.getloadavg()[0]:.2f} at the start")
    for n_el in args.mesh:
        model, x0 = paper_problem(n_el, compile=True)
        cold = float("nan")
        if n_el == args.mesh[0]:
            with tempfile.TemporaryDirectory() as tmp:      # the first call's compilation, cache cold
                t0 = time.perf_counter()
                radau._build_library(model, tmp)
                cold = time.perf_counter() - t0
        t0 = time.perf_counter()
        fm.simulate(model, TT[:3], TORQUE, x0=x0)           # loads it from the disk cache (or compiles once)
        warm = time.perf_counter() - t0
        print(f"\n{n_el} elements per link (nq = {model.nq}): Radau library compile {cold:.2f} s (first call "
              f"ever), first call with the disk cache {warm:.2f} s", flush=True)
        xref = reference(model, x0, n_el)
        tipf = model.tip_deflection.map(TT.size)
        tip_ref = np.asarray(tipf(xref.T)).T
        scale = np.max(np.abs(tip_ref))
        i1 = model.state_names.index("theta1_dot")
        band = joint_mode_bracket(model.params)
        f_ref, a_ref = dominant_frequency(TT, xref[:, i1], band)

        def judge(X: np.ndarray) -> tuple[float, float]:
            if X.shape[0] != TT.size or not np.all(np.isfinite(X)):
                return float("nan"), float("nan")
            err = float(np.max(np.abs(np.asarray(tipf(X.T)).T - tip_ref)) / scale)
            return err, dominant_frequency(TT, X[:, i1], band)[1] / a_ref

        variants = {"fm.simulate default": {}, "fm.simulate accuracy=1e-5": {"accuracy": 1e-5},
                    "former default (CVODES rtol 1e-6)": {"integrator": "cvodes", "rtol": 1e-6}}
        base = None
        for name, kw in variants.items():
            c0 = time.process_time()
            wall, res = timed(lambda: fm.simulate(model, TT, TORQUE, x0=x0, max_num_steps=10**7, **kw),
                              args.repeat)
            cpu = (time.process_time() - c0) / args.repeat
            err, amp = judge(res.x)
            base = base or wall
            rows.append({"n_elements": n_el, "variant": name, "integrator": res.metadata["integrator"],
                         "rtol": res.metadata["rtol"], "wall_s": wall, "cpu_s": cpu, "x_real_time": T_END / wall,
                         "x_real_time_cpu": T_END / cpu,
                         "time_vs_default": wall / base, "tip_error": err, "joint_460Hz_amplitude_ratio": amp,
                         "steps": res.stats.get("nsteps", -1)})
            print(f"  {name:36s} {res.metadata['integrator']:6s} rtol {res.metadata['rtol']:.2e} "
                  f"{wall:7.3f} s (CPU {cpu:.3f} s) {T_END / wall:6.1f}x real time  tip error {err:.2e}  460 Hz amplitude "
                  f"{amp:.4f}  steps {res.stats.get('nsteps', -1)}", flush=True)
        default_err = rows[-3]["tip_error"]
        if not args.no_scipy and n_el in args.scipy_mesh:
            rhs, jacobian = scipy_functions(model)
            for method, rtols in (("Radau", (1e-4, 1e-5)),):     # BDF: stability-bound like CVODES, minutes
                for rtol in rtols:
                    t0 = time.perf_counter()
                    sol = solve_ivp(rhs, (0.0, T_END), x0, method=method, jac=jacobian, rtol=rtol, atol=rtol * 1e-2,
                                    t_eval=TT, first_step=1e-6)
                    wall = time.perf_counter() - t0
                    err, amp = judge(sol.y.T if sol.success else np.zeros((0, model.nx)))
                    print(f"  scipy {method:5s} rtol {rtol:.0e}  {wall:7.3f} s  tip error {err:.2e}  460 Hz "
                          f"amplitude {amp:.4f}", flush=True)
                    if np.isfinite(err) and err <= default_err:
                        rows.append({"n_elements": n_el, "variant": f"scipy {method} (equal accuracy)",
                                     "integrator": f"scipy {method}", "rtol": rtol, "wall_s": wall,
                                     "x_real_time": T_END / wall, "time_vs_default": wall / base,
                                     "tip_error": err, "joint_460Hz_amplitude_ratio": amp, "steps": sol.nfev})
                        print(f"    -> at the default's accuracy: {wall / base:.1f}x the default's time")
                        break
        if np.isfinite(cold):
            rows.append({"n_elements": n_el, "variant": "Radau library compile (first call ever)", "wall_s": cold})
    print(f"\nload average at the end: {os.getloadavg()[0]:.2f}")
    print(write_results("sim_paper", rows, note=("default fm.simulate on the paper case vs CVODES rtol 1e-11; "
                                                 "python benchmarks/sim_paper.py --mesh " +
                                                 " ".join(map(str, args.mesh)))))


if __name__ == "__main__":
    main()
