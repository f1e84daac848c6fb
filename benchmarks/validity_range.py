"""Where the model's tip deflection drifts 1 % from a geometrically exact beam (flexmanip.validity).

A one-link cantilever (rigid joint, horizontal, shaft held) is loaded by gravity on a tip payload
(a tip load P) or on its own mass (a distributed load q); its static deflection
(:func:`flexmanip.static_equilibrium`) is compared with the inextensible elastica
(:func:`flexmanip.validity.elastica`).  Printed and written to docs/benchmarks/validity_range.csv:
the relative tip-deflection error against the load, and the load, tip deflection / L and tip slope
at which the error crosses 1 %, for 2 and 8 elements and for two stiffnesses (EI and EI / 10).

    python benchmarks/validity_range.py
"""

from __future__ import annotations

import warnings

import numpy as np
from scipy.optimize import brentq

import flexmanip as fm
from flexmanip.validity import TIP_SLOPE_LIMIT, ValidityWarning, elastica

try:
    from _common import write_results
except ImportError:  # run from the repository root
    from benchmarks._common import write_results

G = 9.81


def static_tip(kind: str, load: float, n_elements: int, EI: float, L: float = 0.5):
    """(model tip deflection, model tip slope, elastica tip deflection) under a tip or distributed load."""
    P, q = (load, 0.0) if kind == "tip" else (0.0, load)
    link = fm.LinkParams(length=L, mass_per_length=max(q / G, 1e-9), EI=EI, n_elements=n_elements)
    p = fm.ManipulatorParams.uniform(1, link, fm.JointParams(), fm.Payload(mass=P / G), gravity=G)
    m = fm.FlexibleManipulator(p, compile=False)
    eq = fm.static_equilibrium(m, [0.0])
    w = -float(m.tip_deflection(eq.x)[0])
    s = -float(eq.x[m.coordinate_names.index(f"s1_{n_elements}")])
    y, _, _ = elastica(L, EI, P, q)
    return w, s, y


def main() -> None:
    rows = []
    warnings.simplefilter("ignore", ValidityWarning)
    for EI in (270.0, 27.0):
        for kind in ("tip", "distributed"):
            for ne in (2, 8):
                L = 0.5
                scale = EI / L**2 if kind == "tip" else EI / L**3      # P L^2 / EI, q L^3 / EI
                err = lambda a: (lambda w, s, y: (w - y) / y)(*static_tip(kind, a * scale, ne, EI))
                a1 = brentq(lambda a: err(a) - 0.01, 0.05, 3.0, xtol=1e-7)
                w, s, y = static_tip(kind, a1 * scale, ne, EI)
                rows.append({"EI": EI, "load": kind, "n_elements": ne, "load_at_1pc": a1 * scale,
                             "nondim_load_at_1pc": a1, "tip_ratio_at_1pc": w / L, "tip_slope_at_1pc": s,
                             "error_at_limit_slope": None})
                # the error where the model's tip slope equals the documented limit
                a_lim = brentq(lambda a: static_tip(kind, a * scale, ne, EI)[1] - TIP_SLOPE_LIMIT, 0.01, 3.0,
                               xtol=1e-9)
                wl, _, yl = static_tip(kind, a_lim * scale, ne, EI)
                rows[-1]["error_at_limit_slope"] = (wl - yl) / yl
                print(f"EI={EI:g} {kind:11s} n={ne}: 1 % at load {a1 * scale:.4g} (nondim {a1:.4f}), "
                      f"tip/L {w / L:.4f}, tip slope {s:.4f} rad; error at the limit slope "
                      f"{TIP_SLOPE_LIMIT} rad: {100 * rows[-1]['error_at_limit_slope']:.3f} %")
    path = write_results("validity_range", rows, note=(
        "Static cantilever (L = 0.5 m) vs the inextensible elastica: where the model's tip deflection error "
        f"crosses 1 %, and the error at the limit tip slope {TIP_SLOPE_LIMIT} rad "
        "(flexmanip.validity.TIP_SLOPE_LIMIT). Rerun: python benchmarks/validity_range.py"))
    print("written", path)


if __name__ == "__main__":
    main()
