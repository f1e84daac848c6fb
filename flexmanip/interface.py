"""The model interface: what every arm model offers, and its cache of derived functions.

The full finite-element arm (:class:`~flexmanip.FlexibleManipulator`) and its
modal reductions (:func:`~flexmanip.reduce_model`) run through the same
simulator, modal analysis, linearisation, plots and optimiser.
:class:`ManipulatorModel` writes down what those callers use, so that a new
kind of model knows what to provide and a caller knows what it may rely on.
It is a :class:`typing.Protocol`, not a base class: the reductions are
``FlexibleManipulator`` subclasses already.  Asking what a model is goes
through it (``is_reduced``, ``full_model``: what a move is judged on,
``reduction``: the recipe that rebuilds a reduction), never through
``getattr``/``hasattr`` sniffing.

:class:`DerivedCache` (``model.cache``) is the one place where functions
derived from a model are kept: Jacobians, integrators, compiled libraries.
Each is built on first use and lives as long as the model; entries are named
``"<module>.<what>"`` by the module that builds them.
"""

from __future__ import annotations

import threading
from typing import Any, Callable, Protocol, runtime_checkable

import numpy as np

__all__ = ["DerivedCache", "ManipulatorModel"]


class DerivedCache:
    """Functions derived from one model, each built once on first use.

    Keys are strings ``"<module>.<what>"`` (e.g. ``"linearize.fx"``,
    ``"simulate.integrators"``); values are whatever the module builds
    (CasADi functions, a compiled library, a small container of them).
    Thread-safe: concurrent ``get`` calls for the same key build it once (the
    others wait for it); different keys are built concurrently.

    Examples
    --------
    >>> cache = DerivedCache()
    >>> cache.get("demo.answer", lambda: 42)
    42
    >>> cache.get("demo.answer", lambda: 0)        # built once: the factory is not called again
    42
    >>> "demo.answer" in cache, len(cache)
    (True, 1)
    """

    def __init__(self) -> None:
        self._items: dict[str, Any] = {}
        self._lock = threading.Lock()
        self._building: dict[str, threading.RLock] = {}

    def get(self, key: str, factory: Callable[[], Any]) -> Any:
        """The value stored under ``key``, built by ``factory()`` the first time.

        Parameters
        ----------
        key : str
            Name of the entry, ``"<module>.<what>"``.
        factory : callable
            ``() -> value``; called at most once per key (unless it raises:
            then nothing is stored and the next ``get`` tries again).

        Returns
        -------
        object
            The stored value.
        """
        try:
            return self._items[key]                 # the common case: no lock
        except KeyError:
            pass
        with self._lock:
            key_lock = self._building.setdefault(key, threading.RLock())
        with key_lock:                              # one builder per key; other keys are not blocked
            if key in self._items:
                return self._items[key]
            value = factory()
            with self._lock:
                self._items[key] = value
                self._building.pop(key, None)
        return value

    def set(self, key: str, value: Any) -> None:
        """Store (or replace) the entry ``key``.

        Parameters
        ----------
        key : str
            Name of the entry, ``"<module>.<what>"``.
        value : object
            The value to keep.
        """
        with self._lock:
            self._items[key] = value

    def __getitem__(self, key: str) -> Any:
        return self._items[key]

    def __contains__(self, key: object) -> bool:
        return key in self._items

    def __len__(self) -> int:
        return len(self._items)

    def keys(self) -> list[str]:
        """Names of the entries built so far."""
        return list(self._items)

    def clear(self) -> None:
        """Drop every entry (they are rebuilt on next use)."""
        with self._lock:
            self._items.clear()

    def __repr__(self) -> str:
        return f"DerivedCache({sorted(self._items)})"


@runtime_checkable
class ManipulatorModel(Protocol):
    """What every arm model offers: the full arm and its reductions alike.

    :class:`~flexmanip.FlexibleManipulator`, :class:`~flexmanip.ReducedManipulator`
    and the floating-frame reduction all satisfy it
    (``isinstance(model, fm.ManipulatorModel)`` is True).  States are ``x =
    [q, qdot]``, inputs ``u`` the joint torques; every function below is a
    :class:`casadi.Function` of the model's own coordinates.

    ``isinstance`` checks that every member is present; before Python 3.12 it
    does so by reading them, so on a model built with ``compile="auto"`` it
    triggers the compilation that ``compiled`` does on first access.

    Attributes
    ----------
    params : ManipulatorParams
        The arm (for a reduced model, the full arm's parameters).
    nq, nx, nu : int
        Numbers of coordinates, states (``2 nq``) and inputs (one torque per joint).
    coordinate_names, state_names : list of str
        Names of ``q`` and of ``x`` (the coordinate names, then with ``_dot``).
    theta_indices : list of int
        Positions of the shaft angles ``theta_i`` in ``q``.
    psi_indices : list of int
        Positions of the joint torsions ``psi_i`` in ``q`` (empty when they
        are not coordinates of their own).
    elastic_indices : list of list of int
        Per link, positions of its nodal coordinates in ``q`` (empty lists
        when they are not coordinates of their own).
    input_matrix : numpy.ndarray
        ``B`` (nq x nu), generalised force ``Q = B u``.
    ode : casadi.Function
        ``(x, u) -> xdot``.
    mass_matrix : casadi.Function
        ``(q) -> M`` (nq x nq), symmetric positive definite.
    force : casadi.Function
        ``(x, u) -> f`` with ``M(q) qddot = f``.
    energy, kinetic_energy, potential_energy : casadi.Function
        ``(x) -> T + V``, ``T``, ``V``.
    tip_deflection : casadi.Function
        ``(x) -> (N,)`` tip deflection of each link in its hub frame.
    end_effector : casadi.Function
        ``(x) -> (2,)`` XY position of the last tip.
    joint_positions, hub_angles, centerline : casadi.Function
        ``(x) -> (2, N)`` joint axes, ``(N,)`` hub angles, ``(2, K)`` points
        along the deformed arm (the link of each in ``centerline_link``).
    centerline_link : numpy.ndarray
        Link index (0-based) of each ``centerline`` column.
    compiled : object or None
        Compiled simulation functions (:class:`flexmanip.codegen.CompiledModel`), or None.
    build_time : float
        Seconds spent building the model.
    cache : DerivedCache
        The model's functions derived on demand (:class:`DerivedCache`).
    is_reduced : bool
        True for a modal reduction of another model.
    full_model : ManipulatorModel
        The full arm this model stands for (the model itself when not reduced).
    reduction : ReductionRecipe or None
        How to rebuild a reduced model from ``full_model``
        (:meth:`flexmanip.ReductionRecipe.apply`); None for a full model or
        for a reduction of a hand-written basis.
    """

    params: Any
    nq: int
    nx: int
    nu: int
    coordinate_names: list[str]
    state_names: list[str]
    input_matrix: np.ndarray
    ode: Any
    mass_matrix: Any
    force: Any
    energy: Any
    kinetic_energy: Any
    potential_energy: Any
    tip_deflection: Any
    end_effector: Any
    joint_positions: Any
    hub_angles: Any
    centerline: Any
    centerline_link: np.ndarray
    build_time: float
    cache: DerivedCache

    @property
    def theta_indices(self) -> list[int]: ...

    @property
    def psi_indices(self) -> list[int]: ...

    @property
    def elastic_indices(self) -> list[list[int]]: ...

    @property
    def compiled(self) -> Any: ...

    @property
    def is_reduced(self) -> bool: ...

    @property
    def full_model(self) -> "ManipulatorModel": ...

    @property
    def reduction(self) -> Any: ...

    def index(self, name: str) -> int:
        """Position of a coordinate or state name in ``q`` or ``x``.

        Parameters
        ----------
        name : str
            One of ``state_names``.
        """

    def symbols(self) -> dict:
        """The CasADi SX symbols and expressions (``q``, ``qd``, ``u``, ``x``, ``T``, ``V``, ``M``, ``f``, ``Q_damp``)."""

    def rest_state(self, theta: Any = None) -> np.ndarray:
        """State at rest with shaft angles ``theta`` and zero deflections.

        Parameters
        ----------
        theta : array_like of shape (N,), optional
            Shaft angles [rad]; zeros by default.
        """

    def summary(self) -> str:
        """Human-readable description."""
