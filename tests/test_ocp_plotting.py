"""ocp.plotting.compare_moves: every line labelled, one colour per move, the settle window on a log scale."""

import dataclasses
import math

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.colors import to_rgba

import flexmanip as fm
import ocp
from ocp.plotting import compare_moves, settle_deflection

START, GOAL, T, SETTLE = [0.0, 0.0], [math.pi / 2, math.pi / 4], 0.6, 0.2


@pytest.fixture(scope="module")
def evaluations():
    """Three moves of the paper arm (two joints): six torque lines."""
    p = dataclasses.replace(fm.ManipulatorParams.paper(payload=True), gravity=0.0)
    model = fm.FlexibleManipulator(p)
    moves = {"unshaped": ocp.unshaped_move(model, START, GOAL, T),
             "zvd": ocp.shaped_move(model, START, GOAL, T, shaper="zvd"),
             "zv": ocp.shaped_move(model, START, GOAL, T, shaper="zv")}
    return {name: ocp.residual_vibration(model, prof, T, settle=SETTLE, goal=GOAL, samples_per_second=1000)
            for name, prof in moves.items()}


@pytest.fixture(autouse=True)
def _close():
    yield
    plt.close("all")


def test_every_line_is_labelled_and_colours_follow_the_move(evaluations):
    fig = compare_moves(evaluations, goal=GOAL)
    ax_tau, ax_tip, ax_log = fig.axes
    labels = [line.get_label() for line in ax_tau.lines if not line.get_label().startswith("_")]
    assert len(labels) == 6 and len(set(labels)) == 6
    assert sorted(t.get_text() for t in ax_tau.get_legend().get_texts()) == sorted(labels)
    for k, name in enumerate(evaluations):
        tau = [line for line in ax_tau.lines if line.get_label().startswith(name + ",")]
        assert len(tau) == 2 and tau[0].get_linestyle() != tau[1].get_linestyle()
        colour = to_rgba(tau[0].get_color())
        assert to_rgba(tau[1].get_color()) == colour
        tip = [line for line in ax_tip.lines if line.get_label() == name]
        log = [line for line in ax_log.lines if line.get_label().startswith(name + ":")]
        assert len(tip) == len(log) == 1
        assert to_rgba(tip[0].get_color()) == colour == to_rgba(log[0].get_color())
    colours = {to_rgba(ax_tip.lines[k].get_color()) for k in range(len(ax_tip.lines))
               if not ax_tip.lines[k].get_label().startswith("_")}
    assert len(colours) == 3


def test_settle_panel_is_logarithmic_and_shows_the_reported_peaks(evaluations):
    fig = compare_moves(evaluations, goal=GOAL)
    ax_log = fig.axes[2]
    assert ax_log.get_yscale() == "log"
    for name, r in evaluations.items():
        (line,) = [ln for ln in ax_log.lines if ln.get_label().startswith(name + ":")]
        assert np.max(line.get_ydata()) == pytest.approx(r.peak_tip_deflection[-1], rel=1e-9)
    ratio = evaluations["zvd"].peak_tip_deflection[-1] / evaluations["unshaped"].peak_tip_deflection[-1]
    assert ratio < 0.5                                   # ZVD does suppress the first mode
    title = fig._suptitle.get_text()
    assert "relative to unshaped" in title and f"zvd {100 * ratio:.2g} %" in title
    legend = [t.get_text() for t in ax_log.get_legend().get_texts()]
    assert any(f"({100 * ratio:.2g} % of unshaped)" in t for t in legend)


def test_settle_deflection_matches_residual_vibration(evaluations):
    r = evaluations["unshaped"]
    t, w = settle_deflection(r, GOAL)
    assert t[0] == pytest.approx(0.0, abs=1e-12) and t[-1] == pytest.approx(SETTLE)
    assert w.max() == pytest.approx(r.peak_tip_deflection[-1], rel=1e-9)
    t1, w1 = settle_deflection(r, GOAL, link=1)
    assert w1.max() == pytest.approx(r.peak_tip_deflection[0], rel=1e-9)


def test_draws_into_a_given_figure_and_reference(evaluations):
    fig = plt.figure()
    assert compare_moves(evaluations, goal=GOAL, fig=fig, reference="zvd", title="mine") is fig
    assert len(fig.axes) == 3 and fig._suptitle.get_text() == "mine"
    legend = [t.get_text() for t in fig.axes[2].get_legend().get_texts()]
    assert any("% of zvd" in t for t in legend)


@pytest.mark.parametrize("kwargs, error, words", [
    ({"results": {}}, TypeError, "results"),
    ({"results": {"a": 1.0}}, TypeError, "results"),
    ({"reference": "nope"}, ValueError, "reference"),
    ({"link": 3}, ValueError, "link"),
    ({"floor": 0.0}, ValueError, "floor"),
    ({"fig": "figure"}, TypeError, "fig"),
    ({"envelope": -1.0}, ValueError, "envelope"),
])
def test_bad_input(evaluations, kwargs, error, words):
    kwargs = {"results": evaluations, **kwargs}
    results = kwargs.pop("results")
    with pytest.raises(error, match=words):
        compare_moves(results, **kwargs)


def test_envelope_bounds_the_raw_deflection(evaluations):
    fig = compare_moves(evaluations, goal=GOAL)
    ax_log = fig.axes[2]
    t, w = settle_deflection(evaluations["zvd"], GOAL)
    (env,) = [ln for ln in ax_log.lines if ln.get_label().startswith("zvd:")]
    assert np.all(env.get_ydata() >= np.maximum(w, 1e-12) * (1 - 1e-12))
    assert np.ptp(np.log10(env.get_ydata())) < np.ptp(np.log10(np.maximum(w, 1e-12)))   # smoother than raw
    raw = compare_moves(evaluations, goal=GOAL, envelope=0.0).axes[2]
    (line,) = [ln for ln in raw.lines if ln.get_label().startswith("zvd:")]
    np.testing.assert_allclose(line.get_ydata(), np.maximum(w, 1e-12))


def test_cli_optimize_draws_the_comparison(one_link_arm, tmp_path, monkeypatch):
    """``flexmanip optimize`` writes optimize.png with compare_moves: optimised, unshaped and zvd, labelled."""
    import ocp.plotting as op
    from flexmanip.cli import main

    drawn = []

    def spy(results, **kwargs):
        fig = compare_moves(results, **kwargs)
        drawn.append((list(results), kwargs, fig))
        return fig

    monkeypatch.setattr(op, "compare_moves", spy)
    toml = tmp_path / "arm.toml"
    one_link_arm.params.to_toml(str(toml))
    out = tmp_path / "out"
    rc = main(["optimize", "--toml", str(toml), "--goal", "57.29578deg", "--duration", "0.5", "--torque-limit",
               "20", "--settle", "0.1", "--method", "smooth", "--smooth-order", "4", "--no-refine",
               "--out", str(out)])
    assert rc in (0, 1)            # without refine the smooth move need not meet the tolerance
    assert (out / "optimize.png").stat().st_size > 0
    (names, kwargs, fig), = drawn
    assert names == ["optimised", "unshaped", "zvd"]
    assert kwargs["goal"] == pytest.approx([1.0], rel=1e-6)       # the deg suffix reached the optimiser
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert labels == ["optimised, $\\tau_1$", "unshaped, $\\tau_1$", "zvd, $\\tau_1$"]
    assert fig.axes[2].get_yscale() == "log"
