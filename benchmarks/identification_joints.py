"""Which experiment identifies the joints' stiffness and damping: Fisher information of candidate records.

The paper arm (payload, horizontal) with 1 % damping on its ~460 Hz joint mode (joints' damping
0.2 N m s/rad).  For each candidate experiment, ocp.fisher_information gives the relative standard
errors a fit of that record would reach for joints[0].stiffness, joints[0].damping and links[0].EI:

* "sine 1 kHz": the issue's record, tau = (2, 1) sin 4 pi t at 1 kHz, encoders and tip gauges;
* "multisine 5 kHz": a multisine reaching past the joint mode (harmonics to 600 Hz), sampled at 5 kHz,
  integration step 2e-4 s, encoders, hub angles and tip gauges.

    python benchmarks/identification_joints.py [--duration 0.2]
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
from _common import machine, write_results  # noqa: E402

EST = ["joints[0].stiffness", "joints[0].damping", "links[0].EI"]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--duration", type=float, default=0.2)
    T = ap.parse_args().duration
    print(machine())
    p = dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=0.0).with_joints(damping=0.2)
    noise = {"theta1": 1e-5, "theta2": 1e-5, "tip_deflection_1": 1e-6, "tip_deflection_2": 1e-6}
    rows = []
    t = np.arange(0.0, T + 5e-4, 1e-3)
    u = np.column_stack([2 * np.sin(4 * np.pi * t), np.sin(4 * np.pi * t)])
    start = time.perf_counter()
    f = ocp.fisher_information(p, t, u, EST, noise=noise)
    rows.append({"experiment": "sine 1 kHz", "duration_s": T, "seconds": time.perf_counter() - start,
                 **{f"rel_se {e}": f.relative_standard_errors[e] for e in EST},
                 "condition": f.condition_number})
    t5, u5 = ocp.multisine(T, [2.0, 1.0], sample_rate=5000.0,
                           frequencies=np.arange(1, int(600 * T) + 1) / T)
    noise5 = dict(noise, hub_angle_1=1e-5, hub_angle_2=1e-5)
    start = time.perf_counter()
    f5 = ocp.fisher_information(p, t5, u5, EST, noise=noise5, max_step=2e-4)
    rows.append({"experiment": "multisine 5 kHz", "duration_s": T, "seconds": time.perf_counter() - start,
                 **{f"rel_se {e}": f5.relative_standard_errors[e] for e in EST},
                 "condition": f5.condition_number})
    for r in rows:
        print(", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in r.items()))
    print(write_results("identification_joints", rows, note="python benchmarks/identification_joints.py\n"
                        "rel_se: relative standard error a fit of the record would reach (Fisher information)"))


if __name__ == "__main__":
    main()
