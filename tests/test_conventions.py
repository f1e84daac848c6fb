"""Conventions of a published package: license, citation, change log, one version, CLI units."""

import ast
import math
import pathlib
import re
import subprocess
import sys

import pytest

import flexmanip
from flexmanip.cli import angle, build_parser, main

ROOT = pathlib.Path(__file__).resolve().parents[1]

try:  # Python >= 3.11
    import tomllib
except ModuleNotFoundError:  # pragma: no cover
    import tomli as tomllib


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_license_file_is_mit_and_in_the_metadata():
    text = (ROOT / "LICENSE").read_text()
    assert text.startswith("MIT License")
    assert "the flexmanip developers" in text
    project = _pyproject()["project"]
    assert project["license"] == "MIT"
    assert "LICENSE" in project["license-files"]


def test_version_has_one_source():
    meta = _pyproject()
    assert "version" not in meta["project"], "the version is written in pyproject.toml as well"
    assert "version" in meta["project"]["dynamic"]
    assert meta["tool"]["setuptools"]["dynamic"]["version"] == {"attr": "flexmanip.__version__"}
    cff = (ROOT / "CITATION.cff").read_text()
    assert f"version: {flexmanip.__version__}" in cff
    changelog = (ROOT / "CHANGELOG.md").read_text()
    assert f"## [{flexmanip.__version__}]" in changelog
    assert "## [Unreleased]" in changelog


def test_citation_names_the_paper():
    cff = (ROOT / "CITATION.cff").read_text()
    assert "cff-version: 1.2.0" in cff
    assert "Dynamic Simulation and Nonlinear Vibrations of Flexible Robot Arms" in cff
    assert "Nahvi" in cff and "Ahmadi" in cff


def test_metadata_has_classifiers_and_keywords():
    project = _pyproject()["project"]
    assert any(c.startswith("Topic :: Scientific/Engineering") for c in project["classifiers"])
    assert "CasADi" in project["keywords"]
    extras = project["optional-dependencies"]
    assert any(r.startswith("pandas") for r in extras["pandas"])
    assert any(r.startswith("pandas") for r in extras["test"])
    assert any(r.startswith("sphinx") for r in extras["docs"])


def test_the_readme_test_command_runs_in_parallel_with_what_it_needs():
    """``python -m pytest`` (the README's command) runs on every core, with the test extra's plugins."""
    extras = _pyproject()["project"]["optional-dependencies"]["test"]
    for plugin in ("pytest-xdist", "hypothesis", "nbmake"):
        assert any(r.startswith(plugin) for r in extras), f"{plugin} is not in the test extra"
    options = _pyproject()["tool"]["pytest"]["ini_options"]
    addopts = options["addopts"].split()
    assert "-n" in addopts and "-m" in addopts, addopts
    assert "python -m pytest" in (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    assert 'python -m pip install -e ".[test]"' in ci and "python -m pytest -m slow" in ci


def test_version_flag(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"flexmanip {flexmanip.__version__}"


def test_python_dash_m_flexmanip():
    out = subprocess.run([sys.executable, "-m", "flexmanip", "--version"], capture_output=True, text=True,
                         cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == f"flexmanip {flexmanip.__version__}"


@pytest.mark.parametrize("text, value", [
    ("1.5708", 1.5708), ("-0.5", -0.5), ("90deg", math.pi / 2), ("90 deg", math.pi / 2),
    ("-45DEG", -math.pi / 4), ("0deg", 0.0), ("2rad", 2.0),
])
def test_angle_is_radians_or_explicit_degrees(text, value):
    assert angle(text) == pytest.approx(value, rel=1e-12, abs=1e-15)


@pytest.mark.parametrize("text", ["ninety", "90 degrees", "nan", "infdeg", ""])
def test_angle_rejects_bad_values(text):
    import argparse

    with pytest.raises(argparse.ArgumentTypeError, match="angle"):
        angle(text)


def test_every_cli_angle_accepts_deg():
    parser = build_parser()
    args = parser.parse_args(["optimize", "--goal", "90deg", "0.5", "--start", "0deg", "-10deg"])
    assert args.goal == pytest.approx([math.pi / 2, 0.5])
    assert args.start == pytest.approx([0.0, -math.pi / 18])
    args = parser.parse_args(["modes", "--theta", "90deg", "0"])
    assert args.theta == pytest.approx([math.pi / 2, 0.0])
    args = parser.parse_args(["modes", "--theta", "1.0", "0.25"])   # radians now (degrees before 0.2)
    assert args.theta == pytest.approx([1.0, 0.25])


def test_modes_theta_is_radians(capsys):
    """``--theta 1.5708`` and ``--theta 90deg`` are the same equilibrium (not 1.57 degrees)."""
    base = ["modes", "--no-gravity", "--elements", "1", "--n", "3", "--lock-motors"]
    main(base + ["--theta", "0", "1.5707963267948966"])
    rad = capsys.readouterr().out
    main(base + ["--theta", "0deg", "90deg"])
    deg = capsys.readouterr().out
    main(base + ["--theta", "0", "0"])
    zero = capsys.readouterr().out
    assert rad == deg
    assert rad != zero      # a right-angled elbow has other frequencies than a straight arm


# -- the code reads as what it does, not as its history ---------------------------------------------
MAX_MODULE_DOCSTRING_LINES = 25
ISSUE_NUMBER = re.compile(r"\bissues?\s*#?\s*\d+", re.IGNORECASE)


def _sources(*folders: str) -> list[pathlib.Path]:
    return sorted(p for folder in folders for p in (ROOT / folder).rglob("*.py"))


def test_module_docstrings_say_what_and_why_briefly():
    """A module docstring says what the module does and why, in a screen; its history is in the CHANGELOG."""
    long = {}
    for path in _sources("flexmanip", "ocp"):
        doc = ast.get_docstring(ast.parse(path.read_text()), clean=False)
        n = len(doc.splitlines()) if doc else 0
        if n > MAX_MODULE_DOCSTRING_LINES:
            long[str(path.relative_to(ROOT))] = n
    assert not long, f"module docstrings over {MAX_MODULE_DOCSTRING_LINES} lines: {long}"


def test_every_module_has_a_docstring():
    missing = [str(p.relative_to(ROOT)) for p in _sources("flexmanip", "ocp")
               if p.read_text().strip() and not ast.get_docstring(ast.parse(p.read_text()))]
    assert not missing, f"modules without a docstring: {missing}"


def test_no_issue_numbers_in_code():
    """Issue numbers belong to the tracker, not to the code, tests and benchmarks that outlive it."""
    hits = []
    for path in _sources("flexmanip", "ocp", "tests", "benchmarks"):
        if path == pathlib.Path(__file__).resolve():
            continue
        for k, line in enumerate(path.read_text().splitlines(), start=1):
            if ISSUE_NUMBER.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{k}: {line.strip()}")
    assert not hits, "issue numbers in code:\n" + "\n".join(hits)


def test_issue_pattern_matches_what_it_should():
    assert ISSUE_NUMBER.search("closed loop (issue 14)") and ISSUE_NUMBER.search("see Issue #3")
    assert not ISSUE_NUMBER.search("an issue with 2 elements") and not ISSUE_NUMBER.search("tissue 4")
