"""The documentation site: every public name is in the API reference, every notebook in the gallery.

The API pages (docs/api/*.rst) list each name with ``autofunction`` / ``autoclass``;
these tests parse them, and, when the site has been built (``sphinx-build -W -b html docs
docs/_build/html``), read the built inventory too.
"""

import re
import zlib
from pathlib import Path

import pytest

import flexmanip
import ocp

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
INVENTORY = DOCS / "_build" / "html" / "objects.inv"
PACKAGES = {"flexmanip": flexmanip, "ocp": ocp}


def _documented_in_sources() -> set[str]:
    """Fully qualified names documented by autofunction/autoclass/automodule in docs/api/*.rst."""
    names: set[str] = set()
    for page in sorted((DOCS / "api").glob("*.rst")):
        module = None
        for line in page.read_text().splitlines():
            m = re.match(r"\.\. (?:py:)?currentmodule:: (\S+)", line)
            if m:
                module = m.group(1)
            m = re.match(r"\.\. auto(function|class|data|exception):: (\S+)", line)
            if m:
                target = m.group(2)
                names.add(target if "." in target else f"{module}.{target}")
    return names


def _public_names() -> list[str]:
    return sorted(f"{pkg}.{name}" for pkg, mod in PACKAGES.items() for name in mod.__all__)


def test_every_public_name_is_in_the_api_sources():
    documented = _documented_in_sources()
    missing = [n for n in _public_names() if n not in documented]
    assert not missing, f"public names missing from docs/api/*.rst: {missing}"


def test_the_api_sources_list_no_stale_names():
    public = set(_public_names())
    stale = [n for n in _documented_in_sources() if n.split(".")[0] in PACKAGES and n not in public]
    assert not stale, f"docs/api/*.rst documents names that are not public: {stale}"


def _inventory_names(path: Path) -> set[str]:
    """Object names in a Sphinx objects.inv (version 2: four header lines, then zlib text)."""
    data = path.read_bytes()
    lines = data.split(b"\n", 4)
    assert lines[0].startswith(b"# Sphinx inventory version 2"), lines[0]
    body = zlib.decompress(lines[4]).decode()
    names = set()
    for row in body.splitlines():
        m = re.match(r"(.+?)\s+py:(function|class|method|attribute|data|module|property|exception)\s", row)
        if m:
            names.add(m.group(1))
    return names


@pytest.mark.skipif(not INVENTORY.exists(), reason="the site is not built (sphinx-build ... docs docs/_build/html)")
def test_every_public_name_is_in_the_built_site():
    built = _inventory_names(INVENTORY)
    missing = [n for n in _public_names() if n not in built]
    assert not missing, f"public names missing from the built API reference: {missing}"
    assert "ocp.plotting.compare_moves" in built
    assert "flexmanip.SimulationResult.to_pandas" in built


def test_every_notebook_is_in_the_gallery():
    """The gallery's toctree names every notebook, or a glob (``:glob:``) that matches it."""
    import fnmatch

    index = (DOCS / "gallery" / "index.md").read_text()
    toctree = re.search(r"^```\{toctree\}\n(.*?)^```", index, re.M | re.S).group(1)
    entries = [line.strip() for line in toctree.splitlines() if line.strip() and not line.startswith(":")]
    globbing = re.search(r"^:glob:", toctree, re.M) is not None
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        listed = nb.stem in entries or (globbing and any(fnmatch.fnmatchcase(nb.stem, e) for e in entries))
        assert listed, f"{nb.name} is not in the gallery's toctree"


def test_every_guide_page_is_in_the_toctree():
    index = (DOCS / "index.md").read_text()
    for page in sorted((DOCS / "guide").glob("*.md")):
        assert f"guide/{page.stem}" in index, f"{page} is not in docs/index.md"
    for page in ("getting_started", "conventions", "gallery/index", "api/index", "changelog"):
        assert page in index


def test_readme_and_ci_build_the_site_with_warnings_as_errors():
    readme = (ROOT / "README.md").read_text()
    command = 'python -m pip install -e ".[docs]" && sphinx-build -W -b html docs docs/_build/html'
    assert command in readme
    ci = (ROOT / ".ci" / "run").read_text()
    assert "sphinx-build -W" in ci and ci.index("python -m pytest") < ci.index("sphinx-build -W")


# -- the site's own extensions (docs/_ext) -------------------------------------------------------------
def _ext(name: str):
    import importlib
    import sys

    sys.path.insert(0, str(DOCS / "_ext"))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(DOCS / "_ext"))


def test_benchmark_csv_is_read_with_its_machine(tmp_path):
    bt = _ext("benchmark_csv")
    (tmp_path / "b.csv").write_text("# machine: 2 cores, Linux\n# date: 2026-01-01\n# paper arm, 1 s\n"
                                    "case,wall_s\nradau,0.25\ncvodes,1.5\n")
    (tmp_path / "a.csv").write_text("x,y\n1,2\n")
    first, second = bt.tables(directory=tmp_path)
    assert (first.name, first.machine, first.columns, first.rows) == ("a", "", ["x", "y"], [["1", "2"]])
    assert (second.machine, second.date, second.notes) == ("2 cores, Linux", "2026-01-01", ["paper arm, 1 s"])
    assert second.rows == [["radau", "0.25"], ["cvodes", "1.5"]]
    assert [t.name for t in bt.tables(["b"], directory=tmp_path)] == ["b"]
    with pytest.raises(ValueError, match="no c"):
        bt.tables(["c"], directory=tmp_path)
    (tmp_path / "bad.csv").write_text("x,y\n1,2,3\n")
    with pytest.raises(ValueError, match="rows"):
        bt.read_table(tmp_path / "bad.csv")


def test_benchmark_write_results_round_trips_through_the_docs_reader(tmp_path, monkeypatch):
    """What benchmarks/_common.py writes is what the Benchmarks page reads (machine stated once)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("bench_common", ROOT / "benchmarks" / "_common.py")
    common = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(common)
    rows = [{"integrator": "radau", "wall_s": 0.123456, "tip_error": 1e-5}, {"integrator": "cvodes", "wall_s": 2.0}]
    path = Path(common.write_results("_roundtrip_test", rows, note="what: a test\nrerun: nothing"))
    try:
        table = _ext("benchmark_csv").read_table(path)
    finally:
        path.unlink()
    assert table.machine == common.machine() and table.date
    assert table.notes == ["what: a test", "rerun: nothing"]
    assert table.columns == ["integrator", "wall_s", "tip_error"]
    assert table.rows == [["radau", "0.1235", "1e-05"], ["cvodes", "2", ""]]


def test_every_benchmark_csv_in_the_docs_reads():
    bt = _ext("benchmark_csv")
    for table in bt.tables():
        assert table.columns and table.rows, f"docs/benchmarks/{table.name}.csv has no rows"
        assert table.machine, f"docs/benchmarks/{table.name}.csv does not say the machine it was measured on"


def test_the_benchmarks_page_renders_every_csv():
    page = (DOCS / "benchmarks.md").read_text()
    assert re.search(r"^```\{benchmark-tables\}\s*\n```", page, re.M), "docs/benchmarks.md lost its directive"
    assert "benchmarks" in (DOCS / "index.md").read_text()


SITE = DOCS / "_build" / "html"


@pytest.mark.skipif(not (SITE / "_modules").exists(), reason="the site is not built")
def test_source_view_links_land_on_their_object():
    broken = []
    ids: dict[Path, set] = {}
    for page in sorted((SITE / "_modules").rglob("*.html")):
        for href in re.findall(r'<a class="viewcode-back" href="([^"]+)"', page.read_text(errors="ignore")):
            path, _, anchor = href.partition("#")
            target = (page.parent / path).resolve()
            if target not in ids:
                ids[target] = set(re.findall(r'id="([^"]+)"', target.read_text(errors="ignore"))) \
                    if target.exists() else set()
            if anchor not in ids[target]:
                broken.append(f"{page.relative_to(SITE)} -> {href}")
    assert not broken, f"{len(broken)} broken [docs] links: {broken[:10]}"


@pytest.mark.skipif(not (SITE / "gallery" / "index.html").exists(), reason="the site is not built")
def test_the_gallery_shows_every_notebook():
    index = (SITE / "gallery" / "index.html").read_text()
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        assert f'href="{nb.stem}.html"' in index, f"{nb.name} has no card in the built gallery"
    if (SITE / "gallery" / f"{sorted((ROOT / 'notebooks').glob('*.ipynb'))[0].stem}.html").read_text().count("<img"):
        # built with the notebooks executed: every card shows one of its notebook's figures
        assert index.count('class="gallery-thumbnail') == len(list((ROOT / "notebooks").glob("*.ipynb")))


def test_readme_introduces_and_measures_nothing():
    """The README fits on a few screens; numbers that depend on a machine live on the Benchmarks page."""
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 150
    lines = readme.splitlines()
    quick = lines.index("## Quick start")
    assert quick < 20, "the quick start is not at the top"
    block = "\n".join(lines[quick:quick + 8])
    for command in ('python -m pip install -e ".[test]"', "flexmanip paper", "python -m pytest"):
        assert command in block, f"the quick start lost {command!r}"
    for pattern in (r"\bload( average)?:? \d", r"\bissues?\s*#?\d+", r"\b\d+(\.\d+)? ?(s|ms|min)\b", r"real time",
                    r"honestly"):
        assert not re.search(pattern, readme, re.I), f"the README says {re.search(pattern, readme, re.I)[0]!r}"
    assert not re.search(r"integrator=|rtol=|atol=", readme), "the README's examples use the defaults"
