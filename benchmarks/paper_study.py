"""Benchmark: the whole paper study, as `flexmanip paper --out DIR` runs it (issue 3).

Four cases (equal, ratio2, payload, ratio2_rigid_joints) of the Table 1 arm,
2 s each, sine torques at 1 Hz, CVODES rtol 1e-6 / atol 1e-8, output every
0.5 ms, all figures and CSV files.  Prints the wall time of the study, the
share spent simulating, and the simulation's wall time per simulated second.
The issue's budget is 120 s on a 2-core machine for a fresh install (run with
``FLEXMANIP_CACHE_DIR`` pointing at an empty directory to include compilation).

Run:  python benchmarks/paper_study.py [--duration 2.0] [--out DIR]
"""

from __future__ import annotations

import argparse
import tempfile
import time

from flexmanip import paper


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=paper.DURATION)
    ap.add_argument("--out", default=None)
    args = ap.parse_args()
    out = args.out or tempfile.mkdtemp(prefix="flexmanip_paper_")
    t0 = time.perf_counter()
    study = paper.run_paper(out, duration=args.duration, log=None)
    wall = time.perf_counter() - t0
    sim = sum(r.metadata["simulate_wall_time"] for r in study.results.values())
    simulated = args.duration * len(study.results)
    print(f"paper study: {len(study.files)} files in {out}")
    print(f"  wall time            {wall:7.1f} s   (budget 120 s: ratio {wall / 120:.2f})")
    print(f"  simulating           {sim:7.1f} s   ({100 * sim / wall:.0f}% of the study)")
    print(f"  per simulated second {sim / simulated:7.2f} s   ({simulated:g} s simulated)")
    print(f"  findings holding     {sum(f.holds for f in study.findings)} of {len(study.findings)}")


if __name__ == "__main__":
    main()
