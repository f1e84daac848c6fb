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
    index = (DOCS / "gallery" / "index.md").read_text()
    for nb in sorted((ROOT / "notebooks").glob("*.ipynb")):
        assert re.search(rf"^{re.escape(nb.stem)}$", index, re.M), f"{nb.name} is not in the gallery's toctree"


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
