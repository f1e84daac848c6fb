"""Benchmark: wall time of the test suite, run as the README says (``python -m pytest``).

Runs the suite once (in parallel, as configured in pyproject.toml) with a JUnit report,
and prints and writes to the docs' Benchmarks page the wall time, the number of tests, the
machine's load before and after, and the test files that cost the most (summed test time,
which on several workers exceeds the wall time).  ``--slow`` times ``pytest -m slow``
instead, the long studies CI runs after the main suite.

    python benchmarks/test_suite.py [--slow] [--top 15]
"""

from __future__ import annotations

import argparse
import collections
import os
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from pathlib import Path

from _common import write_results

ROOT = Path(__file__).resolve().parents[1]


def _load() -> float:
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--slow", action="store_true", help="time `pytest -m slow` instead of the default run")
    parser.add_argument("--top", type=int, default=15, help="how many of the costliest test files to list")
    args = parser.parse_args(argv)

    with tempfile.TemporaryDirectory() as tmp:
        report = Path(tmp) / "junit.xml"
        command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", f"--junitxml={report}",
                   "-o", "junit_family=xunit1"]         # xunit1 records each test's file
        command += ["-m", "slow"] if args.slow else []
        load_before = _load()
        start = time.perf_counter()
        run = subprocess.run(command, cwd=ROOT, capture_output=True, text=True)
        wall = time.perf_counter() - start
        load_after = _load()
        suite = ET.parse(report).getroot()

    per_file: dict[str, list[float]] = collections.defaultdict(lambda: [0, 0.0])
    outcomes = collections.Counter()
    failed = []
    for case in suite.iter("testcase"):
        name = case.get("file") or case.get("classname", "?").replace(".", "/") + ".py"
        per_file[name][0] += 1
        per_file[name][1] += float(case.get("time") or 0.0)
        kind = next((child.tag for child in case if child.tag in ("failure", "error", "skipped")), "passed")
        outcomes[kind] += 1
        if kind in ("failure", "error"):
            failed.append(f"{name}::{case.get('name')}")
    n_tests = sum(outcomes.values())
    summed = sum(t for _, t in per_file.values())

    label = "pytest -m slow" if args.slow else "python -m pytest"
    print(f"{label}: {n_tests} tests in {wall:.0f} s wall ({summed:.0f} s summed over workers), "
          f"exit {run.returncode}, load {load_before:.1f} -> {load_after:.1f}")
    print(", ".join(f"{k} {v}" for k, v in sorted(outcomes.items())))
    for name in failed:
        print(f"  failed: {name}")
    rows = [{"what": f"{label}: the whole run", "tests": n_tests, "seconds": wall,
             "share_of_summed": 1.0, "load_before": load_before, "load_after": load_after}]
    for name, (count, seconds) in sorted(per_file.items(), key=lambda kv: -kv[1][1])[: args.top]:
        print(f"  {seconds:7.1f} s  {count:5d} tests  {name}")
        rows.append({"what": name, "tests": count, "seconds": seconds,
                     "share_of_summed": seconds / summed if summed else float("nan")})
    note = (f"{label} (pyproject.toml addopts: every core, a file's tests on one worker): the wall time "
            f"of the run, then the costliest test files by summed test time.\n"
            f"Outcomes: {', '.join(f'{k} {v}' for k, v in sorted(outcomes.items()))}; exit status {run.returncode}.\n"
            f"Rerun: python benchmarks/test_suite.py{' --slow' if args.slow else ''}")
    print(write_results("test_suite_slow" if args.slow else "test_suite", rows, note=note))


if __name__ == "__main__":
    main()
