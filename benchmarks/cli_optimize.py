"""``flexmanip optimize`` on the docs example: when each stage's line appears, against baselines.

Runs ``flexmanip optimize --payload --no-gravity --goal 90deg 45deg --torque-limit 20 10`` in a fresh
process and records the wall time at which each progress line arrives.  Baselines in the same run: a
process that only imports flexmanip (the floor of the first line's latency) and the solve's own
``wall_time`` as the command reports it.  Prints the table and writes docs/benchmarks/cli_optimize.csv.

    python benchmarks/cli_optimize.py
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from _common import write_results  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
EXAMPLE = ["--payload", "--no-gravity", "--goal", "90deg", "45deg", "--torque-limit", "20", "10"]


def _env() -> dict:
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""), MPLBACKEND="Agg")
    return env


def import_floor() -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-c", "import flexmanip"], check=True, env=_env(), cwd=ROOT)
    return time.perf_counter() - t0


def run_example(out: str) -> list[tuple[float, str]]:
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-u", "-m", "flexmanip", "optimize", *EXAMPLE, "--out", out],
                            stdout=subprocess.PIPE, text=True, env=_env(), cwd=ROOT)
    lines = [(time.perf_counter() - t0, line.rstrip()) for line in proc.stdout]
    if proc.wait() != 0:
        raise SystemExit(f"flexmanip optimize failed (exit {proc.returncode})")
    return lines


def main() -> None:
    load = os.getloadavg()[0]
    floor = import_floor()
    with tempfile.TemporaryDirectory() as out:
        lines = run_example(out)
    total = lines[-1][0]
    solve = float(re.search(r"\(([\d.]+) s in solve\)", "\n".join(l for _, l in lines)).group(1))
    rows = [{"stage": "first line", "at_s": lines[0][0], "ratio": lines[0][0] / floor,
             "baseline": f"import flexmanip {floor:.2f} s"}]
    for at, text in lines[1:]:
        stage = text.split("] ", 1)[-1].split(":")[0][:40]
        rows.append({"stage": stage, "at_s": at, "ratio": "", "baseline": ""})
    rows.append({"stage": "total", "at_s": total, "ratio": total / solve, "baseline": f"solve wall_time {solve:.2f} s"})
    print(f"load average {load:.2f}")
    for r in rows:
        ratio = f"{r['ratio']:.2f}x {r['baseline']}" if r["ratio"] != "" else ""
        print(f"{r['at_s']:8.2f} s  {r['stage']:42s} {ratio}")
    write_results("cli_optimize", rows, note=f"flexmanip optimize {' '.join(EXAMPLE)}: wall time at which each "
                  f"progress line arrived; load average {load:.2f}; python benchmarks/cli_optimize.py")


if __name__ == "__main__":
    main()
