"""The move judge: time and agreement of ``ocp.residual_vibration`` (and the full-model check) with CVODES.

Moves of the reference problem (paper arm with payload, horizontal, ``(0, 0) -> (pi/2, pi/4)`` in 1 s,
``|tau| <= (20, 10)`` N m, settle window 1 s): the default ``RestToRest`` solution (solved once, kept in
the flexmanip cache directory), the unshaped minimum-jerk move and the ZVD-shaped one.  For each, in one
run: the judge at its default (``accuracy=ocp.evaluation.JUDGE_ACCURACY``) and at a looser and a tighter
accuracy, CVODES at rtol 1e-10 (the target's reference) and Radau at rtol 1e-12 (a tighter reference:
agrees with CVODES at rtol 1e-12 to ~1e-6 relative on the default move).  Times are medians of
``--repeat`` runs; also printed: the window's tip trajectory against the tight reference (relative to the
peak residual: the judge controls the peak, the phase between peaks may be off by more), the runs of the
move and the window's integrator and step.  Also the full-model check (``ocp.verification.check_move``, the move only) at its
default against CVODES 1e-10.  Prints the table and writes docs/benchmarks/move_judge.csv.

Run:  python benchmarks/check_integrators.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import math
import os
import pickle
import statistics
import time

import numpy as np

import flexmanip as fm
import ocp
from flexmanip import codegen
from flexmanip.integrators import exponential
from ocp.evaluation import JUDGE_ACCURACY, residual_vibration
from ocp.verification import RestMeasure, check_move

from _common import write_results

START, GOAL, T, SETTLE = (0.0, 0.0), (math.pi / 2, math.pi / 4), 1.0, 1.0


def default_move(model: fm.FlexibleManipulator):
    """The default RestToRest solution's torque profile (cached on disk: the solve takes ~10 s)."""
    key = hashlib.sha256(model.force.serialize().encode()).hexdigest()[:16]
    path = codegen.cache_dir() / f"move_judge_default_move_{key}.pkl"
    if path.is_file():
        with open(path, "rb") as fh:
            return pickle.load(fh)
    sol = ocp.RestToRest(model, START, GOAL, T, torque_limit=[20, 10]).solve()
    assert sol.success, sol.message
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "wb") as fh:
        pickle.dump(sol.profile, fh)
    return sol.profile


def timed(fn, repeat: int):
    """Median wall time, the result, and the mean CPU time (a loaded machine's wall time includes waiting)."""
    times, out = [], None
    c0 = time.process_time()
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out, (time.process_time() - c0) / repeat


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    p = dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=0.0)
    model = fm.FlexibleManipulator(p)
    moves = {"default RestToRest": default_move(model),
             "unshaped": ocp.unshaped_move(model, START, GOAL, T),
             "ZVD": ocp.shaped_move(model, START, GOAL, T, shaper="zvd")}
    exponential.functions(model, wait=True)           # compile the window's functions before timing (once per
    residual_vibration(model, moves["unshaped"], T, SETTLE, goal=GOAL)       # model, cached on disk) and Radau
    rows = []
    print(f"move judge, settle window {SETTLE} s, load {os.getloadavg()[0]:.2f} at the start")
    print(f"{'move':20s} {'judge':24s} {'time [s]':>9s} {'CPU [s]':>8s} {'steps':>7s} {'peak tip [m]':>12s} "
          f"{'vs CVODES 1e-10':>16s} {'vs Radau 1e-12':>15s} {'window traj':>12s}  passes, window")
    for name, prof in moves.items():
        duration = max(T, float(np.asarray(getattr(prof, "times", [T]))[-1]))   # a shaped move lasts longer
        runs = {"CVODES rtol 1e-10": dict(integrator="cvodes", rtol=1e-10, atol=1e-12),
                "Radau rtol 1e-12": dict(integrator="radau", rtol=1e-12, atol=1e-14),
                f"judge accuracy {JUDGE_ACCURACY * 10:g}": dict(accuracy=JUDGE_ACCURACY * 10),
                f"judge default ({JUDGE_ACCURACY:g})": {},
                f"judge accuracy {JUDGE_ACCURACY / 10:g}": dict(accuracy=JUDGE_ACCURACY / 10)}
        out = {}
        for label, kw in runs.items():
            rep = 1 if label.startswith(("CVODES", "Radau rtol")) else args.repeat
            wall, r, cpu = timed(lambda: residual_vibration(model, prof, duration, SETTLE, goal=GOAL, **kw), rep)
            out[label] = (wall, r, cpu)
        ref, tight = out["CVODES rtol 1e-10"][1], out["Radau rtol 1e-12"][1]
        base = out["CVODES rtol 1e-10"][0]
        for label, (wall, r, cpu) in out.items():
            peak = float(r.peak_tip_deflection.max())
            d_ref = float(np.max(np.abs(r.peak_tip_deflection - ref.peak_tip_deflection)
                                 / ref.peak_tip_deflection))
            d_tight = float(np.max(np.abs(r.peak_tip_deflection - tight.peak_tip_deflection)
                                   / tight.peak_tip_deflection))
            # the window's tip trajectory against the tight reference, relative to the peak residual
            traj = float(np.max(np.abs(np.asarray(r.window["tip"]) - np.asarray(tight.window["tip"])))
                         / tight.peak_tip_deflection.max())
            meta = r.simulation.metadata
            print(f"{name:20s} {label:24s} {wall:9.3f} {cpu:8.3f} {r.simulation.stats['nsteps']:7d} {peak:12.4e} "
                  f"{d_ref:16.2e} {d_tight:15.2e} {traj:12.2e}  {meta.get('judge_passes')} "
                  f"{meta.get('window_integrator')} {meta.get('window_step', '')}")
            rows.append({"move": name, "judge": label, "time_s": wall, "cpu_s": cpu, "time_vs_cvodes_1e-10": wall / base,
                         "steps": r.simulation.stats["nsteps"], "peak_tip_m": peak,
                         "peak_rel_diff_vs_cvodes_1e-10": d_ref, "peak_rel_diff_vs_radau_1e-12": d_tight,
                         "window_tip_traj_rel_diff_vs_radau_1e-12": traj, "passes": meta.get("judge_passes"),
                         "window_integrator": meta.get("window_integrator"), "window_step_s": meta.get("window_step"),
                         "end_effector_error_m": r.end_effector_error, "residual_energy_J": r.residual_energy})
    # the full-model check (move only, modal bound) at its default against CVODES 1e-10
    measure = RestMeasure(model, GOAL)
    x0 = fm.static_equilibrium(model, START).x
    prof = moves["default RestToRest"]
    ref_c = check_move(model, measure, x0, prof, T, integrator="cvodes", rtol=1e-10, atol=1e-12, nodes=prof.times)
    wall, c, cpu = timed(lambda: check_move(model, measure, x0, prof, T, nodes=prof.times), args.repeat)
    print(f"full-model check (move only): default {wall:.3f} s ({c.simulation.metadata['integrator']}), "
          f"CVODES 1e-10 {ref_c.wall_time:.3f} s; residual {c.residual:.5e} m vs {ref_c.residual:.5e} m "
          f"(diff {abs(c.residual - ref_c.residual):.1e} m)")
    rows.append({"move": "default RestToRest", "judge": "full-model check default", "time_s": wall, "cpu_s": cpu,
                 "time_vs_cvodes_1e-10": wall / ref_c.wall_time, "steps": c.simulation.stats["nsteps"],
                 "residual_m": c.residual, "residual_cvodes_1e-10_m": ref_c.residual})
    print(f"load average at the end: {os.getloadavg()[0]:.2f}")
    write_results("move_judge", rows, note=("ocp.residual_vibration per accuracy vs CVODES rtol 1e-10 and "
                                            "Radau rtol 1e-12, reference problem; "
                                            "python benchmarks/check_integrators.py"))


if __name__ == "__main__":
    main()
