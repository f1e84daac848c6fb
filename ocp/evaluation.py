"""Residual vibration of a move, measured on the full model.

:func:`residual_vibration` simulates a torque profile with
:func:`flexmanip.simulate` (CVODES, tight tolerances) over the move and a
settle window after it, the torques held at their final values, and reports
how far the arm is from resting at the static equilibrium it should end in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

import flexmanip as fm
from flexmanip import _validate as _v

__all__ = ["ResidualVibration", "residual_vibration"]


@dataclass
class ResidualVibration:
    """Residual vibration over the settle window ``[duration, duration + settle]``.

    Attributes
    ----------
    peak_tip_deflection : numpy.ndarray (N,)
        ``max |w_tip,i - w_tip,i(static)|`` per link [m].
    residual_energy : float
        Largest over the window of the elastic + torsional energy about the
        goal equilibrium plus the kinetic energy [J] (zero for a perfect
        rest-to-rest move).
    end_effector_error : float
        Largest distance of the end effector from its static goal position
        over the window [m].
    final_theta : numpy.ndarray (N,)
        Shaft angles at the end of the window [rad].
    simulation : flexmanip.SimulationResult
        The simulation (move and settle window).
    success : bool
        The simulation reached the end of the window.
    duration : float
        End of the move [s].
    settle : float
        Length of the settle window [s].
    """

    peak_tip_deflection: np.ndarray
    residual_energy: float
    end_effector_error: float
    final_theta: np.ndarray
    simulation: Any
    success: bool
    duration: float
    settle: float

    def summary(self) -> str:
        """One line: peak tip deflections, residual energy and end-effector error."""
        tips = ", ".join(f"{v:.3e}" for v in self.peak_tip_deflection)
        return (f"peak tip deflection [m]: {tips}; residual energy: {self.residual_energy:.3e} J; "
                f"end-effector error: {self.end_effector_error:.3e} m")


def residual_vibration(model: fm.FlexibleManipulator, profile: Any, duration: float, settle: float = 1.0, *,
                       goal: Any = None, x0: Any = None, rtol: float = 1e-9, atol: float = 1e-11,
                       samples_per_second: int = 2000) -> ResidualVibration:
    """Simulate a move on ``model`` and measure the vibration left after it.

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
    rtol, atol : float
        Integrator tolerances.
    samples_per_second : int
        Output rate in the settle window (the peak is taken over the samples).

    Returns
    -------
    ResidualVibration
    """
    _v.instance("model", model, fm.FlexibleManipulator, what="a flexmanip.FlexibleManipulator")
    _v.callable_("profile", profile, signature="(a torque profile t -> (nu,))")
    duration = _v.duration("duration", duration)
    settle = _v.duration("settle", settle)
    rtol, atol = _v.positive("rtol", rtol), _v.positive("atol", atol)
    samples_per_second = _v.integer("samples_per_second", samples_per_second, low=1, high=10**6)
    _v.sample_count("settle", settle * samples_per_second, hint="settle * samples_per_second")
    _v.sample_count("duration", duration * 200, hint="200 samples per second of the move")
    if goal is not None:
        goal = _v.angles("goal", goal, model.nu)
    if x0 is not None:
        x0 = _v.real_array("x0", x0, (model.nx,), shape_text=f"({model.nx},) (model.nx)")
    u_end = _v.real_array("profile(duration)", profile(duration), (model.nu,),
                          shape_text=f"({model.nu},) (one torque per joint, model.nu)")
    held = _Held(profile, duration, u_end)
    if x0 is None:
        x0 = fm.static_equilibrium(model, np.zeros(model.nu)).x
    n_move = max(int(duration * 200), 20)
    n_settle = max(int(settle * samples_per_second), 20)
    t = np.concatenate([np.linspace(0.0, duration, n_move + 1)[:-1],
                        np.linspace(duration, duration + settle, n_settle + 1)])
    sim = fm.simulate(model, t, held, x0=x0, rtol=rtol, atol=atol, max_num_steps=1_000_000)
    X = np.asarray(sim.x)
    tt = np.asarray(sim.t)
    win = tt >= duration - 1e-12
    Xw = X[win]
    if Xw.shape[0] == 0:
        nan = np.full(model.nu, np.nan)
        return ResidualVibration(nan, math.nan, math.nan, nan, sim, False, float(duration), float(settle))
    theta_end = Xw[-1, model.theta_indices] if goal is None else goal
    eq = fm.static_equilibrium(model, theta_end)
    xg = eq.x
    tip_g = np.asarray(model.tip_deflection(xg)).ravel()
    tips = np.asarray(model.tip_deflection(Xw.T)).T - tip_g
    ee_g = np.asarray(model.end_effector(xg)).ravel()
    ee = np.asarray(model.end_effector(Xw.T)).T
    energy = _vibration_energy(model, xg)
    E = np.asarray(energy(Xw.T)).ravel()
    return ResidualVibration(
        peak_tip_deflection=np.abs(tips).max(axis=0),
        residual_energy=float(E.max()),
        end_effector_error=float(np.linalg.norm(ee - ee_g, axis=1).max()),
        final_theta=Xw[-1, model.theta_indices].copy(),
        simulation=sim,
        success=bool(sim.success) and tt[-1] >= duration + settle - 1e-9,
        duration=float(duration), settle=float(settle))


def _vibration_energy(model: fm.FlexibleManipulator, xg: np.ndarray) -> ca.Function:
    """``T(x) + V(q_th, free) - V(q_th, free_static)``: kinetic plus the elastic and
    torsional energy about the static configuration at the same shaft angles."""
    s = model.symbols()
    x, q = s["x"], s["q"]
    free = [i for i in range(model.nq) if i not in model.theta_indices]
    V = ca.Function("V", [q], [s["V"]])
    q_ref = ca.SX(q)
    if free:
        q_ref[free] = ca.DM(xg[free])
    expr = s["T"] + V(q) - V(q_ref)
    return ca.Function("vibration_energy", [x], [expr])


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
