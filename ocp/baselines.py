"""What engineers use today: unshaped moves and input shaping.

* :func:`minimum_jerk` — the quintic rest-to-rest joint trajectory
  ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` (zero rate and acceleration at
  both ends).
* :func:`rigid_inverse_dynamics` — the torques that move the *rigid* version
  of the arm (rigid links, rigid joints, same masses and inertias) along a
  joint trajectory: ``tau = M(theta) theta_dd - f(theta, theta_d, 0)``.
* :func:`unshaped_move` — the minimum-jerk move turned into torques by rigid
  inverse dynamics (the usual feed-forward of a stiff robot).
* :func:`shaper` / :func:`shaped_move` — ZV, ZVD and EI input shapers
  (Singer & Seering 1990; Singer, Seering & Pao 1997 for EI) tuned to the
  first flexible mode of the arm from the modal analysis, convolved with the
  minimum-jerk *reference trajectory* which is compressed so that the shaped
  move still ends at ``duration``.

Closed forms (``K = exp(-zeta pi / sqrt(1 - zeta^2))``, ``T_d = pi / omega_d``):

* ZV:  ``A = [1, K] / (1 + K)``, ``t = [0, T_d]``;
* ZVD: ``A = [1, 2K, K^2] / (1 + K)^2``, ``t = [0, T_d, 2 T_d]``;
* EI (undamped form, tolerable vibration ``V``):
  ``A = [(1+V)/4, (1-V)/2, (1+V)/4]``, ``t = [0, T_d, 2 T_d]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

import flexmanip as fm

__all__ = ["minimum_jerk", "rigid_model", "rigid_inverse_dynamics", "unshaped_move", "Shaper", "shaper",
           "shaped_move", "first_flexible_mode"]


def _angles(name: str, value: Any, n: int) -> np.ndarray:
    """``value`` as ``n`` finite joint angles, else a TypeError/ValueError naming ``name``."""
    try:
        arr = np.array(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be {n} joint angles [rad], got {value!r}") from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be {n} finite joint angles [rad], got {value!r}")
    return arr


def _positive(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise TypeError(f"{name} must be a number > 0, got {value!r}")
    value = float(value)
    if not (value > 0 and math.isfinite(value)):
        raise ValueError(f"{name} must be finite and > 0, got {value!r}")
    return value


def minimum_jerk(start: Any, goal: Any, duration: float, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimum-jerk (quintic) joint trajectory and its derivatives.

    Parameters
    ----------
    start, goal : array_like (N,)
        Joint angles at ``t = 0`` and ``t = duration`` [rad].
    duration : float
        Move time [s] (> 0).
    t : array_like (n,)
        Times [s]; clipped to ``[0, duration]`` (rest outside).

    Returns
    -------
    theta, theta_dot, theta_ddot : numpy.ndarray, each (n, N)
    """
    start = np.atleast_1d(np.asarray(start, dtype=float))
    goal = np.atleast_1d(np.asarray(goal, dtype=float))
    duration = _positive("duration", duration)
    tt = np.clip(np.atleast_1d(np.asarray(t, dtype=float)), 0.0, duration) / duration
    s = 10 * tt**3 - 15 * tt**4 + 6 * tt**5
    sd = (30 * tt**2 - 60 * tt**3 + 30 * tt**4) / duration
    sdd = (60 * tt - 180 * tt**2 + 120 * tt**3) / duration**2
    d = goal - start
    return start + np.outer(s, d), np.outer(sd, d), np.outer(sdd, d)


def rigid_model(model: fm.FlexibleManipulator) -> fm.FlexibleManipulator:
    """The same arm with rigid links and rigid joints (nq = N)."""
    p = model.params.with_links(n_elements=0).with_joints(stiffness=math.inf)
    return fm.FlexibleManipulator(p)


def rigid_inverse_dynamics(model: fm.FlexibleManipulator, theta: np.ndarray, theta_dot: np.ndarray,
                           theta_ddot: np.ndarray, rigid: fm.FlexibleManipulator | None = None) -> np.ndarray:
    """Torques ``(n, N)`` that move the rigid arm along the given trajectory.

    Parameters
    ----------
    model : FlexibleManipulator
        The arm; its rigid counterpart (rigid links and joints) is used.
    theta, theta_dot, theta_ddot : numpy.ndarray
        Joint angles, rates and accelerations, each ``(n, N)``.
    rigid : FlexibleManipulator, optional
        A prebuilt rigid model, to save building it again.

    Returns
    -------
    numpy.ndarray
        Torques ``(n, N)`` [N m].
    """
    rigid = rigid_model(model) if rigid is None else rigid
    out = np.empty_like(np.asarray(theta, dtype=float))
    zero = np.zeros(rigid.nu)
    for k in range(out.shape[0]):
        x = np.concatenate([theta[k], theta_dot[k]])
        M = np.asarray(rigid.mass_matrix(theta[k]))
        f0 = np.asarray(rigid.force(x, zero)).ravel()
        out[k] = M @ theta_ddot[k] - f0          # B = I for the rigid arm
    return out


def unshaped_move(model: fm.FlexibleManipulator, start: Any, goal: Any, duration: float,
                  samples: int = 201) -> fm.PiecewiseLinear:
    """Minimum-jerk move turned into torques by rigid-model inverse dynamics.

    Parameters
    ----------
    model : FlexibleManipulator
        The (flexible) arm; its rigid version gives the torques.
    start, goal : array_like (N,)
        Joint angles [rad] at rest.
    duration : float
        Move time [s].
    samples : int
        Knots of the piecewise-linear torque over the move (>= 2).

    Returns
    -------
    flexmanip.PiecewiseLinear
        Torque profile; it holds the final (static) torque after ``duration``.
    """
    _check_model(model)
    start, goal = _angles("start", start, model.nu), _angles("goal", goal, model.nu)
    duration = _positive("duration", duration)
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 2:
        raise ValueError(f"samples must be an integer >= 2, got {samples!r}")
    t = np.linspace(0.0, duration, int(samples))
    th, thd, thdd = minimum_jerk(start, goal, duration, t)
    return fm.PiecewiseLinear(t, rigid_inverse_dynamics(model, th, thd, thdd))


def _check_model(model: Any) -> None:
    if not isinstance(model, fm.FlexibleManipulator):
        raise TypeError(f"model must be a flexmanip.FlexibleManipulator, got {type(model).__name__}")


@dataclass(frozen=True)
class Shaper:
    """An input shaper: impulse amplitudes (summing to 1) at the given times [s].

    Attributes
    ----------
    kind : str
        ``"zv"``, ``"zvd"`` or ``"ei"``.
    amplitudes : numpy.ndarray
        Impulse amplitudes, summing to 1.
    times : numpy.ndarray
        Impulse times [s], the first at 0.
    omega : float
        Natural frequency the shaper is tuned to [rad/s].
    zeta : float
        Damping ratio it is tuned to.
    """

    kind: str
    amplitudes: np.ndarray
    times: np.ndarray
    omega: float
    zeta: float

    @property
    def length(self) -> float:
        """Time from the first to the last impulse [s]."""
        return float(self.times[-1])


def shaper(kind: str, omega: float, zeta: float = 0.0, tolerance: float = 0.05) -> Shaper:
    """ZV, ZVD or EI shaper for a mode of natural frequency ``omega`` [rad/s].

    Parameters
    ----------
    kind : {"zv", "zvd", "ei"}
    omega : float
        Undamped natural frequency [rad/s] (> 0).
    zeta : float
        Damping ratio, ``0 <= zeta < 1``.
    tolerance : float
        EI only: tolerable residual vibration ``V`` at the design frequency
        (``0 < V < 1``; 5 % by default).
    """
    omega = _positive("omega", omega)
    if not isinstance(zeta, (int, float)) or not (0.0 <= zeta < 1.0):
        raise ValueError(f"zeta must be in [0, 1), got {zeta!r}")
    kind = str(kind).lower() if isinstance(kind, str) else kind
    wd = omega * math.sqrt(1.0 - zeta**2)
    Td = math.pi / wd
    K = math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta**2))
    if kind == "zv":
        A = np.array([1.0, K]) / (1.0 + K)
        t = np.array([0.0, Td])
    elif kind == "zvd":
        A = np.array([1.0, 2 * K, K**2]) / (1.0 + K) ** 2
        t = np.array([0.0, Td, 2 * Td])
    elif kind == "ei":
        if not (0.0 < tolerance < 1.0):
            raise ValueError(f"tolerance must be in (0, 1), got {tolerance!r}")
        V = tolerance
        if zeta == 0.0:
            A = np.array([(1 + V) / 4, (1 - V) / 2, (1 + V) / 4])
        else:
            # Singer, Seering & Pao (1997) curve fit for the damped EI shaper
            z = zeta
            A1 = 0.24968 + 0.24961 * z + 0.80008 * z**2 + 1.23328 * z**3 + 0.495 * z**4 + 3.173 * z**5
            A3 = 0.25149 + 0.21474 * z - 0.83249 * z**2 + 1.41498 * z**3 + 0.85181 * z**4 - 4.90094 * z**5
            A = np.array([A1, 1.0 - A1 - A3, A3])
        t = np.array([0.0, Td, 2 * Td])
    else:
        raise ValueError(f"shaper must be 'zv', 'zvd' or 'ei', got {kind!r}")
    return Shaper(kind, A, t, omega, float(zeta))


def first_flexible_mode(model: fm.FlexibleManipulator, theta: Any = None) -> float:
    """Lowest natural frequency [rad/s] of the arm (motors free) at the shaft angles ``theta``."""
    x = None
    if theta is not None:
        x = fm.static_equilibrium(model, np.asarray(theta, dtype=float)).x
    return float(np.asarray(fm.natural_frequencies(model, x=x))[0])


def shaped_move(model: fm.FlexibleManipulator, start: Any, goal: Any, duration: float, shaper: str = "zvd",
                omega: float | None = None, zeta: float = 0.0, samples: int = 401) -> fm.PiecewiseLinear:
    """Input-shaped minimum-jerk move that still ends at ``duration``.

    The joint *reference* (a minimum-jerk move of length ``duration - T_s``,
    ``T_s`` the shaper length) is convolved with the shaper's impulses; the
    shaped trajectory is then turned into torques by rigid inverse dynamics.

    Parameters
    ----------
    model : FlexibleManipulator
    start, goal : array_like (N,)
        Joint angles at rest [rad].
    duration : float
        Total move time [s]; must exceed the shaper length.
    shaper : {"zv", "zvd", "ei"}
    omega : float, optional
        Mode to cancel [rad/s]; default: the first flexible mode of ``model``
        (modal analysis, motors free) at the midpoint of the move.
    zeta : float
        Damping ratio of that mode (0 for the undamped model).
    samples : int
        Knots of the piecewise-linear torque (>= 2).

    Returns
    -------
    flexmanip.PiecewiseLinear
    """
    _check_model(model)
    start, goal = _angles("start", start, model.nu), _angles("goal", goal, model.nu)
    duration = _positive("duration", duration)
    if omega is None:
        omega = first_flexible_mode(model, 0.5 * (start + goal))
    sh = globals()["shaper"](shaper, omega, zeta)
    t_ref = duration - sh.length
    if t_ref <= 0:
        raise ValueError(f"duration must exceed the {sh.kind.upper()} shaper length {sh.length:.4g} s, "
                         f"got {duration!r}")
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 2:
        raise ValueError(f"samples must be an integer >= 2, got {samples!r}")
    t = np.linspace(0.0, duration, int(samples))
    th = np.zeros((t.size, model.nu))
    thd, thdd = np.zeros_like(th), np.zeros_like(th)
    for A, ti in zip(sh.amplitudes, sh.times):
        a, b, c = minimum_jerk(start, goal, t_ref, t - ti)
        th += A * a
        thd += A * b * ((t - ti) >= 0)[:, None] * ((t - ti) <= t_ref)[:, None]
        thdd += A * c * ((t - ti) >= 0)[:, None] * ((t - ti) <= t_ref)[:, None]
    return fm.PiecewiseLinear(t, rigid_inverse_dynamics(model, th, thd, thdd))
