"""What engineers use today: unshaped moves and input shaping, the baselines every move is judged against.

* :func:`minimum_jerk`: the quintic rest-to-rest joint trajectory
  ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``.
* :func:`rigid_inverse_dynamics`: the torques that move the *rigid* version of
  the arm along a joint trajectory, ``tau = M(theta) theta_dd - f(theta, theta_d, 0)``.
* :func:`unshaped_move`: the minimum-jerk move turned into torques that way
  (the usual feed-forward of a stiff robot).
* :func:`shaper` / :func:`shaped_move`: ZV, ZVD and EI input shapers (Singer &
  Seering 1990; Singhose, Seering & Singer for EI) tuned to the arm's first
  flexible mode, convolved with the minimum-jerk reference, compressed so that
  the shaped move still ends at ``duration``.

ZV and ZVD are closed forms.  The damped EI shaper is *solved* from its
defining conditions (unit sum, ``V(omega) = tolerance``, ``dV/dw(omega) = 0``
and two zeros either side) rather than read from a published curve fit, so it
meets them exactly; ``tests/test_shapers.py`` checks every shaper's defining
property.  Where no three-impulse EI shaper exists, :func:`shaper` says so.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any

import numpy as np

import flexmanip as fm
from flexmanip import _validate as _v

__all__ = ["minimum_jerk", "rigid_model", "rigid_inverse_dynamics", "unshaped_move", "Shaper", "shaper",
           "shaped_move", "first_flexible_mode", "SHAPERS"]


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
    start = _v.real_array("start", start, (None,), shape_text="(N,) (joint angles [rad])")
    goal = _v.angles("goal", goal, start.size)
    duration = _v.duration("duration", duration)
    t = np.atleast_1d(_v.real_array("t", t, [(), (None,)], shape_text="() or (n,) (times [s])"))
    tt = np.clip(t, 0.0, duration) / duration
    s = 10 * tt**3 - 15 * tt**4 + 6 * tt**5
    sd = (30 * tt**2 - 60 * tt**3 + 30 * tt**4) / duration
    sdd = (60 * tt - 180 * tt**2 + 120 * tt**3) / duration**2
    d = goal - start
    return start + np.outer(s, d), np.outer(sd, d), np.outer(sdd, d)


def rigid_model(model: fm.FlexibleManipulator) -> fm.FlexibleManipulator:
    """The same arm with rigid links and rigid joints (nq = N).

    Parameters
    ----------
    model : FlexibleManipulator
        The arm.

    Returns
    -------
    FlexibleManipulator
    """
    _check_model(model)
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
    _check_model(model)
    rigid = rigid_model(model) if rigid is None else _v.instance(
        "rigid", rigid, fm.FlexibleManipulator, what="a FlexibleManipulator or None")
    n = rigid.nu
    theta = _v.real_array("theta", theta, (None, n), shape_text=f"(n, {n}) (one row per sample)")
    shape = theta.shape
    theta_dot = _v.real_array("theta_dot", theta_dot, shape, shape_text=f"{shape} (like theta)")
    theta_ddot = _v.real_array("theta_ddot", theta_ddot, shape, shape_text=f"{shape} (like theta)")
    out = np.empty_like(theta)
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
    start, goal = _v.angles("start", start, model.nu), _v.angles("goal", goal, model.nu)
    duration = _v.duration("duration", duration)
    samples = _v.integer("samples", samples, low=2)
    t = np.linspace(0.0, duration, samples)
    th, thd, thdd = minimum_jerk(start, goal, duration, t)
    return fm.PiecewiseLinear(t, rigid_inverse_dynamics(model, th, thd, thdd))


def _check_model(model: Any) -> None:
    _v.instance("model", model, fm.FlexibleManipulator, what="a flexmanip.FlexibleManipulator")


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

    def __post_init__(self) -> None:
        set_ = object.__setattr__                       # frozen: normalise in place
        set_(self, "kind", _choice_shaper("kind", self.kind))
        A = _v.real_array("amplitudes", self.amplitudes, (None,), shape_text="(n,) (impulse amplitudes)")
        t = _v.times("times", self.times, min_size=1, low=0.0)
        if A.shape != t.shape:
            raise ValueError(f"amplitudes and times must have the same length, got {A.size} and {t.size}")
        if abs(A.sum() - 1.0) > 1e-9:
            raise ValueError(f"amplitudes must sum to 1 (unity gain), got sum {A.sum()!r}")
        set_(self, "amplitudes", A)
        set_(self, "times", t)
        set_(self, "omega", _v.positive("omega", self.omega))
        set_(self, "zeta", _v.real("zeta", self.zeta, low=0.0, high=1.0, high_inclusive=False))

    @property
    def length(self) -> float:
        """Time from the first to the last impulse [s]."""
        return float(self.times[-1])

    def residual_vibration(self, omega: Any, zeta: Any = None) -> np.ndarray:
        """Residual vibration ``V`` of a mode of frequency ``omega`` after the shaper (Singer & Seering 1990).

        ``V = exp(-zeta w t_n) |sum_i A_i exp(zeta w t_i) exp(i w_d t_i)|``: the
        amplitude left after the last impulse relative to that of one unit
        impulse (1 for no shaping, 0 for a perfect cancellation).

        Parameters
        ----------
        omega : float or array_like (n,)
            Undamped natural frequency of the mode [rad/s] (> 0).
        zeta : float, optional
            Its damping ratio, ``0 <= zeta < 1``; default: the design value.

        Returns
        -------
        numpy.ndarray
            ``V``, of the shape of ``omega``.
        """
        zeta = self.zeta if zeta is None else _v.real("zeta", zeta, low=0.0, high=1.0, high_inclusive=False)
        w = (np.array(_v.positive("omega", omega)) if np.ndim(omega) == 0
             else _v.real_array("omega", omega, (None,), low=0.0, low_inclusive=False))
        return _residual(self.amplitudes, self.times, w, zeta)


def _residual(A: np.ndarray, t: np.ndarray, w: np.ndarray, zeta: float) -> np.ndarray:
    wd = w * math.sqrt(1.0 - zeta**2)
    e = np.exp(zeta * np.multiply.outer(w, t - t[-1]) + 1j * np.multiply.outer(wd, t))
    return np.abs(e @ A)


def _ei_conditions(p: np.ndarray, zeta: float, V: float) -> list[float]:
    """The seven EI conditions at the design frequency 1 (times in units of 1/omega)."""
    A, t, w_lo, w_hi = p[:3], np.array([0.0, p[3], p[4]]), p[5], p[6]
    s = math.sqrt(1.0 - zeta**2)

    def W(w):                        # exp(-zeta w t3) sum A exp(zeta w t) exp(i w_d t), and d/dw
        e = np.exp(zeta * w * (t - t[-1]) + 1j * s * w * t)
        return np.sum(A * e), np.sum(A * (zeta * (t - t[-1]) + 1j * s * t) * e)

    w1, d1 = W(1.0)
    lo, hi = W(w_lo)[0], W(w_hi)[0]
    return [A.sum() - 1.0, abs(w1) - V, float((np.conj(w1) * d1).real), lo.real, lo.imag, hi.real, hi.imag]


@functools.lru_cache(maxsize=256)
def _ei_damped(zeta: float, V: float) -> tuple[np.ndarray, np.ndarray]:
    """Amplitudes and times (for omega = 1) of the three-impulse EI shaper, solved numerically."""
    from scipy.optimize import root

    phi = math.acos(-(1.0 - V) / (1.0 + V))         # undamped zeros: cos(pi w) = -(1 - V)/(1 + V)
    p = np.array([(1 + V) / 4, (1 - V) / 2, (1 + V) / 4, math.pi, 2 * math.pi, phi / math.pi,
                  2.0 - phi / math.pi])
    steps = max(1, math.ceil(zeta / 0.02))
    with np.errstate(over="ignore", invalid="ignore"):   # a failed continuation may wander off
        for k in range(1, steps + 1):                    # continuation in zeta from the closed form
            sol = root(_ei_conditions, p, args=(zeta * k / steps, V), method="hybr", tol=1e-14)
            p = sol.x
        res = float(np.max(np.abs(_ei_conditions(p, zeta, V))))
    res = res if math.isfinite(res) else math.inf
    ok = (res < 1e-10 and np.all(p[:3] > 0) and 0 < p[3] < p[4] and 0 < p[5] < 1 < p[6])
    if not ok:
        raise ValueError(f"no three-impulse EI shaper found for zeta = {zeta:g} and tolerance = {V:g} "
                         f"(its conditions have no solution there); use a smaller zeta or tolerance, or "
                         f"'zvd'")
    return p[:3].copy(), np.array([0.0, p[3], p[4]])


def shaper(kind: str, omega: float, zeta: float = 0.0, tolerance: float = 0.05) -> Shaper:
    """ZV, ZVD or EI shaper for a mode of natural frequency ``omega`` [rad/s].

    Parameters
    ----------
    kind : {"zv", "zvd", "ei"}
        The shaper (case-insensitive).
    omega : float
        Undamped natural frequency [rad/s] (> 0).
    zeta : float
        Damping ratio, ``0 <= zeta < 1``.
    tolerance : float
        EI only: tolerable residual vibration ``V`` at the design frequency
        (``0 < V < 1``; 5 % by default), in the normalisation of
        :meth:`Shaper.residual_vibration`.

    Returns
    -------
    Shaper

    Raises
    ------
    ValueError
        For an EI shaper that does not exist at this ``zeta`` and ``tolerance``.
    """
    omega = _v.positive("omega", omega)
    zeta = _v.real("zeta", zeta, low=0.0, high=1.0, high_inclusive=False)
    tolerance = _v.real("tolerance", tolerance, low=0.0, high=1.0, low_inclusive=False, high_inclusive=False)
    if isinstance(kind, str):
        kind = kind.lower()
    kind = _choice_shaper("kind", kind)
    wd = omega * math.sqrt(1.0 - zeta**2)
    Td = math.pi / wd
    K = math.exp(-zeta * math.pi / math.sqrt(1.0 - zeta**2))
    if kind == "zv":
        A = np.array([1.0, K]) / (1.0 + K)
        t = np.array([0.0, Td])
    elif kind == "zvd":
        A = np.array([1.0, 2 * K, K**2]) / (1.0 + K) ** 2
        t = np.array([0.0, Td, 2 * Td])
    else:
        V = tolerance
        if zeta == 0.0:
            A = np.array([(1 + V) / 4, (1 - V) / 2, (1 + V) / 4])
            t = np.array([0.0, Td, 2 * Td])
        else:                        # solved from the EI conditions (module docstring)
            A, t1 = _ei_damped(zeta, V)
            t = t1 / omega
    return Shaper(kind, A, t, omega, zeta)


def _choice_shaper(name: str, kind: Any) -> str:
    try:
        return _v.choice(name, kind, SHAPERS)
    except ValueError as exc:
        raise ValueError(f"{exc} (the input shaper)") from None


SHAPERS = ("zv", "zvd", "ei")


def first_flexible_mode(model: fm.FlexibleManipulator, theta: Any = None) -> float:
    """Lowest natural frequency [rad/s] of the arm (motors free) at the shaft angles ``theta``.

    Parameters
    ----------
    model : FlexibleManipulator
        The arm.
    theta : array_like (N,), optional
        Held shaft angles [rad] (the static equilibrium there); default: the
        rest state at zero angles.

    Returns
    -------
    float
    """
    _check_model(model)
    x = None
    if theta is not None:
        x = fm.static_equilibrium(model, _v.angles("theta", theta, model.nu)).x
    return float(np.asarray(fm.natural_frequencies(model, x=x))[0])


def shaped_move(model: fm.FlexibleManipulator, start: Any, goal: Any, duration: float, shaper: str = "zvd",
                omega: float | None = None, zeta: float = 0.0, samples: int = 401,
                tolerance: float = 0.05) -> fm.PiecewiseLinear:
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
    tolerance : float
        EI only: tolerable residual vibration at ``omega`` (see :func:`shaper`).

    Returns
    -------
    flexmanip.PiecewiseLinear
    """
    _check_model(model)
    start, goal = _v.angles("start", start, model.nu), _v.angles("goal", goal, model.nu)
    duration = _v.duration("duration", duration)
    kind = _choice_shaper("shaper", shaper.lower() if isinstance(shaper, str) else shaper)
    if omega is not None:
        omega = _v.positive("omega", omega)
    zeta = _v.real("zeta", zeta, low=0.0, high=1.0, high_inclusive=False)
    samples = _v.integer("samples", samples, low=2)
    if omega is None:
        omega = first_flexible_mode(model, 0.5 * (start + goal))
    sh = globals()["shaper"](kind, omega, zeta, tolerance)
    t_ref = duration - sh.length
    if t_ref <= 0:
        raise ValueError(f"duration must exceed the {sh.kind.upper()} shaper length {sh.length:.4g} s, "
                         f"got {duration!r}")
    t = np.linspace(0.0, duration, samples)
    th = np.zeros((t.size, model.nu))
    thd, thdd = np.zeros_like(th), np.zeros_like(th)
    for A, ti in zip(sh.amplitudes, sh.times):
        a, b, c = minimum_jerk(start, goal, t_ref, t - ti)
        th += A * a
        thd += A * b * ((t - ti) >= 0)[:, None] * ((t - ti) <= t_ref)[:, None]
        thdd += A * c * ((t - ti) >= 0)[:, None] * ((t - ti) <= t_ref)[:, None]
    return fm.PiecewiseLinear(t, rigid_inverse_dynamics(model, th, thd, thdd))
