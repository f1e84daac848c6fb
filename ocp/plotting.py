"""Figures that compare rest-to-rest moves on the full model.

:func:`compare_moves` takes the :func:`ocp.residual_vibration` evaluations of
several moves (each holds the full-model simulation of the move and of the
settle window after it) and draws, one colour per move in every panel:

1. the joint torques, one line per move and joint (the joints told apart by
   the line style), every line in the legend;
2. the tip deflection of a link over the move and the settle window [mm];
3. the settle window on a log scale: the envelope (a running maximum) of
   ``|w_tip - w_tip,static|`` about the static equilibrium at the goal, the
   raw values faint behind it, with each move's peak (the number
   :func:`ocp.residual_vibration` reports) as a dashed line and its ratio to
   the reference move in the legend and the title.

The residual vibration a good move leaves (1e-7 m and below) is invisible
next to the deflection during the move (1e-3 m) on a linear scale; panel 3 is
the one that shows it.

Import it as ``from ocp.plotting import compare_moves``.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

import flexmanip as fm

from .evaluation import ResidualVibration

__all__ = ["compare_moves", "settle_deflection"]

_JOINT_STYLES = ("-", "--", ":", "-.")


def _check_results(results: Any) -> dict[str, ResidualVibration]:
    if not isinstance(results, Mapping) or not results:
        raise TypeError("results must be a non-empty mapping {move name: ocp.residual_vibration(...) result}, "
                        f"got {type(results).__name__}")
    out: dict[str, ResidualVibration] = {}
    for name, r in results.items():
        if not isinstance(name, str):
            raise TypeError(f"results: move names must be strings, got {name!r}")
        if not isinstance(r, ResidualVibration):
            raise TypeError(f"results[{name!r}] must be an ocp.ResidualVibration (from ocp.residual_vibration), "
                            f"got {type(r).__name__}")
        out[name] = r
    return out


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
    if not isinstance(result, ResidualVibration):
        raise TypeError(f"result must be an ocp.ResidualVibration, got {type(result).__name__}")
    sim = result.simulation
    model = sim.get_model()
    i = _link_index(link, model.nu)
    theta = np.asarray(result.final_theta if goal is None else goal, dtype=float).reshape(-1)
    if theta.shape != (model.nu,) or not np.all(np.isfinite(theta)):
        raise ValueError(f"goal must be {model.nu} finite shaft angles [rad], got {goal!r}")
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
    if isinstance(link, bool) or not isinstance(link, (int, np.integer)) or not (link == -1 or 1 <= link <= n):
        raise ValueError(f"link must be 1..{n} or -1 (the last link), got {link!r}")
    return n - 1 if link == -1 else int(link) - 1


def compare_moves(results: Mapping[str, ResidualVibration], *, goal: Any = None, link: int = -1,
                  reference: str | None = None, fig: Any = None, title: str | None = None,
                  floor: float = 1e-12, envelope: float | None = None) -> Any:
    """Figure comparing moves: torques, tip deflection, and the settle window on a log scale.

    Parameters
    ----------
    results : mapping of str to ResidualVibration
        ``{move name: ocp.residual_vibration(model, profile, duration, settle, goal=goal)}``,
        in the order the moves are to be drawn; every evaluation on the same
        model, move time and settle window.
    goal : array_like (N,), optional
        Goal shaft angles [rad]: the settle-window deflection is measured
        about the static equilibrium there.  Pass the ``goal`` given to
        :func:`ocp.residual_vibration`, so that the dashed peaks match its
        ``peak_tip_deflection``; default each move's final shaft angles.
    link : int
        Link whose tip deflection is drawn, 1..N or -1 (the last link).
    reference : str, optional
        Move the residuals are compared with (ratios in the legend and the
        title); default ``"unshaped"`` when there is such a move, else the
        first one.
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
        With three axes (``fig.axes``): torques, tip deflection, settle window.
    """
    import matplotlib.pyplot as plt
    from scipy.ndimage import maximum_filter1d

    results = _check_results(results)
    first = next(iter(results.values()))
    model = first.simulation.get_model()
    i = _link_index(link, model.nu)
    if reference is None:
        reference = "unshaped" if "unshaped" in results else next(iter(results))
    if reference not in results:
        raise ValueError(f"reference must be one of the moves {list(results)}, got {reference!r}")
    if not (isinstance(floor, (int, float, np.floating)) and np.isfinite(floor) and floor > 0):
        raise ValueError(f"floor must be a finite number > 0 m, got {floor!r}")
    if envelope is not None and not (isinstance(envelope, (int, float, np.floating)) and np.isfinite(envelope)
                                     and envelope >= 0):
        raise ValueError(f"envelope must be a finite width >= 0 s, got {envelope!r}")
    if envelope is None:
        period = _period(*_signed_settle(results[reference], goal, link))
        width = first.settle / 50 if not np.isfinite(period) else min(max(2 * period, first.settle / 50),
                                                                       first.settle / 4)
    else:
        width = float(envelope)
    if fig is None:
        fig = plt.figure(figsize=(10.0, 9.0), layout="constrained")
    elif not hasattr(fig, "subplots"):
        raise TypeError(f"fig must be a matplotlib Figure, got {type(fig).__name__}")
    ax_tau, ax_tip, ax_log = fig.subplots(3, 1)
    colours = plt.rcParams["axes.prop_cycle"].by_key().get("color", [f"C{k}" for k in range(10)])
    ref_peak = float(results[reference].peak_tip_deflection[i])
    ratios: dict[str, float] = {}
    lowest = np.inf
    for k, (name, r) in enumerate(results.items()):
        colour = colours[k % len(colours)]
        sim = r.simulation
        t = np.asarray(sim.t)
        u = np.asarray(sim.u)
        for j in range(u.shape[1]):
            ax_tau.plot(t, u[:, j], _JOINT_STYLES[j % len(_JOINT_STYLES)], color=colour,
                        label=f"{name}, $\\tau_{j + 1}$")
        ax_tip.plot(t, 1e3 * np.asarray(sim.tip_deflection)[:, i], color=colour, lw=1.0, label=name)
        ts, w = settle_deflection(r, goal, link)
        peak = float(r.peak_tip_deflection[i])
        ratios[name] = peak / ref_peak if ref_peak > 0 else np.nan
        label = f"{name}: peak {peak:.2g} m"
        if name != reference:
            label += f" ({100 * ratios[name]:.2g} % of {reference})"
        w = np.maximum(w, floor)
        n_win = int(round(width / (ts[1] - ts[0]))) if width > 0 and ts.size > 1 else 0
        if n_win >= 2:
            ax_log.semilogy(ts, w, color=colour, lw=0.4, alpha=0.3)
            w = maximum_filter1d(w, size=n_win, mode="nearest")
        ax_log.semilogy(ts, w, color=colour, lw=1.2, label=label)
        lowest = min(lowest, float(np.min(w)) if w.size else np.inf)
        ax_log.axhline(max(peak, floor), color=colour, ls="--", lw=0.8)
    duration = first.duration
    for ax in (ax_tau, ax_tip):
        ax.axvline(duration, color="k", lw=0.6)
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("time t [s] (vertical line: end of the move)")
    ax_tau.set_ylabel("torque [N m]")
    ax_tau.set_title("joint torques (one colour per move, line style per joint)")
    outside = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "fontsize": "small"}
    ax_tau.legend(**outside)
    ax_tip.set_ylabel(f"tip deflection, link {i + 1} [mm]")
    ax_tip.set_title("tip deflection during the move and after it")
    ax_tip.legend(**outside)
    ax_log.set_xlabel("time after the move [s]")
    ax_log.set_ylabel(f"|tip deflection - static|, link {i + 1} [m]")
    ax_log.set_title("settle window, log scale: envelope" + (f" (running max over {1e3 * width:.3g} ms)"
                                                             if width > 0 else "") + "; dashed: peak")
    ax_log.grid(True, alpha=0.3)
    if np.isfinite(lowest):         # the envelopes, not the faint dips of the raw values, set the range
        ax_log.set_ylim(bottom=max(lowest / 10, floor))
    ax_log.legend(**outside)
    if title is None:
        others = [f"{n} {100 * v:.2g} %" for n, v in ratios.items() if n != reference]
        title = f"residual vibration (peak, link {i + 1}) relative to {reference}: " + ", ".join(others) \
            if others else f"residual vibration of {reference}"
    fig.suptitle(title, fontsize="medium")
    return fig
