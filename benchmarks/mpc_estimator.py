"""MPC with state feedback against MPC with the Kalman filter (shaft encoders + tip gauges), issue 14.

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

Run:  python benchmarks/mpc_estimator.py [--payloads 0.8 1.0 1.2] [--tip-links 2]
      (~30 s per closed-loop run on 2 shared cores; 9 runs by default)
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

START, GOAL, DURATION, SETTLE = [0.0, 0.0], [math.pi / 2, math.pi / 4], 1.0, 1.0
TORQUE_LIMIT = [20.0, 10.0]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--payloads", type=float, nargs="+", default=[0.8, 1.0, 1.2], help="payload mass factors")
    ap.add_argument("--tip-links", type=int, nargs="+", default=None,
                    help="links whose tip gauge the filter uses (default all)")
    ap.add_argument("--loops", nargs="+", default=["state", "KF", "KF+noise"], help="which feedbacks to run")
    args = ap.parse_args()

    print(f"load average: {os.getloadavg()}")
    p = dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=0.0)
    model = fm.FlexibleManipulator(p)
    ts = time.perf_counter()
    sol = ocp.RestToRest(model, START, GOAL, DURATION, torque_limit=TORQUE_LIMIT).solve()
    print(f"optimised move solved in {time.perf_counter() - ts:.1f} s: success={sol.success}")
    est = ocp.EstimatorSettings(tip_links=args.tip_links)
    ts = time.perf_counter()
    mpcs = {"state": ocp.MPC(model, sol, start=START, goal=GOAL, torque_limit=TORQUE_LIMIT)}
    mpcs["KF"] = ocp.MPC(model, sol, start=START, goal=GOAL, torque_limit=TORQUE_LIMIT, estimator=est)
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
            print(f"{f:7.2f} {loop:9s} {float(r.peak_tip_deflection[-1]):15.3e} {r.end_effector_error:13.3e} "
                  f"{tau:>17s} {1e3 * tm['median']:7.2f}/{1e3 * tm['p99']:<8.2f} "
                  f"{1e3 * float(np.median(r.run.step_times)):13.2f} {wall:8.1f}{flag}", flush=True)
    print(f"load average: {os.getloadavg()}")


if __name__ == "__main__":
    main()
