"""Plots respect the user's matplotlib settings (constrained layout), take and return ax / fig, and read
well: units on every axis, one unit per quantity in a figure, no empty panels, titles inside the figure."""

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
    assert pl.plot_overview(res, title="x", fig=fig) is fig          # the model is res.get_model()
    assert len(fig.axes) == 8
    own = pl.plot_overview(res, model=model)
    assert isinstance(own.get_layout_engine(), ConstrainedLayoutEngine)
    with pytest.warns(FutureWarning, match="plot_overview\\(res\\)"):
        old = pl.plot_overview(model, res)                             # the former call still works
    assert len(old.axes) == 8
    with pytest.raises(TypeError, match="fig"):
        pl.plot_overview(res, fig="figure")
    with pytest.raises(TypeError, match="res"):
        pl.plot_overview(model)


def test_mode_shapes_take_axes_and_return_the_figure(paper_run):
    model, _ = paper_run
    modal = fm.modal_analysis(model, lock_motors=True)
    fig, axs = plt.subplots(1, 2)
    assert fm.plot_mode_shapes(modal, 2, ax=axs) is fig
    assert all(a.lines for a in axs)
    with pytest.warns(FutureWarning, match="ax="):
        assert fm.plot_mode_shapes(modal, 2, axes=axs) is fig
    own = modal.plot(2)
    assert isinstance(own[0].figure.get_layout_engine(), ConstrainedLayoutEngine)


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


# --------------------------------------------------------------------------
# what a reader sees
# --------------------------------------------------------------------------
UNIT = re.compile(r"\[([^\]]+)\]")


def _label_units(fig) -> dict[str, str]:
    """y-label quantity (the label without its unit) -> unit, for every axes of a figure."""
    out = {}
    for ax in fig.axes:
        label = ax.get_ylabel()
        if label:
            m = UNIT.search(label)
            assert m, f"y label without a unit: {label!r}"
            out[label[:m.start()].strip()] = m.group(1)
    return out


def _inside(fig) -> None:
    """Every title and axis label of the figure lies inside the figure after drawing."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    box = fig.bbox
    texts = [ax.title for ax in fig.axes] + [ax.xaxis.label for ax in fig.axes] + [ax.yaxis.label for ax in fig.axes]
    if fig._suptitle is not None:
        texts.append(fig._suptitle)
    for text in texts:
        if text.get_text() and text.get_visible():
            e = text.get_window_extent(renderer)
            assert box.x0 - 1 <= e.x0 and e.x1 <= box.x1 + 1 and box.y0 - 1 <= e.y0 and e.y1 <= box.y1 + 1, \
                f"{text.get_text()!r} is cut off: {e} outside {box}"


def _dense_run():
    """A synthetic run whose joint torsion carries a 460 Hz vibration over 1 Hz motion (2 s, 0.5 ms)."""
    model = fm.FlexibleManipulator(fm.ManipulatorParams.paper(payload=False))
    t = np.linspace(0.0, 2.0, 4001)
    x = np.zeros((t.size, model.nx))
    k = model.state_names.index("psi1")
    x[:, k] = 3e-5 * np.sin(2 * np.pi * t) + 2e-6 * np.sin(2 * np.pi * 460.0 * t)
    x[:, model.state_names.index("psi1_dot")] = (6e-5 * np.pi * np.cos(2 * np.pi * t)
                                                 + 2e-6 * 920 * np.pi * np.cos(2 * np.pi * 460.0 * t))
    return fm.SimulationResult(t=t, x=x, u=np.zeros((t.size, 2)), state_names=list(model.state_names),
                               params=model.params, model=model)


def test_torsion_units_ticks_envelope_and_inset():
    res = _dense_run()
    a0, a1 = pl.plot_torsion(res, 1)
    fig = a0.figure
    units = _label_units(fig)
    assert units == {"$\\psi_1$": "mrad", "$\\dot\\psi_1$": "mrad/s"}       # one unit for the joint torsion
    fig.canvas.draw()
    for ax in (a0, a1):                                                 # both panels carry time tick labels
        assert any(t.get_visible() and t.get_text() for t in ax.get_xticklabels())
    # the 460 Hz velocity trace is drawn as an envelope (a band) with an inset of the raw samples
    assert a1.collections and a1.child_axes
    inset = a1.child_axes[0]
    assert "460 Hz" in inset.get_title()
    band = a1.collections[0].get_paths()[0].vertices[:, 1]
    v = 1e3 * res["psi1_dot"]
    assert band.max() >= 0.95 * v.max() and band.min() <= 0.95 * v.min()   # the envelope holds the trace
    (raw,) = inset.lines
    y = np.asarray(raw.get_ydata())
    k0 = int(np.argmin(np.abs(v - y[0]) + 1e9 * (np.arange(v.size) > v.size - y.size)))
    np.testing.assert_allclose(v[k0:k0 + y.size], y)                    # the raw samples, unfiltered
    assert 8 <= y.size < v.size / 20                                     # a zoom, not the whole trace
    _inside(fig)


def test_slow_traces_stay_lines(paper_run):
    _, res = paper_run
    fig, ax = plt.subplots()
    assert pl.plot_band(ax, res.t, res.t ** 2) is None
    assert len(ax.lines) == 1 and not ax.collections and not ax.child_axes


def test_overview_of_rigid_joints_has_no_empty_panel(paper_run):
    p = fm.ManipulatorParams.paper(payload=True).with_joints(stiffness=float("inf"))
    model = fm.FlexibleManipulator(p)
    res = fm.simulate(model, np.linspace(0.0, 0.05, 26), fm.Sine([2.0, 1.0], 2.0),
                      x0=fm.equilibrium_state(model, [-np.pi / 2, 0.0]))
    fig = pl.plot_overview(res)
    assert len(fig.axes) == 6
    for ax in fig.axes:
        assert ax.lines or ax.collections, f"empty panel {ax.get_title()!r}"
        assert "rigid" not in " ".join(t.get_text() for t in ax.texts)
    _inside(fig)


def test_overview_units_are_one_per_quantity_and_titles_fit(paper_run):
    _, res = paper_run
    fig = pl.plot_overview(res, title="a long figure title with $\\tau_1 = 2\\,\\tau_2$ in mathtext")
    units = _label_units(fig)
    assert units["torque"] == "N m" and units["tip deflection"] == "mm"
    assert units["$\\psi_1$"] == "mrad" and units["$\\dot\\psi_1$"] == "mrad/s"
    assert units["angle"].startswith("deg") and units["angular velocity"] == "deg/s"
    for ax in fig.axes:
        assert UNIT.search(ax.get_xlabel()) or not ax.get_xlabel(), ax.get_xlabel()
    _inside(fig)


def test_save_panels_cuts_each_panel_out_of_one_drawing(paper_run, tmp_path):
    from matplotlib.image import imread

    _, res = paper_run
    fig = pl.plot_overview(res)
    grid = fig.axes
    files = pl.save_panels(fig, tmp_path / "overview.png",
                           {tmp_path / "torques.png": grid[:1], tmp_path / "torsion.png": grid[4:6]}, dpi=80)
    assert [f.name for f in files] == ["overview.png", "torques.png", "torsion.png"]
    whole, torques, torsion = (imread(f) for f in files)
    assert whole.shape[1] == 80 * 12 and whole.shape[0] == round(80 * fig.get_size_inches()[1])
    # a panel of the left column: about half the width and a row of the height; the torsion pair spans both
    assert 0.35 < torques.shape[1] / whole.shape[1] < 0.6 and 0.15 < torques.shape[0] / whole.shape[0] < 0.35
    assert torsion.shape[1] > 0.9 * whole.shape[1] and torsion.shape[0] < 0.35 * whole.shape[0]
    assert not plt.fignum_exists(fig.number)
    with pytest.raises(TypeError, match="panels"):
        pl.save_panels(plt.figure(), tmp_path / "x.png", {tmp_path / "y.png": "ax"})


def test_save_panels_lays_out_a_figure_without_layout_engine(paper_run, tmp_path):
    """The one-pass grid layout: every label and title inside the figure, no two panels overlapping."""
    from matplotlib.figure import Figure

    _, res = paper_run
    fig = pl.plot_overview(res, title="overview with a $\\tau_1$ title", fig=Figure(figsize=(12, 13.8)))
    assert fig.get_layout_engine() is None
    files = pl.save_panels(fig, tmp_path / "o.png", {tmp_path / "p.png": fig.axes[:1]}, dpi=60)
    assert all(f.stat().st_size > 1000 for f in files)
    _inside(fig)
    renderer = fig.canvas.get_renderer()
    boxes = [ax.get_tightbbox(renderer) for ax in fig.axes]
    for i, a in enumerate(boxes):
        for b in boxes[i + 1:]:
            overlap = min(a.x1, b.x1) - max(a.x0, b.x0), min(a.y1, b.y1) - max(a.y0, b.y0)
            assert min(overlap) <= 1.0, f"panels overlap: {a} and {b}"
    title = fig._suptitle.get_window_extent(renderer)
    assert all(title.y0 >= b.y1 - 1 for b in boxes)                     # the suptitle above every panel
