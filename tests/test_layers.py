"""The packages' layers: no import circle in flexmanip or ocp, and ocp sits above flexmanip.

Every module is parsed with ``ast``; every ``import`` counts, those inside functions included
(an import deferred into a function is still a dependency, only hidden). The one module allowed to
import ``ocp`` from ``flexmanip`` is the command line, the top floor over both packages.
"""

import ast
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
PACKAGES = ("flexmanip", "ocp")
TOP_FLOOR = {"flexmanip.cli", "flexmanip.__main__"}   # the command line and its `python -m` entry


def _module_name(path: pathlib.Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _modules() -> dict[str, pathlib.Path]:
    return {_module_name(p): p for pkg in PACKAGES for p in sorted((ROOT / pkg).rglob("*.py"))}


def _resolve(name: str, known: set[str]) -> str | None:
    """The longest known module that `name` (a dotted import target) lies in, or None if outside."""
    while name:
        if name in known:
            return name
        name = name.rpartition(".")[0]
    return None


def _imports(module: str, path: pathlib.Path, known: set[str]) -> set[str]:
    """Every project module that `module` imports, anywhere in its source."""
    is_package = path.name == "__init__.py"
    package = module if is_package else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(), filename=str(path))):
        targets = []
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module or ""
            # `from pkg import name`: name is a submodule (an import of that module) or an attribute of pkg
            subs = [f"{prefix}.{alias.name}" for alias in node.names]
            targets = subs + ([] if all(s in known for s in subs) else [prefix])
        for target in targets:
            hit = _resolve(target, known)
            if hit is not None and hit != module:
                found.add(hit)
    return found


def _graph() -> dict[str, set[str]]:
    modules = _modules()
    known = set(modules)
    return {name: _imports(name, path, known) for name, path in modules.items()}


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each sorted."""
    index, low, stack, on_stack, out = {}, {}, [], set(), []
    counter = [0]

    def visit(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                out.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return out


def _is_package_init(name: str) -> bool:
    return name in PACKAGES


def test_the_graph_sees_the_packages():
    graph = _graph()
    assert {"flexmanip.model", "flexmanip.simulate", "ocp.problem", "flexmanip.cli"} <= set(graph)
    # the parser resolves relative and absolute imports, and imports inside functions
    assert "flexmanip.params" in graph["flexmanip.model"]
    assert "flexmanip" in graph["ocp.problem"] or any(m.startswith("flexmanip.") for m in graph["ocp.problem"])


def test_parser_counts_imports_inside_functions(tmp_path):
    src = tmp_path / "m.py"
    src.write_text("def f():\n    from .b import x\n    import ocp.problem\n")
    known = {"pkg.m", "pkg.b", "ocp.problem"}
    assert _imports("pkg.m", src, known) == {"pkg.b", "ocp.problem"}


def test_cycle_finder_finds_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


@pytest.mark.parametrize("package", PACKAGES)
def test_no_import_circle(package):
    graph = _graph()
    sub = {m: {w for w in deps if w.split(".")[0] == package and w != package}
           for m, deps in graph.items() if m.split(".")[0] == package and m != package}
    cycles = _cycles(sub)
    assert not cycles, f"import circles in {package}: " + "; ".join(" <-> ".join(c) for c in cycles)


def test_no_circle_across_the_packages():
    graph = _graph()
    # the package __init__ files re-export their modules; leave them out so that `from flexmanip
    # import x` in ocp counts as a dependency of ocp on flexmanip, not as a circle through __init__
    sub = {m: {w for w in deps if not _is_package_init(w)} for m, deps in graph.items() if not _is_package_init(m)}
    cycles = _cycles(sub)
    assert not cycles, "import circles: " + "; ".join(" <-> ".join(c) for c in cycles)


def test_flexmanip_never_imports_ocp_below_the_command_line():
    graph = _graph()
    offenders = sorted(m for m, deps in graph.items()
                       if m.split(".")[0] == "flexmanip" and m not in TOP_FLOOR
                       and any(d.split(".")[0] == "ocp" for d in deps))
    assert not offenders, f"flexmanip modules importing ocp (only the command line may): {offenders}"
