"""Real-time MPC on the reference problem: step times against the sample period, delay, QP solvers.

Reference problem: the paper arm with payload, horizontal plane, (0, 0) -> (pi/2, pi/4) at rest in 1 s,
|tau| <= (20, 10) N m, the optimised move (``ocp.RestToRest`` defaults) as plan, settle window 1 s, every
run simulated on the full model at rtol 1e-9.  Printed and written to docs/benchmarks/:

* ``mpc_realtime.csv``: per rate, delay and payload, the closed-loop residual (peak tip-2 deflection over
  the window, end-effector error at its end, peak torques), the step-time distribution of the whole
  controller call and of the QP, and the deadline misses (calls longer than the period); the baselines of
  the same run: ZVD open loop (nominal) and ZVD with the joint servo (300/20, worst over the payloads);
* ``mpc_estimator_loop.csv`` (``--estimator``): the same for the output-feedback loop (the default
  ``ocp.EstimatorSettings()``), delay 1;
* ``mpc_rti.csv``: the real-time iteration (``kind="rti"``) against the LTV MPC on a start 0.1 rad off
  the plan (both joints), payload x0.5 and x1.5, and a 0.1 N s impulse on the tip at 0.5 s;
* ``mpc_qp_solvers.csv``: the QPs of one recorded run replayed by each dense QP solver (DAQP, qpOASES,
  QRQP), by the controller call's own path (the closed-form unconstrained minimiser, the QP solver only
  where a drive limit is active) and by the old structured NLP (fatrop through ``nlpsol``, the former default) and HPIPM with the
  stage structure, on the same data: time per solve (median, p99) as a ratio to DAQP in this run, and the
  largest difference of the first correction from DAQP's.

Run:  python benchmarks/mpc_realtime.py [--full] [--rates 250 1000] [--delays 0 1] [--payloads 0.8 1.0 1.2]
      [--estimator | --only-estimator] (default: 250 and 1000 Hz, delay 0 and 1, payloads 0.8 / 1.0 / 1.2,
      DAQP; --full: 250 / 500 / 1000 Hz and the three dense solvers in closed loop)
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time
from typing import Any

import casadi as ca
import numpy as np

import flexmanip as fm
import ocp
from ocp.mpc_qp import QP_SOLVERS
from ocp.controller import ClosedLoopResidual

from _common import write_results

START, GOAL, DURATION, SETTLE = [0.0, 0.0], [math.pi / 2, math.pi / 4], 1.0, 1.0
GRID_NOTE = ("benchmarks/mpc_realtime.py: reference problem, optimised move as plan, ocp.MPC closed loop on the full "
             "model; times are wall times under the load given per row")
QP_NOTE = ("benchmarks/mpc_realtime.py: the QPs of one recorded run replayed by each solver on the same data "
           "(the structured fatrop NLP and HPIPM at delay 0 only)")
EST_NOTE = ("benchmarks/mpc_realtime.py --estimator: the output-feedback loop (ocp.EstimatorSettings() defaults: "
            "shaft encoders and tip gauges, full-model Kalman filter), delay 1, every payload; noise-free")
TORQUE_LIMIT = [20.0, 10.0]


def load() -> str:
    return " / ".join(f"{v:.1f}" for v in os.getloadavg())


def structured_qp(mpc: ocp.MPC, plugin: str) -> "callable":
    """The former default: the horizon QP as a stage-structured problem (``z = [dx, u_prev]``, control the
    change ``c`` of the correction), fatrop through ``nlpsol`` or HPIPM through ``conic``; delay 0 only.

    Returns ``solve(k, s) -> (first correction, ok)``.
    """
    om, H = mpc.optimizer_model, mpc.n_horizon
    nx, nu = om.nx, om.nu
    nz = nx + nu
    z = [ca.SX.sym(f"z{j}", nz) for j in range(H + 1)]
    c = [ca.SX.sym(f"c{j}", nu) for j in range(H)]
    z0 = ca.SX.sym("z0", nz)
    Ap = [ca.SX.sym(f"A{j}", nx, nx) for j in range(H)]
    Bp = [ca.SX.sym(f"B{j}", nx, nu) for j in range(H)]
    Q, R, Rr, P = ca.DM(mpc.Q), ca.DM(mpc.R), ca.DM(mpc.R_rate), ca.DM(mpc.P)
    w, g, J = [], [], 0
    for j in range(H):
        w += [z[j], c[j]]
        d, u = z[j][:nx], z[j][nx:] + c[j]
        g.append(z[j + 1] - ca.vertcat(ca.mtimes(Ap[j], d) + ca.mtimes(Bp[j], u), u))
        if j == 0:
            g.append(z[0] - z0)
        J += ca.bilin(Q, d, d) + ca.bilin(R, u, u) + ca.bilin(Rr, c[j], c[j])
    w.append(z[H])
    J += ca.bilin(P, z[H], z[H])
    p = ca.vertcat(z0, *[ca.vec(a) for a in Ap], *[ca.vec(b) for b in Bp])
    wv, gv = ca.vertcat(*w), ca.vertcat(*g)
    offsets = [(j + 1) * (nz + nu) + nx for j in range(H)]
    nw = wv.shape[0]
    if plugin == "fatrop":
        opts = {"structure_detection": "manual", "N": H, "nx": [nz] * (H + 1), "nu": [nu] * H + [0],
                "ng": [nz] + [0] * H, "equality": [True] * (nz * (H + 1)), "print_time": False,
                "fatrop": {"print_level": 0, "max_iter": 50, "tol": 1e-8}}
        solver = ca.nlpsol("old_mpc_qp", "fatrop", {"x": wv, "p": p, "f": J, "g": gv}, opts)
    else:
        # HPIPM: the initial state as bounds on z_0 (no general constraint), the dynamics rows per stage
        gh = ca.vertcat(*g[:1], *g[2:])
        Hs = ca.hessian(J, wv)[0]
        As = ca.jacobian(gh, wv)
        qpfun = ca.Function("qpdata", [p], [Hs, As])
        solver = ca.conic("hpipm_qp", "hpipm", {"h": Hs.sparsity(), "a": As.sparsity()},
                          {"N": H, "nx": [nz] * (H + 1), "nu": [nu] * H + [0], "ng": [0] * (H + 1),
                           "print_time": False, "error_on_fail": False})

    def solve(k: int, s: np.ndarray) -> tuple[np.ndarray, bool]:
        idx = [min(k + j, len(mpc.A) - 1) for j in range(H)]
        pv = np.concatenate([s[:nz]] + [mpc.A[i].ravel(order="F") for i in idx]
                            + [mpc.B[i].ravel(order="F") for i in idx])
        lb, ub = np.full(nw, -np.inf), np.full(nw, np.inf)
        for j, o in enumerate(offsets):
            uf = mpc.feedforward[min(k + j, len(mpc.feedforward) - 1)]
            lb[o:o + nu], ub[o:o + nu] = -mpc.torque_limit - uf, mpc.torque_limit - uf
        if plugin == "fatrop":
            out = solver(x0=np.clip(np.zeros(nw), lb, ub), p=pv, lbx=lb, ubx=ub, lbg=0.0, ubg=0.0)
        else:
            Hk, Ak = qpfun(pv)
            lb[:nz], ub[:nz] = s[:nz], s[:nz]
            out = solver(h=Hk, a=Ak, g=np.zeros(nw), lbx=lb, ubx=ub, lba=0.0, uba=0.0)
        x = np.asarray(out["x"]).ravel()
        return x[offsets[0]:offsets[0] + nu], bool(solver.stats().get("success", False))

    return solve


def replay(mpc: ocp.MPC, run: ocp.MPCRun, rows: list, repeats: int = 1) -> None:
    """Each recorded QP of ``run`` solved by every solver on the same data; times and agreement."""
    ks = np.rint(run.sample_times / mpc.h).astype(int)
    S = run.qp_inputs
    nu = mpc.model.nu
    results = {}
    for name in QP_SOLVERS:
        m = mpc if name == mpc.settings.qp_solver else ocp.MPC(
            mpc.model, mpc.profile, start=mpc.start, goal=mpc.goal, torque_limit=mpc.torque_limit,
            duration=mpc.duration, optimizer_model=mpc.optimizer_model,
            settings=dataclasses.replace(mpc.settings, qp_solver=name))
        times, first, ok = [], [], 0
        for _ in range(repeats):
            for k, s in zip(ks, S):
                t0 = time.perf_counter()
                U, _, good, _, _ = m.qp.solve_qp(k, s)          # the solver itself, whatever the bounds
                times.append(time.perf_counter() - t0)
                first.append(U[:nu])
                ok += good
        results[name] = (np.array(times), np.array(first[:len(ks)]), ok)
    # what the controller call does: the unconstrained minimiser K_k s, the solver only where a bound is active
    times, first, ok, called = [], [], 0, 0
    for k, s in zip(ks, S):
        t0 = time.perf_counter()
        U, _, good, _, iters = mpc.qp.solve(k, s)
        times.append(time.perf_counter() - t0)
        first.append(U[:nu])
        ok += good
        called += iters != 0
    results[f"closed form ({called} QP calls)"] = (np.array(times), np.array(first), ok)
    if mpc.delay == 0 and mpc.C_int.shape[0] == 0:
        for plugin in ("fatrop", "hpipm"):
            try:
                solve = structured_qp(mpc, plugin)
            except RuntimeError as exc:
                print(f"  {plugin}: could not be built ({str(exc).splitlines()[-1][:120]})")
                continue
            times, first, ok = [], [], 0
            for k, s in zip(ks, S):
                t0 = time.perf_counter()
                u, good = solve(k, s)
                times.append(time.perf_counter() - t0)
                first.append(u)
                ok += good
            results[f"{plugin} (structured)"] = (np.array(times), np.array(first), ok)
    base = np.median(results[QP_SOLVERS[0]][0])
    print(f"\nQPs of one run replayed ({len(ks)} samples, rate {mpc.settings.rate:g} Hz, delay {mpc.delay}, "
          f"load {load()}):")
    print(f"{'solver':22s} {'median [ms]':>12s} {'p99 [ms]':>9s} {'x DAQP':>7s} {'solved':>7s} {'max |du - du_DAQP| [N m]':>25s}")
    ref = results[QP_SOLVERS[0]][1]
    for name, (t, first, ok) in results.items():
        diff = float(np.abs(first - ref).max())
        print(f"{name:22s} {1e3 * np.median(t):12.3f} {1e3 * np.percentile(t, 99):9.3f} {np.median(t) / base:7.1f} "
              f"{ok:4d}/{t.size:<4d} {diff:25.2e}")
        rows.append({"solver": name, "rate_hz": mpc.settings.rate, "samples": int(t.size),
                     "median_ms": 1e3 * float(np.median(t)), "p99_ms": 1e3 * float(np.percentile(t, 99)),
                     "ratio_to_daqp": float(np.median(t) / base), "solved": int(ok),
                     "max_diff_first_correction": diff, "load": load()})


def tip_impulse(plant: fm.FlexibleManipulator, x: np.ndarray, impulse: np.ndarray) -> np.ndarray:
    """The state just after a linear impulse ``impulse`` [N s] on the end effector: ``dqdot = M^-1 J' p``."""
    xs = ca.SX.sym("x", plant.nx)
    J = np.asarray(ca.Function("J", [xs], [ca.jacobian(plant.end_effector(xs), xs)])(x))[:, :plant.nq]
    M = np.asarray(plant.mass_matrix(x[:plant.nq]))
    out = np.array(x, float)
    out[plant.nq:] += np.linalg.solve(M, J.T @ impulse)
    return out


def rti_case(mpc: ocp.MPC, plant: fm.FlexibleManipulator, x0: np.ndarray | None = None,
             impulse: np.ndarray | None = None, t_hit: float = 0.5) -> dict:
    """One closed-loop run (optionally with a tip impulse at ``t_hit``): residual, goal error, limits, steps."""
    end = DURATION + SETTLE
    if impulse is None:
        r = mpc.residual(plant, settle=SETTLE, x0=x0)
        sim, peak, run = r.simulation, r.peak_torque, r.run
    else:
        # the run in two pieces with the controller's memory kept, the impulse between them
        mpc._reset()
        opts = dict(feedforward=mpc.profile, outputs=("state",), rate=mpc.settings.rate,
                    torque_limit=mpc.torque_limit, rtol=1e-9, atol=1e-11, max_num_steps=1_000_000)
        x_start = fm.static_equilibrium(plant, mpc.start).x if x0 is None else x0
        a = fm.simulate_closed_loop(plant, np.linspace(0.0, t_hit, int(round(t_hit * 2000)) + 1), mpc.correction,
                                    x_start, **opts)
        xh = tip_impulse(plant, a.x[-1], impulse)
        sim = fm.simulate_closed_loop(plant, np.linspace(t_hit, end, int(round((end - t_hit) * 2000)) + 1),
                                      mpc.correction, xh, **opts)
        peak = np.maximum(np.abs(a.u).max(axis=0), np.abs(sim.u).max(axis=0))
        run = None
    m = ClosedLoopResidual.measured(plant, sim, mpc.goal, DURATION, end)
    steps = np.asarray(mpc._log["step"])
    return {"tip2_residual_m": float(m.peak_tip_deflection[-1]), "final_end_effector_error_m": m.final_end_effector_error,
            "within_limits": bool(np.all(peak <= mpc.torque_limit + 1e-9)), "success": bool(m.success),
            "fallbacks": len(mpc._log["fallback"]), "step_median_ms": 1e3 * float(np.median(steps)),
            "step_p99_ms": 1e3 * float(np.percentile(steps, 99))}


def rti_cases(model: fm.FlexibleManipulator, sol: Any, p: Any, rows: list) -> None:
    """The real-time iteration against the LTV MPC on the three hard cases (250 Hz, delay 0)."""
    ltv = ocp.MPC(model, sol, start=START, goal=GOAL, torque_limit=TORQUE_LIMIT)
    rti = ocp.MPC(model, sol, start=START, goal=GOAL, torque_limit=TORQUE_LIMIT, settings=ocp.MPCSettings(kind="rti"))
    payload = lambda f: fm.FlexibleManipulator(dataclasses.replace(                       # noqa: E731
        p, payload=dataclasses.replace(p.payload, mass=f * p.payload.mass)))
    cases = {"start 0.1 rad off": dict(plant=model, x0=fm.static_equilibrium(model, np.add(START, 0.1)).x),
             "payload x0.5": dict(plant=payload(0.5)), "payload x1.5": dict(plant=payload(1.5)),
             "tip impulse 0.1 N s at 0.5 s": dict(plant=model, impulse=np.array([0.0, 0.1]))}
    print(f"\nreal-time iteration against the LTV MPC (250 Hz, delay 0; load {load()}):")
    print(f"{'case':30s} {'kind':4s} {'tip-2 [m]':>10s} {'EE [m]':>9s} {'limits':>6s} {'step med/p99 [ms]':>18s} {'fallbacks':>9s}")
    for name, case in cases.items():
        for kind, mpc in (("ltv", ltv), ("rti", rti)):
            r = rti_case(mpc, **case)
            print(f"{name:30s} {kind:4s} {r['tip2_residual_m']:10.3e} {r['final_end_effector_error_m']:9.2e} "
                  f"{'yes' if r['within_limits'] else 'NO':>6s} {r['step_median_ms']:8.2f}/{r['step_p99_ms']:<8.2f} "
                  f"{r['fallbacks']:9d}", flush=True)
            rows.append({"case": name, "kind": kind, **r, "load": load()})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="250 / 500 / 1000 Hz and every dense QP solver in closed loop")
    ap.add_argument("--rates", type=float, nargs="+", help="controller rates [Hz] (default 250 1000)")
    ap.add_argument("--delays", type=int, nargs="+", default=[0, 1], help="delays [samples]")
    ap.add_argument("--payloads", type=float, nargs="+", default=[0.8, 1.0, 1.2], help="payload factors")
    ap.add_argument("--no-write", action="store_true", help="do not write docs/benchmarks/*.csv")
    ap.add_argument("--no-rti", action="store_true", help="skip the real-time iteration cases")
    ap.add_argument("--only-rti", action="store_true", help="only the real-time iteration cases")
    ap.add_argument("--estimator", action="store_true",
                    help="also the output-feedback loop (ocp.EstimatorSettings()) at each rate, delay 1, every payload "
                         "(docs/benchmarks/mpc_estimator_loop.csv)")
    ap.add_argument("--only-estimator", action="store_true", help="only the output-feedback loop (implies --estimator)")
    args = ap.parse_args()
    args.estimator = args.estimator or args.only_estimator
    rates = args.rates or ([250.0, 500.0, 1000.0] if args.full else [250.0, 1000.0])
    solvers = QP_SOLVERS if args.full else QP_SOLVERS[:1]

    p = dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=0.0)
    model = fm.FlexibleManipulator(p)
    plants = {f: fm.FlexibleManipulator(dataclasses.replace(p, payload=dataclasses.replace(
        p.payload, mass=f * p.payload.mass))) for f in args.payloads}
    print(f"load at start {load()}", flush=True)
    t0 = time.perf_counter()
    sol = ocp.RestToRest(model, START, GOAL, DURATION, torque_limit=TORQUE_LIMIT).solve()
    print(f"optimised move solved in {time.perf_counter() - t0:.1f} s: success={sol.success}", flush=True)
    rti_rows: list = []
    if not args.no_rti:
        rti_cases(model, sol, p, rti_rows)
        if not args.no_write:
            print("wrote", write_results("mpc_rti", rti_rows, note="benchmarks/mpc_realtime.py: real-time iteration "
                                         "against the LTV MPC, reference problem, 250 Hz, delay 0"))
    if args.only_rti:
        return

    # the baselines of the same run: ZVD open loop (nominal) and ZVD with the joint servo
    zvd = ocp.shaped_move(model, START, GOAL, DURATION, shaper="zvd")
    zvd_open = ocp.residual_vibration(model, zvd, DURATION, settle=SETTLE, goal=GOAL)
    sv = ocp.servo(model, zvd, 300.0, 20.0, start=START, goal=GOAL, torque_limit=TORQUE_LIMIT)
    zvd_servo = max(float(sv.residual(pl, settle=SETTLE).peak_tip_deflection[-1]) for pl in plants.values())
    print(f"ZVD open loop, nominal: tip-2 residual {zvd_open.peak_tip_deflection[-1]:.3e} m; ZVD + servo 300/20, "
          f"worst over the payloads: {zvd_servo:.3e} m", flush=True)

    rows, qp_rows, est_rows = [], [], []
    head = (f"{'rate':>6s} {'delay':>5s} {'solver':>8s} {'payload':>7s} {'tip-2 [m]':>10s} {'/ZVD+servo':>10s} "
            f"{'EE [m]':>9s} {'step med/p99 [ms]':>18s} {'QP med/p99 [ms]':>16s} {'misses':>7s} {'fallbacks':>9s}")
    for rate in rates:
        for delay in ([] if args.only_estimator else args.delays):
            for solver in solvers:
                ts = time.perf_counter()
                mpc = ocp.MPC(model, sol, start=START, goal=GOAL, torque_limit=TORQUE_LIMIT,
                              settings=ocp.MPCSettings(rate=rate, delay=delay, qp_solver=solver))
                build = time.perf_counter() - ts
                print(f"\n{mpc!r}: built in {build:.1f} s (load {load()})\n{head}", flush=True)
                worst = 0.0
                for f, plant in plants.items():
                    r = mpc.residual(plant, settle=SETTLE)
                    tm = r.run.timing()
                    tip2 = float(r.peak_tip_deflection[-1])
                    worst = max(worst, tip2)
                    print(f"{rate:6.0f} {delay:5d} {solver:>8s} {f:7.2f} {tip2:10.3e} {tip2 / zvd_servo:10.3f} "
                          f"{r.final_end_effector_error:9.2e} {1e3 * tm['step']['median']:8.3f}/{1e3 * tm['step']['p99']:<8.3f}"
                          f" {1e3 * tm['median']:7.3f}/{1e3 * tm['p99']:<7.3f} {tm['misses']:7d} "
                          f"{len(r.run.fallback_steps):9d}", flush=True)
                    rows.append({"rate_hz": rate, "delay": delay, "solver": solver, "payload": f,
                                 "tip2_residual_m": tip2, "tip2_over_zvd_servo": tip2 / zvd_servo,
                                 "final_end_effector_error_m": r.final_end_effector_error,
                                 "within_limits": bool(np.all(r.peak_torque <= np.array(TORQUE_LIMIT) + 1e-9)),
                                 "step_median_ms": 1e3 * tm["step"]["median"], "step_p90_ms": 1e3 * tm["step"]["p90"],
                                 "step_p99_ms": 1e3 * tm["step"]["p99"], "step_max_ms": 1e3 * tm["step"]["max"],
                                 "qp_median_ms": 1e3 * tm["median"], "qp_p99_ms": 1e3 * tm["p99"],
                                 "steps": tm["step"]["n"], "deadline_misses": tm["misses"],
                                 "fallbacks": len(r.run.fallback_steps), "build_s": build,
                                 "zvd_open_nominal_m": float(zvd_open.peak_tip_deflection[-1]),
                                 "zvd_servo_worst_m": zvd_servo, "load": load()})
                    if rate == rates[0] and delay == args.delays[0] and solver == solvers[0] and f == max(plants):
                        replay(mpc, r.run, qp_rows)
                        if not args.no_write:
                            write_results("mpc_qp_solvers", qp_rows, note=QP_NOTE)
                print(f"worst tip-2 / ZVD+servo worst: {worst / zvd_servo:.3f} (target <= 0.2)", flush=True)
                if not args.no_write:                                   # written as it goes: a long run keeps its rows
                    write_results("mpc_realtime", rows, note=GRID_NOTE)
        if args.estimator:
            mpc = ocp.MPC(model, sol, start=START, goal=GOAL, torque_limit=TORQUE_LIMIT,
                          settings=ocp.MPCSettings(rate=rate, delay=1), estimator=ocp.EstimatorSettings())
            for f, plant in plants.items():
                r = mpc.residual(plant, settle=SETTLE)
                tm = r.run.timing()
                print(f"{mpc!r}, payload {f}: tip-2 {r.peak_tip_deflection[-1]:.3e} m, "
                      f"EE {r.final_end_effector_error:.2e} m, step median/p99/max {1e3 * tm['step']['median']:.3f}/"
                      f"{1e3 * tm['step']['p99']:.3f}/{1e3 * tm['step']['max']:.3f} ms, {tm['misses']} misses "
                      f"(load {load()})", flush=True)
                est_rows.append({"rate_hz": rate, "delay": 1, "solver": mpc.settings.qp_solver, "payload": f,
                                 "tip2_residual_m": float(r.peak_tip_deflection[-1]),
                                 "final_end_effector_error_m": r.final_end_effector_error,
                                 "step_median_ms": 1e3 * tm["step"]["median"], "step_p99_ms": 1e3 * tm["step"]["p99"],
                                 "step_max_ms": 1e3 * tm["step"]["max"], "deadline_misses": tm["misses"],
                                 "steps": tm["step"]["n"], "fallbacks": len(r.run.fallback_steps), "load": load()})
            if not args.no_write:
                write_results("mpc_estimator_loop", est_rows, note=EST_NOTE)
    if not args.no_write and rows:
        print("wrote", write_results("mpc_realtime", rows, note=GRID_NOTE))


if __name__ == "__main__":
    main()
