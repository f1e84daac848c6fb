"""Closed-loop simulation: feedback laws of measured outputs in the simulator.

:func:`simulate_closed_loop` is the sibling of :func:`flexmanip.simulate` for an
arm under feedback, ``u(t) = sat(u_ff(t) + k(y, t))``: a feed-forward profile,
a law ``k`` of the measured outputs ``y`` (:data:`OUTPUTS`; shaft angles and
rates by default) and an optional saturation ``|u_i| <= torque_limit_i``.

Why it is built this way: a law written as a :class:`casadi.Function`
``k(y, t)`` (or ``(y, t, z) -> (u, z_dot)`` with its own states) is put inside
the CVODES problem, so the feedback is continuous in time, its gains enter the
Newton Jacobian exactly, and one C call integrates the whole grid.  A Python
callable cannot be compiled in, so it runs at a controller ``rate`` [Hz] with
a zero-order hold, through one integrator whose interval origin, length and
held torque are parameters (never rebuilt); a CasADi law with ``rate=`` runs
the same way, as a digital controller does.  Measurement noise is Gaussian per
output, drawn once per sample.  The feed-forward stays the continuous function
of time it is; only the feedback is sampled.  CVODES is the integrator here
(the feedback makes the explicit ODE the natural form); ``accuracy`` sets it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping
from typing import Any, Callable, Sequence

import casadi as ca
import numpy as np

from .model import FlexibleManipulator
from .profiles import Motion, as_profile
from . import _validate as _v
from .results import SimulationResult
from .integrators import selection
from .integrators._common import bound_checker
from .integrators.sundials import _decode_error, capture_stderr
from .simulate import _check_grid, _check_model, _check_numbers, _check_x0

__all__ = ["OUTPUTS", "measurement", "simulate_closed_loop"]

#: measurable outputs, each one value per joint / link (N values)
OUTPUTS: dict[str, str] = {
    "theta": "shaft angles theta_i [rad] (motor encoders)",
    "theta_dot": "shaft rates [rad/s]",
    "hub_angle": "absolute hub angles (model.hub_angles) [rad]",
    "hub_rate": "hub angular rates [rad/s]",
    "tip_deflection": "tip deflection of each link in its hub frame (model.tip_deflection; a tip strain gauge) [m]",
    "tip_rate": "time derivative of the tip deflections [m/s]",
    "tip_acceleration": ("second time derivative of the tip deflections (hub frame, relative to the rigid "
                         "motion) [m/s^2]; depends on the applied torque, so it needs rate="),
    "state": "the whole state x = [q, qdot] (nx values: state feedback, e.g. for ocp.MPC)",
}


def _output_size(name: str, model: FlexibleManipulator) -> int:
    """Values an output gives: ``nx`` for ``"state"``, else one per joint or link."""
    return model.nx if name == "state" else model.nu


# --------------------------------------------------------------------------
# outputs
# --------------------------------------------------------------------------
def _check_outputs(outputs: Any) -> tuple[str, ...]:
    if isinstance(outputs, str):
        outputs = (outputs,)
    try:
        names = tuple(outputs)
    except TypeError:
        raise TypeError(f"outputs must be a sequence of output names ({', '.join(OUTPUTS)}), "
                        f"got {outputs!r}") from None
    if not names:
        raise ValueError(f"outputs must name at least one of {', '.join(OUTPUTS)}")
    for n in names:
        if n not in OUTPUTS:
            raise ValueError(f"outputs: unknown output {n!r}; allowed: {', '.join(OUTPUTS)}")
    if len(set(names)) != len(names):
        raise ValueError(f"outputs must not repeat a name, got {names!r}")
    return names


def measurement(model: FlexibleManipulator, outputs: Sequence[str] = ("theta", "theta_dot")) -> ca.Function:
    """The measured outputs as a CasADi function ``(x, u) -> y``.

    Parameters
    ----------
    model : FlexibleManipulator
        The arm.
    outputs : sequence of str
        Names from :data:`OUTPUTS`, concatenated in this order; each gives
        ``N`` values (one per joint or link), ``"state"`` gives ``nx``.

    Returns
    -------
    casadi.Function
        ``y = measurement(x, u)``, the outputs' values concatenated.  Only
        ``"tip_acceleration"`` depends on the applied torque ``u``.

    Raises
    ------
    ValueError
        If an output name is unknown.
    """
    _check_model(model)
    names = _check_outputs(outputs)
    s = model.symbols()
    q, qd, u, x = s["q"], s["qd"], s["u"], s["x"]
    th = list(model.theta_indices)
    parts = []
    for n in names:
        if n == "state":
            parts.append(x)
        elif n == "theta":
            parts.append(q[th])
        elif n == "theta_dot":
            parts.append(qd[th])
        elif n in ("hub_angle", "hub_rate"):
            beta = model.hub_angles(x)
            parts.append(beta if n == "hub_angle" else ca.mtimes(ca.jacobian(beta, q), qd))
        else:
            w = model.tip_deflection(x)
            J = ca.jacobian(w, q)
            wd = ca.mtimes(J, qd)
            if n == "tip_deflection":
                parts.append(w)
            elif n == "tip_rate":
                parts.append(wd)
            else:
                qdd = model.ode(x, u)[model.nq:]
                parts.append(ca.mtimes(J, qdd) + ca.mtimes(ca.jacobian(wd, q), qd))
    return ca.Function("measurement", [x, u], [ca.vertcat(*parts)], ["x", "u"], ["y"])


# --------------------------------------------------------------------------
# validation
# --------------------------------------------------------------------------
#: highest controller rate [Hz] accepted (a sample per microsecond)
MAX_RATE = 1e6


def _positive_or_none(name: str, value: Any, what: str) -> float | None:
    """None, or a finite real number > 0 (the rate in Hz, bounded by :data:`MAX_RATE`)."""
    if value is None:
        return None
    return _v.real(f"{name} {what}", value, low=0.0, low_inclusive=False, high=MAX_RATE)


def _per_joint(name: str, value: Any, n: int, *, allow_zero: bool, allow_inf: bool) -> np.ndarray:
    return _v.per_joint(name, value, n, low_inclusive=allow_zero, allow_inf=allow_inf,
                        what=f"one per value; {'math.inf: none' if allow_inf else 'finite'}")


#: largest measurement-noise standard deviation accepted (in the output's unit)
MAX_NOISE = 1e6


def _noise_std(noise: Any, names: tuple[str, ...], sizes: list[int]) -> np.ndarray | None:
    ny = sum(sizes)
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(int)
    if noise is None:
        return None
    if isinstance(noise, Mapping):
        std = np.zeros(ny)
        for key, v in noise.items():
            if key not in names:
                raise ValueError(f"noise: {key!r} is not a measured output; outputs = {names!r}")
            i = names.index(key)
            std[offsets[i]:offsets[i + 1]] = _v.per_joint(f"noise[{key!r}]", v, sizes[i], high=MAX_NOISE,
                                                          what="standard deviations >= 0, one per value")
        return std
    return _v.per_joint("noise", noise, ny, high=MAX_NOISE,
                        what=f"standard deviations >= 0, one per output value (len(y) = {ny}), "
                             f"or a dict {{output name: std}}")


def _check_controller(controller: Any, ny: int, nu: int) -> tuple[str, int]:
    """``("none" | "casadi" | "python", number of controller states)``."""
    if controller is None:
        return "none", 0
    if isinstance(controller, ca.Function):
        y_text = f"y ({ny} measured values: N per output name, nx for 'state')"
        _v.casadi_function("controller", controller, inputs=[(ny,), (ny, 1), (ny, 1, None)],
                           outputs=[nu], labels_in=(y_text, "t", "z"),
                           labels_out=(f"u (the model has nu = {nu})", "z_dot"))
        nz = 0
        if controller.n_in() == 3:
            nz = controller.numel_in(2)
            if controller.n_out() < 2:
                raise ValueError(f"controller: a law with states (inputs (y, t, z), z of {nz} entries) must "
                                 f"have a second output z_dot of {nz} entries")
            _v.casadi_function("controller", controller, outputs=[nu, nz],
                               labels_out=(f"u (the model has nu = {nu})", f"z_dot (as z, {nz} entries)"))
        return "casadi", nz
    if callable(controller):
        _v.callable_("controller", controller, signature="k(y, t) -> (nu,)")
        return "python", 0
    raise TypeError(f"controller must be None, a casadi.Function k(y, t) -> u (or (y, t, z) -> (u, z_dot)) or "
                    f"a Python callable k(y, t) -> (nu,), got {type(controller).__name__}")


def _law_expr(controller: ca.Function, y: Any, t: Any, z: Any = None) -> Any:
    """The law's torque (and, for a law with states, ``(u, z_dot)``)."""
    if controller.n_in() == 3:
        out = controller(y, t, z)
        return out[0], out[1]
    return controller(y, t) if controller.n_in() == 2 else controller(y)


# --------------------------------------------------------------------------
# the simulator
# --------------------------------------------------------------------------
def simulate_closed_loop(
    model: FlexibleManipulator,
    t: Any,
    controller: "ca.Function | Callable[[np.ndarray, float], Any] | None",
    x0: Any = None,
    *,
    feedforward: Any = None,
    outputs: Sequence[str] = ("theta", "theta_dot"),
    rate: float | None = None,
    noise: Any = None,
    seed: int | None = None,
    torque_limit: Any = None,
    rtol: float | None = None,
    atol: float | None = None,
    max_step: float | None = None,
    max_num_steps: int = 100000,
    max_state: float = 1e6,
    max_deflection: float = 10.0,
    controller_x0: Any = None,
    accuracy: float | None = None,
) -> SimulationResult:
    """Simulate the arm under feedback ``u = sat(u_ff(t) + k(y, t))``.

    Parameters
    ----------
    model : FlexibleManipulator
        The plant.
    t : array_like (n,)
        Output times [s], strictly increasing, at least 2.
    controller : casadi.Function, callable or None
        The feedback law ``k``.  A :class:`casadi.Function` with inputs
        ``(y)`` or ``(y, t)`` and output ``u`` (``nu``) is integrated inside
        CVODES, continuously (or sampled at ``rate`` if given).  A
        :class:`casadi.Function` ``(y, t, z) -> (u, z_dot)`` is a law with
        its own states ``z`` (a dynamic compensator, an integrator, a
        reference clock), integrated with the arm (continuous only, no
        ``rate``).  A Python callable ``k(y, t) -> (nu,)`` needs ``rate``.
        None: no feedback (the feed-forward alone).
    x0 : array_like (nx,), optional
        Initial state; default rest at zero angles.
    feedforward : TorqueProfile, array_like, callable or None
        Feed-forward torque ``u_ff`` as for :func:`flexmanip.simulate`'s
        ``torque`` (a profile is applied exactly as its ``casadi_expr``).
    outputs : sequence of str
        Measured outputs ``y``, from :data:`OUTPUTS` (default shaft angles
        and rates, ``y = [theta, theta_dot]``), concatenated in this order.
    rate : float, optional
        Controller rate [Hz]: the law is evaluated at ``t[0] + k / rate``
        and its torque held in between (zero-order hold).
    noise : float, array_like or dict, optional
        Standard deviation of Gaussian measurement noise: one value for all
        outputs, ``len(y)`` values, or ``{output name: std}`` (a number or
        ``N`` numbers per name, ``nx`` for ``"state"``).  Drawn at every controller sample (with
        ``rate``), else once per output interval and held over it.
    seed : int, optional
        Seed of ``numpy.random.default_rng`` for the noise.
    torque_limit : float or array_like (nu,), optional
        Saturation ``|u_i| <= torque_limit_i`` [N m] of the applied torque
        (feed-forward plus feedback); ``math.inf`` for none on a joint.
    accuracy : float, optional
        Wanted relative tip-deflection error, as in :func:`flexmanip.simulate`
        (default :data:`flexmanip.integrators.DEFAULT_ACCURACY`); the loop runs
        on CVODES (the feedback law is part of its right-hand side), with the
        tolerances :func:`flexmanip.integrators.tolerances` gives for it.
    rtol, atol : float, optional
        Expert CVODES tolerances instead of ``accuracy``.
    max_step, max_num_steps, max_state, max_deflection
        As in :func:`flexmanip.simulate`.
    controller_x0 : array_like (nz,), optional
        Initial states of a law with states; default zeros.  Their run is
        returned in ``res.stats["controller_state"]`` (``(n, nz)``).

    Returns
    -------
    SimulationResult
        States on ``t`` and in ``res.u`` the applied (saturated) torques: at
        each output time the value applied from it on.  ``res.metadata``
        records the law, outputs, rate, noise, seed and torque limit;
        ``res.stats["saturated"]`` the fraction of output samples at the
        limit, per joint.  A failed integration (step failure, blow-up,
        non-finite controller output) returns the computed prefix with
        ``success=False``, ``status`` and ``message``.

    Raises
    ------
    TypeError, ValueError
        For bad input, naming the argument and the allowed values.
    """
    _check_model(model)
    tt = _check_grid(t)
    _check_numbers(rtol, atol, max_step, max_num_steps, max_state, max_deflection)
    choice = selection.choose(model, "cvodes", accuracy, rtol, atol)
    rtol, atol = choice.rtol, choice.atol
    x0 = model.rest_state() if x0 is None else _check_x0(x0, model.nx)
    names = _check_outputs(outputs)
    nu, nx = model.nu, model.nx
    sizes = [_output_size(n_, model) for n_ in names]
    ny = sum(sizes)
    kind, nz = _check_controller(controller, ny, nu)
    rate = _positive_or_none("rate", rate, "[Hz]")
    if rate is not None:
        _v.sample_count("rate", rate * (tt[-1] - tt[0]), hint="controller samples over t")
    if nz and rate is not None:
        raise ValueError("rate: a law with states (inputs (y, t, z)) is integrated continuously with the arm; "
                         "give rate=None (a sampled law with states: write it as a Python callable that keeps them)")
    if nz:
        z0 = _v.real_array("controller_x0", controller_x0 if controller_x0 is not None else np.zeros(nz), (nz,),
                            shape_text=f"({nz},) (the law's states z)")
    elif controller_x0 is not None:
        raise ValueError("controller_x0: only a law with states (a casadi.Function (y, t, z) -> (u, z_dot)) "
                         "takes initial states; give None")
    else:
        z0 = np.zeros(0)
    if kind == "python" and rate is None:
        raise ValueError("rate: a Python-callable controller runs at a controller rate; give rate= [Hz] "
                         "(or write the law as a casadi.Function k(y, t) to integrate it continuously)")
    if "tip_acceleration" in names and rate is None and kind != "none":
        raise ValueError("outputs: 'tip_acceleration' depends on the applied torque; it needs rate= [Hz] "
                         "(it is then measured with the torque held over the period before each sample)")
    std = _noise_std(noise, names, sizes)
    if seed is not None:
        _v.integer("seed", seed, low=0, high=None)
    limit = None if torque_limit is None else _per_joint("torque_limit", torque_limit, nu,
                                                         allow_zero=False, allow_inf=True)
    if isinstance(feedforward, Motion):
        raise TypeError("feedforward is a prescribed motion; it must be a torque (profile, array or callable)")
    try:
        ff = as_profile(feedforward, tt, nu)
    except ValueError as exc:
        raise ValueError(f"feedforward: {exc}") from None

    start = time.perf_counter()
    from .codegen import simulation_ode

    ts = ca.SX.sym("t")
    ff_fun = ca.Function("u_ff", [ts], [ff.casadi_expr(ts)])
    meas = measurement(model, names)

    def sat(u: Any) -> Any:
        if limit is None:
            return u
        lim = ca.DM(np.where(np.isfinite(limit), limit, 1e300))
        return ca.fmin(ca.fmax(u, -lim), lim)

    if kind == "none":
        mode, n_extra = "open_loop", 0
    elif rate is not None:
        mode, n_extra = "sample_and_hold", nu
    elif std is not None:
        mode, n_extra = "continuous_held_noise", ny
    else:
        mode, n_extra = "continuous", 0

    # the applied torque as an MX expression of (x, physical time, extra parameters); the integrated state
    # XA is the arm's x followed by the law's own states z (if any)
    XA = ca.MX.sym("x", nx + nz)
    X, Z = XA[:nx], XA[nx:]
    Tm = ca.MX.sym("t")
    E = ca.MX.sym("e", n_extra)
    z_dot = ca.MX.zeros(nz)
    if mode == "open_loop":
        u_expr = sat(ff_fun(Tm))
    elif mode == "sample_and_hold":
        u_expr = sat(ff_fun(Tm) + E)
    else:
        y = meas(X, ca.MX.zeros(nu))
        if mode == "continuous_held_noise":
            y = y + E
        if nz:
            k_expr, z_dot = _law_expr(controller, y, Tm, Z)
        else:
            k_expr = _law_expr(controller, y, Tm)
        u_expr = sat(ff_fun(Tm) + k_expr)
    u_fun = ca.Function("u_applied", [XA, Tm, E], [u_expr])

    # DAE in scaled time s in [0, 1]: physical time t0 + h s; p = (t0, h, extra)
    S = ca.MX.sym("s")
    P = ca.MX.sym("p", 2 + n_extra)
    ode_sim = simulation_ode(model)
    tp = P[0] + P[1] * S
    rhs = ode_sim(X, u_fun(XA, tp, P[2:]))
    if nz:
        rhs = ca.vertcat(rhs, ca.Function("z_dot", [XA, Tm, E], [z_dot])(XA, tp, P[2:]))
    dae = {"x": XA, "t": S, "p": P, "ode": P[1] * rhs}
    opts: dict[str, Any] = {"abstol": float(atol), "reltol": float(rtol), "max_num_steps": int(max_num_steps)}
    if max_step is not None:
        opts["max_step_size"] = float(max_step)

    def build(grid: np.ndarray) -> ca.Function:
        return ca.integrator("flexmanip_closed_loop", "cvodes", dae, 0.0, [float(v) for v in grid], opts)

    bound_x = bound_checker(model, max_state, max_deflection)

    def bound(xs: np.ndarray) -> Any:
        return bound_x(xs[:, :nx])
    stats: dict[str, Any] = {"nsteps": 0, "nfevals": 0, "n_calls": 0, "n_samples": 0}

    def accumulate(F: ca.Function) -> None:
        s_ = F.stats()
        for key in ("nsteps", "nfevals"):
            stats[key] += int(s_.get(key, 0) or 0)
        stats["n_calls"] += 1

    one = build(np.array([1.0]))
    n = tt.size
    Xout = np.full((n, nx + nz), np.nan)
    Xout[0] = np.concatenate([x0, z0])
    extra_at = np.zeros((n, n_extra))          # the parameters in force from each output time on
    status, message, reached = "success", "", n - 1

    def step(xa: np.ndarray, ta: float, tb: float, extra: np.ndarray) -> tuple[np.ndarray | None, str, str]:
        """Integrate one interval; (x_b, "", "") or (None, status, message)."""
        try:
            with capture_stderr():
                out = one(x0=xa, p=np.concatenate([[ta, tb - ta], extra]))
            accumulate(one)
        except RuntimeError as exc:
            st, why = _decode_error(exc, max_num_steps)
            return None, st, f"cvodes failed in t in ({ta:.6g}, {tb:.6g}] s (results kept up to t = {ta:.6g} s): {why}"
        xb = np.asarray(out["xf"]).ravel()
        bad = bound(xb[None, :])
        if bad is not None:
            return None, "blow_up", f"stopped at t = {tb:.6g} s: {bad[1]}"
        return xb, "", ""

    if mode in ("continuous", "open_loop"):
        # one call over the whole grid (time origin t[0], unit scale); on failure redo interval by interval
        try:
            with capture_stderr():
                F = build(tt - tt[0])
                out = F(x0=np.concatenate([x0, z0]), p=[tt[0], 1.0])
            accumulate(F)
            Xc = np.asarray(out["xf"]).T
            Xout[:] = Xc
            bad = bound(Xc)
            if bad is not None:
                k, why = bad
                reached = max(k - 1, 0)
                status, message = "blow_up", f"stopped at t = {tt[k]:.6g} s: {why}"
        except RuntimeError:
            stats["n_retries"] = 1
            for k in range(n - 1):
                xb, st, msg = step(Xout[k], tt[k], tt[k + 1], np.zeros(0))
                if xb is None:
                    status, message, reached = st, msg, k
                    break
                Xout[k + 1] = xb
    else:
        rng = np.random.default_rng(seed)
        if mode == "sample_and_hold":
            n_s = int(math.floor((tt[-1] - tt[0]) * rate * (1 + 1e-12) + 1e-9)) if rate else 0
            samples = tt[0] + np.arange(n_s + 1) / rate if rate else np.array([tt[0]])
        else:
            samples = tt.copy()
        # merged event times: output times and controller samples (near-coincident ones merged)
        ev = np.concatenate([tt, samples])
        is_out = np.concatenate([np.ones(n, bool), np.zeros(samples.size, bool)])
        order = np.argsort(ev, kind="stable")
        ev, is_out = ev[order], is_out[order]
        tol = 1e-12 * max(1.0, float(np.max(np.abs(tt))))
        times: list[float] = []
        flags: list[list[bool]] = []          # [is output, is sample]
        for v, o in zip(ev, is_out):
            if times and abs(v - times[-1]) <= tol:
                flags[-1][0 if o else 1] = True
            else:
                times.append(float(v))
                flags.append([bool(o), not o])
        extra = np.zeros(n_extra)
        x = np.concatenate([x0, z0])
        u_prev = np.asarray(u_fun(x, tt[0], extra)).ravel() if mode == "sample_and_hold" else np.zeros(nu)
        k_out = 0
        for j, (tj, (o, smp)) in enumerate(zip(times, flags)):
            if tj > tt[-1] + tol:
                break
            if smp:
                stats["n_samples"] += 1
                if mode == "continuous_held_noise":
                    extra = rng.normal(0.0, std) if std is not None else np.zeros(ny)
                elif mode == "sample_and_hold":
                    yk = np.asarray(meas(x[:nx], u_prev)).ravel()
                    if std is not None:
                        yk = yk + rng.normal(0.0, std)
                    uk = _evaluate_law(controller, kind, yk, tj, nu)
                    if isinstance(uk, str):
                        if o:
                            extra_at[k_out] = extra
                            Xout[k_out] = x
                        status, message = "nan_input", f"stopped at t = {tj:.6g} s: {uk}"
                        reached = k_out if o else k_out - 1
                        break
                    extra = uk
            if o:
                extra_at[k_out] = extra
                Xout[k_out] = x
                if k_out == n - 1:
                    break
                k_out += 1
            tb = times[j + 1]
            xb, st, msg = step(x, tj, tb, extra)
            if xb is None:
                status, message, reached = st, msg, k_out - 1
                break
            x = xb
            if mode == "sample_and_hold":
                u_prev = np.asarray(u_fun(x, tb, extra)).ravel()

    XAr, tr = Xout[: reached + 1], tt[: reached + 1]
    Xr = XAr[:, :nx]
    U = (np.asarray(u_fun.map(tr.size)(XAr.T, tr.reshape(1, -1), extra_at[: reached + 1].T)).T
         if tr.size else np.zeros((0, nu)))
    stats["wall_time"] = time.perf_counter() - start
    if nz:
        stats["controller_state"] = XAr[:, nx:].copy()
    if limit is not None and tr.size:
        stats["saturated"] = [float(np.mean(np.abs(U[:, i]) >= limit[i] * (1 - 1e-12))) for i in range(nu)]
    if status == "success":
        message = (f"closed loop ({mode}) integrated t = {tt[0]:g}..{tt[-1]:g} s with cvodes "
                   f"({stats['nsteps']} steps, {stats['n_samples']} controller samples)")
    metadata = {"function": "simulate_closed_loop", "integrator": "cvodes", "rtol": float(rtol),
                "atol": float(atol), "accuracy": choice.accuracy, "max_step": max_step, "max_num_steps": int(max_num_steps),
                "controller": kind, "mode": mode, "outputs": list(names), "rate": rate,
                "noise": None if std is None else [float(v) for v in std], "seed": seed,
                "torque_limit": None if limit is None else [float(v) for v in limit],
                "feedforward": repr(ff)[:400]}
    return SimulationResult(tr, Xr, U, model.state_names, model.params, status == "success", status, message,
                            stats, metadata, model=model)


def _evaluate_law(controller: Any, kind: str, y: np.ndarray, t: float, nu: int) -> "np.ndarray | str":
    """The law's torque at a sample, or a message saying why it is unusable."""
    if kind == "casadi":
        out = np.asarray(_law_expr(controller, y, t), dtype=float).ravel()
    else:
        raw = controller(y.copy(), float(t))
        shapes = [(nu,), ()] if nu == 1 else [(nu,)]
        out = _v.real_array(f"controller(y, t) at t = {t:.6g} s", raw, shapes, finite=False,
                            allow_nan=True, shape_text=f"({nu},) ({nu} torques, one per joint)").reshape(nu)
    if not np.all(np.isfinite(out)):
        return f"controller output is not finite ({out}) at t = {t:.6g} s"
    return out
