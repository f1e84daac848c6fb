"""Benchmark: build + compile time of the paper arm, first time and from the cache.

Runs two fresh Python processes one after the other with an empty, private
cache directory (``FLEXMANIP_CACHE_DIR``): the first builds the CasADi model
and compiles its simulation functions; the second builds the model and loads
the compiled library from the cache.  Each prints the model build time, the
compile-or-load time and their sum (the ``import flexmanip`` time is printed
separately).  Targets: < 5 s the first time, < 0.5 s from the cache.

Run:  python benchmarks/build_model.py [--n-elements 2] [--flags -O1]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

from _common import machine

CHILD = r"""
import json, sys, time
t0 = time.perf_counter()
import flexmanip as fm
from flexmanip import codegen
t_import = time.perf_counter() - t0
n, flags = int(sys.argv[1]), tuple(sys.argv[2].split())
t0 = time.perf_counter()
model = fm.FlexibleManipulator(fm.ManipulatorParams.paper(payload=True, n_elements=n), compile=False)
t_build = time.perf_counter() - t0
c = codegen.compile_model(model, flags=flags)
total = time.perf_counter() - t0
print(json.dumps({"import": t_import, "build": t_build, "compile": c.seconds, "total": total,
                  "from_cache": c.from_cache, "instructions": model.ode.n_instructions(),
                  "library_kb": c.library.stat().st_size / 1024}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-elements", type=int, default=2)
    ap.add_argument("--flags", default="-O1", help="compiler flags (default -O1)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="flexmanip_cache_") as cache:
        env = dict(os.environ, FLEXMANIP_CACHE_DIR=cache)
        env.pop("FLEXMANIP_NO_COMPILE", None)
        out = []
        for _ in range(2):
            p = subprocess.run([sys.executable, "-c", CHILD, str(args.n_elements), args.flags], env=env,
                               capture_output=True, text=True, check=True)
            out.append(json.loads(p.stdout.strip().splitlines()[-1]))
    print(f"paper arm with payload, {args.n_elements} elements/link, ode {out[0]['instructions']} instructions, "
          f"flags {args.flags}, library {out[0]['library_kb']:.0f} kB")
    print(machine())
    print(f"{'process':26s} {'import':>7s} {'build':>7s} {'compile/load':>12s} {'build+compile':>13s}")
    for name, o in zip(("1st (empty cache)", "2nd (from the cache)"), out):
        assert o["from_cache"] == (name.startswith("2nd"))
        print(f"{name:26s} {o['import']:7.2f} {o['build']:7.2f} {o['compile']:12.2f} {o['total']:13.2f}")
    print(f"targets: first < 5 s -> {out[0]['total']:.2f} s; from cache < 0.5 s -> {out[1]['total']:.2f} s; "
          f"cache speed-up {out[0]['total'] / out[1]['total']:.0f}x")


if __name__ == "__main__":
    main()
