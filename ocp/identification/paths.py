"""Parameter paths: the names of the arm's parameters that identification estimates.

A path names one field of the frozen parameter dataclasses, the way Python
would reach it: ``"links[0].EI"``, ``"joints[1].stiffness"``,
``"payload.mass"``, ``"gravity"``.  This module reads a path's value, writes
an estimate back (a new :class:`flexmanip.ManipulatorParams`, which round-trips
through TOML), and builds a *view* of the parameters in which the estimated
fields are CasADi symbols, so the model's own Lagrangian
(:meth:`flexmanip.FlexibleManipulator.energies`) gives exact derivatives with
respect to them.  Every estimable field is positive or non-negative, so the
estimation works in ``log`` of the value (positivity for free, and relative
steps).
"""

from __future__ import annotations

import dataclasses
import math
import re
from types import SimpleNamespace
from typing import Any, Sequence

import casadi as ca

import flexmanip as fm
from flexmanip import _validate as _v

__all__ = ["ESTIMABLE", "check_paths", "get_value", "with_values", "symbolic_view"]

#: The fields a path may name, per part of the arm (all enter the Lagrangian as coefficients).
ESTIMABLE = {
    "links": ("EI", "mass_per_length", "hub_inertia", "hub_mass", "rayleigh_mass", "rayleigh_stiffness"),
    "joints": ("stiffness", "shaft_inertia", "damping", "motor_mass"),
    "payload": ("mass", "inertia"),
    "": ("gravity",),
}

_PATH = re.compile(r"^(?:(links|joints)\[(\d+)\]\.(\w+)|(payload)\.(\w+)|(gravity))$")


def _allowed_text(params: fm.ManipulatorParams) -> str:
    n = params.n_links
    return (f"links[i].{{{', '.join(ESTIMABLE['links'])}}}, joints[i].{{{', '.join(ESTIMABLE['joints'])}}} "
            f"(i = 0..{n - 1}), payload.{{{', '.join(ESTIMABLE['payload'])}}}, gravity")


def _parse(params: fm.ManipulatorParams, path: Any) -> tuple[str, int | None, str]:
    """``(part, index, field)`` of a path, or a ValueError naming it and listing the allowed ones."""
    if not isinstance(path, str):
        raise TypeError(f"estimate: a parameter path must be a str such as 'links[0].EI', got {_v.describe(path)}")
    m = _PATH.match(path.replace(" ", ""))
    if m is None:
        raise ValueError(f"estimate: unknown parameter path {path!r}; allowed: {_allowed_text(params)}")
    if m.group(1):
        part, index, name = m.group(1), int(m.group(2)), m.group(3)
        if index >= params.n_links:
            raise ValueError(f"estimate: {path!r} names {part}[{index}], but the arm has {params.n_links} "
                             f"{part} (indices 0..{params.n_links - 1})")
    elif m.group(4):
        part, index, name = "payload", None, m.group(5)
    else:
        part, index, name = "", None, "gravity"
    if name not in ESTIMABLE[part]:
        raise ValueError(f"estimate: unknown parameter path {path!r}; allowed: {_allowed_text(params)}")
    return part, index, name


def _canonical(part: str, index: int | None, name: str) -> str:
    return name if not part else (f"{part}[{index}].{name}" if index is not None else f"{part}.{name}")


def check_paths(params: fm.ManipulatorParams, paths: Any) -> list[str]:
    """Validate the paths to estimate and return them in canonical spelling.

    Parameters
    ----------
    params : flexmanip.ManipulatorParams
        The arm the paths point into.
    paths : sequence of str
        E.g. ``["links[0].EI", "payload.mass"]``; at least one, no repeats.

    Returns
    -------
    list of str

    Raises
    ------
    ValueError
        For an unknown path, an index past the arm, a repeat, a field the
        model does not contain (a rigid link's EI, a rigid joint's
        stiffness or damping) or a value of 0 (its logarithm is the
        estimated quantity: start from a positive guess).
    """
    if isinstance(paths, str) or not isinstance(paths, Sequence) or len(paths) == 0:
        raise TypeError(f"estimate must be a non-empty list of parameter paths such as ['links[0].EI'], "
                        f"got {_v.describe(paths)}")
    out: list[str] = []
    for path in paths:
        part, index, name = _parse(params, path)
        canon = _canonical(part, index, name)
        if canon in out:
            raise ValueError(f"estimate: {canon!r} is listed twice")
        if part == "links" and params.links[index].rigid and name in ("EI", "rayleigh_mass", "rayleigh_stiffness"):
            raise ValueError(f"estimate: {canon!r} cannot be identified: links[{index}] is rigid "
                             f"(n_elements = 0), so the model does not contain it")
        if part == "joints" and params.joints[index].rigid and name in ("stiffness", "damping"):
            raise ValueError(f"estimate: {canon!r} cannot be identified: joints[{index}] is rigid "
                             f"(stiffness = inf); give it a finite starting stiffness")
        if part == "joints" and index == 0 and name == "motor_mass":
            raise ValueError("estimate: 'joints[0].motor_mass' cannot be identified: the first motor is "
                             "fixed to the ground and has no effect on the motion")
        value = get_value(params, canon)
        if not (value > 0.0 and math.isfinite(value)):
            raise ValueError(f"estimate: {canon!r} starts at {value!r}; identification estimates its "
                             f"logarithm, so give a positive, finite starting guess")
        out.append(canon)
    return out


def get_value(params: fm.ManipulatorParams, path: str) -> float:
    """The value of one parameter path in ``params``."""
    part, index, name = _parse(params, path)
    if not part:
        return float(getattr(params, name))
    obj = getattr(params, part)
    return float(getattr(obj[index] if index is not None else obj, name))


def with_values(params: fm.ManipulatorParams, values: dict[str, float]) -> fm.ManipulatorParams:
    """A copy of ``params`` with the fields named by ``values``' paths replaced (validated as usual)."""
    links, joints = list(params.links), list(params.joints)
    payload, top = params.payload, {}
    for path, value in values.items():
        part, index, name = _parse(params, path)
        value = float(value)
        if part == "links":
            links[index] = dataclasses.replace(links[index], **{name: value})
        elif part == "joints":
            joints[index] = dataclasses.replace(joints[index], **{name: value})
        elif part == "payload":
            payload = dataclasses.replace(payload, **{name: value})
        else:
            top[name] = value
    return dataclasses.replace(params, links=tuple(links), joints=tuple(joints), payload=payload, **top)


def symbolic_view(params: fm.ManipulatorParams, values: dict[str, Any]) -> SimpleNamespace:
    """The parameters as plain namespaces with the fields of ``values`` replaced by (symbolic) values.

    What :meth:`flexmanip.FlexibleManipulator.energies` reads; the arm's
    layout (elements, rigid joints) is that of ``params``.
    """
    view = SimpleNamespace(
        links=[SimpleNamespace(**dataclasses.asdict(l)) for l in params.links],
        joints=[SimpleNamespace(**dataclasses.asdict(j)) for j in params.joints],
        payload=SimpleNamespace(**dataclasses.asdict(params.payload)),
        gravity=params.gravity, stiffening=params.stiffening, tip_slope_coupling=params.tip_slope_coupling,
    )
    for path, value in values.items():
        part, index, name = _parse(params, path)
        if not part:
            setattr(view, name, value)
        else:
            obj = getattr(view, part)
            setattr(obj[index] if index is not None else obj, name, value)
    return view


def symbols(paths: Sequence[str]) -> ca.SX:
    """One SX symbol per path (the log-parameters ``phi``; the value is ``exp(phi)``)."""
    return ca.SX.sym("log_p", len(paths))
