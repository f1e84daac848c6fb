"""Joint-torque profiles and prescribed shaft motions.

Every torque profile is a small frozen dataclass with two faces:

* ``profile(t)`` evaluates it at a scalar time and returns an array of shape
  ``(nu,)`` (one torque per joint, N m);
* ``profile.casadi_expr(t_sym)`` returns the same thing as a CasADi ``SX``
  column vector of the symbol ``t_sym``, so the simulator can put the torque
  inside the integrator as a function of time (no Python callbacks).

Scalar amplitudes, values etc. are broadcast to every joint only when ``nu``
is known, i.e. by :func:`as_profile` (``Sine(2.0, 1.0)`` has ``nu = 1`` by
itself; ``as_profile(Sine(2.0, 1.0), t, 2)`` broadcasts it to two joints).

Prescribed motions (:class:`SmoothSpinUp`, :class:`QuinticMove`) give the shaft
angles ``theta(t)`` with their first and second derivatives, for
:func:`flexmanip.simulate_motion`: ``motion(t) -> (theta, theta_dot,
theta_ddot)`` and ``motion.casadi_expr(t_sym)`` likewise.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from . import _validate as _v

__all__ = [
    "TorqueProfile",
    "Sine",
    "Step",
    "Constant",
    "PiecewiseConstant",
    "PiecewiseLinear",
    "PiecewiseCubic",
    "Sampled",
    "as_profile",
    "Motion",
    "SmoothSpinUp",
    "QuinticMove",
]


# --------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------
def _vector(name: str, value: Any) -> np.ndarray:
    """A finite 1-D float array; a scalar (documented: one value for every joint) becomes length 1."""
    arr = _v.real_array(name, value, [(), (None,)],
                        shape_text="a real number or a 1-D sequence (one entry per joint)").reshape(-1)
    if arr.size == 0:
        raise ValueError(f"{name} must not be empty")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr!r}")
    arr.setflags(write=False)
    return arr


def _set(obj: Any, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)


def _common_size(owner: str, **arrays: np.ndarray) -> int:
    sizes = {a.size for a in arrays.values() if a.size != 1}
    if len(sizes) > 1:
        desc = ", ".join(f"{k}: {v.size}" for k, v in arrays.items())
        raise ValueError(f"{owner}: per-joint arrays must have the same length (or length 1), got {desc}")
    return sizes.pop() if sizes else 1


def _broadcast(a: np.ndarray, nu: int) -> np.ndarray:
    return np.broadcast_to(a, (nu,)) if a.size == 1 else a


def _grid(name: str, times: Any) -> np.ndarray:
    tt = _vector(name, times)
    if tt.size >= 2 and not np.all(np.diff(tt) > 0):
        raise ValueError(f"{name} must be strictly increasing")
    return tt


def _table(name: str, values: Any, n: int) -> np.ndarray:
    v = _v.real_array(name, values, [(n, None), (n,)], shape_text=f"(len(times), nu) = ({n}, nu) or ({n},)")
    if v.ndim == 1:                  # documented: (n,) is one joint
        v = v.reshape(-1, 1)
    v.setflags(write=False)
    return v


def _time(t: Any) -> float:
    return _v.real("t", t, allow_inf=True)


class TorqueProfile:
    """Base class of the torque profiles (documentation and ``isinstance``).

    Profiles compare equal when their class and every array field are equal,
    and hash accordingly.
    """

    nu: int

    def _key(self) -> tuple:
        from dataclasses import fields

        return (type(self).__name__,) + tuple(
            (np.asarray(getattr(self, f.name)).shape, np.asarray(getattr(self, f.name)).tolist())
            if isinstance(getattr(self, f.name), np.ndarray) else getattr(self, f.name)
            for f in fields(self) if f.compare)  # type: ignore[arg-type]

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return self._key() == other._key()  # type: ignore[attr-defined]

    def __hash__(self) -> int:
        return hash(repr(self._key()))

    def __call__(self, t: float) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def casadi_expr(self, t: ca.SX) -> ca.SX:  # pragma: no cover - abstract
        raise NotImplementedError

    def broadcast(self, nu: int) -> "TorqueProfile":
        """The same profile for ``nu`` joints (scalar entries repeated).

        Parameters
        ----------
        nu : int
            Number of joints (>= 1).

        Returns
        -------
        TorqueProfile
        """
        nu = _v.integer("nu", nu, low=1)
        if self.nu == nu:
            return self
        if self.nu != 1:
            raise ValueError(f"torque profile has {self.nu} joints, the model has nu = {nu}")
        return self._broadcast(nu)

    def _broadcast(self, nu: int) -> "TorqueProfile":  # pragma: no cover - abstract
        raise NotImplementedError

    def sample(self, t: Any) -> np.ndarray:
        """Values on the times ``t``, shape ``(len(t), nu)``.

        Parameters
        ----------
        t : array_like (n,)
            Times [s].

        Returns
        -------
        numpy.ndarray (n, nu)
        """
        tt = _v.real_array("t", t, (None,), shape_text="(n,) (times [s])")
        return np.array([self(float(tk)) for tk in tt]).reshape(-1, self.nu)


# --------------------------------------------------------------------------
# torque profiles
# --------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Sine(TorqueProfile):
    """``offset + amplitude * sin(2 pi frequency t + phase)`` per joint.

    Parameters
    ----------
    amplitude : float or array_like (nu,)
        Torque amplitude [N m].
    frequency : float or array_like (nu,)
        Frequency [Hz]; >= 0.
    phase : float or array_like (nu,)
        Phase [rad]. Default 0.
    offset : float or array_like (nu,)
        Constant added [N m]. Default 0.
    """

    amplitude: Any
    frequency: Any
    phase: Any = 0.0
    offset: Any = 0.0
    nu: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("amplitude", "frequency", "phase", "offset"):
            _set(self, name, _vector(f"Sine.{name}", getattr(self, name)))
        if np.any(self.frequency < 0):
            raise ValueError(f"Sine.frequency must be >= 0 Hz, got {self.frequency!r}")
        _set(self, "nu", _common_size("Sine", amplitude=self.amplitude, frequency=self.frequency,
                                      phase=self.phase, offset=self.offset))

    def __call__(self, t: float) -> np.ndarray:
        t = _time(t)
        return _broadcast(self.offset + self.amplitude * np.sin(2 * np.pi * self.frequency * t + self.phase),
                          self.nu).astype(float)

    def sample(self, t: Any) -> np.ndarray:
        """Values on the times ``t``, shape ``(len(t), nu)`` (vectorised: simulate samples every run).

        Parameters
        ----------
        t : array_like (n,)
            Times [s].

        Returns
        -------
        numpy.ndarray (n, nu)
        """
        tt = _v.real_array("t", t, (None,), shape_text="(n,) (times [s])").reshape(-1, 1)
        a, f, ph, o = (_broadcast(v, self.nu) for v in (self.amplitude, self.frequency, self.phase, self.offset))
        return (o + a * np.sin(2 * np.pi * f * tt + ph)).astype(float)

    def casadi_expr(self, t: ca.SX) -> ca.SX:
        """The torque as a CasADi expression of the time symbol ``t`` (SX, nu x 1).

        Parameters
        ----------
        t : casadi.SX
            The time symbol.

        Returns
        -------
        casadi.SX (nu, 1)
        """
        a, f, ph, o = (ca.DM(_broadcast(v, self.nu)) for v in (self.amplitude, self.frequency, self.phase, self.offset))
        return o + a * ca.sin(2 * np.pi * f * t + ph)

    def _broadcast(self, nu: int) -> "Sine":
        return Sine(*(_broadcast(v, nu) for v in (self.amplitude, self.frequency, self.phase, self.offset)))


@dataclass(frozen=True, eq=False)
class Step(TorqueProfile):
    """``initial`` before ``time``, ``value`` from ``time`` on.

    Parameters
    ----------
    value : float or array_like (nu,)
        Torque after the step [N m].
    time : float or array_like (nu,)
        Step time [s]. Default 0.
    initial : float or array_like (nu,)
        Torque before the step [N m]. Default 0.
    """

    value: Any
    time: Any = 0.0
    initial: Any = 0.0
    nu: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        for name in ("value", "time", "initial"):
            _set(self, name, _vector(f"Step.{name}", getattr(self, name)))
        _set(self, "nu", _common_size("Step", value=self.value, time=self.time, initial=self.initial))

    def __call__(self, t: float) -> np.ndarray:
        t = _time(t)
        return np.where(t >= _broadcast(self.time, self.nu), _broadcast(self.value, self.nu),
                        _broadcast(self.initial, self.nu)).astype(float)

    def casadi_expr(self, t: ca.SX) -> ca.SX:
        """The torque as a CasADi expression of the time symbol ``t`` (SX, nu x 1).

        Parameters
        ----------
        t : casadi.SX
            The time symbol.

        Returns
        -------
        casadi.SX (nu, 1)
        """
        v, ts, i0 = (ca.DM(_broadcast(a, self.nu)) for a in (self.value, self.time, self.initial))
        return ca.if_else(t >= ts, v, i0)

    def _broadcast(self, nu: int) -> "Step":
        return Step(*(_broadcast(v, nu) for v in (self.value, self.time, self.initial)))


@dataclass(frozen=True, eq=False)
class Constant(TorqueProfile):
    """A constant torque ``value`` [N m] (scalar or per joint).

    Parameters
    ----------
    value : float or array_like (nu,)
        The torque [N m]; a scalar is the same for every joint.
    """

    value: Any
    nu: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _set(self, "value", _vector("Constant.value", self.value))
        _set(self, "nu", self.value.size)

    def __call__(self, t: float) -> np.ndarray:
        _time(t)
        return np.array(self.value, dtype=float)

    def casadi_expr(self, t: ca.SX) -> ca.SX:
        """The torque as a CasADi expression of the time symbol ``t`` (SX, nu x 1).

        Parameters
        ----------
        t : casadi.SX
            The time symbol.

        Returns
        -------
        casadi.SX (nu, 1)
        """
        return ca.SX(ca.DM(self.value)) + 0 * t

    def _broadcast(self, nu: int) -> "Constant":
        return Constant(_broadcast(self.value, nu))


@dataclass(frozen=True, eq=False)
class PiecewiseConstant(TorqueProfile):
    """Values held from each time until the next (zero-order hold).

    Parameters
    ----------
    times : array_like (n,)
        Strictly increasing switching times [s].
    values : array_like (n, nu) or (n,)
        ``values[k]`` applies on ``[times[k], times[k+1])``; ``values[0]``
        before ``times[0]`` and ``values[-1]`` after ``times[-1]``.
    """

    times: Any
    values: Any
    nu: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _set(self, "times", _grid("PiecewiseConstant.times", self.times))
        _set(self, "values", _table("PiecewiseConstant.values", self.values, self.times.size))
        _set(self, "nu", self.values.shape[1])

    def __call__(self, t: float) -> np.ndarray:
        k = int(np.searchsorted(self.times, _time(t), side="right")) - 1
        return np.array(self.values[max(k, 0)], dtype=float)

    def casadi_expr(self, t: ca.SX) -> ca.SX:
        """The torque as a CasADi expression of the time symbol ``t`` (SX, nu x 1).

        Parameters
        ----------
        t : casadi.SX
            The time symbol.

        Returns
        -------
        casadi.SX (nu, 1)
        """
        if self.times.size == 1:
            return ca.SX(ca.DM(self.values[0])) + 0 * t
        br = ca.DM(self.times[1:])
        return ca.vertcat(*[ca.pw_const(t, br, ca.DM(self.values[:, j])) for j in range(self.nu)])

    def _broadcast(self, nu: int) -> "PiecewiseConstant":
        return PiecewiseConstant(self.times, np.repeat(self.values, nu, axis=1))


@dataclass(frozen=True, eq=False)
class PiecewiseLinear(TorqueProfile):
    """Linear interpolation between ``(times[k], values[k])``, held constant outside.

    Parameters
    ----------
    times : array_like (n,)
        Strictly increasing knot times [s].
    values : array_like (n, nu) or (n,)
        Torque at the knots [N m].
    """

    times: Any
    values: Any
    nu: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _set(self, "times", _grid("PiecewiseLinear.times", self.times))
        _set(self, "values", _table("PiecewiseLinear.values", self.values, self.times.size))
        _set(self, "nu", self.values.shape[1])

    def __call__(self, t: float) -> np.ndarray:
        t = _time(t)
        return np.array([np.interp(t, self.times, self.values[:, j]) for j in range(self.nu)])

    def casadi_expr(self, t: ca.SX) -> ca.SX:
        """The torque as a CasADi expression of the time symbol ``t`` (SX, nu x 1).

        Parameters
        ----------
        t : casadi.SX
            The time symbol.

        Returns
        -------
        casadi.SX (nu, 1)
        """
        if self.times.size == 1:
            return ca.SX(ca.DM(self.values[0])) + 0 * t
        tc = ca.fmin(ca.fmax(t, self.times[0]), self.times[-1])   # pw_lin extrapolates: hold instead
        tv = ca.DM(self.times)
        return ca.vertcat(*[ca.pw_lin(tc, tv, ca.DM(self.values[:, j])) for j in range(self.nu)])

    def _broadcast(self, nu: int) -> "PiecewiseLinear":
        return PiecewiseLinear(self.times, np.repeat(self.values, nu, axis=1))


@dataclass(frozen=True, eq=False)
class PiecewiseCubic(TorqueProfile):
    """C1 cubic Hermite interpolation of values and slopes at knots, held constant outside.

    On ``[t_k, t_k+1]`` the torque is the cubic with the given values and
    slopes at both ends (a piecewise quadratic with continuous slope is one
    exactly).  This is the torque :class:`ocp.RestToRest` optimises.

    Parameters
    ----------
    times : array_like (n,)
        Strictly increasing knot times [s].
    values : array_like (n, nu) or (n,)
        Torque at the knots [N m].
    slopes : array_like (n, nu) or (n,)
        Torque rate at the knots [N m/s].
    """

    times: Any
    values: Any
    slopes: Any
    nu: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        _set(self, "times", _grid("PiecewiseCubic.times", self.times))
        _set(self, "values", _table("PiecewiseCubic.values", self.values, self.times.size))
        _set(self, "slopes", _table("PiecewiseCubic.slopes", self.slopes, self.times.size))
        if self.slopes.shape != self.values.shape:
            raise ValueError(f"PiecewiseCubic.slopes must have the shape of values {self.values.shape}, "
                             f"got {self.slopes.shape}")
        _set(self, "nu", self.values.shape[1])

    def _coefficients(self) -> list[np.ndarray]:
        """Per interval, ``c0..c3`` of ``c0 + c1 s + c2 s^2 + c3 s^3`` in ``s = t - t_k`` (each (n-1, nu))."""
        h = np.diff(self.times)[:, None]
        y0, y1 = self.values[:-1], self.values[1:]
        m0, m1 = self.slopes[:-1], self.slopes[1:]
        c2 = (3 * (y1 - y0) / h - 2 * m0 - m1) / h
        c3 = (m0 + m1 - 2 * (y1 - y0) / h) / h**2
        return [y0, m0, c2, c3]

    def __call__(self, t: float) -> np.ndarray:
        t = _time(t)
        tv = self.times
        if tv.size == 1 or t <= tv[0]:
            return self.values[0].copy()
        if t >= tv[-1]:
            return self.values[-1].copy()
        k = min(int(np.searchsorted(tv, t, side="right")) - 1, tv.size - 2)
        s_ = float(t) - tv[k]
        c = self._coefficients()
        return c[0][k] + s_ * (c[1][k] + s_ * (c[2][k] + s_ * c[3][k]))

    def sample(self, t: Any) -> np.ndarray:
        """Values on the times ``t``, shape ``(len(t), nu)`` (vectorised: tables of many samples).

        Parameters
        ----------
        t : array_like (n,)
            Times [s].

        Returns
        -------
        numpy.ndarray (n, nu)
        """
        tt = _v.real_array("t", t, (None,), shape_text="(n,) (times [s])")
        tv = self.times
        if tv.size == 1:
            return np.repeat(self.values[:1], tt.size, axis=0)
        k = np.clip(np.searchsorted(tv, tt, side="right") - 1, 0, tv.size - 2)
        s_ = (np.clip(tt, tv[0], tv[-1]) - tv[k])[:, None]
        c = self._coefficients()
        return c[0][k] + s_ * (c[1][k] + s_ * (c[2][k] + s_ * c[3][k]))

    def casadi_expr(self, t: ca.SX) -> ca.SX:
        """The torque as a CasADi expression of the time symbol ``t`` (SX, nu x 1).

        Parameters
        ----------
        t : casadi.SX
            The time symbol.

        Returns
        -------
        casadi.SX (nu, 1)
        """
        tv = self.times
        if tv.size == 1:
            return ca.SX(ca.DM(self.values[0])) + 0 * t
        tc = ca.fmin(ca.fmax(t, tv[0]), tv[-1])
        c = self._coefficients()
        # the interval's coefficients by a piecewise-constant lookup (the last knot belongs to the last interval)
        br = ca.DM(tv[1:-1])

        def lookup(vals: np.ndarray) -> ca.SX:
            return ca.pw_const(tc, br, ca.DM(vals)) if tv.size > 2 else ca.SX(float(vals[0]))

        s_ = tc - lookup(tv[:-1])
        out = []
        for j in range(self.nu):
            a0, a1, a2, a3 = (lookup(ci[:, j]) for ci in c)
            out.append(a0 + s_ * (a1 + s_ * (a2 + s_ * a3)))
        return ca.vertcat(*out)

    def _broadcast(self, nu: int) -> "PiecewiseCubic":
        return PiecewiseCubic(self.times, np.repeat(self.values, nu, axis=1), np.repeat(self.slopes, nu, axis=1))


@dataclass(frozen=True, eq=False)
class Sampled(PiecewiseConstant):
    """A Python callable sampled on a grid and held piecewise-constant.

    Made by :func:`as_profile` for a plain callable; ``source`` keeps the
    callable for reference.
    """

    source: Any = None


def has_expression(torque: Any) -> bool:
    """Whether ``torque`` gives its values as a CasADi expression (a profile class with ``casadi_expr``).

    Parameters
    ----------
    torque : object
        A profile, a callable or anything else.

    Returns
    -------
    bool
        True for a :class:`TorqueProfile` whose class defines ``casadi_expr``
        (every profile of this module); False for plain callables and for
        profile classes with ``__call__`` only (those are sampled).
    """
    method = getattr(type(torque), "casadi_expr", None)
    return isinstance(torque, TorqueProfile) and method is not TorqueProfile.casadi_expr


def as_profile(
    torque: Any, t: Any, nu: int, hold: str = "constant"
) -> TorqueProfile:
    """Turn a torque specification into a profile with ``nu`` joints.

    Parameters
    ----------
    torque : TorqueProfile, callable, array_like or None
        * a profile: returned (scalar entries broadcast to ``nu`` joints);
        * ``None`` or a scalar: a constant torque (``None`` = zero);
        * an array of shape ``(nu,)`` (when ``len(t) != nu``): a constant
          torque per joint;
        * an array of shape ``(len(t), nu)`` (or ``(len(t),)`` when
          ``nu == 1``): values on the grid ``t``, held piecewise-constant
          (``hold="constant"``: ``torque[k]`` on ``[t[k], t[k+1])``) or
          interpolated linearly (``hold="linear"``);
        * a callable ``t -> (nu,)`` (a profile class without ``casadi_expr``
          too): evaluated on the grid ``t`` and then treated like an array
          (sample-and-hold by default). Use ``hold="linear"`` for smooth
          functions, or write a profile class with a ``casadi_expr`` to
          integrate it exactly.
    t : array_like (n,)
        The simulation's output grid.
    nu : int
        Number of joints.
    hold : {"constant", "linear"}
        Interpolation of arrays and sampled callables.

    Returns
    -------
    TorqueProfile
    """
    hold = _v.choice("hold", hold, ("constant", "linear"))
    tt = _v.times("t", t, min_size=1)
    nu = _v.integer("nu", nu, low=1)
    if torque is None:
        return Constant(np.zeros(nu))
    if has_expression(torque):
        return torque.broadcast(nu)
    if callable(torque):                 # a profile class without casadi_expr is a callable too
        rows = []
        for tk in tt:
            try:
                out = torque(float(tk))
            except (TypeError, ValueError) as exc:
                raise TypeError(f"torque callable must return {nu} numbers for a time t, failed at t={tk}: {exc}") from None
            # NaN/inf allowed: the simulator stops there with status "nan_input"
            val = _v.real_array(f"torque callable's value at t={tk}", out, [(nu,), ()] if nu > 1 else [(1,), ()],
                                finite=False, allow_nan=True, shape_text=f"({nu},) (nu) or a scalar for every joint")
            rows.append(np.broadcast_to(val.reshape(-1), (nu,)))
        values = np.array(rows)
        return _array_profile(tt, values, hold, source=torque)
    if isinstance(torque, (str, bytes)):
        raise TypeError("torque must be a profile, a callable t -> (nu,), an array of shape (len(t), nu) "
                        f"or None, got the string {torque!r}")
    if np.ndim(torque) == 0 and not isinstance(torque, (list, tuple)):
        return Constant(np.full(nu, _v.real("torque", torque)))
    shapes = [(tt.size, nu)] + ([(tt.size,)] if nu == 1 else []) + ([(nu,)] if tt.size != nu else [])
    values = _v.real_array("torque", torque, shapes, finite=False, allow_nan=True,
                           shape_text=f"(len(t), nu) = ({tt.size}, {nu})"
                                      + (f" or ({nu},) (a constant per joint)" if tt.size != nu else ""))
    if values.ndim == 1 and nu == 1 and values.size == tt.size:
        values = values.reshape(-1, 1)
    elif values.ndim == 1:
        return Constant(values)
    return _array_profile(tt, values, hold)


def _array_profile(tt: np.ndarray, values: np.ndarray, hold: str, source: Any = None) -> TorqueProfile:
    # NaN rows are allowed here: the simulator stops at the first of them.
    cls = PiecewiseLinear if hold == "linear" else PiecewiseConstant
    prof = cls.__new__(cls)
    _set(prof, "times", tt.copy())
    v = values.astype(float).copy()
    v.setflags(write=False)
    _set(prof, "values", v)
    _set(prof, "nu", values.shape[1])
    if source is not None and cls is PiecewiseConstant:
        s = Sampled.__new__(Sampled)
        for k in ("times", "values", "nu"):
            _set(s, k, getattr(prof, k))
        _set(s, "source", source)
        return s
    return prof


# --------------------------------------------------------------------------
# prescribed motions
# --------------------------------------------------------------------------
class Motion:
    """Base class of prescribed shaft motions.

    ``motion(t) -> (theta, theta_dot, theta_ddot)``, each of shape ``(N,)``;
    ``motion.casadi_expr(t_sym)`` returns the three as CasADi ``SX``.
    """

    n: int

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        th, thd, thdd = (np.asarray(v, dtype=float).reshape(-1) for v in self.function()(_time(t)))
        return th, thd, thdd

    def function(self) -> ca.Function:
        """The motion as a CasADi Function ``t -> (theta, theta_dot, theta_ddot)`` (cached)."""
        f = self.__dict__.get("_function")
        if f is None:
            ts = ca.SX.sym("t")
            f = ca.Function("motion", [ts], list(self.casadi_expr(ts)), ["t"], ["theta", "theta_dot", "theta_ddot"])
            object.__setattr__(self, "_function", f)   # cache on a frozen dataclass
        return f

    def casadi_expr(self, t: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:  # pragma: no cover - abstract
        raise NotImplementedError


@dataclass(frozen=True)
class SmoothSpinUp(Motion):
    """The Kane–Ryan–Banerjee (1987) spin-up of joint ``joint``.

    ``Omega(t) = (omega_s / T_s) (t - T_s / (2 pi) sin(2 pi t / T_s))`` for
    ``0 <= t < T_s``, then ``omega_s`` (at rest before ``t = 0``); the angle
    is its integral, the other joints stay at ``theta0``.

    Parameters
    ----------
    omega_s : float
        Final spin rate [rad/s].
    T_s : float
        Spin-up time [s]; > 0.
    n_joints : int
        Number of joints N of the model. Default 1.
    joint : int
        Index (0-based) of the spinning joint. Default 0.
    theta0 : float or array_like (N,)
        Angles at t = 0 [rad]. Default 0.
    """

    omega_s: float
    T_s: float
    n_joints: int = 1
    joint: int = 0
    theta0: Any = 0.0

    def __post_init__(self) -> None:
        _set(self, "omega_s", _v.real("SmoothSpinUp.omega_s", self.omega_s))
        _set(self, "T_s", _v.positive("SmoothSpinUp.T_s", self.T_s))
        _set(self, "n_joints", _v.integer("SmoothSpinUp.n_joints", self.n_joints, low=1))
        _set(self, "joint", _v.integer("SmoothSpinUp.joint", self.joint, low=0, high=self.n_joints - 1))
        th0 = _vector("SmoothSpinUp.theta0", self.theta0)
        if th0.size not in (1, int(self.n_joints)):
            raise ValueError(f"SmoothSpinUp.theta0 must have 1 or n_joints = {self.n_joints} entries")
        _set(self, "theta0", tuple(_broadcast(th0, int(self.n_joints)).tolist()))

    @property
    def n(self) -> int:  # type: ignore[override]
        return int(self.n_joints)

    def casadi_expr(self, t: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """``(theta, theta_dot, theta_ddot)`` as CasADi expressions of the time symbol ``t`` (SX, N x 1 each).

        Parameters
        ----------
        t : casadi.SX
            The time symbol.

        Returns
        -------
        tuple of casadi.SX
        """
        ws, Ts = float(self.omega_s), float(self.T_s)
        w = 2 * np.pi / Ts
        # during spin-up (t < T_s) and after it
        ang_a = ws / Ts * (t**2 / 2 + (ca.cos(w * t) - 1) / w**2)
        rate_a = ws / Ts * (t - ca.sin(w * t) / w)
        acc_a = ws / Ts * (1 - ca.cos(w * t))
        ang_b = ws * Ts / 2 + ws * (t - Ts)
        up = t < Ts
        ang = ca.if_else(up, ang_a, ang_b)
        rate = ca.if_else(up, rate_a, ws)
        acc = ca.if_else(up, acc_a, 0.0)
        # before t = 0 the joint rests at theta0 (the formulas above are odd in t and would spin it backwards)
        before = t < 0
        ang, rate, acc = (ca.if_else(before, 0.0, v) for v in (ang, rate, acc))
        return _embed(self, ang, rate, acc)


@dataclass(frozen=True)
class QuinticMove(Motion):
    """Rest-to-rest quintic move of every joint from ``start`` to ``end``.

    ``theta = start + (end - start) s(tau)``, ``s = 10 tau^3 - 15 tau^4 + 6 tau^5``,
    ``tau = (t - t0) / duration`` clipped to [0, 1]: zero rate and
    acceleration at both ends.

    Parameters
    ----------
    start, end : float or array_like (N,)
        Initial and final shaft angles [rad].
    duration : float
        Move time [s]; > 0.
    t0 : float
        Start time [s]. Default 0.
    """

    start: Any
    end: Any
    duration: float
    t0: float = 0.0

    def __post_init__(self) -> None:
        a = _vector("QuinticMove.start", self.start)
        b = _vector("QuinticMove.end", self.end)
        n = _common_size("QuinticMove", start=a, end=b)
        _set(self, "duration", _v.positive("QuinticMove.duration", self.duration))
        _set(self, "t0", _v.real("QuinticMove.t0", self.t0))
        _set(self, "start", tuple(_broadcast(a, n).tolist()))
        _set(self, "end", tuple(_broadcast(b, n).tolist()))

    @property
    def n(self) -> int:  # type: ignore[override]
        return len(self.start)

    def casadi_expr(self, t: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
        """``(theta, theta_dot, theta_ddot)`` as CasADi expressions of the time symbol ``t`` (SX, N x 1 each).

        Parameters
        ----------
        t : casadi.SX
            The time symbol.

        Returns
        -------
        tuple of casadi.SX
        """
        T = float(self.duration)
        tau = ca.fmin(ca.fmax((t - self.t0) / T, 0.0), 1.0)
        inside = ca.logic_and(t > self.t0, t < self.t0 + T)
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        sd = ca.if_else(inside, (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / T, 0.0)
        sdd = ca.if_else(inside, (60 * tau - 180 * tau**2 + 120 * tau**3) / T**2, 0.0)
        a, d = ca.DM(self.start), ca.DM(self.end) - ca.DM(self.start)
        return a + d * s, d * sd, d * sdd


def _embed(m: SmoothSpinUp, ang: ca.SX, rate: ca.SX, acc: ca.SX) -> tuple[ca.SX, ca.SX, ca.SX]:
    n = m.n
    th = [ca.SX(v) for v in m.theta0]
    thd = [ca.SX(0.0)] * n
    thdd = [ca.SX(0.0)] * n
    j = int(m.joint)
    th[j] = th[j] + ang
    thd[j], thdd[j] = rate, acc
    return ca.vertcat(*th), ca.vertcat(*thd), ca.vertcat(*thdd)
