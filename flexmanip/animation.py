"""Animation of the deformed arm from a simulation result (GIF or MP4).

GIFs are written with matplotlib's ``PillowWriter`` (Pillow ships with
matplotlib); ``.mp4`` needs ``ffmpeg`` on the ``PATH``.
"""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np

from .plotting import _check_model_result, auto_exaggeration, exaggerated_state

__all__ = ["animate"]


def animate(model: Any, res: Any, path: str | Path, exaggeration: float | None = None, fps: int = 20,
            max_frames: int = 80, trace: bool = True, dpi: int = 80, ax: Any = None) -> Path:
    """Write an animation of the deformed arm.

    Parameters
    ----------
    model : FlexibleManipulator
        The model of ``res``.
    res : SimulationResult
        At least 2 samples.
    path : str or Path
        Output file, ``.gif`` or ``.mp4``.
    exaggeration : float, optional
        Factor on the deflections (> 0); default
        :func:`flexmanip.plotting.auto_exaggeration`.
    fps : int
        Frames per second of the file, 1..100.
    max_frames : int
        At most this many frames, evenly spaced over the run (>= 2).
    trace : bool
        Draw the path of the tip.
    dpi : int
        Resolution.
    ax : matplotlib.axes.Axes, optional
        Animate in this axes (its figure is kept open, and its size and
        layout are the caller's); default a new 5 x 5 in figure with
        constrained layout, closed after writing.

    Returns
    -------
    Path
        The file written.
    """
    import matplotlib.pyplot as plt
    from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter

    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"path must end in .gif or .mp4, got {str(path)!r}")
    if suffix == ".mp4" and shutil.which("ffmpeg") is None:
        raise ValueError("writing .mp4 needs ffmpeg on the PATH; write a .gif instead")
    if not (isinstance(fps, (int, np.integer)) and 1 <= fps <= 100):
        raise ValueError(f"fps must be an integer in 1..100, got {fps!r}")
    if not (isinstance(max_frames, (int, np.integer)) and max_frames >= 2):
        raise ValueError(f"max_frames must be an integer >= 2, got {max_frames!r}")
    _check_model_result(model, res)
    if len(res.t) < 2:
        raise ValueError("the result needs at least 2 samples to animate")
    if exaggeration is None:
        exaggeration = auto_exaggeration(model, res)
    ks = np.unique(np.linspace(0, len(res.t) - 1, min(max_frames, len(res.t))).round().astype(int))
    states = [exaggerated_state(model, res.x[k], exaggeration) for k in ks]
    shapes = [np.asarray(model.centerline(xe)) for xe in states]
    joints = [np.asarray(model.joint_positions(xe)) for xe in states]
    allxy = np.hstack(shapes)
    pad = 0.05 * max(np.ptp(allxy[0]), np.ptp(allxy[1]), 0.1)

    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(5, 5), layout="constrained")
    elif not hasattr(ax, "plot") or not hasattr(ax, "figure"):
        raise TypeError(f"ax must be a matplotlib Axes, got {type(ax).__name__}")
    else:
        fig = ax.figure
    ax.set_xlim(allxy[0].min() - pad, allxy[0].max() + pad)
    ax.set_ylim(allxy[1].min() - pad, allxy[1].max() + pad)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)
    ax.set_xlabel("X [m]")
    ax.set_ylabel("Y [m]")
    ax.set_title(f"deformed arm (deflections x {exaggeration:g})")
    ax.plot([0.0], [0.0], "k^", ms=8)
    (arm,) = ax.plot([], [], "-", lw=2, color="C0")
    (jts,) = ax.plot([], [], "o", color="C1", ms=5)
    (tip,) = ax.plot([], [], ":", lw=0.8, color="C3")
    label = ax.text(0.02, 0.96, "", transform=ax.transAxes, va="top")

    def frame(n: int) -> tuple:
        xy = shapes[n]
        arm.set_data(xy[0], xy[1])
        jts.set_data(joints[n][0], joints[n][1])
        if trace:
            tip.set_data([s[0, -1] for s in shapes[: n + 1]], [s[1, -1] for s in shapes[: n + 1]])
        label.set_text(f"t = {res.t[ks[n]]:.3f} s")
        return arm, jts, tip, label

    anim = FuncAnimation(fig, frame, frames=len(ks), blit=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = PillowWriter(fps=fps) if suffix == ".gif" else FFMpegWriter(fps=fps)
    try:
        anim.save(str(path), writer=writer, dpi=dpi)
    finally:
        if own:
            plt.close(fig)
    return path
