"""The one judge of a move: the settle window of a full-model simulation.

:func:`settle_measure` reads a simulation of the full model (open or closed
loop) over a move and a settle window after it and reports how far the arm is
from resting at the static equilibrium it should end in; every figure has one
definition here (:class:`ResidualVibration`).  :func:`residual_vibration`
simulates a torque profile open loop on the fast accurate integrator
(``flexmanip.simulate`` with ``accuracy=``, Radau IIA in C where it compiles)
and measures it; :mod:`ocp.verification`, the servo and the MPC use the same
measure (``benchmarks/check_integrators.py`` measures its time and agreement
with a tight CVODES run).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import casadi as ca
import numpy as np

import flexmanip as fm
from flexmanip import _validate as _v
from flexmanip.plot_axes import panels, returned

__all__ = ["ResidualVibration", "residual_vibration", "settle_measure", "simulate_move", "JUDGE_ACCURACY",
           "FIRST_PASS_ACCURACY", "SLACK", "MAX_PASSES"]

#: wanted relative error of the judge's figures (of the largest peak residual tip deflection); delivered
#: within a factor of 3 on the reference problem's moves (benchmarks/check_integrators.py)
JUDGE_ACCURACY = 3e-4

#: accuracy (``fm.simulate(accuracy=...)``, relative to the move's own tip deflection) of the judge's
#: first simulation; a residual far smaller than the move's deflection is then simulated again, tighter.
#: Chosen so that the first run resolves an optimised move's residual well enough for the second to be
#: the last, and a poorly damped move needs no second (benchmarks/check_integrators.py prints the runs)
FIRST_PASS_ACCURACY = 3e-6

#: a run is accurate enough when its error is within this factor of the wanted one (as the integrators'
#: accuracy, ``flexmanip.integrators.selection``)
SLACK = 3.0

#: runs of the move at most (each from the residual the last one found)
MAX_PASSES = 4


@dataclass
class ResidualVibration:
    """What a move leaves in the settle window ``[duration, duration + settle]`` (:func:`settle_measure`).

    All deviations are taken from the static equilibrium at the goal shaft
    angles (``flexmanip.static_equilibrium(model, goal)``), over the
    simulation's samples in the window.

    Attributes
    ----------
    peak_tip_deflection : numpy.ndarray (N,)
        ``max |w_tip,i - w_tip,i(static)|`` per link over the window [m].
    residual_energy : float
        Largest over the window of the kinetic energy plus the elastic and
        torsional energy about the static configuration at the same shaft
        angles [J] (zero for a perfect rest-to-rest move).
    end_effector_error : float
        Largest distance of the end effector from its static goal position
        over the window [m].
    final_theta : numpy.ndarray (N,)
        Shaft angles at the end of the window [rad].
    simulation : flexmanip.SimulationResult
        The simulation (move and settle window).
    success : bool
        The simulation succeeded and reached the end of the window.
    duration : float
        End of the move [s].
    settle : float
        Length of the settle window [s].
    final_end_effector_error : float
        Distance of the end effector from its static goal position at the
        end of the window [m] (what a servo leaves once settled).
    peak_torque : numpy.ndarray (N,)
        ``max |u_i|`` over the whole simulation, move included [N m].
    window : dict
        The window's samples behind the figures: ``t``, ``tip`` (n, N),
        ``end_effector`` (n,), ``energy`` (n,) (what :meth:`to_pandas` tabulates).
    """

    peak_tip_deflection: np.ndarray
    residual_energy: float
    end_effector_error: float
    final_theta: np.ndarray
    simulation: Any = field(repr=False)
    success: bool
    duration: float
    settle: float
    final_end_effector_error: float = math.nan
    peak_torque: np.ndarray = field(default_factory=lambda: np.zeros(0))
    window: dict = field(default_factory=dict, repr=False)

    def summary(self) -> str:
        """One line: peak tip deflections, residual energy and end-effector errors."""
        tips = ", ".join(f"{v:.3e}" for v in self.peak_tip_deflection)
        return (f"peak tip deflection [m]: {tips}; residual energy: {self.residual_energy:.3e} J; "
                f"end-effector error: {self.end_effector_error:.3e} m (max), "
                f"{self.final_end_effector_error:.3e} m (end)")

    def to_pandas(self) -> "Any":
        """The settle window as a pandas DataFrame, time as the index.

        Columns: ``tip_deflection_error_1..N`` (``w_tip,i - w_tip,i(static)``)
        [m], ``end_effector_error`` [m] and ``residual_energy`` [J], one row
        per sample of the window (their maxima are the attributes).

        Returns
        -------
        pandas.DataFrame
            Index ``t`` [s].
        """
        from flexmanip._optional import require_pandas

        pd = require_pandas("ResidualVibration.to_pandas()")
        w = self.window
        t = np.asarray(w.get("t", np.zeros(0)))
        tips = np.asarray(w.get("tip", np.zeros((t.size, self.peak_tip_deflection.size))))
        data = {f"tip_deflection_error_{i + 1}": tips[:, i] for i in range(tips.shape[1])}
        data["end_effector_error"] = np.asarray(w.get("end_effector", np.zeros(t.size)))
        data["residual_energy"] = np.asarray(w.get("energy", np.zeros(t.size)))
        return pd.DataFrame(data, index=pd.Index(t, name="t"))

    def plot(self, ax: Any = None, fig: Any = None) -> Any:
        """Plot the settle window: tip-deflection errors, end-effector error, residual energy.

        Parameters
        ----------
        ax : sequence of 3 matplotlib Axes, optional
            Where to draw (one per panel).
        fig : matplotlib.figure.Figure, optional
            A figure to add the panels to (not with ``ax``).

        Returns
        -------
        numpy.ndarray of Axes
            The three panels.
        """
        _, axes = panels(3, ax=ax, fig=fig)
        w = self.window
        t = np.asarray(w.get("t", np.zeros(0)))
        tips = np.asarray(w.get("tip", np.zeros((t.size, 0))))
        for i in range(tips.shape[1]):
            axes[0].plot(t, tips[:, i], label=f"link {i + 1}")
        axes[0].set_ylabel("tip deflection\nerror [m]")
        if tips.shape[1]:
            axes[0].legend(loc="upper right")
        axes[1].plot(t, np.asarray(w.get("end_effector", np.zeros(t.size))))
        axes[1].set_ylabel("end-effector\nerror [m]")
        axes[2].plot(t, np.asarray(w.get("energy", np.zeros(t.size))))
        axes[2].set_ylabel("residual\nenergy [J]")
        axes[2].set_xlabel("t [s]")
        return returned(axes)


def settle_measure(plant: fm.FlexibleManipulator, sim: fm.SimulationResult, goal: Any, duration: float,
                   settle: "float | None" = None) -> ResidualVibration:
    """Measure the settle window of a full-model simulation: the one definition of every residual figure.

    Parameters
    ----------
    plant : FlexibleManipulator
        The model ``sim`` was run on (the full model).
    sim : flexmanip.SimulationResult
        A simulation over the move and the window after it (open or closed loop).
    goal : array_like (N,) or None
        Goal shaft angles [rad]: the deviations are from the static equilibrium
        there.  None: the shaft angles at the end of the window (the measure is
        then about the equilibrium the arm settles to).
    duration : float
        End of the move [s]: the window starts there.
    settle : float, optional
        Length of the window [s] (> 0); default up to the end of ``sim``.
        ``success`` needs ``sim`` to reach ``duration + settle``.

    Returns
    -------
    ResidualVibration
        Peaks over the window's samples (take ``sim`` on a fine enough grid);
        NaN figures and ``success=False`` if ``sim`` never reached the window.
    """
    _v.instance("plant", plant, fm.FlexibleManipulator, what="a flexmanip.FlexibleManipulator")
    _v.instance("sim", sim, fm.SimulationResult, what="a flexmanip.SimulationResult")
    duration = _v.duration("duration", duration)
    if goal is not None:
        goal = _v.angles("goal", goal, plant.nu)
    tt = np.asarray(sim.t, dtype=float)
    X = np.asarray(sim.x, dtype=float)
    if X.ndim != 2 or X.shape[1] != plant.nx:
        raise ValueError(f"sim: its states have {X.shape[-1]} columns, the plant has nx = {plant.nx}")
    end = (float(tt[-1]) if tt.size else duration) if settle is None else duration + _v.duration("settle", settle)
    U = np.asarray(sim.u, dtype=float).reshape(tt.size, -1)
    peak_torque = np.abs(U).max(axis=0) if tt.size else np.full(plant.nu, np.nan)
    win = _in_window(tt, duration, end)
    if not np.any(win):
        nan = np.full(plant.nu, np.nan)
        return ResidualVibration(nan, math.nan, math.nan, nan, sim, False, float(duration), end - duration,
                                 math.nan, peak_torque)
    Xw = X[win]
    theta_end = Xw[-1, plant.theta_indices]
    xg = fm.static_equilibrium(plant, theta_end if goal is None else goal).x
    tip_of = _tip_map(plant)
    tips = tip_of(Xw) - tip_of(xg[None, :])[0]
    ee = np.linalg.norm(np.asarray(plant.end_effector(Xw.T)).T - np.asarray(plant.end_effector(xg)).ravel(), axis=1)
    E = np.asarray(_vibration_energy(plant, xg)(Xw.T)).ravel()
    return ResidualVibration(
        peak_tip_deflection=np.abs(tips).max(axis=0),
        residual_energy=float(E.max()),
        end_effector_error=float(ee.max()),
        final_theta=theta_end.copy(),
        simulation=sim,
        success=bool(sim.success) and float(tt[-1]) >= end - 1e-9,
        duration=float(duration), settle=float(end - duration),
        final_end_effector_error=float(ee[-1]),
        peak_torque=peak_torque,
        window={"t": tt[win], "tip": tips, "end_effector": ee, "energy": E})


def simulate_move(model: fm.FlexibleManipulator, t: np.ndarray, profile: Any, x0: np.ndarray,
                  residual_of: Callable[[fm.SimulationResult], float], *, accuracy: "float | None" = None,
                  integrator: str = "auto", rtol: "float | None" = None, atol: "float | None" = None,
                  window: "float | None" = None) -> fm.SimulationResult:
    """The judge's simulation of a move on the full model (open loop), accurate in the residual it reads.

    A residual is a small remainder of the move's deflection, so the simulation
    error the judge can afford is ``accuracy * residual``, a fraction
    ``accuracy * residual / peak`` of the run's largest tip deflection ``peak``
    (what ``fm.simulate(accuracy=...)`` controls).  The move is simulated at
    :data:`FIRST_PASS_ACCURACY`, then again at the accuracy the residual it found
    needs, until a run's error is within :data:`SLACK` of that (at most
    :data:`MAX_PASSES` runs).  With a settle ``window`` (torque held, arm near
    rest) the window is integrated from the move's end by the exponential
    integrator (``flexmanip.integrators.exponential``, exact for the linearised
    dynamics), its step halved until two steps agree on the residual within
    :data:`SLACK` of ``accuracy``; where that integrator is not compiled (yet)
    or does not settle, the move's integrator runs through the window.  A
    failed run of the automatically chosen integrator is repeated with CVODES,
    so that an integrator failure does not judge the move.

    Parameters
    ----------
    model : FlexibleManipulator
        The full model.
    t : numpy.ndarray
        Output times [s].
    profile : TorqueProfile
        The torque.
    x0 : numpy.ndarray (nx,)
        Initial state.
    residual_of : callable
        ``residual_of(sim) -> float``: the residual figure [m] the accuracy refers to.
    accuracy : float, optional
        Wanted relative error of that figure; default :data:`JUDGE_ACCURACY`.
    integrator : str
        ``"auto"`` or a named integrator (a named one runs through the window too).
    rtol, atol : float, optional
        Expert tolerances of a named integrator instead of ``accuracy`` (one run).
    window : float, optional
        Start of a settle window [s], one of ``t``: the torque is ``profile(window)``
        from there on and the samples after it are evenly spaced.

    Returns
    -------
    flexmanip.SimulationResult
        With ``metadata["judge_passes"]`` (runs of the move) and
        ``metadata["window_integrator"]`` (``"exponential"``, the move's
        integrator, or None without a window).
    """
    from flexmanip.integrators import ACCURACY_RANGE, exponential

    def run(tt: np.ndarray, x_start: np.ndarray, prof: Any, **kw: Any) -> fm.SimulationResult:
        sim = fm.simulate(model, tt, prof, x0=x_start, integrator=integrator, max_num_steps=1_000_000, **kw)
        if not sim.success and integrator == "auto" and sim.metadata.get("integrator") != "cvodes":
            retry = fm.simulate(model, tt, prof, x0=x_start, integrator="cvodes", max_num_steps=1_000_000, **kw)
            if retry.success or retry.t.size > sim.t.size:
                sim = retry
        return sim

    if rtol is not None or atol is not None:
        sim = run(t, x0, profile, rtol=rtol, atol=atol)
        sim.metadata.update(judge_passes=1, window_integrator=None if window is None else sim.metadata["integrator"])
        return sim
    wanted = (JUDGE_ACCURACY if accuracy is None
              else _v.real("accuracy", accuracy, low=0.0, low_inclusive=False, high=1.0))
    t = np.asarray(t, dtype=float)
    if window is not None:
        window = _v.real("window", window)
    k0, split = _window_split(t, window)
    fns = exponential.functions(model) if split and integrator == "auto" else None
    u_hold = np.asarray(profile(window), dtype=float).ravel() if split else None
    dt, n = (float(t[-1] - t[k0]) / (t.size - 1 - k0), t.size - 1 - k0) if split else (0.0, 0)

    def with_window(move: fm.SimulationResult, guess: fm.SimulationResult, goal: float
                    ) -> tuple[fm.SimulationResult, Any]:
        """The move followed by its window: exponential, else the move's integrator from the move's end."""
        def figure(Xw: np.ndarray) -> np.ndarray:      # the residual the accuracy refers to, on these states
            return np.array([residual_of(_joined(model, move, t[k0:], Xw, u_hold))])

        win = exponential.settle_window(fns, move.x[-1], u_hold, dt, n, figure, max(SLACK * goal, 1e-300))
        if win.success:
            return _joined(model, move, t[k0:], win.x, u_hold), win
        scale = max(float(np.max(np.abs(guess.tip_deflection[k0:]))), 1e-300)   # the window's own tip scale
        tail = run(t[k0:], move.x[-1], profile,
                   accuracy=min(max(a * peak / scale, ACCURACY_RANGE[0]), ACCURACY_RANGE[1]))
        return _joined(model, move, t[k0:], tail.x, u_hold, tail), win

    a, passes, win, floor = FIRST_PASS_ACCURACY, 0, None, ACCURACY_RANGE[0]
    while True:
        passes += 1
        if fns is not None:
            move = run(t[:k0 + 1], x0, profile, accuracy=a)
            if not move.success:
                sim = move
                break
            # the residual's estimate: the window linearised once, at the move's end
            linear = exponential.near_rest(fns, move.x[-1], u_hold, dt, n, n * dt)
            if np.all(np.isfinite(linear)):
                sim = _joined(model, move, t[k0:], linear, u_hold)
            else:                           # not near rest: the move's integrator runs through the window
                fns = None
        if fns is None:
            sim = move = run(t, x0, profile, accuracy=a)
        if not sim.success:
            break
        peak = float(np.max(np.abs(move.tip_deflection), initial=0.0))
        goal = wanted * float(residual_of(sim))
        if not (np.isfinite(goal) and peak > 0):
            break
        done = a * peak <= SLACK * goal or passes >= MAX_PASSES or a <= floor
        if done and fns is not None:        # the window itself; its residual confirms the estimate or not
            sim, win = with_window(move, sim, goal)
            goal_final = wanted * float(residual_of(sim))
            done = (not sim.success or not np.isfinite(goal_final) or a * peak <= SLACK * goal_final
                    or passes >= MAX_PASSES or a <= floor)
            goal = goal_final
        if done:
            break
        a = max(goal / peak, floor)
    sim.metadata["judge_passes"] = passes
    sim.metadata.setdefault("window_integrator", sim.metadata.get("integrator") if split else None)
    if win is not None:
        sim.metadata.update(window_message=win.message, window_step=win.step, window_steps=win.steps)
    return sim


def _window_split(t: np.ndarray, window: "float | None") -> tuple[int, bool]:
    """Index of the window's first sample in ``t`` and whether the window can be integrated on its own
    (a sample at its start, evenly spaced samples after it, and at least two of them)."""
    if window is None:
        return t.size - 1, False
    k0 = int(np.searchsorted(t, float(window) - 1e-12))
    if k0 >= t.size - 1 or abs(t[k0] - float(window)) > 1e-12 * max(1.0, abs(float(window))):
        return t.size - 1, False
    d = np.diff(t[k0:])
    return k0, bool(d.size and np.all(d > 0) and np.ptp(d) <= 1e-9 * d.mean())


def _joined(model: fm.FlexibleManipulator, move: fm.SimulationResult, tw: np.ndarray, Xw: np.ndarray,
            u_hold: np.ndarray, tail: "fm.SimulationResult | None" = None) -> fm.SimulationResult:
    """The move's simulation followed by the window's states ``Xw`` at ``tw`` (``tw[0]`` = the move's end)."""
    n = min(Xw.shape[0], tw.size) if tail is None else tail.t.size
    finite = np.all(np.isfinite(Xw[:n]), axis=1)
    n = int(np.argmin(finite)) if not np.all(finite) else n
    t_all = np.concatenate([move.t, tw[1:n]])
    X_all = np.vstack([move.x, Xw[1:n]])
    U_all = np.vstack([np.asarray(move.u).reshape(move.t.size, -1), np.tile(u_hold, (max(n - 1, 0), 1))])
    ok = n == tw.size and (tail is None or tail.success)
    stats = dict(move.stats)
    meta = dict(move.metadata, window_integrator="exponential" if tail is None else tail.metadata.get("integrator"))
    if tail is not None:
        stats["nsteps"] = int(stats.get("nsteps", 0)) + int(tail.stats.get("nsteps", 0))
    status = "success" if ok else (tail.status if tail is not None and not tail.success else "step_failure")
    message = (f"{move.message}; settle window t = {tw[0]:g}..{tw[-1]:g} s "
               + ("with the exponential integrator" if tail is None else f"with {meta['window_integrator']}")
               + ("" if ok else f" stopped at t = {t_all[-1]:g} s"
                  + (f" ({tail.message})" if tail is not None else " (the state became non-finite)")))
    return fm.SimulationResult(t_all, X_all, U_all, move.state_names, move.params, ok, status, message, stats, meta,
                               model=model)


def residual_vibration(model: fm.FlexibleManipulator, profile: Any, duration: float, settle: float = 1.0, *,
                       goal: Any = None, x0: Any = None, accuracy: "float | None" = None, integrator: str = "auto",
                       rtol: "float | None" = None, atol: "float | None" = None,
                       samples_per_second: int = 2000) -> ResidualVibration:
    """Simulate a move open loop on ``model`` and measure the vibration left after it (:func:`settle_measure`).

    Parameters
    ----------
    model : FlexibleManipulator
        The full (evaluation) model.
    profile : TorqueProfile
        Joint torques; after ``duration`` they are held at ``profile(duration)``.
    duration : float
        End of the move [s] (> 0).
    settle : float
        Length of the window after the move [s] (> 0).
    goal : array_like (N,), optional
        Goal shaft angles [rad] for the reference equilibrium; default: the
        shaft angles reached at the end of the window (the measure is then
        about the equilibrium the arm settles to).
    x0 : array_like (nx,), optional
        Initial state; default the static equilibrium at zero shaft angles.
    accuracy : float, optional
        Wanted relative error of the largest peak residual tip deflection
        (default :data:`JUDGE_ACCURACY`); the package picks the simulation's
        accuracy from it (:func:`simulate_move`).
    integrator : str
        ``"auto"`` (the package's choice) or one of ``flexmanip.integrators.INTEGRATORS``.
    rtol, atol : float, optional
        Expert tolerances of a named integrator (instead of ``accuracy``).
    samples_per_second : int
        Output rate in the settle window [1/s] (>= 10, as the closed-loop residuals; the peaks are taken
        over the samples).

    Returns
    -------
    ResidualVibration
    """
    _v.instance("model", model, fm.FlexibleManipulator, what="a flexmanip.FlexibleManipulator")
    _v.callable_("profile", profile, signature="(a torque profile t -> (nu,))")
    if not fm.profiles.has_expression(profile):
        raise TypeError(f"profile: {type(profile).__name__} has no casadi_expr(t), so the judge cannot integrate "
                        "it exactly; give the class a casadi_expr (the torque as a CasADi expression of the "
                        "time symbol), or pass its samples as flexmanip.PiecewiseLinear / PiecewiseCubic")
    duration = _v.duration("duration", duration)
    settle = _v.duration("settle", settle)
    if rtol is not None:
        rtol = _v.positive("rtol", rtol)
    if atol is not None:
        atol = _v.positive("atol", atol)
    samples_per_second = _v.integer("samples_per_second", samples_per_second, low=10, high=10**6)
    _v.sample_count("settle", settle * samples_per_second, hint="settle * samples_per_second")
    _v.sample_count("duration", duration * 200, hint="200 samples per second of the move")
    if goal is not None:
        goal = _v.angles("goal", goal, model.nu)
    if x0 is not None:
        x0 = _v.real_array("x0", x0, (model.nx,), shape_text=f"({model.nx},) (model.nx)")
    u_end = _v.real_array("profile(duration)", profile(duration), (model.nu,),
                          shape_text=f"({model.nu},) (one torque per joint, model.nu)")
    held = _held(profile, duration, u_end)
    if x0 is None:
        x0 = fm.static_equilibrium(model, np.zeros(model.nu)).x
    n_move = max(int(duration * 200), 20)
    n_settle = max(int(settle * samples_per_second), 20)
    t = np.concatenate([np.linspace(0.0, duration, n_move + 1)[:-1],
                        np.linspace(duration, duration + settle, n_settle + 1)])
    sim = simulate_move(model, t, held, x0, _peak_residual(model, goal, duration, settle), accuracy=accuracy,
                        integrator=integrator, rtol=rtol, atol=atol, window=duration)
    return settle_measure(model, sim, goal, duration, settle)


def _peak_residual(model: fm.FlexibleManipulator, goal: "np.ndarray | None", duration: float,
                   settle: float) -> Callable[[fm.SimulationResult], float]:
    """``sim -> max_i peak_tip_deflection_i`` of :func:`settle_measure` without its other figures
    (the residual the judge's accuracy refers to; evaluated once per pass and window step)."""
    tips = _tip_map(model)
    static: dict[tuple, np.ndarray] = {}

    def figure(sim: fm.SimulationResult) -> float:
        tt, X = np.asarray(sim.t), np.asarray(sim.x)
        win = _in_window(tt, duration, duration + settle)
        if not np.any(win):
            return math.nan
        Xw = X[win]
        theta = tuple(np.asarray(Xw[-1, model.theta_indices] if goal is None else goal, dtype=float))
        if theta not in static:
            static[theta] = tips(fm.static_equilibrium(model, np.array(theta)).x[None, :])[0]
        return float(np.max(np.abs(tips(Xw) - static[theta])))

    return figure


def _in_window(tt: np.ndarray, start: float, end: float) -> np.ndarray:
    """The samples of the settle window ``[start, end]`` (to round-off)."""
    return (tt >= start - 1e-12) & (tt <= end + 1e-12)


def _tip_map(model: fm.FlexibleManipulator) -> Callable[[np.ndarray], np.ndarray]:
    """``X (n, nx) -> tip deflections (n, N)``: a matrix product where they are linear in the state
    (the finite-element links' nodal deflections), else the model's function (kept per model)."""
    def build() -> Callable[[np.ndarray], np.ndarray]:
        x = model.symbols()["x"]
        jac = ca.jacobian(model.tip_deflection(x), x)
        if ca.depends_on(jac, x):
            return lambda X: np.asarray(model.tip_deflection(X.T)).T
        C = np.asarray(ca.evalf(jac))
        c0 = np.asarray(model.tip_deflection(np.zeros(model.nx))).ravel()
        return lambda X: X @ C.T + c0

    return model.cache.get("evaluation.tip_map", build)


def _vibration_energy(model: fm.FlexibleManipulator, xg: np.ndarray) -> ca.Function:
    """``T(x) + V(q_th, free) - V(q_th, free_static)``: kinetic plus the elastic and
    torsional energy about the static configuration at the same shaft angles (kept per model)."""
    def build() -> ca.Function:
        s = model.symbols()
        x, q, qg = s["x"], s["q"], ca.SX.sym("qg", model.nq)
        free = [i for i in range(model.nq) if i not in model.theta_indices]
        V = ca.Function("V", [q], [s["V"]])
        q_ref = ca.SX(q)
        if free:
            q_ref[free] = qg[free]
        return ca.Function("vibration_energy", [x, qg], [s["T"] + V(q) - V(q_ref)])

    f = model.cache.get("evaluation.vibration_energy", build)
    qg = np.asarray(xg[: model.nq], dtype=float)
    return lambda X: f(X, qg)


def _held(profile: Any, duration: float, u_end: np.ndarray) -> Any:
    """``profile`` up to ``duration`` and ``u_end`` after it, exactly.

    Piecewise profiles stay piecewise (cut at ``duration``: they hold their last knot's value), so
    that every integrator sees their knots (Radau ends its steps on them); other profiles are wrapped.
    """
    P = fm.profiles
    if isinstance(profile, (P.PiecewiseConstant, P.PiecewiseLinear, P.PiecewiseCubic)) \
            and type(profile) in (P.PiecewiseConstant, P.PiecewiseLinear, P.PiecewiseCubic):
        tk = np.asarray(profile.times, dtype=float)
        if tk[-1] <= duration:
            return profile
        keep = tk < duration
        times = np.append(tk[keep], duration)
        if isinstance(profile, P.PiecewiseConstant):
            values = np.vstack([np.asarray(profile.values)[keep], u_end])
            return P.PiecewiseConstant(times, values)
        values = np.vstack([np.asarray(profile.values)[keep], u_end])
        if isinstance(profile, P.PiecewiseLinear):
            return P.PiecewiseLinear(times, values)
        # the cubic on the cut interval is the Hermite cubic of its end values and slopes
        k = int(np.searchsorted(tk, duration, side="right")) - 1
        y0, y1 = np.asarray(profile.values)[k:k + 2]
        m0, m1 = np.asarray(profile.slopes)[k:k + 2]
        h, s_ = tk[k + 1] - tk[k], duration - tk[k]
        x = s_ / h
        slope = (m0 * (1 - 4 * x + 3 * x**2) + m1 * (3 * x**2 - 2 * x)) + (y1 - y0) / h * (6 * x - 6 * x**2)
        slopes = np.vstack([np.asarray(profile.slopes)[keep], slope])
        return P.PiecewiseCubic(times, values, slopes)
    return _Held(profile, duration, u_end)


class _Held(fm.profiles.TorqueProfile):
    """A profile up to ``t_end`` and its value at ``t_end`` afterwards."""

    def __init__(self, inner: Any, t_end: float, u_end: np.ndarray) -> None:
        self.inner, self.t_end, self.u_end, self.nu = inner, t_end, u_end, u_end.size

    def __call__(self, t: float) -> np.ndarray:
        if t >= self.t_end:
            return self.u_end.copy()
        return _v.real_array("profile(t)", self.inner(t), (self.nu,), finite=False, allow_nan=True,
                             shape_text=f"({self.nu},) (one torque per joint)")

    def casadi_expr(self, t: ca.SX) -> ca.SX:    # the inner profile has one (residual_vibration checks)
        return ca.if_else(t >= self.t_end, ca.DM(self.u_end), self.inner.casadi_expr(t))

    def __repr__(self) -> str:
        return f"Held({self.inner!r} until {self.t_end} s)"
