"""Reference rest-to-rest problem of issue 5, measured on the full model.

Paper arm with payload, horizontal plane, theta (0, 0) -> (pi/2, pi/4) at rest
in 1.0 s, |tau1| <= 20 N m, |tau2| <= 10 N m, settle window 1 s.  Prints solve
times (IPOPT and fatrop), iterations and the residual-vibration ratios against
the unshaped (minimum-jerk, rigid inverse dynamics) and the ZV/ZVD/EI moves.

The optimised move is IPOPT on a cheap optimiser model (default: the rigid arm)
followed by ``ocp.refine`` on the full model; the printed solve time is the sum.
The table also has the smooth move (``ocp.SmoothRestToRest``, order 6, the
reference problem's torque limits; it needs more torque rate than the
benchmark's default rate limit allows).  ``--robust`` evaluates the smooth
move, the optimised move and ZVD on arms with payloads within +-20 %.

Run:  python benchmarks/ocp_rest_to_rest.py [--intervals 60] [--degree 6]
      [--optimizer-model rigid|reduced|modal|no-stiffening|full] [--torque-rate-limit 100 50]
      [--no-refine] [--no-fatrop] [--robust] [--smooth-order 6]
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time

import numpy as np

import flexmanip as fm
import ocp


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--intervals", type=int, default=60)
    ap.add_argument("--degree", type=int, default=6)
    ap.add_argument("--optimizer-model", choices=("rigid", "reduced", "modal", "no-stiffening", "full"), default="rigid",
                    help="rigid (default): rigid links and joints (the vibration is then removed by ocp.refine "
                         "alone); reduced: rigid joints, 1 element per link, EI tuned to the full model's first "
                         "mode; modal: flexmanip.reduce_model (2 free-shaft modes at start and goal); "
                         "no-stiffening: the full model without geometric stiffening; full: the full model")
    ap.add_argument("--no-refine", action="store_true", help="skip ocp.refine (terminal correction on the full model)")
    ap.add_argument("--full-optimizer-model", action="store_true", help="same as --optimizer-model full")
    ap.add_argument("--torque-rate-limit", type=float, nargs=2, default=[100.0, 50.0], metavar=("R1", "R2"),
                    help="|dtau_i/dt| limits [N m/s] (default 100 50; 0 0 for none)")
    ap.add_argument("--no-fatrop", action="store_true")
    ap.add_argument("--fatrop-max-iter", type=int, default=30,
                    help="iteration cap for fatrop (default 30: uncapped it has run for > 6 min on this problem)")
    ap.add_argument("--robust", action="store_true", help="also run the robust (payload +-20 %%) study")
    ap.add_argument("--smooth-order", type=int, default=6, help="order of the smooth move (default 6)")
    args = ap.parse_args()

    p = dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=0.0)
    model = fm.FlexibleManipulator(p)
    start, goal, T = [0.0, 0.0], [math.pi / 2, math.pi / 4], 1.0
    limits = [20.0, 10.0]
    kind = "full" if args.full_optimizer_model else args.optimizer_model
    if kind == "full":
        opt_model = model
    elif kind == "rigid":
        opt_model = fm.FlexibleManipulator(p.with_joints(stiffness=math.inf).with_links(n_elements=0))
    elif kind == "modal":
        opt_model = fm.reduce_model(model, n_modes=2, at=[start, goal])
    elif kind == "no-stiffening":
        opt_model = fm.FlexibleManipulator(dataclasses.replace(p, stiffening=False))
    else:
        # Only the low modes (~50-250 Hz, resolvable on a coarse grid): rigid joints, one element per link.
        # Their first frequency is ~1.3 % above the full model's (joint compliance, coarse mesh); the
        # residual is very sensitive to that (measured: EI x 1 -> tip-2 residual 1.1e-4 m, x 0.974 -> 9e-6
        # m), so EI is scaled to match the full model's first mode at the goal.
        red = p.with_joints(stiffness=math.inf).with_links(n_elements=1)
        f_full = fm.natural_frequencies(model, fm.static_equilibrium(model, goal).x)[0]
        m_red = fm.FlexibleManipulator(red)
        f_red = fm.natural_frequencies(m_red, fm.static_equilibrium(m_red, goal).x)[0]
        scale = (f_full / f_red) ** 2
        opt_model = fm.FlexibleManipulator(dataclasses.replace(
            red, links=tuple(dataclasses.replace(l, EI=l.EI * scale) for l in red.links)))
        print(f"reduced optimiser model: rigid joints, 1 element per link, EI x {scale:.4f} "
              f"(first mode {f_full / 2 / math.pi:.2f} Hz, untuned {f_red / 2 / math.pi:.2f} Hz)")
    rate = None if not any(args.torque_rate_limit) else args.torque_rate_limit
    if rate is not None and min(rate) <= 0:
        ap.error("--torque-rate-limit: both limits must be > 0 (or 0 0 for none)")
    print(f"full model: nx = {model.nx}; optimiser model: nx = {opt_model.nx}, stiffening = {opt_model.params.stiffening}")
    print(f"intervals = {args.intervals}, collocation = Gauss-Legendre degree {args.degree}, torque-rate limit = {rate}")

    prob = ocp.RestToRest(model, start, goal, T, intervals=args.intervals, torque_limit=limits,
                          torque_rate_limit=rate, optimizer_model=opt_model, degree=args.degree)
    sol = prob.solve("ipopt")
    print(f"IPOPT : {sol.status}, {sol.iterations} iterations, solve {sol.wall_time:.2f} s "
          f"(NLP build {sol.build_time:.2f} s), violated: {sol.violated or 'none'}")
    if not args.no_fatrop:
        solf = prob.solve("fatrop", max_iter=args.fatrop_max_iter)
        print(f"fatrop: {solf.status}, {solf.iterations} iterations, solve {solf.wall_time:.2f} s, "
              f"violated: {solf.violated or 'none'}, max |tau_fatrop - tau_ipopt| = "
              f"{np.abs(solf.torque - sol.torque).max():.2e} N m")
    final = sol
    if not args.no_refine:
        final = ocp.refine(prob, sol)
        print(f"refine: {final.status}, largest terminal residual row per full-model run "
              f"{', '.join(f'{a:.2e}' for a in final.refine_history)} m, {final.refine_time:.2f} s, "
              f"violated: {final.violated or 'none'}")
    print(f"peak |tau| = {np.abs(final.torque).max(0)} N m")
    # the smooth move: the reference problem's torque limits (no rate limit)
    smooth_prob = ocp.SmoothRestToRest(model, start, goal, T, torque_limit=limits, order=args.smooth_order)
    smooth = smooth_prob.solve()
    smooth_rate = np.abs(np.diff(smooth.torque, axis=0) / np.diff(smooth.t)[:, None]).max(0)
    print(f"smooth: {smooth.status}, {smooth.iterations} iterations, solve {smooth.wall_time:.2f} s "
          f"(build {smooth.build_time:.2f} s), order {args.smooth_order}, peak |tau| = {np.abs(smooth.torque).max(0)} N m, "
          f"peak |dtau/dt| = {smooth_rate} N m/s, violated: {smooth.violated or 'none'}")
    smooth_refined = None
    if not args.no_refine:
        # the rigid design drifts slightly on the full model: 3 slow sines (and the usual knots) stop it
        smooth_refined = ocp.refine(smooth_prob, smooth, n_smooth=3, iterations=10)
        print(f"smooth+refine: {smooth_refined.status}, largest terminal residual row per full-model run "
              f"{', '.join(f'{a:.2e}' for a in smooth_refined.refine_history)} m, {smooth_refined.refine_time:.2f} s, "
              f"max |dtau| = {np.abs(smooth_refined.torque - smooth.torque).max():.3f} N m")

    rows = {}
    t0 = time.perf_counter()
    rows["ocp"] = ocp.residual_vibration(model, sol.profile, T, goal=goal)
    if final is not sol:
        rows["ocp+refine"] = ocp.residual_vibration(model, final.profile, T, goal=goal)
    rows["smooth"] = ocp.residual_vibration(model, smooth.profile, T, goal=goal)
    if smooth_refined is not None:
        rows["smooth+refine"] = ocp.residual_vibration(model, smooth_refined.profile, T, goal=goal)
    rows["unshaped"] = ocp.residual_vibration(model, ocp.unshaped_move(model, start, goal, T), T, goal=goal)
    for shaper in ("zv", "zvd", "ei"):
        rows[shaper] = ocp.residual_vibration(model, ocp.shaped_move(model, start, goal, T, shaper=shaper), T,
                                              goal=goal)
    print(f"(evaluations on the full model, rtol 1e-9: {time.perf_counter() - t0:.1f} s)")
    print(f"{'move':13s} {'peak tip1 [m]':>14s} {'peak tip2 [m]':>14s} {'energy [J]':>11s} {'EE err [m]':>11s} "
          f"{'peak |tau| [N m]':>17s}")
    for k, r in rows.items():
        tau_peak = np.abs(np.asarray(r.simulation.u)).max(axis=0)
        print(f"{k:13s} {r.peak_tip_deflection[0]:14.3e} {r.peak_tip_deflection[1]:14.3e} "
              f"{r.residual_energy:11.3e} {r.end_effector_error:11.3e} {tau_peak[0]:8.2f} {tau_peak[1]:8.2f}")
    best = "ocp+refine" if final is not sol else "ocp"
    o, u, z = rows[best].peak_tip_deflection[1], rows["unshaped"].peak_tip_deflection[1], rows["zvd"].peak_tip_deflection[1]
    print(f"tip-2 ratio {best}/unshaped = {o / u:.4f} (target <= 0.01): {'MET' if o / u <= 0.01 else 'NOT MET'}")
    print(f"tip-2 ratio {best}/ZVD      = {o / z:.4f} (target <= 0.10): {'MET' if o / z <= 0.10 else 'NOT MET'}")
    print(f"solve time (IPOPT {sol.wall_time:.2f} s + refine {final.refine_time:.2f} s) = {final.wall_time:.2f} s "
          f"(target <= 10 s): {'MET' if final.wall_time <= 10 else 'NOT MET'}")
    sm = rows["smooth"].peak_tip_deflection[1]
    print(f"smooth move: tip-2 ratio /unshaped = {sm / u:.2e}, /ZVD = {sm / z:.2e}, solve {smooth.wall_time:.2f} s "
          f"(+ set-up {smooth.build_time:.2f} s); residual energy {rows['smooth'].residual_energy:.2e} J and "
          f"end-effector error {rows['smooth'].end_effector_error:.2e} m (the rigid design's drift on the full model)")

    if args.robust:
        # Robust option: the smooth move.  Its vibration is small at every frequency above the move's
        # bandwidth, so a payload error, which shifts the modes, hardly changes it (ocp/smooth.py).
        # Residual = peak tip-2 deflection in the settle window about the equilibrium at the final shaft
        # angles, on a 9-point payload grid.  Off-nominal arms drift after any open-loop move (the residual
        # energy then holds the drift's kinetic energy), so the energy is not compared here.
        def with_payload(mass: float) -> fm.FlexibleManipulator:
            return fm.FlexibleManipulator(dataclasses.replace(p, payload=dataclasses.replace(p.payload, mass=mass)))

        moves = {"smooth": smooth.profile, **({"smooth+refine": smooth_refined.profile} if smooth_refined else {}),
                 best: final.profile,
                 "zvd": ocp.shaped_move(model, start, goal, T, shaper="zvd")}
        worst = dict.fromkeys(moves, 0.0)
        t0 = time.perf_counter()
        print(f"{'payload':>8s} " + " ".join(f"{k + ' tip2 [m]':>17s}" for k in moves) + "  shaft rates at T [rad/s]: smooth, ZVD")
        for f in np.linspace(0.8, 1.2, 9):
            mp = with_payload(f * p.payload.mass)
            res = [ocp.residual_vibration(mp, prof, T, rtol=1e-8, atol=1e-10) for prof in moves.values()]
            for k, r in zip(moves, res):
                worst[k] = max(worst[k], r.peak_tip_deflection[1])
            rates = []
            for r in (res[0], res[-1]):            # the smooth move and ZVD
                i_end = int(np.searchsorted(np.asarray(r.simulation.t), T))
                rates.append(np.asarray(r.simulation.x)[i_end, [mp.nq + i for i in mp.theta_indices]])
            print(f"{f * p.payload.mass:8.3f} " + " ".join(f"{r.peak_tip_deflection[1]:17.3e}" for r in res)
                  + "  " + "  ".join(np.array2string(v, precision=3) for v in rates))
        for k in moves:
            if k.startswith("smooth+"):
                print(f"worst tip-2 residual, {k}: {worst[k]:.3e} m = {worst[k] / worst['zvd']:.3f} of ZVD's worst")
        ratio = worst["smooth"] / worst["zvd"]
        print(f"(payload grid on the full model: {time.perf_counter() - t0:.1f} s)")
        print(f"worst tip-2 residual over +-20 % payload: smooth {worst['smooth']:.3e} m, {best} {worst[best]:.3e} m, "
              f"ZVD {worst['zvd']:.3e} m; smooth/ZVD = {ratio:.3f} (target <= 0.2): {'MET' if ratio <= 0.2 else 'NOT MET'}")

if __name__ == "__main__":
    main()
