"""Every public callable is documented, and every public argument appears in its docstring.

In the spirit of python-control's docstring tests: an argument a user can pass
but cannot read about is a bug.
"""

import inspect

import pytest

import flexmanip
import ocp

from _numpydoc import PARAMETER_SECTIONS, documented_names


def _public_objects():
    for module in (flexmanip, ocp):
        for name in getattr(module, "__all__", []):
            obj = getattr(module, name)
            if inspect.isclass(obj) or inspect.isfunction(obj):
                yield f"{module.__name__}.{name}", obj


def _documented_callables():
    for qualname, obj in _public_objects():
        yield qualname, obj
        if inspect.isclass(obj):
            for attr, member in vars(obj).items():
                if attr.startswith("_") or not inspect.isfunction(member):
                    continue
                yield f"{qualname}.{attr}", member


CALLABLES = sorted(_documented_callables(), key=lambda item: item[0])


@pytest.mark.parametrize("qualname, obj", CALLABLES, ids=[c[0] for c in CALLABLES])
def test_public_callable_has_docstring(qualname, obj):
    assert inspect.getdoc(obj), f"{qualname} has no docstring"


# Public callables whose documentation is known to be missing (strict xfail: the test still runs
# and must fail there until they are documented).
KNOWN_GAPS: dict[str, str] = {}


def _signature_names(target):
    sig = inspect.signature(target)
    names = []
    for name, par in sig.parameters.items():
        if name in ("self", "cls") or par.kind is par.VAR_POSITIONAL:
            continue
        names.append("**" + name if par.kind is par.VAR_KEYWORD else name)
    return names


@pytest.mark.parametrize("qualname, obj", CALLABLES, ids=[c[0] for c in CALLABLES])
def test_every_argument_is_documented(qualname, obj):
    """Every argument (``**kwargs`` too) has an entry in the numpydoc Parameters section.

    Parsed (tests/_numpydoc.py), not grepped: a name that only appears in the
    prose does not count.  Classes may document constructor arguments as
    Attributes (dataclasses).
    """
    if qualname in KNOWN_GAPS:
        pytest.xfail(KNOWN_GAPS[qualname])
    doc = inspect.getdoc(obj) or ""
    target, kinds = obj, PARAMETER_SECTIONS
    if inspect.isclass(obj) and getattr(obj, "_is_protocol", False):
        return              # a typing.Protocol has no constructor (typing's *args, **kwargs stub); methods are checked
    if inspect.isclass(obj):
        target = obj.__init__
        kinds = PARAMETER_SECTIONS + ("Attributes",)
        if obj.__init__ is not object.__init__:
            doc += "\n" + (inspect.getdoc(obj.__init__) or "")
    try:
        wanted = _signature_names(target)
    except (TypeError, ValueError):
        pytest.skip("no signature")
    documented = documented_names(doc, kinds)
    missing = [n for n in wanted if n not in documented and n.lstrip("*") not in documented]
    assert not missing, f"{qualname}: arguments without a numpydoc Parameters entry: {missing}"


def test_the_parser_reads_numpydoc_entries():
    doc = """Summary mentioning ghost.

    Parameters
    ----------
    a, b : float
        Two numbers; ``c`` in prose is not documented.
    **kwargs
        Options.

    Returns
    -------
    float
    """
    assert documented_names(doc) == ["a", "b", "**kwargs"]
    assert "ghost" not in documented_names(doc) and "c" not in documented_names(doc)
