"""The :class:`ocp.Collocation` method: a rest-to-rest problem as a multiple-shooting NLP, solved and corrected.

:class:`Collocation` (the default method) holds the settings and owns its
transcriptions; :class:`CollocationNLP` is one problem transcribed by one
:class:`Collocation`: its optimiser model(s), shooting grid and
collocation points, the NLP's variables, bounds, initial guess and the
extraction of a solution (the discretisation itself, and why it was chosen, is
in :mod:`ocp.transcription`).  :meth:`CollocationNLP.solve` runs the method:
the NLP with the chosen solver (:mod:`ocp.solvers`), then the full model's
check and correction (:mod:`ocp.correction`): re-solves, warm-started, with the
terminal target moved by the full model's terminal error mapped into the
optimiser model's coordinates.  A free-time problem on a flexible arm starts
from a fast rigid-arm move (:meth:`CollocationNLP.solve`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Any, ClassVar

import casadi as ca
import numpy as np

import flexmanip as fm
from flexmanip import _validate as _v

from .baselines import minimum_jerk, rigid_inverse_dynamics, rigid_model
from .correction import FullModelCorrection, anderson_target, at_rest, judge, message, rest_metric
from .methods import Method, register_default
from .optimizer_model import default_optimizer_model, highest_frequency, resolving_intervals
from .solution import OCPSolution
from .solvers import Fatrop, Ipopt, _Solver
from .transcription import CollocationPoints, ModelBlock, NLPFunctions, NLPOracle, build_nlp, \
    compiled_stage_functions

__all__ = ["Collocation", "CollocationNLP"]


@dataclass(frozen=True)
class Collocation(Method):
    """Direct multiple shooting with Gauss–Legendre collocation on an optimiser model (the default method).

    The method owns its transcription: :meth:`transcribe` builds a problem's
    NLP (:class:`CollocationNLP`) once and keeps it while the problem lives,
    so the corrections and later solves of the same problem reuse it.

    Parameters
    ----------
    optimizer_model : FlexibleManipulator or sequence of them, optional
        The model(s) the optimiser integrates.  Default: the floating-frame
        reduction on the lowest free-shaft modes at start and goal
        (:func:`ocp.optimizer_model.default_optimizer_model`).
    intervals : int, optional
        Shooting intervals (>= 2).  Default: the fewest that resolve the
        optimiser model's highest mode.
    degree : int
        Gauss points per interval (1..9; even numbers are better, see
        :mod:`ocp.transcription`).
    scheme : {"legendre", "radau"}
        Collocation points.
    """

    optimizer_model: Any = None
    intervals: "int | None" = None
    degree: int = 6
    scheme: str = "legendre"
    _nlps: Any = field(default_factory=dict, init=False, repr=False, compare=False, hash=False)

    #: problems whose NLPs a method object keeps (the latest ones)
    KEEP: ClassVar[int] = 4

    def __post_init__(self) -> None:
        if self.intervals is not None:
            _v.integer("intervals", self.intervals, low=2)
        _v.integer("degree", self.degree, low=1, high=9)
        _v.choice("scheme", self.scheme, ("legendre", "radau"))
        m = self.optimizer_model
        if m is not None and not isinstance(m, fm.FlexibleManipulator):
            try:
                models = list(m)
            except TypeError:
                models = []
            if not models or not all(isinstance(x, fm.FlexibleManipulator) for x in models):
                raise TypeError("optimizer_model must be a FlexibleManipulator or a non-empty sequence of them, "
                                f"got {type(m).__name__}")

    def transcribe(self, problem: Any) -> "CollocationNLP":
        """The problem as this method's NLP, built once per problem.

        Parameters
        ----------
        problem : ocp.RestToRest

        Returns
        -------
        CollocationNLP
        """
        nlp = self._nlps.pop(id(problem), None)
        if nlp is None or nlp.problem is not problem:
            nlp = CollocationNLP(problem, self)
        self._nlps[id(problem)] = nlp                      # the latest last
        while len(self._nlps) > self.KEEP:
            del self._nlps[next(iter(self._nlps))]
        return nlp

    def default_solver(self, problem: Any, compile: "bool | str" = "auto") -> _Solver:
        """The solver ``problem.solve()`` uses when given none (:meth:`CollocationNLP.default_solver`).

        Parameters
        ----------
        problem : ocp.RestToRest
            The problem to be solved.
        compile : {"auto", True, False}
            Whether the stage functions would run compiled (as in ``RestToRest.solve``).

        Returns
        -------
        ocp.Ipopt or ocp.Fatrop
        """
        return self.transcribe(problem).default_solver(compile)

    def solve(self, problem: Any, solver: _Solver, correction: FullModelCorrection, *,
              warm_start: "OCPSolution | None" = None, compile: "bool | str" = "auto") -> OCPSolution:
        """The NLP on the optimiser model, then the full-model check and correction (:meth:`CollocationNLP.solve`).

        Parameters
        ----------
        problem, solver, correction, warm_start, compile
            As in :meth:`ocp.methods.Method.solve`.

        Returns
        -------
        OCPSolution
        """
        return self.transcribe(problem).solve(solver, correction, warm_start=warm_start, compile=compile)


register_default(Collocation)


def optimizer_models(problem: Any, optimizer_model: Any, degree: int) -> list:
    """The optimiser model(s) of ``optimizer_model`` (None: the default one for the problem), checked."""
    model = problem.model
    if optimizer_model is None:
        return [default_optimizer_model(model, problem.start, problem.goal, duration=problem.duration,
                                        degree=int(degree))]
    if isinstance(optimizer_model, fm.FlexibleManipulator):
        models = [optimizer_model]
    else:
        try:
            models = list(optimizer_model)
        except TypeError:
            models = []
        if not models or not all(isinstance(m, fm.FlexibleManipulator) for m in models):
            raise TypeError("optimizer_model must be a FlexibleManipulator or a non-empty sequence of them")
    for m in models:
        if m.nu != model.nu:
            raise ValueError(f"optimizer_model has nu = {m.nu}, the model has nu = {model.nu}")
    return models


class CollocationNLP:
    """A rest-to-rest problem transcribed by :class:`ocp.Collocation`.

    Parameters
    ----------
    problem : RestToRest
        What is solved.
    method : ocp.Collocation
        How: the optimiser model(s), intervals (None: the fewest that resolve
        the optimiser model's highest mode at the start and goal over the
        problem's ``duration``), collocation degree and points.

    Attributes
    ----------
    problem, method
        The arguments; ``method.intervals`` filled in.
    models : list of FlexibleManipulator
        The optimiser model(s).
    intervals : int
        Shooting intervals.
    collocation : ocp.transcription.CollocationPoints
        The collocation points and matrices.
    build_time : float
        Seconds spent forming the NLP (once).
    """

    #: work of one Hessian evaluation (stage Hessian instructions times intervals) from which
    #: compile="auto" compiles the stage functions: the paper arm's reference problem has 4.5e6, the
    #: one-link test arm's 1.1e6 (its VM solves take about a second: it stays on the VM)
    COMPILE_FROM = 2_500_000
    #: ... and up to which stage Hessian (instructions) it does: compiling takes time in proportion to it
    #: (the reference problem's 5.2e4 compile in about 17 s of CPU; the robust one-link test problem's
    #: 5.4e5, three full models, would take minutes)
    COMPILE_UP_TO = 150_000

    #: intervals of the rigid-arm free-time problem that gives a free-time problem its guess (measured on the
    #: reference problem: 40 intervals reach 0.601 s in 14 iterations; 100 stop at 0.932 s)
    RIGID_GUESS_INTERVALS = 40

    def __init__(self, problem: Any, method: Collocation) -> None:
        self.problem = problem
        models = optimizer_models(problem, method.optimizer_model, method.degree)
        self.models = models
        self.collocation = CollocationPoints.make(int(method.degree), method.scheme)
        self._grid_from_duration = method.intervals is None     # the grid is sized for ``duration``
        intervals = method.intervals
        if intervals is None:
            omega = highest_frequency(models, [problem.start, problem.goal])
            intervals = resolving_intervals(omega, problem.duration, int(method.degree)) if omega > 0 else 20
        self.intervals = int(intervals)
        self.method = dataclasses.replace(method, intervals=self.intervals)
        # static end points of every optimiser model; the first one starts and ends where the *full*
        # model rests, under its holding torques.  Under gravity an optimiser model's own equilibria differ
        # from the full model's (the sag leaks into the shaft angles of a reduced model): the correction
        # would then converge to the wrong state, and the held torque would leave the full arm drifting
        # (measured by review: 2.9e-4 m, 1.1e-3 m in a second).
        full = problem._full_ends
        self._ends = []
        for m in models:
            if m is problem.model:
                self._ends.append(full)
                continue
            e0, e1 = fm.static_equilibrium(m, problem.start), fm.static_equilibrium(m, problem.goal)
            self._ends.append((e0.x, e0.u, e1.x, e1.u))
        mapping = self._to_optimizer_coordinates
        if mapping is not None and models[0] is not problem.model:
            self._ends[0] = (mapping(full[0]), full[1], mapping(full[2]), full[3])
        self._built: dict | None = None
        self.build_time = 0.0
        # full-model correction (see solve): terminal target of the first optimiser model and the
        # scaling of the tip-deflection bound in the optimiser's model
        self._goal_target: np.ndarray | None = None
        self._tip_scale = np.ones(problem.model.nu)
        self._solvers: dict = {}
        self.last_solver = None

    # ------------------------------------------------------------------
    # the method: NLP, full-model check, correction
    # ------------------------------------------------------------------
    def solve(self, solver: _Solver, correction: FullModelCorrection, *, warm_start: OCPSolution | None = None,
              compile: "bool | str" = "auto") -> OCPSolution:
        """Solve the NLP, check the move on the full model and correct it there.

        1. The NLP on the optimiser model.
        2. The move is simulated on the full model (:meth:`ocp.RestToRest.check`).
        3. While that is not at rest within ``correction.rest_tolerance`` (and
           at most ``correction.max_rounds`` times) the NLP is solved again,
           warm-started, with its terminal state moved by the full model's
           terminal error mapped into the optimiser model's coordinates
           (first ``target -= project(x_full(T)) - x_goal``, then Anderson
           mixing of those steps, :func:`ocp.correction.anderson_target`) and
           the tip-deflection bound tightened by the full model's overshoot.  This corrects the
           optimiser model's mismatch for any problem (tip bounds and free time
           included); what lies outside the optimiser model's modes is left to
           the smoothness of the move.

        With ``free_time`` on a flexible arm (and no ``warm_start``) the NLP
        starts from a fast rigid-arm move under the same limits (the rigid
        arm's free-time problem on :attr:`RIGID_GUESS_INTERVALS` intervals)
        and, unless the method fixed ``intervals``, on the grid that resolves
        the optimiser model over that move time: from the unshaped move IPOPT
        crawled and stopped at a worse local optimum (reference problem: 0.610
        s after 118-194 iterations, against 0.542 s in 13).  If that fails,
        from the unshaped move.
        """
        problem = self.problem
        started = time.perf_counter()
        if problem.free_time and warm_start is None and problem.model.nq > problem.model.nu:
            guess = self._rigid_minimum_time(solver, compile)
            if guess is not None:
                sol = self._solve_from_time_guess(guess, started, solver, correction, compile)
                if sol.optimizer_success:
                    return sol if sol.success else self._at_rest_in_time(sol, started, correction, compile)
        self._goal_target, self._tip_scale = None, np.ones(problem.model.nu)
        sol = self.solve_nlp(solver, warm_start=warm_start, compile=compile)
        nlp_time, rounds, iterations = sol.wall_time, 0, sol.iterations
        check = problem.check(sol)
        history = [check.residual]
        mapping = self._to_optimizer_coordinates
        tol = correction.rest_tolerance
        x_goal = self._ends[0][2]
        if mapping is not None:
            # (target, terminal error) of every solve: the next target by Anderson mixing in the rest
            # measure's metric (ocp.correction.anderson_target)
            metric = rest_metric(problem.rest_measure, self.models[0])
            pairs = [(x_goal.copy(), mapping(check.x_end) - x_goal)]
        while (rounds < correction.max_rounds and sol.optimizer_success and mapping is not None
               and math.isfinite(check.residual) and not at_rest(problem, check, tol)):
            self._goal_target = anderson_target(pairs, metric)
            if problem.tip_deflection_limit is not None:
                over = check.peak_tip_deflection / problem.tip_deflection_limit
                self._tip_scale = self._tip_scale / np.maximum(over, 1.0)
            new = self.solve_nlp(solver, warm_start=sol, compile=compile)
            nlp_time += new.wall_time
            iterations += new.iterations
            rounds += 1
            if not new.optimizer_success:
                break
            new_check = problem.check(new)
            history.append(new_check.residual)
            pairs.append((self._goal_target.copy(), mapping(new_check.x_end) - x_goal))
            if new_check.residual >= check.residual and at_rest(problem, check, math.inf):
                break                                  # no progress: keep the better move
            sol, check = new, new_check
        sol = dataclasses.replace(sol, iterations=iterations)
        return judge(problem, sol, check, correction, rounds, history, nlp_time, time.perf_counter() - started)

    def _at_rest_in_time(self, sol: OCPSolution, started: float, correction: FullModelCorrection,
                         compile: "bool | str") -> OCPSolution:
        """A minimum-time move that the full model does not end at rest: the move in the same time on a
        richer optimiser model, or ``sol`` as it is.

        The optimiser model's modes are chosen for a move's time before it is known; a fast move excites
        modes it leaves out, and the correction, which moves the terminal target of the modes it has,
        cannot reach them (reference problem: 0.542 s, 7.8e-7 m in the full model's modes 3 and 4).  With
        the default optimiser model the fixed-time problem of the found time is solved on the default
        reduction with one mode more per end, checked and corrected on the full model as always; its
        move is returned if it is at rest.
        """
        p, om = self.problem, self.models[0]
        k = getattr(getattr(om, "_reduction", None), "n_modes", None)
        if self.method.optimizer_model is not None or k is None or k >= p.model.nq - p.model.nu:
            return sol
        T = float(sol.duration)
        richer = default_optimizer_model(p.model, p.start, p.goal, int(k) + 1, duration=T,
                                         degree=int(self.method.degree))
        method = dataclasses.replace(self.method, optimizer_model=richer,
                                     intervals=None if self._grid_from_duration else self.method.intervals)
        fixed = p.replace(duration=T, free_time=False)
        try:
            new = fixed.solve(method=method, correction=correction, compile=compile)
        except (RuntimeError, ValueError):
            return sol
        if not new.success:
            return sol
        note = (f"; minimum time {T:.4f} s found on the optimiser model ({sol.iterations} iterations), brought to "
                f"rest on the full model by a fixed-time solve on {int(k) + 1} modes per end")
        return dataclasses.replace(new, iterations=sol.iterations + new.iterations,
                                   optimizer_time=sol.optimizer_time + new.optimizer_time,
                                   wall_time=time.perf_counter() - started, message=new.message + note)

    def _rigid_minimum_time(self, solver: _Solver, compile: "bool | str") -> OCPSolution | None:
        """A fast rigid-arm move under the same limits: the guess of a free-time problem.

        The rigid arm's free-time problem on a coarse grid (:attr:`RIGID_GUESS_INTERVALS`), without tip
        bounds.  Its move is a local optimum, not the rigid arm's true minimum time (on the reference
        problem 0.601 s, while the rigid arm driven by the flexible optimum's 0.542 s torque ends within
        6 mrad of the goal), but it is close to the fast moves: from it the flexible problem, on a grid
        sized for its move time, converges in 13 iterations to 0.542 s; from the default guess (the
        unshaped move at ``duration``) IPOPT crawled for 118-194 iterations to a worse local optimum,
        0.610 s.  None if the rigid problem fails.
        """
        p = self.problem
        try:
            rigid = p.replace(model=rigid_model(p.model), tip_deflection_limit=None)
            sol = rigid.solve(solver, method=Collocation(intervals=self.RIGID_GUESS_INTERVALS),
                              correction=FullModelCorrection(max_rounds=0), compile=compile)
        except (RuntimeError, ValueError):
            return None
        return sol if sol.optimizer_success else None

    def _solve_from_time_guess(self, guess: OCPSolution, started: float, solver: _Solver,
                               correction: FullModelCorrection, compile: "bool | str") -> OCPSolution:
        """Solve warm-started from ``guess``; on a grid sized for its move time if this grid was sized for ours.

        With the default optimiser model (``optimizer_model=None``) the re-gridded problem also picks its
        optimiser model for the guess's move time (:func:`ocp.optimizer_model.default_optimizer_model`).
        """
        p = self.problem
        nlp = self
        T = float(np.clip(guess.duration, p.min_duration, p.max_duration))
        if self._grid_from_duration and abs(T - p.duration) > 0.05 * p.duration:
            method = dataclasses.replace(self.method, intervals=None)
            nlp = method.transcribe(p.replace(duration=T, min_duration=p.min_duration,
                                             max_duration=p.max_duration))
        sol = nlp.solve(solver, correction, warm_start=guess, compile=compile)
        sol = dataclasses.replace(sol, iterations=sol.iterations + guess.iterations,
                                  optimizer_time=sol.optimizer_time + guess.optimizer_time,
                                  wall_time=time.perf_counter() - started)
        note = (f"; started from a rigid-arm move ({guess.duration:.4f} s, {guess.iterations} of the iterations)"
                + ("" if nlp is self else f", on {nlp.intervals} intervals"))
        return dataclasses.replace(sol, message=message(sol, sol.check, sol.rest_tolerance, sol.corrections,
                                                        sol.violated) + note)

    # ------------------------------------------------------------------
    # scaling and initial guess
    # ------------------------------------------------------------------
    def _rigid_guess(self, t: np.ndarray, T: float, profile: Any = None) -> tuple[list[np.ndarray], np.ndarray]:
        """States of every model and torques on ``t`` for the unshaped (minimum-jerk) move, or ``profile``.

        The torque is the rigid arm's inverse dynamics (or the given profile); a flexible model's states
        are its response to that torque, simulated from rest at the start, so the guess satisfies the
        dynamics (only the rest at the goal is violated, by the move's residual vibration).  A model that
        cannot be simulated gets the rigid motion with quasi-static deflections.
        """
        th, thd, thdd = minimum_jerk(self.problem.start, self.problem.goal, T, t)
        if profile is None:
            tau = self._unshaped_torque(t, T)
            t_fine = np.linspace(0.0, T, 201)
            torque = fm.PiecewiseLinear(t_fine, self._unshaped_torque(t_fine, T))
        else:
            tau = np.array([profile(tk) for tk in t])
            torque = profile
        xs = []
        for m, (x0, u0, x1, u1) in zip(self.models, self._ends):
            X = None
            if m.nq > m.nu and t.size >= 2 and np.all(np.diff(t) >= 0):
                # simulate on the distinct times (stage points of Gauss collocation never hit a node)
                tu, inv = np.unique(t, return_inverse=True)
                sim = fm.simulate(m, tu, torque, x0=x0, rtol=1e-7, atol=1e-9)
                X = np.asarray(sim.x)[inv] if sim.success else None
            xs.append(X if X is not None else self._quasi_static(m, x0, x1, t, T, th, thd, thdd))
        return xs, tau

    def _unshaped_torque(self, t: np.ndarray, T: float) -> np.ndarray:
        """The rigid arm's minimum-jerk torque on ``t`` within 95 % of the limits, the holding torques at the ends."""
        th, thd, thdd = minimum_jerk(self.problem.start, self.problem.goal, T, t)
        tau = np.clip(rigid_inverse_dynamics(self.problem.model, th, thd, thdd, rigid=self._rigid),
                      -0.95 * self.problem.torque_limit, 0.95 * self.problem.torque_limit)
        tau[0], tau[-1] = self.problem.u_start, self.problem.u_goal     # continuity with the rest before and after
        return tau

    def _guess_on_grid(self, T: float, profile: Any = None) -> tuple[list, list, np.ndarray]:
        """States at the nodes and at the stage points, and node torques, from one simulation per model."""
        N = self.intervals
        tn = np.linspace(0, T, N + 1)
        tc = np.clip((tn[:-1, None] + np.array(self.collocation.tau[1:])[None, :] * (T / N)).ravel(), 0, T)
        grid = np.concatenate([tn, tc])
        order = np.argsort(grid, kind="stable")
        back = np.empty_like(order)
        back[order] = np.arange(order.size)
        xs, tau = self._rigid_guess(grid[order], T, profile)
        return [X[back[: N + 1]] for X in xs], [X[back[N + 1:]] for X in xs], tau[back[: N + 1]]

    def _quasi_static(self, m, x0, x1, t, T, th, thd, thdd) -> np.ndarray:
        """The rigid motion with the deflection that its inertial load causes quasi-statically."""
        X = np.zeros((t.size, m.nx))
        ti = m.theta_indices
        free = [i for i in range(m.nq) if i not in ti]
        K = self._stiffness(m)
        for k in range(t.size):
            lam = np.clip(t[k] / T, 0, 1)
            x = (1 - lam) * x0 + lam * x1
            x[ti] = th[k]
            x[np.array(ti) + m.nq] = thd[k]
            if free:
                Mq = np.asarray(m.mass_matrix(x[: m.nq]))
                load = -Mq[np.ix_(free, ti)] @ thdd[k]
                x[free] += np.linalg.solve(K[np.ix_(free, free)], load)
            X[k] = x
        if free and t.size > 1:
            X[:, np.array(free) + m.nq] = np.gradient(X[:, free], t, axis=0)
        return X

    @staticmethod
    def _stiffness(m: fm.FlexibleManipulator) -> np.ndarray:
        s = m.symbols()
        K = ca.Function("K", [s["q"]], [ca.hessian(s["V"], s["q"])[0]])
        return np.asarray(K(np.zeros(m.nq)))

    def _blocks(self, guess_x: list[np.ndarray]) -> list[ModelBlock]:
        blocks = []
        u_ref = np.where(np.isfinite(self.problem.torque_limit), self.problem.torque_limit,
                         np.maximum(np.abs(self._guess_tau).max(0), 1e-3))
        self._u_scale = u_ref
        for m, X in zip(self.models, guess_x):
            s = m.symbols()
            xd = ca.SX.sym("xd", m.nx)
            res = ca.vertcat(xd[: m.nq] - s["qd"], ca.mtimes(s["M"], xd[m.nq:]) - s["f"])
            R = ca.Function("R", [s["x"], xd, s["u"]], [res])
            ti = m.theta_indices
            scale = np.maximum(np.abs(X).max(0), 1e-12)
            pos = scale[: m.nq].copy()
            vel = scale[m.nq:].copy()
            dth = np.maximum(np.abs(self.problem.goal - self.problem.start), 0.1)
            pos[ti] = np.maximum(pos[ti], dth)
            vel[ti] = np.maximum(vel[ti], 2 * dth / self.problem.duration)
            free = [i for i in range(m.nq) if i not in ti]
            K = np.diag(self._stiffness(m))
            for i in free:
                pos[i] = max(pos[i], 1e-3 * u_ref.max() / max(K[i], 1e-12))
                vel[i] = max(vel[i], pos[i] * 20 / self.problem.duration)
            row = np.concatenate([vel, np.full(m.nq, u_ref.max())])
            for i in free:
                row[m.nq + i] = max(K[i] * pos[i], 1e-6 * u_ref.max())
            blocks.append(ModelBlock(m.nx, m.nq, R, m.tip_deflection, np.concatenate([pos, vel]), row, list(ti)))
        return blocks

    # ------------------------------------------------------------------
    def build(self) -> dict:
        if self._built is not None:
            return self._built
        t0 = time.perf_counter()
        self._rigid = rigid_model(self.problem.model)
        N = self.intervals
        # the default guess on every node and stage point, one simulation per model: its node states
        # also give the scaling (initial_guess reuses it)
        self._default_guess = self._guess_on_grid(self.problem.duration)
        xs, _, tau = self._default_guess
        self._guess_tau = tau
        blocks = self._blocks(xs)
        u_scale = self._u_scale
        r_scale = 4 * u_scale / self.problem.duration
        tip_norm = np.array([max(np.abs(np.asarray(m.tip_deflection(xk.T))).max(), 1e-6)
                             for m, X in zip(self.models[:1], xs) for xk in [X]])
        objective = {**self.problem.weights, "torque_norm": u_scale, "tip_norm": tip_norm}
        built = build_nlp(blocks, self.problem.model.nu, N, self.collocation, self.problem.duration, self.problem.free_time,
                          u_scale, r_scale, objective, self.problem.tip_deflection_limit)
        built["blocks"] = blocks
        built["u_scale"], built["r_scale"] = u_scale, r_scale
        self._built = built
        self.build_time = time.perf_counter() - t0
        return built

    def bounds(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        b = self._built
        lay = b["layout"]
        N, nv, ns = self.intervals, lay.n_stage, lay.n_state
        lbw = np.full(N * nv + ns, -np.inf)
        ubw = np.full(N * nv + ns, np.inf)
        us, rs = b["u_scale"], b["r_scale"]
        for k in range(N + 1):
            o = k * nv
            lbw[o + lay.tau_slice.start: o + lay.tau_slice.stop] = -self.problem.torque_limit / us
            ubw[o + lay.tau_slice.start: o + lay.tau_slice.stop] = self.problem.torque_limit / us
            if lay.free_time:
                lbw[o + lay.time_index] = self.problem.min_duration / self.problem.duration
                ubw[o + lay.time_index] = self.problem.max_duration / self.problem.duration
            if self.problem.torque_rate_limit is not None:
                lbw[o + lay.dtau_slice.start: o + lay.dtau_slice.stop] = -self.problem.torque_rate_limit / rs
                ubw[o + lay.dtau_slice.start: o + lay.dtau_slice.stop] = self.problem.torque_rate_limit / rs
        # start (all models) and goal
        for k, which in ((0, 0), (N, 2)):
            o = k * nv
            for i, (m, blk, xsl) in enumerate(zip(self.models, b["blocks"], lay.x_slices())):
                end = self._ends[i][which]
                if which == 2 and i == 0 and self._goal_target is not None:
                    end = self._goal_target
                xv = end / blk.x_scale
                sl = slice(o + xsl.start, o + xsl.stop)
                if which == 2 and i > 0:
                    # other models of a robust problem: at rest, shaft angle free
                    free = np.ones(m.nx, bool)
                    free[m.theta_indices] = False
                    lo, hi = lbw[sl].copy(), ubw[sl].copy()
                    lo[free], hi[free] = xv[free], xv[free]
                    lbw[sl], ubw[sl] = lo, hi
                else:
                    lbw[sl], ubw[sl] = xv, xv
            u = (self.problem.u_start if k == 0 else self.problem.u_goal) / us
            lbw[o + lay.tau_slice.start: o + lay.tau_slice.stop] = u
            ubw[o + lay.tau_slice.start: o + lay.tau_slice.stop] = u
            # the torque leaves and joins the holding torque smoothly (zero rate)
            lbw[o + lay.dtau_slice.start: o + lay.dtau_slice.stop] = 0.0
            ubw[o + lay.dtau_slice.start: o + lay.dtau_slice.stop] = 0.0
        ng = len(b["groups"])
        lbg, ubg = np.zeros(ng), np.zeros(ng)
        groups = np.array(b["groups"], dtype=object)
        tip = groups == "tip_deflection"
        scale = np.tile(self._tip_scale, int(tip.sum()) // self.problem.model.nu) if tip.any() else np.ones(0)
        lbg[tip], ubg[tip] = -scale, scale
        mid = groups == "torque_limit"                 # the torque between the nodes
        limit = np.tile(self.problem.torque_limit / us, int(mid.sum()) // self.problem.model.nu)
        lbg[mid], ubg[mid] = -limit, limit
        return lbw, ubw, lbg, ubg

    def initial_guess(self, duration: float | None = None) -> np.ndarray:
        """The default initial guess: the unshaped (minimum-jerk) move (see :meth:`_rigid_guess`).

        Parameters
        ----------
        duration : float, optional
            Move time [s]; the problem's ``duration`` by default.

        Returns
        -------
        numpy.ndarray
            The raw (scaled) NLP variables.
        """
        self.build()
        T = self.problem.duration if duration is None else _v.duration("duration", duration)
        xs_n, xs_c, tau_n = self._default_guess if T == self.problem.duration else self._guess_on_grid(T)
        return self._pack(xs_n, tau_n, xs_c, T)

    def _pack(self, xs_n, tau_n, xs_c, T, rates_n=None) -> np.ndarray:
        b = self._built
        lay = b["layout"]
        N, d = self.intervals, self.collocation.degree
        nv, ns = lay.n_stage, lay.n_state
        w = np.zeros(N * nv + ns)
        h = T / N
        rates = np.gradient(tau_n, h, axis=0) if rates_n is None else np.asarray(rates_n, float)
        rates[0], rates[-1] = 0.0, 0.0
        a_scale = b["a_scale"]
        for k in range(N + 1):
            o = k * nv
            for blk, X, Xc, xsl, zsl in zip(b["blocks"], xs_n, xs_c, lay.x_slices(), lay.z_slices()):
                w[o + xsl.start: o + xsl.stop] = X[k] / blk.x_scale
                if k < N:
                    Z = Xc[k * d:(k + 1) * d] / blk.x_scale      # (d, nx)
                    w[o + zsl.start: o + zsl.stop] = Z.T.ravel(order="F")
            w[o + lay.tau_slice.start: o + lay.tau_slice.stop] = tau_n[k] / b["u_scale"]
            w[o + lay.dtau_slice.start: o + lay.dtau_slice.stop] = rates[k] / b["r_scale"]
            if lay.free_time:
                w[o + lay.time_index] = T / self.problem.duration
            if k < N:
                w[o + lay.ddtau_slice.start: o + lay.ddtau_slice.stop] = (rates[k + 1] - rates[k]) / h / a_scale
        return w

    def _guess_from_solution(self, sol: OCPSolution) -> np.ndarray:
        """Interpolate a previous solution onto this grid (states of the nominal model)."""
        T = sol.duration
        N = self.intervals
        tn = np.linspace(0, T, N + 1)
        tc = (tn[:-1, None] + np.array(self.collocation.tau[1:])[None, :] * (T / N)).ravel()
        s = sol.t / sol.duration * T
        prof = sol.profile
        tau_n = np.array([prof(tk * sol.duration / T) for tk in tn])
        rates_n = None
        if sol.torque_rate is not None:
            rates_n = np.column_stack([np.interp(tn, s, sol.torque_rate[:, j]) for j in range(self.problem.model.nu)])
            rates_n = rates_n * sol.duration / T
        xs_n, xs_c = [], []
        # models without states in the solution: their response to its torque (one simulation each)
        planned = [i < len(sol.x_models) and sol.x_models[i] is not None and sol.x_models[i].shape[1] == m.nx
                   for i, m in enumerate(self.models)]
        if not all(planned):
            guess_n, guess_c, _ = self._guess_on_grid(T, prof)
        for i, m in enumerate(self.models):
            src = sol.x_models[i] if planned[i] else None
            if src is not None:
                xs_n.append(np.column_stack([np.interp(tn, s, src[:, j]) for j in range(m.nx)]))
                xs_c.append(np.column_stack([np.interp(tc, s, src[:, j]) for j in range(m.nx)]))
            else:
                xs_n.append(guess_n[i])
                xs_c.append(guess_c[i])
        return self._pack(xs_n, tau_n, xs_c, T, rates_n)

    @property
    def _to_optimizer_coordinates(self):
        """Map from full-model states to the first optimiser model's, or None when there is none."""
        m, full = self.models[0], self.problem.model
        if m.is_reduced and m.full_model is full:
            return m.project
        if m.nx == full.nx:
            return lambda x: np.asarray(x, float)
        if m.nq == m.nu:
            idx = list(full.theta_indices) + [full.nq + i for i in full.theta_indices]
            return lambda x: np.asarray(x, float)[idx]
        return None

    def solver_options(self, solver: _Solver, warm: bool) -> dict:
        """The ``nlpsol`` options of ``solver`` for this NLP (``warm``: started from a previous solve's multipliers).

        ``solver.options`` are merged over them (a nested dict updates the default nested dict).
        """
        b = self.build()
        max_iter, tol, level = int(solver.max_iter), float(solver.tol), 5 if solver.verbose else 0
        opts: dict = {"print_time": False}
        if isinstance(solver, Ipopt):
            opts.update({"ipopt.max_iter": max_iter, "ipopt.tol": tol, "ipopt.print_level": level,
                         "ipopt.sb": "yes", "ipopt.mu_strategy": "adaptive",
                         # the dual infeasibility plateaus near 5e-4 (reduced Hessian nearly singular in
                         # directions the objective does not weigh) once the constraints hold to 1e-10:
                         # accept that point instead of iterating on
                         "ipopt.acceptable_tol": 1e-3, "ipopt.acceptable_iter": 5,
                         "ipopt.acceptable_constr_viol_tol": 1e-9,
                         # MUMPS's default pivot tolerance (1e-6) misjudged the KKT inertia on flexible
                         # optimiser models with fine grids (paper arm, 100 x 6: the Hessian was regularised
                         # by 1e4 and IPOPT crawled; with 1e-4 it converges in ~20 iterations)
                         "ipopt.mumps_pivtol": 1e-4})
            if warm:
                opts.update({"ipopt.warm_start_init_point": "yes", "ipopt.warm_start_bound_push": 1e-9,
                             "ipopt.warm_start_mult_bound_push": 1e-9, "ipopt.mu_init": 1e-6})
        elif isinstance(solver, Fatrop):
            # fatrop: stage-wise structure given explicitly ("auto" detection misreads the lifted
            # collocation states as new stages); its manual layout wants per stage the gap-closing
            # rows first, then the stage's other rows, so the constraint vector is permuted
            lay = b["layout"]
            N, nr, ns = self.intervals, b["n_rows"], lay.n_state
            perm = b["fatrop_order"]
            opts.update({"structure_detection": "manual", "N": N, "nx": [ns] * (N + 1),
                         "nu": [lay.n_control] * N + [0], "ng": [nr] * N + [0],
                         "equality": [bool(e) for e in np.asarray(b["equality"])[perm]],
                         "fatrop": {"max_iter": max_iter, "tol": tol, "print_level": level}})
            if not self.problem.free_time:
                # a smaller initial barrier parameter than fatrop's 0.1 (measured, fatrop iterations, default
                # -> 1e-2: paper arm reference problem 22 -> 16, the same in 0.8 s 34 -> 20, (0,0) -> (pi/4,
                # -pi/4) 10 -> 8, under gravity 29 -> 32, one-link test arm 5 -> 4; 1e-3 on the reference
                # problem 31, 3e-2 25).  Not for free time: its minimum-time problem took 109 -> 146
                opts["fatrop"]["mu_init"] = 1e-2
        else:
            raise TypeError(f"solver must be an ocp.Ipopt or ocp.Fatrop, got {type(solver).__name__}")
        for k_, v_ in solver.options.items():
            if isinstance(v_, dict) and isinstance(opts.get(k_), dict):
                opts[k_] = {**opts[k_], **v_}
            else:
                opts[k_] = v_
        return opts

    def solve_nlp(self, solver: _Solver, *, warm_start: OCPSolution | None = None,
                  compile: "bool | str" = "auto") -> OCPSolution:
        """One NLP solve on the optimiser model, no full-model check (``warm_start`` and ``compile`` as in :meth:`solve`)."""
        b = self.build()
        lbw, ubw, lbg, ubg = self.bounds()
        # the raw variables and multipliers are reused only by the same problem (same scaling and ends)
        key = (id(self), self.intervals, self.collocation.degree, self.collocation.scheme, b["layout"].n_stage,
               self.problem.free_time)
        lam_x0 = lam_g0 = None
        if warm_start is None:
            w0 = self.initial_guess()
        elif warm_start.layout_key == key and warm_start.w is not None:
            w0 = warm_start.w.copy()
            lam_x0, lam_g0 = warm_start.lam_x, warm_start.lam_g
        else:
            w0 = self._guess_from_solution(warm_start)
        w0 = np.clip(w0, lbw, ubw)
        opts = self.solver_options(solver, warm=lam_g0 is not None)
        name = solver.name
        # the NLP as an oracle whose factory hands the solver our assembled stage derivatives
        # (transcription.NLPOracle): fatrop's interface takes no user derivative functions, and
        # CasADi's AD of the mapped graph cost it 0.65 s per Hessian (paper arm, 87 x 6)
        perm = b["fatrop_order"] if name == "fatrop" else None
        try:
            # one solver object per option set: the corrections re-solve with the same options
            oracle = self.oracle(name, compile)
            key_s = (name, id(oracle), repr(sorted((k, repr(v)) for k, v in opts.items())))
            S = self._solvers.get(key_s)
            if S is None:
                # nlpsol's own AD (e.g. options={"expand": True}) needs the SX stage functions' expressions
                nlp = self.oracle(name, False).functions.nlp if opts.get("expand") else oracle
                S = self._solvers[key_s] = ca.nlpsol("rest_to_rest", name, nlp, opts)
        except RuntimeError as exc:
            # e.g. fatrop's structure detection rejecting the layout: report, do not raise
            first = [l for l in str(exc).splitlines() if l.strip()][-1][:300]
            stats = {"return_status": f"{name}_setup_failed", "success": False, "iter_count": 0,
                     "message": f"{name} could not be set up: {first}"}
            out = {"x": ca.DM(w0), "f": ca.DM(np.nan), "lam_g": ca.DM.zeros(lbg.size), "lam_x": ca.DM.zeros(lbw.size)}
            return self._solution(out, stats, name, 0.0, key, lbw, ubw, lbg, ubg)
        args = {"x0": w0, "lbx": lbw, "ubx": ubw, "lbg": lbg, "ubg": ubg}
        if lam_g0 is not None:
            args["lam_g0"], args["lam_x0"] = lam_g0, lam_x0
        if perm is not None:
            args["lbg"], args["ubg"] = lbg[perm], ubg[perm]
            if lam_g0 is not None:
                args["lam_g0"] = np.asarray(lam_g0)[perm]
        self.last_solver = S                  # its stats() are the last solve's (benchmarks read them)
        t0 = time.perf_counter()
        try:
            out = S(**args)
            stats = S.stats()
        except RuntimeError as exc:   # evaluation error inside the name
            stats = {"return_status": "Error", "success": False, "iter_count": 0}
            out = {"x": ca.DM(w0), "f": ca.DM(np.nan), "lam_g": ca.DM.zeros(lbg.size),
                   "lam_x": ca.DM.zeros(lbw.size), "g": ca.DM.zeros(lbg.size)}
            stats["message"] = str(exc).splitlines()[0]
        wall = time.perf_counter() - t0
        if perm is not None:
            lam = np.asarray(out["lam_g"]).ravel()
            back = np.zeros_like(lam)
            back[perm] = lam
            out = dict(out, lam_g=ca.DM(back))
        return self._solution(out, stats, name, wall, key, lbw, ubw, lbg, ubg)

    def compiled(self, compile: "bool | str" = "auto") -> bool:
        """Whether the stage functions run as compiled C under the ``compile`` switch (loaded once).

        True compiles them (or loads them from the on-disk cache); "auto" loads them from the cache,
        and compiles them when an evaluation is large (:attr:`COMPILE_FROM`: then a compiled library
        pays for itself in the calls that find it cached); False never.
        """
        b = self.build()
        if compile == "auto" and self.large:
            compile = True
        tried = b.setdefault("compile_tried", set())
        if compile is not False and b.get("compiled") is None and compile not in tried:
            tried.add(compile)                  # one attempt per switch value (a failure warns once)
            b["compiled_stage"], b["compiled"] = compiled_stage_functions(b["stage_functions"], compile)
        return compile is not False and b.get("compiled") is not None

    @property
    def large(self) -> bool:
        """Whether the NLP is worth compiling by default.

        An evaluation of its Hessian is large (:attr:`COMPILE_FROM`) and its stage Hessian compiles
        quickly (:attr:`COMPILE_UP_TO`).
        """
        n = self.build()["stage_functions"]["HESS"].n_instructions()
        return n <= self.COMPILE_UP_TO and n * self.intervals >= self.COMPILE_FROM

    def default_solver(self, compile: "bool | str" = "auto") -> _Solver:
        """The solver of ``solve()`` without one: fatrop where it is fast, else IPOPT.

        fatrop for large (:attr:`large`) fixed-time problems whose stage functions run compiled (its
        Riccati recursion then beats IPOPT's sparse factorisation; on CasADi's VM its evaluations cost
        more than IPOPT's); IPOPT otherwise, and for free time (fatrop needs many more iterations
        there).  The choice does not depend on what the on-disk cache holds.  Measured by
        ``benchmarks/ocp_rest_to_rest.py``.
        """
        if self.problem.free_time or not self.large or not self.compiled(compile):
            return Ipopt()
        return Fatrop()

    def oracle(self, solver: str, compile: "bool | str" = "auto") -> "NLPOracle":
        """The NLP oracle for ``solver`` on compiled or SX stage functions; each built once.

        fatrop wants its rows stage by stage, gap rows first.  A compiled library, once loaded,
        serves every later solve of the problem with ``compile`` True or "auto"; False always
        means the SX functions.
        """
        b = self._built
        use_c = self.compiled(compile)
        name = (solver, use_c)
        oracles = b.setdefault("oracles", {})
        if name == ("ipopt", False) and name not in oracles:
            oracles[name] = b["functions"].oracle()      # the stage-wise VM functions: built already
        if name not in oracles:
            stage = b["compiled_stage"] if use_c else b["stage_functions"]
            lay = b["layout"]
            order = b["fatrop_order"] if solver == "fatrop" else None
            oracles[name] = NLPFunctions(stage, self.intervals, lay.n_stage, lay.n_state, row_order=order,
                                         parallel=b["parallel"]).oracle()
        return oracles[name]

    def _solution(self, out, stats, solver, wall, key, lbw, ubw, lbg, ubg) -> OCPSolution:
        b = self._built
        lay = b["layout"]
        N, nv, ns = self.intervals, lay.n_stage, lay.n_state
        w = np.asarray(out["x"]).ravel()
        g = np.asarray(b["functions"].g(w, [])).ravel()
        nodes = [w[k * nv: k * nv + ns] for k in range(N + 1)]
        T = nodes[0][lay.time_index] * self.problem.duration if lay.free_time else self.problem.duration
        t = np.linspace(0.0, T, N + 1)
        torque = np.array([s[lay.tau_slice] for s in nodes]) * b["u_scale"]
        torque_rate = np.array([s[lay.dtau_slice] for s in nodes]) * b["r_scale"]
        # the optimiser models' node states; ``x`` (the full model's) is filled in by the check
        xm = [np.array([s[xsl] for s in nodes]) * blk.x_scale for blk, xsl in zip(b["blocks"], lay.x_slices())]

        # constraint groups: rows ...
        viol_tol = 1e-6
        groups = np.array(b["groups"], dtype=object)
        viol = np.maximum(np.maximum(lbg - g, g - ubg), 0.0)
        # the continuity rows of the last interval connect to the goal: name them so
        last = np.zeros(groups.size, bool)
        last[(N - 1) * (b["n_rows"] + ns) + b["n_rows"]:] = True
        groups = np.where(last & (groups == "continuity"), "goal", groups)
        maxv: dict[str, float] = {}
        for name in np.unique(groups):
            maxv[str(name)] = float(viol[groups == name].max()) if np.any(groups == name) else 0.0
        # ... and simple bounds
        bviol = np.maximum(np.maximum(lbw - w, w - ubw), 0.0)
        tau_idx = np.concatenate([np.arange(k * nv + lay.tau_slice.start, k * nv + lay.tau_slice.stop)
                                  for k in range(N + 1)])
        maxv["torque_limit"] = max(float(bviol[tau_idx].max()), maxv.get("torque_limit", 0.0))
        if self.problem.torque_rate_limit is not None:
            r_idx = np.concatenate([np.arange(k * nv + lay.dtau_slice.start, k * nv + lay.dtau_slice.stop)
                                    for k in range(N + 1)])
            maxv["torque_rate_limit"] = float(bviol[r_idx].max())
        violated = sorted(k for k, v in maxv.items() if v > viol_tol)
        status = stats.get("return_status", "unknown")
        if not isinstance(status, str):        # fatrop returns a number: give CasADi's name for it too
            status = f"{stats.get('unified_return_status', 'unknown')} (return flag {status})"
        ok = bool(stats.get("success", False)) and not violated
        iters = int(stats.get("iter_count", 0) or 0)
        msg = stats.get("message") or (
            f"{solver}: {status} after {iters} iterations in {wall:.3g} s"
            + (f"; violated: {', '.join(violated)}" if violated else ""))
        return OCPSolution(
            success=ok, status=status, message=msg, optimizer_success=ok, optimizer_status=status, t=t, torque=torque,
            torque_rate=torque_rate, x=None, iterations=iters,
            wall_time=wall, build_time=self.build_time, solver=solver,
            objective=float(np.asarray(out["f"]).ravel()[0]), duration=float(T), violated=violated,
            max_violation=maxv, x_models=xm, w=w, lam_g=np.asarray(out["lam_g"]).ravel(),
            lam_x=np.asarray(out["lam_x"]).ravel(), layout_key=key, method=self.method, models=list(self.models))
