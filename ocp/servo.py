"""Joint servo with feed-forward: a PD loop on the shaft angles about a move's own reference.

Real arms run a shaped move as a feed-forward torque *plus* a reference
trajectory for the joint servos.  :func:`servo` builds that pair for any move
the package makes: the move's torque as feed-forward, and as reference the
nominal arm's *own* shaft response to it (the full model simulated open loop,
fitted by CasADi B-splines so the law lives inside the compiled integrator),
blended into the goal at rest (:func:`ocp.controller.end_blend`) when the move
ends off it.  On the nominal arm the feedback then adds almost nothing to a
good move; on an off-nominal arm it removes the drift an open-loop torque
leaves.  While a drive saturates, the reference is retimed online
(path-velocity control, Dahl & Nielsen 1990): it waits for a lagging arm
instead of being chased past the goal.  The servo cannot see the modes; the
trade-off of its gains (:func:`servo_gains`) is measured by
``benchmarks/closed_loop.py`` and discussed in the docs' closed-loop guide.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

import flexmanip as fm
from flexmanip import _validate as _v

from .baselines import rigid_model
from .controller import ClosedLoopResidual, Controller, end_blend, move_profile, settle_grid

__all__ = ["Servo", "ServoResidual", "servo", "servo_gains"]

#: default time constant [s] of the servo's reference clock (:func:`servo`'s ``retime``)
RETIME = 0.02


#: largest servo bandwidth [Hz] accepted: kp = J (2 pi f)^2 stays far from overflow
MAX_BANDWIDTH_HZ = 1e6
#: largest PD gain accepted [N m/rad or N m s/rad]
MAX_GAIN = 1e12


def servo_gains(model: fm.FlexibleManipulator, bandwidth_hz: float, damping: float = 0.7, *,
                at: Any = None) -> tuple[np.ndarray, np.ndarray]:
    """PD gains that give each joint of the rigid arm a bandwidth and damping.

    ``kp_i = J_i w^2``, ``kd_i = 2 zeta J_i w`` with ``w = 2 pi bandwidth_hz``
    and ``J_i`` the ``i``-th diagonal entry of the rigid arm's mass matrix
    (:func:`ocp.baselines.rigid_model`) at the shaft angles ``at``.

    Stiff gains end closer to the goal on an off-nominal arm but excite the
    flexible modes; keep the bandwidth well below the first flexible mode
    (see the module docstring for the measured trade-off).

    Parameters
    ----------
    model : FlexibleManipulator
        The arm.
    bandwidth_hz : float
        Closed-loop natural frequency of each joint [Hz] (> 0).
    damping : float
        Damping ratio zeta (> 0, < 10).
    at : array_like (N,), optional
        Shaft angles of the inertia [rad] (e.g. the move's goal); zeros by default.

    Returns
    -------
    kp, kd : numpy.ndarray (N,)
        [N m/rad], [N m s/rad].
    """
    _v.instance("model", model, fm.FlexibleManipulator, what="a flexmanip.FlexibleManipulator")
    bw = _v.real("bandwidth_hz", bandwidth_hz, low=0.0, low_inclusive=False, high=MAX_BANDWIDTH_HZ)
    zeta = _v.real("damping", damping, low=0.0, low_inclusive=False, high=10.0, high_inclusive=False)
    theta = np.zeros(model.nu) if at is None else _v.angles("at", at, model.nu)
    rigid = rigid_model(model)
    J = np.diag(np.asarray(rigid.mass_matrix(theta), dtype=float)).copy()
    w = 2 * math.pi * bw
    return J * w**2, 2 * zeta * J * w


#: what a servo run leaves in the settle window (the one closed-loop residual type)
ServoResidual = ClosedLoopResidual


@dataclass
class Servo(Controller):
    """A PD servo about a move's reference with the move's torque as feed-forward.

    Made by :func:`servo`.  Run it with :meth:`simulate` (any plant: the
    nominal arm or an off-nominal one), or hand ``controller`` and
    ``feedforward`` to :func:`flexmanip.simulate_closed_loop` yourself.

    Attributes
    ----------
    controller : casadi.Function
        ``(y, t) -> u_fb`` with ``y = [theta, theta_dot]`` (outputs
        ``("theta", "theta_dot")``).
    reference : casadi.Function
        ``t -> (theta_ref, theta_dot_ref)``.
    feedforward : flexmanip.profiles.TorqueProfile
        The move's torque.
    start, goal : numpy.ndarray (N,)
        Shaft angles at rest [rad].
    duration : float
        Move time [s]; the reference holds the goal afterwards.
    kp, kd : numpy.ndarray (N,)
        Gains [N m/rad], [N m s/rad].
    nominal : flexmanip.SimulationResult
        The open-loop run of the model the reference came from.
    end_correction : numpy.ndarray (N,)
        ``goal - theta_nom(T)`` blended into the reference [rad].
    retime : float or None
        Time constant of the reference clock [s] (None: the reference runs
        on ``t``; always None without ``torque_limit``).  With it,
        ``controller`` is a law with one state, the clock ``s``: ``(y, t,
        s) -> (u_fb, ds/dt)`` (start it at ``s = t0``), and ``u_fb``
        includes ``u_ff(s) - u_ff(t)`` so that ``feedforward`` plus
        ``controller`` is the servo's torque.
    torque_limit : numpy.ndarray (N,) or None
        The drive limits the servo knows [N m]; :meth:`simulate` saturates
        at them unless given ``torque_limit=`` itself.
    """

    controller: ca.Function
    reference: ca.Function
    feedforward: Any
    start: np.ndarray
    goal: np.ndarray
    duration: float
    kp: np.ndarray
    kd: np.ndarray
    nominal: Any = field(repr=False)
    end_correction: np.ndarray = field(default_factory=lambda: np.zeros(0))
    retime: float | None = None
    torque_limit: np.ndarray | None = None

    def simulate(self, plant: fm.FlexibleManipulator, t: Any = None, *, settle: float = 1.0, x0: Any = None,
                 **kwargs: Any) -> fm.SimulationResult:
        """Run the servo on ``plant`` (:func:`flexmanip.simulate_closed_loop`).

        Parameters
        ----------
        plant : FlexibleManipulator
            The arm it runs on (same number of joints).
        t : array_like, optional
            Output times; default ``[0, duration + settle]`` at 1 kHz.
        settle : float
            Settle window after the move [s] (for the default ``t``).
        x0 : array_like (nx,), optional
            Initial state; default rest at ``start`` (``static_equilibrium``).
        **kwargs
            Passed on (``rate``, ``noise``, ``seed``, ``torque_limit``,
            ``rtol``, ``atol``, ...); ``outputs`` is fixed to the shaft encoders.

        Returns
        -------
        flexmanip.SimulationResult
        """
        if not isinstance(plant, fm.FlexibleManipulator):
            raise TypeError(f"plant must be a flexmanip.FlexibleManipulator, got {type(plant).__name__}")
        if plant.nu != self.start.size:
            raise ValueError(f"plant has nu = {plant.nu} joints, the servo drives {self.start.size}")
        if "outputs" in kwargs:
            raise TypeError("outputs is fixed for the servo (shaft angles and rates); unexpected keyword 'outputs'")
        settle = _v.real("settle", settle, low=0.0, high=_v.MAX_TIME)
        if t is None:
            end = self.duration + settle
            _v.sample_count("settle", end * 1000, hint="(duration + settle) at 1 kHz")
            t = np.linspace(0.0, end, max(int(round(end * 1000)), 2) + 1)
        if x0 is None:
            x0 = fm.static_equilibrium(plant, self.start).x
        if self.torque_limit is not None and "torque_limit" not in kwargs:
            kwargs["torque_limit"] = self.torque_limit
        if self.retime is not None:
            if kwargs.get("rate") is not None:
                raise ValueError("rate: this servo's reference clock (retime=) is integrated continuously with "
                                 "the arm; build it with ocp.servo(..., retime=None) to run it sampled")
            if "controller_x0" in kwargs:
                raise TypeError("controller_x0 is the servo's own (its clock starts at t[0]); "
                                "unexpected keyword 'controller_x0'")
            kwargs["controller_x0"] = [float(np.asarray(t, dtype=float).ravel()[0])]
        return fm.simulate_closed_loop(plant, t, self.controller, x0, feedforward=self.feedforward,
                                       outputs=("theta", "theta_dot"), **kwargs)

    def residual(self, plant: fm.FlexibleManipulator, settle: float = 1.0, *, rtol: float = 1e-9,
                 atol: float = 1e-11, samples_per_second: int = 2000, **kwargs: Any) -> ServoResidual:
        """Run on ``plant`` and measure the settle window (as :func:`ocp.residual_vibration` does).

        Parameters
        ----------
        plant : FlexibleManipulator
            The arm it runs on.
        settle : float
            Settle window [s] (> 0).
        rtol, atol : float
            Integrator tolerances (tight by default: this is an evaluation).
        samples_per_second : int
            Output rate; the peaks are taken over the samples.
        **kwargs
            Passed to :meth:`simulate`.

        Returns
        -------
        ServoResidual
        """
        end, t = settle_grid(self.duration, settle, samples_per_second)
        sim = self.simulate(plant, t, rtol=rtol, atol=atol, max_num_steps=1_000_000, **kwargs)
        return ServoResidual.measured(plant, sim, self.goal, self.duration, end)


def servo(model: fm.FlexibleManipulator, move: Any, kp: Any, kd: Any, *, start: Any, goal: Any,
          duration: float | None = None, torque_limit: Any = None, retime: float | None = RETIME,
          samples_per_second: int = 1000, rtol: float = 1e-9, atol: float = 1e-11) -> Servo:
    """Joint PD servo about ``move``'s reference, with its torque as feed-forward.

    Parameters
    ----------
    model : FlexibleManipulator
        The nominal arm the reference is computed on (the plant may differ).
    move : TorqueProfile or OCPSolution
        The move: ``ocp.unshaped_move(...)``, ``ocp.shaped_move(...)``, a
        ``RestToRest`` solution (its ``profile`` and
        ``duration``), or any torque profile with ``casadi_expr``.
    kp, kd : float or array_like (N,)
        Proportional [N m/rad] and derivative [N m s/rad] gains, >= 0
        (:func:`servo_gains` helps choose them).
    start, goal : array_like (N,)
        Shaft angles at rest before and after the move [rad].
    duration : float, optional
        Move time [s]; default the solution's ``duration`` or the profile's
        last knot.
    torque_limit : float or array_like (N,), optional
        The drive limits ``|u_i| <= torque_limit_i`` [N m] (> 0).  The
        servo retimes its reference while a drive saturates (``retime``),
        and :meth:`Servo.simulate` saturates at them unless told otherwise.
        None: no limits known, no retiming (a plain PD).
    retime : float or None
        Time constant [s] (> 0) of the reference clock: while the servo's
        demand exceeds ``torque_limit`` on a joint, the reference and the
        feed-forward run on a clock ``s`` with ``ds/dt = clip(1 - lag /
        retime, 0, 2)``, ``lag`` the arm's lag behind the reference along
        its path [s] (module docstring); otherwise ``ds/dt = 1``.  None:
        they run on the time ``t`` (a plain PD about the reference).
    samples_per_second : int
        Samples of the nominal run the reference splines are fitted to (>= 50).
    rtol, atol : float
        Tolerances of the nominal run.

    Returns
    -------
    Servo

    Raises
    ------
    TypeError, ValueError
        Bad input (naming the argument); RuntimeError if the nominal open-loop
        run fails.
    """
    _v.instance("model", model, fm.FlexibleManipulator, what="a flexmanip.FlexibleManipulator")
    n = model.nu
    profile, T = move_profile(move, duration)
    kp = _v.per_joint("kp", kp, n, high=MAX_GAIN)
    kd = _v.per_joint("kd", kd, n, high=MAX_GAIN)
    start, goal = _v.angles("start", start, n), _v.angles("goal", goal, n)
    if retime is not None:
        retime = _v.duration("retime", retime)
    limit = None
    if torque_limit is not None:
        limit = _v.per_joint("torque_limit", torque_limit, n, low_inclusive=False, what="one per joint [N m]")
    samples_per_second = _v.integer("samples_per_second", samples_per_second, low=50, high=10**6)
    _v.sample_count("samples_per_second", T * samples_per_second, hint="duration * samples_per_second")
    _v.positive("rtol", rtol)
    _v.positive("atol", atol)
    u0 = np.asarray(profile(0.0), dtype=float).reshape(-1)
    if u0.shape != (n,):
        raise ValueError(f"move gives {u0.size} torques, the model has nu = {n}")

    m = max(int(math.ceil(T * samples_per_second)), 20)
    tg = np.linspace(0.0, T, m + 1)
    x0 = fm.static_equilibrium(model, start).x
    nom = fm.simulate(model, tg, profile, x0=x0, rtol=rtol, atol=atol, max_num_steps=1_000_000)
    if not nom.success:
        raise RuntimeError(f"servo: the nominal open-loop run of the move failed: {nom.message}")
    th_i = list(model.theta_indices)
    th = nom.x[:, th_i]
    thd = nom.x[:, [model.nq + i for i in th_i]]
    delta = goal - th[-1]
    v_end = thd[-1]

    t = ca.MX.sym("t")
    tc = ca.fmin(ca.fmax(t, 0.0), T)
    S, Sd, G, Gd = end_blend(tc / T, T)
    ref_th, ref_thd = [], []
    for j in range(n):
        f_th = ca.interpolant(f"theta{j + 1}_nom", "bspline", [tg], th[:, j])
        f_thd = ca.interpolant(f"theta{j + 1}_dot_nom", "bspline", [tg], thd[:, j])
        a = f_th(tc) + delta[j] * S - v_end[j] * T * G
        b = f_thd(tc) + delta[j] * Sd - v_end[j] * Gd
        ref_th.append(ca.if_else(t >= T, goal[j], a))
        ref_thd.append(ca.if_else(t >= T, 0.0, b))
    r_th, r_thd = ca.vertcat(*ref_th), ca.vertcat(*ref_thd)
    reference = ca.Function("servo_reference", [t], [r_th, r_thd], ["t"], ["theta_ref", "theta_dot_ref"])
    y = ca.MX.sym("y", 2 * n)
    if retime is None or limit is None:
        rt, rtd = reference(t)
        u = ca.DM(kp) * (rt - y[:n]) + ca.DM(kd) * (rtd - y[n:])
        controller = ca.Function("servo_pd", [y, t], [u], ["y", "t"], ["u"])
    else:
        # the clock s: the reference and the feed-forward at s; while the demand (clock running) exceeds a
        # drive limit, the clock runs at 1 - lag / retime, lag = e.theta_dot_ref / v_peak^2 the least-squares
        # path-time lag (regularised by the nominal run's peak shaft speed: it fades at the move's ends)
        clock = ca.MX.sym("s")
        rt, rtd = reference(clock)
        v2 = float(np.max(np.sum(thd**2, axis=1)))
        v2 = v2 if v2 > 0 else 1.0
        lag = ca.dot(rt - y[:n], rtd) / v2
        ts = ca.SX.sym("t")
        ff = ca.Function("servo_ff", [ts], [profile.casadi_expr(ts)])
        ff_s, p_term = ff(clock), ca.DM(kp) * (rt - y[:n])
        demand = ff_s + p_term + ca.DM(kd) * (rtd - y[n:])
        saturated = ca.mmax(ca.fabs(demand) / ca.DM(limit)) > 1.0
        rate = ca.if_else(saturated, ca.fmin(ca.fmax(1.0 - lag / retime, 0.0), 2.0), 1.0)
        u = ff_s - ff(t) + p_term + ca.DM(kd) * (rate * rtd - y[n:])
        controller = ca.Function("servo_pd_retimed", [y, t, clock], [u, rate], ["y", "t", "s"], ["u", "s_dot"])
    return Servo(controller, reference, profile, start, goal, T, kp, kd, nom, delta,
                 retime if limit is not None else None, limit)
