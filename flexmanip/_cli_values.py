"""The values the command line reads: angles with units, and torques written as formulas of time.

Angles take a unit because a bare number is ambiguous to a user (``--goal 90 45`` meant degrees);
torques are a small arithmetic language in ``t`` parsed with :mod:`ast` and evaluated by walking the
tree, never by ``eval``, so that a command line cannot run code.  The formula becomes a torque
profile with a CasADi expression, integrated exactly like :class:`flexmanip.Sine`.
"""

from __future__ import annotations

import argparse
import ast
import math
import operator
import re
import warnings
from dataclasses import dataclass, field
from typing import Any, Callable

import casadi as ca
import numpy as np

from . import _validate as _v
from .profiles import TorqueProfile

__all__ = ["angle", "parse_angle", "TorqueFormula", "torque_formula", "FORMULA_NAMES"]

_NUM = r"(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_ANGLE = re.compile(rf"^(?P<sign>[-+]?)\s*(?:(?P<num>{_NUM})\s*\*?\s*)?(?P<pi>pi)?\s*(?:/\s*(?P<den>{_NUM}))?"
                    rf"\s*(?P<unit>deg|rad)?$", re.IGNORECASE)


class AngleError(argparse.ArgumentTypeError, ValueError):
    """A text that is not an angle: a :class:`ValueError`, and an :class:`argparse.ArgumentTypeError`
    (argparse prints its message)."""


def parse_angle(text: str, option: str = "angle") -> float:
    """An angle in radians from ``"1.2"``, ``"1.2rad"``, ``"90deg"``, ``"pi/2"``, ``"-3pi/4"``.

    A number without a unit is radians; above ``2 pi`` in magnitude it is most
    likely meant in degrees, so a ``UserWarning`` says how it was read.

    Parameters
    ----------
    text : str
        The angle: a number, optionally times ``pi`` and over a number, with
        an optional ``deg`` or ``rad`` unit (not ``deg`` with ``pi``).
    option : str
        The option that gave it, for the messages (e.g. ``"--goal"``).

    Returns
    -------
    float
        The angle [rad], finite.

    Raises
    ------
    TypeError
        If ``text`` is not a ``str``.
    ValueError
        If ``text`` is not an angle.
    """
    _v.instance(option, text, str, what="a str (an angle such as '1.5708', '90deg' or 'pi/2')")
    m = _ANGLE.match(text.strip())
    if m is None or not (m["num"] or m["pi"]) or (m["pi"] and (m["unit"] or "").lower() == "deg"):
        raise AngleError(f"{option} must be an angle such as 1.5708, 1.5708rad, 90deg or pi/2, got {text!r}")
    value = float(m["num"]) if m["num"] else 1.0
    if m["pi"]:
        value *= math.pi
    if m["den"]:
        if float(m["den"]) == 0.0:
            raise AngleError(f"{option}: division by zero in {text!r}")
        value /= float(m["den"])
    if (m["unit"] or "").lower() == "deg":
        value = math.radians(value)
    if m["sign"] == "-":
        value = -value
    if not math.isfinite(value):
        raise AngleError(f"{option} must be a finite angle, got {text!r}")
    if not m["unit"] and not m["pi"] and abs(value) > 2 * math.pi:
        warnings.warn(f"{option} {text.strip()} has no unit and was read as {value:g} rad "
                      f"({value / (2 * math.pi):.3g} turns); write {text.strip()}deg for degrees "
                      f"(or {text.strip()}rad to keep radians without this warning)", UserWarning, stacklevel=2)
    return value


def angle(text: str) -> float:
    """An angle in radians from text (:func:`parse_angle` without an option name).

    Parameters
    ----------
    text : str
        ``"1.5708"``, ``"1.5708rad"``, ``"90deg"``, ``"pi/2"``...

    Returns
    -------
    float
        The angle [rad].
    """
    return parse_angle(text, "text")


# ----------------------------------------------------------------------------
# torque formulas
# ----------------------------------------------------------------------------
def _step(x: Any, lib: Any) -> Any:
    return ca.if_else(x >= 0, 1.0, 0.0) if lib is ca else np.where(np.asarray(x) >= 0, 1.0, 0.0)


#: the functions a formula may call (of one argument), for NumPy and CasADi
FORMULA_NAMES: dict[str, Callable[[Any, Any], Any]] = {
    "sin": lambda x, lib: lib.sin(x), "cos": lambda x, lib: lib.cos(x), "tanh": lambda x, lib: lib.tanh(x),
    "exp": lambda x, lib: lib.exp(x), "sqrt": lambda x, lib: lib.sqrt(x), "abs": lambda x, lib: lib.fabs(x),
    "step": _step,
}
_BINARY = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv,
           ast.Pow: operator.pow}


def _check_tree(node: ast.AST, text: str) -> None:
    """Refuse every node but numbers, ``t``, ``pi``, arithmetic and calls of :data:`FORMULA_NAMES`."""
    bad = None
    if isinstance(node, ast.Expression):
        _check_tree(node.body, text)
    elif isinstance(node, ast.Constant):
        if isinstance(node.value, bool) or not isinstance(node.value, (int, float)):
            bad = repr(node.value)
    elif isinstance(node, ast.Name):
        if node.id not in ("t", "pi"):
            bad = f"the name {node.id!r}"
    elif isinstance(node, ast.BinOp):
        if type(node.op) not in _BINARY:
            bad = "that operator"
        else:
            _check_tree(node.left, text)
            _check_tree(node.right, text)
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        _check_tree(node.operand, text)
    elif isinstance(node, ast.Call):
        if not (isinstance(node.func, ast.Name) and node.func.id in FORMULA_NAMES) or node.keywords \
                or len(node.args) != 1:
            bad = "that call"
        else:
            _check_tree(node.args[0], text)
    else:
        bad = f"{type(node).__name__}"
    if bad is not None:
        raise ValueError(f"torque formula {text!r}: {bad} is not allowed; write a formula in t [s] with numbers, "
                         f"pi, + - * / ** and {', '.join(FORMULA_NAMES)} (e.g. '2*sin(4*pi*t)')")


def _evaluate(node: ast.AST, t: Any, lib: Any) -> Any:
    if isinstance(node, ast.Expression):
        return _evaluate(node.body, t, lib)
    if isinstance(node, ast.Constant):     # NumPy floats: 1/0 is inf (refused at t = 0), not an exception
        return np.float64(node.value) if lib is np else float(node.value)
    if isinstance(node, ast.Name):
        return t if node.id == "t" else (np.float64(math.pi) if lib is np else math.pi)
    if isinstance(node, ast.BinOp):
        return _BINARY[type(node.op)](_evaluate(node.left, t, lib), _evaluate(node.right, t, lib))
    if isinstance(node, ast.UnaryOp):
        value = _evaluate(node.operand, t, lib)
        return -value if isinstance(node.op, ast.USub) else value
    assert isinstance(node, ast.Call)                              # _check_tree allows nothing else
    return FORMULA_NAMES[node.func.id](_evaluate(node.args[0], t, lib), lib)   # type: ignore[attr-defined]


def _parse(text: str) -> ast.Expression:
    _v.instance("torque", text, str, what="a formula in t (str)")
    if len(text) > 500:
        raise ValueError(f"torque formula must be at most 500 characters, got {len(text)}")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError:
        raise ValueError(f"torque formula {text!r} is not a formula (e.g. '2*sin(4*pi*t)', '0.5', "
                         "'step(t - 0.1)')") from None
    _check_tree(tree, text)
    return tree


@dataclass(frozen=True, eq=False)
class TorqueFormula(TorqueProfile):
    """Joint torques written as formulas of time ``t`` [s], one per joint.

    Parameters
    ----------
    formulas : tuple of str
        ``"2*sin(4*pi*t)"``, ``"0.5"``, ``"step(t - 0.1)"``: numbers, ``t``,
        ``pi``, ``+ - * / **`` and ``sin cos tanh exp sqrt abs step``
        (``step(x)`` is 1 for ``x >= 0``, else 0).
    """

    formulas: tuple
    nu: int = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        if isinstance(self.formulas, str) or not isinstance(self.formulas, (tuple, list)) or not self.formulas:
            raise TypeError(f"formulas must be a non-empty tuple of str, got {_v.describe(self.formulas)}")
        trees = tuple(_parse(f) for f in self.formulas)
        object.__setattr__(self, "formulas", tuple(self.formulas))
        object.__setattr__(self, "nu", len(self.formulas))
        object.__setattr__(self, "_trees", trees)
        for k, (text, tree) in enumerate(zip(self.formulas, trees)):       # finite where the run starts
            with np.errstate(all="ignore"):
                value = _evaluate(tree, np.float64(0.0), np)
            if not np.isfinite(value):
                raise ValueError(f"torque formula {text!r} (joint {k + 1}) is not finite at t = 0: {value}")

    def __call__(self, t: float) -> np.ndarray:
        with np.errstate(all="ignore"):
            return np.array([float(_evaluate(tree, np.float64(t), np)) for tree in self._trees])  # type: ignore[attr-defined]

    def sample(self, t: Any) -> np.ndarray:
        tt = _v.real_array("t", t, (None,), shape_text="(n,) (times [s])")
        with np.errstate(all="ignore"):
            cols = [np.broadcast_to(_evaluate(tree, tt, np), tt.shape) for tree in self._trees]  # type: ignore[attr-defined]
        return np.column_stack(cols).astype(float) if cols else np.zeros((tt.size, 0))

    def casadi_expr(self, t: ca.SX) -> ca.SX:
        return ca.vertcat(*[_evaluate(tree, t, ca) for tree in self._trees])  # type: ignore[attr-defined]

    def _broadcast(self, nu: int) -> "TorqueFormula":
        return TorqueFormula(self.formulas * nu)


def torque_formula(formulas: "list[str] | tuple[str, ...]", nu: int) -> TorqueFormula:
    """The torque profile of ``nu`` joints from one formula per joint (or one for every joint).

    Parameters
    ----------
    formulas : sequence of str
        One formula, used for every joint, or ``nu`` formulas.
    nu : int
        Number of joints.

    Returns
    -------
    TorqueFormula
    """
    formulas = tuple(formulas)
    if len(formulas) not in (1, nu):
        want = "1 formula" if nu == 1 else f"1 or {nu} formulas (one per joint)"
        raise ValueError(f"torque needs {want}, got {len(formulas)}")
    return TorqueFormula(formulas).broadcast(nu)
