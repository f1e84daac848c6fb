"""Model-predictive control about a planned move, on the flexible optimiser model.

:class:`MPC` runs a planned move (by default the optimised ``RestToRest`` move)
in closed loop on the full model.  At each controller sample it measures the
plant (or filters its outputs, :mod:`ocp.estimator`), maps the state to the
optimiser model and solves a tracking QP over a receding horizon about the
plan: linear time-varying (``kind="ltv"``, the default) or re-linearised about
the shifted previous solution by one Gauss-Newton step (real-time iteration,
``kind="rti"``, :mod:`ocp.rti`).  The correction is added to the feed-forward
and held until the next sample; with ``delay=d`` it is applied ``d`` samples
after the sample it was computed from, and the prediction propagates the
corrections already committed.  The weights are energy weights (twice the
deviation's mechanical energy plus a virtual servo spring on the shaft angles);
the terminal cost solves the discrete Riccati equation at the goal, so the
tail is costed as by the infinite-horizon regulator; a rate penalty keeps the
corrections out of the band of the modes the optimiser model leaves out.  The
LTV QP is condensed with its data precomputed (:mod:`ocp.mpc_qp`), so a step
is one dense active-set QP; ``benchmarks/mpc_realtime.py`` measures the step
times against the sample period and the solvers against each other.
"""

from __future__ import annotations

import math
import time
import warnings
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np
import scipy.linalg

import flexmanip as fm
from flexmanip import codegen
from flexmanip import _validate as _v
from flexmanip.derivatives import model_derivatives as _model_derivatives
from flexmanip.plot_axes import panels, returned

from flexmanip._validate import angles as _angles

from .controller import ClosedLoopResidual, Controller, check_plant, end_blend, move_profile, run_times, \
    settle_grid, step_time_summary
from .estimator import EstimatorSettings, PlanKalmanFilter
from .mpc_export import export_c
from .mpc_qp import QP_SOLVERS, CondensedQP
from .optimizer_model import default_optimizer_model
from .rti import RealTimeIteration

__all__ = ["MPC", "MPCResidual", "MPCRun", "MPCSettings"]

_KINDS = ("ltv", "rti")


@dataclass(frozen=True)
class MPCSettings:
    """Settings of :class:`MPC`.

    Attributes
    ----------
    rate : float
        Controller rate [Hz] (50 to 1e5).  The correction is held between samples;
        keep ``2 * f_mode / rate`` away from 1 for the modes to be steered (a mode
        sampled at half a turn per sample is nearly uncontrollable).  Default 250 Hz.
    horizon : float
        Prediction horizon [s] (> 0, 1 to 1000 samples).  Default 0.1 s,
        five periods of the paper arm's first modes.
    delay : int
        Computational delay in samples (>= 0): the correction computed from
        sample ``j`` is applied at sample ``j + delay`` (held over that
        sample), and the prediction starts from the state at ``j`` propagated
        through the corrections already committed.  Default 0.
    control_points : int
        Number of decision blocks over the horizon (>= 1): the corrections are
        held over ``ceil(horizon samples / control_points)`` samples each (move
        blocking), so a fast rate keeps a small QP.  Default 25 (one sample per
        block at the default rate and horizon).
    kind : {"ltv", "rti"}
        ``"ltv"``: linear time-varying about the plan (precomputed, condensed QP).
        ``"rti"``: real-time iteration, one Gauss-Newton step per sample on the
        optimiser model, re-linearised about the shifted previous solution.
    energy_weight : float
        Weight of the deviation's mechanical energy in ``Q`` (dimensionless,
        >= 0): ``dx' Q dx = h (energy_weight dx' diag(K, M) dx + angle_weight
        |dtheta|^2)`` per sample of length ``h``.
    angle_weight : float
        Weight of the shaft-angle error in ``Q`` [N m/rad], a virtual servo
        stiffness (>= 0).
    torque_weight : float
        Weight ``R`` of the torque correction [J/(N m)^2] per sample (> 0).
    rate_weight : float
        Weight of the change of the correction from one sample to the next
        [J/(N m)^2] (>= 0); it keeps the corrections from exciting the modes
        the optimiser model leaves out.
    integral_time : float or None
        Integral action (offset-free tracking): the QP carries the integral
        of the shaft-angle error, weighted ``angle_weight / integral_time^2``
        [s] (> 0, needs ``angle_weight`` > 0); None: no integral action.
    qp_solver : {"daqp", "qpoases", "qrqp"}
        Dense QP solver (through ``casadi.conic``).  Default DAQP, the fastest
        measured (``benchmarks/mpc_realtime.py``).
    max_iter : int
        Iteration limit of the QP solver (>= 1).
    tol : float
        Tolerance of the QP solver (> 0).
    solver : str, optional
        Deprecated: the old NLP solver of the QP ("fatrop", "ipopt"); use ``qp_solver``.
    """

    rate: float = 250.0
    horizon: float = 0.1
    delay: int = 0
    control_points: int = 25
    kind: str = "ltv"
    energy_weight: float = 1e3
    angle_weight: float = 3e4
    torque_weight: float = 1e-4
    rate_weight: float = 0.1
    integral_time: float | None = None
    qp_solver: str = "daqp"
    max_iter: int = 1000
    tol: float = 1e-10
    solver: str | None = None

    def __post_init__(self) -> None:
        if self.solver is not None:
            _v.choice("solver", self.solver, ("fatrop", "ipopt"))
            warnings.warn("MPCSettings(solver=...) is deprecated: the QP is now solved by a dense QP solver; "
                          "use MPCSettings(qp_solver='daqp' | 'qpoases' | 'qrqp')", DeprecationWarning,
                          stacklevel=3)
        clean = {"rate": _v.real("rate", self.rate, low=50.0, high=1e5),
                 "horizon": _v.positive("horizon", self.horizon),
                 "delay": _v.integer("delay", self.delay, low=0, high=100),
                 "control_points": _v.integer("control_points", self.control_points, low=1, high=1000),
                 "kind": _v.choice("kind", self.kind, _KINDS),
                 "energy_weight": _v.real("energy_weight", self.energy_weight, low=0.0),
                 "angle_weight": _v.real("angle_weight", self.angle_weight, low=0.0),
                 "torque_weight": _v.positive("torque_weight", self.torque_weight),
                 "rate_weight": _v.real("rate_weight", self.rate_weight, low=0.0),
                 "integral_time": (None if self.integral_time is None
                                   else _v.positive("integral_time", self.integral_time)),
                 "qp_solver": _v.choice("qp_solver", self.qp_solver, QP_SOLVERS),
                 "max_iter": _v.integer("max_iter", self.max_iter, low=1),
                 "tol": _v.positive("tol", self.tol)}
        for name, value in clean.items():               # frozen: store the checked values (no numpy scalars)
            object.__setattr__(self, name, value)
        samples = self.horizon * self.rate
        if samples < 1.0 - 1e-9 or samples > 1000:
            raise ValueError(f"horizon must hold 1 to 1000 samples of 1/rate = {1 / self.rate:g} s, "
                             f"got {self.horizon!r} s ({samples:.4g} samples)")
        if self.integral_time is not None and self.angle_weight == 0:
            raise ValueError("integral_time: the integral's weight is angle_weight / integral_time^2, and "
                             "angle_weight is 0; give angle_weight > 0 or integral_time=None")
        if self.energy_weight == 0 and self.angle_weight == 0:
            raise ValueError("energy_weight and angle_weight are both 0: the controller would not act; "
                             "give at least one > 0")

    @property
    def period(self) -> float:
        """The sample period ``1 / rate`` [s] (a step's deadline)."""
        return 1.0 / self.rate


@dataclass
class MPCRun:
    """A closed-loop run under :class:`MPC`.

    Attributes
    ----------
    simulation : flexmanip.SimulationResult
        The plant's run (``u``: the applied torque).
    sample_times : numpy.ndarray
        Times of the controller samples [s].
    solve_times : numpy.ndarray
        Wall time of each step's QP solve [s].
    step_times : numpy.ndarray
        Wall time of each whole controller call (projection or estimate, QP data, solve) [s].
    iterations : numpy.ndarray
        QP solver iterations per step (0: the unconstrained minimiser was within the drive limits, no
        solver call; -1: solved by the QP solver, which does not report them).
    fallback_steps : list of int
        Samples whose QP failed (the last good plan was applied instead).
    messages : list of str
        The solver's status at each fall-back step.
    estimates : numpy.ndarray or None
        With an estimator: the estimated deviation from the reference at each
        sample (``(n, nx_r)``, optimiser-model coordinates).  None under state feedback.
    corrections : numpy.ndarray or None
        The correction applied at each sample ``(n, nu)`` [N m] (computed ``delay`` samples before).
    period : float
        The sample period [s], each step's deadline.
    qp_inputs : numpy.ndarray or None
        The known data ``s`` of each sample's QP (``(n, n_s)``: deviation,
        last correction, integral, pending corrections; :class:`ocp.mpc_qp.CondensedQP`),
        to replay the run's QPs.
    """

    simulation: Any = field(repr=False)
    sample_times: np.ndarray
    solve_times: np.ndarray
    step_times: np.ndarray
    iterations: np.ndarray
    fallback_steps: list = field(default_factory=list)
    messages: list = field(default_factory=list)
    estimates: Any = None
    corrections: Any = None
    period: float = math.nan
    qp_inputs: Any = None

    @property
    def success(self) -> bool:
        """The plant's run reached its end (fall-backs are reported, not failures)."""
        return bool(self.simulation.success)

    @property
    def deadline_misses(self) -> int:
        """Number of controller calls that took longer than the sample period."""
        return int(np.count_nonzero(np.asarray(self.step_times) > self.period))

    def timing(self) -> dict:
        """The step-time distribution: median, p90, p99, max of the QP solve and of the whole call [s].

        Returns
        -------
        dict
            ``median, p90, p99, max, n`` of the QP solve; the same of the whole
            controller call under ``"step"``; ``misses``: calls over the period.
        """
        out = step_time_summary(self.solve_times, self.period)
        out.pop("misses")
        out["step"] = step_time_summary(self.step_times, self.period)
        out["misses"] = out["step"]["misses"]
        return out

    def to_pandas(self) -> Any:
        """One row per controller sample: solve and step times, iterations, fall-back, correction.

        Returns
        -------
        pandas.DataFrame
            Index ``t`` [s]; columns ``solve_time``, ``step_time`` [s], ``iterations``,
            ``fallback``, ``deadline_miss`` and ``du1..duN`` [N m].
        """
        import pandas as pd

        n = self.sample_times.size
        k = np.rint(self.sample_times / self.period).astype(int) if n else np.zeros(0, int)
        data = {"solve_time": self.solve_times, "step_time": self.step_times, "iterations": self.iterations,
                "fallback": np.isin(k, np.asarray(self.fallback_steps, int)),
                "deadline_miss": np.asarray(self.step_times) > self.period}
        if self.corrections is not None and len(self.corrections):
            for i, col in enumerate(np.asarray(self.corrections).T):
                data[f"du{i + 1}"] = col
        return pd.DataFrame(data, index=pd.Index(self.sample_times, name="t"))

    def plot(self, ax: Any = None, fig: Any = None) -> Any:
        """The applied corrections and the step times against the period.

        Parameters
        ----------
        ax : sequence of 2 matplotlib Axes, optional
            Where to draw.
        fig : matplotlib.figure.Figure, optional
            A figure to add the two panels to.

        Returns
        -------
        numpy.ndarray of Axes
        """
        _, axes = panels(2, ax=ax, fig=fig)
        if self.corrections is not None and len(self.corrections):
            for i, col in enumerate(np.asarray(self.corrections).T):
                axes[0].step(self.sample_times, col, where="post", label=f"joint {i + 1}")
            axes[0].legend(loc="upper right")
        axes[0].set_ylabel("correction [N m]")
        axes[1].plot(self.sample_times, 1e3 * np.asarray(self.step_times), ".", ms=2, label="controller call")
        axes[1].plot(self.sample_times, 1e3 * np.asarray(self.solve_times), ".", ms=2, label="QP")
        axes[1].axhline(1e3 * self.period, color="k", lw=0.8, ls="--", label="period")
        axes[1].set_ylabel("time [ms]")
        axes[1].set_xlabel("t [s]")
        axes[1].legend(loc="upper right")
        return returned(axes)


#: what an MPC run leaves in the settle window (the one closed-loop residual type; ``run`` is the MPCRun)
MPCResidual = ClosedLoopResidual


class MPC(Controller):
    """Model-predictive control about a planned move on the flexible optimiser model.

    Parameters
    ----------
    model : FlexibleManipulator
        The nominal (full) arm: the plan's reference is its response.
    move : TorqueProfile or OCPSolution
        The planned move (``RestToRest(...).solve()`` with any method,
        ``ocp.shaped_move``, ``ocp.unshaped_move``, any torque profile with
        ``casadi_expr``); its torque is the feed-forward.
    start, goal : array_like (N,)
        Shaft angles at rest before and after the move [rad].
    torque_limit : float or array_like (N,)
        Drive limits ``|u_i| <= torque_limit_i`` [N m] (> 0): the QP keeps
        feed-forward plus correction within them, and the simulator saturates.
    duration : float, optional
        Move time [s]; default the solution's ``duration`` or the profile's
        last knot.
    optimizer_model : FlexibleManipulator, optional
        The prediction model: a reduced model of ``model`` (its ``project``
        maps the measured state).  Default the optimiser model ``RestToRest``
        uses (:func:`ocp.optimizer_model.default_optimizer_model`).
    settings : MPCSettings, optional
        Rate, horizon, delay, weights, kind (LTV or RTI) and QP solver.
    estimator : EstimatorSettings, optional
        Feed back an estimate instead of the state: a
        :class:`ocp.PlanKalmanFilter` on the measured ``estimator.outputs``
        (default shaft encoders and tip gauges).  Default None: the plant's
        state is fed back (``outputs=("state",)``).

    Attributes
    ----------
    estimator : PlanKalmanFilter or None
        The filter (built from ``estimator``), or None for state feedback.
    x_nominal : numpy.ndarray
        The nominal full arm's open-loop response to the move on the
        controller samples during the move, then at its end (full-model
        states; ``x_ref`` is built from it).
    projection : casadi.Function
        ``x -> x_r``: the measured full state on the optimiser model
        (mass-metric projection, :meth:`flexmanip.ReducedManipulator.project`);
        the controller call runs it compiled to C where a compiler works.

    Raises
    ------
    TypeError, ValueError
        Bad input, naming the argument.

    Examples
    --------
    >>> mpc = ocp.MPC(model, ocp.RestToRest(model, start, goal, 1.0, torque_limit=[20, 10]).solve(),
    ...               start=start, goal=goal, torque_limit=[20, 10])        # doctest: +SKIP
    >>> r = mpc.residual(off_nominal_arm)                                   # doctest: +SKIP
    >>> r.peak_tip_deflection, r.end_effector_error, r.run.timing(), r.run.deadline_misses  # doctest: +SKIP
    """

    def __init__(self, model: fm.FlexibleManipulator, move: Any, *, start: Any, goal: Any, torque_limit: Any,
                 duration: float | None = None, optimizer_model: fm.FlexibleManipulator | None = None,
                 settings: MPCSettings | None = None, estimator: EstimatorSettings | None = None) -> None:
        if not isinstance(model, fm.FlexibleManipulator) or model.is_reduced:
            raise TypeError(f"model must be a full flexmanip.FlexibleManipulator, got {type(model).__name__}")
        n = model.nu
        self.model = model
        self.profile, self.duration = move_profile(move, duration)
        self.start, self.goal = _angles("start", start, n), _angles("goal", goal, n)
        self.torque_limit = _v.real_array("torque_limit", torque_limit, (n,), low=0.0, low_inclusive=False,
                                          broadcast_scalar=True,
                                          shape_text=f"a number or ({n},) (drive limits [N m], one per joint)")
        self.settings = settings if settings is not None else MPCSettings()
        if not isinstance(self.settings, MPCSettings):
            raise TypeError(f"settings must be an ocp.MPCSettings, got {type(self.settings).__name__}")
        if estimator is not None and not isinstance(estimator, EstimatorSettings):
            raise TypeError(f"estimator must be None or an ocp.EstimatorSettings, got {type(estimator).__name__}")
        if optimizer_model is None:
            optimizer_model = default_optimizer_model(model, self.start, self.goal, duration=self.duration)
        if (not isinstance(optimizer_model, fm.FlexibleManipulator) or not optimizer_model.is_reduced
                or optimizer_model.full_model.nx != model.nx):
            raise TypeError("optimizer_model must be a reduced model of model (flexmanip.reduce_model), got "
                            f"{type(optimizer_model).__name__}")
        _v.same_arm("optimizer_model.full_model", optimizer_model.full_model, model)
        u0 = np.asarray(self.profile(0.0), dtype=float).reshape(-1)
        if u0.shape != (n,):
            raise ValueError(f"move gives {u0.size} torques, the model has nu = {n}")
        self.optimizer_model = optimizer_model
        self.h = self.settings.period
        self.n_horizon = max(int(round(self.settings.horizon * self.settings.rate)), 1)
        self.delay = self.settings.delay
        self._reference()
        self._weights()
        self._build_qp()
        self.projection = _projection(optimizer_model)        # exported to C as it is
        self._project = _compiled(self.projection)             # the controller call's: compiled where possible
        self.estimator = PlanKalmanFilter(self, estimator) if estimator is not None else None
        self._reset()

    # ------------------------------------------------------------------ set-up
    def _reference(self) -> None:
        """Reference states on the samples, and the linearised, discretised dynamics about them."""
        om, model, h = self.optimizer_model, self.model, self.h
        n_move = int(math.ceil(self.duration / h - 1e-9))
        t = np.arange(n_move + 1) * h
        during = t < self.duration - 1e-12
        grid = np.append(t[during], self.duration)
        x0 = fm.static_equilibrium(model, self.start).x
        nom = fm.simulate(model, grid, self.profile, x0=x0, rtol=1e-9, atol=1e-11, max_num_steps=1_000_000)
        if not nom.success:
            raise RuntimeError(f"MPC: the nominal open-loop run of the move failed: {nom.message}")
        self.x_goal = om.project(fm.static_equilibrium(model, self.goal).x)
        self.x_nominal = np.asarray(nom.x)                       # on the samples of the move, then its end
        ref = np.array([om.project(x) for x in nom.x])
        # a move that does not end at rest on the goal (rigid-arm designs end a little off and still
        # turning) is blended into the goal as the servo's reference is (ocp.servo): shaft angles
        # + (goal - theta(T)) S(t/T) - theta_dot(T) T G(t/T), rates the derivative, so they end at rest
        nq, T = om.nq, self.duration
        th = list(om.theta_indices)            # the shaft angles only: the modes' small residual is regulated
        thd = [nq + i for i in th]
        delta, v_end = self.x_goal[th] - ref[-1, th], ref[-1, thd].copy()
        S, Sd, G, Gd = end_blend(grid / T, T)
        ref[:, th] += np.outer(S, delta) - np.outer(G, v_end) * T
        ref[:, thd] += np.outer(Sd, delta) - np.outer(Gd, v_end)
        self.x_ref = np.vstack([ref[:-1], np.tile(self.x_goal, (n_move + 1 - int(during.sum()), 1))])
        ref = self.x_ref                                         # (n_move + 1, nx_r); the goal after
        # linearisation about the middle of each sample interval, exact zero-order-hold discretisation
        x, u = ca.SX.sym("x", om.nx), ca.SX.sym("u", om.nu)
        f = om.ode(x, u)
        jac = ca.Function("mpc_jac", [x, u], [ca.jacobian(f, x), ca.jacobian(f, u)])
        nx, nu = om.nx, om.nu
        mid_x, mid_u = [], []                  # the linearisation points: the middle of each sample
        for k in range(n_move + 1):
            mid_x.append(0.5 * (ref[k] + ref[min(k + 1, n_move)]))
            mid_u.append(np.asarray(self.profile(min(k * h + 0.5 * h, self.duration)), float).ravel())
        X = np.array(mid_x).T
        U = np.array(mid_u).T
        Ac, Bc = jac.map(X.shape[1])(X, U)
        Ac, Bc = np.asarray(Ac), np.asarray(Bc)
        self.A, self.B = [], []
        for k in range(X.shape[1]):
            Ak, Bk = self._discretise(Ac[:, k * nx:(k + 1) * nx], Bc[:, k * nu:(k + 1) * nu])
            self.A.append(Ak)
            self.B.append(Bk)
        # at the goal (after the move): the last entry holds
        u_goal = fm.static_equilibrium(model, self.goal).u
        Ag, Bg = jac(self.x_goal, u_goal)
        self.A_goal, self.B_goal = self._discretise(np.asarray(Ag), np.asarray(Bg))
        self.A[-1], self.B[-1] = self.A_goal, self.B_goal
        self.u_goal = np.asarray(u_goal, float).ravel()

    def _discretise(self, Ac: np.ndarray, Bc: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        nx, nu = Bc.shape
        E = np.zeros((nx + nu, nx + nu))
        E[:nx, :nx], E[:nx, nx:] = Ac, Bc
        Phi = scipy.linalg.expm(E * self.h)
        return Phi[:nx, :nx], Phi[:nx, nx:]

    def _weights(self) -> None:
        om, s = self.optimizer_model, self.settings
        nq = om.nq
        # d2V/dq2 at the goal: the model's own cached derivative (what modal analysis uses)
        K = np.asarray(_model_derivatives(om).V(self.x_goal)[1])
        M = np.asarray(om.mass_matrix(self.x_goal[:nq]))
        K = 0.5 * (K + K.T)
        Kp, M = s.energy_weight * K, s.energy_weight * M
        for i in om.theta_indices:
            Kp[i, i] += s.angle_weight
        Q = scipy.linalg.block_diag(Kp, M) * self.h
        R = s.torque_weight * np.eye(om.nu)
        R_rate = s.rate_weight * np.eye(om.nu)
        # integral action: xi_{j+1} = xi_j + h C dx_j, the shaft-angle errors' integral, cost xi' Q_int xi
        th = list(om.theta_indices)
        ni = len(th) if s.integral_time is not None else 0
        self.C_int = np.zeros((ni, om.nx))
        self.C_int[np.arange(ni), th[:ni]] = 1.0
        self.Q_int = (self.h * s.angle_weight / s.integral_time**2 * np.eye(ni) if ni else np.zeros((0, 0)))
        # the QP's state is z = [dx, u_prev(, xi)] and its control the change of the correction, so the
        # terminal cost solves the Riccati equation of that system (stage cost dx'Q dx + u'R u + du'R_rate du
        # (+ xi'Q_int xi))
        Aa, Ba, Qa, Ra, Na = self.augmented(self.A_goal, self.B_goal, Q, R, R_rate, self.C_int, self.Q_int, self.h)
        try:
            P = scipy.linalg.solve_discrete_are(Aa, Ba, Qa, Ra, s=Na)
            self.terminal_cost = "riccati"
        except (np.linalg.LinAlgError, ValueError):
            P = Qa / self.h                                      # a regulator-free tail: energy at the end
            self.terminal_cost = "energy"
        self.Q, self.R, self.R_rate, self.P = Q, R, R_rate, 0.5 * (P + P.T)

    @staticmethod
    def augmented(A: np.ndarray, B: np.ndarray, Q: np.ndarray, R: np.ndarray, R_rate: np.ndarray,
                  C_int: np.ndarray | None = None, Q_int: np.ndarray | None = None,
                  h: float | None = None) -> tuple[np.ndarray, ...]:
        """The QP's system in ``z = [dx, u_prev]`` with the change ``c`` of the correction as control.

        ``u = u_prev + c``; stage cost ``dx'Q dx + u'R u + c'R_rate c = z'Qa z + c'Ra c + 2 z'Na c``.
        With integral action (``C_int`` with at least one row, ``Q_int``, ``h``) the state is
        ``z = [dx, u_prev, xi]`` with ``xi_{j+1} = xi_j + h C_int dx_j`` and the cost has ``xi'Q_int xi``.

        Returns
        -------
        Aa, Ba, Qa, Ra, Na : numpy.ndarray
        """
        nx, nu = B.shape
        ni = 0 if C_int is None else C_int.shape[0]
        if ni and (Q_int is None or h is None):
            raise ValueError("augmented: integral action needs Q_int and h with C_int")
        Aa = np.block([[A, B], [np.zeros((nu, nx)), np.eye(nu)]])
        Ba = np.vstack([B, np.eye(nu)])
        Qa = scipy.linalg.block_diag(Q, R)
        Na = np.vstack([np.zeros((nx, nu)), R])
        if ni:
            Aa = np.block([[Aa, np.zeros((nx + nu, ni))], [h * C_int, np.zeros((ni, nu)), np.eye(ni)]])
            Ba = np.vstack([Ba, np.zeros((ni, nu))])
            Qa = scipy.linalg.block_diag(Qa, Q_int)
            Na = np.vstack([Na, np.zeros((ni, nu))])
        return Aa, Ba, Qa, R + R_rate, Na

    def _build_qp(self) -> None:
        """The feed-forward on every sample the QPs reach, and the condensed QP of every sample (LTV), or
        the real-time iteration built on it (RTI)."""
        n_ff = len(self.A) + self.delay + self.n_horizon
        self.feedforward = self._sample_profile(np.arange(n_ff) * self.h)
        block = int(math.ceil(self.n_horizon / min(self.settings.control_points, self.n_horizon)))
        s = self.settings
        self.qp = CondensedQP(self.A, self.B, self.Q, self.R, self.R_rate, self.P, self.C_int, self.Q_int, self.h,
                              self.n_horizon, self.delay, block, self.feedforward, self.torque_limit, s.qp_solver,
                              s.max_iter, s.tol)
        if s.kind == "rti":
            self.qp = RealTimeIteration(self.qp, self.optimizer_model, self.x_ref, self.feedforward)

    def _sample_profile(self, t: np.ndarray) -> np.ndarray:
        """The feed-forward torque at the times ``t`` (one vectorised CasADi call), ``(len(t), nu)``."""
        ts = ca.SX.sym("t")
        f = ca.Function("mpc_ff", [ts], [self.profile.casadi_expr(ts)]).map(int(t.size))
        return np.asarray(f(t.reshape(1, -1)), float).T.reshape(t.size, self.model.nu)

    def correction(self, x: Any, t: float) -> np.ndarray:
        """The torque correction ``du_0`` for the measured full state ``x`` at time ``t`` [N m].

        Parameters
        ----------
        x : array_like (nx,)
            The plant's state (full model coordinates).
        t : float
            Time since the start of the move [s].

        Returns
        -------
        numpy.ndarray (N,)
            Added to the feed-forward until the next sample.
        """
        t0 = time.perf_counter()
        t = _v.real("t", t)
        x = _v.real_array("x", x, (self.model.nx,), shape_text=f"({self.model.nx},) (the plant's full state)")
        return self._state_law(x, t, t0)

    def _state_law(self, x: np.ndarray, t: float, t0: float | None = None) -> np.ndarray:
        """:meth:`correction` without the input checks (the simulator's law: its state is a checked array)."""
        t0 = time.perf_counter() if t0 is None else t0
        k = self._sample(t)
        dx0 = np.asarray(self._project(x)).ravel() - self._ref(k)
        return self._solve(dx0, k, float(t), t0)

    def output_feedback(self, y: Any, t: float) -> np.ndarray:
        """The torque correction ``du_0`` for the measured outputs ``y`` at time ``t`` (runs the estimator).

        The filter is advanced from the previous sample with the correction
        applied over it (or started at this sample on the first call after
        :meth:`simulate` starts), updated with ``y``, and its estimate of the
        deviation from the reference is what the QP starts from.

        Parameters
        ----------
        y : array_like
            The measured ``estimator.settings.outputs`` (as
            :func:`flexmanip.simulate_closed_loop` gives them).
        t : float
            Time since the start of the move [s], on the controller's samples.

        Returns
        -------
        numpy.ndarray (N,)
            Added to the feed-forward until the next sample.

        Raises
        ------
        RuntimeError
            If the MPC was built without ``estimator``.
        """
        t0 = time.perf_counter()
        if self.estimator is None:
            raise RuntimeError("MPC.output_feedback needs an estimator (MPC(..., estimator=ocp.EstimatorSettings())); "
                               "use correction(x, t) for state feedback")
        t = _v.real("t", t)
        est, k = self.estimator, self._sample(t)
        if not (isinstance(y, np.ndarray) and y.dtype == np.float64 and y.shape == (est.ny,)
                and np.isfinite(y).all()):                # the simulator's own array passes as it is
            y = _v.real_array("y", y, (est.ny,), shape_text=f"({est.ny},) (the measured {est.settings.outputs})")
        if est.k is not None and k == est.k + 1 and self._du_applied is not None:
            est._predict(self._du_applied)
        else:
            est.reset(k)                           # the first sample of a run (or a jump): prior on the reference
        est._update(y)
        dx0 = est.deviation()
        self._log["dx"].append(dx0)
        return self._solve(dx0, k, float(t), t0)

    def _sample(self, t: float) -> int:
        return max(int(round(float(t) / self.h)), 0)

    def _ref(self, k: int) -> np.ndarray:
        return self.x_ref[min(k, len(self.x_ref) - 1)]

    def _reset(self) -> None:
        nu = self.optimizer_model.nu
        self._plan_U: np.ndarray | None = None     # the last good QP solution (blocked), planned at _plan_step
        self._plan_step = 0
        self._warm: tuple | None = None             # the QP's last solution and bound multipliers (warm start)
        self._pending = np.zeros((self.delay, nu))  # committed corrections for the next `delay` samples
        self._pending_free = np.ones(self.delay, bool)     # ... and whether they were within the limits as planned
        self._log: dict[str, list] = {"t": [], "solve": [], "step": [], "iter": [], "fallback": [], "msg": [],
                                      "dx": [], "du": [], "s": []}
        self._du_applied: np.ndarray | None = None
        self._xi = np.zeros(self.C_int.shape[0])        # integral of the shaft-angle error (integral action)
        if getattr(self, "qp", None) is not None and hasattr(self.qp, "reset"):
            self.qp.reset()
        if getattr(self, "estimator", None) is not None:
            self.estimator.k = None

    @property
    def _plan(self) -> np.ndarray | None:
        """The last good plan's corrections per sample ``(H, nu)``, from its sample plus the delay."""
        return None if self._plan_U is None else self.qp.expand(self._plan_U)

    def _solve(self, dx0: np.ndarray, k: int, t: float, t0: float) -> np.ndarray:
        """The QP from the deviation ``dx0`` at sample ``k`` (time ``t``): the correction to apply now, logged.

        The QP plans the corrections from sample ``k + delay`` on; the correction applied at ``k`` is the one
        committed ``delay`` samples before (none before the first ``delay`` samples of a run).  ``t0`` is the
        ``time.perf_counter()`` at the start of the controller call.
        """
        nu, d, qp = self.optimizer_model.nu, self.delay, self.qp
        u_last = np.zeros(nu) if self._du_applied is None else self._du_applied
        s = np.concatenate([dx0, u_last, self._xi, self._pending.ravel()])
        x0, lam0 = self._warm if self._warm is not None else (None, None)
        ts = time.perf_counter()
        U, lam, ok, msg, iters = qp.solve(k, s, x0, lam0)
        solve = time.perf_counter() - ts
        if ok:
            self._plan_U, self._plan_step = U, k
            self._warm = (qp.shift(U), qp.shift(lam))
            new = U[:nu]                                    # the first block's correction
        else:
            plan, j = self._plan, k - self._plan_step
            new = plan[j] if plan is not None and 0 <= j < len(plan) else np.zeros(nu)
            self._warm = None                              # the last good plan's start is out of date
            self._log["fallback"].append(k)
            self._log["msg"].append(msg or "QP failed")
        # commit the new correction for sample k + d, within the drive limits there
        uf = self.feedforward[min(k + d, len(self.feedforward) - 1)]
        committed = np.clip(uf + new, -self.torque_limit, self.torque_limit) - uf
        free = bool(np.abs(committed - new).max() <= 1e-9 * (1.0 + np.abs(new).max()))
        if d:
            applied, applied_free = self._pending[0].copy(), bool(self._pending_free[0])
            self._pending[:-1], self._pending[-1] = self._pending[1:], committed       # shifted in place
            self._pending_free[:-1], self._pending_free[-1] = self._pending_free[1:], free
        else:
            applied, applied_free = committed, free
        if self._xi.size and applied_free:
            # the integral of the error over this sample, as the QP predicts it; frozen while the drive
            # saturates (conditional integration: no wind-up)
            self._xi = self._xi + self.h * (self.C_int @ dx0)
        self._du_applied = applied
        log = self._log
        log["t"].append(float(t))
        log["solve"].append(solve)
        log["iter"].append(iters)
        log["du"].append(applied)
        log["s"].append(s)
        log["step"].append(time.perf_counter() - t0)
        return applied

    # ------------------------------------------------------------------ runs
    def simulate(self, plant: fm.FlexibleManipulator, t: Any = None, *, settle: float = 1.0, x0: Any = None,
                 **kwargs: Any) -> MPCRun:
        """Run the MPC on ``plant`` (:func:`flexmanip.simulate_closed_loop`).

        Without an estimator the plant's state is fed back
        (``outputs=("state",)``, :meth:`correction`); with one, the plant's
        ``estimator.settings.outputs`` are measured and filtered
        (:meth:`output_feedback`).  Measurement noise is added only when
        ``noise=`` is given (e.g. ``mpc.estimator.settings.simulation_noise()``,
        the noise the filter assumes).

        Parameters
        ----------
        plant : FlexibleManipulator
            The arm it runs on (same coordinates as ``model``; e.g. another payload).
        t : array_like, optional
            Output times; default ``[0, duration + settle]`` at 1 kHz.
        settle : float
            Settle window after the move [s] (for the default ``t``).
        x0 : array_like (nx,), optional
            Initial state; default rest at ``start`` (``static_equilibrium``).
        **kwargs
            Passed on (``noise``, ``seed``, ``rtol``, ``atol``, ...);
            ``outputs``, ``rate``, ``torque_limit`` and ``feedforward`` are
            the controller's (refused here).

        Returns
        -------
        MPCRun
        """
        check_plant(plant, self.model.nx, self.model.nu)
        for key in ("outputs", "rate", "torque_limit", "feedforward"):
            if key in kwargs:
                raise TypeError(f"{key} is the controller's own (set it in MPCSettings / MPC); "
                                f"unexpected keyword {key!r}")
        _v.real("settle", settle, low=0.0, high=_v.MAX_TIME)
        if t is None:
            t = run_times(self.duration, settle)
        if x0 is None:
            x0 = fm.static_equilibrium(plant, self.start).x
        self._reset()
        if self.estimator is None:
            law, outputs = self._state_law, ("state",)
        else:
            law, outputs = self.output_feedback, self.estimator.settings.outputs
        sim = fm.simulate_closed_loop(plant, t, law, x0, feedforward=self.profile, outputs=outputs,
                                      rate=self.settings.rate, torque_limit=self.torque_limit, **kwargs)
        log = self._log
        nu = self.model.nu
        return MPCRun(sim, np.array(log["t"]), np.array(log["solve"]), np.array(log["step"]),
                      np.array(log["iter"], dtype=int), list(log["fallback"]), list(log["msg"]),
                      np.array(log["dx"]) if self.estimator is not None else None,
                      np.array(log["du"]).reshape(-1, nu), self.h, np.array(log["s"]))

    def residual(self, plant: fm.FlexibleManipulator, settle: float = 1.0, *, rtol: float = 1e-9,
                 atol: float = 1e-11, samples_per_second: int = 2000, **kwargs: Any) -> ClosedLoopResidual:
        """Run on ``plant`` and measure the settle window (as :meth:`ocp.Servo.residual` does).

        Parameters
        ----------
        plant : FlexibleManipulator
            The arm it runs on.
        settle : float
            Settle window [s] (> 0).
        rtol, atol : float
            Integrator tolerances (tight by default: this is an evaluation).
        samples_per_second : int
            Output rate; the peaks are taken over the samples (>= 10).
        **kwargs
            Passed to :meth:`simulate`.

        Returns
        -------
        ClosedLoopResidual
            With ``run`` the :class:`MPCRun`.
        """
        end, t = settle_grid(self.duration, settle, samples_per_second)
        run = self.simulate(plant, t, rtol=rtol, atol=atol, max_num_steps=1_000_000, **kwargs)
        return ClosedLoopResidual.measured(plant, run.simulation, self.goal, self.duration, end, run=run)

    def export_c(self, directory: Any, run: MPCRun | None = None) -> Any:
        """Write this controller's step as C with its data and a C test that replays ``run`` (:mod:`ocp.mpc_export`).

        Parameters
        ----------
        directory : path-like
            Where to write ``mpc_step.c/.h``, ``mpc_data.bin``, ``mpc_dims.h``, ``replay.c`` (and ``replay.bin``).
        run : MPCRun, optional
            A recorded run of this controller, replayed by the C test.

        Returns
        -------
        ocp.mpc_export.CExport
            ``build_and_replay()`` compiles the test with gcc and runs it.
        """
        return export_c(self, directory, run)

    def __repr__(self) -> str:
        s = self.settings
        fb = "state" if self.estimator is None else "+".join(self.estimator.settings.outputs)
        return (f"MPC(kind={s.kind!r}, rate={s.rate:g} Hz, horizon={self.n_horizon} samples, delay={self.delay}, "
                f"qp_solver={s.qp_solver!r}, optimizer model nx={self.optimizer_model.nx}, feedback={fb})")


def _projection(om: fm.FlexibleManipulator) -> ca.Function:
    """``x -> x_r``: :meth:`flexmanip.ReducedManipulator.project` as one CasADi function (mass-metric projection)."""
    full = om.full_model
    x = ca.SX.sym("x", full.nx)
    q, qd = x[:full.nq], x[full.nq:]
    P = ca.DM(om.basis)
    A = ca.mtimes(P.T, full.mass_matrix(q))
    G = ca.mtimes(A, P)
    return ca.Function("mpc_project", [x], [ca.vertcat(ca.solve(G, ca.mtimes(A, q)), ca.solve(G, ca.mtimes(A, qd)))])


def _compiled(f: ca.Function) -> ca.Function:
    """``f`` compiled to C (cached on disk, :func:`flexmanip.codegen.try_compile_functions`), else ``f`` itself.

    The projection is the bulk of a controller call on CasADi's VM.
    """
    out = codegen.try_compile_functions([f])
    return f if out is None else out.functions[f.name()]
