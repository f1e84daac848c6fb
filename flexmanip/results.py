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
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # pandas is optional (the "pandas" extra)
    import pandas

from .params import ManipulatorParams

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["SimulationResult"]

_FORMAT = "flexmanip.SimulationResult/1"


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
        The model (not saved; rebuilt from ``params`` when needed).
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

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float).reshape(-1)
        n = self.t.size
        self.state_names = [str(s) for s in self.state_names]
        x = np.asarray(self.x, dtype=float)
        u = np.asarray(self.u, dtype=float)
        self.x = x.reshape(n, -1) if n else x.reshape(0, len(self.state_names))
        self.u = u.reshape(n, -1) if n else u.reshape(0, u.shape[-1] if u.ndim == 2 else 0)
        if self.x.shape[1] != len(self.state_names):
            raise ValueError(f"x has {self.x.shape[1]} columns but {len(self.state_names)} state_names")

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
        """The model of this result (rebuilt from ``params`` if needed)."""
        if self.model is None:
            if self.params is None:
                raise ValueError("this result has neither a model nor params; derived quantities need one")
            from .model import FlexibleManipulator

            self.model = FlexibleManipulator(self.params)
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
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
            raise TypeError(f"k must be an integer sample index, got {k!r}")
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
        from ._optional import require_pandas

        pd = require_pandas("SimulationResult.to_pandas()")
        if not isinstance(derived, bool):
            raise TypeError(f"derived must be True or False, got {derived!r}")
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
    # files
    # ------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write to ``.npz`` (everything, exact) or ``.csv`` (time, states, torques).

        Parameters
        ----------
        path : str or Path
            File name ending in ``.npz`` or ``.csv``.

        Returns
        -------
        Path
        """
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix == ".npz":
            header = {
                "format": _FORMAT,
                "state_names": self.state_names,
                "success": bool(self.success),
                "status": self.status,
                "message": self.message,
                "stats": _jsonable(self.stats),
                "metadata": _jsonable(self.metadata),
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
                fh.write(",".join(names) + "\n")
                for row in data:
                    fh.write(",".join(repr(float(v)) for v in row) + "\n")
        else:
            raise ValueError(f"path must end in .npz or .csv, got {str(path)!r}")
        return path

    @classmethod
    def load(cls, path: str | Path) -> "SimulationResult":
        """Read a result written by :meth:`save` (``.npz`` exact; ``.csv`` states and torques only)."""
        path = Path(path)
        suffix = path.suffix.lower()
        if suffix == ".npz":
            not_ours = f"{path} is not a flexmanip SimulationResult file (written by SimulationResult.save)"
            try:
                data = np.load(path, allow_pickle=False)
            except (ValueError, OSError) as exc:
                if isinstance(exc, FileNotFoundError):
                    raise
                raise ValueError(f"{not_ours}: {exc}") from None
            with data:
                try:
                    header = json.loads(str(data["header"]))
                except (KeyError, ValueError):
                    raise ValueError(not_ours) from None
                if not isinstance(header, dict) or header.get("format") != _FORMAT:
                    raise ValueError(not_ours)
                toml = str(data["params"])
                params = ManipulatorParams.from_dict(tomllib.loads(toml)) if toml else None
                return cls(t=data["t"], x=data["x"], u=data["u"], state_names=header["state_names"],
                           params=params, success=header["success"], status=header["status"],
                           message=header["message"], stats=header["stats"], metadata=header["metadata"])
        if suffix == ".csv":
            with open(path) as fh:
                lines = [ln for ln in fh.read().splitlines() if ln and not ln.startswith("#")]
            try:
                names = lines[0].split(",")
                data = np.array([[float(v) for v in ln.split(",")] for ln in lines[1:]]).reshape(-1, len(names))
            except (IndexError, ValueError):
                raise ValueError(f"{path} is not a CSV written by SimulationResult.save (a header row "
                                 "'t,<state names>,tau1,...' and rows of numbers)") from None
            if names[0] != "t":
                raise ValueError(f"{path}: the first column must be 't', got {names[0]!r}")
            tau = [i for i, n in enumerate(names) if n.startswith("tau") and n[3:].isdigit()]
            states = [i for i in range(1, len(names)) if i not in tau]
            return cls(t=data[:, 0], x=data[:, states], u=data[:, tau],
                       state_names=[names[i] for i in states], status="loaded", message=f"loaded from {path}")
        raise ValueError(f"path must end in .npz or .csv, got {str(path)!r}")

    def __eq__(self, other: object) -> bool:
        """Equal when every saved field is equal (arrays exactly, NaN equal to NaN)."""
        if not isinstance(other, SimulationResult):
            return NotImplemented
        return (all(np.array_equal(getattr(self, k), getattr(other, k), equal_nan=True) for k in ("t", "x", "u"))
                and self.state_names == other.state_names and self.params == other.params
                and (self.success, self.status, self.message) == (other.success, other.status, other.message)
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
