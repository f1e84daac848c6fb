"""Tabular results: SimulationResult.to_pandas() and SweepTable.to_pandas()."""

import builtins
import dataclasses

import numpy as np
import pytest

import flexmanip as fm
from flexmanip.sweep import SweepTable

pd = pytest.importorskip("pandas")


@pytest.fixture(scope="module")
def short_run(one_link_arm):
    t = np.linspace(0.0, 0.05, 11)
    return fm.simulate(one_link_arm, t, fm.Sine(amplitude=[0.5], frequency=5.0), rtol=1e-8, atol=1e-10)


def test_simulation_dataframe_columns_and_index(short_run, one_link_arm):
    df = short_run.to_pandas()
    assert df.index.name == "t"
    np.testing.assert_array_equal(df.index.to_numpy(), short_run.t)
    names = list(one_link_arm.state_names)
    assert list(df.columns[:len(names)]) == names
    assert list(df.columns[len(names):]) == ["tau1", "tip_deflection_1", "end_effector_x", "end_effector_y",
                                             "energy"]
    np.testing.assert_array_equal(df["theta1"].to_numpy(), short_run["theta1"])
    np.testing.assert_array_equal(df["w1_2_dot"].to_numpy(), short_run["w1_2_dot"])
    np.testing.assert_array_equal(df["tau1"].to_numpy(), short_run.u[:, 0])
    np.testing.assert_allclose(df["tip_deflection_1"].to_numpy(), short_run.tip_deflection[:, 0])
    np.testing.assert_allclose(df[["end_effector_x", "end_effector_y"]].to_numpy(), short_run.end_effector)
    assert df["tip_deflection_1"].abs().max() > 0      # the sine move bends the link


def test_simulation_dataframe_without_derived_or_model(short_run):
    df = short_run.to_pandas(derived=False)
    assert list(df.columns) == list(short_run.state_names) + ["tau1"]
    bare = fm.SimulationResult(short_run.t, short_run.x, short_run.u, short_run.state_names)
    assert list(bare.to_pandas().columns) == list(short_run.state_names) + ["tau1"]
    with pytest.raises(TypeError, match="derived"):
        short_run.to_pandas(derived="yes")


def _table():
    rows = [{"case": 1, "payload.mass": 0.5, "status": "ok", "message": "", "wall_time": 0.2, "peak": 2e-3},
            {"case": 0, "payload.mass": 0.0, "status": "ok", "message": "", "wall_time": 0.1, "peak": 1e-3}]
    return SweepTable(rows, ["payload.mass"])


def test_sweep_dataframe_one_row_per_case():
    df = _table().to_pandas()
    assert df.index.name == "case" and list(df.index) == [0, 1]
    assert list(df.columns) == ["payload.mass", "status", "message", "wall_time", "peak"]
    assert df.loc[1, "peak"] == 2e-3 and df.loc[0, "payload.mass"] == 0.0


def test_sweep_dataframe_from_a_real_sweep(one_link_arm):
    base = dataclasses.replace(one_link_arm.params, gravity=0.0)
    table = fm.sweep(base, {"payload.mass": [0.0, 0.5]}, torque=fm.Sine([0.5], 5.0),
                     t=np.linspace(0.0, 0.02, 5), x0="rest", n_workers=1, progress=False)
    df = table.to_pandas()
    assert len(df) == 2 and set(df["status"]) == {"ok"}
    assert {"payload.mass", "max_tip_deflection_1", "theta1_final"} <= set(df.columns)
    np.testing.assert_allclose(df["max_tip_deflection_1"].to_numpy(), table["max_tip_deflection_1"])


@pytest.mark.parametrize("call", ["result", "sweep"])
def test_missing_pandas_names_the_extra(monkeypatch, short_run, call):
    real_import = builtins.__import__

    def no_pandas(name, *args, **kwargs):
        if name == "pandas" or name.startswith("pandas."):
            raise ImportError("No module named 'pandas'")
        return real_import(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", no_pandas)
    obj = short_run if call == "result" else _table()
    with pytest.raises(ImportError, match=r"flexmanip\[pandas\]"):
        obj.to_pandas()
