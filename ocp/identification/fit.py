"""Identification by multiple-shooting least squares, Gauss-Newton with exact derivatives.

The record is cut into shooting intervals; each interval starts from its own
node state, integrated with its sensitivities (:mod:`.shooting`).  The
weighted output error over every sample and the continuity of the nodes form a
constrained least-squares problem in the log-parameters ``phi = log p``
(positive parameters, relative steps) and the nodes.  Each Gauss-Newton step
linearises it and eliminates the nodes by condensing (Bock's multiple
shooting): the nodes move with the linearised continuity, so an iterate need
not be one trajectory, which keeps the iteration away from the local minima of
a long simulation from a poor start.  Steps are damped (Levenberg-Marquardt)
when the weighted error grows.  Without given noise levels each output's
noise is estimated from its own residual (the maximum-likelihood weights) and
the fit repeated; the covariance is the Gauss-Newton one scaled by the
residual variance.  ``benchmarks/identification.py`` measures it.
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Mapping
from typing import Any, Sequence

import numpy as np

import flexmanip as fm
from flexmanip import _validate as _v

from . import paths as _paths
from .data import as_record
from .result import IdentificationResult, IdentifiabilityWarning
from ._threads import single_threaded_blas
from .shooting import ParametricArm

__all__ = ["identify"]

#: Records longer than twice this [s] are fitted on their first PREFIX seconds first.
PREFIX = 0.3


def _noise_levels(noise: Any, names: Sequence[str], y: np.ndarray) -> tuple[np.ndarray, bool]:
    """Per-output noise standard deviations, and whether they were given."""
    if noise is None:
        # a first guess; the fit re-estimates them from its residuals
        scale = np.maximum(np.sqrt(np.mean((y - y.mean(axis=0)) ** 2, axis=0)), 1e-300)
        return 1e-3 * scale, False
    if isinstance(noise, Mapping):
        out = np.empty(len(names))
        for k, n in enumerate(names):
            if n in noise:
                out[k] = _v.positive(f"noise[{n!r}]", noise[n])
            else:
                key = next((p for p in noise if isinstance(p, str) and n.startswith(p)), None)
                if key is None:
                    raise ValueError(f"noise: no level for the output {n!r}; give one per output "
                                     f"(or per prefix, e.g. {{'theta': 1e-5, 'tip_deflection': 1e-6}})")
                out[k] = _v.positive(f"noise[{key!r}]", noise[key])
        unknown = [k for k in noise if not any(n == k or n.startswith(str(k)) for n in names)]
        if unknown:
            raise ValueError(f"noise: {unknown} match no fitted output; the outputs are {list(names)}")
        return out, True
    return np.full(len(names), _v.positive("noise", noise)), True


def _bounds(bounds: Any, paths: Sequence[str], params: fm.ManipulatorParams) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = np.full(len(paths), -np.inf), np.full(len(paths), np.inf)
    if bounds is None:
        return lo, hi
    if not isinstance(bounds, Mapping):
        raise TypeError(f"bounds must be a dict path -> (low, high), got {_v.describe(bounds)}")
    for path, pair in bounds.items():
        canon = _paths.check_paths(params, [path])[0] if path not in paths else path
        if canon not in paths:
            raise ValueError(f"bounds: {path!r} is not estimated; estimated: {list(paths)}")
        if not (isinstance(pair, (tuple, list)) and len(pair) == 2):
            raise TypeError(f"bounds[{path!r}] must be a pair (low, high), got {_v.describe(pair)}")
        low = _v.real(f"bounds[{path!r}][0]", pair[0], low=0.0, low_inclusive=False)
        high = _v.real(f"bounds[{path!r}][1]", pair[1], low=low, low_inclusive=False, allow_inf=True)
        k = paths.index(canon)
        lo[k], hi[k] = math.log(low), math.log(high)
    return lo, hi


class _Fit:
    """One multiple-shooting least-squares problem (the record, the arm, the nodes)."""

    def __init__(self, arm: ParametricArm, t, u, y, sigma, nodes, estimate_x0, hold, substeps):
        self.arm, self.t, self.u, self.y, self.sigma = arm, t, u, y, sigma
        self.nodes, self.estimate_x0, self.hold, self.substeps = nodes, estimate_x0, hold, substeps
        self.nx, self.np = arm.nx, arm.np
        self.accel_rows = np.array([n.startswith("tip_acceleration_") for n in arm.output_names])

    def rest(self, phi):
        return self.arm.rest_state(self.theta0, self.u[0], phi)

    @property
    def n0(self) -> int:
        """Unknowns of the initial state: all of it, or the shaft angles of the rest it starts at."""
        return self.nx if self.estimate_x0 else self.arm.nu

    def sweep(self, s, phi, sensitivities=True):
        """Integrate every interval from its node; returns the trajectories (or a failure message)."""
        trs = []
        for j in range(len(self.nodes) - 1):
            a, b = self.nodes[j], self.nodes[j + 1]
            tr = self.arm.integrate(self.t[a:b + 1], self.u[a:b + 1], s[j], phi, self.substeps,
                                    hold=self.hold, sensitivities=sensitivities)
            if not tr.ok:
                return None, tr.message
            trs.append(tr)
        return trs, ""

    def samples(self, trs, s, phi):
        """States and accelerations on every sample (sample 0 from the first node)."""
        x = np.vstack([s[0][None, :]] + [tr.x[1:] for tr in trs])
        a = np.vstack([np.full((1, self.arm.nq), np.nan)] + [tr.a[1:] for tr in trs])
        return x, a

    def weighted_residual(self, trs, s, phi):
        x, a = self.samples(trs, s, phi)
        r = (self.arm.outputs(x, a, phi) - self.y) / self.sigma
        r[0, self.accel_rows] = 0.0          # no acceleration at the first sample
        return r

    def defects(self, trs, s):
        return np.array([trs[j].x[-1] - s[j + 1] for j in range(len(trs))])

    def linearise(self, trs, s, phi):
        """Condensed Gauss-Newton system ``r + J delta`` in the unknowns ``delta`` = (dx0?, dphi)."""
        nx, npar = self.nx, self.np
        n0 = self.n0
        nd = n0 + npar
        ny = self.y.shape[1]
        x, a = self.samples(trs, s, phi)
        y, yx, ya, yp = self.arm.outputs(x, a, phi, jac=True)
        r = (y - self.y) / self.sigma
        r[0, self.accel_rows] = 0.0
        J = np.zeros((self.t.size, ny, nd))
        # node 0: ds_0 = c_0 + E_0 delta
        if self.estimate_x0:
            c = np.zeros(nx); E = np.hstack([np.eye(nx), np.zeros((nx, npar))])
        else:
            x0, dx0, dth = self.rest(phi)
            c = x0 - s[0]; E = np.hstack([dth, dx0])
        Pphi = np.hstack([np.zeros((npar, n0)), np.eye(npar)])
        J[0] = yx[0] @ E + yp[0] @ Pphi
        r[0] += yx[0] @ c / self.sigma
        cs = [c]
        for j, tr in enumerate(trs):
            a_, b_ = self.nodes[j], self.nodes[j + 1]
            Z = np.vstack([E, Pphi])                  # d z_j / d delta, z_j = (ds_j, dphi)
            zc = np.concatenate([c, np.zeros(npar)])
            k = np.arange(a_ + 1, b_ + 1)
            Jz = np.einsum("kyx,kxz->kyz", yx[k], tr.dx[1:]) + np.einsum("kya,kaz->kyz", ya[k], tr.da[1:])
            Jz[:, :, nx:] += yp[k]
            J[k] = np.einsum("kyz,zd->kyd", Jz, Z)
            r[k] += np.einsum("kyz,z->ky", Jz, zc)
            G = tr.dx[-1]
            c = (tr.x[-1] - s[j + 1]) + G @ zc
            E = G @ Z
            cs.append(c)
        J[0, self.accel_rows] = 0.0
        J /= self.sigma[None, :, None]
        return r, J, cs

    def step(self, trs, s, phi, lam, lo, hi):
        """Solve the (damped) condensed problem; returns the new nodes and parameters."""
        r, J, _ = self.linearise(trs, s, phi)
        rr, JJ = r.ravel(), J.reshape(-1, J.shape[2])
        scale = np.linalg.norm(JJ, axis=0)
        scale[scale == 0] = 1.0
        Js = JJ / scale
        delta = -np.linalg.solve(Js.T @ Js + lam * np.eye(Js.shape[1]), Js.T @ rr) / scale
        big = np.abs(delta[-self.np:]).max()
        if big > 1.0:                                     # at most a factor e per step
            delta /= big
        new_phi = np.clip(phi + delta[-self.np:], lo, hi)
        new_s = [sj + dj for sj, dj in zip(s, self.node_moves(trs, s, phi, delta))]
        if not self.estimate_x0:
            self.theta0 = self.theta0 + delta[:self.n0]
        return new_s, new_phi, float(rr @ rr)

    def node_moves(self, trs, s, phi, delta):
        """``ds_j`` of every node from the linearised continuity: ``ds_{j+1} = d_j + G_j ds_j + P_j dphi``."""
        nx = self.nx
        dphi = delta[-self.np:]
        if self.estimate_x0:
            ds = delta[:nx].copy()
        else:
            x0, dx0, dth = self.rest(phi)
            ds = x0 - s[0] + dx0 @ dphi + dth @ delta[:self.n0]
        out = [ds]
        for j, tr in enumerate(trs):
            ds = (tr.x[-1] - s[j + 1]) + tr.dx[-1] @ np.concatenate([ds, dphi])
            out.append(ds)
        return out


def identify(params: fm.ManipulatorParams, data: Any, estimate: Sequence[str], *,
             outputs: Sequence[str] | None = None, noise: Any = None, bounds: Mapping | None = None,
             initial_state: str = "rest", columns: Mapping[str, str] | None = None, hold: str = "constant",
             interval: float = 0.05, max_iterations: int = 30, tol: float = 1e-6,
             max_step: float = 1e-3, verbose: bool = False) -> IdentificationResult:
    """Fit the arm's parameters to a measured record.

    Multiple-shooting least squares over the record, Gauss-Newton with exact
    CasADi derivatives, the estimated parameters positive by a log
    parameterisation (see :mod:`ocp.identification.fit`).

    Parameters
    ----------
    params : flexmanip.ManipulatorParams
        The starting arm: every field not estimated is taken as known.
    data : SimulationResult, pandas.DataFrame, mapping or str/path
        The record: torques ``tau1..tauN`` and measured outputs on a uniform
        time grid (:func:`ocp.identification.as_record`; a path is read as CSV).
    estimate : sequence of str
        Parameter paths, e.g. ``["links[0].EI", "payload.mass"]``
        (:data:`ocp.identification.paths.ESTIMABLE` lists the fields).
    outputs : sequence of str, optional
        Columns to fit; default: the record's shaft angles and tip deflections.
    noise : float or dict, optional
        Noise standard deviation per output (a dict by column name or prefix,
        e.g. ``{"theta": 1e-5, "tip_deflection": 1e-6}``) or one for all.
        Default: estimated from the residuals (each output's RMS residual).
    bounds : dict, optional
        ``path -> (low, high)``, both > 0.
    initial_state : {"rest", "estimate"}
        ``"rest"`` (default): the record starts at rest (static equilibrium
        under gravity), at shaft angles estimated with the parameters (from
        the first measured ones: an encoder's first sample is as noisy as the
        others); ``"estimate"``: the whole initial state is estimated.
    columns : dict, optional
        The record's column names mapped to the package's.
    hold : {"constant", "linear"}
        How the torque varies between samples: held (a DAC, and
        :func:`flexmanip.simulate`'s default) or linear.
    interval : float
        Length of the shooting intervals [s]. Default 0.05.
    max_iterations : int
        Gauss-Newton iterations allowed.
    tol : float
        Convergence: the largest relative parameter step.
    max_step : float
        Largest integration step [s]; each sample interval is split evenly.
    verbose : bool
        Print one line per iteration.

    Returns
    -------
    IdentificationResult
        ``estimates``, ``standard_errors``, ``params`` (the identified arm),
        ``correlation``, per-output residuals and fit statistics; ``success``
        and ``message`` say how the fit ended.

    Raises
    ------
    ValueError
        For an unknown or unidentifiable parameter path, or a bad record (naming the column).
    """
    with single_threaded_blas():
        return _identify(params, data, estimate, outputs, noise, bounds, initial_state, columns, hold,
                         interval, max_iterations, tol, max_step, verbose)


def _identify(params, data, estimate, outputs, noise, bounds, initial_state, columns, hold, interval,
              max_iterations, tol, max_step, verbose) -> IdentificationResult:
    if not isinstance(params, fm.ManipulatorParams):
        raise TypeError(f"params must be a flexmanip.ManipulatorParams, got {_v.describe(params)}")
    start = time.perf_counter()
    paths = _paths.check_paths(params, estimate)
    model = fm.FlexibleManipulator(params, compile=False)
    rec = as_record(data, model, outputs, columns)
    initial_state = _v.choice("initial_state", initial_state, ("rest", "estimate"))
    hold = _v.choice("hold", hold, ("constant", "linear"))
    interval = _v.positive("interval", interval)
    max_iterations = _v.integer("max_iterations", max_iterations, low=1)
    tol = _v.positive("tol", tol)
    max_step = _v.positive("max_step", max_step)
    verbose = _v.boolean("verbose", verbose)
    sigma, given = _noise_levels(noise, rec.names, rec.y)
    lo, hi = _bounds(bounds, paths, params)
    n_unknowns = len(paths) + (model.nx if initial_state == "estimate" else model.nu)
    if rec.y.size <= n_unknowns:
        raise ValueError(f"data: the record is too short: {rec.y.size} measured values for {n_unknowns} "
                         f"unknowns (parameters and initial state)")

    dt = rec.t[1] - rec.t[0]
    substeps = max(1, int(math.ceil(dt / max_step - 1e-9)))
    arm = ParametricArm(params, paths, rec.names, work=substeps * (rec.t.size - 1))
    k_int = max(1, int(round(interval / dt)))
    phi = np.clip(np.array([math.log(_paths.get_value(params, p)) for p in paths]), lo, hi)
    theta0 = _initial_theta(rec, model)
    history: list[dict] = []
    opts = dict(estimate_x0=initial_state == "estimate", hold=hold, substeps=substeps, lo=lo, hi=hi,
                max_iterations=max_iterations, tol=tol, verbose=verbose, start=start, history=history)
    n_prefix = int(round(PREFIX / dt)) + 1
    if rec.t.size > 2 * n_prefix:
        # a short record first: near the start, a poor guess's phase errors are small
        part = _Fit(arm, rec.t[:n_prefix], rec.u[:n_prefix], rec.y[:n_prefix], sigma, _nodes(n_prefix, k_int),
                    **{k: opts[k] for k in ("estimate_x0", "hold", "substeps")})
        part.theta0 = theta0
        _, phi, _, _ = _gauss_newton(part, phi, paths, rounds=1, check=False, **_loop(opts))
        theta0 = part.theta0
    fit = _Fit(arm, rec.t, rec.u, rec.y, sigma, _nodes(rec.t.size, k_int),
               **{k: opts[k] for k in ("estimate_x0", "hold", "substeps")})
    fit.theta0 = theta0
    (s, trs), phi, status, message = _gauss_newton(fit, phi, paths, rounds=1 if given else 2, check=True,
                                                   **_loop(opts))

    r, J, _ = fit.linearise(trs, s, phi)
    return IdentificationResult._from_fit(params, paths, phi, r, J, fit, rec, s, trs, status, message,
                                         history, time.perf_counter() - start, sigma_given=given)


def _nodes(n: int, k_int: int) -> list[int]:
    """Shooting nodes every ``k_int`` samples of ``n``; a short last interval joins the one before."""
    nodes = list(range(0, n - 1, k_int)) + [n - 1]
    if len(nodes) > 2 and nodes[-1] - nodes[-2] < k_int // 2:
        nodes.pop(-2)
    return nodes


def _loop(opts: dict) -> dict:
    return {k: opts[k] for k in ("lo", "hi", "max_iterations", "tol", "verbose", "start", "history")}


def _gauss_newton(fit: _Fit, phi, paths, *, rounds, check, lo, hi, max_iterations, tol, verbose, start, history):
    """Gauss-Newton on one record from ``phi``; returns ((nodes, trajectories), phi, status, message)."""
    x0, _, _ = fit.rest(phi)
    tr = fit.arm.integrate(fit.t, fit.u, x0, phi, fit.substeps, hold=fit.hold, sensitivities=False)
    if not tr.ok:
        raise ValueError(f"the starting parameters do not simulate over the record: {tr.message}")
    s = [tr.x[k].copy() for k in fit.nodes]            # nodes from one simulation with the start
    trs, msg = fit.sweep(s, phi)
    if trs is None:
        raise ValueError(f"the starting parameters do not simulate over the record: {msg}")
    if check:
        _check_identifiable(fit, trs, s, phi, paths)
    lam, status, message = 0.0, "max_iterations", ""
    for round_ in range(rounds):
        for _ in range(max_iterations):
            s_new, phi_new, cost = fit.step(trs, s, phi, lam, lo, hi)
            trs_new, msg = fit.sweep(s_new, phi_new)
            if trs_new is None:
                lam = max(10 * lam, 1e-3)
                history.append({"cost": cost, "step": np.nan, "lambda": lam})
                if lam > 1e6:
                    status, message = "integration_failure", msg
                    break
                continue
            d_new = fit.defects(trs_new, s_new)
            dphi = float(np.abs(phi_new - phi).max())
            s, phi, trs = s_new, phi_new, trs_new
            history.append({"cost": float(cost), "step": dphi, "lambda": lam, "samples": fit.t.size,
                            "defect": float(np.abs(d_new).max()) if d_new.size else 0.0})
            if verbose:
                print(f"identify: iteration {len(history)} ({fit.t.size} samples): cost {cost:.6g}, "
                      f"step {dphi:.3g}, defect {history[-1]['defect']:.3g}, {time.perf_counter() - start:.1f} s")
            if dphi < tol:
                status, message = "success", f"converged in {len(history)} Gauss-Newton iterations"
                break
        else:
            status, message = "max_iterations", f"no convergence in {max_iterations} iterations"
        if status != "success":
            break
        if round_ + 1 < rounds:                 # maximum-likelihood noise levels, then fit again
            r = fit.weighted_residual(trs, s, phi) * fit.sigma
            fit.sigma = np.maximum(np.sqrt(np.mean(r ** 2, axis=0)), 1e-300)
    return (s, trs), phi, status, message


def _initial_theta(rec, model) -> np.ndarray:
    theta = np.zeros(model.nu)
    for i in range(model.nu):
        name = f"theta{i + 1}"
        if name in rec.names:
            theta[i] = rec.y[0, rec.names.index(name)]
    return theta


def _check_identifiable(fit: _Fit, trs, s, phi, paths) -> None:
    """Refuse a parameter the measured outputs do not depend on at all."""
    if trs is None:
        return
    _, J, _ = fit.linearise(trs, s, phi)
    JJ = J.reshape(-1, J.shape[2])[:, -len(paths):]
    norms = np.linalg.norm(JJ, axis=0)
    dead = [p for p, n in zip(paths, norms) if not n > 1e-12 * max(norms.max(), 1e-300)]
    if dead:
        raise ValueError(f"estimate: {dead} cannot be identified from this record: the measured outputs "
                         f"{list(fit.arm.output_names)} do not depend on them (measure other outputs, or "
                         f"excite the arm differently)")
