"""Figures of mode shapes: the deformed arm drawn per mode.

Each panel shows the arm at the linearisation point (grey) and the arm
displaced along the mode, ``x_e + a phi`` and ``x_e - a phi`` (the two
extremes of the vibration).  The displacement is the *linear* image of the
mode, ``centerline(x_e) + a (d centerline/dq) phi``, so that the drawing shows
the mode itself and not the second-order foreshortening of a finite
amplitude.  The amplitude ``a`` makes the largest point displacement
``scale`` times the arm's reach.
"""

from __future__ import annotations

from typing import Any, Iterable

import casadi as ca
import numpy as np

from . import _validate as _v
from .modal import ModalResult
from .model import FlexibleManipulator

__all__ = ["plot_mode_shapes", "mode_displacement"]

def _centerline_jacobian(model: FlexibleManipulator) -> ca.Function:
    """``x -> (centerline, d vec(centerline)/dq)``."""
    s = model.symbols()
    c = model.centerline(s["x"])
    return ca.Function("centerline_jac", [s["x"]], [c, ca.jacobian(ca.vec(c), s["q"])])


def mode_displacement(result: ModalResult, mode: int) -> tuple[np.ndarray, np.ndarray]:
    """Centerline at the linearisation point and its linear displacement along a mode.

    Parameters
    ----------
    result : ModalResult
        From :func:`flexmanip.modal_analysis`.
    mode : int
        Mode number, 0-based (0 = lowest frequency).

    Returns
    -------
    base, delta : numpy.ndarray
        ``(2, K)`` points of the arm at ``result.x`` and their displacement per
        unit modal coordinate (real part for a complex mode).
    """
    _v.instance("result", result, ModalResult)
    model = result.model
    if model is None:
        raise ValueError("result has no model attached; use flexmanip.modal_analysis")
    mode = _v.integer("mode", mode)
    if not (0 <= mode < result.n_modes):
        raise ValueError(f"mode must be in 0..{result.n_modes - 1}, got {mode!r}")
    base, J = (np.asarray(a) for a in model.cache.get("plotting_modes.centerline_jacobian",
                                                      lambda: _centerline_jacobian(model))(result.x))
    phi = np.real(result.modes[:, int(mode)])
    delta = (J @ phi).reshape(base.shape, order="F")
    return base, delta


def plot_mode_shapes(
    result: ModalResult,
    modes: Iterable[int] | int = 4,
    *,
    scale: float = 0.15,
    ncols: int | None = None,
    axes: Any = None,
    show_shares: bool = True,
) -> Any:
    """Matplotlib figure of the deformed arm, one panel per mode.

    Parameters
    ----------
    result : ModalResult
        From :func:`flexmanip.modal_analysis`.
    modes : int or iterable of int
        Number of lowest modes, or the 0-based mode numbers to draw.
    scale : float
        Largest displacement drawn, as a fraction of the arm's reach (> 0).
    ncols : int, optional
        Panels per row (default: up to 4).
    axes : sequence of matplotlib Axes, optional
        Draw into these instead of a new figure (one per mode).
    show_shares : bool
        Put the kinetic-energy shares in each panel's title.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    _v.instance("result", result, ModalResult)
    scale = _v.positive("scale", scale)
    if ncols is not None:
        ncols = _v.integer("ncols", ncols, low=1)
    show_shares = _v.boolean("show_shares", show_shares)
    if result.model is None:
        raise ValueError("result has no model attached; use flexmanip.modal_analysis")
    if isinstance(modes, (int, np.integer)) and not isinstance(modes, (bool, np.bool_)):
        if modes < 1:
            raise ValueError(f"modes: a number of modes must be >= 1, got {modes}")
        modes = list(range(min(int(modes), result.n_modes)))
    if isinstance(modes, (str, bytes)) or not hasattr(modes, "__iter__"):
        raise TypeError(f"modes must be a number of modes or an iterable of 0-based mode numbers, got {modes!r}")
    modes = list(modes)
    if not all(isinstance(k, (int, np.integer)) and not isinstance(k, (bool, np.bool_)) for k in modes):
        raise TypeError(f"modes: mode numbers must be integers (0-based), got {modes!r}")
    modes = [int(k) for k in modes]
    bad = [k for k in modes if not 0 <= k < result.n_modes]
    if bad:
        raise ValueError(f"modes: mode numbers must be in 0..{result.n_modes - 1}, got {bad}")
    if not modes:
        raise ValueError("no modes to draw (the result has no elastic modes?)")
    if axes is None:
        ncols = ncols or min(4, len(modes))
        nrows = -(-len(modes) // ncols)
        fig, ax_grid = plt.subplots(nrows, ncols, figsize=(3.0 * ncols, 2.6 * nrows), squeeze=False,
                                    layout="constrained")
        axes = ax_grid.ravel()
        for ax in axes[len(modes):]:
            ax.set_visible(False)
    else:
        from matplotlib.axes import Axes

        axes = list(np.ravel(np.asarray(axes, dtype=object))) if not isinstance(axes, Axes) else [axes]
        if not all(isinstance(a, Axes) for a in axes):
            raise TypeError(f"axes must be a sequence of matplotlib Axes, got {_v.describe(axes)}")
        if len(axes) < len(modes):
            raise ValueError(f"axes: need {len(modes)}, got {len(axes)}")
        fig = axes[0].figure
    links = result.model.centerline_link
    for ax, k in zip(axes, modes):
        base, delta = mode_displacement(result, k)
        reach = max(float(np.max(np.linalg.norm(base, axis=0))), 1e-12)
        amp = scale * reach / max(float(np.max(np.linalg.norm(delta, axis=0))), 1e-300)
        ax.plot(base[0], base[1], color="0.75", lw=2.0, zorder=1, label="at rest")
        for sign, style in ((1.0, "-"), (-1.0, "--")):
            pts = base + sign * amp * delta
            joint = np.zeros(2)                      # joint 1 is fixed at the origin
            for i in np.unique(links):
                sel = np.flatnonzero(links == i)
                # the hub: from the joint axis to the beam root (rigid, drawn thin)
                ax.plot([joint[0], pts[0, sel[0]]], [joint[1], pts[1, sel[0]]], style, color="k", lw=0.8)
                ax.plot(pts[0, sel], pts[1, sel], style, color=f"C{i}", lw=1.6, zorder=2)
                joint = pts[:, sel[-1]]
        ax.plot([0.0], [0.0], "ks", ms=5, zorder=3)
        title = f"mode {k + 1}: {result.frequencies_hz[k]:.1f} Hz"
        if show_shares:
            sh = result.energy_shares
            title += "\n" + " ".join(f"{p[0].upper()}{100 * sh[p][k]:.0f}%" for p in sh)
        ax.set_title(title, fontsize=9)
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    fig.supxlabel("x [m]") if hasattr(fig, "supxlabel") else None
    fig.supylabel("y [m]") if hasattr(fig, "supylabel") else None
    return fig
