"""The result of a simulation: time series, status, derived quantities, files.

:class:`SimulationResult` holds the sampled states and torques and the status
of the run.  Derived quantities (tip deflections, hub angles, end-effector
path, energy) are computed on demand from the model's CasADi functions: the
result keeps a reference to the model that produced it (``model``, not
saved), and a result loaded from a file rebuilds the model from the stored
parameters on first use.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

if TYPE_CHECKING:  # pandas is optional (the "pandas" extra)
    import pandas

from . import _validate as _v
from .params import ManipulatorParams
from .reduction import ReductionRecipe
from .result_files import FORMAT, MODEL_COMMENT, MODEL_KINDS
from .validity import assess as assess_validity

__all__ = ["SimulationResult"]

_PANELS = ("torque", "angle", "tip_deflection")

@dataclass(eq=False)
class SimulationResult:
    """Sampled trajectory of the arm.

    Attributes
    ----------
    t : numpy.ndarray (n,)
        Output times [s]. On failure only the times reached.
    x : numpy.ndarray (n, nx)
        States at ``t`` (columns in ``state_names`` order).
    u : numpy.ndarray (n, nu)
        Joint torques at ``t`` [N m] (for a piecewise-constant input, the
        value held from ``t[k]`` on).
    state_names : list of str
        Names of the columns of ``x``.
    params : ManipulatorParams or None
        Parameters of the model.
    success : bool
        True when the whole requested grid was integrated.
    status : str
        ``"success"``, ``"step_failure"`` (the integrator gave up: step-size
        collapse, too many steps, Newton failure), ``"nan_input"`` (non-finite
        torque or motion), ``"blow_up"`` (a state left the allowed bound).
    message : str
        Human-readable explanation, with the time of the failure.
    stats : dict
        Integrator statistics (steps, function evaluations, wall time, ...).
    metadata : dict
        Free-form JSON-serialisable information (integrator, tolerances, ...).
    model : FlexibleManipulator or None
        The model (not saved; rebuilt from ``params``, ``model_kind`` and
        ``reduction`` when needed).
    model_kind : {"full", "reduced"}
        Which kind of model made the result (saved).  Default: that of
        ``model``, else ``"full"`` (also for files saved before it was
        recorded).
    reduction : ReductionRecipe or None
        For a result of a reduced model, how :func:`flexmanip.reduce_model`
        rebuilds it from the full arm of ``params`` (saved; default: that of
        ``model``).
    validity : flexmanip.validity.Validity or None
        Whether the run stays in the model's validity range
        (``validity.within_validity``, ``validity.max_tip_slope``); a run that
        leaves it warns with :class:`flexmanip.validity.ValidityWarning`.
        None without ``params``.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    state_names: list[str]
    params: ManipulatorParams | None = None
    success: bool = True
    status: str = "success"
    message: str = ""
    stats: dict[str, Any] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)
    model: Any = field(default=None, repr=False, compare=False)
    model_kind: "str | None" = None
    reduction: "ReductionRecipe | None" = None
    validity: Any = field(default=None, init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # the checks of every constructed (and every loaded) result: shapes, strictly increasing finite
        # t, and no "success" with non-finite samples
        if isinstance(self.state_names, str) or not all(isinstance(s, str) for s in self.state_names):
            raise TypeError(f"state_names must be a list of strings, got {_v.describe(self.state_names)}")
        self.state_names = list(self.state_names)
        if len(set(self.state_names)) != len(self.state_names):
            raise ValueError(f"state_names must be unique, got {self.state_names}")
        self.t = _v.real_array("t", self.t, (None,), shape_text="(n,)")
        if self.t.size > 1 and not np.all(np.diff(self.t) > 0):
            raise ValueError("t must be strictly increasing")
        n, nx = self.t.size, len(self.state_names)
        self.x = _v.real_array("x", self.x, (n, nx), finite=False, allow_nan=True,
                               shape_text=f"(len(t), len(state_names)) = ({n}, {nx})")
        self.u = _v.real_array("u", self.u, (n, None), finite=False, allow_nan=True,
                               shape_text=f"(len(t), nu) = ({n}, nu)")
        self.success = _v.boolean("success", self.success)
        _v.instance("status", self.status, str)
        _v.instance("message", self.message, str)
        self.stats = dict(_v.instance("stats", self.stats, dict))
        self.metadata = dict(_v.instance("metadata", self.metadata, dict))
        if self.params is not None:
            _v.instance("params", self.params, ManipulatorParams, what="a ManipulatorParams or None")
        self._check_model_kind()
        if self.success and not (np.isfinite(self.x).all() and np.isfinite(self.u).all()):
            raise ValueError("success=True but x or u holds non-finite values; a run that produced NaN/Inf "
                             "is not a success (pass success=False and a status)")
        self.validity = assess_validity(self)

    def _check_model_kind(self) -> None:
        """Fill ``model_kind``/``reduction`` from ``model`` and check that they agree."""
        if self.model is not None:
            kind = "reduced" if self.model.is_reduced else "full"
            if self.model_kind is None:
                self.model_kind = kind
            if self.reduction is None:
                self.reduction = self.model.reduction
        if self.model_kind is None:
            self.model_kind = "full"
        self.model_kind = _v.choice("model_kind", self.model_kind, MODEL_KINDS)
        if self.reduction is not None:
            _v.instance("reduction", self.reduction, ReductionRecipe, what="a flexmanip.ReductionRecipe or None")
            if self.model_kind != "reduced":
                raise ValueError("reduction is a recipe of a reduced model, but model_kind is 'full'")
        if self.model is not None and (self.model_kind, self.reduction) != (kind, self.model.reduction):
            raise ValueError(f"model_kind={self.model_kind!r} and reduction={self.reduction!r} disagree with "
                             f"the model (a {kind} model, reduction={self.model.reduction!r})")

    # ------------------------------------------------------------------
    # columns
    # ------------------------------------------------------------------
    @property
    def nq(self) -> int:
        return self.x.shape[1] // 2

    @property
    def q(self) -> np.ndarray:
        """Generalised coordinates, shape (n, nq)."""
        return self.x[:, : self.nq]

    @property
    def qdot(self) -> np.ndarray:
        """Generalised velocities, shape (n, nq)."""
        return self.x[:, self.nq:]

    def __getitem__(self, name: str) -> np.ndarray:
        """Column of a state (``"theta1"``, ``"w1_2_dot"``, ...), ``"t"``, or torque ``"tau1"``."""
        if not isinstance(name, str):
            raise TypeError(f"a result column is named by a string ('t', a state name or 'tau1'...), "
                            f"got {name!r}; use res.x[:, i] for positional access")
        if name == "t":
            return self.t
        if name in self.state_names:
            return self.x[:, self.state_names.index(name)]
        if name.startswith("tau") and name[3:].isdigit() and 1 <= int(name[3:]) <= self.u.shape[1]:
            return self.u[:, int(name[3:]) - 1]
        raise KeyError(f"unknown column {name!r}; known: t, {', '.join(self.state_names)}, "
                       f"tau1..tau{self.u.shape[1]}")

    def __len__(self) -> int:
        return self.t.size

    # ------------------------------------------------------------------
    # derived quantities (need the model)
    # ------------------------------------------------------------------
    def get_model(self) -> Any:
        """The model of this result (rebuilt from ``params`` if needed).

        A result of a reduced model rebuilds the full arm from ``params`` and
        reduces it with the stored ``reduction`` recipe.

        Returns
        -------
        FlexibleManipulator
            ``model`` (a :class:`~flexmanip.ReducedManipulator` for
            ``model_kind="reduced"``).

        Raises
        ------
        ValueError
            Without a model and params, for a reduced result without its
            recipe (a reduction of a hand-written basis), or when the
            rebuilt model has other states than the result.
        """
        if self.model is None:
            if self.params is None:
                raise ValueError("this result has neither a model nor params; derived quantities need one")
            if self.model_kind == "reduced" and self.reduction is None:
                raise ValueError("this result was made by a reduced model without a ReductionRecipe (a "
                                 "hand-written basis): it cannot be rebuilt; set res.model to that model")
            from .model import FlexibleManipulator

            model = FlexibleManipulator(self.params)
            if self.reduction is not None:
                model = self.reduction.apply(model)
            if list(model.state_names) != self.state_names:
                raise ValueError(f"the model rebuilt from this result's params has the states "
                                 f"{list(model.state_names)[:4]}... ({model.nx}), the result "
                                 f"{self.state_names[:4]}... ({len(self.state_names)}): it was made by another "
                                 "model; set res.model to that model")
            self.model = model
        return self.model

    def _map(self, fname: str) -> np.ndarray:
        f = getattr(self.get_model(), fname)
        if self.t.size == 0:
            return np.zeros((0, f.size1_out(0) * f.size2_out(0)))
        out = np.asarray(f.map(self.t.size)(self.x.T))
        return out.T if f.size2_out(0) == 1 else out

    @property
    def tip_deflection(self) -> np.ndarray:
        """Tip deflection of each link in its hub frame [m], shape (n, N)."""
        return self._map("tip_deflection")

    @property
    def hub_angles(self) -> np.ndarray:
        """Absolute hub angles [rad], shape (n, N)."""
        return self._map("hub_angles")

    @property
    def end_effector(self) -> np.ndarray:
        """XY position of the last tip [m], shape (n, 2)."""
        return self._map("end_effector")

    @property
    def energy(self) -> np.ndarray:
        """Total energy T + V [J], shape (n,)."""
        return self._map("energy").reshape(-1)

    @property
    def kinetic_energy(self) -> np.ndarray:
        """Kinetic energy [J], shape (n,)."""
        return self._map("kinetic_energy").reshape(-1)

    @property
    def potential_energy(self) -> np.ndarray:
        """Potential energy [J], shape (n,)."""
        return self._map("potential_energy").reshape(-1)

    def centerline(self, k: int) -> np.ndarray:
        """Points along the deformed arm at sample ``k``, shape (2, K).

        Parameters
        ----------
        k : int
            Sample index, ``-len(res) <= k < len(res)``.
        """
        n = self.t.size
        k = _v.instance("k", k, (int, np.integer), what="an integer sample index")
        if not -n <= k < n:
            raise ValueError(f"k must be a sample index in {-n}..{n - 1} (the result has {n} samples), got {k}")
        return np.asarray(self.get_model().centerline(self.x[k]))

    # ------------------------------------------------------------------
    # tables
    # ------------------------------------------------------------------
    def to_pandas(self, derived: bool = True) -> "pandas.DataFrame":
        """The result as a pandas DataFrame, time as the index.

        Columns: every state (``state_names``: ``theta1``, ``psi1``, ...,
        ``theta1_dot``, ...), the torques ``tau1..tauN`` [N m] and, with
        ``derived``, the tip deflections ``tip_deflection_1..N`` [m], the
        end-effector position ``end_effector_x``, ``end_effector_y`` [m] and
        the energy ``energy`` [J] (these need the model; a loaded result
        rebuilds it from ``params``).  Needs pandas (the ``pandas`` extra).

        Parameters
        ----------
        derived : bool
            Add the derived columns (skipped when the result has neither a
            model nor parameters).

        Returns
        -------
        pandas.DataFrame
            One row per sample; index ``t`` [s].
        """
        derived = _v.boolean("derived", derived)
        from ._optional import require_pandas

        pd = require_pandas("SimulationResult.to_pandas()")
        data: dict[str, np.ndarray] = {name: self.x[:, k] for k, name in enumerate(self.state_names)}
        for j in range(self.u.shape[1]):
            data[f"tau{j + 1}"] = self.u[:, j]
        if derived and (self.model is not None or self.params is not None):
            tips = self.tip_deflection
            for j in range(tips.shape[1]):
                data[f"tip_deflection_{j + 1}"] = tips[:, j]
            ee = self.end_effector
            data["end_effector_x"], data["end_effector_y"] = ee[:, 0], ee[:, 1]
            data["energy"] = self.energy
        return pd.DataFrame(data, index=pd.Index(self.t, name="t"))

    # ------------------------------------------------------------------
    # figure
    # ------------------------------------------------------------------
    def plot(self, quantities: "Sequence[str]" = ("torque", "angle", "tip_deflection"), *, ax: Any = None,
             fig: Any = None) -> Any:
        """Time series of the run, one panel per quantity, sharing the time axis.

        Parameters
        ----------
        quantities : sequence of {"torque", "angle", "tip_deflection"}
            The panels, top to bottom: the torques ``tau_i`` [N m], the
            shaft angles ``theta_i`` [deg] and the tip deflections [mm]
            (these need the model, or ``params`` to rebuild it).
        ax : matplotlib Axes or sequence of Axes, optional
            One Axes per panel to draw into.
        fig : matplotlib Figure, optional
            A figure to add the panels to (default: a new figure).

        Returns
        -------
        matplotlib.axes.Axes or numpy.ndarray of Axes
            The Axes drawn on, in panel order (one Axes for one panel).
        """
        from .plot_axes import panels, returned

        if isinstance(quantities, str):
            quantities = (quantities,)
        _v.instance("quantities", quantities, (list, tuple), what="a sequence of panel names")
        quantities = [_v.choice("quantities", q, _PANELS) for q in quantities]
        if not quantities:
            raise ValueError(f"quantities must name at least one of {', '.join(_PANELS)}")
        _, axes = panels(len(quantities), ax=ax, fig=fig)
        for a, q in zip(axes, quantities):
            if q == "torque":
                series, label, ylabel = self.u, r"$\tau_{%d}$", "torque [N m]"
            elif q == "angle":
                n = self.u.shape[1]
                series = np.degrees(np.column_stack([self[f"theta{j + 1}"] for j in range(n)])
                                    if n else np.zeros((self.t.size, 0)))
                label, ylabel = r"$\theta_{%d}$", "shaft angle [deg]"
            else:
                series, label, ylabel = 1e3 * self.tip_deflection, "link %d", "tip deflection [mm]"
            for j in range(series.shape[1]):
                a.plot(self.t, series[:, j], label=label % (j + 1))
            a.set_ylabel(ylabel)
            if series.shape[1]:
                a.legend(loc="best", fontsize="small")
            a.grid(True, alpha=0.3)
        axes[-1].set_xlabel("t [s]")
        return returned(axes)

    # ------------------------------------------------------------------
    # files
    # ------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write to ``.npz`` (everything, exact) or ``.csv`` (time, states, torques).

        Both record the kind of model (``model_kind``, ``reduction``): the
        ``.npz`` header always, the ``.csv`` in a comment line
        ``# flexmanip model: {...}`` after the status line, for a reduced
        model only (without the line a file loads as a full-model result).

        Parameters
        ----------
        path : str or Path
            File name ending in ``.npz`` or ``.csv``.

        Returns
        -------
        Path
        """
        path = Path(_v.path_like("path", path))
        suffix = path.suffix.lower()
        if suffix == ".npz":
            header = {
                "format": FORMAT,
                "state_names": self.state_names,
                "success": bool(self.success),
                "status": self.status,
                "message": self.message,
                "stats": _jsonable(self.stats),
                "metadata": _jsonable(self.metadata),
                "model": self._model_record(),
            }
            params_toml = self.params.to_toml() if self.params is not None else ""
            with open(path, "wb") as fh:
                np.savez(fh, t=self.t, x=self.x, u=self.u,
                         header=np.array(json.dumps(header)), params=np.array(params_toml))
        elif suffix == ".csv":
            names = ["t"] + self.state_names + [f"tau{j + 1}" for j in range(self.u.shape[1])]
            data = np.column_stack([self.t, self.x, self.u]) if self.t.size else np.zeros((0, len(names)))
            comment = f"# flexmanip simulation, status={self.status}: {self.message}".replace("\n", " ")
            with open(path, "w", newline="") as fh:
                fh.write(comment + "\n")
                if self.model_kind != "full":         # a full model's CSV keeps the layout it always had
                    fh.write(f"{MODEL_COMMENT}{json.dumps(self._model_record())}\n")
                fh.write(",".join(names) + "\n")
                for row in data:
                    fh.write(",".join(repr(float(v)) for v in row) + "\n")
        else:
            raise ValueError(f"path must end in .npz or .csv, got {str(path)!r}")
        return path

    @classmethod
    def load(cls, path: str | Path) -> "SimulationResult":
        """Read a result written by :meth:`save` (``.npz`` exact; ``.csv`` states and torques only).

        Parameters
        ----------
        path : str or os.PathLike
            File ending in ``.npz`` or ``.csv``.

        Returns
        -------
        SimulationResult
            Validated like a new result (shapes, strictly increasing ``t``,
            finite samples unless ``success`` is False).

        Raises
        ------
        flexmanip.ResultFileError
            (a ``ValueError``) for a malformed, truncated, foreign or
            inconsistent file; the message names the file and the defect.
        FileNotFoundError
            If there is no such file.
        """
        from .errors import ResultFileError
        from .result_files import read_csv, read_npz

        path = Path(_v.path_like("path", path))
        suffix = path.suffix.lower()
        if suffix not in (".npz", ".csv"):
            raise ValueError(f"path must end in .npz or .csv, got {str(path)!r}")
        fields = read_npz(path) if suffix == ".npz" else read_csv(path)
        try:
            return cls(**fields)
        except (TypeError, ValueError) as exc:
            raise ResultFileError(path, f"inconsistent contents: {exc}") from None

    def _model_record(self) -> dict[str, Any]:
        """``{"kind": ..., "reduction": recipe dict or None}``: what the files store of the model."""
        return {"kind": self.model_kind,
                "reduction": None if self.reduction is None else self.reduction.to_dict()}

    def __eq__(self, other: object) -> bool:
        """Equal when every saved field is equal (arrays exactly, NaN equal to NaN)."""
        if not isinstance(other, SimulationResult):
            return NotImplemented
        return (all(np.array_equal(getattr(self, k), getattr(other, k), equal_nan=True) for k in ("t", "x", "u"))
                and self.state_names == other.state_names and self.params == other.params
                and (self.success, self.status, self.message) == (other.success, other.status, other.message)
                and (self.model_kind, self.reduction) == (other.model_kind, other.reduction)
                and _jsonable(self.stats) == _jsonable(other.stats)
                and _jsonable(self.metadata) == _jsonable(other.metadata))

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return (f"SimulationResult(status={self.status!r}, n={self.t.size}, nx={self.x.shape[1]}, "
                f"nu={self.u.shape[1]}, t=[{self.t[0] if self.t.size else float('nan'):g}, "
                f"{self.t[-1] if self.t.size else float('nan'):g}], message={self.message!r})")

    def summary(self) -> str:
        """One-line description."""
        span = f"t = {self.t[0]:g}..{self.t[-1]:g} s" if self.t.size else "no samples"
        return f"SimulationResult({self.status}, {self.t.size} samples, {span}): {self.message}"


def _jsonable(obj: Any) -> Any:
    """Convert NumPy scalars/arrays inside dicts and lists to plain JSON types."""
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, (str, int, float, bool)) or obj is None:
        return obj
    return repr(obj)
