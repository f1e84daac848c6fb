"""Every public callable is documented, and every public argument appears in its docstring.

In the spirit of python-control's docstring tests: an argument a user can pass
but cannot read about is a bug.
"""

import inspect

import pytest

import flexmanip
import ocp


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


@pytest.mark.parametrize("qualname, obj", CALLABLES, ids=[c[0] for c in CALLABLES])
def test_every_argument_is_documented(qualname, obj):
    doc = inspect.getdoc(obj) or ""
    target = obj
    if inspect.isclass(obj):
        # dataclasses and classes document their constructor in the class docstring
        target = obj.__init__
        doc += "\n" + (inspect.getdoc(obj.__init__) or "") if obj.__init__ is not object.__init__ else ""
    try:
        sig = inspect.signature(target)
    except (TypeError, ValueError):
        pytest.skip("no signature")
    missing = []
    for name, par in sig.parameters.items():
        if name in ("self", "cls") or par.kind in (par.VAR_POSITIONAL, par.VAR_KEYWORD):
            continue
        if name not in doc:
            missing.append(name)
    assert not missing, f"{qualname}: arguments not in the docstring: {missing}"
