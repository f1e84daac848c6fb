"""The SUNDIALS integrators of CasADi (CVODES on the explicit ODE, IDAS on the implicit DAE).

``cvodes`` integrates ``xdot = (qdot, M^-1 f)`` (``model.ode``, compiled right-hand
side and Newton Jacobian from :mod:`flexmanip.codegen`) with BDF; ``idas`` the
index-1 DAE ``qdot' = a, 0 = M(q) a - f`` (no explicit inverse) from consistent
``a(0)``.  The torque is a CasADi expression of time, so one C call integrates a
chunk of the output grid; uniform grids are split into a few chunks by one
integrator whose time origin is a parameter, so a failure keeps every chunk
before it (inside the failing chunk the run is redone interval by interval).
Piecewise-constant torque arrays on the output grid restart the integrator at
every switch (faster than CasADi's control input, whose BDF history straddles
the jumps).  BDF is not stable near the imaginary axis: its step follows the
highest undamped finite-element mode, which is why ``"auto"`` prefers Radau.
"""

from __future__ import annotations

import re
import sys
import threading
from collections import OrderedDict
from contextlib import contextmanager
from typing import Any, Callable, Iterator

import casadi as ca
import numpy as np

from .. import _validate as _v
from ..model import FlexibleManipulator
from ..profiles import TorqueProfile

__all__ = ["INTEGRATOR_OPTIONS", "Run", "make_integrator", "capture_stderr", "check_options"]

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
    "auto": (),             # the package's choice: plugin options need a named SUNDIALS integrator
}
_RESERVED_OPTIONS = {
    "abstol": "atol", "reltol": "rtol", "max_num_steps": "max_num_steps", "max_step_size": "max_step",
    "grid": "t (the output grid)", "t0": "t (the output grid)", "tf": "t (the output grid)",
    "output_t0": "t (the output grid)",
}


def check_options(options: Any, kind: str) -> dict:
    """The ``**options`` of ``simulate`` / ``simulate_motion``, against the plugin's allow-list."""
    return _v.check_options("options", options, INTEGRATOR_OPTIONS.get(kind, ()), _RESERVED_OPTIONS)


def _dynamics(model: FlexibleManipulator, kind: str, x: ca.SX, u: ca.SX, scale: Any = 1.0) -> dict:
    """DAE pieces of the model: ``ode`` (and ``z``, ``alg`` for IDAS), time scaled by ``scale``."""
    if kind == "cvodes":
        return {"ode": scale * model.ode(x, u)}
    nq = model.nq
    a = ca.SX.sym("a", nq)
    q, qd = x[:nq], x[nq:]
    alg = ca.mtimes(model.mass_matrix(q), a) - model.force(x, u)
    return {"ode": scale * ca.vertcat(qd, a), "z": a, "alg": alg}


def make_integrator(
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
        # passes p = (t_origin, v) and adds tout v back (see Run._call).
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
    opts.update(check_options(options, kind))
    if dynamics is None and kind == "cvodes":
        from ..codegen import simulation_dae      # compiled RHS (or VM) + Newton Jacobian, flexmanip.codegen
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
def capture_stderr() -> Iterator[list[str]]:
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


class Run:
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
        F = make_integrator(self.model, self.kind, rel, None if self.u_grid is not None else self.profile,
                             **self.kw)
        nonuniform_tail = False
        status, message, reached = "success", "", n - 1
        for i0, i1 in plan:
            self.stats["n_chunks"] += 1
            if i1 - i0 + 1 != rel.size:            # last, shorter chunk of a uniform grid
                G = make_integrator(self.model, self.kind, tt[i0: i1 + 1] - tt[i0],
                                     None if self.u_grid is not None else self.profile, **self.kw)
                nonuniform_tail = True
            else:
                G = F
            try:
                with capture_stderr():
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
            cache[key] = make_integrator(self.model, self.kind, np.array([0.0, h]),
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
            with capture_stderr() as box:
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
            G = make_integrator(self.model, self.kind, tt[a: b + 1] - tt[a],
                                 None if self.u_grid is not None else self.profile, **self.kw)
            self.stats["n_chunks"] += 1
            try:
                with capture_stderr() as box:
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


