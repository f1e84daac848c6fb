"""Identification of the paper arm from noisy synthetic records (ocp.identify).

Case "paper": the paper arm with payload, horizontal, tau = (2, 1) sin 4 pi t, 1 s at 1 kHz, encoder
noise 1e-5 rad, gauge noise 1e-6 m; both links' EI, payload mass and inertia from a start 50 % off.
Reports each estimate's error in standard errors (z), its relative standard error and the wall time,
as a ratio to one flexmanip.simulate of the same record (the yardstick measured in the same run).

Case "discretisation": the record simulated with 8 elements per link (a different discretisation of
the same arm, standing in for an independent simulator) and identified with the 4-element model
(``--data-elements``, ``--model-elements``): EI and payload mass errors in %.

    python benchmarks/identification.py            # both cases
    python benchmarks/identification.py --quick    # 0.3 s records
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import flexmanip as fm  # noqa: E402
import ocp  # noqa: E402
from ocp.identification import paths as P  # noqa: E402
from _common import machine, write_results  # noqa: E402

EST = ["links[0].EI", "links[1].EI", "payload.mass", "payload.inertia"]
NOISE = {"theta": 1e-5, "tip_deflection": 1e-6}


def record(n_elements: int, duration: float, seed: int):
    p = dataclasses.replace(fm.ManipulatorParams.paper(payload=True, n_elements=n_elements), gravity=0.0)
    t = np.linspace(0.0, duration, int(round(duration * 1000)) + 1)
    start = time.perf_counter()
    res = fm.simulate(fm.FlexibleManipulator(p), t, lambda s: np.array([2.0, 1.0]) * np.sin(4 * np.pi * s),
                      rtol=1e-10, atol=1e-12)
    t_sim = time.perf_counter() - start
    rng = np.random.default_rng(seed)
    d = {"t": t, "tau1": res.u[:, 0], "tau2": res.u[:, 1]}
    for i in (1, 2):
        d[f"theta{i}"] = res[f"theta{i}"] + NOISE["theta"] * rng.standard_normal(t.size)
        d[f"tip_deflection_{i}"] = res.tip_deflection[:, i - 1] + NOISE["tip_deflection"] * rng.standard_normal(t.size)
    return p, d, t_sim


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--case", choices=["paper", "discretisation", "both"], default="both")
    ap.add_argument("--data-elements", type=int, default=8)
    ap.add_argument("--model-elements", type=int, default=4)
    args = ap.parse_args()
    duration = 0.3 if args.quick else 1.0
    print(machine())
    rows = []

    if args.case in ("paper", "both"):
        rows += paper_case(duration)
    if args.case in ("discretisation", "both"):
        rows += discretisation_case(duration, args.data_elements, args.model_elements)
    if not args.quick:
        print(write_results("identification", rows, note=f"python benchmarks/identification.py --case {args.case}\n"
                            "z: estimate error in standard errors; rel_se: standard error / truth"))


def paper_case(duration: float) -> list:
    rows = []
    p, d, t_sim = record(2, duration, seed=1)
    truth = {e: P.get_value(p, e) for e in EST}
    start = P.with_values(p, {e: 1.5 * v for e, v in truth.items()})
    r = ocp.identify(start, d, EST, noise=NOISE)
    wall = r.statistics["wall_time"]
    print(f"paper: {r.message}; {wall:.1f} s = {wall / t_sim:.1f} x one simulate ({t_sim:.1f} s)")
    for e in EST:
        z = (r.estimates[e] - truth[e]) / r.standard_errors[e]
        rel = r.standard_errors[e] / truth[e]
        print(f"  {e:<18} estimate {r.estimates[e]:.6g} (truth {truth[e]:.6g}), z = {z:+.2f}, SE {rel:.3%}")
        rows.append({"case": "paper", "duration_s": duration, "parameter": e, "z": z, "rel_se": rel,
                     "rel_error": r.estimates[e] / truth[e] - 1, "wall_s": wall, "ratio_to_simulate": wall / t_sim,
                     "iterations": r.statistics["iterations"]})
    return rows


def discretisation_case(duration: float, data_elements: int, model_elements: int) -> list:
    rows = []
    p8, d8, t_sim8 = record(data_elements, duration, seed=2)
    p4 = p8.with_links(n_elements=model_elements)
    truth = {e: P.get_value(p4, e) for e in EST}
    start = P.with_values(p4, {e: 1.5 * v for e, v in truth.items()})
    r = ocp.identify(start, d8, EST, noise=NOISE)
    wall = r.statistics["wall_time"]
    print(f"discretisation ({data_elements}-element data, {model_elements}-element model): {r.message}; "
          f"{wall:.1f} s, sigma2 {r.statistics['sigma2']:.3g}")
    for e in EST:
        err = r.estimates[e] / truth[e] - 1
        print(f"  {e:<18} error {err:+.3%}, SE {r.standard_errors[e] / truth[e]:.3%}")
        rows.append({"case": f"discretisation {data_elements}->{model_elements}", "duration_s": duration,
                     "parameter": e,
                     "rel_se": r.standard_errors[e] / truth[e], "rel_error": err, "wall_s": wall,
                     "ratio_to_simulate": wall / t_sim8, "iterations": r.statistics["iterations"]})
    return rows


if __name__ == "__main__":
    main()
