"""The measured record identification fits: torques and outputs on a time grid.

A record comes as a :class:`flexmanip.SimulationResult`, a pandas DataFrame in
the ``SimulationResult.to_pandas()`` layout (time index ``t``), a mapping of
column name to array with a ``"t"`` key, or a CSV file (:func:`read_csv`).
Columns use the package's names (torques ``tau1..tauN``; outputs: state names
such as ``theta1``, ``tip_deflection_i``, ``tip_acceleration_i``,
``hub_angle_i``, ``end_effector_x``/``_y``); ``columns=`` maps a lab's own
names to them.  :func:`as_record` checks everything a fit relies on and names
the offending column: NaN rows, time not increasing or not uniform, too short
a record, torques missing.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

import flexmanip as fm
from flexmanip import _validate as _v

__all__ = ["Record", "as_record", "read_csv", "output_names", "DEFAULT_OUTPUTS"]

#: What a record is fitted on when ``outputs`` is not given: shaft encoders and tip strain gauges.
DEFAULT_OUTPUTS = ("theta", "tip_deflection_")

#: Fewest samples a record must hold.
MIN_SAMPLES = 20


@dataclass(frozen=True)
class Record:
    """A checked measurement record.

    Attributes
    ----------
    t : numpy.ndarray (n,)
        Sample times [s], strictly increasing and uniform.
    u : numpy.ndarray (n, N)
        Joint torques ``tau1..tauN`` [N m] at the samples.
    y : numpy.ndarray (n, ny)
        Measured outputs, columns in ``names`` order.
    names : tuple of str
        The outputs' column names.
    """

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    names: tuple[str, ...]


def output_names(model: fm.FlexibleManipulator) -> list[str]:
    """Every output column a record of ``model``'s arm may hold."""
    N = model.nu
    return (list(model.state_names) + [f"tip_deflection_{i}" for i in range(1, N + 1)]
            + [f"tip_acceleration_{i}" for i in range(1, N + 1)] + [f"hub_angle_{i}" for i in range(1, N + 1)]
            + ["end_effector_x", "end_effector_y"])


def _columns_of(data: Any) -> dict[str, np.ndarray]:
    """The record's columns as float arrays, ``"t"`` included."""
    if isinstance(data, fm.SimulationResult):
        cols = {"t": np.asarray(data.t, float)}
        cols.update({n: data.x[:, k] for k, n in enumerate(data.state_names)})
        cols.update({f"tau{j + 1}": data.u[:, j] for j in range(data.u.shape[1])})
        if data.model is not None or data.params is not None:
            tips = data.tip_deflection
            cols.update({f"tip_deflection_{j + 1}": tips[:, j] for j in range(tips.shape[1])})
        return cols
    try:
        import pandas as pd
    except ImportError:  # pragma: no cover - pandas is installed with the extra
        pd = None
    if pd is not None and isinstance(data, pd.DataFrame):
        cols = {str(c): data[c].to_numpy() for c in data.columns}
        if "t" not in cols:
            if data.index.name != "t":
                raise ValueError("data: a DataFrame needs its time as the index named 't' (the "
                                 "SimulationResult.to_pandas() layout) or a column 't'")
            cols["t"] = data.index.to_numpy()
        return cols
    if isinstance(data, Mapping):
        cols = {}
        for k, v in data.items():
            if not isinstance(k, str):
                raise TypeError(f"data: column names must be strings, got {_v.describe(k)}")
            cols[k] = v
        if "t" not in cols:
            raise ValueError("data: a mapping of columns needs the sample times under the key 't'")
        return cols
    raise TypeError("data must be a flexmanip.SimulationResult, a pandas DataFrame in the "
                    f"SimulationResult.to_pandas() layout, or a mapping of column name -> array with 't'; "
                    f"got {_v.describe(data)}")


def as_record(data: Any, model: fm.FlexibleManipulator, outputs: Sequence[str] | None = None,
              columns: Mapping[str, str] | None = None) -> Record:
    """Check a measured record and return it as a :class:`Record`.

    Parameters
    ----------
    data : SimulationResult, pandas.DataFrame, mapping or str/path
        The record (a str or path is read by :func:`read_csv`).
    model : flexmanip.FlexibleManipulator
        The arm (its number of joints and its output names).
    outputs : sequence of str, optional
        Output columns to fit; default: every shaft angle ``theta_i`` and tip
        deflection ``tip_deflection_i`` in the record.
    columns : mapping of str to str, optional
        The record's own column names mapped to the package's, e.g.
        ``{"time": "t", "enc1": "theta1", "gauge2": "tip_deflection_2"}``.

    Returns
    -------
    Record

    Raises
    ------
    ValueError
        Naming the column: a torque or an output missing, NaN or infinite
        values (with the first bad row), times not strictly increasing or
        not uniform, fewer than :data:`MIN_SAMPLES` samples.
    """
    if isinstance(data, (str, os.PathLike)):
        data = read_csv(data)
    cols = _columns_of(data)
    if columns is not None:
        if not isinstance(columns, Mapping):
            raise TypeError(f"columns must be a mapping of the record's names to the package's, got "
                            f"{_v.describe(columns)}")
        for src, dst in columns.items():
            if src not in cols:
                raise ValueError(f"columns: the record has no column {src!r} (it has {sorted(cols)})")
            cols[str(dst)] = cols.pop(src)
    if "t" not in cols:
        raise ValueError("data: the sample times (column 't') are missing")
    N = model.nu
    known = output_names(model)
    if outputs is None:
        outputs = [n for n in known if n in cols and (n.startswith("tip_deflection_")
                                                       or (n.startswith("theta") and n[5:].isdigit()))]
        if not outputs:
            outputs = [n for n in known if n in cols]
        if not outputs:
            raise ValueError(f"data: no output column found; expected some of {known[:2]}, "
                             f"tip_deflection_1, ... (or pass outputs=... and columns=...)")
    else:
        if isinstance(outputs, str) or not isinstance(outputs, Sequence) or not outputs:
            raise TypeError(f"outputs must be a non-empty list of column names, got {_v.describe(outputs)}")
        for n in outputs:
            if n not in known:
                raise ValueError(f"outputs: unknown output {n!r}; allowed: {', '.join(known)}")
            if n not in cols:
                raise ValueError(f"outputs: the record has no column {n!r}")
        if len(set(outputs)) != len(outputs):
            raise ValueError(f"outputs: a column is listed twice in {list(outputs)}")
    missing = [f"tau{j}" for j in range(1, N + 1) if f"tau{j}" not in cols]
    if missing:
        raise ValueError(f"data: the torques {', '.join(missing)} are missing (the arm has {N} joints; "
                         f"give every joint's measured torque, 0 where none was applied)")
    t = _column("t", cols["t"])
    n = t.size
    if n < MIN_SAMPLES:
        raise ValueError(f"data: the record is too short: {n} samples, at least {MIN_SAMPLES} are needed")
    d = np.diff(t)
    if not (d > 0).all():
        k = int(np.argmin(d > 0))
        raise ValueError(f"data: time 't' must be strictly increasing, got t[{k}] = {t[k]!r} and "
                         f"t[{k + 1}] = {t[k + 1]!r}")
    if np.abs(d - d.mean()).max() > 1e-6 * d.mean():
        k = int(np.argmax(np.abs(d - d.mean())))
        raise ValueError(f"data: time 't' must be uniformly sampled, got steps from {d.min():.6g} to "
                         f"{d.max():.6g} s (first irregular step after t[{k}] = {t[k]!r})")
    u = np.column_stack([_column(f"tau{j}", cols[f"tau{j}"], n) for j in range(1, N + 1)])
    y = np.column_stack([_column(name, cols[name], n) for name in outputs])
    return Record(t, u, y, tuple(outputs))


def _column(name: str, values: Any, n: int | None = None) -> np.ndarray:
    arr = _v.real_array(f"data column {name!r}", values, (None,), finite=False, allow_nan=True,
                        shape_text="(n,) (one value per sample)")
    if n is not None and arr.size != n:
        raise ValueError(f"data column {name!r} has {arr.size} values, the time column 't' has {n}")
    bad = ~np.isfinite(arr)
    if bad.any():
        k = int(np.argmax(bad))
        raise ValueError(f"data column {name!r} holds {int(bad.sum())} NaN or infinite value(s), the first "
                         f"in row {k}; drop or repair those rows before identifying")
    return arr


def read_csv(path: "str | os.PathLike", columns: Mapping[str, str] | None = None) -> dict[str, np.ndarray]:
    """Read a record from a CSV file with a header row.

    Parameters
    ----------
    path : str or path-like
        The file: comma-separated, one header row of column names, one row
        per sample.
    columns : mapping of str to str, optional
        The file's column names mapped to the package's (``{"time": "t"}``).

    Returns
    -------
    dict of str to numpy.ndarray
        The columns, ready for :func:`ocp.identify`.

    Raises
    ------
    ValueError
        If the file has no header, a non-numeric value, or rows of another length.
    """
    path = _v.path_like("path", path)
    with open(path, newline="") as fh:
        lines = [l for l in fh.read().splitlines() if l.strip() and not l.lstrip().startswith("#")]
    if not lines:
        raise ValueError(f"read_csv: {os.fspath(path)!r} is empty")
    header = [h.strip() for h in lines[0].split(",")]
    rows = []
    for i, line in enumerate(lines[1:], start=2):
        cells = line.split(",")
        if len(cells) != len(header):
            raise ValueError(f"read_csv: line {i} has {len(cells)} values, the header has {len(header)}")
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            raise ValueError(f"read_csv: line {i} holds a value that is not a number: {line[:80]!r}") from None
    arr = np.array(rows, dtype=float).reshape(-1, len(header))
    out = {h: arr[:, k] for k, h in enumerate(header)}
    if columns is not None:
        for src, dst in dict(columns).items():
            if src not in out:
                raise ValueError(f"read_csv: the file has no column {src!r} (it has {header})")
            out[str(dst)] = out.pop(src)
    return out
