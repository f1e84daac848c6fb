"""The result of a rest-to-rest solve."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

import flexmanip as fm
from flexmanip import _validate as _v

__all__ = ["OCPSolution"]

_PANELS = ("torque", "angle", "tip_deflection")


@dataclass
class OCPSolution:
    """Torque profile found by :meth:`ocp.RestToRest.solve` (any method, any solver).

    Every field means the same whoever made the solution: states of the *full
    model* are ``x``; the states the method planned with (an optimiser model,
    the rigid arm) are ``x_models``.

    Attributes
    ----------
    success : bool
        The move works on the **full model**: it ends at rest at the goal
        within ``rest_tolerance`` (``residual <= rest_tolerance``), the
        optimiser converged and every limit holds.  (After :func:`ocp.refine`
        alone: refine's own test on the full model.)
    status : str
        Solver return status (e.g. ``"Solve_Succeeded"``,
        ``"Maximum_Iterations_Exceeded"``, ``"Infeasible_Problem_Detected"``).
    message : str
        One line for humans.
    t : numpy.ndarray (N+1,)
        Shooting-node times [s].
    torque : numpy.ndarray (N+1, nu)
        Joint torques at the nodes [N m].
    torque_rate : numpy.ndarray (N+1, nu) or None
        Their rates at the nodes [N m/s] when the torque is C1 (cubic
        Hermite between the nodes: :class:`ocp.Collocation`); None when it is
        linear between the nodes (:class:`ocp.SmoothTrajectory`,
        :func:`ocp.refine`).
    iterations : int
        Solver iterations.
    wall_time : float
        Seconds of :meth:`~ocp.RestToRest.solve`: every NLP solve, the
        full-model checks and corrections (building the NLP not included, see
        ``build_time``).
    build_time : float
        Seconds spent forming the NLP and its derivatives.
    solver : str
        ``"ipopt"`` or ``"fatrop"``.
    objective : float
        Final objective value.
    duration : float
        Move time [s] (the optimised one with ``free_time=True``).
    violated : list of str
        Names of the constraint groups violated at the returned iterate
        (``"dynamics"``, ``"continuity"``, ``"goal"``, ``"torque_limit"``,
        ``"torque_rate_limit"``, ``"tip_deflection"``); empty on success.
    max_violation : dict
        Largest violation per constraint group (scaled units).
    x_models : list of numpy.ndarray
        Node states of every model the method planned with, for its plan
        before any full-model correction: the optimiser model(s) of
        :class:`ocp.Collocation` (robust problems have several), the rigid arm
        ``[theta, theta_dot]`` of :class:`ocp.SmoothTrajectory`.
    w : numpy.ndarray
        Raw (scaled) NLP variables, for warm starts.
    lam_g, lam_x : numpy.ndarray
        Multipliers, for warm starts.
    layout_key : tuple
        Identifies the NLP layout the raw variables belong to; a warm start
        is only taken from a solution with the same key.
    refine_history : list of float
        After :func:`ocp.refine`: the largest terminal residual row on the
        full model(s) [m] (a modal tip amplitude or the reach times a shaft
        error), one per full-model simulation; empty otherwise.
    refine_time : float
        Seconds spent in :func:`ocp.refine` (included in ``wall_time``).
    optimizer_success : bool
        The optimiser converged on its own model and every constraint group
        holds there.
    optimizer_status : str
        The optimiser's return status (the same as ``status``).
    residual : float
        Bound on the full model's residual tip vibration and end-effector
        error after the move [m] (:mod:`ocp.verification`); NaN if not
        checked.
    rest_tolerance : float
        The tolerance ``success`` was judged with [m]; NaN if not checked.
    check : ocp.verification.FullModelCheck or None
        The full-model check of the returned move.
    corrections : int
        Corrected re-solves made on the full model's terminal error.
    residual_history : list of float
        ``residual`` after the first solve and after each correction [m].
    optimizer_time : float
        Seconds in the NLP solver(s) (included in ``wall_time``).
    x : numpy.ndarray (len(t), nx) or None
        States of the **full model** at the nodes ``t``, under ``torque``
        from rest at the start (the full-model check's simulation, or
        :func:`ocp.refine`'s); None when the move was not simulated on the
        full model.
    method : ocp.Collocation or ocp.SmoothTrajectory or None
        The method that made the solution, with the settings it resolved to
        (a Collocation's ``intervals`` filled in).
    models : list of FlexibleManipulator
        The models the method planned with (``x_models`` are their states):
        a Collocation's optimiser model(s), the rigid arm of a
        SmoothTrajectory.
    """

    success: bool
    status: str
    message: str
    t: np.ndarray
    torque: np.ndarray
    iterations: int
    wall_time: float
    build_time: float
    solver: str
    objective: float
    duration: float
    violated: list = field(default_factory=list)
    max_violation: dict = field(default_factory=dict)
    x_models: list = field(default_factory=list)
    w: np.ndarray | None = None
    lam_g: np.ndarray | None = None
    lam_x: np.ndarray | None = None
    layout_key: Any = None
    torque_rate: np.ndarray | None = None
    refine_history: list = field(default_factory=list)
    refine_time: float = 0.0
    optimizer_success: bool = False
    optimizer_status: str = ""
    residual: float = float("nan")
    rest_tolerance: float = float("nan")
    check: Any = field(default=None, repr=False)
    corrections: int = 0
    residual_history: list = field(default_factory=list)
    optimizer_time: float = 0.0
    x: "np.ndarray | None" = None
    method: Any = field(default=None, repr=False)
    models: list = field(default_factory=list, repr=False)

    @property
    def profile(self) -> "fm.PiecewiseCubic | fm.PiecewiseLinear":
        """The torque as a profile, held at its final value afterwards.

        :class:`flexmanip.PiecewiseCubic` (C1, through ``torque`` and
        ``torque_rate``) when the rates are known, else
        :class:`flexmanip.PiecewiseLinear`.
        """
        if self.torque_rate is not None:
            return fm.PiecewiseCubic(self.t, self.torque, self.torque_rate)
        return fm.PiecewiseLinear(self.t, self.torque)

    def save_csv(self, path: str) -> None:
        """Write ``t, tau1, ..., tauN`` and, for a C1 torque, ``dtau1, ..., dtauN`` (header line, SI units).

        With the rates the torque between the rows is the cubic Hermite
        interpolant of values and rates (:class:`flexmanip.PiecewiseCubic`);
        read linearly it is a different, much worse move (measured on the
        reference problem: 7.6e-4 m of residual instead of 5.2e-8 m).
        Without them it is linear between the rows.

        Parameters
        ----------
        path : str
            CSV file to write.
        """
        n = self.torque.shape[1]
        head = "t," + ",".join(f"tau{i + 1}" for i in range(n))
        cols = [self.t, self.torque]
        if self.torque_rate is not None:
            head += "," + ",".join(f"dtau{i + 1}" for i in range(n))
            cols.append(self.torque_rate)
        np.savetxt(path, np.column_stack(cols), delimiter=",", header=head, comments="")

    # ------------------------------------------------------------------
    # table and figure
    # ------------------------------------------------------------------
    def _full_model(self, model: Any) -> Any:
        """The full model of ``x``: ``model`` if given, else that of the full-model check (or None)."""
        if model is not None:
            return _v.instance("model", model, fm.FlexibleManipulator, what="the full flexmanip model")
        sim = getattr(self.check, "simulation", None)
        return sim.get_model() if sim is not None else None

    def to_pandas(self, model: Any = None) -> "Any":
        """The solution at its nodes as a pandas DataFrame, time ``t`` [s] as the index.

        Columns: the torques ``tau1..tauN`` [N m], their rates
        ``dtau1..dtauN`` [N m/s] for a C1 torque, and, when the move was
        simulated on the full model (``x``) and that model is known, every
        full-model state (``state_names``) and the tip deflections
        ``tip_deflection_1..N`` [m].  Needs pandas.

        Parameters
        ----------
        model : flexmanip.FlexibleManipulator, optional
            The full model of ``x`` (default: the full-model check's; give it
            for a solution of :func:`ocp.refine`, which has no check).

        Returns
        -------
        pandas.DataFrame
            One row per node.
        """
        from flexmanip._optional import require_pandas

        pd = require_pandas("OCPSolution.to_pandas()")
        model = self._full_model(model)
        n = self.torque.shape[1]
        data: dict[str, np.ndarray] = {f"tau{i + 1}": self.torque[:, i] for i in range(n)}
        if self.torque_rate is not None:
            data.update({f"dtau{i + 1}": self.torque_rate[:, i] for i in range(n)})
        if self.x is not None and model is not None:
            x = np.asarray(self.x, dtype=float)
            data.update({name: x[:, k] for k, name in enumerate(model.state_names)})
            tips = self._tips(model)
            data.update({f"tip_deflection_{i + 1}": tips[:, i] for i in range(tips.shape[1])})
        return pd.DataFrame(data, index=pd.Index(np.asarray(self.t, dtype=float), name="t"))

    def _tips(self, model: Any) -> np.ndarray:
        """Tip deflections of the full model at the nodes [m], shape (len(t), N)."""
        x = np.asarray(self.x, dtype=float)
        return np.asarray(model.tip_deflection.map(x.shape[0])(x.T)).T

    def plot(self, quantities: "Sequence[str]" = ("torque", "angle", "tip_deflection"), *,
             torque_limit: Any = None, model: Any = None, ax: Any = None, fig: Any = None) -> Any:
        """The move, one panel per quantity, sharing the time axis.

        The torque is drawn as the profile the arm receives (the cubic
        Hermite interpolant for a C1 torque) with the nodes marked, and the
        limits ``+-torque_limit`` dashed; angles and tip deflections are
        the **full model's** at the nodes (they need ``x``: a solution whose
        move was checked on the full model).

        Parameters
        ----------
        quantities : sequence of {"torque", "angle", "tip_deflection"}
            The panels, top to bottom: torques [N m], shaft angles ``theta_i``
            [deg], tip deflections [mm].
        torque_limit : float or array_like (N,), optional
            The problem's ``|tau_i|`` limits [N m], drawn dashed (``inf``: none).
        model : flexmanip.FlexibleManipulator, optional
            The full model of ``x`` (default: the full-model check's).
        ax : matplotlib Axes or sequence of Axes, optional
            One Axes per panel to draw into.
        fig : matplotlib Figure, optional
            A figure to add the panels to (default: a new figure).

        Returns
        -------
        matplotlib.axes.Axes or numpy.ndarray of Axes
            The Axes drawn on, in panel order (one Axes for one panel).
        """
        from flexmanip.plot_axes import panels, returned

        n = self.torque.shape[1]
        if isinstance(quantities, str):
            quantities = (quantities,)
        _v.instance("quantities", quantities, (list, tuple), what="a sequence of panel names")
        quantities = [_v.choice("quantities", q, _PANELS) for q in quantities]
        if not quantities:
            raise ValueError(f"quantities must name at least one of {', '.join(_PANELS)}")
        limits = None
        if torque_limit is not None:
            limits = _v.real_array("torque_limit", torque_limit, (n,), finite=False, low=0.0, low_inclusive=False,
                                   broadcast_scalar=True, shape_text=f"a number or ({n},)")
        model = self._full_model(model)
        if any(q != "torque" for q in quantities) and (self.x is None or model is None):
            raise ValueError("the angle and tip_deflection panels need the full model's states: this solution "
                             "has no x, or no full-model check to take the model from (pass model=)")
        _, axes = panels(len(quantities), ax=ax, fig=fig)
        colors = [f"C{i}" for i in range(n)]
        for a, q in zip(axes, quantities):
            if q == "torque":
                tt = np.linspace(self.t[0], self.t[-1], max(10 * self.t.size, 200))
                tau = np.asarray(self.profile.sample(tt))
                for i in range(n):
                    a.plot(tt, tau[:, i], color=colors[i], label=f"$\\tau_{{{i + 1}}}$")
                    a.plot(self.t, self.torque[:, i], ".", color=colors[i], ms=3)
                    if limits is not None and np.isfinite(limits[i]):
                        for sign in (1, -1):
                            a.axhline(sign * limits[i], color=colors[i], ls="--", lw=0.8,
                                      label=f"$|\\tau_{{{i + 1}}}|$ limit" if sign > 0 else None)
                a.set_ylabel("torque [N m]")
            elif q == "angle":
                idx = [list(model.state_names).index(f"theta{i + 1}") for i in range(n)]
                for i, k in enumerate(idx):
                    a.plot(self.t, np.degrees(np.asarray(self.x)[:, k]), ".-", color=colors[i],
                           label=f"$\\theta_{{{i + 1}}}$")
                a.set_ylabel("shaft angle [deg]")
            else:
                tips = 1e3 * self._tips(model)
                for i in range(tips.shape[1]):
                    a.plot(self.t, tips[:, i], ".-", color=colors[i], label=f"link {i + 1}")
                a.set_ylabel("tip deflection [mm]")
            a.grid(True, alpha=0.3)
            a.legend(loc="best", fontsize="small")
        axes[-1].set_xlabel("t [s]")
        return returned(axes)

    def __repr__(self) -> str:
        return (f"OCPSolution(success={self.success}, residual={self.residual:.3g} m, status={self.status!r}, "
                f"iterations={self.iterations}, wall_time={self.wall_time:.3g} s, nodes={self.t.size}, "
                f"violated={self.violated})")
