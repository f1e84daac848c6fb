"""Figures of mode shapes: the deformed arm drawn per mode.

Each panel shows the arm at the linearisation point (grey) and the arm
displaced along the mode, ``x_e + a phi`` and ``x_e - a phi`` (the two
extremes of the vibration).  The displacement is the *linear* image of the
mode, ``centerline(x_e) + a (d centerline/dq) phi``, so that the drawing shows
the mode itself and not the second-order foreshortening of a finite
amplitude.  The amplitude ``a`` makes the largest point displacement
``scale`` times the arm's reach.  The caption says which boundary condition
the frequencies belong to (motors locked or motor shafts free) and what the
kinetic-energy shares in the panel titles (``M1% H1% L41% P57%``) mean.

This module sits below :mod:`flexmanip.modal`: it reads a modal result's
attributes and does not import the module that makes them.
"""

from __future__ import annotations

from typing import Any, Iterable

import casadi as ca
import numpy as np

from . import _validate as _v
from .model import FlexibleManipulator
from .plot_axes import panels, returned

__all__ = ["plot_mode_shapes", "mode_displacement", "SHARE_LETTERS"]

#: Letters of the kinetic-energy shares in the panel titles -> the part of the arm.
SHARE_LETTERS: dict[str, str] = {"M": "motor shafts", "H": "hubs", "L": "links (beams)", "P": "payload"}

_MODAL_ATTRIBUTES = ("frequencies_hz", "modes", "energy_shares", "x", "n_modes", "lock_motors", "model")


def _check_modal(result: Any) -> None:
    """``result`` is a modal result (from :func:`flexmanip.modal_analysis`) with its model attached."""
    if not all(hasattr(result, name) for name in _MODAL_ATTRIBUTES):
        raise TypeError(f"result must be a flexmanip.ModalResult (from flexmanip.modal_analysis), "
                        f"got {_v.describe(result)}")
    if result.model is None:
        raise ValueError("result has no model attached; use flexmanip.modal_analysis")


def caption(result: Any, show_shares: bool = True) -> str:
    """The figure caption: the boundary condition of the modes, and the meaning of the share letters.

    Parameters
    ----------
    result : ModalResult
    show_shares : bool
        Explain the kinetic-energy shares of the panel titles.
    """
    _check_modal(result)
    spin = getattr(result, "spin_rate", None)
    bc = ("motors locked (every shaft angle held)" if result.lock_motors
          else "motor shafts free (constant torques)")
    if spin:
        bc += f", joint 1 spinning at {spin:g} rad/s"
    text = f"Mode shapes with the {bc}; solid and dashed: the two extremes of the vibration"
    if show_shares:
        text += ("\nShares of each mode's kinetic energy: "
                 + ", ".join(f"{k} {v}" for k, v in SHARE_LETTERS.items()))
    return text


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
    _check_modal(result)
    model = result.model
    mode = _v.integer("mode", mode)
    if not (0 <= mode < result.n_modes):
        raise ValueError(f"mode must be in 0..{result.n_modes - 1}, got {mode!r}")
    base, J = (np.asarray(a) for a in model.cache.get("plotting_modes.centerline_jacobian",
                                                      lambda: _centerline_jacobian(model))(result.x))
    phi = np.real(result.modes[:, int(mode)])
    delta = (J @ phi).reshape(base.shape, order="F")
    return base, delta


def plot_mode_shapes(
    result: Any,
    modes: Iterable[int] | int = 4,
    *,
    scale: float = 0.15,
    ncols: int | None = None,
    ax: Any = None,
    fig: Any = None,
    show_shares: bool = True,
    axes: Any = None,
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
        Panels per row of a new grid (default: up to 4).
    ax : sequence of matplotlib Axes, optional
        Draw into these (one per mode); see :func:`flexmanip.plot_axes.panels`.
    fig : matplotlib.figure.Figure, optional
        Add the panels to this figure.
    show_shares : bool
        Put the kinetic-energy shares in each panel's title (explained in the
        figure's caption).
    axes : sequence of matplotlib Axes, optional
        Former name of ``ax`` (a ``FutureWarning``).

    Returns
    -------
    matplotlib.figure.Figure
    """
    return _draw(result, modes, scale=scale, ncols=ncols, ax=ax, fig=fig, show_shares=show_shares,
                 axes=axes)[0]


def _draw(result: Any, modes: Iterable[int] | int, *, scale: float, ncols: int | None, ax: Any, fig: Any,
          show_shares: bool, axes: Any = None) -> tuple[Any, np.ndarray]:
    """:func:`plot_mode_shapes`, returning the figure and the Axes drawn on."""
    _check_modal(result)
    scale = _v.positive("scale", scale)
    if ncols is not None:
        ncols = _v.integer("ncols", ncols, low=1)
    show_shares = _v.boolean("show_shares", show_shares)
    if axes is not None:
        import warnings

        if ax is not None:
            raise ValueError("give ax= (axes= is its former name), not both")
        warnings.warn("plot_mode_shapes(axes=...) is now ax=...", FutureWarning, stacklevel=3)
        from matplotlib.axes import Axes

        if isinstance(axes, Axes):
            axes = [axes]
        if isinstance(axes, (str, bytes)) or not hasattr(axes, "__len__") \
                or not all(isinstance(a, Axes) for a in np.ravel(np.asarray(axes, dtype=object))):
            raise TypeError(f"axes must be a sequence of matplotlib Axes, got {_v.describe(axes)}")
        ax = axes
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
    if ax is not None and hasattr(ax, "__len__") and not isinstance(ax, (str, bytes)):
        given = list(np.ravel(np.asarray(ax, dtype=object)))
        if len(given) > len(modes):              # more Axes than modes: the others stay empty
            ax = given[:len(modes)]
    ncols = ncols or min(4, len(modes))
    nrows = -(-len(modes) // ncols)
    fig, axs = panels(len(modes), ax=ax, fig=fig, nrows=nrows, sharex=False,
                      figsize=(3.0 * ncols, 1.0 + 2.6 * nrows))
    links = result.model.centerline_link
    for a, k in zip(axs, modes):
        base, delta = mode_displacement(result, k)
        reach = max(float(np.max(np.linalg.norm(base, axis=0))), 1e-12)
        amp = scale * reach / max(float(np.max(np.linalg.norm(delta, axis=0))), 1e-300)
        a.plot(base[0], base[1], color="0.75", lw=2.0, zorder=1)
        for sign, style in ((1.0, "-"), (-1.0, "--")):
            pts = base + sign * amp * delta
            joint = np.zeros(2)                      # joint 1 is fixed at the origin
            for i in np.unique(links):
                sel = np.flatnonzero(links == i)
                # the hub: from the joint axis to the beam root (rigid, drawn thin)
                a.plot([joint[0], pts[0, sel[0]]], [joint[1], pts[1, sel[0]]], style, color="k", lw=0.8)
                a.plot(pts[0, sel], pts[1, sel], style, color=f"C{i}", lw=1.6, zorder=2)
                joint = pts[:, sel[-1]]
        a.plot([0.0], [0.0], "ks", ms=5, zorder=3)
        title = f"mode {k + 1}: {result.frequencies_hz[k]:.1f} Hz"
        if show_shares:
            sh = result.energy_shares
            title += "\n" + " ".join(f"{p[0].upper()}{100 * sh[p][k]:.0f}%" for p in sh)
        a.set_title(title, fontsize=9)
        a.set_aspect("equal", adjustable="datalim")
        a.margins(0.08)                              # every link inside the axes, with a margin
        a.grid(alpha=0.3)
    fig.supxlabel("x [m]\n" + caption(result, show_shares), fontsize="small")
    fig.supylabel("y [m]")
    return fig, axs
