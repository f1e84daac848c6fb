"""Parameter sweeps: parameter paths, physics of the swept cases, failures, pool, Dask, CSV.

The swept quantities are checked against beam theory (static tip sag of a
cantilever under its own weight and a tip mass) and against linearity (tip
deflection proportional to a small torque amplitude), not against the code.
"""

from __future__ import annotations

import csv
import dataclasses
import math

import numpy as np
import pytest

import flexmanip as fm
from flexmanip.sweep import apply_changes

L, RHO, G = 0.5, 1.4, 9.81


def _one_link(EI=2000.0, n_elements=2):
    link = fm.LinkParams(length=L, mass_per_length=RHO, EI=EI, n_elements=n_elements)
    return fm.ManipulatorParams.uniform(1, link, fm.JointParams(), fm.Payload(mass=0.1), gravity=G)


def static_sag(case):
    """Evaluate: tip sag of the horizontal arm held at theta = 0 (static equilibrium)."""
    model = fm.FlexibleManipulator(case.params, compile=False)
    eq = fm.static_equilibrium(model, theta=[0.0])
    return {"sag": -float(model.tip_deflection(eq.x)[0]), "iterations": int(eq.iterations)}


def _sag_theory(p):
    EI, m = p.links[0].EI, p.payload.mass
    return RHO * G * L**4 / (8 * EI) + m * G * L**3 / (3 * EI)


def scaled_torque(case):
    return fm.Constant([case["amplitude"]])


def test_parameter_paths():
    p = fm.ManipulatorParams.paper(payload=True)
    q = apply_changes(p, {"payload.mass": 0.2, "joints.stiffness": 1e4, "links[1].EI": 100.0,
                          "gravity": 0.0, "amplitude": 3.0})
    assert q.payload.mass == 0.2 and q.payload.inertia == p.payload.inertia
    assert [j.stiffness for j in q.joints] == [1e4, 1e4]
    assert [l.EI for l in q.links] == [p.links[0].EI, 100.0]
    assert q.gravity == 0.0
    with pytest.raises(ValueError, match="links\\[2\\].EI.*out of range"):
        apply_changes(p, {"links[2].EI": 1.0})
    with pytest.raises(ValueError, match="payload.weight.*unknown parameter"):
        apply_changes(p, {"payload.weight": 1.0})
    with pytest.raises(ValueError, match="exactly one of grid"):
        fm.sweep(p)
    with pytest.raises(ValueError, match="unknown parameter"):
        fm.sweep(p, {"joints.spring": [1.0]}, n_workers=1, progress=False)


def _check_sag_table(table, base):
    assert len(table) == 6
    ok = [r for r in table if r["status"] == "ok"]
    bad = table.failed
    assert len(ok) == 4 and len(bad) == 2
    for r in bad:
        assert r["payload.mass"] < 0 and "mass" in r["message"] and "ValueError" in r["message"]
    for r in ok:
        p = apply_changes(base, {"payload.mass": r["payload.mass"], "links.EI": r["links.EI"]})
        # Hermite cubic elements are nodally exact for a uniform load and a tip load
        assert r["sag"] == pytest.approx(_sag_theory(p), rel=1e-9)
    sag = table["sag"]
    assert np.isnan(sag[[r["case"] for r in bad]]).all()


GRID = {"payload.mass": [0.0, 0.3, -1.0], "links.EI": [500.0, 2000.0]}


def test_sweep_in_process_records_failures(tmp_path):
    base = _one_link()
    table = fm.sweep(base, GRID, evaluate=static_sag, n_workers=1, progress=False)
    _check_sag_table(table, base)
    assert list(table["case"]) == list(range(6))
    path = table.to_csv(tmp_path / "sweep.csv")
    with path.open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 6 and {"case", "payload.mass", "links.EI", "status", "message", "sag"} <= set(rows[0])
    assert sum(r["status"] == "error" for r in rows) == 2


def test_sweep_on_a_process_pool(capsys):
    base = _one_link()
    table = fm.sweep(base, GRID, evaluate=static_sag, n_workers=2, progress=True)
    _check_sag_table(table, base)
    err = capsys.readouterr().err
    assert "6/6" in err or "sweep" in err          # tqdm or the stderr counter reported progress


def test_default_simulation_is_linear_in_a_small_torque():
    # free variable "amplitude" scales the torque; gravity off, from rest: small motion is linear
    base = dataclasses.replace(_one_link(EI=200.0), gravity=0.0)
    table = fm.sweep(base, {"amplitude": [1e-4, 2e-4, math.nan]}, torque=scaled_torque,
                     t=np.linspace(0.0, 0.05, 26), x0="rest", simulate_kwargs={"rtol": 1e-8, "atol": 1e-12},
                     n_workers=1, progress=False)
    a, b, c = table.rows
    assert a["status"] == b["status"] == "ok" and a["success"] and b["success"]
    assert a["max_tip_deflection_1"] > 1e-9
    assert b["max_tip_deflection_1"] / a["max_tip_deflection_1"] == pytest.approx(2.0, rel=1e-4)
    assert b["theta1_final"] / a["theta1_final"] == pytest.approx(2.0, rel=1e-4)
    # a NaN amplitude is rejected by the profile: recorded with its message, the sweep went on
    assert c["status"] == "error" and "must be finite" in c["message"] and math.isnan(c["amplitude"])


def test_sweep_on_a_local_dask_cluster():
    distributed = pytest.importorskip("distributed")
    base = _one_link()
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        table = fm.sweep(base, GRID, evaluate=static_sag, client=client, progress=False)
    _check_sag_table(table, base)


def test_plot_draws_each_metric_against_the_swept_key():
    plt = pytest.importorskip("matplotlib.pyplot")
    base = _one_link()
    table = fm.sweep(base, GRID, evaluate=static_sag, n_workers=1, progress=False)
    try:
        ax = table.plot("sag", x="links.EI")
        assert ax.get_xlabel() == "links.EI" and ax.get_ylabel() == "sag"
        # one line per value of the other key; the failed cases (negative mass) are left out
        lines = {ln.get_label(): ln for ln in ax.lines}
        assert set(lines) == {"payload.mass = 0", "payload.mass = 0.3", "payload.mass = -1"}
        assert lines["payload.mass = -1"].get_xdata().size == 0
        line = lines["payload.mass = 0.3"]
        np.testing.assert_array_equal(line.get_xdata(), [500.0, 2000.0])
        for EI, sag in zip(line.get_xdata(), line.get_ydata()):    # the plotted values are beam theory's
            p = apply_changes(base, {"payload.mass": 0.3, "links.EI": EI})
            assert sag == pytest.approx(_sag_theory(p), rel=1e-9)
        fig, axes = plt.subplots(2)
        drawn = table.plot(["sag", "iterations"], ax=axes)
        assert list(drawn) == list(axes) and axes[1].get_ylabel() == "iterations"
        assert table.plot(fig=plt.figure()).get_ylabel() == "sag"   # default: the first numeric metric
        with pytest.raises(ValueError, match="y"):
            table.plot("message")
        with pytest.raises(ValueError, match="x"):
            table.plot("sag", x="gravity")
    finally:
        plt.close("all")
