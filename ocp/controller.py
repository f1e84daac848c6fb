"""The closed-loop controller interface and the pieces its controllers share.

A controller (:class:`ocp.Servo`, :class:`ocp.MPC`) runs a planned move on a
plant: :meth:`Controller.simulate` gives the closed-loop run and
:meth:`Controller.residual` measures what the run leaves in the settle window
(:class:`ClosedLoopResidual`, the one residual type of closed loops).  Both
controllers follow a move's own reference, so they share how a move is read
(:func:`move_profile`), how a reference that ends off the goal is blended into
it (:func:`end_blend`), how a plant is checked (:func:`check_plant`) and the
default output grid (:func:`run_times`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any, Protocol, runtime_checkable

import numpy as np

import flexmanip as fm
from flexmanip import _validate as _v

from .evaluation import ResidualVibration, settle_measure

__all__ = ["Controller", "ClosedLoopResidual", "check_plant", "end_blend", "move_profile", "run_times",
           "settle_grid", "step_time_summary"]


def move_profile(move: Any, duration: Any = None) -> tuple[Any, float]:
    """The torque profile and the duration of a move.

    Parameters
    ----------
    move : TorqueProfile or OCPSolution
        A torque profile with ``casadi_expr`` (``ocp.unshaped_move``, ``ocp.shaped_move``, ...) or a
        solution with ``.profile`` and ``.duration`` (``RestToRest(...).solve()``).
    duration : float, optional
        Move time [s] (> 0); default the solution's ``duration`` or the profile's last knot.

    Returns
    -------
    (profile, duration)

    Raises
    ------
    TypeError, ValueError
        A move of another kind, or no duration to be found.
    """
    if hasattr(move, "profile") and hasattr(move, "duration") and not isinstance(move, fm.profiles.TorqueProfile):
        T_move = _v.move_like("move", move)
        profile = move.profile
        T = T_move if duration is None else _v.duration("duration", duration)
    elif isinstance(move, fm.profiles.TorqueProfile):
        profile = move
        if duration is not None:
            T = _v.duration("duration", duration)
        elif hasattr(move, "times"):
            T = float(np.asarray(move.times)[-1])
            if T <= 0:
                raise ValueError("duration: the move's last knot is at t <= 0; give duration= [s]")
        else:
            raise ValueError(f"duration: a {type(move).__name__} profile has no end time; give duration= [s]")
    else:
        raise TypeError(f"move must be a torque profile (ocp.unshaped_move, ocp.shaped_move, ...) or a solution "
                        f"with .profile and .duration (an OCPSolution), got {type(move).__name__}")
    if not hasattr(profile, "casadi_expr"):
        raise TypeError("move: its torque profile needs casadi_expr (a flexmanip torque profile)")
    return profile, T


def end_blend(tau: Any, T: float) -> tuple[Any, Any, Any, Any]:
    """The polynomials that blend a reference's end error into the goal, and their time derivatives.

    ``S = 10 tau^3 - 15 tau^4 + 6 tau^5`` (``S(0) = 0, S(1) = 1``, first and second derivatives zero at
    both ends) and ``G = tau^3 (-3 tau^2 + 7 tau - 4)`` (``G = G' = G'' = 0`` at 0; ``G(1) = 0,
    G'(1) = 1, G''(1) = 0``), with ``tau = t / T``: adding ``delta S - v_end T G`` to a trajectory that
    ends ``delta`` short of the goal at the rate ``v_end`` makes it end on the goal at rest.

    Parameters
    ----------
    tau : float, numpy.ndarray or casadi expression
        Normalised time ``t / T`` in ``[0, 1]``.
    T : float
        Move time [s].

    Returns
    -------
    S, dS/dt, G, dG/dtau
        Of the type of ``tau`` (the blend multiplies ``G`` by ``T``, so its rate is ``dG/dtau``).
    """
    S = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    Sd = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T
    G = tau**3 * (-3 * tau**2 + 7 * tau - 4)
    Gd = -15 * tau**4 + 28 * tau**3 - 12 * tau**2
    return S, Sd, G, Gd


def check_plant(plant: Any, nx: int, nu: int, *, full: bool = True) -> fm.FlexibleManipulator:
    """``plant`` if it is an arm with ``nx`` states and ``nu`` joints (a full model unless ``full=False``).

    Raises
    ------
    TypeError, ValueError
        Naming ``plant``.
    """
    if not isinstance(plant, fm.FlexibleManipulator) or (full and plant.is_reduced):
        what = "a full flexmanip.FlexibleManipulator" if full else "a flexmanip.FlexibleManipulator"
        raise TypeError(f"plant must be {what}, got {type(plant).__name__}")
    if plant.nx != nx or plant.nu != nu:
        raise ValueError(f"plant has nx = {plant.nx}, nu = {plant.nu}; the controller's model has "
                         f"nx = {nx}, nu = {nu}")
    return plant


def run_times(duration: float, settle: Any, samples_per_second: float = 1000.0) -> np.ndarray:
    """The default output grid of a run: ``[0, duration + settle]`` at ``samples_per_second``."""
    settle = _v.real("settle", settle, low=0.0, high=_v.MAX_TIME)
    end = duration + settle
    _v.sample_count("settle", end * samples_per_second, hint="(duration + settle) * samples per second")
    return np.linspace(0.0, end, max(int(math.ceil(end * samples_per_second - 1e-9)), 2) + 1)


def settle_grid(duration: float, settle: Any, samples_per_second: Any) -> tuple[float, np.ndarray]:
    """The output grid of a residual run, ``[0, duration + settle]`` at ``samples_per_second`` (checked).

    Returns
    -------
    (end, t)
        ``duration + settle`` [s] and the output times.
    """
    settle = _v.duration("settle", settle)
    sps = _v.integer("samples_per_second", samples_per_second, low=10, high=10**6)
    end = duration + settle
    _v.sample_count("samples_per_second", end * sps, hint="(duration + settle) * samples_per_second")
    return end, np.linspace(0.0, end, int(math.ceil(end * sps)) + 1)


def step_time_summary(times: Any, period: float) -> dict:
    """Median, 90th and 99th percentile, maximum and deadline misses of step times [s].

    Parameters
    ----------
    times : array_like
        Wall times of the steps [s].
    period : float
        The deadline of a step (the sample period) [s].

    Returns
    -------
    dict
        ``median, p90, p99, max`` [s], ``n`` steps and ``misses`` (steps longer than ``period``).
    """
    s = np.asarray(times, float).ravel()
    if s.size == 0:
        return {"median": math.nan, "p90": math.nan, "p99": math.nan, "max": math.nan, "n": 0, "misses": 0}
    return {"median": float(np.median(s)), "p90": float(np.percentile(s, 90)), "p99": float(np.percentile(s, 99)),
            "max": float(s.max()), "n": int(s.size), "misses": int(np.count_nonzero(s > period))}


@dataclass
class ClosedLoopResidual(ResidualVibration):
    """What a closed-loop run leaves in the settle window ``[duration, duration + settle]``.

    The judge's figures (:class:`ocp.ResidualVibration`, one definition each: e.g.
    ``end_effector_error`` the largest distance from the static goal position over
    the window, ``final_end_effector_error`` the one at its end), measured on the
    closed-loop run, and the controller's own record of it.

    Attributes
    ----------
    peak_tip_deflection : numpy.ndarray (N,)
        ``max |w_tip,i - w_tip,i(static at goal)|`` over the window [m].
    residual_energy : float
        Largest vibration energy over the window [J] (:class:`ocp.ResidualVibration`).
    end_effector_error : float
        Largest distance of the end effector from its static goal position over the window [m].
    final_theta : numpy.ndarray (N,)
        Shaft angles at the end of the window [rad].
    simulation : flexmanip.SimulationResult
        The closed-loop run.
    success : bool
        The run reached the end of the window.
    duration, settle : float
        End of the move and length of the window [s].
    final_end_effector_error : float
        Distance of the end effector from its static goal position at the end of the window [m].
    peak_torque : numpy.ndarray (N,)
        ``max |u_i|`` over the whole run [N m].
    window : dict
        The window's samples behind the figures (``t``, ``tip``, ``end_effector``, ``energy``).
    run : MPCRun or None
        The controller's own record of the run (the MPC's solve and step
        times, fall-backs); None for the servo.
    """

    run: Any = field(default=None, repr=False)

    @classmethod
    def measured(cls, plant: fm.FlexibleManipulator, sim: fm.SimulationResult, goal: Any, duration: float,
                 end: float, run: Any = None) -> "ClosedLoopResidual":
        """The settle window ``[duration, end]`` of the closed-loop run ``sim`` (:func:`ocp.settle_measure`).

        Parameters
        ----------
        plant : FlexibleManipulator
            The arm the run is on.
        sim : flexmanip.SimulationResult
            The closed-loop run.
        goal : array_like (N,)
            Goal shaft angles [rad].
        duration, end : float
            The window's start (the end of the move) and end [s].
        run : MPCRun, optional
            The controller's record.

        Returns
        -------
        ClosedLoopResidual
        """
        r = settle_measure(plant, sim, goal, duration, end - duration)
        return cls(**{f.name: getattr(r, f.name) for f in fields(ResidualVibration)}, run=run)


@runtime_checkable
class Controller(Protocol):
    """A closed-loop controller of a planned move: what :class:`ocp.Servo` and :class:`ocp.MPC` implement."""

    def simulate(self, plant: fm.FlexibleManipulator, t: Any = None, *, settle: float = 1.0, x0: Any = None,
                 **kwargs: Any) -> Any:
        """Run the controller on ``plant`` from rest at the move's start (or ``x0``) over ``t``.

        Parameters
        ----------
        plant : FlexibleManipulator
            The arm it runs on (the nominal arm or an off-nominal one).
        t : array_like, optional
            Output times; default ``[0, duration + settle]`` at 1 kHz.
        settle : float
            Settle window after the move [s] (for the default ``t``).
        x0 : array_like (nx,), optional
            Initial state; default rest at the move's start.
        **kwargs
            Passed on to :func:`flexmanip.simulate_closed_loop` (``noise``, ``seed``, ``rtol``, ...).

        Returns
        -------
        flexmanip.SimulationResult or MPCRun
            The run.
        """
        ...

    def residual(self, plant: fm.FlexibleManipulator, settle: float = 1.0, **kwargs: Any) -> ClosedLoopResidual:
        """Run on ``plant`` and measure the settle window after the move.

        Parameters
        ----------
        plant : FlexibleManipulator
            The arm it runs on.
        settle : float
            Settle window [s] (> 0).
        **kwargs
            Integrator tolerances, output rate and what :meth:`simulate` takes.

        Returns
        -------
        ClosedLoopResidual
        """
        ...
