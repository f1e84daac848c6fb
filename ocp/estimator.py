"""A Kalman filter about a planned move: the MPC's state from shaft encoders and tip gauges.

:class:`PlanKalmanFilter` estimates, at the controller samples, the deviation
of the arm's state from the plan and hands :class:`ocp.MPC` the deviation of
the optimiser model's state that the state-feedback MPC gets from projecting
the measured state.  It filters measured outputs of
:func:`flexmanip.simulate_closed_loop` (by default the shaft encoders and a
tip strain gauge on every link) with the dynamics linearised about the plan
and discretised exactly for the hold, the measurement Jacobian at the
reference, and a Joseph-form update started at the filter's steady state.  The
covariance recursion does not depend on the measurements, so its gains along
a run that starts at sample 0 are computed once, when the filter is built;
a controller step is then a few matrix-vector products.
By default the filter's model is the full model (``EstimatorSettings.model =
"full"``), whose estimate is projected on the optimiser model: the encoders
and gauges also see the modes the optimiser model leaves out, and a filter
that does not know them reads their aliases as the modelled state
(observation spill-over).  The docs' closed-loop guide records the
measurements behind these choices (``benchmarks/mpc_estimator.py``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg

import flexmanip as fm
from flexmanip import _validate as _v
from flexmanip.closed_loop import _check_outputs

__all__ = ["EstimatorSettings", "PlanKalmanFilter"]

#: outputs the filter can use (linear in the state, no torque dependence) and their default noise std
DEFAULT_NOISE: dict[str, float] = {
    "theta": 1e-5,            # rad: encoder
    "theta_dot": 3e-3,        # rad/s: encoder differenced over a 250 Hz sample
    "hub_angle": 1e-5,        # rad
    "hub_rate": 3e-3,         # rad/s
    "tip_deflection": 1e-6,   # m: tip strain gauge
    "tip_rate": 1e-4,         # m/s
}
_TIP_OUTPUTS = ("tip_deflection", "tip_rate")


#: largest noise standard deviation accepted (in the output's unit, or N m for torque_noise)
MAX_NOISE = 1e6


@dataclass(frozen=True)
class EstimatorSettings:
    """Settings of the MPC's state estimator (:class:`PlanKalmanFilter`).

    Attributes
    ----------
    outputs : tuple of str
        Measured outputs (names of :data:`flexmanip.OUTPUTS` except
        ``"state"`` and ``"tip_acceleration"``), concatenated in this order as
        :func:`flexmanip.simulate_closed_loop` measures them.  Default the
        shaft encoders and a tip strain gauge per link.
    noise : dict of str to float, optional
        Measurement noise std per output name (one value for its ``N``
        entries, > 0); names not given take :data:`DEFAULT_NOISE`.
    tip_links : tuple of int, optional
        Links (1-based) whose tip outputs the filter uses; the others'
        entries are measured but ignored.  Default all links.
    payload_uncertainty : float
        Relative payload-mass error the process noise covers (>= 0), default
        0.2 (±20 %): a tip force of std ``payload_uncertainty * m_L *
        max|a_tip|`` along the reference.
    torque_noise : float
        Std of a torque disturbance on every shaft [N m] (> 0), default 0.05.
    model : {"full", "optimizer"}
        The filter's model: the full model linearised about the nominal run
        (default; its estimate is projected on the optimiser model for the
        MPC), or the optimiser model with the MPC's own ``A``, ``B`` (the
        modes it leaves out are then unmodelled: see the module docstring).
    """

    outputs: tuple = ("theta", "theta_dot", "tip_deflection")
    noise: Any = None
    tip_links: Any = None
    payload_uncertainty: float = 0.2
    torque_noise: float = 0.05
    model: str = "full"
    _std: dict = field(init=False, repr=False, compare=False, default=None)

    def __post_init__(self) -> None:
        outs = _check_outputs(self.outputs)              # names of flexmanip.OUTPUTS, none repeated
        for n in outs:
            if n not in DEFAULT_NOISE:
                raise ValueError(f"outputs: the filter cannot use {n!r} (it needs outputs of the state "
                                 f"alone, other than the state itself); allowed: {', '.join(DEFAULT_NOISE)}")
        object.__setattr__(self, "outputs", outs)
        noise = {} if self.noise is None else self.noise
        if not isinstance(noise, dict):
            raise TypeError(f"noise must be None or a dict {{output name: std}}, got {type(noise).__name__}")
        std = {}
        for n in outs:
            std[n] = _v.real(f"noise[{n!r}]", noise.get(n, DEFAULT_NOISE[n]), low=0.0, low_inclusive=False,
                             high=MAX_NOISE)
        for key in noise:
            if key not in outs:
                raise ValueError(f"noise: {key!r} is not one of the outputs {outs!r}")
        object.__setattr__(self, "_std", std)
        if self.tip_links is not None:
            if isinstance(self.tip_links, (str, bytes)) or not hasattr(self.tip_links, "__iter__"):
                raise TypeError(f"tip_links must be None or a sequence of link numbers (1-based), "
                                f"got {self.tip_links!r}")
            links = tuple(_v.integer("tip_links", i, low=1) for i in self.tip_links)
            if not links:
                raise ValueError("tip_links must name at least one link (or be None: all links)")
            object.__setattr__(self, "tip_links", links)
        _v.real("payload_uncertainty", self.payload_uncertainty, low=0.0, high=100.0)
        _v.real("torque_noise", self.torque_noise, low=0.0, low_inclusive=False, high=MAX_NOISE)
        _v.choice("model", self.model, ("full", "optimizer"))

    def std(self, name: str) -> float:
        """Measurement noise std of one output (the default if not given).

        Parameters
        ----------
        name : str
            One of ``outputs``.

        Returns
        -------
        float
        """
        if name not in self._std:
            raise ValueError(f"name must be one of the outputs {self.outputs!r}, got {name!r}")
        return self._std[name]

    def simulation_noise(self) -> dict:
        """The noise as ``simulate_closed_loop(noise=...)`` takes it.

        Returns
        -------
        dict
            ``{output name: std}`` for every output.
        """
        return dict(self._std)


class PlanKalmanFilter:
    """Linearised Kalman filter about an MPC's plan; its estimate is the MPC's deviation ``dx_r``.

    Built by :class:`ocp.MPC` (``estimator=EstimatorSettings(...)``); usable
    on its own with :meth:`reset`, :meth:`update`, :meth:`predict` and
    :meth:`deviation`.

    Parameters
    ----------
    mpc : ocp.MPC
        The controller: its reference ``x_ref``, dynamics ``A``, ``B``,
        optimiser model, nominal run and sample time.
    settings : EstimatorSettings, optional
        Filter model, outputs, noise and process noise.

    Attributes
    ----------
    filter_model : FlexibleManipulator
        The filter's model (``mpc.model`` or ``mpc.optimizer_model``).
    x_ref : numpy.ndarray
        The filter model's reference states on the samples (``mpc.x_ref``,
        or the nominal full run then rest at the goal).
    rows : numpy.ndarray of int
        The entries of the measured ``y`` the filter uses (``tip_links``).
    ny : int
        Length of the measured ``y``.
    A, B : list of numpy.ndarray
        The filter model's discrete dynamics on the samples (the MPC's own
        ``mpc.A``, ``mpc.B`` for ``model="optimizer"``; the full model's for
        ``model="full"``).  After the move the last one holds.
    C : list of numpy.ndarray
        Output Jacobians on the samples (rows of the used outputs).
    y_ref : numpy.ndarray
        Outputs of the nominal arm on the samples (all measured outputs).
    Qw : list of numpy.ndarray
        Process-noise covariances per sample.
    R : numpy.ndarray
        Measurement-noise covariance (used rows).
    force_std : float
        Std of the process noise's tip force [N].
    k : int or None
        Sample of the current estimate (None before :meth:`reset`).
    dx, P : numpy.ndarray
        Current estimate of the filter model's deviation from its reference, and its covariance.
    gain : numpy.ndarray or None
        Kalman gain of the last update.
    """

    def __init__(self, mpc: Any, settings: EstimatorSettings | None = None) -> None:
        _v.provides("mpc", mpc, ("model", "x_ref", "A", "B", "optimizer_model"), what="an ocp.MPC")
        self.settings = settings if settings is not None else EstimatorSettings()
        if not isinstance(self.settings, EstimatorSettings):
            raise TypeError(f"settings (the MPC's estimator=) must be None or an ocp.EstimatorSettings, got "
                            f"{_v.describe(self.settings)}")
        s, n = self.settings, mpc.model.nu
        if s.tip_links is not None and max(s.tip_links) > n:
            raise ValueError(f"tip_links must be link numbers 1..{n}, got {s.tip_links!r}")
        self.mpc = mpc
        self.ny = n * len(s.outputs)
        rows, stds = [], []
        for i, name in enumerate(s.outputs):
            for j in range(n):
                if name in _TIP_OUTPUTS and s.tip_links is not None and j + 1 not in s.tip_links:
                    continue
                rows.append(i * n + j)
                stds.append(s.std(name))
        self.rows = np.array(rows, dtype=int)
        self.R = np.diag(np.square(stds))
        self._full = s.model == "full"
        self.filter_model = mpc.model if self._full else mpc.optimizer_model
        self._reference(mpc)
        self._dynamics(mpc)
        self._outputs(mpc)
        self.k: int | None = None
        self.dx = np.zeros(self.filter_model.nx)
        # the covariance recursion from a reset at sample k0 with the default prior, per k0: for each
        # update j, (prior covariance, gain, posterior covariance); measurement-independent, so computed once
        self._paths: dict[int, list] = {}
        self._stationary: dict[int, int] = {}      # k0 -> the update from which the gain no longer changes
        self._path: list | None = None
        self._j, self._k0 = 0, 0
        self.P = self.initial_covariance()
        self.gain: np.ndarray | None = None
        self._extend_path(0, 2 * len(self.A))

    # ------------------------------------------------------------------ set-up
    def _reference(self, mpc: Any) -> None:
        """The filter model's reference states on the samples, and the jump onto the goal after the move."""
        n_ref = len(mpc.x_ref)
        self._jump = np.zeros((n_ref, self.filter_model.nx))
        if not self._full:
            self.x_ref = mpc.x_ref
            return
        xn = mpc.x_nominal                                       # on the move's samples, then at its end
        n_during = len(xn) - 1
        x_goal = fm.static_equilibrium(mpc.model, mpc.goal).x
        self.x_ref = np.vstack([xn[:n_during], np.tile(x_goal, (n_ref - n_during, 1))])
        if n_during < n_ref:                                     # the nominal run ends a little off the goal
            self._jump[n_during] = xn[n_during] - x_goal

    def _dynamics(self, mpc: Any) -> None:
        """``A_k, B_k`` and ``Qw_k = sigma_F^2 G_k G_k^T + sigma_tau^2 B_k B_k^T`` (module docstring)."""
        s, fmod, h = self.settings, self.filter_model, mpc.h
        nq, nx, nu = fmod.nq, fmod.nx, fmod.nu
        q = ca.SX.sym("q", nq)
        tip = ca.Function("kf_tip", [q], [ca.jacobian(fmod.end_effector(ca.vertcat(q, ca.SX.zeros(nq))), q)])

        def lin(xm: np.ndarray, um: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
            """Continuous ``A`` and ``[B, B_force]`` (``fm.linearize``; the force through ``M^-1 J_tip^T``)."""
            lm = fm.linearize(fmod, xm, um)
            Bf = np.vstack([np.zeros((nq, 2)), np.linalg.solve(np.asarray(fmod.mass_matrix(xm[:nq])),
                                                               np.asarray(tip(xm[:nq])).T)])
            return np.asarray(lm.A), np.hstack([np.asarray(lm.B), Bf])

        mass = float(mpc.model.params.payload.mass) if mpc.model.params.payload is not None else 0.0
        ee = np.array([np.asarray(fmod.end_effector(xk)).ravel() for xk in self.x_ref])
        acc = np.gradient(np.gradient(ee, h, axis=0), h, axis=0) if len(ee) > 2 else np.zeros_like(ee)
        self.force_std = s.payload_uncertainty * mass * float(np.max(np.linalg.norm(acc, axis=1)))
        n_ref = len(self.x_ref)
        u_goal = fm.static_equilibrium(mpc.model, mpc.goal).u
        self.A, self.B, self.Qw = [], [], []
        for k in range(n_ref):
            if k == n_ref - 1:
                xm, um = self.x_ref[-1], u_goal
            else:
                xm = 0.5 * (self.x_ref[k] + self.x_ref[k + 1])
                um = np.asarray(mpc.profile(min(k * h + 0.5 * h, mpc.duration)), float).ravel()
            Ac, Bc = lin(xm, um)
            Ad, Bd = mpc._discretise(Ac, Bc)
            if self._full:
                self.A.append(Ad), self.B.append(Bd[:, :nu])
            else:
                self.A.append(mpc.A[k]), self.B.append(mpc.B[k])
            G = Bd[:, nu:]
            Qk = s.torque_noise ** 2 * self.B[-1] @ self.B[-1].T + self.force_std ** 2 * G @ G.T
            self.Qw.append(0.5 * (Qk + Qk.T))

    def _outputs(self, mpc: Any) -> None:
        """``C_k`` (the filter model's Jacobian at its reference) and ``y_ref_k`` (the nominal full arm's outputs)."""
        outs, fmod, model = self.settings.outputs, self.filter_model, mpc.model
        h_m, h_f = fm.measurement(fmod, outs), fm.measurement(model, outs)
        x = ca.SX.sym("x", fmod.nx)
        jac = ca.Function("C", [x], [ca.jacobian(h_m(x, ca.DM.zeros(fmod.nu)), x)])
        n_ref, zero, nx = len(self.x_ref), np.zeros(model.nu), fmod.nx
        C = np.asarray(jac.map(n_ref)(self.x_ref.T))
        self.C = [C[:, k * nx:(k + 1) * nx][self.rows] for k in range(n_ref)]
        y_m = np.asarray(h_m.map(n_ref)(self.x_ref.T, np.zeros((fmod.nu, n_ref)))).T
        if self._full:
            self.y_ref = y_m
            return
        # what the optimiser model misses of the nominal arm's outputs (the left-out modes), on its own run
        om, xn = fmod, mpc.x_nominal
        n_move = min(len(xn) - 1, n_ref)
        bias = np.empty((n_ref, self.ny))
        for k in range(n_move):
            bias[k] = np.asarray(h_f(xn[k], zero)).ravel() - np.asarray(h_m(om.project(xn[k]), zero)).ravel()
        x_goal_full = fm.static_equilibrium(model, mpc.goal).x
        bias[n_move:] = np.asarray(h_f(x_goal_full, zero)).ravel() - np.asarray(h_m(mpc.x_goal, zero)).ravel()
        self.y_ref = y_m + bias

    def _index(self, k: int) -> int:
        return min(max(k, 0), len(self.A) - 1)

    def initial_covariance(self, k: int = 0) -> np.ndarray:
        """The filter's steady-state prior covariance about sample ``k`` (discrete Riccati equation).

        Parameters
        ----------
        k : int
            Sample index (>= 0; after the move: the goal).

        Returns
        -------
        numpy.ndarray
        """
        i = self._index(_v.integer("k", k, low=0))
        try:
            P = scipy.linalg.solve_discrete_are(self.A[i].T, self.C[i].T, self.Qw[i], self.R)
        except (np.linalg.LinAlgError, ValueError):
            raise ValueError(f"estimator: the outputs {self.settings.outputs!r} do not observe the "
                             f"{self.settings.model} model's state (no steady-state Kalman filter); "
                             "measure more outputs") from None
        return 0.5 * (P + P.T)

    # ------------------------------------------------------------------ the filter
    def reset(self, k: int = 0, dx: Any = None, covariance: Any = None) -> None:
        """Start at sample ``k`` with prior ``dx`` (default 0: on the reference) and ``covariance``.

        Parameters
        ----------
        k : int
            Sample index (``t = k / rate``), >= 0.
        dx : array_like (nx,), optional
            Prior deviation from the filter model's reference (``nx`` of the filter model).
        covariance : array_like (nx, nx), optional
            Its covariance; default :meth:`initial_covariance`.
        """
        nx = self.filter_model.nx
        self.k = _v.integer("k", k, low=0)
        self.dx = np.zeros(nx) if dx is None else _v.real_array("dx", dx, (nx,))
        if covariance is None:
            path = self._paths.get(self.k)
            self.P = path[0][0] if path else self.initial_covariance(self.k)
            self._path = self._paths.setdefault(self.k, [])
        else:
            self.P = _v.real_array("covariance", covariance, (nx, nx))
            self._path = None                               # a prior of the caller's: no stored path
        self._j, self._k0 = 0, self.k
        self.gain = None

    def _extend_path(self, k0: int, n: int) -> None:
        """Run the covariance recursion from a reset at ``k0`` for ``n`` updates (stored in ``_paths``)."""
        saved = (self.k, self.dx, self.P, self.gain, self._path, self._j, self._k0)
        self.reset(k0)
        for _ in range(n):
            if k0 in self._stationary:
                break
            self._update(np.zeros(0), covariance_only=True)
            self._predict(None, covariance_only=True)
        self.k, self.dx, self.P, self.gain, self._path, self._j, self._k0 = saved

    def predict(self, du: Any) -> np.ndarray:
        """Advance one sample with the correction ``du`` applied over it.

        Parameters
        ----------
        du : array_like (N,)
            Torque correction (on top of the feed-forward) held over the sample [N m].

        Returns
        -------
        numpy.ndarray
            The prior estimate ``dx`` at the next sample.
        """
        if self.k is None:
            raise RuntimeError("PlanKalmanFilter.predict: call reset() first")
        self._predict(_v.real_array("du", du, (self.filter_model.nu,)))
        return self.dx.copy()

    def _predict(self, du: np.ndarray | None, covariance_only: bool = False) -> None:
        """:meth:`predict` without the checks (the covariance from the stored path where it has it)."""
        i = self._index(self.k)
        A = self.A[i]
        if not covariance_only:
            jump = self._jump[self.k + 1] if self.k + 1 < len(self._jump) else 0.0     # onto the goal, once
            self.dx = A @ self.dx + self.B[i] @ du + jump
        stored = self._stored(self._j)
        if stored is not None:
            self.P = stored[0]
        else:
            P = A @ self.P @ A.T + self.Qw[i]
            self.P = 0.5 * (P + P.T)
        self.k += 1

    def update(self, y: Any) -> np.ndarray:
        """Measurement update at the current sample.

        Parameters
        ----------
        y : array_like (ny,)
            The measured outputs (``settings.outputs``, ``N`` values each).

        Returns
        -------
        numpy.ndarray
            The posterior estimate ``dx``.
        """
        if self.k is None:
            raise RuntimeError("PlanKalmanFilter.update: call reset() first")
        self._update(_v.real_array("y", y, (self.ny,)))
        return self.dx.copy()

    def _stored(self, j: int) -> tuple | None:
        """Update ``j``'s (prior, gain, posterior) on the stored path of this run, if it has it."""
        path = self._path
        if path is None:
            return None
        if j < len(path):
            return path[j]
        return path[-1] if self._k0 in self._stationary else None

    def _update(self, y: np.ndarray, covariance_only: bool = False) -> None:
        """:meth:`update` without the checks (the gain from the stored path where it has it)."""
        i = self._index(self.k)
        C = self.C[i]
        stored = self._stored(self._j)
        if stored is not None:
            _, K, P = stored
        else:
            prior = self.P
            S = C @ prior @ C.T + self.R
            K = scipy.linalg.solve(S, C @ prior, assume_a="pos").T
            IKC = np.eye(prior.shape[0]) - K @ C
            P = IKC @ prior @ IKC.T + K @ self.R @ K.T
            P = 0.5 * (P + P.T)
            if self._path is not None and self._j == len(self._path):
                # at the goal (constant A, C, Qw) the gain converges: from there on the last entry holds
                if (self._path and i == len(self.A) - 1
                        and np.abs(K - self._path[-1][1]).max() <= 1e-12 * (1.0 + np.abs(K).max())):
                    self._stationary[self._k0] = self._j
                else:
                    self._path.append((prior, K, P))
        if not covariance_only:
            e = (y - self.y_ref[i])[self.rows] - C @ self.dx
            self.dx = self.dx + K @ e
        self.P = P
        self.gain = K
        self._j += 1

    def deviation(self) -> np.ndarray:
        """The estimated deviation of the optimiser model's state from the MPC's reference, ``dx_r``.

        Returns
        -------
        numpy.ndarray (nx_r,)
            ``dx`` itself for ``model="optimizer"``; for ``model="full"`` the
            estimated full state projected on the optimiser model
            (:meth:`flexmanip.ReducedManipulator.project`) minus ``mpc.x_ref``.
        """
        i = self._index(self.k or 0)
        if not self._full:
            return self.dx.copy()
        mpc = self.mpc
        x = self.x_ref[i] + self.dx
        project = getattr(mpc, "_project", None)           # the MPC's compiled projection, where it has one
        xr = np.asarray(project(x)).ravel() if project is not None else mpc.optimizer_model.project(x)
        return xr - mpc.x_ref[min(i, len(mpc.x_ref) - 1)]

    def __repr__(self) -> str:
        return (f"PlanKalmanFilter(model={self.settings.model!r}, outputs={self.settings.outputs!r}, "
                f"{self.rows.size} measured values, tip force std {self.force_std:.3g} N)")
