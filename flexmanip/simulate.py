"""Time simulation of the arm: the user-facing functions.

:func:`simulate` (applied joint torques) and :func:`simulate_motion`
(prescribed shaft angles; the free torsional and elastic coordinates are
integrated and the torques that realise the motion returned in ``res.u``)
check their arguments, ask :func:`flexmanip.integrators.choose` which
integrator runs with which tolerances for the ``accuracy`` wanted (the
relative tip-deflection error; ``"auto"`` is Radau IIA in C where it
compiles), and hand the run to it (:mod:`flexmanip.integrators`).  A failed
run returns what it computed, with a status and a message.
"""

from __future__ import annotations

import math
import time
from typing import Any, Callable

import casadi as ca
import numpy as np

from ._symbolic import spd_solve
from . import _validate as _v
from .model import FlexibleManipulator
from .profiles import Motion, PiecewiseConstant, PiecewiseLinear, TorqueProfile, as_profile
from .results import SimulationResult
from .integrators import radau, selection
from .integrators._common import bound_checker
from .integrators.selection import INTEGRATORS
from .integrators.sundials import INTEGRATOR_OPTIONS, _RESERVED_OPTIONS, Run, check_options  # noqa: F401

__all__ = ["simulate", "simulate_motion", "rest_state", "equilibrium_state", "INTEGRATORS"]

# --------------------------------------------------------------------------
# initial states
# --------------------------------------------------------------------------
def rest_state(model: FlexibleManipulator, theta: Any = None) -> np.ndarray:
    """State at rest with the given shaft angles and zero deflection (``model.rest_state``).

    Parameters
    ----------
    model : FlexibleManipulator
        The arm.
    theta : array_like (N,), optional
        Shaft angles [rad]; zeros by default.

    Returns
    -------
    numpy.ndarray (nx,)
    """
    _check_model(model)
    return model.rest_state(theta)


def equilibrium_state(model: FlexibleManipulator, theta: Any = None) -> np.ndarray:
    """Static equilibrium under gravity with the shafts held (``flexmanip.static_equilibrium``).

    Start a simulation there with the holding torques (``static_equilibrium(...).u``)
    to stay at rest.

    Parameters
    ----------
    model : FlexibleManipulator
        The arm.
    theta : array_like (N,), optional
        Held shaft angles [rad]; zeros by default.

    Returns
    -------
    numpy.ndarray (nx,)
        The equilibrium state (zero velocities, static deflections).
    """
    from .equilibrium import static_equilibrium

    return static_equilibrium(model, theta).x


# --------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------
def _check_model(model: Any) -> None:
    _v.instance("model", model, FlexibleManipulator, what="a FlexibleManipulator")


def _check_grid(t: Any) -> np.ndarray:
    return _v.times("t", t)


def _check_x0(x0: Any, n: int, name: str = "x0") -> np.ndarray:
    return _v.real_array(name, x0, (n,), shape_text=f"({n},) (model.nx)")


def _check_numbers(rtol: Any, atol: Any, max_step: Any, max_num_steps: Any,
                   max_state: Any, max_deflection: Any) -> None:
    if rtol is not None:
        _v.real("rtol", rtol, low=0.0, low_inclusive=False, high=1.0)  # a relative error above 1 is none
    if atol is not None:
        _v.positive("atol", atol)
    if max_step is not None:
        _v.positive("max_step", max_step, allow_inf=True)
    _v.integer("max_num_steps", max_num_steps, low=1)
    _v.positive("max_state", max_state, allow_inf=True)
    _v.positive("max_deflection", max_deflection, allow_inf=True)


def _check_chunks(chunks: Any) -> None:
    if chunks is not None:
        _v.integer("chunks", chunks, low=1)


def _check_progress(progress: Any) -> None:
    _v.callable_("progress", progress, signature="progress(t_reached, t_end)", allow_none=True)


def _choose(model: FlexibleManipulator, integrator: Any, accuracy: Any, rtol: Any, atol: Any,
            options: dict) -> selection.Choice:
    """The integrator and tolerances of a run; ``**options`` are SUNDIALS plugin options."""
    kind = _v.choice("integrator", integrator, INTEGRATORS)
    if options and kind in ("auto", "radau"):
        raise ValueError(f"options: {sorted(options)} are SUNDIALS plugin options; they need "
                         f"integrator='cvodes' or 'idas' (integrator={kind!r} takes none)")
    choice = selection.choose(model, kind, accuracy, rtol, atol)
    check_options(options, choice.integrator)
    return choice


#: Largest |xdot| at the start that counts as a physical problem.  Beyond it (gravity = 1e300, a
#: torque of 1e300, ...) CVODES's first-step estimate overflows and it returned the initial state
#: with "success"; such inputs are refused instead.
MAX_START_RATE = 1e100


def _check_start(model: FlexibleManipulator, x0: np.ndarray, u0: Any) -> None:
    """Refuse a start whose state derivative is not finite or beyond :data:`MAX_START_RATE`."""
    u0 = np.asarray(u0, dtype=float).ravel()
    if not np.all(np.isfinite(u0)):
        return                          # a non-finite torque is reported as status "nan_input"
    with np.errstate(all="ignore"):
        xdot = np.asarray(model.ode(x0, u0), dtype=float).ravel()
    worst = float(np.max(np.abs(xdot), initial=0.0)) if np.all(np.isfinite(xdot)) else math.inf
    if worst > MAX_START_RATE:
        raise ValueError(f"the state derivative at t[0] is {'not finite' if worst == math.inf else f'{worst:.3g}'}"
                         f" (> {MAX_START_RATE:g}): the parameters (gravity = {model.params.gravity!r}), the "
                         "torque at t[0] or x0 are out of any physical range")


# --------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------
def simulate(
    model: FlexibleManipulator,
    t: Any,
    torque: Any = None,
    x0: Any = None,
    integrator: str = "auto",
    rtol: float | None = None,
    atol: float | None = None,
    max_step: float | None = None,
    max_num_steps: int = 100000,
    *,
    accuracy: float | None = None,
    hold: str = "constant",
    max_state: float = 1e6,
    max_deflection: float = 10.0,
    chunks: int | None = None,
    progress: Callable[[float, float], None] | None = None,
    **options: Any,
) -> SimulationResult:
    """Simulate the arm under joint torques.

    Parameters
    ----------
    model : FlexibleManipulator
        The arm.
    t : array_like (n,)
        Output times [s], strictly increasing, at least 2; the simulation
        starts at ``t[0]``.
    torque : TorqueProfile, callable, array_like or None
        Joint torques [N m]: a profile (:class:`Sine`, :class:`Step`, ...,
        integrated exactly as a CasADi expression of time); an array of shape
        ``(n, nu)`` on ``t`` (held piecewise-constant, ``torque[k]`` on
        ``[t[k], t[k+1])``, or linear with ``hold="linear"``); a Python
        callable ``t -> (nu,)``, *sampled on the grid* ``t`` and then treated
        like an array (so its resolution is that of ``t``); or None (no
        torque).  Arrays and sampled callables on a uniform grid are fed
        interval by interval (the integrator restarts at every sample, so
        the jumps of a zero-order hold are resolved exactly); on a
        non-uniform grid they are CasADi's piecewise control input, one call.
    x0 : array_like (nx,), optional
        Initial state; default: rest at zero angles (see also
        :func:`rest_state`, :func:`equilibrium_state`).
    integrator : {"auto", "radau", "cvodes", "idas"}
        ``"auto"`` (default): the fastest that meets ``accuracy``, Radau IIA(5)
        compiled to C where a C compiler works, else CVODES (one
        ``CompilationWarning`` per model).  ``"radau"``: that one (CVODES
        with the warning where it cannot compile; no ``**options``);
        ``"cvodes"``: BDF on the explicit ODE; ``"idas"``: BDF on the
        implicit DAE ``M(q) a = f(q, qdot, u)`` (:mod:`flexmanip.integrators`).
    rtol, atol : float, optional
        Expert tolerances of a named integrator (> 0), instead of
        ``accuracy``; they mean different things per integrator: CVODES and
        IDAS test the local error of every state, Radau that of the
        positions only (the torsion with ``atol`` at most 1e-12 rad), so
        the same ``rtol`` gives Radau ~10x the tip error of CVODES
        (:data:`flexmanip.integrators.DELIVERED` lists what each delivered).
        Given without ``integrator`` they are CVODES's (``atol`` default
        ``rtol / 100``).
    accuracy : float, optional
        Wanted relative tip-deflection error (largest tip-deflection error over
        the run divided by the largest tip deflection), in [1e-10, 1e-2];
        default :data:`flexmanip.integrators.DEFAULT_ACCURACY`.  The package
        picks the tolerances (:func:`flexmanip.integrators.tolerances`),
        measured on forced responses; torque steps and long horizons may
        need a check against a tighter run.
    max_step : float, optional
        Largest integrator step [s].
    max_num_steps : int
        Largest number of steps per output interval (>= 1).
    hold : {"constant", "linear"}
        Interpolation of torque arrays and sampled callables.
    max_state : float
        Blow-up bound on ``max |x_i|``. Default 1e6.
    max_deflection : float
        Blow-up bound on any nodal deflection, in link lengths. Default 10.
    chunks : int, optional
        Number of integrator calls a uniform grid is split into (progress
        reports and blow-up checks happen between them). Default: for
        uniform grids longer than 64 points the divisor of ``len(t) - 1``
        in 4..16 nearest to 8 (1 if there is none), else 1.
    progress : callable, optional
        ``progress(t_reached, t_end)`` after every chunk.
    **options
        Further SUNDIALS plugin options for ``casadi.integrator``.

    Returns
    -------
    SimulationResult
        On failure (step failure, non-finite torque, blow-up) the prefix
        already computed, with ``success=False``, ``status`` and ``message``.
    """
    _check_model(model)
    tt = _check_grid(t)
    _check_numbers(rtol, atol, max_step, max_num_steps, max_state, max_deflection)
    _check_progress(progress)
    choice = _choose(model, integrator, accuracy, rtol, atol, options)
    kind, rtol, atol = choice.integrator, choice.rtol, choice.atol
    x0 = model.rest_state() if x0 is None else _check_x0(x0, model.nx)
    hold = _v.choice("hold", hold, ("constant", "linear"))
    _check_chunks(chunks)
    if isinstance(torque, Motion):
        raise TypeError(f"torque is a prescribed motion ({type(torque).__name__}); "
                        "use flexmanip.simulate_motion(model, t, motion) for prescribed shaft angles")
    try:
        profile = as_profile(torque, tt, model.nu, hold=hold)
    except ValueError as exc:
        raise ValueError(f"torque: {exc}") from None
    _check_start(model, x0, profile(float(tt[0])))

    start = time.perf_counter()
    u_samples = profile.sample(tt)
    # piecewise-constant data on this very grid: feed it as the control input
    on_grid = (isinstance(profile, (PiecewiseConstant, PiecewiseLinear)) and profile.times.shape == tt.shape
               and np.array_equal(profile.times, tt))
    control = "linear" if isinstance(profile, PiecewiseLinear) else "constant"
    n_use, nan_msg = tt.size, ""
    bad = ~np.all(np.isfinite(u_samples), axis=1)
    if np.any(bad):
        k = int(np.argmax(bad))
        joint = int(np.argmax(~np.isfinite(u_samples[k]))) + 1
        nan_msg = f"torque of joint {joint} is not finite ({u_samples[k, joint - 1]}) at t = {tt[k]:.6g} s"
        # zero-order hold: the state at t[k] is still valid; linear: only up to t[k-1]
        n_use = k + 1 if (on_grid and control == "constant") else k
        if not on_grid and isinstance(profile, (PiecewiseConstant, PiecewiseLinear)):
            # a NaN knot would poison the whole CasADi expression: keep the finite knots before it
            rows = np.all(np.isfinite(profile.values), axis=1)
            keep = max(int(np.argmax(~rows)), 1) if not np.all(rows) else profile.values.shape[0]
            profile = type(profile)(profile.times[:keep], profile.values[:keep]) if np.all(
                np.isfinite(profile.values[:keep])) else profile
    metadata = {"integrator": kind, "rtol": float(rtol), "atol": float(atol), "accuracy": choice.accuracy,
                "fallback": choice.fallback, "max_step": max_step, "max_num_steps": int(max_num_steps),
                "torque": _describe(profile), "torque_input": "control" if on_grid else "expression",
                "restart_each_interval": bool(on_grid),
                "function": "simulate"}
    if n_use < 2:
        return SimulationResult(tt[:n_use], np.tile(x0, (n_use, 1)), u_samples[:n_use], model.state_names,
                                model.params, False, "nan_input", nan_msg + "; nothing integrated",
                                {"wall_time": time.perf_counter() - start}, metadata, model=model)

    if kind == "radau":
        return radau.simulate_torque(model, tt[:n_use], profile, u_samples, x0, nan_msg, metadata, start,
                                     rtol=rtol, atol=atol, max_step=max_step, max_num_steps=max_num_steps,
                                     max_state=max_state, max_deflection=max_deflection, chunks=chunks,
                                     progress=progress)
    if kind == "cvodes":
        from .codegen import compile_for_run      # big models: compile when this run pays for it
        compile_for_run(model, float(tt[n_use - 1] - tt[0]))
        metadata["compiled"] = model.compiled is not None

    ts = ca.SX.sym("t")
    u_fun = None if on_grid else ca.Function("u_of_t", [ts], [profile.casadi_expr(ts)])

    def z0_fun(x, t0):
        # the torque exactly as the integrator sees it (the expression, or the held sample)
        u0 = (np.asarray(u_fun(float(t0))).ravel() if u_fun is not None
              else u_samples[min(int(np.searchsorted(tt, t0)), tt.size - 1)])
        q = x[: model.nq]
        return np.linalg.solve(np.asarray(model.mass_matrix(q)), np.asarray(model.force(x, u0)).ravel())

    runner = Run(model, kind, tt[:n_use], profile, u_samples[:n_use] if on_grid else None, x0, z0_fun,
                  rtol=rtol, atol=atol, max_step=max_step, max_num_steps=max_num_steps, options=options,
                  dynamics=None, nx=model.nx, nu=model.nu,
                  bound=bound_checker(model, max_state, max_deflection), chunks=chunks, progress=progress,
                  control=control)
    X, t_done, status, message = runner.run()
    metadata["restart_each_interval"] = bool(on_grid and runner.by_interval)
    if status == "success" and nan_msg:
        status, message = "nan_input", f"stopped at t = {t_done[-1]:.6g} s: {nan_msg}"
    stats = dict(runner.stats)
    stats["wall_time"] = time.perf_counter() - start
    if status == "success":
        message = f"integrated t = {tt[0]:g}..{tt[-1]:g} s with {kind} ({stats['nsteps']} steps)"
    return SimulationResult(t_done, X, u_samples[: t_done.size], model.state_names, model.params,
                            status == "success", status, message, stats, metadata, model=model)


def _describe(profile: TorqueProfile) -> str:
    with np.printoptions(threshold=8, edgeitems=2):     # a long profile's arrays summarised, not printed
        text = repr(profile)
    return text if len(text) < 400 else text[:397] + "..."


# --------------------------------------------------------------------------
# prescribed motion
# --------------------------------------------------------------------------
def simulate_motion(
    model: FlexibleManipulator,
    t: Any,
    motion: Any,
    x0: Any = None,
    integrator: str = "auto",
    rtol: float | None = None,
    atol: float | None = None,
    max_step: float | None = None,
    max_num_steps: int = 100000,
    *,
    accuracy: float | None = None,
    max_state: float = 1e6,
    max_deflection: float = 10.0,
    chunks: int | None = None,
    progress: Callable[[float, float], None] | None = None,
    **options: Any,
) -> SimulationResult:
    """Simulate with the shaft angles prescribed; return the torques that realise them.

    The free coordinates ``r`` (torsional ``psi`` and elastic ``w, s``) obey
    the rows of ``M qddot = f`` that belong to them, with ``theta``,
    ``theta_dot``, ``theta_ddot`` of the motion substituted::

        M_rr r_ddot = f_r(q, qdot, u=0) - M_r,theta theta_ddot,

    and the motor torques are the ``theta`` rows,
    ``u = (M qddot - f(q, qdot, u=0))_theta``.

    Parameters
    ----------
    model : FlexibleManipulator
        The arm.
    t : array_like (n,)
        Output times [s].
    motion : Motion or callable
        A :class:`~flexmanip.profiles.Motion` (``SmoothSpinUp``,
        ``QuinticMove``, or your own with ``casadi_expr``), integrated
        exactly; or a callable ``t -> (theta, theta_dot, theta_ddot)``,
        which is sampled on ``t`` and interpolated between the samples by
        quintic Hermite polynomials (matching angle, rate and acceleration
        at every sample).
    x0 : array_like (nx,), optional
        Initial full state; its ``theta`` entries are replaced by the
        motion's. Default: zero deflection and rates of the free
        coordinates.
    integrator, rtol, atol, accuracy, max_step, max_num_steps, max_state, max_deflection, chunks, progress, **options
        As in :func:`simulate` (``accuracy``: the relative error of the free
        coordinates' tip deflections).

    Returns
    -------
    SimulationResult
        Full state (``theta`` from the motion) and ``u`` the realising torques.
    """
    _check_model(model)
    tt = _check_grid(t)
    _check_numbers(rtol, atol, max_step, max_num_steps, max_state, max_deflection)
    _check_progress(progress)
    choice = _choose(model, integrator, accuracy, rtol, atol, options)
    kind, rtol, atol = choice.integrator, choice.rtol, choice.atol
    x_full0 = model.rest_state() if x0 is None else _check_x0(x0, model.nx)
    _check_chunks(chunks)
    _check_start(model, x_full0, np.zeros(model.nu))
    if isinstance(motion, Motion):
        if motion.n != model.nu:
            raise ValueError(f"motion drives {motion.n} joints, the model has nu = {model.nu}")
        mot = motion
    elif isinstance(motion, TorqueProfile):
        raise TypeError(f"motion is a torque profile ({type(motion).__name__}); use "
                        "flexmanip.simulate(model, t, torque) for applied torques")
    elif callable(motion):
        mot = _SampledMotion.from_callable(motion, tt, model.nu)
        if mot.first_bad is not None:           # keep the finite samples; the run stops there
            mot = _SampledMotion(mot.times[: max(mot.first_bad, 2)], mot.th[: max(mot.first_bad, 2)],
                                 mot.thd[: max(mot.first_bad, 2)], mot.thdd[: max(mot.first_bad, 2)],
                                 first_bad=mot.first_bad)
    else:
        raise TypeError(f"motion must be a Motion or a callable t -> (theta, theta_dot, theta_ddot), "
                        f"got {type(motion).__name__}")

    start = time.perf_counter()
    nq, nu = model.nq, model.nu
    th_idx = list(model.theta_indices)
    free = [i for i in range(nq) if i not in set(th_idx)]
    nr = len(free)
    metadata = {"integrator": kind, "rtol": float(rtol), "atol": float(atol), "accuracy": choice.accuracy,
                "fallback": choice.fallback, "max_step": max_step,
                "max_num_steps": int(max_num_steps), "motion": repr(motion)[:400], "function": "simulate_motion"}

    tsym = ca.SX.sym("t")
    th, thd, thdd = mot.casadi_expr(tsym)
    motion_fun = ca.Function("motion", [tsym], [th, thd, thdd])
    samples = [np.asarray(v, dtype=float) for v in motion_fun.map(tt.size)(tt.reshape(1, -1))]
    bad = ~np.all(np.isfinite(np.vstack(samples)), axis=0)
    if isinstance(mot, _SampledMotion) and mot.first_bad is not None:
        bad = np.zeros(tt.size, dtype=bool)
        bad[mot.first_bad:] = True
    n_use, nan_msg = tt.size, ""
    if np.any(bad):
        k = int(np.argmax(bad))
        nan_msg = f"the prescribed motion is not finite at t = {tt[k]:.6g} s"
        n_use = k

    def full_state(r: ca.SX, t_: ca.SX) -> tuple[ca.SX, ca.SX]:
        a, ad, add = mot.casadi_expr(t_)
        q = ca.SX.zeros(nq)
        qd = ca.SX.zeros(nq)
        q[th_idx] = a
        qd[th_idx] = ad
        if nr:
            q[free] = r[:nr]
            qd[free] = r[nr:]
        return ca.vertcat(q, qd), add

    def dynamics(kind_: str, r: ca.SX, u: ca.SX, t_: ca.SX) -> dict:
        x, add = full_state(r, t_)
        M = model.mass_matrix(x[:nq])
        f = model.force(x, ca.DM.zeros(nu))
        rhs = f[free] - ca.mtimes(M[free, th_idx], add)
        if kind_ == "cvodes":
            return {"ode": ca.vertcat(r[nr:], spd_solve(M[free, free], rhs))}   # M_rr is SPD
        a = ca.SX.sym("a", nr)
        return {"ode": ca.vertcat(r[nr:], a), "z": a, "alg": ca.mtimes(M[free, free], a) - rhs}

    # reduced state -> full state and realising torque, on the grid
    r_sym = ca.SX.sym("r", 2 * nr)
    x_sym, add_sym = full_state(r_sym, tsym)
    M_s = model.mass_matrix(x_sym[:nq])
    f_s = model.force(x_sym, ca.DM.zeros(nu))
    if nr:
        rdd = spd_solve(M_s[free, free], f_s[free] - ca.mtimes(M_s[free, th_idx], add_sym))
    else:
        rdd = ca.SX.zeros(0)
    qdd = ca.SX.zeros(nq)
    qdd[th_idx] = add_sym
    if nr:
        qdd[free] = rdd
    tau = (ca.mtimes(M_s, qdd) - f_s)[th_idx]
    post = ca.Function("post", [r_sym, tsym], [x_sym, tau])

    rdd_fun = ca.Function("rdd", [r_sym, tsym], [rdd])

    def z0_fun(r, t0):
        return np.asarray(rdd_fun(r, t0)).ravel()

    r0 = np.concatenate([x_full0[:nq][free], x_full0[nq:][free]])
    if nr == 0 or n_use < 2:
        R = np.zeros((max(n_use, 0), 2 * nr))
        if n_use >= 1:
            R[:] = r0
        t_done = tt[:n_use]
        status = "success" if not nan_msg else "nan_input"
        message = nan_msg
        stats: dict[str, Any] = {"nsteps": 0}
        if nr and n_use < 2:
            message = nan_msg + "; nothing integrated"
    elif kind == "radau":
        R, t_done, status, message, stats = radau.motion_free(
            model, tt[:n_use], motion_fun, r0, free, th_idx, rtol=rtol, atol=atol, max_step=max_step,
            max_num_steps=max_num_steps, max_state=max_state, max_deflection=max_deflection, chunks=chunks,
            progress=progress)
        if status == "success" and nan_msg:
            status, message = "nan_input", f"stopped at t = {t_done[-1]:.6g} s: {nan_msg}"
    else:
        w_index, lengths = [], []
        for link, idx in zip(model.params.links, model.elastic_indices):
            for j in idx[0::2]:
                w_index.append(free.index(j))
                lengths.append(link.length)
        runner = Run(model, kind, tt[:n_use], None, None, r0, z0_fun, rtol=rtol, atol=atol,
                      max_step=max_step, max_num_steps=max_num_steps, options=options,
                      dynamics=dynamics, nx=2 * nr, nu=0,
                      bound=bound_checker(model, max_state, max_deflection, w_index, lengths),
                      chunks=chunks, progress=progress)
        # the motion enters through the time expression: make_integrator needs a "profile"
        runner.profile = _NoTorque()
        R, t_done, status, message = runner.run()
        stats = dict(runner.stats)
        if status == "success" and nan_msg:
            status, message = "nan_input", f"stopped at t = {t_done[-1]:.6g} s: {nan_msg}"
    if t_done.size:
        X, U = (np.asarray(v) for v in post.map(t_done.size)(R.T, t_done.reshape(1, -1)))
        X, U = X.T, U.T
    else:
        X, U = np.zeros((0, model.nx)), np.zeros((0, nu))
    stats["wall_time"] = time.perf_counter() - start
    if status == "success":
        message = f"prescribed motion integrated t = {tt[0]:g}..{tt[-1]:g} s with {kind}"
    return SimulationResult(t_done, X, U.reshape(-1, nu), model.state_names, model.params,
                            status == "success", status, message, stats, metadata, model=model)


class _NoTorque(TorqueProfile):
    """Empty torque (the prescribed-motion DAE has no input)."""

    nu = 0

    def __call__(self, t: float) -> np.ndarray:
        return np.zeros(0)

    def casadi_expr(self, t: ca.SX) -> ca.SX:
        return ca.SX.zeros(0)


class _SampledMotion(Motion):
    """A motion callable sampled on a grid, quintic-Hermite interpolated (C2, matches the samples)."""

    def __init__(self, times: np.ndarray, th: np.ndarray, thd: np.ndarray, thdd: np.ndarray,
                 first_bad: int | None = None) -> None:
        self.times, self.th, self.thd, self.thdd = times, th, thd, thdd
        self._n = th.shape[1]
        if first_bad is None:
            finite = np.all(np.isfinite(np.hstack([th, thd, thdd])), axis=1)
            first_bad = None if np.all(finite) else int(np.argmax(~finite))
        self.first_bad = first_bad

    @property
    def n(self) -> int:  # type: ignore[override]
        return self._n

    @classmethod
    def from_callable(cls, motion: Callable, tt: np.ndarray, nu: int) -> "_SampledMotion":
        rows = []
        for tk in tt:
            try:
                out = motion(float(tk))
                th, thd, thdd = (np.asarray(v, dtype=float).reshape(-1) for v in out)
            except (TypeError, ValueError) as exc:
                raise TypeError("motion callable must return (theta, theta_dot, theta_ddot), each of "
                                f"shape ({nu},); failed at t = {tk}: {exc}") from None
            for name, v in (("theta", th), ("theta_dot", thd), ("theta_ddot", thdd)):
                if v.shape != (nu,):
                    raise ValueError(f"motion callable: {name} must have shape ({nu},), got {v.shape} at t = {tk}")
            rows.append((th, thd, thdd))
        th, thd, thdd = (np.array([r[i] for r in rows]) for i in range(3))
        return cls(tt.copy(), th, thd, thdd)

    def casadi_expr(self, t: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        tv = self.times
        h = np.diff(tv)
        br = ca.DM(tv[1:-1]) if tv.size > 2 else None

        def lookup(vals: np.ndarray) -> ca.SX:
            if br is None:
                return ca.SX(float(vals[0]))
            return ca.pw_const(t, br, ca.DM(vals))

        t_left = lookup(tv[:-1])
        hh = lookup(h)
        s = ca.fmin(ca.fmax((t - t_left) / hh, 0.0), 1.0)
        outs = ([], [], [])
        for j in range(self._n):
            p0, p1 = self.th[:-1, j], self.th[1:, j]
            v0, v1 = self.thd[:-1, j] * h, self.thd[1:, j] * h
            a0, a1 = self.thdd[:-1, j] * h**2, self.thdd[1:, j] * h**2
            # quintic Hermite coefficients in s on each interval
            c = [p0, v0, a0 / 2,
                 10 * (p1 - p0) - 6 * v0 - 4 * v1 - 1.5 * a0 + 0.5 * a1,
                 -15 * (p1 - p0) + 8 * v0 + 7 * v1 + 1.5 * a0 - a1,
                 6 * (p1 - p0) - 3 * v0 - 3 * v1 - 0.5 * a0 + 0.5 * a1]
            cs = [lookup(ci) for ci in c]
            pos = sum(cs[k] * s**k for k in range(6))
            vel = sum(k * cs[k] * s ** (k - 1) for k in range(1, 6)) / hh
            acc = sum(k * (k - 1) * cs[k] * s ** (k - 2) for k in range(2, 6)) / hh**2
            outs[0].append(pos)
            outs[1].append(vel)
            outs[2].append(acc)
        return tuple(ca.vertcat(*o) for o in outs)  # type: ignore[return-value]
