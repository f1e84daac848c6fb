"""Physical parameters of a planar flexible manipulator.

All parameter sets are frozen dataclasses, validated on construction, so a
model can never be built from an inconsistent description.  Change a field with
:func:`dataclasses.replace`; read and write them as TOML with
:meth:`ManipulatorParams.from_toml` and :meth:`ManipulatorParams.to_toml`.

SI units throughout.  Every physical field has a plausible range
(:data:`RANGES`, also in each class's docstring); a value outside it is
refused with the field's name, before it can overflow the model's matrices.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import Any, BinaryIO, Iterable, Mapping

from . import _validate as _v

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

__all__ = ["LinkParams", "JointParams", "Payload", "ManipulatorParams"]


# --------------------------------------------------------------------------
# validation helpers
# --------------------------------------------------------------------------
#: Plausible range of every physical field, ``(low, high, unit)``: a value outside it is almost surely a
#: unit mistake (mm for m, g for kg) and would make the model's matrices overflow or lose all digits, so it
#: is refused with the field's name.  ``low`` is exclusive for the fields that must be > 0 (see
#: :data:`_POSITIVE`), inclusive otherwise; ``JointParams.stiffness`` also takes ``math.inf`` (rigid).
RANGES: dict[str, tuple[float, float, str]] = {
    "LinkParams.length": (1e-4, 1e3, "m"),
    "LinkParams.mass_per_length": (0.0, 1e5, "kg/m"),
    "LinkParams.EI": (0.0, 1e20, "N m^2"),
    "LinkParams.n_elements": (0, 200, ""),
    "LinkParams.hub_radius": (0.0, 10.0, "m"),
    "LinkParams.hub_inertia": (0.0, 1e6, "kg m^2"),
    "LinkParams.hub_mass": (0.0, 1e6, "kg"),
    "LinkParams.rayleigh_mass": (0.0, 1e4, "1/s"),
    "LinkParams.rayleigh_stiffness": (0.0, 1.0, "s"),
    "JointParams.stiffness": (0.0, 1e20, "N m/rad"),
    "JointParams.shaft_inertia": (0.0, 1e6, "kg m^2"),
    "JointParams.damping": (0.0, 1e9, "N m s/rad"),
    "JointParams.motor_mass": (0.0, 1e6, "kg"),
    "Payload.mass": (0.0, 1e6, "kg"),
    "Payload.inertia": (0.0, 1e6, "kg m^2"),
    "ManipulatorParams.gravity": (-1e3, 1e3, "m/s^2"),
    "ManipulatorParams.n_links": (1, 100, ""),
}
_POSITIVE = {"LinkParams.mass_per_length", "LinkParams.EI", "JointParams.stiffness"}


def _field(owner: str, name: str, value: Any, *, allow_inf: bool = False) -> float:
    """A physical field checked against :data:`RANGES` (Python and numpy reals; never bool, str, complex, NaN)."""
    key = f"{owner}.{name}"
    low, high, unit = RANGES[key]
    v = _v.real(key, value, allow_inf=allow_inf)
    if allow_inf and v == math.inf:
        return v
    if not _in_range(v, low, high, key not in _POSITIVE):
        lo = (">" if key in _POSITIVE else ">=") + f" {low:g}"
        inf = " (or math.inf for a rigid joint)" if allow_inf else ""
        raise ValueError(f"{key} must be {lo} and <= {high:g}{' ' + unit if unit else ''}{inf}, the plausible "
                         f"range (flexmanip.params.RANGES), got {v!r}")
    return v


def _in_range(v: float, low: float, high: float, low_inclusive: bool) -> bool:
    return (v >= low if low_inclusive else v > low) and v <= high


def _set(obj: Any, name: str, value: Any) -> None:
    object.__setattr__(obj, name, value)  # frozen dataclass: normalise in place


# --------------------------------------------------------------------------
# parameter sets
# --------------------------------------------------------------------------
@dataclass(frozen=True)
class LinkParams:
    """One flexible link and the hub it is clamped to.

    The link is a uniform Euler–Bernoulli beam clamped radially to a rigid hub
    at radius ``hub_radius``; it is inextensible and discretised by
    ``n_elements`` Hermite-cubic elements (``0`` makes it rigid).

    Parameters
    ----------
    length : float
        Beam length L [m], from the hub rim to the tip; 1e-4 to 1e3.
    mass_per_length : float
        Mass per unit length rho [kg/m]; > 0 and <= 1e5.
    EI : float
        Flexural rigidity [N m^2]; > 0 and <= 1e20.
    n_elements : int
        Number of finite elements, 0 to 200; 0 means a rigid link. Default 2.
    hub_radius : float
        Radius r_h of the hub the beam is clamped to [m]; 0 to 10. Default 0.
    hub_inertia : float
        Rotary inertia J_h of the hub about its axis [kg m^2]; 0 to 1e6. Default 0.
    hub_mass : float
        Mass of the hub [kg]; 0 to 1e6.  Matters only for links after the first,
        whose hubs translate.  The paper gives none.  Default 0.
    rayleigh_mass : float
        Mass-proportional structural damping coefficient alpha [1/s]; 0 to 1e4.
    rayleigh_stiffness : float
        Stiffness-proportional structural damping coefficient beta [s]; 0 to 1.
        The structural damping force on the link's nodal coordinates is
        ``-(alpha M_beam + beta K_beam) qdot``.
    """

    length: float
    mass_per_length: float
    EI: float
    n_elements: int = 2
    hub_radius: float = 0.0
    hub_inertia: float = 0.0
    hub_mass: float = 0.0
    rayleigh_mass: float = 0.0
    rayleigh_stiffness: float = 0.0

    def __post_init__(self) -> None:
        o = "LinkParams"
        for name in ("length", "mass_per_length", "EI", "hub_radius", "hub_inertia", "hub_mass",
                     "rayleigh_mass", "rayleigh_stiffness"):
            _set(self, name, _field(o, name, getattr(self, name)))
        low, high, _ = RANGES["LinkParams.n_elements"]
        _set(self, "n_elements", _v.integer(f"{o}.n_elements", self.n_elements, low=int(low), high=int(high)))

    @property
    def rigid(self) -> bool:
        """True when the link has no elastic coordinates (``n_elements == 0``)."""
        return self.n_elements == 0


@dataclass(frozen=True)
class JointParams:
    """One joint: motor shaft, torsional spring to the hub, motor mass.

    Parameters
    ----------
    stiffness : float
        Torsional stiffness k_t between the motor shaft and the hub
        [N m/rad]; > 0 and <= 1e20, or ``math.inf`` for a rigid joint (no torsional
        coordinate). Default ``inf``.
    shaft_inertia : float
        Rotary inertia J_s of the motor shaft (rotor) [kg m^2]; 0 to 1e6.
    damping : float
        Viscous damping of the torsional spring [N m s/rad]; 0 to 1e9. Ignored
        for a rigid joint.
    motor_mass : float
        Lumped mass of this joint's motor [kg], placed at the joint; 0 to 1e6.
        For joints after the first it sits at the previous link's tip. The
        first joint is fixed to the ground, so its motor mass has no effect.
    """

    stiffness: float = math.inf
    shaft_inertia: float = 0.0
    damping: float = 0.0
    motor_mass: float = 0.0

    def __post_init__(self) -> None:
        o = "JointParams"
        _set(self, "stiffness", _field(o, "stiffness", self.stiffness, allow_inf=True))
        for name in ("shaft_inertia", "damping", "motor_mass"):
            _set(self, name, _field(o, name, getattr(self, name)))

    @property
    def rigid(self) -> bool:
        """True when the joint has no torsional coordinate (infinite stiffness)."""
        return self.stiffness == math.inf


@dataclass(frozen=True)
class Payload:
    """Payload at the tip of the last link.

    Its centroid is at the tip and it turns with the tip's slope (paper eq. 20).

    Parameters
    ----------
    mass : float
        Payload mass m_L [kg]; 0 to 1e6. Default 0.
    inertia : float
        Rotary inertia J_L about its centroid [kg m^2]; 0 to 1e6. Default 0.
    """

    mass: float = 0.0
    inertia: float = 0.0

    def __post_init__(self) -> None:
        for name in ("mass", "inertia"):
            _set(self, name, _field("Payload", name, getattr(self, name)))


@dataclass(frozen=True)
class ManipulatorParams:
    """A planar serial arm of ``N = len(links)`` flexible links.

    Parameters
    ----------
    links : sequence of LinkParams
        The links, base first; 1 to 100.
    joints : sequence of JointParams
        One joint per link, ``joints[i]`` drives ``links[i]``.
    payload : Payload
        Payload at the last tip. Default: none.
    gravity : float
        Gravitational acceleration along -Y [m/s^2]; -1e3 to 1e3. 0 means the arm
        moves in a horizontal plane. Default 9.81.
    stiffening : bool
        Include the axial-shortening (geometric) stiffening. Default True.
        The foreshortening ``-1/2 int (w')^2`` is built into the kinematics,
        so centrifugal and gravity axial loads of everything distal come out
        of T and V by themselves (see the README's *Model* section).
    tip_slope_coupling : bool
        When True (default) the frame of joint i+1 turns with the slope of
        link i's tip, where its motor stator is clamped. False reproduces the
        paper's printed kinematics (eq. 4), which omit that slope.
    """

    links: tuple[LinkParams, ...]
    joints: tuple[JointParams, ...]
    payload: Payload = field(default_factory=Payload)
    gravity: float = 9.81
    stiffening: bool = True
    tip_slope_coupling: bool = True

    def __post_init__(self) -> None:
        o = "ManipulatorParams"
        # a str or a dict is iterable too, but never a sequence of parameter sets
        seq = (list, tuple)
        links = tuple(self.links) if isinstance(self.links, seq) else self.links
        joints = tuple(self.joints) if isinstance(self.joints, seq) else self.joints
        if not isinstance(links, tuple) or len(links) == 0:
            raise ValueError(f"{o}.links must be a non-empty sequence of LinkParams")
        for i, link in enumerate(links):
            if not isinstance(link, LinkParams):
                raise TypeError(f"{o}.links[{i}] must be a LinkParams, got {type(link).__name__}")
        if not isinstance(joints, tuple):
            raise TypeError(f"{o}.joints must be a sequence of JointParams")
        for i, joint in enumerate(joints):
            if not isinstance(joint, JointParams):
                raise TypeError(f"{o}.joints[{i}] must be a JointParams, got {type(joint).__name__}")
        if len(joints) != len(links):
            raise ValueError(
                f"{o}: len(joints) must equal len(links) (one joint per link), "
                f"got {len(joints)} joints for {len(links)} links"
            )
        if not isinstance(self.payload, Payload):
            raise TypeError(f"{o}.payload must be a Payload, got {type(self.payload).__name__}")
        for name in ("stiffening", "tip_slope_coupling"):
            _set(self, name, _v.boolean(f"{o}.{name}", getattr(self, name)))
        _set(self, "links", links)
        _set(self, "joints", joints)
        low, high, _ = RANGES["ManipulatorParams.n_links"]
        if len(links) > high:
            raise ValueError(f"{o}.links: at most {high:g} links (the plausible range), got {len(links)}")
        _set(self, "gravity", _field(o, "gravity", self.gravity))

    # ------------------------------------------------------------------
    @property
    def n_links(self) -> int:
        """Number of links N."""
        return len(self.links)

    @classmethod
    def paper(cls, payload: bool = False, n_elements: int = 2) -> "ManipulatorParams":
        """Table 1 of Nahvi & Ahmadi: the two-link arm of the seed paper.

        Parameters
        ----------
        payload : bool
            Include the paper's payload (m_L = 0.5 kg, J_L = 1.6e-3 kg m^2).
        n_elements : int
            Elements per link; the paper uses 2.

        Returns
        -------
        ManipulatorParams
            Two identical links (L = 0.5 m, rho = 1.4 kg/m, EI = 270 N m^2,
            hub radius 0.05 m, J_h = 4e-3 kg m^2) and joints
            (k_t = 33000 N m/rad, J_s = 11e-3 kg m^2), gravity 9.81 m/s^2.
        """
        payload = _v.boolean("payload", payload)
        n_elements = _v.integer("n_elements", n_elements, low=0)
        link = LinkParams(
            length=0.5, mass_per_length=1.4, EI=270.0, n_elements=n_elements,
            hub_radius=0.05, hub_inertia=4e-3,
        )
        joint = JointParams(stiffness=33000.0, shaft_inertia=11e-3)
        load = Payload(mass=0.5, inertia=1.6e-3) if payload else Payload()
        return cls(links=(link, link), joints=(joint, joint), payload=load)

    @classmethod
    def uniform(
        cls,
        n_links: int,
        link: LinkParams,
        joint: JointParams,
        payload: Payload | None = None,
        **options: Any,
    ) -> "ManipulatorParams":
        """An arm of ``n_links`` identical links and joints.

        Parameters
        ----------
        n_links : int
            Number of links, >= 1.
        link, joint : LinkParams, JointParams
            Parameters repeated for every link and joint.
        payload : Payload, optional
            Payload at the last tip; none by default.
        **options
            Further ``ManipulatorParams`` fields (``gravity``, ...).
        """
        n_links = _v.integer("n_links", n_links, low=1)
        _v.instance("link", link, LinkParams)
        _v.instance("joint", joint, JointParams)
        if payload is not None:
            _v.instance("payload", payload, Payload, what="a Payload or None")
        _check_changes("ManipulatorParams.uniform", options, ("gravity", "stiffening", "tip_slope_coupling"))
        return cls(
            links=(link,) * n_links, joints=(joint,) * n_links,
            payload=payload if payload is not None else Payload(), **options,
        )

    def with_links(self, **changes: Any) -> "ManipulatorParams":
        """Copy with the same field changes applied to every link.

        Example: ``p.with_links(n_elements=8)``.

        Parameters
        ----------
        **changes
            :class:`LinkParams` fields and their new values; an unknown
            field is a ``TypeError`` listing the allowed ones.

        Returns
        -------
        ManipulatorParams
        """
        _check_changes("with_links", changes, [f.name for f in fields(LinkParams)])
        return dataclasses.replace(
            self, links=tuple(dataclasses.replace(l, **changes) for l in self.links)
        )

    def with_joints(self, **changes: Any) -> "ManipulatorParams":
        """Copy with the same field changes applied to every joint.

        Example: ``p.with_joints(stiffness=math.inf)`` makes every joint rigid.

        Parameters
        ----------
        **changes
            :class:`JointParams` fields and their new values; an unknown
            field is a ``TypeError`` listing the allowed ones.

        Returns
        -------
        ManipulatorParams
        """
        _check_changes("with_joints", changes, [f.name for f in fields(JointParams)])
        return dataclasses.replace(
            self, joints=tuple(dataclasses.replace(j, **changes) for j in self.joints)
        )

    # ------------------------------------------------------------------
    # dictionaries and TOML
    # ------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain nested dictionary (the TOML layout)."""
        return {
            "gravity": self.gravity,
            "stiffening": self.stiffening,
            "tip_slope_coupling": self.tip_slope_coupling,
            "payload": dataclasses.asdict(self.payload),
            "links": [dataclasses.asdict(l) for l in self.links],
            "joints": [dataclasses.asdict(j) for j in self.joints],
        }

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> "ManipulatorParams":
        """Inverse of :meth:`to_dict`; unknown keys raise ``ValueError``.

        Parameters
        ----------
        data : mapping
            The TOML layout: ``gravity``, ``stiffening``, ``tip_slope_coupling``,
            a ``payload`` table and lists of ``links`` and ``joints`` tables.

        Returns
        -------
        ManipulatorParams
        """
        if not isinstance(data, Mapping):
            raise TypeError(f"data must be a mapping (the TOML layout), got {_v.describe(data)}")
        data = dict(data)
        allowed = {f.name for f in fields(cls)}
        unknown = set(data) - allowed
        if unknown:
            raise ValueError(f"unknown ManipulatorParams keys {sorted(unknown)}; allowed: {sorted(allowed)}")
        for key in ("links", "joints"):
            if key not in data:
                raise ValueError(f"ManipulatorParams needs '{key}' (a list of tables)")
        for key in ("links", "joints"):
            if not isinstance(data[key], (list, tuple)):
                raise ValueError(f"ManipulatorParams '{key}' must be a list of tables, got {_v.describe(data[key])}")
        data["links"] = tuple(_build(LinkParams, d, f"links[{i}]") for i, d in enumerate(data["links"]))
        data["joints"] = tuple(_build(JointParams, d, f"joints[{i}]") for i, d in enumerate(data["joints"]))
        if "payload" in data:
            data["payload"] = _build(Payload, data["payload"], "payload")
        return cls(**data)

    def to_toml(self, path: str | Path | None = None) -> str:
        """Write the parameters as TOML; return the text.

        Parameters
        ----------
        path : str or pathlib.Path, optional
            File to write; when None only the text is returned.

        Floats are written with Python's shortest round-trip representation,
        so ``from_toml(to_toml())`` reproduces the parameters exactly.
        """
        d = self.to_dict()
        lines = [f"{k} = {_toml_value(d[k])}" for k in ("gravity", "stiffening", "tip_slope_coupling")]
        lines += ["", "[payload]"] + [f"{k} = {_toml_value(v)}" for k, v in d["payload"].items()]
        for table in ("links", "joints"):
            for entry in d[table]:
                lines += ["", f"[[{table}]]"] + [f"{k} = {_toml_value(v)}" for k, v in entry.items()]
        text = "\n".join(lines) + "\n"
        if path is not None:
            Path(_v.path_like("path", path)).write_text(text)
        return text

    @classmethod
    def from_toml(cls, path: "str | os.PathLike[str] | BinaryIO") -> "ManipulatorParams":
        """Read parameters written by :meth:`to_toml` (or by hand).

        Parameters
        ----------
        path : str, os.PathLike or binary file object
            The TOML file, or a file opened in binary mode.  An integer (a
            file descriptor) is refused: ``open(1)`` would read, and then
            close, the caller's stdout.

        Returns
        -------
        ManipulatorParams

        Raises
        ------
        flexmanip.ParamsFileError
            (a ``ValueError``) when the file is not UTF-8 TOML or does not
            describe valid parameters; the message names the file.
        FileNotFoundError
            If there is no such file.
        """
        from .errors import ParamsFileError

        if hasattr(path, "read") and not isinstance(path, (str, os.PathLike)):
            name = getattr(path, "name", "<file object>")
            raw = path.read()
            if not isinstance(raw, bytes):
                raise TypeError(f"path: a file object must be opened in binary mode ('rb'), got text from {name!r}")
        else:
            name = _v.path_like("path", path)
            if os.path.isdir(name):
                raise ParamsFileError(name, "is a directory, not a TOML file")
            with open(name, "rb") as fh:
                raw = fh.read()
        try:
            data = tomllib.loads(raw.decode("utf-8"))
        except UnicodeDecodeError:
            raise ParamsFileError(name, "not a UTF-8 text file (TOML)") from None
        except tomllib.TOMLDecodeError as exc:
            raise ParamsFileError(name, f"not valid TOML: {exc}") from None
        try:
            return cls.from_dict(data)
        except (TypeError, ValueError) as exc:
            raise ParamsFileError(name, f"not valid manipulator parameters: {exc}") from None


def _check_changes(where: str, changes: Mapping[str, Any], allowed: Iterable[str]) -> None:
    unknown = sorted(set(changes) - set(allowed))
    if unknown:
        raise TypeError(f"{where}: unknown field(s) {unknown}; allowed: {sorted(allowed)}")


def _build(kind: type, data: Any, where: str) -> Any:
    if not isinstance(data, Mapping):
        raise ValueError(f"{where} must be a table of {kind.__name__} fields")
    allowed = {f.name for f in fields(kind)}
    unknown = set(data) - allowed
    if unknown:
        raise ValueError(f"unknown {kind.__name__} keys in {where}: {sorted(unknown)}; allowed: {sorted(allowed)}")
    return kind(**data)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if value == math.inf:
            return "inf"
        if value == -math.inf:
            return "-inf"
        return repr(value)
    raise TypeError(f"cannot write {value!r} to TOML")
