"""The payload-robustness study in closed loop: open loop, joint servo and MPC.

Reference problem: the paper arm with payload, horizontal plane, theta (0, 0)
-> (pi/2, pi/4) at rest in 1 s, |tau| <= (20, 10) N m, settle window 1 s.
Moves: unshaped (minimum jerk), ZVD, smooth (``RestToRest(...).solve(method=ocp.SmoothTrajectory(), correction=ocp.FullModelCorrection(max_rounds=0))``: the rigid-arm design, not refined) and
optimised (``ocp.RestToRest``, its defaults), each designed on the nominal
arm.  Every move runs open loop, under ``ocp.servo`` (PD on the shaft
angles about the move's own reference, the move's torque as feed-forward) and
under ``ocp.MPC`` (its defaults: linear time-varying MPC about the move on the
flexible optimiser model, 250 Hz, DAQP) on arms whose payload mass is
0.8-1.2x nominal.  Everything is simulated on the full model at rtol 1e-9.

Printed per move, loop and payload: peak tip-2 deflection over the settle
window (about the static goal equilibrium), end-effector distance from the
goal at the end of the window, peak |tau| over the run; then the worst over
the grid, the issue's targets (servo: every move within 0.1 mm of the goal;
MPC: worst tip-2 residual <= 1/5 of ZVD-with-servo's worst, within the torque
limits; nominal MPC below ZVD open loop and within 0.1 mm) and the
distribution of the MPC's QP solve times over every step of every run.

The servo's torque saturates at the drive limits (20, 10) N m (``torque_limit``
of ``fm.simulate_closed_loop``; ``--no-saturation`` to lift it), and the
servo is told them (``ocp.servo(..., torque_limit=)``), so it retimes its
reference while a drive saturates (``retime``, 20 ms; ``--retime`` to
change, ``--no-retime`` for the plain PD).  Measured with
``--no-mpc --full`` (72 runs, load 2-3 on 2 cores): every move ends within
0.1 mm of the goal at every payload; the smooth move, the only one that
saturates, ends 7.8e-5 m off at worst (1.2x; 1.25e-4 m with the plain PD).

Run:  python benchmarks/closed_loop.py [--full] [--kp 300] [--kd 20] [--no-optimised] [--no-saturation] [--no-mpc]
                                       [--retime 0.02 | --no-retime] [--payloads 1.2 ...] [--moves smooth ...]
      (default: payloads 0.8, 1.0, 1.2, ~10 min on 2 shared cores; --full: the 9-point grid, 20 min at
      load 1.1-2.5, 33 min at load ~2 before; --full --no-mpc: 8.4 min)
"""

from __future__ import annotations

import argparse
import os
import dataclasses
import math
import time

import numpy as np

import flexmanip as fm
import ocp
from ocp.servo import RETIME as SERVO_RETIME

START, GOAL, DURATION, SETTLE = [0.0, 0.0], [math.pi / 2, math.pi / 4], 1.0, 1.0
TORQUE_LIMIT = [20.0, 10.0]


def open_loop(plant: fm.FlexibleManipulator, profile, goal) -> tuple[float, float, np.ndarray]:
    """Peak tip-2 residual over the window, end-effector error at its end, peak |tau|."""
    r = ocp.residual_vibration(plant, profile, DURATION, settle=SETTLE, goal=goal)
    return float(r.peak_tip_deflection[-1]), r.final_end_effector_error, r.peak_torque


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="the 9-point payload grid 0.8..1.2 (default: 0.8, 1.0, 1.2)")
    ap.add_argument("--no-saturation", action="store_true", help="do not saturate the servo's torque at (20, 10) N m")
    ap.add_argument("--kp", type=float, nargs="+", default=[300.0], help="servo P gain(s) [N m/rad]")
    ap.add_argument("--kd", type=float, nargs="+", default=[20.0], help="servo D gain(s) [N m s/rad]")
    ap.add_argument("--no-optimised", action="store_true", help="skip the RestToRest move (~15 s solve)")
    ap.add_argument("--no-mpc", action="store_true", help="skip the MPC runs")
    ap.add_argument("--retime", type=float, default=SERVO_RETIME,
                    help="time constant [s] of the servo's reference clock (ocp.servo's retime)")
    ap.add_argument("--no-retime", action="store_true", help="the servo's reference runs on t (retime=None)")
    ap.add_argument("--payloads", type=float, nargs="+", help="payload factors to run (overrides --full)")
    ap.add_argument("--moves", nargs="+", choices=["unshaped", "ZVD", "smooth", "optimised"],
                    help="moves to run (default: all)")
    args = ap.parse_args()

    p = dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=0.0)
    model = fm.FlexibleManipulator(p)
    factors = list(np.linspace(0.8, 1.2, 9)) if args.full else [0.8, 1.0, 1.2]
    if args.payloads:
        factors = list(args.payloads)
    retime = None if args.no_retime else args.retime
    limit = None if args.no_saturation else TORQUE_LIMIT
    kp, kd = np.array(args.kp), np.array(args.kd)

    t0 = time.perf_counter()
    moves = {"unshaped": ocp.unshaped_move(model, START, GOAL, DURATION),
             "ZVD": ocp.shaped_move(model, START, GOAL, DURATION, shaper="zvd")}
    ts = time.perf_counter()
    moves["smooth"] = ocp.RestToRest(model, START, GOAL, DURATION, torque_limit=TORQUE_LIMIT).solve(
        method=ocp.SmoothTrajectory(), correction=ocp.FullModelCorrection(max_rounds=0))
    print(f"smooth move solved in {time.perf_counter() - ts:.1f} s")
    if not args.no_optimised:
        ts = time.perf_counter()
        sol = ocp.RestToRest(model, START, GOAL, DURATION, torque_limit=TORQUE_LIMIT).solve()
        print(f"optimised move solved in {time.perf_counter() - ts:.1f} s: success={sol.success}, "
              f"residual {sol.residual:.2e} m")
        moves["optimised"] = sol
    if args.moves:
        moves = {k: v for k, v in moves.items() if k in args.moves}
    servos, mpcs = {}, {}
    for name, mv in moves.items():
        servos[name] = ocp.servo(model, mv, kp, kd, start=START, goal=GOAL, torque_limit=limit, retime=retime)
        if not args.no_mpc:
            mpcs[name] = ocp.MPC(model, mv, start=START, goal=GOAL, torque_limit=TORQUE_LIMIT)
    print(f"moves and servo references built in {time.perf_counter() - t0:.1f} s")
    bw = math.sqrt(kp[0] / np.diag(np.asarray(ocp.baselines.rigid_model(model).mass_matrix(GOAL)))[0]) / (2 * math.pi)
    print(f"servo gains kp = {kp.tolist()} N m/rad, kd = {kd.tolist()} N m s/rad "
          f"(joint 1 bandwidth {bw:.2f} Hz on the rigid arm at the goal); servo torque saturated at "
          f"{limit if limit else 'no limit'}; reference clock time constant (retime) "
          f"{'off' if retime is None else f'{retime:g} s'}\n")

    head = f"{'move':10s} {'loop':6s} {'payload':>8s} {'tip-2 peak [m]':>15s} {'EE error [m]':>13s} {'peak |tau| [N m]':>17s}"
    print(head)
    print("-" * len(head))
    worst: dict[tuple[str, str], list[float]] = {}
    nominal: dict[tuple[str, str], tuple[float, float]] = {}
    solve_times, step_times, fallbacks, steps = [], [], 0, 0
    t_runs = time.perf_counter()
    for f in factors:
        plant = fm.FlexibleManipulator(dataclasses.replace(p, payload=dataclasses.replace(
            p.payload, mass=f * p.payload.mass)))
        for name, mv in moves.items():
            prof = mv if isinstance(mv, fm.profiles.TorqueProfile) else mv.profile
            rows = [("open", open_loop(plant, prof, GOAL))]
            r = servos[name].residual(plant, settle=SETTLE, torque_limit=limit)
            if not r.success:
                print(f"  !! servo run failed: {r.simulation.message}")
            rows.append(("servo", (float(r.peak_tip_deflection[-1]), r.final_end_effector_error, r.peak_torque)))
            if name in mpcs:
                rm = mpcs[name].residual(plant, settle=SETTLE)
                if not rm.success:
                    print(f"  !! MPC run failed: {rm.simulation.message}")
                solve_times.append(rm.run.solve_times)
                step_times.append(rm.run.step_times)
                fallbacks += len(rm.run.fallback_steps)
                steps += rm.run.solve_times.size
                rows.append(("MPC", (float(rm.peak_tip_deflection[-1]), rm.final_end_effector_error, rm.peak_torque)))
            for loop, (tip2, ee, tau) in rows:
                if abs(f - 1.0) < 1e-12:
                    nominal[(name, loop)] = (tip2, ee)
                print(f"{name:10s} {loop:6s} {f:7.2f}x {tip2:15.3e} {ee:13.3e} {tau[0]:8.2f} {tau[1]:8.2f}")
                w = worst.setdefault((name, loop), [0.0, 0.0, 0.0, 0.0])
                w[0], w[1] = max(w[0], tip2), max(w[1], ee)
                w[2], w[3] = max(w[2], tau[0]), max(w[3], tau[1])
    n_loops = 2 + (0 if args.no_mpc else 1)
    print(f"\n({len(factors) * len(moves) * n_loops} full-model runs in {time.perf_counter() - t_runs:.1f} s)\n")

    print(f"worst over payload {factors[0]:.2f}x..{factors[-1]:.2f}x ({len(factors)} points):")
    print(f"{'move':10s} {'loop':6s} {'tip-2 peak [m]':>15s} {'EE error [m]':>13s} {'peak |tau| [N m]':>17s}")
    for (name, loop), w in worst.items():
        print(f"{name:10s} {loop:6s} {w[0]:15.3e} {w[1]:13.3e} {w[2]:8.2f} {w[3]:8.2f}")
    ok = all(w[1] <= 1e-4 for (name, loop), w in worst.items() if loop == "servo")
    within = all(w[2] <= TORQUE_LIMIT[0] + 1e-9 and w[3] <= TORQUE_LIMIT[1] + 1e-9
                 for (name, loop), w in worst.items() if loop == "servo")
    print(f"\ntarget (servo: every move ends within 0.1 mm of the goal at every payload): "
          f"{'met' if ok else 'NOT met'}; servo torques within |tau| <= {TORQUE_LIMIT}: {'yes' if within else 'no'}")
    if mpcs and ("ZVD", "servo") in worst:
        zvd_servo = worst[("ZVD", "servo")][0]
        # the MPC's own plan is the optimised move; the rigid-arm designs are tracked about a reference
        # blended into the goal (ocp.mpc), whose corrections cost vibration: printed, not the target
        plan = "optimised" if ("optimised", "MPC") in worst else next(iter(mpcs))
        w_plan = worst[(plan, "MPC")]
        plan_within = w_plan[2] <= TORQUE_LIMIT[0] + 1e-9 and w_plan[3] <= TORQUE_LIMIT[1] + 1e-9
        print(f"target (MPC with its plan, the {plan} move: worst tip-2 residual over the grid <= 1/5 of "
              f"ZVD-with-servo's worst {zvd_servo:.3e} m, within the torque limits): {w_plan[0]:.3e} m = "
              f"{w_plan[0] / zvd_servo:.3f} of it, torques within limits: {'yes' if plan_within else 'no'} -> "
              f"{'met' if w_plan[0] <= zvd_servo / 5 and plan_within else 'NOT met'}")
        for name in mpcs:
            w = worst[(name, "MPC")]
            print(f"  {name:10s} under MPC: worst tip-2 {w[0]:.3e} m ({w[0] / zvd_servo:.3f} of ZVD-with-servo's), "
                  f"worst end-effector error {w[1]:.3e} m")
        zvd_open = nominal.get(("ZVD", "open"), (math.nan, math.nan))[0]
        for name in mpcs:
            if (name, "MPC") in nominal:
                tip2, ee = nominal[(name, "MPC")]
                label = "target" if name == plan else "  (info)"
                print(f"{label} (nominal payload, {name} under MPC: tip-2 residual < ZVD open loop {zvd_open:.3e} m, "
                      f"ends within 0.1 mm): {tip2:.3e} m, {ee:.3e} m -> "
                      f"{'met' if tip2 < zvd_open and ee <= 1e-4 else 'NOT met'}")
    elif mpcs:
        print("(the MPC targets compare with ZVD, which was not run)")
    if mpcs:
        st = np.concatenate(solve_times) * 1e3
        print(f"\nMPC QP solve time per step ({mpcs[next(iter(mpcs))].settings.qp_solver}, "
              f"{mpcs[next(iter(mpcs))].settings.rate:g} Hz, {st.size} steps, {fallbacks} fall-backs): "
              f"median {np.median(st):.2f} ms, p90 {np.percentile(st, 90):.2f} ms, p99 {np.percentile(st, 99):.2f} ms, "
              f"max {st.max():.2f} ms (load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores)")
        edges = [0, 1, 2, 3, 5, 10, 20, 50, np.inf]
        hist, _ = np.histogram(st, bins=edges)
        print("  distribution: " + ", ".join(f"{lo:g}-{hi:g} ms: {c}" for lo, hi, c in zip(edges[:-1], edges[1:], hist)))
        print(f"target (median <= 20 ms, p99 <= 50 ms at >= 50 Hz): "
              f"{'met' if np.median(st) <= 20 and np.percentile(st, 99) <= 50 else 'NOT met'}")
        sp = np.concatenate(step_times) * 1e3
        period = 1e3 / mpcs[next(iter(mpcs))].settings.rate
        print(f"whole controller call per step (projection, QP data, solve): median {np.median(sp):.2f} ms, "
              f"p99 {np.percentile(sp, 99):.2f} ms; {100 * np.mean(sp > period):.1f} % of the steps take longer "
              f"than the {period:g} ms period (the simulation applies each correction at its sample: no "
              f"computational delay is modelled)")


if __name__ == "__main__":
    main()
