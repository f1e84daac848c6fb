"""Plots of simulation results (matplotlib).

Every ``plot_*`` function draws one quantity of a
:class:`~flexmanip.SimulationResult` into the given ``ax`` (or a new figure)
and returns the axes, so figures can be composed freely;
:func:`plot_overview` draws the paper's whole figure set into one figure (a
new one, or the ``fig`` given).  New figures use matplotlib's constrained
layout and otherwise the user's rcParams (style, sizes, colours).
Angles are plotted in degrees, deflections in millimetres, torques in N m,
joint torsion in mrad (and mrad/s); a trace that oscillates hundreds of
times across its axes is drawn as an envelope with a zoomed inset
(:func:`plot_band`).  :func:`save_panels` writes a figure and crops of its
panels from one drawing, which is how ``flexmanip paper`` writes its files.

The deformed configuration (:func:`plot_configuration`) is drawn from the
model's ``centerline`` with the elastic and torsional coordinates multiplied
by an exaggeration factor (:func:`exaggerated_state`), since the real
deflections of a stiff arm are invisible at the scale of the arm.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from . import _validate as _v

__all__ = [
    "exaggerated_state",
    "auto_exaggeration",
    "plot_torques",
    "plot_angles",
    "plot_velocities",
    "plot_tip_deflections",
    "plot_torsion",
    "plot_band",
    "plot_configuration",
    "plot_overview",
    "save_figure",
    "save_panels",
]


def _pyplot() -> Any:
    import matplotlib.pyplot as plt  # headless sessions fall back to Agg by themselves

    return plt


def _axes(ax: Any, figsize: tuple[float, float] = (6.4, 3.6)) -> Any:
    if ax is not None:
        return ax
    plt = _pyplot()
    _, ax = plt.subplots(figsize=figsize, layout="constrained")
    return ax


def _n_links(res: Any) -> int:
    return int(res.u.shape[1])


def _finish(ax: Any, title: str | None, ylabel: str) -> Any:
    ax.set_xlabel("time t [s]")
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title, fontsize=10, y=1.0)   # a fixed y: tick labels are below, no search needed
    ax.grid(True, alpha=0.3)
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="best", fontsize="small")
    return ax


# --------------------------------------------------------------------------
# deformed shapes
# --------------------------------------------------------------------------
def _check_model_result(model: Any, res: Any) -> None:
    """Raise a clear error unless ``res`` is a simulation result of an arm shaped like ``model``.

    Parameters
    ----------
    model : FlexibleManipulator
    res : SimulationResult
    """
    from .model import FlexibleManipulator
    from .results import SimulationResult

    if not isinstance(model, FlexibleManipulator):
        raise TypeError(f"model must be a FlexibleManipulator, got {type(model).__name__}")
    if not isinstance(res, SimulationResult):
        raise TypeError(f"res must be a SimulationResult, got {type(res).__name__}")
    if list(res.state_names) != list(model.state_names):
        raise ValueError(f"res does not belong to this model: its states are {res.state_names[:4]}... "
                         f"({res.x.shape[1]}), the model's {model.state_names[:4]}... ({model.nx}); "
                         "use res.get_model()")


def _check_result(res: Any) -> None:
    from .results import SimulationResult

    _v.instance("res", res, SimulationResult)


def _check_axes(name: str, ax: Any, n: int | None = None) -> None:
    """``ax`` is None or a matplotlib Axes (``n``: a sequence of that many Axes)."""
    if ax is None:
        return
    from matplotlib.axes import Axes

    if n is None:
        _v.instance(name, ax, Axes, what="a matplotlib Axes or None")
        return
    if isinstance(ax, (str, bytes)) or not hasattr(ax, "__len__") or len(ax) != n \
            or not all(isinstance(a, Axes) for a in ax):
        raise TypeError(f"{name} must be None or {n} matplotlib Axes, got {_v.describe(ax)}")


def _check_figure(name: str, fig: Any) -> None:
    """``fig`` is None or a matplotlib Figure / SubFigure."""
    if fig is None:
        return
    from matplotlib.figure import FigureBase

    _v.instance(name, fig, FigureBase, what="a matplotlib Figure or SubFigure or None")


def _check_title(title: Any) -> None:
    if title is not None:
        _v.instance("title", title, str, what="a str or None")


def _check_plot(res: Any, ax: Any, title: Any) -> None:
    _check_result(res)
    _check_axes("ax", ax)
    _check_title(title)


def exaggerated_state(model: Any, x: np.ndarray, factor: float) -> np.ndarray:
    """State with every deflection coordinate multiplied by ``factor``.

    The nodal deflections and slopes ``w, s`` of every link and the
    torsional deflections ``psi`` of every joint are scaled; the shaft angles
    are kept. Only for drawing: the scaled state is not a solution.

    Parameters
    ----------
    model : FlexibleManipulator
    x : numpy.ndarray (nx,)
    factor : float
        Exaggeration factor, > 0 (1 draws the true shape).
    """
    from .model import FlexibleManipulator

    _v.instance("model", model, FlexibleManipulator, what="a FlexibleManipulator")
    factor = _v.positive("factor (the exaggeration)", factor)
    x = _v.real_array("x", x, (model.nx,), shape_text=f"({model.nx},) (model.nx)")
    idx = list(model.psi_indices) + [k for link in model.elastic_indices for k in link]
    x[idx] *= factor
    return x


def auto_exaggeration(model: Any, res: Any, fraction: float = 0.05) -> float:
    """A round exaggeration factor (1, 2, 5 x 10^k) for drawing ``res``.

    Chosen so that the largest tip deflection of the run is drawn as about
    ``fraction`` of the arm's reach; 1 when there is no deflection.
    """
    _check_model_result(model, res)
    fraction = _v.positive("fraction", fraction)
    tips = np.asarray(res.tip_deflection)
    w_max = float(np.max(np.abs(tips))) if tips.size else 0.0
    reach = sum(link.hub_radius + link.length for link in model.params.links)
    if w_max <= 0.0 or not np.isfinite(w_max):
        return 1.0
    raw = fraction * reach / w_max
    if raw <= 1.0:
        return 1.0
    exponent = np.floor(np.log10(raw))
    mantissa = raw / 10**exponent
    step = 1.0 if mantissa < 2 else 2.0 if mantissa < 5 else 5.0
    return float(step * 10**exponent)


# --------------------------------------------------------------------------
# time series
# --------------------------------------------------------------------------
def plot_torques(res: Any, ax: Any = None, title: str | None = "Applied joint torques") -> Any:
    """Torques ``tau_i(t)`` [N m].

    Parameters
    ----------
    res : SimulationResult
    ax : matplotlib.axes.Axes, optional
        Draw into this axes; default a new figure.
    title : str or None
        Axes title (None: none).

    Returns
    -------
    matplotlib.axes.Axes
    """
    _check_plot(res, ax, title)
    ax = _axes(ax)
    for j in range(_n_links(res)):
        ax.plot(res.t, res.u[:, j], label=f"$\\tau_{j + 1}$")
    return _finish(ax, title, "torque [N m]")


def plot_angles(res: Any, ax: Any = None, relative: bool = True,
                title: str | None = "Angular positions of the links") -> Any:
    """Shaft angles ``theta_i`` [deg]; relative to their initial values by default.

    ``theta_1`` is absolute, ``theta_{i+1}`` relative to the frame of joint
    ``i+1`` (link ``i``'s tip, turned by its slope when ``tip_slope_coupling``
    is on; design notes §4); positive is counter-clockwise.

    Parameters
    ----------
    res : SimulationResult
    ax : matplotlib.axes.Axes, optional
        Draw into this axes; default a new figure.
    relative : bool
        Subtract the initial angles.
    title : str or None
        Axes title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    _check_plot(res, ax, title)
    relative = _v.boolean("relative", relative)
    ax = _axes(ax)
    for j in range(_n_links(res)):
        th = np.degrees(res[f"theta{j + 1}"])
        label = f"$\\theta_{j + 1}$"
        if relative and th.size:
            th = th - th[0]
            label = f"$\\theta_{j + 1} - \\theta_{j + 1}(0)$"
        ax.plot(res.t, th, label=label)
    ax.axhline(0.0, color="k", lw=0.5)
    return _finish(ax, title, "angle [deg] (+ = counter-clockwise)")


def plot_velocities(res: Any, ax: Any = None, title: str | None = "Angular velocities of the links") -> Any:
    """Shaft angular velocities ``theta_i_dot`` [deg/s].

    Parameters
    ----------
    res : SimulationResult
    ax : matplotlib.axes.Axes, optional
        Draw into this axes; default a new figure.
    title : str or None
        Axes title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    _check_plot(res, ax, title)
    ax = _axes(ax)
    for j in range(_n_links(res)):
        ax.plot(res.t, np.degrees(res[f"theta{j + 1}_dot"]), label=f"$\\dot\\theta_{j + 1}$", lw=0.8)
    return _finish(ax, title, "angular velocity [deg/s]")


def plot_tip_deflections(res: Any, ax: Any = None, title: str | None = "Tip deflections of the links") -> Any:
    """Tip deflection of each link in its hub frame [mm].

    Parameters
    ----------
    res : SimulationResult
    ax : matplotlib.axes.Axes, optional
        Draw into this axes; default a new figure.
    title : str or None
        Axes title.

    Returns
    -------
    matplotlib.axes.Axes
    """
    _check_plot(res, ax, title)
    ax = _axes(ax)
    tips = np.asarray(res.tip_deflection)
    for j in range(tips.shape[1]):
        ax.plot(res.t, 1e3 * tips[:, j], label=f"link {j + 1}", lw=0.8)
    return _finish(ax, title, "tip deflection [mm]")


def _fast_part(y: np.ndarray) -> tuple[int, np.ndarray, np.ndarray, np.ndarray] | None:
    """``(half_period, low, high, mean)`` of a fast oscillation in ``y``, or None if a line of ``y`` reads well.

    Fast means more than 150 periods across the trace, with an envelope (the
    running minimum and maximum over four periods) wider on average than a
    tenth of the trace's range: such a line prints as a solid band.
    """
    from scipy.ndimage import maximum_filter1d, minimum_filter1d, uniform_filter1d

    d = np.diff(y)
    k = np.flatnonzero(np.signbit(d[1:]) != np.signbit(d[:-1]))     # local extrema
    if k.size < 300:
        return None
    half = max(int(np.median(np.diff(k))), 1)                         # samples per half period
    n_win = 8 * half
    lo = uniform_filter1d(minimum_filter1d(y, n_win, mode="nearest"), n_win, mode="nearest")
    hi = uniform_filter1d(maximum_filter1d(y, n_win, mode="nearest"), n_win, mode="nearest")
    span = float(np.ptp(y))
    if span <= 0 or float(np.mean(hi - lo)) < 0.1 * span:
        return None
    return half, lo, hi, uniform_filter1d(y, n_win, mode="nearest")


def _peak_frequency(t: np.ndarray, y: np.ndarray) -> float:
    """Frequency [Hz] of the largest spectral peak of ``y`` (Hann window, mean removed)."""
    w = np.hanning(y.size)
    amp = np.abs(np.fft.rfft((y - y.mean()) * w))
    f = np.fft.rfftfreq(y.size, float(np.median(np.diff(t))))
    return float(f[1 + int(np.argmax(amp[1:]))])


def plot_band(ax: Any, t: np.ndarray, y: np.ndarray, color: Any = None, label: str | None = None,
              periods: int = 12) -> Any:
    """Draw ``y(t)``; a fast oscillation as its envelope with a zoomed inset of the raw trace.

    A trace that oscillates hundreds of times across the axes prints as a
    solid band that hides its frequency and its mean.  Such a trace is drawn
    as its envelope (running minimum and maximum over four periods, shaded)
    and its running mean, with an inset in the upper part of the axes that
    shows the raw samples over ``periods`` periods where the oscillation is
    strongest (the grey span).  A slower trace is drawn as a plain line.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    t, y : numpy.ndarray
        Samples (same length).
    color : matplotlib colour, optional
    label : str, optional
        Legend label of the trace.
    periods : int
        Periods of the fast oscillation shown in the inset.

    Returns
    -------
    matplotlib.axes.Axes or None
        The inset, or None when the trace was drawn as a line.
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    fast = _fast_part(y) if y.size >= 16 else None
    if fast is None:
        ax.plot(t, y, lw=0.8, color=color, label=label)
        return None
    half, lo, hi, mean = fast
    band = ax.fill_between(t, lo, hi, color=color, alpha=0.3, lw=0, label=label)
    colour = band.get_facecolor()[0][:3] if color is None else color
    ax.plot(t, mean, lw=0.8, color=colour)
    y0, y1 = float(np.min(lo)), float(np.max(hi))    # headroom: the data keep the lower half of the axes
    span = max(y1 - y0, 1e-300)
    ax.set_ylim(y0 - 0.04 * span, y0 + span / 0.5)
    freq = _peak_frequency(t, y - mean)
    dt = float(np.median(np.diff(t)))
    n_zoom = max(int(round(periods / (freq * dt))) if freq > 0 else 2 * periods * half, 8)
    k = int(np.argmax(hi - lo))
    a = min(max(k - n_zoom // 2, 0), max(t.size - n_zoom, 0))
    b = min(a + n_zoom, t.size)
    ax.axvspan(t[a], t[b - 1], color="k", alpha=0.15, lw=0)
    inset = ax.inset_axes([0.07, 0.6, 0.91, 0.3])
    inset.plot(1e3 * (t[a:b] - t[a]), y[a:b], ".-", lw=0.7, ms=2.5, color=colour)
    inset.tick_params(labelsize="x-small", pad=1)
    inset.grid(True, alpha=0.3)
    inset.set_title(f"grey span, raw samples: {freq:.0f} Hz (time axis: t $-$ {t[a]:.3f} s [ms])",
                    fontsize="x-small", pad=2, y=1.0)
    return inset


def plot_torsion(res: Any, joint: int = 1, axes: Sequence[Any] | None = None,
                 title: str | None = None) -> Sequence[Any]:
    """Torsional deflection ``psi_j`` [mrad] and velocity ``psi_j_dot`` [mrad/s] of a joint.

    A fast joint vibration (hundreds of periods in the run) is drawn as its
    envelope with a zoomed inset of the raw trace (:func:`plot_band`).

    Parameters
    ----------
    res : SimulationResult
    joint : int
        Joint number, 1-based. The joint must be flexible.
    axes : pair of matplotlib axes, optional
        Draw into these (deflection, velocity); default a new figure.
    title : str, optional
        Title of the first axes.

    Returns
    -------
    pair of matplotlib.axes.Axes
    """
    _check_result(res)
    joint = _v.integer("joint", joint, low=1)
    _check_axes("axes", axes, 2)
    _check_title(title)
    name = f"psi{joint}"
    if name not in res.state_names:
        raise ValueError(f"joint {joint} has no torsional coordinate (rigid joint or no such joint); "
                         f"states: {', '.join(res.state_names)}")
    if axes is None:
        plt = _pyplot()
        _, axes = plt.subplots(2, 1, figsize=(6.4, 5.6), sharex=True, layout="constrained")
    a0, a1 = axes
    note = " (shaded: envelope; line: running mean)"
    inset = plot_band(a0, res.t, 1e3 * res[name], color="C2")
    _finish(a0, (title or f"Torsional deflection of joint {joint}") + (note if inset else ""),
            f"$\\psi_{joint}$ [mrad]")
    inset = plot_band(a1, res.t, 1e3 * res[name + "_dot"], color="C3")
    _finish(a1, f"Torsional velocity of joint {joint}" + (note if inset else ""), f"$\\dot\\psi_{joint}$ [mrad/s]")
    a0.tick_params(labelbottom=True)      # shared time axis: both panels keep their tick labels
    return axes


def plot_configuration(model: Any, res: Any, times: Sequence[float] | int = 6, exaggeration: float | None = None,
                       ax: Any = None, title: str | None = "Deformed configuration") -> Any:
    """The deformed arm at several instants, deflections exaggerated.

    Parameters
    ----------
    model : FlexibleManipulator
        The model of ``res`` (its ``centerline`` draws the arm).
    res : SimulationResult
    times : sequence of float or int
        Instants [s] to draw (nearest samples), or how many evenly spaced ones.
    exaggeration : float, optional
        Factor on the deflections; by default :func:`auto_exaggeration`.
    ax : matplotlib.axes.Axes, optional
        Draw into this axes; default a new figure (legend outside, to the right).
    title : str or None
        Axes title (the exaggeration factor is appended).

    Returns
    -------
    matplotlib.axes.Axes
    """
    _check_model_result(model, res)
    _check_axes("ax", ax)
    _check_title(title)
    if exaggeration is not None:
        exaggeration = _v.positive("exaggeration", exaggeration)
    if isinstance(times, (int, np.integer)) and not isinstance(times, (bool, np.bool_)):
        times = _v.integer("times", times, low=1)
    else:
        times = _v.real_array("times", times, (None,), shape_text="(n,) (instants [s]) or an int")
    outside = ax is None          # own figure: legend to the right of the axes (constrained layout makes room)
    if ax is None:
        ax = _axes(None, figsize=(7.6, 5.6))
    if exaggeration is None:
        exaggeration = auto_exaggeration(model, res)
    if isinstance(times, (int, np.integer)):
        if times < 1:
            raise ValueError(f"times must be >= 1 instants, got {times}")
        ks = np.unique(np.linspace(0, len(res.t) - 1, int(times)).round().astype(int))
    else:
        tv = times
        span = res.t[-1] - res.t[0]
        if tv.size == 0 or np.any(~np.isfinite(tv)) or np.any(tv < res.t[0] - 1e-9 * span) \
                or np.any(tv > res.t[-1] + 1e-9 * span):
            raise ValueError(f"times must be instants within the run, {res.t[0]:g}..{res.t[-1]:g} s, "
                             f"got {times!r}")
        ks = np.unique([int(np.argmin(np.abs(res.t - tk))) for tk in tv])
    cmap = _pyplot().get_cmap("viridis")
    for n, k in enumerate(ks):
        xe = exaggerated_state(model, res.x[k], exaggeration)
        xy = np.asarray(model.centerline(xe))
        joints = np.asarray(model.joint_positions(xe))
        c = cmap(n / max(len(ks) - 1, 1))
        ax.plot(xy[0], xy[1], "-", color=c, lw=1.6, label=f"t = {res.t[k]:.2f} s")
        ax.plot(joints[0], joints[1], "o", color=c, ms=4)
        ax.plot(xy[0, -1], xy[1, -1], "s", color=c, ms=4)
    ax.plot([0.0], [0.0], "k^", ms=8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m] (gravity along -Y)" if model.params.gravity else "Y [m] (horizontal plane)")
    if title:
        ax.set_title(f"{title} (deflections x {exaggeration:g})", fontsize=10, y=1.0)
    ax.grid(True, alpha=0.3)
    if outside:
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="x-small")
    else:
        ax.legend(loc="best", fontsize="x-small")
    return ax


def plot_overview(res: Any, model: Any = None, title: str | None = None, exaggeration: float | None = None,
                  fig: Any = None) -> Any:
    """The paper's figure set in one figure.

    Torques, angles, velocities, tip deflections, torsion of joint 1 (when
    it is flexible) and the deformed configuration, plus the end-effector
    path, on a grid of two columns.

    Parameters
    ----------
    res : SimulationResult
    model : FlexibleManipulator, optional
        The model of ``res``; default ``res.get_model()``.  The older call
        ``plot_overview(model, res)`` still works, with a ``FutureWarning``.
    title : str, optional
        Figure title.
    exaggeration : float, optional
        Factor on the deflections of the configuration panel.
    fig : matplotlib.figure.Figure or SubFigure, optional
        Draw into this (empty) figure; default a new figure with constrained
        layout (12 in wide, 3.2 in per row).

    Returns
    -------
    matplotlib.figure.Figure
    """
    from .model import FlexibleManipulator
    from .results import SimulationResult

    if isinstance(res, FlexibleManipulator) and isinstance(model, SimulationResult):
        import warnings

        warnings.warn("plot_overview(model, res) is deprecated: call plot_overview(res) (the model is "
                      "res.get_model()) or plot_overview(res, model=model)", FutureWarning, stacklevel=2)
        res, model = model, res
    _check_result(res)
    if model is None:
        model = res.get_model()
    _check_model_result(model, res)
    _check_title(title)
    if exaggeration is not None:
        exaggeration = _v.positive("exaggeration", exaggeration)
    _check_figure("fig", fig)
    torsion = "psi1" in res.state_names
    rows = 4 if torsion else 3
    if fig is None:
        fig = _pyplot().figure(figsize=(12, 1.0 + 3.2 * rows), layout="constrained")
    axs = fig.subplots(rows, 2)
    plot_torques(res, axs[0, 0])
    plot_angles(res, axs[0, 1])
    plot_velocities(res, axs[1, 0])
    plot_tip_deflections(res, axs[1, 1])
    if torsion:           # a rigid joint 1 has no torsion: no panels for it
        plot_torsion(res, 1, (axs[2, 0], axs[2, 1]))
    plot_configuration(model, res, 6, exaggeration, ax=axs[-1, 0])
    xy = np.asarray(res.end_effector)
    ax = axs[-1, 1]
    ax.plot(1e3 * (xy[:, 0] - xy[0, 0]), 1e3 * (xy[:, 1] - xy[0, 1]), lw=0.8)
    ax.plot([0.0], [0.0], "ko", ms=4)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("X - X(0) [mm]")
    ax.set_ylabel("Y - Y(0) [mm]")
    ax.set_title("Path of the end effector (true scale)", fontsize=10, y=1.0)
    ax.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    return fig


def save_figure(fig_or_ax: Any, path: str | Path, dpi: int = 110) -> Path:
    """Save a figure (or the figure of an axes, or of a sequence of axes) as PNG and close it.

    Parameters
    ----------
    fig_or_ax : Figure, Axes or sequence of Axes
    path : str or Path
        Output file (parent directories are created).
    dpi : int
        Resolution.

    Returns
    -------
    Path
    """
    path = _v.path_like("path", path)
    dpi = _v.positive("dpi", dpi)
    if not (hasattr(fig_or_ax, "savefig") or hasattr(fig_or_ax, "figure")
            or isinstance(fig_or_ax, (list, tuple, np.ndarray))):
        raise TypeError(f"fig_or_ax must be a matplotlib Figure or Axes, got {_v.describe(fig_or_ax)}")
    fig = fig_or_ax.figure if hasattr(fig_or_ax, "figure") and not hasattr(fig_or_ax, "savefig") else fig_or_ax
    if isinstance(fig_or_ax, (list, tuple, np.ndarray)):
        fig = np.ravel(fig_or_ax)[0].figure
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    _pyplot().close(fig)
    return path


def _grid_layout(fig: Any, renderer: Any, pad: float) -> dict[Any, tuple[float, float, float, float]]:
    """Place the figure's grid of Axes from one measurement of their decorations; return the decorations.

    A one-pass version of constrained layout for a regular grid: each Axes'
    tight bounding box (tick labels, labels, title, legend, insets) is
    measured once, every column gets the room of its widest decorations and
    every row that of its tallest, the suptitle its height, and the Axes
    share the rest equally.  Returns, per Axes, its decorations
    ``(left, bottom, right, top)`` [px] beyond the Axes box.
    """
    grid = [a for a in fig.axes if a.get_subplotspec() is not None]
    nrows, ncols = grid[0].get_subplotspec().get_gridspec().get_geometry()
    deco: dict[Any, tuple[float, float, float, float]] = {}
    for ax in grid:
        box, tight = ax.get_window_extent(renderer), ax.get_tightbbox(renderer)
        deco[ax] = (box.x0 - tight.x0, box.y0 - tight.y0, tight.x1 - box.x1, tight.y1 - box.y1)
    W, H = fig.bbox.width, fig.bbox.height
    left, right = np.zeros(ncols), np.zeros(ncols)
    below, above = np.zeros(nrows), np.zeros(nrows)
    for ax in grid:
        spec = ax.get_subplotspec()
        r, c = spec.rowspan.start, spec.colspan.start
        left[c], below[r] = max(left[c], deco[ax][0]), max(below[r], deco[ax][1])
        right[c], above[r] = max(right[c], deco[ax][2]), max(above[r], deco[ax][3])
    top = 0.0
    if fig._suptitle is not None and fig._suptitle.get_text():
        top = fig._suptitle.get_window_extent(renderer).height + pad
    w = (W - left.sum() - right.sum() - 2 * pad * ncols) / ncols
    h = (H - top - below.sum() - above.sum() - 2 * pad * nrows) / nrows
    if w <= 0 or h <= 0:
        raise ValueError("the figure is too small for its labels; give it a larger figsize")
    for ax in grid:
        spec = ax.get_subplotspec()
        r, c = spec.rowspan.start, spec.colspan.start
        x0 = pad + sum(left[:c + 1]) + sum(right[:c]) + c * (w + 2 * pad)
        y_top = H - top - pad - sum(above[:r + 1]) - sum(below[:r]) - r * (h + 2 * pad)
        ax.set_position([x0 / W, (y_top - h) / H, w / W, h / H])
    if top:
        fig._suptitle.set_y(1.0 - 0.5 * pad / H)
        fig._suptitle.set_verticalalignment("top")
    return deco


def save_panels(fig: Any, path: str | Path, panels: dict[str | Path, Sequence[Any]] | None = None,
                dpi: int = 110, pad: int = 6) -> list[Path]:
    """Draw a figure once and write it, and crops of some of its panels, as PNG files; close it.

    ``savefig`` of a figure with a layout engine draws it twice (once to lay
    it out, once to render); this draws once and cuts each listed panel,
    with its labels, title and legend, out of the same image.  A figure
    without a layout engine whose Axes form a grid is laid out from one
    measurement of their decorations (a one-pass constrained layout), and
    the same measurement gives the crops.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        A figure of the Agg family (the default for files).
    path : str or Path
        The whole figure's file.
    panels : dict of path -> sequence of Axes, optional
        Files of single panels: each is the bounding box of the given Axes
        (their tick labels, titles and legends included).
    dpi : int
        Resolution.
    pad : int
        Margin [px] around each crop.

    Returns
    -------
    list of Path
        ``path`` first, then the panel files.
    """
    from matplotlib.axes import Axes
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.transforms import Bbox
    from PIL import Image                      # matplotlib's own PNG writer (a dependency of matplotlib)

    _v.instance("fig", fig, Figure, what="a matplotlib Figure")
    path = Path(_v.path_like("path", path))
    dpi = _v.positive("dpi", dpi)
    pad = _v.integer("pad", pad, low=0)
    panels = dict(panels or {})
    for name, axes in panels.items():
        _v.path_like("panels (a file name)", name)
        if isinstance(axes, Axes) or not all(isinstance(a, Axes) and a.figure is fig for a in axes) or not axes:
            raise TypeError(f"panels[{str(name)!r}] must be a non-empty sequence of Axes of fig, "
                            f"got {_v.describe(axes)}")
    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    fig.set_dpi(dpi)
    deco = None
    if fig.get_layout_engine() is None and any(a.get_subplotspec() is not None for a in fig.axes):
        deco = _grid_layout(fig, canvas.get_renderer(), pad)       # measured once, then placed
    canvas.draw()                     # renders once (a layout engine, if any, runs in this draw)
    image = np.asarray(canvas.buffer_rgba())
    if image[:, :, 3].min() == 255:
        image = image[:, :, :3]                              # an opaque figure is written as RGB
    height = image.shape[0]
    renderer = canvas.get_renderer()

    def _write(target: Path, pixels: np.ndarray) -> None:
        # zlib level 3: a tenth larger than matplotlib's level 6, at a third of the time
        target.parent.mkdir(parents=True, exist_ok=True)
        Image.fromarray(np.ascontiguousarray(pixels)).save(target, format="png", dpi=(dpi, dpi),
                                                           compress_level=3)

    _write(path, image)
    out = [path]

    def _extent(ax: Any) -> Any:
        if deco is None:
            return ax.get_tightbbox(renderer)
        box, (l, b, r, t) = ax.get_window_extent(renderer), deco[ax]
        return Bbox.from_extents(box.x0 - l, box.y0 - b, box.x1 + r, box.y1 + t)

    for name, axes in panels.items():
        box = Bbox.union([_extent(a) for a in axes])
        x0, x1 = max(int(box.x0) - pad, 0), min(int(np.ceil(box.x1)) + pad, image.shape[1])
        y0, y1 = max(height - int(np.ceil(box.y1)) - pad, 0), min(height - int(box.y0) + pad, height)
        target = Path(name)
        _write(target, image[y0:y1, x0:x1])
        out.append(target)
    _pyplot().close(fig)
    return out
