"""The one convention every result's ``.plot()`` follows.

``result.plot(..., ax=None, fig=None)`` draws into the axes ``ax`` (one Axes,
or a sequence with one Axes per panel), or into new axes in the figure
``fig``, or into a new figure; it returns the Axes it drew on: one Axes for a
one-panel plot, else a NumPy array of Axes in panel order (python-control's
habit: plots take and return ``ax``).  :func:`panels` resolves those two
keywords once for every result type.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["panels", "returned"]


def panels(n: int, *, ax: Any = None, fig: Any = None, nrows: int | None = None, sharex: bool = True,
           figsize: tuple[float, float] | None = None) -> tuple[Any, np.ndarray]:
    """The figure and the ``n`` Axes a plot draws on, from the user's ``ax``/``fig``.

    Parameters
    ----------
    n : int
        Number of panels the plot needs.
    ax : matplotlib.axes.Axes or sequence of Axes, optional
        Where to draw: exactly ``n`` Axes (one Axes when ``n == 1``).
    fig : matplotlib.figure.Figure, optional
        A figure to add ``n`` new Axes to (ignored when ``ax`` is given; giving both is an error).
    nrows : int, optional
        Rows of the new grid (default: ``n`` rows, one column).
    sharex : bool
        Share the time axis between new panels.
    figsize : (float, float), optional
        Size of a new figure [in].

    Returns
    -------
    (Figure, numpy.ndarray of Axes)
        The figure and the ``n`` Axes, flattened in panel order.

    Raises
    ------
    ValueError
        If ``ax`` holds another number of Axes than ``n``, or both ``ax`` and ``fig`` are given.
    TypeError
        If ``ax`` is not an Axes (or a sequence of them) or ``fig`` not a Figure.
    """
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    if ax is not None and fig is not None:
        raise ValueError("give ax= (the Axes to draw on) or fig= (a figure to add Axes to), not both")
    if ax is not None:
        axes = np.atleast_1d(np.asarray(ax, dtype=object)).ravel()
        bad = [a for a in axes if not isinstance(a, Axes)]
        if bad:
            raise TypeError(f"ax must be a matplotlib Axes or a sequence of {n} Axes, got {type(bad[0]).__name__}")
        if axes.size != n:
            raise ValueError(f"ax must hold {n} Axes for this plot (one per panel), got {axes.size}")
        return axes[0].figure, axes
    rows = n if nrows is None else int(nrows)
    cols = int(np.ceil(n / rows))
    if fig is None:
        import matplotlib.pyplot as plt

        size = figsize or (6.4 if cols == 1 else 3.4 * cols, min(2.0 + 1.9 * rows, 9.0))
        fig = plt.figure(figsize=size, layout="constrained")
    elif not isinstance(fig, Figure):
        raise TypeError(f"fig must be a matplotlib Figure, got {type(fig).__name__}")
    grid = fig.subplots(rows, cols, sharex=sharex, squeeze=False).ravel()
    for extra in grid[n:]:
        extra.remove()
    return fig, grid[:n]


def returned(axes: np.ndarray) -> Any:
    """What ``plot()`` returns: the one Axes of a one-panel plot, else the array of Axes."""
    return axes[0] if axes.size == 1 else axes
