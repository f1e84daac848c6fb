"""MPC with state feedback against MPC with the Kalman filter (shaft encoders + tip gauges).

Reference problem: the paper arm with payload, horizontal plane,
(0, 0) -> (pi/2, pi/4) in 1 s, |tau| <= (20, 10) N m, the optimised move
(``ocp.RestToRest(...).solve()``), ``ocp.MPC`` defaults, 1 s settle window, on
the full model at rtol 1e-9.  For each payload factor it prints the peak tip-2
residual in the settle window, the end-effector error at its end, the peak
torque and the per-step times (``MPCRun.timing()``: the QP; and the median of
the whole controller call, filter included) for

* ``state``: the plant's state fed back (``outputs=("state",)``);
* ``KF``: ``estimator=ocp.EstimatorSettings()`` (outputs theta, theta_dot,
  tip_deflection), noise-free measurements;
* ``KF+noise``: the same with the noise the filter assumes, seeded
  (encoder 1e-5 rad, rate 3e-3 rad/s, tip gauge 1e-6 m; ``seed=0``).

With ``--radius`` it prints instead the spectral radius per sample of the
closed loop linearised at rest at the goal (plant: the full model with that
payload; the MPC's unconstrained first correction, which is its LQR gain;
the filter's steady-state gain), for state feedback and for the filter
settings given (``--radius "" "model='optimizer'" "tip_links=(2,)"``: each a
string of ``EstimatorSettings`` keywords).  A radius above 1 grows.

Run:  python benchmarks/mpc_estimator.py [--payloads 0.8 1.0 1.2] [--tip-links 2]
      (~30 s per closed-loop run on 2 shared cores; 9 runs by default)
      python benchmarks/mpc_estimator.py --radius "" "model='optimizer'"   (~1-2 min)
      add --integral-time 0.2 (or --no-integral) for the MPC with (without) integral action
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import time

import casadi as ca
import numpy as np
import scipy.linalg

import flexmanip as fm
import ocp

START, GOAL, DURATION, SETTLE = [0.0, 0.0], [math.pi / 2, math.pi / 4], 1.0, 1.0
TORQUE_LIMIT = [20.0, 10.0]


def spectral_radii(model, mpc, payloads, settings) -> dict:
    """Spectral radius of the loop linearised at the goal, per payload: state feedback, then each filter."""
    om, p = mpc.optimizer_model, model.params
    # the MPC's unconstrained first step is the regulator of z = [dx, u_prev(, xi)] (ocp.MPC.augmented):
    # c = -Kz dx - Ku u_prev (- Ki xi), u = u_prev + c; with integral action xi+ = xi + h C_int dx
    Aa, Ba, Qa, Ra, Na = mpc.augmented(mpc.A_goal, mpc.B_goal, mpc.Q, mpc.R, mpc.R_rate, mpc.C_int, mpc.Q_int,
                                       mpc.h)
    P = scipy.linalg.solve_discrete_are(Aa, Ba, Qa, Ra, s=Na)
    Ka = np.linalg.solve(Ra + Ba.T @ P @ Ba, Ba.T @ P @ Aa + Na.T)
    nxr = mpc.A_goal.shape[0]
    nu = mpc.B_goal.shape[1]
    ni = mpc.C_int.shape[0]
    K, Ku, Ki = Ka[:, :nxr], Ka[:, nxr:nxr + nu], Ka[:, nxr + nu:]
    I_u = np.eye(nu)
    hC = mpc.h * mpc.C_int
    M = np.asarray(model.mass_matrix(fm.static_equilibrium(model, GOAL).x[:model.nq]))
    Pb = om.basis
    proj = np.linalg.solve(Pb.T @ M @ Pb, Pb.T @ M)
    Pi = scipy.linalg.block_diag(proj, proj)                           # om.project, linear at the goal
    filters = [ocp.PlanKalmanFilter(mpc, s) for s in settings]
    out = {}
    for f in payloads:
        plant = fm.FlexibleManipulator(dataclasses.replace(p, payload=dataclasses.replace(
            p.payload, mass=f * p.payload.mass)))
        xp = fm.static_equilibrium(plant, GOAL).x
        lm = fm.linearize(plant, xp, np.zeros(plant.nu))
        Ap, Bp = mpc._discretise(np.asarray(lm.A), np.asarray(lm.B))
        # state feedback: plant x, previous correction u_prev, integral xi
        loop = np.block([[Ap - Bp @ K @ Pi, Bp @ (I_u - Ku), -Bp @ Ki], [-K @ Pi, I_u - Ku, -Ki],
                         [hC @ Pi, np.zeros((ni, nu)), np.eye(ni)]])
        row = [max(abs(np.linalg.eigvals(loop)))]
        for kf in filters:
            Af, Bf, C, Q, R = kf.A[-1], kf.B[-1], kf.C[-1], kf.Qw[-1], kf.R
            Pf = scipy.linalg.solve_discrete_are(Af.T, C.T, Q, R)
            L = Pf @ C.T @ np.linalg.inv(C @ Pf @ C.T + R)
            xs = ca.SX.sym("x", plant.nx)
            h = fm.measurement(plant, kf.settings.outputs)
            Cp = np.asarray(ca.Function("Cp", [xs], [ca.jacobian(h(xs, np.zeros(plant.nu)), xs)])(xp))[kf.rows]
            Pk = Pi if kf.filter_model.nx == model.nx else np.eye(om.nx)
            IL = np.eye(Af.shape[0]) - L @ C
            # plant x, prior xm, previous correction up, integral xi:  xhat = IL xm + L Cp x,
            # u = (I - Ku) up - K Pk xhat - Ki xi,  xi+ = xi + h C Pk xhat
            Fx, Fm, Fu, Fi = -K @ Pk @ L @ Cp, -K @ Pk @ IL, I_u - Ku, -Ki
            loop = np.block([[Ap + Bp @ Fx, Bp @ Fm, Bp @ Fu, Bp @ Fi],
                             [Af @ L @ Cp + Bf @ Fx, Af @ IL + Bf @ Fm, Bf @ Fu, Bf @ Fi],
                             [Fx, Fm, Fu, Fi],
                             [hC @ Pk @ L @ Cp, hC @ Pk @ IL, np.zeros((ni, nu)), np.eye(ni)]])
            row.append(max(abs(np.linalg.eigvals(loop))))
        out[f] = row
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--payloads", type=float, nargs="+", default=[0.8, 1.0, 1.2], help="payload mass factors")
    ap.add_argument("--tip-links", type=int, nargs="+", default=None,
                    help="links whose tip gauge the filter uses (default all)")
    ap.add_argument("--loops", nargs="+", default=["state", "KF", "KF+noise"], help="which feedbacks to run")
    ap.add_argument("--integral-time", type=float, default=ocp.MPCSettings().integral_time,
                    help="MPCSettings.integral_time [s] (integral action)")
    ap.add_argument("--no-integral", action="store_true", help="MPCSettings(integral_time=None)")
    ap.add_argument("--radius", nargs="*", default=None,
                    help="print the linearised loop's spectral radius at the goal for these filter settings")
    args = ap.parse_args()

    print(f"load average: {os.getloadavg()}")
    mset = ocp.MPCSettings(integral_time=None if args.no_integral else args.integral_time)
    print(f"MPC integral action: integral_time = {mset.integral_time}")
    p = dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=0.0)
    model = fm.FlexibleManipulator(p)
    ts = time.perf_counter()
    sol = ocp.RestToRest(model, START, GOAL, DURATION, torque_limit=TORQUE_LIMIT).solve()
    print(f"optimised move solved in {time.perf_counter() - ts:.1f} s: success={sol.success}")
    if args.radius is not None:
        mpc = ocp.MPC(model, sol, start=START, goal=GOAL, torque_limit=TORQUE_LIMIT, settings=mset)
        specs = args.radius or [""]
        settings = [ocp.EstimatorSettings(**eval(f"dict({spec})")) for spec in specs]
        radii = spectral_radii(model, mpc, args.payloads, settings)
        print(f"{'feedback':45s} " + " ".join(f"{f:>8.2f}x" for f in args.payloads))
        for j, name in enumerate(["state"] + [f"filter({spec})" for spec in specs]):
            print(f"{name:45s} " + " ".join(f"{radii[f][j]:9.4f}" for f in args.payloads))
        print(f"load average: {os.getloadavg()}")
        return
    est = ocp.EstimatorSettings(tip_links=args.tip_links)
    ts = time.perf_counter()
    mpcs = {"state": ocp.MPC(model, sol, start=START, goal=GOAL, torque_limit=TORQUE_LIMIT, settings=mset)}
    mpcs["KF"] = ocp.MPC(model, sol, start=START, goal=GOAL, torque_limit=TORQUE_LIMIT, estimator=est,
                         settings=mset)
    print(f"two MPCs built in {time.perf_counter() - ts:.1f} s; {mpcs['KF'].estimator!r}")
    noise = est.simulation_noise()
    head = (f"{'payload':>7s} {'feedback':9s} {'tip-2 peak [m]':>15s} {'EE error [m]':>13s} {'peak |tau| [N m]':>17s} "
            f"{'QP med/p99 [ms]':>16s} {'step med [ms]':>13s} {'run [s]':>8s}")
    print(head)
    print("-" * len(head))
    for f in args.payloads:
        plant = fm.FlexibleManipulator(dataclasses.replace(p, payload=dataclasses.replace(
            p.payload, mass=f * p.payload.mass)))
        for loop in args.loops:
            mpc = mpcs["state" if loop == "state" else "KF"]
            kw = {"noise": noise, "seed": 0} if loop == "KF+noise" else {}
            tr = time.perf_counter()
            r = mpc.residual(plant, settle=SETTLE, **kw)
            wall = time.perf_counter() - tr
            tm = r.run.timing()
            tau = ", ".join(f"{v:.2f}" for v in r.peak_torque)
            flag = "" if r.success and not r.run.fallback_steps else f"  !! success={r.success}, " \
                f"{len(r.run.fallback_steps)} fall-backs"
            print(f"{f:7.2f} {loop:9s} {float(r.peak_tip_deflection[-1]):15.3e} {r.final_end_effector_error:13.3e} "
                  f"{tau:>17s} {1e3 * tm['median']:7.2f}/{1e3 * tm['p99']:<8.2f} "
                  f"{1e3 * float(np.median(r.run.step_times)):13.2f} {wall:8.1f}{flag}", flush=True)
    print(f"load average: {os.getloadavg()}")


if __name__ == "__main__":
    main()
