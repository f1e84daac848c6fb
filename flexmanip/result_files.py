"""Reading saved simulation results safely (``SimulationResult.load``).

A file handed to :meth:`flexmanip.SimulationResult.load` may be anything: a
truncated download, another program's ``.npz``, a hand-edited CSV.  The
readers here turn every such file into a :class:`~flexmanip.errors.ResultFileError`
(a :class:`ValueError`) that names the file and what is wrong, instead of
whatever ``zipfile``, ``numpy`` or ``json`` raise deep inside (``BadZipFile``,
``EOFError``, ``KeyError``, a failed ``reshape``).  They return the fields of
a :class:`~flexmanip.results.SimulationResult`; its constructor then checks
shapes, strictly increasing finite ``t``, and that a result claiming
``success`` has finite states and torques (a loaded file that fails those
checks is a ``ResultFileError`` too).

A missing file raises :class:`FileNotFoundError`.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np

from .errors import ResultFileError
from .params import ManipulatorParams

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover - Python 3.10
    import tomli as tomllib

__all__ = ["FORMAT", "MODEL_COMMENT", "MODEL_KINDS", "read_npz", "read_csv"]

FORMAT = "flexmanip.SimulationResult/1"
#: the kinds of model a result records (``SimulationResult.model_kind``)
MODEL_KINDS = ("full", "reduced")
#: the CSV comment line that records the model: this prefix, then the JSON of the npz header's "model"
MODEL_COMMENT = "# flexmanip model: "
_NOT_OURS = "not a flexmanip SimulationResult file (written by SimulationResult.save)"
_ENTRIES = ("t", "x", "u", "header", "params")
_HEADER_TYPES = {"state_names": list, "success": bool, "status": str, "message": str, "stats": dict,
                 "metadata": dict}


def _check_file(path: Path) -> None:
    if not path.exists():
        raise FileNotFoundError(f"no such file: {str(path)!r}")
    if not path.is_file():
        raise ResultFileError(path, "not a regular file")


def read_npz(path: Path) -> dict[str, Any]:
    """Fields of a result saved as ``.npz`` by :meth:`SimulationResult.save`.

    Parameters
    ----------
    path : pathlib.Path
        The file.

    Returns
    -------
    dict
        Keyword arguments of :class:`~flexmanip.results.SimulationResult`.

    Raises
    ------
    ResultFileError
        Not a zip archive, truncated, an ``.npy`` array, entries missing, a
        header or parameters that do not parse, arrays whose shapes do not
        fit, or non-finite values in a run saved as successful.
    FileNotFoundError
        No such file.
    """
    _check_file(path)
    try:
        data = np.load(path, allow_pickle=False)
    except Exception as exc:                     # BadZipFile, EOFError, ValueError (pickles), OSError...
        raise ResultFileError(path, f"{_NOT_OURS}: {type(exc).__name__}: {exc}") from None
    if not isinstance(data, np.lib.npyio.NpzFile):
        raise ResultFileError(path, f"{_NOT_OURS}: it holds a single array, not an .npz archive")
    with data:
        missing = [k for k in _ENTRIES if k not in data.files]
        if "header" in missing:
            raise ResultFileError(path, f"{_NOT_OURS}: no 'header' entry (entries: {sorted(data.files)})")
        try:
            raw = {k: data[k] for k in _ENTRIES if k not in missing}
        except Exception as exc:                 # truncated or corrupt members
            raise ResultFileError(path, f"truncated or corrupt archive: {type(exc).__name__}: {exc}") from None
    header = _header(path, raw["header"])
    if missing:
        raise ResultFileError(path, f"entries {missing} are missing (a saved result has {list(_ENTRIES)})")
    params = _params(path, raw["params"])
    for key in ("t", "x", "u"):
        if raw[key].dtype.kind not in "iuf":
            raise ResultFileError(path, f"entry {key!r} must hold real numbers, got dtype {raw[key].dtype}")
    t, x, u = raw["t"], raw["x"], raw["u"]
    n, ns = (t.shape[0] if t.ndim == 1 else -1), len(header["state_names"])
    if t.ndim != 1 or x.shape != (n, ns) or u.ndim != 2 or u.shape[0] != n or u.shape[1] < 1 or ns < 2:
        raise ResultFileError(path, f"entries t {t.shape}, x {x.shape}, u {u.shape} do not fit together: a "
                                    f"result has t (n,), x (n, {ns}) (the state names), u (n, nu >= 1)")
    if not np.isfinite(t).all() or (n > 1 and not (np.diff(t) > 0).all()):
        raise ResultFileError(path, "entry 't' must hold finite, strictly increasing times")
    if header["success"]:
        for key, arr in (("x", x), ("u", u)):
            if not np.isfinite(arr).all():
                raise ResultFileError(path, f"saved as a successful run but entry {key!r} holds non-finite "
                                            f"values")
    return dict(t=t, x=x, u=u, params=params, **header)


def _model_record(path: Path, record: Any) -> dict[str, Any]:
    """``model_kind`` and ``reduction`` of a stored ``{"kind": ..., "reduction": ...}`` (None: a full model).

    Files written before the model kind was recorded have no record: they
    load as results of the full model.
    """
    from .reduction import ReductionRecipe

    if record is None:
        return {"model_kind": "full", "reduction": None}
    if not isinstance(record, dict) or set(record) != {"kind", "reduction"}:
        raise ResultFileError(path, f"the model record must be {{'kind': ..., 'reduction': ...}}, got {record!r}")
    if record["kind"] not in MODEL_KINDS:
        raise ResultFileError(path, f"the model kind must be one of {MODEL_KINDS}, got {record['kind']!r}")
    recipe = record["reduction"]
    if recipe is not None:
        if record["kind"] != "reduced":
            raise ResultFileError(path, "the model record holds a reduction recipe but its kind is 'full'")
        try:
            recipe = ReductionRecipe.from_dict(recipe)
        except (TypeError, ValueError) as exc:
            raise ResultFileError(path, f"the stored reduction recipe is not valid: {exc}") from None
    return {"model_kind": record["kind"], "reduction": recipe}


def _text(path: Path, entry: str, arr: np.ndarray) -> str:
    if arr.shape != () or arr.dtype.kind != "U":
        raise ResultFileError(path, f"{_NOT_OURS}: entry {entry!r} must be a text scalar, "
                                    f"got shape {arr.shape} dtype {arr.dtype}")
    return str(arr)


def _header(path: Path, arr: np.ndarray) -> dict[str, Any]:
    try:
        header = json.loads(_text(path, "header", arr))
    except json.JSONDecodeError as exc:
        raise ResultFileError(path, f"{_NOT_OURS}: the header is not JSON ({exc})") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT:
        fmt = header.get("format") if isinstance(header, dict) else None
        raise ResultFileError(path, f"{_NOT_OURS}: header format {fmt!r}, expected {FORMAT!r}")
    out = {}
    for key, kind in _HEADER_TYPES.items():
        if key not in header:
            raise ResultFileError(path, f"the header has no {key!r}")
        if not isinstance(header[key], kind):
            raise ResultFileError(path, f"header {key!r} must be a {kind.__name__}, "
                                        f"got {type(header[key]).__name__}")
        out[key] = header[key]
    if not all(isinstance(s, str) for s in out["state_names"]):
        raise ResultFileError(path, "header 'state_names' must be a list of strings")
    if out["success"] and out["status"] not in ("success", "loaded"):
        raise ResultFileError(path, f"the header says success but status {out['status']!r}")
    out.update(_model_record(path, header.get("model")))
    return out


def _params(path: Path, arr: np.ndarray) -> ManipulatorParams | None:
    toml = _text(path, "params", arr)
    if not toml:
        return None
    try:
        return ManipulatorParams.from_dict(tomllib.loads(toml))
    except (tomllib.TOMLDecodeError, ValueError, TypeError) as exc:
        raise ResultFileError(path, f"the stored parameters are not valid: {exc}") from None


_COMMENT = re.compile(r"^# flexmanip simulation, status=([a-z_]+): ?(.*)$")


def _first_bad_row(column: np.ndarray) -> int:
    return int(np.argwhere(~np.isfinite(column))[0, 0])


def read_csv(path: Path) -> dict[str, Any]:
    """Fields of a result saved as ``.csv`` by :meth:`SimulationResult.save`.

    The layout is a comment line ``# flexmanip simulation, status=...``, a
    header row ``t,<state names>,tau1,...,tauN`` and one row of numbers per
    sample, each with exactly as many fields as the header.  The states must
    be positions then ``_dot`` velocities (an even number of columns).  A
    file saved from a failed run loads with ``success=False``; a hand-made
    file without the comment loads as ``status="loaded"``, and must hold
    finite numbers, at least one state pair and one torque column.  A second comment line ``# flexmanip model: {...}``
    records the kind of model (JSON, as the ``.npz`` header's ``"model"``);
    without it the file loads as a result of the full model.

    Parameters
    ----------
    path : pathlib.Path
        The file.

    Returns
    -------
    dict
        Keyword arguments of :class:`~flexmanip.results.SimulationResult`.

    Raises
    ------
    ResultFileError
        Not text, no header, rows of the wrong length or not numbers, a
        header without ``t`` first, repeated or empty column names, no state
        or torque columns, times not finite and increasing, NaN/inf in a file
        saved as successful or without a status line (naming the column).
    FileNotFoundError
        No such file.
    """
    _check_file(path)
    layout = ("a CSV written by SimulationResult.save has a header row 't,<state names>,tau1,...' "
              "and rows of numbers")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise ResultFileError(path, f"not a text file; {layout}") from None
    saved_status, saved_message = None, ""
    record = None
    lines = []
    for ln in text.splitlines():
        m = _COMMENT.match(ln)
        if m and saved_status is None and not lines:
            saved_status, saved_message = m.group(1), m.group(2)
        if ln.startswith(MODEL_COMMENT) and record is None and not lines:
            try:
                record = json.loads(ln[len(MODEL_COMMENT):])
            except json.JSONDecodeError as exc:
                raise ResultFileError(path, f"the model comment line is not JSON ({exc})") from None
        if ln.strip() and not ln.startswith("#"):
            lines.append(ln)
    if not lines:
        raise ResultFileError(path, f"no header row; {layout}")
    names = [n.strip() for n in lines[0].split(",")]
    if names[0] != "t":
        raise ResultFileError(path, f"not a CSV written by SimulationResult.save: the first column must be "
                                    f"'t', got {names[0]!r}; {layout}")
    if any(not n for n in names) or len(set(names)) != len(names):
        raise ResultFileError(path, f"empty or repeated column names in the header {names}")
    rows = []
    for k, ln in enumerate(lines[1:], start=2):
        fields = ln.split(",")
        if len(fields) != len(names):
            raise ResultFileError(path, f"data row {k - 1} has {len(fields)} fields, the header has "
                                        f"{len(names)}")
        try:
            rows.append([float(v) for v in fields])
        except ValueError:
            raise ResultFileError(path, f"not a CSV written by SimulationResult.save: data row {k - 1} "
                                        f"holds a field that is not a number: {ln[:80]!r}") from None
    data = np.array(rows, dtype=float).reshape(len(rows), len(names))
    n_tau = 0
    while n_tau < len(names) - 1 and names[len(names) - 1 - n_tau].startswith("tau"):
        n_tau += 1
    tau_names = names[len(names) - n_tau:]
    if tau_names != [f"tau{j + 1}" for j in range(n_tau)]:
        raise ResultFileError(path, f"the torque columns must be tau1..tau{n_tau} in order, got {tau_names}")
    states = names[1:len(names) - n_tau]
    if len(states) % 2:
        raise ResultFileError(path, f"{len(states)} state columns: a state is positions and velocities "
                                    "(an even number)")
    if any(n.startswith("tau") and n[3:].isdigit() for n in states):
        raise ResultFileError(path, "torque columns tau<k> must come after the states")
    if not states or n_tau == 0:
        raise ResultFileError(path, f"a result has state columns and torque columns tau1..tauN after 't', "
                                    f"got only {names}; {layout}")
    t = data[:, 0]
    if not np.isfinite(t).all():
        raise ResultFileError(path, f"column 't' holds a non-finite time in data row {_first_bad_row(t) + 1}")
    if t.size > 1 and not (np.diff(t) > 0).all():
        raise ResultFileError(path, f"column 't' must be strictly increasing; data row "
                                    f"{int(np.argmin(np.diff(t) > 0)) + 2} is not")
    finite = bool(np.isfinite(data).all())
    if saved_status is None and not finite:
        # a hand-made file: a NaN or inf is not a measurement (a failed run is saved with its status)
        col = int(np.argwhere(~np.isfinite(data).all(axis=0))[0, 0])
        raise ResultFileError(path, f"column {names[col]!r} holds a non-finite value (NaN or inf) in data row "
                                    f"{_first_bad_row(data[:, col]) + 1}; a result file without the "
                                    f"'# flexmanip simulation, status=...' line must hold finite numbers")
    if saved_status is None:
        success, status = True, "loaded"
        message = f"loaded from {path}"
    else:
        ok = saved_status in ("success", "loaded")      # "loaded": a successful result saved again
        if ok and not finite:
            col = int(np.argwhere(~np.isfinite(data).all(axis=0))[0, 0])
            raise ResultFileError(path, f"saved as a successful run but column {names[col]!r} holds a "
                                        f"non-finite value in data row {_first_bad_row(data[:, col]) + 1}")
        success = ok
        status = "loaded" if success else saved_status
        message = f"loaded from {path}" + ("" if success else f" (saved with status={saved_status}: "
                                                                 f"{saved_message})")
    if success and data.shape[0] < 2:
        raise ResultFileError(path, f"a successful run has at least 2 samples, the file has {data.shape[0]}")
    return dict(t=data[:, 0], x=data[:, 1:len(names) - n_tau], u=data[:, len(names) - n_tau:],
                state_names=states, params=None, success=success, status=status, message=message,
                stats={}, metadata={}, **_model_record(path, record))

