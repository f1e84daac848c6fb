"""Parameter sweeps: many simulations over a grid or a sample of parameters.

:func:`sweep` builds one arm per parameter set (a key is a dotted path into
:class:`ManipulatorParams`: ``"payload.mass"``, ``"links.EI"`` for every link,
``"joints[1].damping"`` for one; any other key is a free variable handed to
``torque`` / ``evaluate``), simulates each, and collects one row per case in a
:class:`SweepTable` (``to_pandas``, ``to_csv``).  The cases run in this
process, on a local process pool, or on a Dask cluster (``client=``); what is
handed to workers must be picklable.  A case that raises is recorded with its
message and the sweep goes on.  Compilation is off by default, since every
parameter set is a new model that would be compiled anew.

>>> import numpy as np, flexmanip as fm
>>> base = fm.ManipulatorParams.paper(payload=True)
>>> table = fm.sweep(base, grid={"payload.mass": [0.0, 0.5]}, torque=fm.Sine([2.0, 1.0], 2.0),
...                  t=np.linspace(0, 0.5, 101), n_workers=1)   # doctest: +SKIP
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import math
import os
import re
import sys
import time
import traceback
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import TYPE_CHECKING, Any, Callable, Iterable, Mapping, Sequence

import numpy as np

if TYPE_CHECKING:  # pandas is optional (the "pandas" extra)
    import pandas

from . import _validate as _v
from .params import ManipulatorParams

__all__ = ["Case", "SweepTable", "sweep", "apply_changes"]

_TOP = {f.name for f in dataclasses.fields(ManipulatorParams)}
_PATH = re.compile(r"^(links|joints)(?:\[(\d+)\])?\.(\w+)$")


# ----------------------------------------------------------------------------
# parameters
# ----------------------------------------------------------------------------
def _is_param_key(key: str) -> bool:
    return key in _TOP or key.startswith("payload.") or bool(_PATH.match(key))


def apply_changes(base: ManipulatorParams, changes: Mapping[str, Any]) -> ManipulatorParams:
    """Copy of ``base`` with dotted-path changes applied (free variables ignored).

    Parameters
    ----------
    base : ManipulatorParams
        The arm.
    changes : mapping of str to value
        Parameter paths (``"gravity"``, ``"payload.mass"``, ``"links[0].EI"``,
        ``"joints.stiffness"``) and their values; other keys are ignored.

    Returns
    -------
    ManipulatorParams

    Raises
    ------
    ValueError
        For an unknown field or a link/joint index out of range.
    """
    _v.instance("base", base, ManipulatorParams)
    if not isinstance(changes, Mapping):
        raise TypeError(f"changes must be a dict of parameter path -> value, got {_v.describe(changes)}")
    p = base
    for key, value in changes.items():
        if not isinstance(key, str):
            raise TypeError(f"changes: keys must be parameter paths (str), got {_v.describe(key)}")
        if not _is_param_key(key):
            continue
        try:
            if key in _TOP:
                if key in ("links", "joints", "payload"):
                    raise ValueError(f"sweep key {key!r}: give a field, e.g. '{key}.{'mass' if key == 'payload' else 'EI'}'")
                p = dataclasses.replace(p, **{key: value})
            elif key.startswith("payload."):
                p = dataclasses.replace(p, payload=dataclasses.replace(p.payload, **{key[8:]: value}))
            else:
                group, idx, name = _PATH.match(key).groups()
                items = list(getattr(p, group))
                which = range(len(items)) if idx is None else [int(idx)]
                for i in which:
                    if i >= len(items):
                        raise ValueError(f"sweep key {key!r}: index {i} out of range (the arm has "
                                         f"{len(items)} {group}; indices 0..{len(items) - 1})")
                    items[i] = dataclasses.replace(items[i], **{name: value})
                p = dataclasses.replace(p, **{group: tuple(items)})
        except TypeError as exc:          # dataclasses.replace with an unknown field, or a value of the wrong kind
            if "unexpected keyword" in str(exc):
                raise ValueError(f"sweep key {key!r}: unknown parameter ({exc})") from None
            raise TypeError(f"sweep key {key!r}: {exc}") from None
        except ValueError as exc:         # a value out of range: say which key set it
            if str(exc).startswith("sweep key"):
                raise
            raise ValueError(f"sweep key {key!r}: {exc}") from None
    return p


@dataclasses.dataclass
class Case:
    """One case of a sweep, handed to ``torque(case)`` and ``evaluate(case)``.

    Attributes
    ----------
    index : int
        Position in the sweep.
    values : dict
        The swept values of this case (parameter paths and free variables).
    params : ManipulatorParams
        The arm of this case.
    compile : bool or str
        ``compile`` switch for :attr:`model`.
    """

    index: int
    values: dict
    params: ManipulatorParams
    compile: "bool | str" = False
    _model: Any = dataclasses.field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        self.index = _v.integer("index", self.index, low=0)
        self.values = dict(_v.instance("values", self.values, dict))
        _v.instance("params", self.params, ManipulatorParams)
        if not (isinstance(self.compile, (bool, np.bool_)) or self.compile == "auto"):
            raise ValueError(f"compile must be True, False or 'auto', got {_v.describe(self.compile)}")

    def __getitem__(self, key: str) -> Any:
        return self.values[key]

    def get(self, key: str, default: Any = None) -> Any:
        """The swept value ``key`` of this case, or ``default`` if it is not swept.

        Parameters
        ----------
        key : str
            A swept key.
        default : object, optional
            Returned when ``key`` is not swept.

        Returns
        -------
        object
        """
        return self.values.get(key, default)

    @property
    def model(self):
        """The :class:`FlexibleManipulator` of this case (built on first access)."""
        if self._model is None:
            from .model import FlexibleManipulator
            self._model = FlexibleManipulator(self.params, compile=self.compile)
        return self._model


# ----------------------------------------------------------------------------
# results
# ----------------------------------------------------------------------------
class SweepTable:
    """Results of a sweep: one row per case.

    Columns: ``case``, the swept keys, ``status`` (``"ok"`` or ``"error"``),
    ``message``, ``wall_time`` [s], then the metrics.  ``table[column]`` is
    a numpy array (NaN where a case has no value); ``table.rows`` the list of
    dicts; :meth:`to_csv`, :meth:`to_pandas` (if pandas is installed).

    Parameters
    ----------
    rows : list of dict
        One dict per case (``case``, ``status``, ``message``, ``wall_time``, metrics).
    keys : sequence of str
        The swept keys, listed first after ``case``.
    """

    def __init__(self, rows: list[dict], keys: Sequence[str]) -> None:
        if not isinstance(rows, (list, tuple)) or not all(isinstance(r, Mapping) and "case" in r for r in rows):
            raise TypeError(f"rows must be a list of dicts, each with a 'case' entry, got {_v.describe(rows)}")
        if not isinstance(keys, (list, tuple)) or not all(isinstance(k, str) for k in keys):
            raise TypeError(f"keys must be a sequence of str, got {_v.describe(keys)}")
        reserved = [k for k in keys if k == "case" or k in _TABLE_COLUMNS]
        if reserved or len(set(keys)) != len(keys):
            raise ValueError(f"keys must be distinct and other than the table's own columns (case, "
                             f"{', '.join(_TABLE_COLUMNS)}), got {list(keys)}")
        self.rows = sorted(rows, key=lambda r: r["case"])
        self.keys = list(keys)
        cols = ["case", *keys, "status", "message", "wall_time"]
        for r in self.rows:
            cols += [c for c in r if c not in cols]
        self.columns = cols

    def __len__(self) -> int:
        return len(self.rows)

    def __iter__(self):
        return iter(self.rows)

    def __getitem__(self, column: str) -> np.ndarray:
        _v.instance("column", column, str, what="a column name (str)")
        if column not in self.columns:
            raise KeyError(f"no column {column!r}; columns: {self.columns}")
        vals = [r.get(column) for r in self.rows]
        if all(isinstance(v, (int, float, np.number, bool)) or v is None for v in vals):
            return np.array([np.nan if v is None else v for v in vals], dtype=float)
        return np.array(vals, dtype=object)

    @property
    def failed(self) -> list[dict]:
        """Rows of the cases that raised."""
        return [r for r in self.rows if r["status"] != "ok"]

    def to_csv(self, path: "str | os.PathLike") -> Path:
        """Write the table as CSV to ``path`` (one header row); returns the path.

        Parameters
        ----------
        path : str or os.PathLike
            The CSV file.

        Returns
        -------
        pathlib.Path
        """
        path = Path(_v.path_like("path", path))
        with path.open("w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=self.columns, restval="")
            w.writeheader()
            for r in self.rows:
                w.writerow({k: ("" if v is None else v) for k, v in r.items()})
        return path

    def to_pandas(self) -> "pandas.DataFrame":
        """The table as a pandas DataFrame: one row per case, indexed by ``case``.

        The columns are the swept parameters (in the order of the grid),
        ``status``, ``message``, ``wall_time`` and every metric (the default
        metrics: ``success``, ``max_tip_deflection_1``, ..., ``theta1_final``,
        ...).  Needs pandas (the ``pandas`` extra).

        Returns
        -------
        pandas.DataFrame
        """
        from ._optional import require_pandas

        pd = require_pandas("SweepTable.to_pandas()")
        df = pd.DataFrame(self.rows, columns=self.columns)
        return df.set_index("case")

    def plot(self, y: "str | Sequence[str] | None" = None, x: str | None = None, *, ax: Any = None,
             fig: Any = None) -> Any:
        """Metrics against a swept parameter, one panel per metric.

        With two or more swept keys, the cases are grouped by the values of
        the other keys: one line per group, labelled with those values.
        Cases without a value (failed ones) are left out.

        Parameters
        ----------
        y : str or sequence of str, optional
            Numeric metric column(s) (default: every ``max_tip_deflection_*``
            column, else the first numeric metric).
        x : str, optional
            The swept key on the horizontal axis (default: the first one).
        ax : matplotlib Axes or sequence of Axes, optional
            One Axes per metric to draw into.
        fig : matplotlib Figure, optional
            A figure to add the panels to (default: a new figure).

        Returns
        -------
        matplotlib.axes.Axes or numpy.ndarray of Axes
            The Axes drawn on, one per metric.
        """
        from .plot_axes import panels, returned

        if not self.keys:
            raise ValueError("this table has no swept keys to plot against")
        x = self.keys[0] if x is None else _v.choice("x", x, self.keys)
        metrics = [c for c in self.columns if c not in ("case", "status", "message", "wall_time", *self.keys)
                   and self[c].dtype != object]
        if y is None:
            y = [c for c in metrics if c.startswith("max_tip_deflection")] or metrics[:1]
            if not y:
                raise ValueError("this table has no numeric metric to plot")
        elif isinstance(y, str):
            y = [y]
        _v.instance("y", y, (list, tuple), what="a metric name or a sequence of them")
        y = [_v.choice("y", c, metrics) for c in y]
        xs = self[x]
        if xs.dtype == object:
            raise ValueError(f"x={x!r} is not numeric; choose a numeric swept key of {self.keys}")
        others = [k for k in self.keys if k != x]
        groups: dict[tuple, list[int]] = {}
        for i, r in enumerate(self.rows):
            groups.setdefault(tuple(r.get(k) for k in others), []).append(i)
        _, axes = panels(len(y), ax=ax, fig=fig)
        for a, col in zip(axes, y):
            vals = self[col]
            for key, idx in groups.items():
                idx = [i for i in sorted(idx, key=lambda i: xs[i]) if np.isfinite(vals[i])]
                label = ", ".join(f"{k} = {v:g}" if isinstance(v, (int, float)) else f"{k} = {v}"
                                  for k, v in zip(others, key)) or None
                a.plot(xs[idx], vals[idx], "o-", label=label)
            a.set_ylabel(col)
            a.grid(True, alpha=0.3)
            if others:
                a.legend(loc="best", fontsize="small")
        axes[-1].set_xlabel(x)
        return returned(axes)

    def __repr__(self) -> str:
        return f"SweepTable({len(self)} cases, {len(self.failed)} failed, columns={self.columns})"


# ----------------------------------------------------------------------------
# the work of one case (top level: picklable for process pools and Dask)
# ----------------------------------------------------------------------------
def default_metrics(case: Case, t: np.ndarray, torque: Any, x0: Any, simulate_kwargs: dict) -> dict:
    """Simulate the case and summarise: success, steps, tip deflections, final angles."""
    from .simulate import equilibrium_state, simulate
    model = case.model
    if isinstance(x0, str):
        if x0 == "equilibrium":
            x0v = equilibrium_state(model)
        elif x0 == "rest":
            x0v = model.rest_state()
        else:
            raise ValueError(f"x0 must be 'rest', 'equilibrium', an array or a callable, got {x0!r}")
    elif callable(x0):
        x0v = x0(case)
    else:
        x0v = x0
    res = simulate(model, t, torque, x0=x0v, **simulate_kwargs)
    out: dict[str, Any] = {"success": bool(res.success), "sim_status": res.status,
                           "t_end": float(res.t[-1]), "nsteps": int(res.stats.get("nsteps", -1))}
    tip = np.asarray(res.tip_deflection)
    for i in range(tip.shape[1]):
        out[f"max_tip_deflection_{i + 1}"] = float(np.max(np.abs(tip[:, i])))
        out[f"rms_tip_deflection_{i + 1}"] = float(np.sqrt(np.mean(tip[:, i] ** 2)))
    for i, k in enumerate(model.theta_indices):
        out[f"theta{i + 1}_final"] = float(res.x[-1, k])
    if not res.success:
        out["sim_message"] = res.message
    return out


#: the columns every table has besides ``case`` and the swept keys
_TABLE_COLUMNS = ("status", "message", "wall_time", "traceback")


class _MetricNameError(ValueError):
    """A metric named like a column of the table: the user's evaluate is wrong for every case."""


def _run_case(index: int, values: dict, base: ManipulatorParams, evaluate: Callable | None,
              torque: Any, t: np.ndarray, x0: Any, simulate_kwargs: dict, compile: "bool | str") -> dict:
    row: dict[str, Any] = {"case": index, **values}
    start = time.perf_counter()
    try:
        case = Case(index, dict(values), apply_changes(base, values), compile)
        if evaluate is not None:
            metrics = evaluate(case)
            if not isinstance(metrics, Mapping):
                raise TypeError(f"evaluate must return a dict of metrics, got {type(metrics).__name__}")
        else:
            tq = torque(case) if callable(torque) and not hasattr(torque, "casadi_expr") else torque
            metrics = default_metrics(case, t, tq, x0, simulate_kwargs)
        clash = sorted(str(k) for k in metrics if k in row or k in _TABLE_COLUMNS or not isinstance(k, str))
        if clash:
            raise _MetricNameError(f"evaluate: metric names must be strings other than the table's columns "
                                   f"(case, the swept keys {list(values)}, {', '.join(_TABLE_COLUMNS)}), "
                                   f"got {clash}")
        row.update(status="ok", message="")
        row.update({k: (v.item() if isinstance(v, np.generic) else v) for k, v in metrics.items()})
    except _MetricNameError:
        raise
    except Exception as exc:  # noqa: BLE001 - a failing case is recorded, the sweep goes on
        row.update(status="error", message=f"{type(exc).__name__}: {exc}")
        row["traceback"] = traceback.format_exc(limit=5)
    row["wall_time"] = time.perf_counter() - start
    return row


# ----------------------------------------------------------------------------
# progress
# ----------------------------------------------------------------------------
class _Progress:
    def __init__(self, total: int, enabled: bool) -> None:
        self.total, self.n, self.failed = total, 0, 0
        self.bar = None
        self.enabled = enabled
        if enabled:
            try:
                from tqdm.auto import tqdm
                self.bar = tqdm(total=total, desc="sweep", unit="case")
            except ImportError:
                pass

    def update(self, row: dict) -> None:
        self.n += 1
        self.failed += row["status"] != "ok"
        if self.bar is not None:
            self.bar.update(1)
            if self.failed:
                self.bar.set_postfix(failed=self.failed)
        elif self.enabled:
            sys.stderr.write(f"\rsweep: {self.n}/{self.total} cases ({self.failed} failed)")
            if self.n == self.total:
                sys.stderr.write("\n")
            sys.stderr.flush()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


# ----------------------------------------------------------------------------
# public API
# ----------------------------------------------------------------------------
def _cases(grid: Mapping[str, Sequence] | None, samples: Iterable[Mapping[str, Any]] | None) -> list[dict]:
    if (grid is None) == (samples is None):
        raise ValueError("give exactly one of grid (dict of key -> values) or samples (list of dicts)")
    if grid is not None:
        if not isinstance(grid, Mapping) or not grid:
            raise ValueError("grid must be a non-empty dict of parameter key -> sequence of values")
        keys = list(grid)
        values = []
        for k in keys:
            v = grid[k]
            if isinstance(v, (str, bytes)) or not hasattr(v, "__iter__"):
                raise ValueError(f"grid[{k!r}] must be a sequence of values, got {v!r}")
            v = list(v)
            if not v:
                raise ValueError(f"grid[{k!r}] is empty")
            values.append(v)
        return [dict(zip(keys, combo)) for combo in itertools.product(*values)]
    samples = list(samples) if hasattr(samples, "__iter__") and not isinstance(samples, (str, bytes, Mapping)) else None
    if not samples or not all(isinstance(s, Mapping) for s in samples):
        raise ValueError("samples must be a non-empty list of dicts (key -> value)")
    return [dict(s) for s in samples]


def _check_simulate_kwargs(simulate_kwargs: Any) -> dict:
    """``simulate_kwargs`` checked now (not in every case): simulate's keywords or integrator options."""
    import inspect

    from .simulate import _RESERVED_OPTIONS, INTEGRATOR_OPTIONS, INTEGRATORS, simulate

    if simulate_kwargs is None:
        return {}
    if not isinstance(simulate_kwargs, Mapping):
        raise TypeError(f"simulate_kwargs must be a dict of flexmanip.simulate arguments, "
                        f"got {_v.describe(simulate_kwargs)}")
    kw = dict(simulate_kwargs)
    own = {"t": "sweep's t=", "torque": "sweep's torque=", "x0": "sweep's x0=", "model": "the sweep's cases"}
    clash = sorted(set(kw) & set(own))
    if clash:
        raise ValueError(f"simulate_kwargs: {clash[0]!r} is set by the sweep; use {own[clash[0]]} instead")
    params = set(inspect.signature(simulate).parameters) - {"options", *own}
    kind = kw.get("integrator", "cvodes")
    allowed = params | set(INTEGRATOR_OPTIONS[kind if kind in INTEGRATORS else "cvodes"])
    reserved = {k: v for k, v in _RESERVED_OPTIONS.items() if k not in params}
    return _v.check_options("simulate_kwargs", kw, allowed, reserved)


def _to_python(v: Any) -> Any:
    return v.item() if isinstance(v, np.generic) else v


def sweep(
    base: ManipulatorParams,
    grid: Mapping[str, Sequence] | None = None,
    *,
    samples: Iterable[Mapping[str, Any]] | None = None,
    evaluate: Callable[[Case], Mapping[str, Any]] | None = None,
    torque: Any = None,
    t: Any = None,
    x0: Any = "equilibrium",
    simulate_kwargs: Mapping[str, Any] | None = None,
    n_workers: int | None = None,
    client: Any = None,
    progress: bool = True,
    compile: "bool | str" = False,
) -> SweepTable:
    """Run a simulation (or ``evaluate``) for every case of a grid or sample.

    Parameters
    ----------
    base : ManipulatorParams
        The arm every case starts from.
    grid : dict of str -> sequence, optional
        Full-factorial grid: every combination of the values is a case.
        Keys: parameter paths (``"payload.mass"``, ``"joints.stiffness"``,
        ``"links[1].EI"``, ``"gravity"``) or free variables (see module doc).
    samples : iterable of dict, optional
        Explicit cases instead of a grid (e.g. a Latin-hypercube sample).
    evaluate : callable ``Case -> dict``, optional
        Computes the metrics of a case (use ``case.model``, ``case.params``,
        ``case["key"]``).  Default: simulate and report ``success``,
        ``nsteps``, ``max_tip_deflection_i``, ``rms_tip_deflection_i``,
        ``theta{i}_final`` (:func:`default_metrics`).
    torque : profile, array, or callable ``Case -> torque``, optional
        Torque for the default simulation (anything :func:`flexmanip.simulate`
        accepts; a callable is called with the case, e.g. to scale by a free
        variable ``case["amplitude"]``).  Default: no torque.
    t : array_like, optional
        Output times of the default simulation; default ``linspace(0, 1, 201)``.
    x0 : {"equilibrium", "rest"}, array or callable ``Case -> x0``
        Initial state of the default simulation; default: static equilibrium
        at zero shaft angles.
    simulate_kwargs : dict, optional
        Further arguments of :func:`flexmanip.simulate` (``rtol``, ``atol``, ...).
    n_workers : int, optional
        Worker processes (default: CPU count; 1 = in this process).  Ignored
        with ``client``.
    client : distributed.Client, optional
        Run on this Dask cluster instead of a local pool.
    progress : bool
        Progress bar (tqdm if installed, else a counter on stderr).
    compile : {False, True, "auto"}
        ``compile`` switch of each case's model (default False, see module doc).

    Returns
    -------
    SweepTable
        One row per case, in case order; failing cases have
        ``status="error"`` and the exception message.

    Raises
    ------
    ValueError
        For a bad grid/samples, an unknown parameter key (checked on the
        first case before anything runs), or bad ``n_workers``.
    """
    if not isinstance(base, ManipulatorParams):
        raise TypeError(f"base must be a ManipulatorParams, got {type(base).__name__}")
    cases = [{k: _to_python(v) for k, v in c.items()} for c in _cases(grid, samples)]
    keys = list(dict.fromkeys(k for c in cases for k in c))
    bad_keys = [k for k in keys if not isinstance(k, str)]
    if bad_keys:
        raise TypeError(f"sweep keys must be strings (parameter paths or free-variable names), got {bad_keys}")
    for c in cases[:1]:
        apply_changes(base, c)                          # unknown keys fail now, not in every worker
    uses_free = (evaluate is not None or callable(x0)
                 or (callable(torque) and not hasattr(torque, "casadi_expr")))
    unused = [k for k in keys if not _is_param_key(k)]
    if unused and not uses_free:
        # a free variable nothing reads is almost always a misspelt parameter path ("joint.stiffness")
        raise ValueError(f"sweep keys {unused} are not parameter paths ('gravity', 'payload.mass', "
                         "'links.EI', 'joints[0].stiffness', ...) and nothing uses free variables "
                         "(give evaluate=, or a callable torque= or x0= that reads case[key])")
    if n_workers is not None:
        n_workers = _v.integer("n_workers", n_workers, low=1)
    _v.callable_("evaluate", evaluate, signature="evaluate(case) -> dict", allow_none=True)
    if isinstance(x0, str) and x0 not in ("equilibrium", "rest"):
        raise ValueError(f"x0 must be 'rest', 'equilibrium', an array or a callable, got {x0!r}")
    if callable(x0):
        _v.callable_("x0", x0, signature="x0(case) -> (model.nx,)")
    elif not isinstance(x0, str):
        _v.real_array("x0", x0, (None,), shape_text="(model.nx,) (or 'rest', 'equilibrium', a callable)")
    progress = _v.boolean("progress", progress)
    if isinstance(compile, (bool, np.bool_)):
        compile = bool(compile)
    elif not (isinstance(compile, str) and compile == "auto"):
        raise ValueError(f"compile must be True, False or 'auto', got {_v.describe(compile)}")
    if client is not None and not callable(getattr(client, "submit", None)):
        raise TypeError(f"client must be a distributed.Client or None, got {_v.describe(client)}")
    if t is None:
        tt = np.linspace(0.0, 1.0, 201)
    else:
        from .simulate import _check_grid
        tt = _check_grid(t)                             # a bad grid fails now, not in every case
    kw = _check_simulate_kwargs(simulate_kwargs)
    common = (base, evaluate, torque, tt, x0, kw, compile)

    bar = _Progress(len(cases), progress)
    rows: list[dict] = []
    try:
        if client is not None:
            futures = [client.submit(_run_case, i, c, *common, pure=False) for i, c in enumerate(cases)]
            from distributed import as_completed as dask_completed
            for fut in dask_completed(futures):
                row = fut.result()
                rows.append(row)
                bar.update(row)
        elif (n_workers or os.cpu_count() or 1) == 1 or len(cases) == 1:
            for i, c in enumerate(cases):
                row = _run_case(i, c, *common)
                rows.append(row)
                bar.update(row)
        else:
            n = min(n_workers or os.cpu_count() or 1, len(cases))
            with ProcessPoolExecutor(max_workers=n) as pool:
                futures = {pool.submit(_run_case, i, c, *common): i for i, c in enumerate(cases)}
                for fut in as_completed(futures):
                    try:
                        row = fut.result()
                    except _MetricNameError:
                        raise
                    except Exception as exc:  # noqa: BLE001 - e.g. a worker died or pickling failed
                        i = futures[fut]
                        row = {"case": i, **cases[i], "status": "error",
                               "message": f"{type(exc).__name__}: {exc}", "wall_time": math.nan}
                    rows.append(row)
                    bar.update(row)
    finally:
        bar.close()
    return SweepTable(rows, keys)
