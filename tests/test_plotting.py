"""Plots respect the user's matplotlib settings: constrained layout, and they take and return ax / fig."""

import pathlib
import re

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.layout_engine import ConstrainedLayoutEngine

import flexmanip as fm
from flexmanip import plotting as pl

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def paper_run():
    model = fm.FlexibleManipulator(fm.ManipulatorParams.paper(payload=True))
    res = fm.simulate(model, np.linspace(0.0, 0.05, 26), fm.Sine([2.0, 1.0], 2.0),
                      x0=fm.equilibrium_state(model, [-np.pi / 2, 0.0]))
    assert res.success
    return model, res


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


def test_no_hard_coded_margins_left():
    offenders = []
    for path in sorted((ROOT / "flexmanip").glob("*.py")) + sorted((ROOT / "ocp").glob("*.py")):
        for n, line in enumerate(path.read_text().splitlines(), 1):
            if re.search(r"subplots_adjust|tight_layout\(|constrained_layout\s*=", line):
                offenders.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()}")
    assert not offenders, "hard-coded layout:\n" + "\n".join(offenders)


@pytest.mark.parametrize("fn", [pl.plot_torques, pl.plot_angles, pl.plot_velocities, pl.plot_tip_deflections])
def test_time_series_draw_into_the_given_ax(paper_run, fn):
    _, res = paper_run
    fig, (other, ax) = plt.subplots(1, 2)
    out = fn(res, ax=ax)
    assert out is ax
    assert len(ax.lines) >= 2 and not other.lines
    assert plt.get_fignums() == [fig.number]        # no stray figure


@pytest.mark.parametrize("fn", [pl.plot_torques, pl.plot_tip_deflections])
def test_new_figures_use_constrained_layout_and_rcparams(paper_run, fn):
    _, res = paper_run
    with matplotlib.rc_context({"lines.linewidth": 3.5, "axes.prop_cycle": matplotlib.cycler(color=["m", "c"])}):
        ax = fn(res)
    assert isinstance(ax.figure.get_layout_engine(), ConstrainedLayoutEngine)
    if fn is pl.plot_torques:       # draws with the user's line width and colours
        assert [line.get_linewidth() for line in ax.lines] == [3.5, 3.5]
        assert [line.get_color() for line in ax.lines] == ["m", "c"]


def test_torsion_and_configuration_take_axes(paper_run):
    model, res = paper_run
    fig, axs = plt.subplots(1, 3)
    out = pl.plot_torsion(res, 1, axes=(axs[0], axs[1]))
    assert tuple(out) == (axs[0], axs[1]) and axs[0].lines and axs[1].lines
    assert pl.plot_configuration(model, res, 3, ax=axs[2]) is axs[2]
    assert len(axs[2].lines) >= 3
    new = pl.plot_configuration(model, res, 3)
    assert isinstance(new.figure.get_layout_engine(), ConstrainedLayoutEngine)


def test_overview_draws_into_a_given_figure(paper_run):
    model, res = paper_run
    fig = plt.figure(figsize=(10, 10))
    assert pl.plot_overview(model, res, title="x", fig=fig) is fig
    assert len(fig.axes) == 8
    own = pl.plot_overview(model, res)
    assert isinstance(own.get_layout_engine(), ConstrainedLayoutEngine)
    with pytest.raises(TypeError, match="fig"):
        pl.plot_overview(model, res, fig="figure")


def test_mode_shapes_take_axes_and_return_the_figure(paper_run):
    model, _ = paper_run
    modal = fm.modal_analysis(model, lock_motors=True)
    fig, axs = plt.subplots(1, 2)
    assert fm.plot_mode_shapes(modal, 2, axes=axs) is fig
    assert all(a.lines for a in axs)
    own = modal.plot(2)
    assert isinstance(own.get_layout_engine(), ConstrainedLayoutEngine)


def test_animation_in_a_given_ax_keeps_the_figure(paper_run, tmp_path):
    model, res = paper_run
    fig, ax = plt.subplots()
    path = fm.animate(model, res, tmp_path / "arm.gif", max_frames=3, dpi=30, ax=ax)
    assert path.stat().st_size > 0
    assert plt.fignum_exists(fig.number) and ax.lines
    with pytest.raises(TypeError, match="ax"):
        fm.animate(model, res, tmp_path / "b.gif", max_frames=3, ax="axes")


def test_paper_findings_figures_take_and_return_fig(paper_run):
    from flexmanip import paper

    model, res = paper_run
    rigid = res          # the figure code needs two results of the same arm, not a physical difference
    fig = plt.figure()
    assert paper.plot_joint_flexibility(res, rigid, fig=fig) is fig and len(fig.axes) == 2
    assert fig.axes[0].get_yscale() == "log"
    own = paper.plot_payload_effect(res, res)
    assert isinstance(own.get_layout_engine(), ConstrainedLayoutEngine)
    assert len(own.axes) == 2 and all(len(a.lines) == 2 for a in own.axes)
    with pytest.raises(TypeError, match="fig"):
        paper.plot_payload_effect(res, res, fig=3)
