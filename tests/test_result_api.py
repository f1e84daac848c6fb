"""Every public result type looks alike: ``.to_pandas()`` and ``.plot(..., ax=None, fig=None)``.

The types are found from ``flexmanip.__all__`` and ``ocp.__all__`` (classes whose names end in Result,
Solution, Run, Table, Residual or ResidualVibration), so a new result type is checked without editing
this file; each is exercised on a small real result of the one-link arm (tests/conftest.py).
"""

from __future__ import annotations

import dataclasses
import inspect
import re

import numpy as np
import pytest

import flexmanip as fm
import ocp

pd = pytest.importorskip("pandas")
plt = pytest.importorskip("matplotlib.pyplot")
from matplotlib.axes import Axes  # noqa: E402

_RESULT_NAME = re.compile(r"(Result|Solution|Run|Table|Residual|ResidualVibration)$")
START, GOAL = [0.0], [1.0]                     # the conftest move: 0 -> 1 rad in 0.5 s, |tau| <= 20 N m


def _result_types() -> dict[str, type]:
    found = {}
    for mod in (fm, ocp):
        for name in mod.__all__:
            obj = getattr(mod, name)
            if inspect.isclass(obj) and _RESULT_NAME.search(name):
                found[f"{mod.__name__}.{name}"] = obj
    return found


TYPES = _result_types()


@pytest.fixture(scope="module")
def mpc(one_link_arm, one_link_move):
    return ocp.MPC(one_link_arm, one_link_move, start=START, goal=GOAL, torque_limit=20.0)


def _make(name, request):
    """A small real instance of the result type ``name``."""
    arm = request.getfixturevalue("one_link_arm")
    if name == "flexmanip.SimulationResult":
        return fm.simulate(arm, np.linspace(0.0, 0.05, 11), fm.Sine([0.5], 5.0))
    if name == "flexmanip.EquilibriumResult":
        return fm.static_equilibrium(arm, [0.3])
    if name == "flexmanip.ModalResult":
        return fm.modal_analysis(arm)
    if name == "flexmanip.SweepTable":
        return fm.sweep(arm.params, {"payload.mass": [0.0, 0.5]}, torque=fm.Sine([0.5], 5.0),
                        t=np.linspace(0.0, 0.02, 5), x0="rest", n_workers=1, progress=False)
    if name == "ocp.IdentificationResult":
        record = fm.simulate(arm, np.linspace(0.0, 0.05, 51), fm.Sine([0.5], 5.0))
        return ocp.identify(arm.params, record, ["payload.mass"])
    move = request.getfixturevalue("one_link_move")
    if name == "ocp.OCPSolution":
        return move
    if name == "ocp.ResidualVibration":
        return ocp.residual_vibration(arm, move.profile, move.duration, settle=0.2, goal=GOAL)
    if name in ("ocp.ServoResidual", "ocp.ClosedLoopResidual"):      # one type under three names
        kp, kd = ocp.servo_gains(arm, 5.0)
        return ocp.servo(arm, move, kp, kd, start=START, goal=GOAL).residual(arm, settle=0.1)
    if name == "ocp.MPCRun":
        return request.getfixturevalue("mpc").simulate(arm, settle=0.05)
    if name == "ocp.MPCResidual":
        return request.getfixturevalue("mpc").residual(arm, settle=0.05)
    return None


def test_the_result_types_are_found():
    # the discovery itself: the known result types of both packages are among those checked below
    for name in ("flexmanip.SimulationResult", "flexmanip.ModalResult", "flexmanip.SweepTable",
                 "ocp.OCPSolution", "ocp.ResidualVibration", "ocp.MPCRun"):
        assert name in TYPES, sorted(TYPES)


@pytest.mark.parametrize("name", sorted(TYPES))
def test_methods_and_keywords(name):
    cls = TYPES[name]
    missing = [m for m in ("to_pandas", "plot") if not callable(getattr(cls, m, None))]
    assert not missing, f"{name} lacks {', '.join(missing)}"
    params = inspect.signature(cls.plot).parameters
    for kw in ("ax", "fig"):
        assert kw in params and params[kw].default is None, f"{name}.plot has no {kw}=None keyword"
        assert params[kw].kind in (inspect.Parameter.KEYWORD_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)


@pytest.mark.parametrize("name", sorted(TYPES))
def test_on_a_real_result(name, request):
    cls = TYPES[name]
    if not (callable(getattr(cls, "to_pandas", None)) and callable(getattr(cls, "plot", None))):
        pytest.fail(f"{name} lacks to_pandas/plot (see test_methods_and_keywords)")
    result = _make(name, request)
    assert result is not None, f"no small real {name} is made in tests/test_result_api.py: add it to _make"
    assert isinstance(result, cls)

    df = result.to_pandas()
    assert isinstance(df, pd.DataFrame) and len(df) > 0 and len(df.columns) > 0
    assert np.isfinite(df.select_dtypes("number").to_numpy(dtype=float)).any()

    try:
        drawn = np.atleast_1d(result.plot())                        # a new figure
        assert drawn.size >= 1 and all(isinstance(a, Axes) for a in drawn)
        assert all(a.has_data() for a in drawn), "every panel draws something"
        n = drawn.size

        fig = plt.figure()
        into_fig = np.atleast_1d(result.plot(fig=fig))              # new Axes in the given figure
        assert into_fig.size == n and all(a.figure is fig for a in into_fig)

        fig2, given = plt.subplots(n, squeeze=False)
        given = given.ravel()
        into_ax = np.atleast_1d(result.plot(ax=given if n > 1 else given[0]))
        assert list(into_ax) == list(given), "plot(ax=...) draws into and returns the given Axes"
        assert all(a.has_data() for a in given)

        with pytest.raises(ValueError, match="ax"):
            result.plot(ax=given if n > 1 else given[0], fig=fig)
        if n > 1:
            with pytest.raises(ValueError, match="ax"):
                result.plot(ax=given[:-1])
    finally:
        plt.close("all")


def test_ocp_solution_plot_draws_the_limits_and_the_full_model(one_link_arm, one_link_move):
    sol = one_link_move
    try:
        axes = sol.plot(torque_limit=20.0)
        assert [a.get_ylabel() for a in axes] == ["torque [N m]", "shaft angle [deg]", "tip deflection [mm]"]
        limits = sorted({y for ln in axes[0].lines if ln.get_linestyle() == "--" for y in ln.get_ydata()})
        assert limits == [-20.0, 20.0]
        peak = max(np.abs(ln.get_ydata()).max() for ln in axes[0].lines if ln.get_linestyle() == "-")
        assert peak == pytest.approx(np.abs(sol.profile.sample(np.linspace(0, sol.duration, 2001))).max(), rel=1e-3)
        (angle,) = axes[1].lines
        np.testing.assert_allclose(angle.get_ydata(), np.degrees(sol.x[:, one_link_arm.index("theta1")]))
        assert angle.get_ydata()[-1] == pytest.approx(np.degrees(1.0), abs=1e-4)     # the goal, 1 rad
        (tip,) = axes[2].lines
        df = sol.to_pandas()
        np.testing.assert_allclose(tip.get_ydata(), 1e3 * df["tip_deflection_1"].to_numpy())
        assert list(df.columns[:2]) == ["tau1", "dtau1"] and df.index.name == "t"
        np.testing.assert_array_equal(df["theta1"].to_numpy(), sol.x[:, one_link_arm.index("theta1")])
        assert sol.plot("torque").get_ylabel() == "torque [N m]"                      # no limit: none drawn
        with pytest.raises(ValueError, match="torque_limit"):
            sol.plot(torque_limit=[-1.0])
        bare = dataclasses.replace(sol, x=None, check=None)
        assert sol.plot("torque", ax=plt.figure().subplots()).lines
        with pytest.raises(ValueError, match="full model"):
            bare.plot()
        assert "theta1" not in bare.to_pandas().columns
    finally:
        plt.close("all")
