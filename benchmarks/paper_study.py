"""Benchmark: the whole paper study, as `flexmanip paper --out DIR` runs it.

Four cases (equal, ratio2, payload, ratio2_rigid_joints) of the Table 1 arm,
2 s each, sine torques at 1 Hz, output every 0.5 ms, all figures and CSV
files.  A first run warms the on-disk caches; then the study runs in one
process (``workers=1``, the baseline) and with the default worker processes,
in the same session.  Prints the wall and CPU time of each, the split into
model builds, simulations, file writing (figures) and the rest (findings,
comparison figures), and writes docs/benchmarks/paper_study.csv.  The target:
at most 10 s warm on a 2-core machine.

Run:  python benchmarks/paper_study.py [--duration 2.0]
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import write_results  # noqa: E402

from flexmanip import paper  # noqa: E402


def _cpu() -> float:
    """CPU seconds of this process and its finished children (the workers)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def _run(label: str, duration: float, workers: int | None) -> dict:
    out = tempfile.mkdtemp(prefix="flexmanip_paper_")
    c0, t0 = _cpu(), time.perf_counter()
    study = paper.run_paper(out, duration=duration, workers=workers, log=None)
    wall, cpu = time.perf_counter() - t0, _cpu() - c0
    stage = {k: sum(t[k] for t in study.timings.values()) for k in ("build", "simulate", "write")}
    return {"run": label, "workers": workers or min(os.cpu_count() or 1, len(study.cases)), "wall_s": wall,
            "cpu_s": cpu, "build_s": stage["build"], "simulate_s": stage["simulate"], "write_s": stage["write"],
            "files": len(study.files), "findings_holding": sum(f.holds for f in study.findings),
            "load_1min": os.getloadavg()[0]}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=paper.DURATION)
    args = ap.parse_args()
    _run("warm-up", args.duration, None)
    rows = [_run("one process (baseline)", args.duration, 1), _run("default (worker processes)", args.duration, None)]
    print(f"paper study, {args.duration:g} s per case; stage times are summed over the cases (wall time in "
          "the process that ran them)")
    print(f"{'run':28s} {'workers':>7s} {'wall':>7s} {'cpu':>7s} {'models':>7s} {'simulate':>8s} {'files':>7s}"
          f" {'load':>5s}")
    for r in rows:
        print(f"{r['run']:28s} {r['workers']:7d} {r['wall_s']:6.1f}s {r['cpu_s']:6.1f}s {r['build_s']:6.1f}s "
              f"{r['simulate_s']:7.1f}s {r['write_s']:6.1f}s {r['load_1min']:5.1f}")
    base, new = rows
    print(f"default / baseline wall time: {new['wall_s'] / base['wall_s']:.2f}; target 10 s: "
          f"{new['wall_s']:.1f} s ({new['wall_s'] / 10:.2f} of it)")
    print(f"findings holding: {base['findings_holding']} (one process), {new['findings_holding']} (workers)")
    path = write_results("paper_study", rows, note=(
        f"flexmanip paper study (4 cases x {args.duration:g} s, all figures), warm caches; "
        "python benchmarks/paper_study.py; stage columns summed over the cases"))
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
