"""One validation layer for the arguments of every public function of flexmanip and ocp.

A user mistake gives the same kind of error everywhere, naming the argument,
what is allowed and what was received (``rtol must be a real number > 0, got
True (bool)``): a :class:`TypeError` for the wrong kind of value (bool, str,
bytes, complex, a ragged list, a class for an instance), a :class:`ValueError`
for the wrong value (out of range, NaN, wrong shape, not increasing).

* Real numbers are Python and NumPy integer/floating scalars and 0-d arrays;
  bools, strings and complex numbers are not, also inside arrays.
* Arrays must already have a documented shape: nothing is flattened or
  squeezed; a scalar is broadcast only where the caller asks for it.
* Counts, times, durations and derived sample counts have upper bounds
  (:data:`MAX_COUNT`, :data:`MAX_TIME`, :data:`MAX_SAMPLES`), so an absurd
  value never surfaces later as an ``OverflowError`` or ``MemoryError``.
* Objects handed in are checked by what the receiver needs (CasADi function
  shapes, a move's duration, the same arm); CasADi options by an allow-list.

The helpers return the cleaned value, so callers use it and never the raw input.
"""

from __future__ import annotations

import math
import numbers
import os
from collections.abc import Mapping
from typing import Any, Callable, Iterable, Sequence

import numpy as np

__all__ = [
    "real",
    "positive",
    "integer",
    "boolean",
    "choice",
    "real_array",
    "times",
    "callable_",
    "instance",
    "path_like",
    "check_options",
    "describe",
    "per_joint",
    "sample_count",
    "casadi_function",
    "instance_not_class",
    "move_like",
    "same_arm",
    "angles",
    "duration",
    "provides",
    "MAX_COUNT",
    "MAX_TIME",
    "MAX_SAMPLES",
]

#: default upper bound of an integer count (steps, samples, elements, iterations)
MAX_COUNT = 10**9
#: latest time [s] of a time grid (about 30 years): beyond it, float spacing and step counts break down
MAX_TIME = 1e9
#: most samples a time grid derived from a rate or a duration may hold (8 bytes each, per channel)
MAX_SAMPLES = 10**7

Shape = Sequence["int | None"]


# --------------------------------------------------------------------------
# messages
# --------------------------------------------------------------------------
def describe(value: Any, limit: int = 60) -> str:
    """Short description of a received value for an error message.

    Parameters
    ----------
    value : object
        What the caller passed.
    limit : int, optional
        Longest ``repr`` shown before it is cut.

    Returns
    -------
    str
        ``repr(value)`` (cut) and its type, or the shape and dtype of an array.
    """
    if isinstance(value, np.ndarray) and value.ndim > 0:
        return f"an array of shape {value.shape} and dtype {value.dtype}"
    try:
        text = repr(value)
    except Exception:                               # pragma: no cover - a broken __repr__
        text = object.__repr__(value)
    if len(text) > limit:
        text = text[: limit - 3] + "..."
    return f"{text} ({type(value).__name__})"


def _range_text(low: Any, high: Any, low_inclusive: bool, high_inclusive: bool) -> str:
    parts = []
    if low is not None:
        parts.append(f"{'>=' if low_inclusive else '>'} {low:g}")
    if high is not None:
        parts.append(f"{'<=' if high_inclusive else '<'} {high:g}")
    return " and ".join(parts)


def _is_real_scalar(value: Any) -> bool:
    """True for a real number that is not a bool (Python, numpy scalar or 0-d real array)."""
    if isinstance(value, (bool, np.bool_)):
        return False
    if isinstance(value, np.ndarray):
        return value.ndim == 0 and value.dtype.kind in "iuf"
    return isinstance(value, (numbers.Integral, numbers.Real, np.integer, np.floating))


def _in_range(v: float, low: Any, high: Any, low_inclusive: bool, high_inclusive: bool) -> bool:
    if low is not None and not (v >= low if low_inclusive else v > low):
        return False
    if high is not None and not (v <= high if high_inclusive else v < high):
        return False
    return True


# --------------------------------------------------------------------------
# scalars
# --------------------------------------------------------------------------
def real(name: str, value: Any, *, low: float | None = None, high: float | None = None,
         low_inclusive: bool = True, high_inclusive: bool = True, allow_inf: bool = False) -> float:
    """Check a real number and return it as a Python ``float``.

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : object
        The value to check: ``int``, ``float``, a numpy integer or floating
        scalar, or a 0-d array of those.
    low, high : float, optional
        Bounds of the allowed range (``None``: unbounded).
    low_inclusive, high_inclusive : bool, optional
        Whether the bounds themselves are allowed.
    allow_inf : bool, optional
        Whether ``inf``/``-inf`` are allowed (still subject to the bounds).
        NaN is never allowed.

    Returns
    -------
    float

    Raises
    ------
    TypeError
        For a bool, string, complex number, array or any other non-real.
    ValueError
        For NaN, an infinity when not allowed, or a value out of range.
    """
    rng = _range_text(low, high, low_inclusive, high_inclusive)
    want = "a real number" + (f" {rng}" if rng else "") + ("" if allow_inf else " (finite)")
    if not _is_real_scalar(value):
        raise TypeError(f"{name} must be {want}, got {describe(value)}")
    try:
        v = float(value)
    except OverflowError:
        raise ValueError(f"{name} must be {want}, got {describe(value)} (too large for a float)") from None
    if v != v:
        raise ValueError(f"{name} must be {want}, got nan")
    if not allow_inf and v in (np.inf, -np.inf):
        raise ValueError(f"{name} must be {want}, got {v}")
    if not _in_range(v, low, high, low_inclusive, high_inclusive):
        raise ValueError(f"{name} must be {want}, got {describe(value)}")
    return v


def positive(name: str, value: Any, *, allow_inf: bool = False) -> float:
    """Check a real number > 0 (shorthand for ``real(name, value, low=0, low_inclusive=False)``).

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : object
        The value to check.
    allow_inf : bool, optional
        Whether ``inf`` is allowed.

    Returns
    -------
    float
    """
    return real(name, value, low=0.0, low_inclusive=False, allow_inf=allow_inf)


def integer(name: str, value: Any, *, low: int | None = None, high: int | None = MAX_COUNT) -> int:
    """Check an integer and return it as a Python ``int``.

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : object
        ``int`` or a numpy integer scalar (a 0-d integer array too).  Floats,
        even integral ones like ``3.0``, and bools are refused.
    low, high : int, optional
        Inclusive bounds; ``high`` is :data:`MAX_COUNT` unless given
        (``None``: unbounded, e.g. for a random seed).

    Returns
    -------
    int

    Raises
    ------
    TypeError
        For a non-integer.
    ValueError
        For a value out of range.
    """
    rng = _range_text(low, high, True, True)
    want = "an integer" + (f" {rng}" if rng else "")
    ok = (not isinstance(value, (bool, np.bool_))
          and (isinstance(value, (numbers.Integral, np.integer))
               or (isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iu")))
    if not ok:
        raise TypeError(f"{name} must be {want}, got {describe(value)}")
    v = int(value)
    if not _in_range(v, low, high, True, True):
        raise ValueError(f"{name} must be {want}, got {v}")
    return v


def boolean(name: str, value: Any) -> bool:
    """Check a bool (``True``/``False`` or ``np.bool_``) and return a Python ``bool``.

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : object
        The value to check; ``0``/``1``, strings and ``None`` are refused.

    Returns
    -------
    bool

    Raises
    ------
    TypeError
        For anything but a bool.
    """
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    raise TypeError(f"{name} must be True or False, got {describe(value)}")


def choice(name: str, value: Any, options: Iterable[Any]) -> Any:
    """Check that ``value`` is one of ``options`` (same type and equal) and return the option.

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : object
        The value to check.
    options : iterable
        The allowed values (typically strings).

    Returns
    -------
    object
        The matching element of ``options``.

    Raises
    ------
    ValueError
        If ``value`` is not one of the options (``True`` does not match ``1``).
    """
    opts = list(options)
    for o in opts:
        try:
            same = isinstance(value, type(o)) and isinstance(o, type(value)) or (
                isinstance(o, str) and isinstance(value, str))
            if same and value == o:
                return o
        except Exception:                           # an exotic __eq__: not a match
            continue
    raise ValueError(f"{name} must be one of {', '.join(map(repr, opts))}, got {describe(value)}")


def callable_(name: str, value: Any, *, signature: str = "", allow_none: bool = False) -> Any:
    """Check a callable (or ``None`` when ``allow_none``) and return it.

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : object
        The value to check.
    signature : str, optional
        How it is called, for the message, e.g. ``"progress(t_reached, t_end)"``.
    allow_none : bool, optional
        Whether ``None`` is accepted.

    Returns
    -------
    callable or None

    Raises
    ------
    TypeError
        If ``value`` is not callable, or is a class (``MyLaw`` for ``MyLaw()``).
    """
    if value is None and allow_none:
        return None
    want = ("None or " if allow_none else "") + "a callable" + (f" {signature}" if signature else "")
    if not callable(value):
        raise TypeError(f"{name} must be {want}, got {describe(value)}")
    if isinstance(value, type):
        # a class is callable, but calling it builds an object: the user meant an instance or a function
        raise TypeError(f"{name} must be {want}, got the class {value.__name__} itself (an instance of it, "
                        f"or a function, is what is called)")
    return value


def instance(name: str, value: Any, types: type | tuple[type, ...], *, what: str | None = None) -> Any:
    """Check ``isinstance(value, types)`` and return ``value``.

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : object
        The value to check.
    types : type or tuple of type
        Accepted types.
    what : str, optional
        Description for the message (default: the type names).

    Returns
    -------
    object

    Raises
    ------
    TypeError
        If ``value`` is not an instance.
    """
    tt = types if isinstance(types, tuple) else (types,)
    if what is None:
        what = "a " + " or ".join(t.__name__ for t in tt)
    if isinstance(value, type) and not any(issubclass(t, type) for t in tt):
        # a class passes isinstance() against a runtime-checkable Protocol it implements
        hint = f"; create one: {value.__name__}(...)" if any(_subclass(value, t) for t in tt) else ""
        raise TypeError(f"{name} must be {what} (an instance), got the class {value.__name__} itself{hint}")
    if isinstance(value, (bool, np.bool_)) and bool not in tt:
        ok = False
    else:
        ok = isinstance(value, types)
    if not ok:
        raise TypeError(f"{name} must be {what}, got {describe(value)}")
    return value


def _subclass(cls: type, base: type) -> bool:
    try:
        return issubclass(cls, base)
    except TypeError:                               # a Protocol with non-method members
        return False


def path_like(name: str, value: Any) -> str | os.PathLike:
    """Check a file path: ``str`` or :class:`os.PathLike` (never an int file descriptor).

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : object
        The value to check.

    Returns
    -------
    str or os.PathLike

    Raises
    ------
    TypeError
        For an int, bool, bytes or anything that is not a path.
    ValueError
        For an empty string.
    """
    if not isinstance(value, (str, os.PathLike)):
        raise TypeError(f"{name} must be a file path (str or os.PathLike), got {describe(value)}")
    if isinstance(value, str) and not value.strip():
        raise ValueError(f"{name} must be a non-empty file path, got {value!r}")
    return value


# --------------------------------------------------------------------------
# arrays
# --------------------------------------------------------------------------
def _shape_text(shape: Shape) -> str:
    dims = ["n" if d is None else str(d) for d in shape]
    return "(" + ", ".join(dims) + ("," if len(dims) == 1 else "") + ")"


def _check_elements(name: str, value: Any) -> None:
    """Refuse bools, strings and complex numbers hidden in a (nested) list or tuple."""
    stack = [value]
    while stack:
        v = stack.pop()
        if isinstance(v, (list, tuple)):
            stack.extend(v)
        elif isinstance(v, np.ndarray):
            if v.dtype.kind not in "iuf":
                raise TypeError(f"{name} must contain real numbers, got an element of dtype {v.dtype}")
        elif not _is_real_scalar(v):
            raise TypeError(f"{name} must contain real numbers only, got an element {describe(v)}")


def real_array(name: str, value: Any, shape: Shape | Sequence[Shape], *, finite: bool = True,
               low: float | None = None, high: float | None = None, low_inclusive: bool = True,
               high_inclusive: bool = True, broadcast_scalar: bool = False,
               shape_text: str | None = None, allow_nan: bool = False) -> np.ndarray:
    """Check a real array of a documented shape and return a fresh ``float64`` copy.

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : array_like
        Nested lists/tuples of real numbers or a numpy array of integer or
        floating dtype.  Bool, complex, string and object arrays are refused.
    shape : tuple of (int or None), or a list of such tuples
        The accepted shape(s); ``None`` stands for any length along that axis.
        Nothing is reshaped: ``(16, 1)`` does not match ``(16,)``.
    finite : bool, optional
        Refuse NaN and infinities (NaN is refused even when ``False``,
        unless ``allow_nan``).
    low, high : float, optional
        Element-wise bounds.
    low_inclusive, high_inclusive : bool, optional
        Whether the bounds themselves are allowed.
    broadcast_scalar : bool, optional
        Accept a real scalar and broadcast it to ``shape`` (which must then be
        a single fully specified shape).
    shape_text : str, optional
        How the shape is described in the message, e.g. ``"(model.nx,)"``.
    allow_nan : bool, optional
        Accept NaN (only with ``finite=False``; for data such as a failed
        run's samples, never for arguments).

    Returns
    -------
    numpy.ndarray
        A new ``float64`` array of the accepted shape.

    Raises
    ------
    TypeError
        For non-real contents or a value that is not array-like.
    ValueError
        For a wrong shape, non-finite values or values out of range.
    """
    shapes: list[tuple] = ([tuple(shape)] if not shape or not isinstance(shape[0], (tuple, list))
                           else [tuple(s) for s in shape])
    want = shape_text or " or ".join(_shape_text(s) for s in shapes)
    if isinstance(value, (str, bytes, dict, set)) or value is None:
        raise TypeError(f"{name} must be a real array of shape {want}, got {describe(value)}")
    if isinstance(value, (list, tuple)):
        _check_elements(name, value)
    try:
        arr = np.asarray(value)
    except Exception:
        raise TypeError(f"{name} must be a real array of shape {want}, got {describe(value)}") from None
    if arr.dtype.kind == "b":
        raise TypeError(f"{name} must be a real array of shape {want}, got a bool array")
    if arr.dtype.kind == "c":
        raise TypeError(f"{name} must be a real array of shape {want}, got a complex array "
                        f"(the imaginary part would be dropped)")
    if arr.dtype.kind not in "iuf":
        raise TypeError(f"{name} must be a real array of shape {want}, got {describe(value)} "
                        f"(dtype {arr.dtype})")
    with np.errstate(over="ignore"):
        out = np.array(arr, dtype=float)
    if out.ndim == 0 and broadcast_scalar:
        if len(shapes) != 1 or any(d is None for d in shapes[0]):
            raise ValueError(f"{name}: internal error, cannot broadcast to {want}")   # pragma: no cover
        out = np.full(shapes[0], float(out))
    if not any(len(s) == out.ndim and all(d is None or d == n for d, n in zip(s, out.shape))
               for s in shapes):
        extra = " (or a scalar)" if broadcast_scalar else ""
        raise ValueError(f"{name} must be an array of shape {want}{extra}, got shape {out.shape}")
    if not (allow_nan and not finite) and np.isnan(out).any():
        raise ValueError(f"{name} must {'be finite' if finite else 'not contain NaN'}, "
                         f"got {_first_bad(out, np.isnan(out))}")
    if finite and not np.isfinite(out).all():
        raise ValueError(f"{name} must be finite, got {_first_bad(out, ~np.isfinite(out))}"
                         + (" (or a value too large for a float)" if arr.dtype.kind != "f" else ""))
    if low is not None or high is not None:
        ok = np.ones(out.shape, dtype=bool)
        if low is not None:
            ok &= out >= low if low_inclusive else out > low
        if high is not None:
            ok &= out <= high if high_inclusive else out < high
        ok |= np.isnan(out)                       # only left when allow_nan
        if not ok.all():
            rng = _range_text(low, high, low_inclusive, high_inclusive)
            raise ValueError(f"{name} must be {rng} element-wise, got {_first_bad(out, ~ok)}")
    return out


def _first_bad(arr: np.ndarray, mask: np.ndarray) -> str:
    idx = tuple(int(i) for i in np.argwhere(mask)[0])
    where = idx[0] if len(idx) == 1 else idx
    return f"{float(arr[idx])!r} at index {where}" if arr.ndim else repr(float(arr))


def times(name: str, value: Any, *, min_size: int = 2, low: float | None = None,
          high: float | None = MAX_TIME) -> np.ndarray:
    """Check a 1-D, finite, strictly increasing array of times [s].

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : array_like (n,)
        The times.
    min_size : int, optional
        Fewest times accepted.
    low : float, optional
        Earliest time allowed (e.g. ``0``).
    high : float, optional
        Latest time allowed (:data:`MAX_TIME` unless given).

    Returns
    -------
    numpy.ndarray (n,)

    Raises
    ------
    TypeError
        For non-real contents.
    ValueError
        For a wrong shape, too few, non-finite, or not strictly increasing times.
    """
    tt = real_array(name, value, (None,), low=low, high=high, shape_text="(n,) (1-D times [s])")
    if tt.size < min_size:
        raise ValueError(f"{name} must hold at least {min_size} times, got {tt.size}")
    d = np.diff(tt)
    if tt.size > 1 and not (d > 0).all():
        k = int(np.argmin(d > 0))
        raise ValueError(f"{name} must be strictly increasing, got {name}[{k}] = {float(tt[k])!r} "
                         f"and {name}[{k + 1}] = {float(tt[k + 1])!r}")
    return tt


# --------------------------------------------------------------------------
# option dictionaries passed through to CasADi
# --------------------------------------------------------------------------
def check_options(name: str, options: Any, allowed: Iterable[str],
                  reserved: Mapping[str, str] | None = None) -> dict:
    """Check a dict of options passed through to CasADi and return a copy.

    Parameters
    ----------
    name : str
        What the options are, for the message (e.g. ``"options"``).
    options : mapping or None
        The user's options (``None``: none).
    allowed : iterable of str
        Keys the user may pass.
    reserved : mapping of str to str, optional
        Keys flexmanip sets itself, mapped to the flexmanip argument to use
        instead (e.g. ``{"reltol": "rtol", "grid": "t"}``).

    Returns
    -------
    dict

    Raises
    ------
    TypeError
        If ``options`` is not a mapping with string keys.
    ValueError
        For a reserved key (naming the argument to use) or an unknown key
        (listing the allowed ones).
    """
    if options is None:
        return {}
    if not isinstance(options, Mapping):
        raise TypeError(f"{name} must be a dict of options, got {describe(options)}")
    reserved = dict(reserved or {})
    allowed = sorted(set(allowed))
    out = {}
    for key, val in options.items():
        if not isinstance(key, str):
            raise TypeError(f"{name}: option names must be strings, got {describe(key)}")
        if key in reserved:
            raise ValueError(f"{name}: {key!r} conflicts with flexmanip's own argument; "
                             f"use {reserved[key]} instead")
        if key not in allowed:
            raise ValueError(f"{name}: unknown option {key!r}; allowed: {', '.join(allowed)}")
        out[key] = val
    return out


# --------------------------------------------------------------------------
# per-joint values, sizes of derived arrays
# --------------------------------------------------------------------------
def per_joint(name: str, value: Any, n: int, *, low: float | None = 0.0, high: float | None = None,
              low_inclusive: bool = True, allow_inf: bool = False, what: str = "one per joint") -> np.ndarray:
    """Check a real number or ``n`` of them (one per joint) and return an ``(n,)`` array.

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : object
        A real scalar (broadcast to every joint) or an array of shape ``(n,)``;
        a 2-D array such as ``[[50, 20]]`` is refused, never flattened.
    n : int
        Number of values expected.
    low, high : float, optional
        Element-wise bounds (``low`` is 0 unless given).
    low_inclusive : bool, optional
        Whether ``low`` itself is allowed.
    allow_inf : bool, optional
        Whether ``inf`` is allowed (e.g. "no limit").
    what : str, optional
        What the ``n`` values are, for the message.

    Returns
    -------
    numpy.ndarray (n,)

    Raises
    ------
    TypeError
        For bools, strings, complex numbers or non-arrays.
    ValueError
        For a wrong shape, NaN, infinities (unless allowed) or values out of range.
    """
    return real_array(name, value, (n,), finite=not allow_inf, low=low, high=high,
                      low_inclusive=low_inclusive, broadcast_scalar=True,
                      shape_text=f"({n},) ({what})")


def sample_count(name: str, count: float, *, limit: int = MAX_SAMPLES, hint: str = "") -> int:
    """Check the number of samples an argument implies (e.g. ``rate * duration``) before allocating them.

    Parameters
    ----------
    name : str
        The argument that sets the count (named in the message).
    count : float
        The implied number of samples.
    limit : int, optional
        Most samples allowed (:data:`MAX_SAMPLES`).
    hint : str, optional
        How the count arises, for the message (e.g. ``"rate * duration"``).

    Returns
    -------
    int
        ``ceil(count)``.

    Raises
    ------
    ValueError
        If the count is not finite or exceeds ``limit``.
    """
    c = float(count)
    if not math.isfinite(c) or c > limit:
        how = f" ({hint})" if hint else ""
        raise ValueError(f"{name} implies {c:.3g} samples{how}, more than the {limit:.0e} allowed; "
                         f"choose a smaller {name}")
    return int(math.ceil(c))


# --------------------------------------------------------------------------
# objects handed in
# --------------------------------------------------------------------------
def _sparsity_text(rows: int, cols: int) -> str:
    return f"{rows}x{cols}"


def casadi_function(name: str, value: Any, *, inputs: Sequence[Sequence[int | tuple]] | None = None,
                    outputs: Sequence[int | None] | None = None, labels_in: Sequence[str] = (),
                    labels_out: Sequence[str] = ()) -> Any:
    """Check a :class:`casadi.Function` by the shapes of its inputs and outputs.

    Every vector input/output must be a column ``(n, 1)`` (a scalar is ``1x1``);
    a row ``1 x n`` or a matrix is refused, since CasADi would fail later
    with a dimension mismatch that does not name the argument.

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : object
        The function to check.
    inputs : sequence, optional
        The accepted signatures: each a sequence of input lengths (``None``
        for any length), e.g. ``[(ny,), (ny, 1), (ny, 1, None)]`` for
        ``(y)``, ``(y, t)`` or ``(y, t, z)``.
    outputs : sequence of (int or None), optional
        Lengths of the first outputs (``None``: any length); further outputs
        are not checked.
    labels_in, labels_out : sequence of str, optional
        Names of the inputs/outputs, for the message (``y``, ``t``, ...).

    Returns
    -------
    casadi.Function

    Raises
    ------
    TypeError
        If ``value`` is not a casadi.Function.
    ValueError
        For a wrong number of inputs/outputs or a wrong shape.
    """
    import casadi as ca

    if not isinstance(value, ca.Function):
        raise TypeError(f"{name} must be a casadi.Function, got {describe(value)}")

    def lab(labels: Sequence[str], i: int, kind: str) -> str:
        return labels[i] if i < len(labels) else f"{kind} {i}"

    def check(kind: str, i: int, rows: int, cols: int, want: Any, label: str) -> None:
        if cols != 1 or (want is not None and rows != want):
            shape = f"{want}x1" if want is not None else "n x 1 (a column)"
            raise ValueError(f"{name}: its {kind} {label} must be {shape}, got {_sparsity_text(rows, cols)}")

    if inputs is not None:
        sigs = [tuple(s) for s in inputs]
        n_in = value.n_in()
        match = [s for s in sigs if len(s) == n_in]
        if not match:
            counts = sorted({len(s) for s in sigs})
            raise ValueError(f"{name}: a casadi.Function with {' or '.join(map(str, counts))} inputs is "
                             f"needed, got {n_in}")
        for i, want in enumerate(match[0]):
            check("input", i, value.size1_in(i), value.size2_in(i), want, lab(labels_in, i, "input"))
    if outputs is not None:
        if value.n_out() < len(outputs):
            raise ValueError(f"{name}: a casadi.Function with at least {len(outputs)} outputs is needed, "
                             f"got {value.n_out()}")
        for i, want in enumerate(outputs):
            check("output", i, value.size1_out(i), value.size2_out(i), want, lab(labels_out, i, "output"))
    return value


def instance_not_class(name: str, value: Any, base: type, *, what: str | None = None) -> Any:
    """Check that ``value`` is an instance of ``base``, saying so when the class itself was passed.

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : object
        The value to check.
    base : type
        The accepted base class.
    what : str, optional
        Description for the message (default ``base``'s name).

    Returns
    -------
    object

    Raises
    ------
    TypeError
        For the class instead of an instance (``ocp.Collocation`` for
        ``ocp.Collocation()``) or any other non-instance.
    """
    what = what or f"a {base.__name__} instance"
    if isinstance(value, type):
        if issubclass(value, base):
            raise TypeError(f"{name} must be {what}, got the class {value.__name__} itself; "
                            f"create one: {value.__name__}()")
        raise TypeError(f"{name} must be {what}, got the class {value.__name__}")
    if not isinstance(value, base):
        raise TypeError(f"{name} must be {what}, got {describe(value)}")
    return value


def move_like(name: str, value: Any, *, need_duration: bool = True) -> Any:
    """Check a move or solution handed in: a ``profile`` (callable torque) and a finite ``duration`` > 0.

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : object
        An object with ``.profile`` (a torque profile: callable ``t -> (nu,)``)
        and ``.duration`` [s] (an ``OCPSolution``-like object).
    need_duration : bool, optional
        Whether ``.duration`` must be present.

    Returns
    -------
    float
        The duration [s] (``nan`` when absent and not needed).

    Raises
    ------
    TypeError
        If the object lacks a callable ``profile`` or its duration is not a real number.
    ValueError
        If its duration is NaN, infinite or <= 0.
    """
    profile = getattr(value, "profile", None)
    if profile is None or not callable(profile):
        raise TypeError(f"{name} must have a .profile (a torque profile t -> (nu,)), got {describe(value)}")
    if not hasattr(value, "duration"):
        if need_duration:
            raise TypeError(f"{name} must have a .duration [s], got {describe(value)}")
        return math.nan
    d = value.duration
    if not _is_real_scalar(d):
        raise TypeError(f"{name}.duration must be a real number > 0 [s], got {describe(d)}")
    d = float(d)
    if not (math.isfinite(d) and 0.0 < d <= MAX_TIME):
        raise ValueError(f"{name}.duration must be a finite number > 0 and <= {MAX_TIME:g} [s], got {d!r}")
    return d


def same_arm(name: str, value: Any, reference: Any) -> Any:
    """Check that a model handed in describes the same arm as ``reference`` (same coordinates and inputs).

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : object
        The model to check (anything with ``nx``, ``nu`` and ``state_names``).
    reference : object
        The model it must match.

    Returns
    -------
    object

    Raises
    ------
    TypeError
        If ``value`` has no ``nx``/``nu``.
    ValueError
        If its number of inputs, of states, its state names or its parameters differ.
    """
    for attr in ("nx", "nu"):
        if not isinstance(getattr(value, attr, None), (int, np.integer)):
            raise TypeError(f"{name} must be a model of the arm (with nx, nu), got {describe(value)}")
    if value.nu != reference.nu:
        raise ValueError(f"{name} has nu = {value.nu} torques, the arm has nu = {reference.nu}")
    if value.nx != reference.nx:
        raise ValueError(f"{name} has nx = {value.nx} states, the arm has nx = {reference.nx}")
    a, b = getattr(value, "state_names", None), getattr(reference, "state_names", None)
    if a is not None and b is not None and list(a) != list(b):
        raise ValueError(f"{name} has states {list(a)[:4]}..., the arm has {list(b)[:4]}...: another arm")
    pa, pb = getattr(value, "params", None), getattr(reference, "params", None)
    if pa is not None and pb is not None and pa != pb:
        raise ValueError(f"{name} is a model of another arm (its parameters differ from the arm's, "
                         f"though nx = {value.nx} is the same)")
    return value


#: largest joint angle [rad] accepted (about 160 turns): beyond it sin/cos lose their digits
MAX_ANGLE = 1e3


def angles(name: str, value: Any, n: int) -> np.ndarray:
    """Check ``n`` finite joint angles [rad] (one per joint, ``|angle| <=`` :data:`MAX_ANGLE`).

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : array_like (n,)
        The angles (nothing is broadcast or flattened).
    n : int
        Number of joints.

    Returns
    -------
    numpy.ndarray (n,)
    """
    return real_array(name, value, (n,), low=-MAX_ANGLE, high=MAX_ANGLE,
                      shape_text=f"({n},) (joint angles [rad], one per joint)")


def duration(name: str, value: Any, *, allow_none: bool = False) -> float | None:
    """Check a duration [s]: a real number > 0 and <= :data:`MAX_TIME`.

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : object
        The duration.
    allow_none : bool, optional
        Whether ``None`` is accepted (and returned).

    Returns
    -------
    float or None
    """
    if value is None and allow_none:
        return None
    return real(name, value, low=0.0, low_inclusive=False, high=MAX_TIME)


def provides(name: str, value: Any, attributes: Iterable[str], *, what: str) -> Any:
    """Check that an object handed in has the attributes the receiver reads (duck typing, said clearly).

    Parameters
    ----------
    name : str
        Argument name used in the error message.
    value : object
        The object.
    attributes : iterable of str
        The attributes it must have.
    what : str
        What it must be, for the message (e.g. ``"an ocp.MPC"``).

    Returns
    -------
    object

    Raises
    ------
    TypeError
        If an attribute is missing (or ``value`` is a class).
    """
    if isinstance(value, type):
        raise TypeError(f"{name} must be {what} (an instance), got the class {value.__name__} itself")
    missing = [a for a in attributes if not hasattr(value, a)]
    if missing:
        raise TypeError(f"{name} must be {what}, got {describe(value)} (it has no {', '.join(missing)})")
    return value
