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
           "FIRST_PASS_ACCURACY"]

#: wanted relative error of the judge's figures (of the largest peak residual tip deflection): on the
#: reference problem's default move it delivers 3e-4 (benchmarks/check_integrators.py)
JUDGE_ACCURACY = 1e-4

#: accuracy (``fm.simulate(accuracy=...)``, relative to the move's own tip deflection) of the judge's
#: first simulation; a residual far smaller than the move's deflection is then simulated again, tighter
FIRST_PASS_ACCURACY = 1e-5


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
    win = (tt >= duration - 1e-12) & (tt <= end + 1e-12)
    if not np.any(win):
        nan = np.full(plant.nu, np.nan)
        return ResidualVibration(nan, math.nan, math.nan, nan, sim, False, float(duration), end - duration,
                                 math.nan, peak_torque)
    Xw = X[win]
    theta_end = Xw[-1, plant.theta_indices]
    xg = fm.static_equilibrium(plant, theta_end if goal is None else goal).x
    tips = np.asarray(plant.tip_deflection(Xw.T)).T - np.asarray(plant.tip_deflection(xg)).ravel()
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
                  integrator: str = "auto", rtol: "float | None" = None, atol: "float | None" = None
                  ) -> fm.SimulationResult:
    """The judge's simulation of a move on the full model (open loop), accurate in the residual it reads.

    A residual is a small remainder of the move's deflection, so the simulation
    error the judge can afford is ``accuracy * residual / peak``, ``peak`` the
    largest tip deflection of the run.  The move is simulated at
    :data:`FIRST_PASS_ACCURACY` (``fm.simulate(accuracy=...)``, relative to
    ``peak``); if that is too loose for the residual it found, it is simulated
    again at the accuracy the residual needs (at most 1e-9).  A failed run of
    the automatically chosen integrator is repeated with CVODES, so that an
    integrator failure does not judge the move.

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
        ``"auto"`` or a named integrator.
    rtol, atol : float, optional
        Expert tolerances of a named integrator instead of ``accuracy`` (one run).

    Returns
    -------
    flexmanip.SimulationResult
        With ``metadata["judge_passes"]``.
    """
    from flexmanip.integrators import ACCURACY_RANGE

    def run(**kw: Any) -> fm.SimulationResult:
        sim = fm.simulate(model, t, profile, x0=x0, integrator=integrator, max_num_steps=1_000_000, **kw)
        if not sim.success and integrator == "auto" and sim.metadata.get("integrator") != "cvodes":
            retry = fm.simulate(model, t, profile, x0=x0, integrator="cvodes", max_num_steps=1_000_000, **kw)
            if retry.success or retry.t.size > sim.t.size:
                sim = retry
        return sim

    if rtol is not None or atol is not None:
        sim = run(rtol=rtol, atol=atol)
        sim.metadata["judge_passes"] = 1
        return sim
    wanted = (JUDGE_ACCURACY if accuracy is None
              else _v.real("accuracy", accuracy, low=0.0, low_inclusive=False, high=1.0))
    sim = run(accuracy=FIRST_PASS_ACCURACY)
    passes = 1
    if sim.success:
        peak = float(np.max(np.abs(sim.tip_deflection), initial=0.0))
        residual = float(residual_of(sim))
        need = wanted * residual / peak if peak > 0 else FIRST_PASS_ACCURACY
        if np.isfinite(need) and need < FIRST_PASS_ACCURACY:
            sim = run(accuracy=max(need, ACCURACY_RANGE[0]))
            passes = 2
    sim.metadata["judge_passes"] = passes
    return sim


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
    sim = simulate_move(model, t, held, x0, lambda s: float(np.max(settle_measure(
        model, s, goal, duration, settle).peak_tip_deflection)), accuracy=accuracy, integrator=integrator,
        rtol=rtol, atol=atol)
    return settle_measure(model, sim, goal, duration, settle)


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

    def casadi_expr(self, t: ca.SX) -> ca.SX:
        if hasattr(self.inner, "casadi_expr"):
            return ca.if_else(t >= self.t_end, ca.DM(self.u_end), self.inner.casadi_expr(t))
        raise TypeError("profile has no casadi_expr")

    def __repr__(self) -> str:
        return f"Held({self.inner!r} until {self.t_end} s)"
