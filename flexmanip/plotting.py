"""Plots of simulation results (matplotlib).

Every ``plot_*`` function draws one quantity of a
:class:`~flexmanip.SimulationResult` into the given ``ax`` (or a new figure)
and returns the axes, so figures can be composed freely;
:func:`plot_overview` draws the paper's whole figure set into one figure (a
new one, or the ``fig`` given).  New figures use matplotlib's constrained
layout and otherwise the user's rcParams (style, sizes, colours).
Angles are plotted in degrees, deflections in millimetres, torques in N m.

The deformed configuration (:func:`plot_configuration`) is drawn from the
model's ``centerline`` with the elastic and torsional coordinates multiplied
by an exaggeration factor (:func:`exaggerated_state`), since the real
deflections of a stiff arm are invisible at the scale of the arm.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

__all__ = [
    "exaggerated_state",
    "auto_exaggeration",
    "plot_torques",
    "plot_angles",
    "plot_velocities",
    "plot_tip_deflections",
    "plot_torsion",
    "plot_configuration",
    "plot_overview",
    "save_figure",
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
        ax.set_title(title, fontsize=10)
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
    if not (np.isfinite(factor) and factor > 0):
        raise ValueError(f"exaggeration factor must be finite and > 0, got {factor!r}")
    x = np.array(x, dtype=float).reshape(-1)
    idx = list(model.psi_indices) + [k for link in model.elastic_indices for k in link]
    x[idx] *= factor
    return x


def auto_exaggeration(model: Any, res: Any, fraction: float = 0.05) -> float:
    """A round exaggeration factor (1, 2, 5 x 10^k) for drawing ``res``.

    Chosen so that the largest tip deflection of the run is drawn as about
    ``fraction`` of the arm's reach; 1 when there is no deflection.
    """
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
    ax = _axes(ax)
    tips = np.asarray(res.tip_deflection)
    for j in range(tips.shape[1]):
        ax.plot(res.t, 1e3 * tips[:, j], label=f"link {j + 1}", lw=0.8)
    return _finish(ax, title, "tip deflection [mm]")


def plot_torsion(res: Any, joint: int = 1, axes: Sequence[Any] | None = None,
                 title: str | None = None) -> Sequence[Any]:
    """Torsional deflection ``psi_j`` [mrad] and velocity ``psi_j_dot`` [rad/s] of a joint.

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
    name = f"psi{joint}"
    if name not in res.state_names:
        raise ValueError(f"joint {joint} has no torsional coordinate (rigid joint or no such joint); "
                         f"states: {', '.join(res.state_names)}")
    if axes is None:
        plt = _pyplot()
        _, axes = plt.subplots(2, 1, figsize=(6.4, 5.0), sharex=True, layout="constrained")
    a0, a1 = axes
    a0.plot(res.t, 1e3 * res[name], lw=0.8, color="C2")
    _finish(a0, title or f"Torsional deflection of joint {joint}", f"$\\psi_{joint}$ [mrad]")
    a1.plot(res.t, res[name + "_dot"], lw=0.6, color="C3")
    _finish(a1, f"Torsional velocity of joint {joint}", f"$\\dot\\psi_{joint}$ [rad/s]")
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
        tv = np.asarray(times, dtype=float).reshape(-1)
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
        ax.set_title(f"{title} (deflections x {exaggeration:g})", fontsize=10)
    ax.grid(True, alpha=0.3)
    if outside:
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize="x-small")
    else:
        ax.legend(loc="best", fontsize="x-small")
    return ax


def plot_overview(model: Any, res: Any, title: str | None = None, exaggeration: float | None = None,
                  fig: Any = None) -> Any:
    """The paper's figure set in one figure.

    Torques, angles, velocities, tip deflections, torsion of joint 1 and the
    deformed configuration, plus the end-effector path, on a 4 x 2 grid.

    Parameters
    ----------
    model : FlexibleManipulator
        The model of ``res``.
    res : SimulationResult
    title : str, optional
        Figure title.
    exaggeration : float, optional
        Factor on the deflections of the configuration panel.
    fig : matplotlib.figure.Figure or SubFigure, optional
        Draw into this (empty) figure; default a new 12 x 13 in figure with
        constrained layout.

    Returns
    -------
    matplotlib.figure.Figure
    """
    if fig is None:
        fig = _pyplot().figure(figsize=(12, 13), layout="constrained")
    elif not hasattr(fig, "subplots"):
        raise TypeError(f"fig must be a matplotlib Figure, got {type(fig).__name__}")
    axs = fig.subplots(4, 2)
    plot_torques(res, axs[0, 0])
    plot_angles(res, axs[0, 1])
    plot_velocities(res, axs[1, 0])
    plot_tip_deflections(res, axs[1, 1])
    if "psi1" in res.state_names:
        plot_torsion(res, 1, (axs[2, 0], axs[2, 1]))
    else:
        for a in (axs[2, 0], axs[2, 1]):
            a.text(0.5, 0.5, "joint 1 is rigid", ha="center", transform=a.transAxes)
    plot_configuration(model, res, 6, exaggeration, ax=axs[3, 0])
    xy = np.asarray(res.end_effector)
    axs[3, 1].plot(1e3 * (xy[:, 0] - xy[0, 0]), 1e3 * (xy[:, 1] - xy[0, 1]), lw=0.8)
    axs[3, 1].plot([0.0], [0.0], "ko", ms=4)
    axs[3, 1].set_aspect("equal", adjustable="datalim")
    axs[3, 1].set_xlabel("X - X(0) [mm]")
    axs[3, 1].set_ylabel("Y - Y(0) [mm]")
    axs[3, 1].set_title("Path of the end effector (true scale)", fontsize=10)
    axs[3, 1].grid(True, alpha=0.3)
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
    fig = fig_or_ax.figure if hasattr(fig_or_ax, "figure") and not hasattr(fig_or_ax, "savefig") else fig_or_ax
    if isinstance(fig_or_ax, (list, tuple, np.ndarray)):
        fig = np.ravel(fig_or_ax)[0].figure
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    _pyplot().close(fig)
    return path
