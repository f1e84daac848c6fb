"""ocp.plotting.compare_moves: every line labelled, one fixed colour per move, every link, the torque limits,
one unit per quantity, the settle window on a log scale."""

import dataclasses
import math

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.colors import to_rgba

import flexmanip as fm
import ocp
from ocp.plotting import MOVE_COLOURS, compare_moves, move_colour, settle_deflection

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
    ax_tau, ax_tip, *ax_logs = fig.axes
    assert len(ax_logs) == 2                                   # one settle panel per link
    labels = [line.get_label() for line in ax_tau.lines if not line.get_label().startswith("_")]
    assert len(labels) == 6 and len(set(labels)) == 6
    assert sorted(t.get_text() for t in ax_tau.get_legend().get_texts()) == sorted(labels)
    for name in evaluations:
        tau = [line for line in ax_tau.lines if line.get_label().startswith(name + ",")]
        assert len(tau) == 2 and tau[0].get_linestyle() != tau[1].get_linestyle()
        colour = to_rgba(tau[0].get_color())
        assert colour == to_rgba(move_colour(name)) == to_rgba(tau[1].get_color())
        tip = [line for line in ax_tip.lines if line.get_label().startswith(name + ", link")]
        assert len(tip) == 2                                   # every link's tip
        for ax_log in ax_logs:
            log = [line for line in ax_log.lines if line.get_label().startswith(name + ":")]
            assert len(log) == 1 and to_rgba(log[0].get_color()) == colour
        assert all(to_rgba(t.get_color()) == colour for t in tip)
    colours = {to_rgba(line.get_color()) for line in ax_tip.lines if not line.get_label().startswith("_")}
    assert len(colours) == 3


def test_a_move_keeps_its_colour_across_figures(evaluations):
    one = compare_moves(evaluations, goal=GOAL)
    reordered = {k: evaluations[k] for k in ("zv", "unshaped", "zvd")}
    two = compare_moves(reordered, goal=GOAL, reference="unshaped")
    for name in evaluations:
        c1 = {to_rgba(ln.get_color()) for ln in one.axes[1].lines if ln.get_label().startswith(name + ",")}
        c2 = {to_rgba(ln.get_color()) for ln in two.axes[1].lines if ln.get_label().startswith(name + ",")}
        assert c1 == c2 == {to_rgba(MOVE_COLOURS[name])}
    assert move_colour("ZVD") == move_colour("zvd") and move_colour("OCP") == move_colour("optimised")
    assert move_colour("my move") == move_colour("my move")      # unknown names: stable too


def test_units_limits_and_the_optimised_label(evaluations):
    ev = {"ocp": evaluations["zvd"], "unshaped": evaluations["unshaped"]}
    fig = compare_moves(ev, goal=GOAL, torque_limit=[40.0, 20.0])
    ax_tau, ax_tip, *ax_logs = fig.axes
    # one unit per quantity: the tip deflection in mm in every panel
    assert "[mm]" in ax_tip.get_ylabel() and all("[mm]" in a.get_ylabel() for a in ax_logs)
    assert ax_tau.get_ylabel() == "torque [N m]"
    # a line at each torque limit, +- and per joint
    levels = sorted(round(float(ln.get_ydata()[0]), 9) for ln in ax_tau.lines
                    if len(set(np.asarray(ln.get_ydata(), dtype=float))) == 1 and ln.get_xdata()[0] == 0
                    and np.allclose(ln.get_xdata(), [0, 1]))
    assert levels == [-40.0, -20.0, 20.0, 40.0]
    legend = [t.get_text() for t in ax_tau.get_legend().get_texts()]
    assert any("limit" in t and "40" in t for t in legend) and any("limit" in t and "20" in t for t in legend)
    assert any(t.startswith("optimised (OCP)") for t in legend) and not any(t.startswith("ocp") for t in legend)
    # every title inside the figure (the legends sit beside the axes)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for text in [ax.title for ax in fig.axes] + [fig._suptitle]:
        e = text.get_window_extent(renderer)
        assert fig.bbox.x0 - 1 <= e.x0 and e.x1 <= fig.bbox.x1 + 1 and e.y1 <= fig.bbox.y1 + 1, text.get_text()
    # no limit, no line
    none = compare_moves(ev, goal=GOAL, torque_limit=float("inf")).axes[0]
    assert not any("limit" in t.get_text() for t in none.get_legend().get_texts())


def test_settle_panel_is_logarithmic_and_shows_the_reported_peaks(evaluations):
    fig = compare_moves(evaluations, goal=GOAL)
    for j, ax_log in enumerate(fig.axes[2:]):
        assert ax_log.get_yscale() == "log"
        for name, r in evaluations.items():
            (line,) = [ln for ln in ax_log.lines if ln.get_label().startswith(name + ":")]
            assert np.max(line.get_ydata()) == pytest.approx(1e3 * r.peak_tip_deflection[j], rel=1e-9)
    ratio = evaluations["zvd"].peak_tip_deflection[-1] / evaluations["unshaped"].peak_tip_deflection[-1]
    assert ratio < 0.5                                   # ZVD does suppress the first mode
    title = fig._suptitle.get_text()
    assert "relative to unshaped" in title and f"zvd {100 * ratio:.2g} %" in title
    legend = [t.get_text() for t in fig.axes[3].get_legend().get_texts()]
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
    assert len(fig.axes) == 4 and fig._suptitle.get_text() == "mine"
    legend = [t.get_text() for t in fig.axes[3].get_legend().get_texts()]
    assert any("% of zvd" in t for t in legend)


@pytest.mark.parametrize("kwargs, error, words", [
    ({"results": {}}, TypeError, "results"),
    ({"results": {"a": 1.0}}, TypeError, "results"),
    ({"reference": "nope"}, ValueError, "reference"),
    ({"link": 3}, ValueError, "link"),
    ({"floor": 0.0}, ValueError, "floor"),
    ({"fig": "figure"}, TypeError, "fig"),
    ({"envelope": -1.0}, ValueError, "envelope"),
    ({"torque_limit": [1.0, 2.0, 3.0]}, ValueError, "torque_limit"),
    ({"torque_limit": -1.0}, ValueError, "torque_limit"),
])
def test_bad_input(evaluations, kwargs, error, words):
    kwargs = {"results": evaluations, **kwargs}
    results = kwargs.pop("results")
    with pytest.raises(error, match=words):
        compare_moves(results, **kwargs)


def test_envelope_bounds_the_raw_deflection(evaluations):
    fig = compare_moves(evaluations, goal=GOAL)
    ax_log = fig.axes[3]                                  # the last link
    t, w = settle_deflection(evaluations["zvd"], GOAL)
    w_mm = 1e3 * np.maximum(w, 1e-12)
    (env,) = [ln for ln in ax_log.lines if ln.get_label().startswith("zvd:")]
    assert np.all(env.get_ydata() >= w_mm * (1 - 1e-12))
    assert np.ptp(np.log10(env.get_ydata())) < np.ptp(np.log10(w_mm))   # smoother than raw
    raw = compare_moves(evaluations, goal=GOAL, envelope=0.0).axes[3]
    (line,) = [ln for ln in raw.lines if ln.get_label().startswith("zvd:")]
    np.testing.assert_allclose(line.get_ydata(), w_mm)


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
    assert labels == ["optimised, $\\tau_1$", "unshaped, $\\tau_1$", "zvd, $\\tau_1$",
                      "limit $|\\tau_1|$ = 20 N m"]
    assert fig.axes[2].get_yscale() == "log"
