"""Time simulation of the arm: the SUNDIALS integrators of CasADi, and Radau IIA in C.

Three integrators of ``M(q) qddot = f(q, qdot, u)``:

* ``integrator="radau"``: Radau IIA (order 5, L-stable) with step control, its
  step loop compiled to C (:mod:`flexmanip.structural`).  Its step follows the
  accuracy in the modes that carry the motion, not the highest (undamped)
  finite-element mode, which limits BDF's step: ~600 steps per simulated
  second at 1e-3 relative tip error on every mesh, 10-50x less work than
  CVODES (``benchmarks/work_precision.py``).  Tolerances per accuracy level:
  :func:`flexmanip.structural.tolerances`.

* ``integrator="cvodes"``: the explicit ODE ``xdot = (qdot, M^-1 f)``
  (``model.ode``), integrated by CVODES with BDF and Newton iterations on the
  AD Jacobian;
* ``integrator="idas"``: the implicit index-1 DAE with the accelerations
  ``a`` as algebraic variables, ``qdot' = a``, ``0 = M(q) a - f(q, qdot, u)``
  (no explicit inverse), integrated by IDAS from consistent ``a(0)``.

The torque enters the integrator as a CasADi expression of time
(``profile.casadi_expr``); one C call then integrates a whole chunk of the
output grid (``tout``).  Uniform grids are integrated in a few chunks by one
integrator whose time origin is a parameter, so a failure or a blow-up keeps
every chunk before it; inside the failing chunk the integration is redone
interval by interval to keep the computed prefix.

A piecewise-constant torque array on the output grid (and a sampled Python
callable) is a parameter instead, updated interval by interval: the
integrator restarts at every switch.  Measured on the paper arm (1 s, rtol
1e-6, compiled right-hand side, sine samples held on n points): restarting is
faster than one call with CasADi's per-interval control input ``u`` (whose BDF
history straddles the jumps: n = 101: 1.76 s vs 1.82 s; n = 1001: 2.32 s vs
2.57 s; n = 5001: 5.98 s vs 7.44 s) and much faster than the same data as a
``pw_const`` expression of time (n = 1001: 12.4 s).  Non-uniform grids use the
control input in one call.

:func:`simulate_motion` prescribes the shaft angles and integrates the free
(torsional and elastic) coordinates; the torques that realise the motion are
returned in ``res.u``.
"""

from __future__ import annotations

import math
import re
import sys
import threading
import time
from collections import OrderedDict
from contextlib import contextmanager
from typing import Any, Callable, Iterator

import casadi as ca
import numpy as np

from ._symbolic import spd_solve
from . import _validate as _v
from .model import FlexibleManipulator
from .profiles import Motion, PiecewiseConstant, PiecewiseLinear, TorqueProfile, as_profile
from .results import SimulationResult

__all__ = ["simulate", "simulate_motion", "rest_state", "equilibrium_state", "INTEGRATORS"]

INTEGRATORS = ("cvodes", "idas", "radau")

# SUNDIALS return flags -> (status, explanation)
_FLAGS = {
    "TOO_MUCH_WORK": ("step_failure", "too many steps in one output interval (max_num_steps = {mns})"),
    "ERR_FAIL": ("step_failure", "the error test failed repeatedly (step-size collapse)"),
    "CONV_FAIL": ("step_failure", "the Newton iteration failed to converge repeatedly (step-size collapse)"),
    "TOO_MUCH_ACC": ("step_failure", "the requested accuracy is too high for double precision"),
    "LSETUP_FAIL": ("step_failure", "the linear-solver setup failed (singular iteration matrix)"),
    "LSOLVE_FAIL": ("step_failure", "the linear solve failed"),
    "RHSFUNC_FAIL": ("step_failure", "the right-hand side could not be evaluated (NaN/Inf)"),
    "RES_FAIL": ("step_failure", "the DAE residual could not be evaluated (NaN/Inf)"),
    "REP_RES": ("step_failure", "the DAE residual failed repeatedly (NaN/Inf)"),
    "REP_RHS": ("step_failure", "the right-hand side failed repeatedly (NaN/Inf)"),
    "FIRST_RHS": ("step_failure", "the right-hand side failed at the first call"),
    "CONSTR_FAIL": ("step_failure", "an inequality constraint failed"),
    "ILL_INPUT": ("step_failure", "illegal input to the integrator"),
}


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
    _v.real("rtol", rtol, low=0.0, low_inclusive=False, high=1.0)      # a relative error above 1 is none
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


def _check_integrator(kind: Any) -> str:
    return _v.choice("integrator", kind, INTEGRATORS)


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


# SUNDIALS plugin options a user may pass through ``**options`` (CasADi 3.6-3.8).  The ones flexmanip
# sets from its own arguments are refused with the argument to use; the IDAS start-up options
# (calc_ic, suppress_algebraic, init_xdot, first_time) belong to flexmanip's consistent-start
# formulation and are not offered.
_COMMON_OPTIONS = (
    "disable_internal_warnings", "fsens_err_con", "interpolation_type", "linear_solver",
    "linear_solver_options", "max_krylov", "max_multistep_order", "max_order", "newton_scheme",
    "nonlin_conv_coeff", "quad_err_con", "scale_abstol", "second_order_correction", "sensitivity_method",
    "step0", "steps_per_checkpoint", "stop_at_end", "use_preconditioner", "print_stats", "print_time",
    "record_time", "verbose",
)
INTEGRATOR_OPTIONS = {
    "cvodes": _COMMON_OPTIONS + ("always_recalculate_jacobian", "fsens_all_at_once", "linear_multistep_method",
                                 "min_step_size", "nonlinear_solver_iteration"),
    "idas": _COMMON_OPTIONS + ("abstolv", "cj_scaling", "constraints"),
    "radau": (),            # flexmanip's own integrator: no SUNDIALS plugin options
}
_RESERVED_OPTIONS = {
    "abstol": "atol", "reltol": "rtol", "max_num_steps": "max_num_steps", "max_step_size": "max_step",
    "grid": "t (the output grid)", "t0": "t (the output grid)", "tf": "t (the output grid)",
    "output_t0": "t (the output grid)",
}


def _check_options(options: Any, kind: str) -> dict:
    """The ``**options`` of :func:`simulate` / :func:`simulate_motion`, against the plugin's allow-list."""
    return _v.check_options("options", options, INTEGRATOR_OPTIONS[kind], _RESERVED_OPTIONS)


# --------------------------------------------------------------------------
# the integrator
# --------------------------------------------------------------------------
def _dynamics(model: FlexibleManipulator, kind: str, x: ca.SX, u: ca.SX, scale: Any = 1.0) -> dict:
    """DAE pieces of the model: ``ode`` (and ``z``, ``alg`` for IDAS), time scaled by ``scale``."""
    if kind == "cvodes":
        return {"ode": scale * model.ode(x, u)}
    nq = model.nq
    a = ca.SX.sym("a", nq)
    q, qd = x[:nq], x[nq:]
    alg = ca.mtimes(model.mass_matrix(q), a) - model.force(x, u)
    return {"ode": scale * ca.vertcat(qd, a), "z": a, "alg": alg}


def _make_integrator(
    model: FlexibleManipulator,
    kind: str,
    tout: np.ndarray,
    torque: "TorqueProfile | None",
    *,
    rtol: float,
    atol: float,
    max_step: float | None,
    max_num_steps: int,
    options: dict | None = None,
    dynamics: Callable[..., dict] | None = None,
    nx: int | None = None,
    nu: int | None = None,
    control: str = "constant",
) -> ca.Function:
    """Build the CasADi integrator of the arm over the relative grid ``tout``.

    The returned Function integrates from relative time 0 over ``tout``
    (``tout[0] == 0``); the absolute time is ``p[0] + tau`` with the time
    origin ``p[0]``, so the same integrator serves every chunk of a uniform
    grid.  The torque is ``torque.casadi_expr(p[0] + tau)``, or, when
    ``torque`` is None, the control input ``u`` (one column per output
    time, the value on the interval ending there).

    This is the one place where the integrator is assembled; compiled
    dynamics can be plugged in here (``dynamics``).

    Parameters
    ----------
    model : FlexibleManipulator
    kind : {"cvodes", "idas"}
    tout : numpy.ndarray
        Relative output grid, starting at 0.
    torque : TorqueProfile or None
        Torque as a function of time, or None for the control input ``u``.
    rtol, atol, max_step, max_num_steps
        SUNDIALS tolerances and step limits.
    options : dict, optional
        Further plugin options passed to ``casadi.integrator``.
    dynamics : callable, optional
        ``(kind, x, u, t) -> dict(ode=..., [z=..., alg=...])``; default: the
        model's equations (:func:`_dynamics`).
    nx, nu : int, optional
        State and input sizes (default: the model's).
    control : {"constant", "linear"}
        With ``torque=None``: the control input ``u`` holds the torque
        (``nu`` values per interval), or the intercept and slope of a torque
        linear in time, ``u[:nu] + u[nu:] * tau`` (``2 nu`` values).
    """
    nx = model.nx if nx is None else nx
    nu = model.nu if nu is None else nu
    key = None
    if dynamics is None:
        # built integrators are kept on the model: repeated runs on the same grid shape (refine, sweeps,
        # MPC) reuse them instead of rebuilding (~5 ms each for the paper arm, more for big models)
        key = _integrator_key(model, kind, tout, torque, (rtol, atol, max_step, max_num_steps, nx, nu, control),
                              options)
        cache = model.cache.get("simulate.integrators", OrderedDict)
        if key in cache:
            cache.move_to_end(key)
            return cache[key]
    x = ca.SX.sym("x", nx)
    tau = ca.SX.sym("tau")
    t_origin = ca.SX.sym("t_origin")
    dae: dict[str, Any] = {"x": x, "t": tau, "p": t_origin}
    if torque is None:
        usym = ca.SX.sym("u", nu if control == "constant" else 2 * nu)
        dae["u"] = usym
        u = usym if control == "constant" else usym[:nu] + usym[nu:] * tau
    else:
        u = torque.casadi_expr(t_origin + tau)
    if dynamics is None:
        dae.update(_dynamics(model, kind, x, u))
    else:
        dae.update(dynamics(kind, x, u, t_origin + tau))
    opts: dict[str, Any] = {"abstol": float(atol), "reltol": float(rtol), "max_num_steps": int(max_num_steps)}
    if max_step is not None:
        opts["max_step_size"] = float(max_step)
    if kind == "idas":
        # CasADi starts IDAS with xdot = 0 (option init_xdot, fixed at construction), which is not
        # consistent with xdot = (qdot, a) when moving.  Integrate y = x - tau v instead, with the
        # parameter v = xdot(0) = (second half of x0, z0): then ydot(0) = 0 is consistent; the caller
        # passes p = (t_origin, v) and adds tout v back (see _Run._call).
        v = ca.SX.sym("v", nx)
        y = ca.SX.sym("y", nx)
        shift = y + tau * v
        dae["ode"] = ca.substitute(dae["ode"], x, shift) - v
        dae["alg"] = ca.substitute(dae["alg"], x, shift)
        dae["x"] = y
        dae["p"] = ca.vertcat(t_origin, v)
        # a (the accelerations) is fixed by the algebraic equation once x is accurate: out of the local
        # error test, as usual for index-1 DAEs.  z0 = M^-1 f is computed exactly by the caller, so
        # IDAS's own initial-condition line search is not needed.
        opts["calc_ic"] = False
        opts["suppress_algebraic"] = True
    opts.update(_check_options(options, kind))
    if dynamics is None and kind == "cvodes":
        from .codegen import simulation_dae      # compiled RHS (or VM) + Newton Jacobian, flexmanip.codegen
        dae = simulation_dae(model, dae, u)
    try:
        F = ca.integrator("flexmanip_" + kind, kind, dae, 0.0, [float(v) for v in tout], opts)
    except RuntimeError as exc:
        if options:
            raise ValueError(f"options: CasADi rejected the integrator options {sorted(options)}: "
                             f"{str(exc).strip().splitlines()[-1]}") from None
        raise
    if key is not None:
        cache[key] = F
        while len(cache) > _INTEGRATOR_CACHE_SIZE:
            cache.popitem(last=False)
    return F


#: built CasADi integrators kept per model (least recently used dropped)
_INTEGRATOR_CACHE_SIZE = 32


def _integrator_key(model: FlexibleManipulator, kind: str, tout: np.ndarray, torque: "TorqueProfile | None",
                    numbers: tuple, options: "dict | None") -> tuple:
    """What a built integrator depends on: grid, torque expression, tolerances, options, compiled or not."""
    if torque is None:
        tkey = "control input"
    else:
        ts = ca.SX.sym("t")
        tkey = ca.Function("u", [ts], [ca.densify(torque.casadi_expr(ts))]).serialize()
    return (kind, np.asarray(tout, dtype=float).tobytes(), tkey, numbers,
            repr(sorted((options or {}).items())), model.compiled is not None if kind == "cvodes" else None)


def _decode_error(exc: Exception, max_num_steps: int) -> tuple[str, str]:
    text = str(exc)
    m = re.search(r'returned "([A-Z_]+)"', text)
    flag = m.group(1) if m else ""
    for key, (status, why) in _FLAGS.items():
        if key in flag:
            return status, why.format(mns=max_num_steps) + f" [{flag}]"
    line = text.strip().splitlines()[-1] if text.strip() else type(exc).__name__
    return "step_failure", f"the integrator failed: {line}"


class _StderrRouter:
    """``sys.stderr`` stand-in that sends each capturing thread's writes to that thread's box.

    Threads that are not capturing write through to the stream it replaced;
    every other attribute (``encoding``, ``fileno``, ``isatty``, ...) is the
    replaced stream's (a plain class, not an ``io`` subclass, whose defaults
    would hide them).
    """

    def __init__(self, target: Any) -> None:
        self.target = target

    def write(self, text: str) -> int:
        box = getattr(_CAPTURE, "box", None)
        if box is None:
            return self.target.write(text) if self.target is not None else len(text)
        box.append(text)
        return len(text)

    def flush(self) -> None:
        if getattr(_CAPTURE, "box", None) is None and self.target is not None:
            self.target.flush()

    def writable(self) -> bool:
        return True

    def writelines(self, lines: Any) -> None:
        for line in lines:
            self.write(line)

    def __getattr__(self, name: str) -> Any:          # encoding, fileno, isatty, ... of the real stream
        return getattr(self.target, name)


_CAPTURE = threading.local()             # .box: the list the current thread's stderr text goes to
_ROUTER_LOCK = threading.Lock()          # guards installing / removing the router
_ROUTER_USERS = 0


@contextmanager
def _capture_stderr() -> Iterator[list[str]]:
    """Capture what SUNDIALS prints while this thread integrates (its messages carry the failure time).

    CasADi prints the SUNDIALS error and warning messages through Python's
    ``sys.stderr`` from the thread that called the integrator (checked with
    CasADi 3.6-3.8: nothing reaches file descriptor 2).  A process-wide
    :class:`_StderrRouter` replaces ``sys.stderr`` while any thread
    captures, and sends each thread's text to its own box, so concurrent
    simulations in threads (a Dask worker with ``threads_per_worker > 1``)
    neither swap nor swallow each other's messages, and other threads'
    output still reaches the real stream.  (The former redirection of file
    descriptor 2 was process-wide and is gone.)  Nesting in one thread is
    allowed: the inner box receives the text while it is open.
    """
    global _ROUTER_USERS
    box: list[str] = []
    with _ROUTER_LOCK:
        if _ROUTER_USERS == 0 or not isinstance(sys.stderr, _StderrRouter):
            sys.stderr = _StderrRouter(sys.stderr)
        router = sys.stderr
        _ROUTER_USERS += 1
    outer = getattr(_CAPTURE, "box", None)
    _CAPTURE.box = box
    try:
        yield box
    finally:
        _CAPTURE.box = outer
        with _ROUTER_LOCK:
            _ROUTER_USERS -= 1
            if _ROUTER_USERS == 0 and sys.stderr is router:
                sys.stderr = router.target


def _sundials_time(text: str) -> float | None:
    found = re.findall(r"At t\s*=\s*([-+0-9.eE]+)", text)     # the last message is the failure
    try:
        return float(found[-1]) if found else None
    except ValueError:
        return None


# --------------------------------------------------------------------------
# the driver shared by simulate and simulate_motion
# --------------------------------------------------------------------------
class _Run:
    """Integrate a DAE built by :func:`_make_integrator` over a grid, keeping the prefix on failure."""

    def __init__(self, model, kind, tt, profile, u_grid, x0, z0_fun, *, rtol, atol, max_step,
                 max_num_steps, options, dynamics, nx, nu, bound, chunks, progress, control="constant"):
        self.model, self.kind, self.tt = model, kind, tt
        self.control = control
        self.profile, self.u_grid = profile, u_grid
        self.x0, self.z0_fun = x0, z0_fun
        self.kw = dict(rtol=rtol, atol=atol, max_step=max_step, max_num_steps=max_num_steps,
                       options=options, dynamics=dynamics, nx=nx, nu=nu, control=control)
        self.max_num_steps = max_num_steps
        self.bound, self.chunks, self.progress = bound, chunks, progress
        self.stats: dict[str, Any] = {"nsteps": 0, "nfevals": 0, "netfails": 0, "nncfails": 0,
                                      "n_chunks": 0, "n_retries": 0}
        dt = np.diff(tt)
        self.by_interval = bool(np.allclose(dt, dt[0], rtol=1e-9, atol=0.0))

    def _chunk_plan(self) -> list[tuple[int, int]]:
        n = self.tt.size
        dt = np.diff(self.tt)
        uniform = np.allclose(dt, dt[0], rtol=1e-9, atol=0.0)
        if self.chunks is None:
            # a few equal chunks (one integrator serves them all); 1 if n - 1 has no divisor in 4..16
            divisors = [d for d in range(4, 17) if (n - 1) % d == 0] if (uniform and n > 64) else []
            k = min(divisors, key=lambda d: abs(d - 8)) if divisors else 1
        else:
            k = int(self.chunks)
        k = max(1, min(k, n - 1)) if uniform else 1
        size = -(-(n - 1) // k)             # intervals per chunk
        plan, i = [], 0
        while i < n - 1:
            plan.append((i, min(i + size, n - 1)))
            i += size
        return plan

    def _accumulate(self, F: ca.Function) -> None:
        s = F.stats()
        for key in ("nsteps", "nfevals", "netfails", "nncfails"):
            self.stats[key] += int(s.get(key, 0) or 0)
        self._tcur = s.get("tcur", float("nan"))

    def _call(self, F, x0, i0, i1, t_origin):
        args: dict[str, Any] = {"x0": x0, "p": t_origin}
        if self.kind == "idas":
            z0 = np.asarray(self.z0_fun(x0, self.tt[i0]), dtype=float).ravel()
            v = np.concatenate([x0[x0.size // 2:], z0])     # xdot(0) = (velocities, accelerations)
            args["z0"] = z0
            args["p"] = np.concatenate([[t_origin], v])
        if self.u_grid is not None:
            nu = self.kw["nu"]
            if self.control == "constant":
                U = np.zeros((nu, i1 - i0 + 1))
                U[:, 1:] = self.u_grid[i0:i1].T    # control on the interval ending at each output time
            else:                                  # intercept and slope in the chunk's relative time
                tt, ug = self.tt, self.u_grid
                slope = (ug[i0 + 1: i1 + 1] - ug[i0:i1]) / (tt[i0 + 1: i1 + 1] - tt[i0:i1])[:, None]
                intercept = ug[i0:i1] - slope * (tt[i0:i1] - tt[i0])[:, None]
                U = np.zeros((2 * nu, i1 - i0 + 1))
                U[:nu, 1:] = intercept.T
                U[nu:, 1:] = slope.T
            args["u"] = U
        out = F(**args)
        X = np.asarray(out["xf"]).T                   # (i1 - i0 + 1, nx), first row = x0
        if self.kind == "idas":                       # undo the shift y = x - tau v
            X = X + (self.tt[i0: i1 + 1] - self.tt[i0])[:, None] * v[None, :]
        return X

    def run(self) -> tuple[np.ndarray, np.ndarray, str, str]:
        tt, n = self.tt, self.tt.size
        X = np.full((n, self.kw["nx"]), np.nan)
        X[0] = self.x0
        if self.u_grid is not None and self.by_interval:
            # piecewise-constant input: restart the integrator at every switch (measured faster than
            # one call with CasADi's control input, whose BDF history straddles the jumps)
            k_ok, status, message = self._retry(X, 0, n - 1, None)
            reached = n - 1 if status == "success" else k_ok
            return X[: reached + 1], tt[: reached + 1], status, message
        plan = self._chunk_plan()
        rel = tt[plan[0][0]: plan[0][1] + 1] - tt[plan[0][0]]
        F = _make_integrator(self.model, self.kind, rel, None if self.u_grid is not None else self.profile,
                             **self.kw)
        nonuniform_tail = False
        status, message, reached = "success", "", n - 1
        for i0, i1 in plan:
            self.stats["n_chunks"] += 1
            if i1 - i0 + 1 != rel.size:            # last, shorter chunk of a uniform grid
                G = _make_integrator(self.model, self.kind, tt[i0: i1 + 1] - tt[i0],
                                     None if self.u_grid is not None else self.profile, **self.kw)
                nonuniform_tail = True
            else:
                G = F
            try:
                with _capture_stderr():
                    Xc = self._call(G, X[i0], i0, i1, tt[i0])
                self._accumulate(G)
                err = None
            except RuntimeError as exc:
                err = exc
            if err is None:
                X[i0: i1 + 1] = Xc
                bad = self.bound(Xc)
                if bad is not None:
                    k, why = bad
                    reached = i0 + k - 1 if k > 0 else i0
                    status, message = "blow_up", f"stopped at t = {tt[i0 + k]:.6g} s: {why}"
                    break
            else:
                # redo the chunk interval by interval to keep what was computed
                k_ok, status, message = self._retry(X, i0, i1, err)
                if status != "success":
                    reached = k_ok
                    break
            if self.progress is not None:
                self.progress(float(tt[i1]), float(tt[-1]))
        self.stats["rebuilt_tail"] = nonuniform_tail
        X = X[: reached + 1]
        return X, tt[: reached + 1], status, message

    def _integrator_for(self, cache: dict, h: float) -> ca.Function:
        key = f"{h:.12g}"                          # equal steps of a linspace grid share one integrator
        if key not in cache:
            cache[key] = _make_integrator(self.model, self.kind, np.array([0.0, h]),
                                          None if self.u_grid is not None else self.profile, **self.kw)
        return cache[key]

    def _retry(self, X, i0, i1, err) -> tuple[int, str, str]:
        """Integrate intervals ``i0..i1`` one by one (restarting at each output time)."""
        tt = self.tt
        if err is not None:
            self.stats["n_retries"] += 1
            if not self.by_interval:
                return self._bisect(X, i0, i1)
        cache: dict[str, ca.Function] = {}
        every = max(1, -(-(i1 - i0) // 8))
        for a in range(i0, i1, every):
            b = min(a + every, i1)
            failure = None
            for k in range(a, b):                  # build outside the capture (compiler messages stay visible)
                self._integrator_for(cache, float(tt[k + 1] - tt[k]))
            # SUNDIALS prints the failure time to stderr: capture it (per segment, so that a
            # progress display on stderr between segments is not swallowed)
            with _capture_stderr() as box:
                for k in range(a, b):
                    h = float(tt[k + 1] - tt[k])
                    G = self._integrator_for(cache, h)
                    self.stats["n_chunks"] += 1
                    try:
                        Xc = self._call(G, X[k], k, k + 1, tt[k])
                        self._accumulate(G)
                    except RuntimeError as exc:
                        failure = (k, h, exc)
                        break
                    X[k + 1] = Xc[-1]
                    bad = self.bound(Xc[-1:])
                    if bad is not None:
                        return k, "blow_up", f"stopped at t = {tt[k + 1]:.6g} s: {bad[1]}"
            if failure is not None:
                k, h, exc = failure
                status, message = self._failure(exc, " ".join(box), k, k + 1)
                return k, status, message
            if err is None and self.progress is not None:
                self.progress(float(tt[b]), float(tt[-1]))
        return i1, "success", ""

    def _failure(self, exc: Exception, text: str, a: int, b: int) -> tuple[str, str]:
        """Status and message of an integrator failure on the interval ``(t[a], t[b]]``.

        ``text`` is what SUNDIALS printed; its last "At t = ..." (relative to ``t[a]``)
        dates the failure when it lies inside the interval.
        """
        tt = self.tt
        status, why = _decode_error(exc, self.max_num_steps)
        text = text.strip()
        tau = _sundials_time(text)
        h = float(tt[b] - tt[a])
        when = (f"t = {tt[a] + tau:.6g} s" if tau is not None and -1e-12 <= tau <= h * (1 + 1e-9)
                else f"t in ({tt[a]:.6g}, {tt[b]:.6g}] s")
        self.stats["sundials_message"] = text[-2000:]
        return status, f"{self.kind} failed at {when} (results kept up to t = {tt[a]:.6g} s): {why}"

    def _bisect(self, X, i0, i1) -> tuple[int, str, str]:
        """Non-uniform grid: keep the prefix of a failed chunk by halving the span integrated per call.

        Needs O(log n) integrator builds instead of one per distinct step.
        """
        tt = self.tt
        a, span = i0, max(1, (i1 - i0) // 2)
        while a < i1:
            b = min(a + span, i1)
            G = _make_integrator(self.model, self.kind, tt[a: b + 1] - tt[a],
                                 None if self.u_grid is not None else self.profile, **self.kw)
            self.stats["n_chunks"] += 1
            try:
                with _capture_stderr() as box:
                    Xc = self._call(G, X[a], a, b, tt[a])
                self._accumulate(G)
            except RuntimeError as exc:
                if b - a == 1:
                    status, message = self._failure(exc, " ".join(box), a, b)
                    return a, status, message
                span = max(1, (b - a) // 2)
                continue
            X[a: b + 1] = Xc
            bad = self.bound(Xc)
            if bad is not None:
                k, why = bad
                return a + k - 1 if k > 0 else a, "blow_up", f"stopped at t = {tt[a + k]:.6g} s: {why}"
            a = b
        return i1, "success", ""


def _bound_checker(model: FlexibleManipulator, max_state: float, max_deflection: float,
                   w_index: list[int] | None = None, lengths: list[float] | None = None):
    """Function ``X -> None or (first bad row, why)`` for the blow-up test."""
    if w_index is None:
        w_index, lengths = [], []
        for link, idx in zip(model.params.links, model.elastic_indices):
            for j in idx[0::2]:                    # nodal deflections w (slopes are the odd ones)
                w_index.append(j)
                lengths.append(link.length)
    w_index_arr = np.asarray(w_index, dtype=int)
    limit = max_deflection * np.asarray(lengths, dtype=float)

    def check(X: np.ndarray):
        finite = np.all(np.isfinite(X), axis=1)
        big = np.max(np.abs(np.where(np.isfinite(X), X, 0.0)), axis=1) > max_state
        defl = (np.any(np.abs(X[:, w_index_arr]) > limit, axis=1) if w_index_arr.size
                else np.zeros(X.shape[0], dtype=bool))
        bad = ~finite | big | defl
        if not np.any(bad):
            return None
        k = int(np.argmax(bad))
        if not finite[k]:
            why = "the state became NaN/Inf (blow-up)"
        elif big[k]:
            why = f"|x| exceeded max_state = {max_state:g} (blow-up)"
        else:
            why = f"a nodal deflection exceeded max_deflection = {max_deflection:g} link lengths (blow-up)"
        return k, why

    return check


# --------------------------------------------------------------------------
# the structural integrator (Radau IIA(5) in C, flexmanip.structural)
# --------------------------------------------------------------------------
def _radau_blocker(model: FlexibleManipulator) -> "str | None":
    """Why ``integrator="radau"`` cannot run on ``model`` (it needs a C compiler), or None if it can."""
    from .codegen import find_compiler
    if find_compiler() is None:
        return "no C compiler was found"
    if not getattr(model, "_compile_enabled", True):
        return "compilation is switched off"
    return None


def _radau_available(model: FlexibleManipulator, options: dict) -> bool:
    """Whether ``integrator="radau"`` can run (it needs a C compiler); else warn (CVODES is used)."""
    import warnings

    from .codegen import CompilationWarning
    if options:
        raise ValueError(f"options: integrator='radau' takes no SUNDIALS plugin options, got {sorted(options)}")
    why = _radau_blocker(model)
    if why is not None:
        warnings.warn(f"flexmanip: integrator='radau' runs compiled code but {why}; using cvodes instead",
                      CompilationWarning, stacklevel=3)
        return False
    return True


def _radau_chunks(n: int, chunks: "int | None", progress: Any) -> list[tuple[int, int]]:
    k = int(chunks) if chunks is not None else (8 if progress is not None else 1)
    k = max(1, min(k, n - 1))
    size = -(-(n - 1) // k)
    return [(i, min(i + size, n - 1)) for i in range(0, n - 1, size)]


def _radau_run(model: FlexibleManipulator, tt: np.ndarray, x0: np.ndarray, tab: tuple, *, rtol: float,
               atol: float, max_step: Any, max_num_steps: int, max_state: float, bound: Callable,
               chunks: Any, progress: Any, free: Any = None, prescribed: Any = None
               ) -> tuple[np.ndarray, np.ndarray, str, str, dict]:
    """Run :func:`flexmanip.structural.integrate` chunk by chunk; keep the prefix on failure."""
    from . import structural

    tab_t, tab_u, bp, tab_d = tab
    X = np.full((tt.size, x0.size), np.nan)
    X[0] = x0
    stats: dict[str, Any] = {"nsteps": 0, "naccepted": 0, "nrejected": 0, "nfevals": 0, "nlinsetups": 0,
                             "nniters": 0, "n_chunks": 0}
    status, message, reached, h = "success", "", tt.size - 1, None
    for i0, i1 in _radau_chunks(tt.size, chunks, progress):
        out = structural.integrate(model, tt[i0: i1 + 1], X[i0], tab_t, tab_u, bp, rtol=rtol, atol=atol,
                                   max_step=max_step, max_num_steps=max_num_steps, max_state=max_state,
                                   free=free, prescribed=prescribed, first_step=h, table_d=tab_d)
        st = out["stats"]
        for key in ("nsteps", "naccepted", "nrejected", "nfevals", "nlinsetups", "nniters"):
            stats[key] += st[key]
        stats["n_chunks"] += 1
        h = st["h_last"]
        m = out["x"].shape[0]                      # rows of this chunk reached (the first is X[i0])
        X[i0: i0 + m] = out["x"]
        bad = bound(out["x"])
        if bad is not None:
            k, why = bad
            reached = i0 + k - 1 if k > 0 else i0
            status, message = "blow_up", f"stopped at t = {tt[i0 + k]:.6g} s: {why}"
            break
        if out["code"] != 0:
            reached = i0 + m - 1
            status, message = structural.failure_message(out["code"], out["t_reached"], float(tt[reached]),
                                                         int(max_num_steps), max_state)
            break
        if progress is not None:
            progress(float(tt[i1]), float(tt[-1]))
    return X[: reached + 1], tt[: reached + 1], status, message, stats


def _simulate_radau(model: FlexibleManipulator, tt: np.ndarray, profile: TorqueProfile, u_samples: np.ndarray,
                    x0: np.ndarray, nan_msg: str, metadata: dict, start: float, *, rtol: float, atol: float,
                    max_step: Any, max_num_steps: int, max_state: float, max_deflection: float, chunks: Any,
                    progress: Any) -> SimulationResult:
    """:func:`simulate` with ``integrator="radau"`` (arguments already checked)."""
    from . import structural

    tab = structural.input_table(profile, float(tt[0]), float(tt[-1]), model.nu)
    metadata["torque_input"] = "table"
    metadata["restart_each_interval"] = False
    X, t_done, status, message, stats = _radau_run(
        model, tt, x0, tab, rtol=rtol, atol=atol, max_step=max_step, max_num_steps=max_num_steps,
        max_state=max_state, bound=_bound_checker(model, max_state, max_deflection), chunks=chunks,
        progress=progress)
    if status == "success" and nan_msg:
        status, message = "nan_input", f"stopped at t = {t_done[-1]:.6g} s: {nan_msg}"
    stats["wall_time"] = time.perf_counter() - start
    if status == "success":
        message = f"integrated t = {tt[0]:g}..{tt[-1]:g} s with radau ({stats['nsteps']} steps)"
    return SimulationResult(t_done, X, u_samples[: t_done.size], model.state_names, model.params,
                            status == "success", status, message, stats, metadata, model=model)


def _motion_radau(model: FlexibleManipulator, tt: np.ndarray, motion_fun: ca.Function, r0: np.ndarray,
                  free: list[int], th_idx: list[int], **kw: Any
                  ) -> tuple[np.ndarray, np.ndarray, str, str, dict]:
    """The free coordinates under a prescribed motion with Radau (the motion tabulated, cubic Hermite)."""
    from . import structural

    nu = model.nu
    tab = structural.smooth_table(lambda t: ca.vertcat(ca.DM.zeros(nu), *motion_fun(t)), float(tt[0]),
                                  float(tt[-1]), nu + 3 * len(th_idx))
    w_index, lengths = [], []
    for link, idx in zip(model.params.links, model.elastic_indices):
        for j in idx[0::2]:
            w_index.append(free.index(j))
            lengths.append(link.length)
    max_state, max_deflection = kw.pop("max_state"), kw.pop("max_deflection")
    return _radau_run(model, tt, r0, tab, max_state=max_state,
                      bound=_bound_checker(model, max_state, max_deflection, w_index, lengths),
                      free=free, prescribed=th_idx, **kw)


# --------------------------------------------------------------------------
# public API
# --------------------------------------------------------------------------
def simulate(
    model: FlexibleManipulator,
    t: Any,
    torque: Any = None,
    x0: Any = None,
    integrator: str = "cvodes",
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_step: float | None = None,
    max_num_steps: int = 100000,
    *,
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
    integrator : {"cvodes", "idas", "radau"}
        CVODES on the explicit ODE, IDAS on the implicit DAE
        ``M(q) a = f(q, qdot, u)``, or Radau IIA(5) compiled to C
        (:mod:`flexmanip.structural`: the fast choice at engineering accuracy;
        needs a C compiler, else CVODES with a warning; no ``**options``).
    rtol, atol : float
        Relative and absolute tolerances (> 0).  With ``"radau"`` they apply
        to the positions; :func:`flexmanip.structural.tolerances` gives the
        values per relative tip-deflection error (``3e-6``/``3e-8`` for 1e-3).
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
    kind = _check_integrator(integrator)
    _check_options(options, kind)
    _check_numbers(rtol, atol, max_step, max_num_steps, max_state, max_deflection)
    _check_progress(progress)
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
    metadata = {"integrator": kind, "rtol": float(rtol), "atol": float(atol),
                "max_step": max_step, "max_num_steps": int(max_num_steps),
                "torque": _describe(profile), "torque_input": "control" if on_grid else "expression",
                "restart_each_interval": bool(on_grid),
                "function": "simulate"}
    if n_use < 2:
        return SimulationResult(tt[:n_use], np.tile(x0, (n_use, 1)), u_samples[:n_use], model.state_names,
                                model.params, False, "nan_input", nan_msg + "; nothing integrated",
                                {"wall_time": time.perf_counter() - start}, metadata, model=model)

    if kind == "radau":
        use = _radau_available(model, options)
        if use:
            return _simulate_radau(model, tt[:n_use], profile, u_samples, x0, nan_msg, metadata, start,
                                   rtol=rtol, atol=atol, max_step=max_step, max_num_steps=max_num_steps,
                                   max_state=max_state, max_deflection=max_deflection, chunks=chunks,
                                   progress=progress)
        kind = metadata["integrator"] = "cvodes"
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

    runner = _Run(model, kind, tt[:n_use], profile, u_samples[:n_use] if on_grid else None, x0, z0_fun,
                  rtol=rtol, atol=atol, max_step=max_step, max_num_steps=max_num_steps, options=options,
                  dynamics=None, nx=model.nx, nu=model.nu,
                  bound=_bound_checker(model, max_state, max_deflection), chunks=chunks, progress=progress,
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
    integrator: str = "cvodes",
    rtol: float = 1e-6,
    atol: float = 1e-8,
    max_step: float | None = None,
    max_num_steps: int = 100000,
    *,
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
    integrator, rtol, atol, max_step, max_num_steps, max_state, max_deflection, chunks, progress, **options
        As in :func:`simulate`.

    Returns
    -------
    SimulationResult
        Full state (``theta`` from the motion) and ``u`` the realising torques.
    """
    _check_model(model)
    tt = _check_grid(t)
    kind = _check_integrator(integrator)
    _check_options(options, kind)
    _check_numbers(rtol, atol, max_step, max_num_steps, max_state, max_deflection)
    _check_progress(progress)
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
    metadata = {"integrator": kind, "rtol": float(rtol), "atol": float(atol), "max_step": max_step,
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
    elif kind == "radau" and _radau_available(model, options):
        R, t_done, status, message, stats = _motion_radau(
            model, tt[:n_use], motion_fun, r0, free, th_idx, rtol=rtol, atol=atol, max_step=max_step,
            max_num_steps=max_num_steps, max_state=max_state, max_deflection=max_deflection, chunks=chunks,
            progress=progress)
        if status == "success" and nan_msg:
            status, message = "nan_input", f"stopped at t = {t_done[-1]:.6g} s: {nan_msg}"
    else:
        if kind == "radau":
            kind = metadata["integrator"] = "cvodes"
        w_index, lengths = [], []
        for link, idx in zip(model.params.links, model.elastic_indices):
            for j in idx[0::2]:
                w_index.append(free.index(j))
                lengths.append(link.length)
        runner = _Run(model, kind, tt[:n_use], None, None, r0, z0_fun, rtol=rtol, atol=atol,
                      max_step=max_step, max_num_steps=max_num_steps, options=options,
                      dynamics=dynamics, nx=2 * nr, nu=0,
                      bound=_bound_checker(model, max_state, max_deflection, w_index, lengths),
                      chunks=chunks, progress=progress)
        # the motion enters through the time expression: _make_integrator needs a "profile"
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
