"""Figures that compare rest-to-rest moves on the full model.

:func:`compare_moves` takes the :func:`ocp.residual_vibration` evaluations of
several moves (each holds the full-model simulation of the move and of the
settle window after it) and draws, one colour per move in every panel:

1. the joint torques, one line per move and joint (the joints told apart by
   the line style), with the torque limits when they are given;
2. the tip deflection of every link over the move and the settle window
   [mm] (the links told apart by the line style);
3. one panel per link: the settle window on a log scale, the envelope (a
   running maximum) of ``|w_tip - w_tip,static|`` about the static
   equilibrium at the goal [mm], with each move's peak (the number
   :func:`ocp.residual_vibration` reports) as a dashed line.

The residual vibration a good move leaves (1e-4 mm and below) is invisible
next to the deflection during the move on a linear scale; the log panels
show it.  Each move keeps its colour in every figure (:func:`move_colour`),
so figures of the same moves can be read side by side.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

import flexmanip as fm
from flexmanip import _validate as _v

from .evaluation import ResidualVibration

__all__ = ["compare_moves", "settle_deflection", "move_colour", "move_label", "MOVE_COLOURS"]

_JOINT_STYLES = ("-", "--", ":", "-.")

#: Fixed colour of each kind of move (names compared in lower case), the same in every figure.
MOVE_COLOURS: dict[str, str] = {
    "optimised": "#d62728", "ocp": "#d62728", "optimized": "#d62728",
    "unshaped": "#7f7f7f",
    "zv": "#ff7f0e", "zvd": "#1f77b4", "ei": "#9467bd",
    "smooth": "#2ca02c",
    "servo": "#8c564b", "mpc": "#e377c2",
    "fatrop": "#17becf", "minimum time": "#bcbd22",
}
_SPARE = ("#393b79", "#637939", "#8c6d31", "#843c39", "#7b4173", "#3182bd", "#e6550d", "#31a354")
_LABELS = {"ocp": "optimised (OCP)", "optimized": "optimised"}


def move_colour(name: str) -> str:
    """The colour of a move in every figure: fixed for the known kinds (:data:`MOVE_COLOURS`).

    Other names get a colour of a spare palette chosen from the name itself,
    so a move keeps its colour across figures and sessions.

    Parameters
    ----------
    name : str
        Move name, e.g. ``"unshaped"``, ``"ZVD"``, ``"optimised"``.
    """
    _v.instance("name", name, str, what="a move name (str)")
    key = name.strip().lower()
    if key in MOVE_COLOURS:
        return MOVE_COLOURS[key]
    return _SPARE[sum(key.encode()) % len(_SPARE)]


def move_label(name: str) -> str:
    """The legend label of a move: ``"ocp"`` reads ``"optimised (OCP)"``, other names are kept."""
    _v.instance("name", name, str, what="a move name (str)")
    return _LABELS.get(name.strip().lower(), name)


def _colours(names: list[str]) -> dict[str, str]:
    """One colour per move of a figure: :func:`move_colour`, spare colours where two names collide."""
    out: dict[str, str] = {}
    for name in names:
        colour = move_colour(name)
        if colour in out.values():
            colour = next((c for c in _SPARE if c not in out.values()), colour)
        out[name] = colour
    return out


def _check_results(results: Any) -> dict[str, ResidualVibration]:
    if not isinstance(results, Mapping) or not results:
        raise TypeError("results must be a non-empty mapping {move name: ocp.residual_vibration(...) result}, "
                        f"got {_v.describe(results)}")
    out: dict[str, ResidualVibration] = {}
    for name, r in results.items():
        if not isinstance(name, str):
            raise TypeError(f"results: move names must be strings, got {_v.describe(name)}")
        if not isinstance(r, ResidualVibration):
            raise TypeError(f"results[{name!r}] must be an ocp.ResidualVibration (from ocp.residual_vibration), "
                            f"got {_v.describe(r)}")
        out[name] = r
    first = next(iter(out.values()))
    for name, r in out.items():
        if list(r.simulation.state_names) != list(first.simulation.state_names):
            raise ValueError(f"results[{name!r}] must be evaluated on the same model as the first move "
                             f"({len(first.simulation.state_names)} states), got one with "
                             f"{len(r.simulation.state_names)} states")
    return out


def _check_goal(goal: Any, nu: int) -> np.ndarray | None:
    if goal is None:
        return None
    return _v.real_array("goal", goal, (nu,), shape_text=f"({nu},) (goal shaft angles [rad])")


def settle_deflection(result: ResidualVibration, goal: Any = None, link: int = -1) -> tuple[np.ndarray, np.ndarray]:
    """Tip deflection about the goal equilibrium in the settle window.

    Parameters
    ----------
    result : ResidualVibration
        From :func:`ocp.residual_vibration`.
    goal : array_like (N,), optional
        Goal shaft angles [rad] of the reference static equilibrium; default
        the shaft angles at the end of the window (as
        :func:`ocp.residual_vibration` does without ``goal``).
    link : int
        Link whose tip is measured: 1..N, or -1 for the last one.

    Returns
    -------
    t, deflection : numpy.ndarray
        Time after the end of the move [s] and ``|w_tip - w_tip,static|`` [m]
        at the samples of the settle window.
    """
    t, w = _signed_settle(result, goal, link)
    return t, np.abs(w)


def _signed_settle(result: ResidualVibration, goal: Any, link: int) -> tuple[np.ndarray, np.ndarray]:
    _v.instance("result", result, ResidualVibration, what="an ocp.ResidualVibration (from ocp.residual_vibration)")
    sim = result.simulation
    model = sim.get_model()
    i = _link_index(link, model.nu)
    goal = _check_goal(goal, model.nu)
    theta = np.asarray(result.final_theta, dtype=float).reshape(-1) if goal is None else goal
    w_static = float(np.asarray(model.tip_deflection(fm.static_equilibrium(model, theta).x)).ravel()[i])
    t = np.asarray(sim.t)
    win = t >= result.duration - 1e-12
    w = np.asarray(sim.tip_deflection)[win, i]
    return t[win] - result.duration, w - w_static


def _period(t: np.ndarray, w: np.ndarray) -> float:
    """Mean period [s] of an oscillation from its zero crossings about the mean; nan if fewer than 2."""
    if t.size < 3:
        return float("nan")
    s = np.signbit(w - np.mean(w))
    crossings = np.flatnonzero(s[1:] != s[:-1])
    if crossings.size < 2:
        return float("nan")
    return 2.0 * (t[crossings[-1]] - t[crossings[0]]) / (crossings.size - 1)


def _link_index(link: Any, n: int) -> int:
    link = _v.integer("link", link, low=-1, high=n)
    if link == 0:
        raise ValueError(f"link must be 1..{n} or -1 (the last link), got 0")
    return n - 1 if link == -1 else link - 1


def compare_moves(results: Mapping[str, ResidualVibration], *, goal: Any = None, link: int = -1,
                  reference: str | None = None, torque_limit: Any = None, fig: Any = None,
                  title: str | None = None, floor: float = 1e-12, envelope: float | None = None) -> Any:
    """Figure comparing moves: torques, tip deflections, and the settle window of each link on a log scale.

    Parameters
    ----------
    results : mapping of str to ResidualVibration
        ``{move name: ocp.residual_vibration(model, profile, duration, settle, goal=goal)}``,
        in the order the moves are to be drawn; every evaluation on the same
        model, move time and settle window.  Each move has its fixed colour
        (:func:`move_colour`); ``"ocp"`` is labelled ``"optimised (OCP)"``.
    goal : array_like (N,), optional
        Goal shaft angles [rad]: the settle-window deflection is measured
        about the static equilibrium there.  Pass the ``goal`` given to
        :func:`ocp.residual_vibration`, so that the dashed peaks match its
        ``peak_tip_deflection``; default each move's final shaft angles.
    link : int
        Link whose residual the title compares, 1..N or -1 (the last link).
    reference : str, optional
        Move the residuals are compared with (ratios in the legend and the
        title); default ``"unshaped"`` when there is such a move, else the
        first one.
    torque_limit : float or array_like (N,), optional
        Torque bound of each joint [N m] (> 0; ``inf``: none), drawn as black
        lines at ``+-limit`` in the torque panel, in the joint's line style.
    fig : matplotlib.figure.Figure, optional
        Draw into this (empty) figure; default a new one with constrained
        layout.
    title : str, optional
        Figure title; default one that names the reference and the ratios.
    floor : float
        Smallest deflection drawn on the log scale [m] (> 0; zeros are
        clipped to it).
    envelope : float, optional
        Width [s] of the running maximum drawn as the settle-window envelope;
        default two periods of the reference move's residual oscillation
        (at least a fiftieth, at most a quarter of the window); 0 draws the
        raw ``|w|`` only.

    Returns
    -------
    matplotlib.figure.Figure
        With ``2 + N`` axes (``fig.axes``): torques, tip deflections, then
        the settle window of links 1..N.
    """
    import matplotlib.pyplot as plt
    from scipy.ndimage import maximum_filter1d

    results = _check_results(results)
    first = next(iter(results.values()))
    model = first.simulation.get_model()
    n = model.nu
    i = _link_index(link, n)
    goal = _check_goal(goal, n)
    if reference is None:
        reference = "unshaped" if "unshaped" in results else next(iter(results))
    _v.instance("reference", reference, str, what="a move name (str) or None")
    if reference not in results:
        raise ValueError(f"reference must be one of the moves {list(results)}, got {reference!r}")
    if torque_limit is not None:
        torque_limit = _v.real_array("torque_limit", torque_limit, (n,), low=0.0, low_inclusive=False,
                                     finite=False, broadcast_scalar=True, shape_text=f"a number or ({n},) [N m]")
        if not np.any(np.isfinite(torque_limit)):
            torque_limit = None                      # no bound to draw
    if title is not None:
        _v.instance("title", title, str, what="a str or None")
    floor = _v.positive("floor", floor)
    if envelope is not None:
        envelope = _v.real("envelope", envelope, low=0.0)
    if fig is not None:
        from matplotlib.figure import FigureBase

        _v.instance("fig", fig, FigureBase, what="a matplotlib Figure or SubFigure or None")
    if envelope is None:
        period = _period(*_signed_settle(results[reference], goal, link))
        width = first.settle / 50 if not np.isfinite(period) else min(max(2 * period, first.settle / 50),
                                                                       first.settle / 4)
    else:
        width = float(envelope)
    if fig is None:
        fig = plt.figure(figsize=(10.0, 5.0 + 2.4 * n), layout="constrained")
    axs = fig.subplots(2 + n, 1)
    ax_tau, ax_tip, ax_logs = axs[0], axs[1], axs[2:]
    colours = _colours(list(results))
    ratios: dict[str, float] = {}
    for name, r in results.items():
        colour, label = colours[name], move_label(name)
        sim = r.simulation
        t = np.asarray(sim.t)
        u = np.asarray(sim.u)
        tips = np.asarray(sim.tip_deflection)
        for j in range(u.shape[1]):
            ax_tau.plot(t, u[:, j], _JOINT_STYLES[j % len(_JOINT_STYLES)], color=colour,
                        label=f"{label}, $\\tau_{j + 1}$")
        for j in range(n):
            ax_tip.plot(t, 1e3 * tips[:, j], _JOINT_STYLES[j % len(_JOINT_STYLES)], color=colour, lw=1.0,
                        label=f"{label}, link {j + 1}")
        peaks = np.asarray(r.peak_tip_deflection, dtype=float)
        ref_peaks = np.asarray(results[reference].peak_tip_deflection, dtype=float)
        ratios[name] = peaks[i] / ref_peaks[i] if ref_peaks[i] > 0 else np.nan
        for j, ax_log in enumerate(ax_logs):
            ts, w = settle_deflection(r, goal, j + 1)
            text = f"{label}: peak {1e3 * peaks[j]:.2g} mm"
            if name != reference and ref_peaks[j] > 0:
                text += f" ({100 * peaks[j] / ref_peaks[j]:.2g} % of {move_label(reference)})"
            w = np.maximum(w, floor)
            n_win = int(round(width / (ts[1] - ts[0]))) if width > 0 and ts.size > 1 else 0
            if n_win >= 2:
                ax_log.semilogy(ts, 1e3 * w, color=colour, lw=0.4, alpha=0.3)
                w = maximum_filter1d(w, size=n_win, mode="nearest")
            ax_log.semilogy(ts, 1e3 * w, color=colour, lw=1.2, label=text)
            ax_log.axhline(1e3 * max(peaks[j], floor), color=colour, ls="--", lw=0.8)
    if torque_limit is not None:
        for j, lim in enumerate(torque_limit):
            if not np.isfinite(lim):
                continue
            style = _JOINT_STYLES[j % len(_JOINT_STYLES)]
            ax_tau.axhline(lim, color="k", ls=style, lw=0.9, alpha=0.7, label=f"limit $|\\tau_{j + 1}|$ = {lim:g} N m")
            ax_tau.axhline(-lim, color="k", ls=style, lw=0.9, alpha=0.7)
    duration = first.duration
    outside = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "fontsize": "small"}
    for ax in (ax_tau, ax_tip):
        ax.axvline(duration, color="k", lw=0.6)
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("time t [s] (vertical line: end of the move)")
        ax.legend(**outside)
    ax_tau.set_ylabel("torque [N m]")
    ax_tau.set_title("joint torques (colour: move, line style: joint"
                     + ("; black: the limits)" if torque_limit is not None else ")"), fontsize="medium")
    ax_tip.set_ylabel("tip deflection [mm]")
    ax_tip.set_title("tip deflection during the move and after it (line style: link)", fontsize="medium")
    for j, ax_log in enumerate(ax_logs):
        lines = [ln for ln in ax_log.lines if not ln.get_label().startswith("_")]
        lowest = min((float(np.min(ln.get_ydata())) for ln in lines), default=np.inf)
        ax_log.set_xlabel("time after the move [s]")
        ax_log.set_ylabel(f"|tip deflection $-$ static|,\nlink {j + 1} [mm]")
        ax_log.set_title(f"settle window, link {j + 1}: "
                         + (f"envelope (max over {1e3 * width:.3g} ms)" if width > 0 else "raw") + ", dashed: peak",
                         fontsize="medium")
        ax_log.grid(True, alpha=0.3)
        if np.isfinite(lowest):         # the envelopes, not the faint dips of the raw values, set the range
            ax_log.set_ylim(bottom=max(lowest / 10, 1e3 * floor))
        ax_log.legend(**outside)
    if title is None:
        ref = move_label(reference)
        others = [f"{move_label(k)} {100 * v:.2g} %" for k, v in ratios.items() if k != reference]
        title = f"residual vibration (peak, link {i + 1}) relative to {ref}: " + ", ".join(others) \
            if others else f"residual vibration of {ref}"
    fig.suptitle(title, fontsize="medium")
    return fig
